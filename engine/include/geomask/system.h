/*
 * What the engine runs on: version, BLAS implementation, CHOLMOD version, cores.
 * `geomask info --system` and the benchmark headers print it, so a slow figure can be
 * told apart from a slow BLAS.
 */
#ifndef GM_SYSTEM_H
#define GM_SYSTEM_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct gm_system_info {
    char version[32]; /* geomask version */
    char blas[160];   /* e.g. "OpenBLAS 0.3.21 DYNAMIC_ARCH NO_AFFINITY Haswell MAX_THREADS=64" */
    char blas_library[256]; /* file the dgemm_ in use comes from */
    int blas_is_openblas;   /* 1 when dgemm_ resolves to OpenBLAS */
    int blas_threads;       /* OpenBLAS threads, or 1 */
    char cholmod[32];       /* e.g. "3.0.14" */
    int cpus;               /* online processors */
} gm_system_info;

void gm_system_info_get(gm_system_info *out);

/*
 * For a program's main, before anything else: CHOLMOD asks libgomp for a team of 4 threads
 * itself (on top of OpenBLAS's), which only OMP_THREAD_LIMIT caps, and libgomp reads it once,
 * when it is loaded, before main. So when the limit is unset this sets it to 1 and executes
 * the program again with argv (measured on the 2-core machines: the 512² factorization
 * takes 0.7 s instead of 1.2–1.4 s). Returns (running as before) when the limit is already
 * set, when GEOMASK_KEEP_OPENMP has a non-empty value other than "0", or when exec fails.
 */
void gm_system_limit_openmp(char **argv);

/* The geomask version string, e.g. "0.1.0". */
const char *gm_version(void);

#ifdef __cplusplus
}
#endif

#endif
