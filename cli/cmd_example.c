/* `geomask example` (placeholder until its module lands). */
#include "cli.h"

int cmd_example(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    return cli_usage_error("example: not built yet");
}
