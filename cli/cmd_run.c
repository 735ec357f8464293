/* `geomask run` (placeholder until its module lands). */
#include "cli.h"

int cmd_run(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    return cli_usage_error("run: not built yet");
}
