/* Prints what the benchmarks run on (BLAS, CHOLMOD, cores). */
#include "util.h"

int main(int argc, char **argv)
{
    bench_header("system", argc, argv);
    return 0;
}
