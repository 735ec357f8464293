/* `geomask geodesics`: geodesic distances on a mesh from given vertices (SPEC section 2,
 * step 2), for looking at one stage alone and timing it. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <geomask/geodesics.h>
#include <geomask/mesh.h>

#include "cli.h"

static const char usage[] =
    "usage: geomask geodesics --mesh M --sources V1,V2,... --out FILE\n"
    "                         [--method fmm|heat] [--heat-time F] [--threads N]\n"
    "                         [--format f32|csv] [--quiet]\n"
    "\n"
    "Distances over the mesh M (OBJ/PLY/OFF) from each source vertex (0-based, as in the\n"
    "file) to every vertex. --format f32 (default) writes |sources| rows of |V| float32\n"
    "little-endian values, one row per source; csv writes one row per vertex: its index,\n"
    "then one column per source. Unreachable vertices are +inf. Prints the timings\n"
    "(prepare, per source, total) on stdout.\n"
    "  --method     fmm (fast marching) or heat (the heat method) [fmm]\n"
    "  --heat-time  heat method time step t = F h², h the mean edge length [0]\n"
    "               (0 = automatic: F = 1 on meshes, the paper's t)\n"
    "  --threads    worker threads, 0 = every core; at most 256 [0]\n"
    "\n"
    "exit codes: 0 ok, 1 processing failed, 2 usage, 3 invalid input, 4 over a limit,\n"
    "5 canceled\n";

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* "3,17,42" → vertices (malloc'd); -1 and a usage message on junk. */
static long parse_sources(const char *s, int64_t **out)
{
    long n = 1;
    for (const char *p = s; *p; p++)
        n += *p == ',';
    int64_t *v = malloc((size_t)n * sizeof *v);
    if (!v) {
        fprintf(stderr, "geomask: out of memory\n");
        return -1;
    }
    const char *p = s;
    for (long i = 0; i < n; i++) {
        char *end;
        errno = 0;
        long long x = strtoll(p, &end, 10);
        if (end == p || errno || x < 0 || (*end != ',' && *end != 0)) {
            free(v);
            cli_usage_error("--sources: '%s' is not a list of vertex numbers", s);
            return -1;
        }
        v[i] = x;
        p = end + 1;
    }
    *out = v;
    return n;
}

static int write_f32(const char *path, const float *d, size_t count)
{
    unsigned char *b = malloc(count * 4 + 1);
    if (!b) {
        fprintf(stderr, "geomask: out of memory\n");
        return -1;
    }
    for (size_t i = 0; i < count; i++) {
        uint32_t u;
        memcpy(&u, &d[i], 4);
        for (int k = 0; k < 4; k++)
            b[4 * i + (size_t)k] = (unsigned char)(u >> (8 * k));
    }
    int rc = cli_write_file(path, b, count * 4);
    free(b);
    return rc;
}

static int write_csv(const char *path, const float *d, const int64_t *src, size_t k, size_t n)
{
    /* worst case per value: sign, 9 digits, point, exponent, comma */
    size_t cap = (n + 1) * (24 + 18 * k) + 64, len = 0;
    char *b = malloc(cap);
    if (!b) {
        fprintf(stderr, "geomask: out of memory\n");
        return -1;
    }
    len += (size_t)snprintf(b + len, cap - len, "vertex");
    for (size_t i = 0; i < k; i++)
        len += (size_t)snprintf(b + len, cap - len, ",%lld", (long long)src[i]);
    b[len++] = '\n';
    for (size_t v = 0; v < n; v++) {
        len += (size_t)snprintf(b + len, cap - len, "%zu", v);
        for (size_t i = 0; i < k; i++)
            len += (size_t)snprintf(b + len, cap - len, ",%.9g", (double)d[i * n + v]);
        b[len++] = '\n';
    }
    int rc = cli_write_file(path, b, len);
    free(b);
    return rc;
}

typedef struct opts {
    const char *mesh, *sources, *out, *format;
    gm_geodesic_params params;
    int quiet;
} opts;

