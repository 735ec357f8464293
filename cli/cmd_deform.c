/* `geomask deform` (placeholder until its module lands). */
#include "cli.h"

int cmd_deform(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    return cli_usage_error("deform: not built yet");
}
