/* Placeholder until the topology summary lands. */
#include <string.h>

#include "mesh_internal.h"

gm_status gm_mesh_summarize(const gm_mesh *mesh, gm_mesh_summary *out, gm_error *err)
{
    (void)mesh;
    memset(out, 0, sizeof *out);
    return gmi_error(err, GM_E_UNSUPPORTED, "mesh summary is not built yet");
}
