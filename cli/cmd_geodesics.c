/* `geomask geodesics` (placeholder until its module lands). */
#include "cli.h"

int cmd_geodesics(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    return cli_usage_error("geodesics: not built yet");
}
