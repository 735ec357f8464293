/* `geomask info`: the summary of a mesh or an image as JSON, or the machine (--system). */
#include <stdio.h>
#include <string.h>

#include "cli.h"

static int print_system(void)
{
    gm_system_info si;
    gm_system_info_get(&si);
    printf("{\n  \"geomask\": \"%s\",\n  \"blas\": \"%s\",\n  \"blas_library\": \"%s\",\n"
           "  \"blas_is_openblas\": %s,\n  \"blas_threads\": %d,\n  \"cholmod\": \"%s\",\n"
           "  \"cpus\": %d\n}\n",
           si.version, si.blas, si.blas_library, si.blas_is_openblas ? "true" : "false",
           si.blas_threads, si.cholmod, si.cpus);
    return CLI_EXIT_OK;
}

int cmd_info(int argc, char **argv)
{
    if (argc == 2 && !strcmp(argv[1], "--system"))
        return print_system();
    if (argc != 2 || !strcmp(argv[1], "--help")) {
        fprintf(argc == 2 ? stdout : stderr,
                "usage: geomask info FILE     mesh (OBJ/PLY/OFF) or image (PNG/JPEG) summary\n"
                "       geomask info --system BLAS, CHOLMOD and cores in use\n");
        return argc == 2 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    }
    return cli_usage_error("info: mesh and image summaries are not built yet");
}
