/* `geomask`: dispatch to the subcommands. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/system.h>

#include "cli.h"

static const struct {
    const char *name;
    int (*fn)(int, char **);
    const char *summary;
} commands[] = {
    {"info", cmd_info, "print a mesh's or image's summary as JSON (--system: the machine)"},
    {"deform", cmd_deform, "initial deformation only: writes initial.ply and report.json"},
    {"run", cmd_run, "the whole method: every artifact of SPEC section 4"},
    {"geodesics", cmd_geodesics, "geodesic distances on a mesh from given vertices"},
    {"example", cmd_example, "write the project's own example mesh, image and constraints"},
};

static void usage(FILE *f)
{
    fprintf(f, "usage: geomask <command> [options]\n\ncommands:\n");
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fprintf(f, "\n'geomask <command> --help' describes a command's options.\n"
               "exit codes: 0 ok, 1 processing failed, 2 usage, 3 invalid input, 4 over a "
               "limit, 5 canceled\n");
}

int main(int argc, char **argv)
{
    gm_system_limit_openmp(argv);
    if (argc < 2) {
        usage(stderr);
        return CLI_EXIT_USAGE;
    }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(stdout);
        return CLI_EXIT_OK;
    }
    if (!strcmp(argv[1], "--version")) {
        printf("geomask %s\n", gm_version());
        return CLI_EXIT_OK;
    }
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (!strcmp(argv[1], commands[i].name))
            return commands[i].fn(argc - 1, argv + 1);
    fprintf(stderr, "geomask: unknown command '%s'\n\n", argv[1]);
    usage(stderr);
    return CLI_EXIT_USAGE;
}