/* The options that take a value: one missing is "needs a value", anything else unknown. */
static int takes_value(const char *a)
{
    static const char *const names[] = {"--mesh",   "--sources",   "--out",    "--format",
                                        "--method", "--heat-time", "--threads"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (!strcmp(a, names[i]))
            return 1;
    return 0;
}

/* 0 to go on, a positive exit code, or -1 after --help. */
static int parse_options(int argc, char **argv, opts *o)
{
    memset(o, 0, sizeof *o);
    o->format = "f32";
    o->params.method = GM_GEODESICS_FMM; /* the measured default, see geodesics.h */
    o->params.heat_time = 0.0;           /* the engine's default for the surface kind */
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(usage, stdout);
            return -1;
        }
        if (!strcmp(a, "--quiet")) {
            o->quiet = 1;
            continue;
        }
        if (!takes_value(a))
            return cli_usage_error("geodesics: unknown option '%s' (see --help)", a);
        if (i + 1 >= argc)
            return cli_usage_error("geodesics: %s needs a value (see --help)", a);
        const char *val = argv[++i];
        if (!strcmp(a, "--mesh")) {
            o->mesh = val;
        } else if (!strcmp(a, "--sources")) {
            o->sources = val;
        } else if (!strcmp(a, "--out")) {
            o->out = val;
        } else if (!strcmp(a, "--format")) {
            if (strcmp(val, "f32") && strcmp(val, "csv"))
                return cli_usage_error("--format: '%s' is not f32 or csv", val);
            o->format = val;
        } else if (!strcmp(a, "--method")) {
            if (gm_geodesic_method_parse(val, &o->params.method) != 0)
                return cli_usage_error("--method: '%s' is not fmm or heat", val);
        } else if (!strcmp(a, "--heat-time")) {
            if (cli_parse_real(a, val, 0.0, 0, &o->params.heat_time) != 0)
                return CLI_EXIT_USAGE;
        } else {
            long t;
            /* the bound of `geomask run` and the daemon (gm_params_check) */
            if (cli_parse_long(a, val, 0, 256, "(0 = every core)", &t) != 0)
                return CLI_EXIT_USAGE;
            o->params.threads = (int)t;
        }
    }
    if (!o->mesh || !o->sources || !o->out)
        return cli_usage_error("geodesics: --mesh, --sources and --out are required");
    return 0;
}

int cmd_geodesics(int argc, char **argv)
{
    opts o;
    int rc = parse_options(argc, argv, &o);
    if (rc)
        return rc < 0 ? CLI_EXIT_OK : rc;
    int64_t *src_v = NULL;
    long k = parse_sources(o.sources, &src_v);
    if (k < 0)
        return CLI_EXIT_USAGE;
    /* before any work: a bad --out should not cost the computation */
    if ((rc = cli_check_output_file("--out", o.out))) {
        free(src_v);
        return rc;
    }
    size_t size;
    unsigned char *data = cli_read_file(o.mesh, &size);
    if (!data) {
        free(src_v);
        return CLI_EXIT_INPUT;
    }
    cli_progress bar;
    cli_progress_init(&bar);
    if (o.quiet)
        bar.enabled = 0;
    gm_progress pr = cli_progress_engine(&bar);
    gm_error err;
    gm_error_clear(&err);
    gm_mesh *mesh = NULL;
    gm_geosurface *s = NULL;
    float *d = NULL;
    gm_geosource *src = calloc((size_t)k, sizeof *src);
    double t0 = now(), t1 = t0, t2 = t0, t3 = t0;
    gm_status st = src ? GM_OK : GM_E_NOMEM;
    char what[1100] = "memory";
    if (st == GM_OK) {
        snprintf(what, sizeof what, "mesh %s", o.mesh); /* as `run` names it */
        st = gm_mesh_parse(data, size, NULL, &mesh, &err);
    }
    free(data);
    if (st == GM_OK) {
        snprintf(what, sizeof what, "geodesics");
        for (long i = 0; i < k; i++)
            src[i].vertex = src_v[i];
        t1 = now();
        st = gm_geosurface_from_mesh(mesh, &o.params, &s, &err);
    }
    if (st == GM_OK)
        st = gm_geosurface_prepare(s, GM_STAGE_GEODESICS_MESH, &pr, &err);
    t2 = now();
    size_t n = mesh ? gm_mesh_vertex_count(mesh) : 0;
    if (st == GM_OK && !(d = malloc((size_t)k * (n ? n : 1) * sizeof *d))) {
        st = GM_E_NOMEM;
        snprintf(err.msg, sizeof err.msg, "no memory for %ld distance fields", k);
    }
    if (st == GM_OK)
        st = gm_geodesics_compute(s, src, (size_t)k, d, GM_STAGE_GEODESICS_MESH, &pr, &err);
    t3 = now();
    cli_progress_done(&bar);
    if (st != GM_OK) {
        rc = cli_fail(what, st, &err);
    } else if ((!strcmp(o.format, "csv") ? write_csv(o.out, d, src_v, (size_t)k, n)
                                         : write_f32(o.out, d, (size_t)k * n)) != 0) {
        rc = CLI_EXIT_FAILED;
    } else {
        printf("mesh      %zu vertices, %zu triangles (parsed in %.3f s)\n", n,
               gm_mesh_triangle_count(mesh), t1 - t0);
        printf("method    %s\n", gm_geodesic_method_name(o.params.method));
        printf("prepare   %.4f s\n", t2 - t1);
        printf("compute   %.4f s for %ld sources (%.4f s per source)\n", t3 - t2, k,
               (t3 - t2) / (double)k);
        printf("total     %.4f s\n", t3 - t1);
        rc = CLI_EXIT_OK;
    }
    free(d);
    free(src);
    free(src_v);
    gm_geosurface_free(s);
    gm_mesh_free(mesh);
    return rc;
}
