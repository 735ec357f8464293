/* Placeholder until the parsers land: every input is reported as unsupported. */
#include "mesh_internal.h"

gm_status gm_mesh_parse(const void *data, size_t size, const gm_mesh_limits *limits,
                        gm_mesh **out, gm_error *err)
{
    (void)data;
    (void)size;
    (void)limits;
    *out = NULL;
    return gmi_error(err, GM_E_UNSUPPORTED, "mesh parsing is not built yet");
}
