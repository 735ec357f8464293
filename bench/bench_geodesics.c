/*
 * Geodesic distances (SPEC section 2, step 2): speed and accuracy of both methods.
 *
 *   bench_geodesics [--quick] [--case igea|nefertiti|grid512|grid2048] [--threads N]
 *                   [--heat-2048]
 *
 * Cases: igea_33k with the 26 constraint vertices of igea_33k-512x512-k26.json,
 * nefertiti_subdiv_200k with the 24 of nefertiti_200k-256x256-k24.json, and 512² / 2048²
 * grids of a smooth deformed sheet with 26 fractional pixel sources. Each (case, method)
 * runs in a child process so that its peak RSS is its own. Prints, per method: prepare
 * seconds, seconds per source, total, peak RSS. The heat method on 2048² needs about 11 GB
 * (three factorizations of 4.2M unknowns) and runs only with --heat-2048.
 *
 * Accuracy on the meshes: against fast marching on the same polyhedral surface after 1:4
 * midpoint subdivision (two rounds for igea, 16× the triangles; one for nefertiti), where
 * every new vertex is flat and the tracked sources unfold exactly, so the result approaches
 * the exact polyhedral distance of CGAL's reference (a Steiner-point graph agreed to 0.3 %
 * during development). Mean and max relative error over all vertices but each source's
 * 1-ring. On the deformed sheet, heat against fmm (no closed form).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include <geomask/geodesics.h>
#include <geomask/mesh.h>

#include "geodesics_internal.h"
#include "util.h"

/* ------------------------------------------------------------------ inputs */

static unsigned char *read_all(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *b = malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) {
        free(b);
        b = NULL;
    }
    fclose(f);
    if (b) {
        b[n] = 0;
        *size = (size_t)n;
    }
    return b;
}

/* A minimal OBJ reader (v and f records) for when gm_mesh_parse is not available. */
static gm_mesh *obj_adhoc(const char *text)
{
    size_t nv = 0, cv = 1024, nf = 0, cf = 1024, ni = 0, ci = 4096;
    double *pos = malloc(cv * 3 * sizeof *pos);
    uint32_t *off = malloc((cf + 1) * sizeof *off), *idx = malloc(ci * sizeof *idx);
    off[0] = 0;
    for (const char *p = text; *p;) {
        if (p[0] == 'v' && p[1] == ' ') {
            if (nv == cv)
                pos = realloc(pos, (cv *= 2) * 3 * sizeof *pos);
            char *e;
            pos[3 * nv] = strtod(p + 2, &e);
            pos[3 * nv + 1] = strtod(e, &e);
            pos[3 * nv + 2] = strtod(e, &e);
            nv++;
        } else if (p[0] == 'f' && p[1] == ' ') {
            const char *q = p + 2;
            for (;;) {
                while (*q == ' ' || *q == '\t')
                    q++;
                if (*q == '\n' || *q == '\r' || !*q)
                    break;
                char *e;
                long v = strtol(q, &e, 10);
                if (e == q)
                    break;
                if (ni == ci)
                    idx = realloc(idx, (ci *= 2) * sizeof *idx);
                idx[ni++] = (uint32_t)(v < 0 ? (long)nv + v : v - 1);
                q = e;
                while (*q && *q != ' ' && *q != '\t' && *q != '\n' && *q != '\r')
                    q++;
            }
            if (nf == cf)
                off = realloc(off, ((cf *= 2) + 1) * sizeof *off);
            off[++nf] = (uint32_t)ni;
        }
        while (*p && *p != '\n')
            p++;
        if (*p)
            p++;
    }
    gm_mesh *m = NULL;
    gm_error err;
    if (gm_mesh_create(pos, nv, off, idx, nf, &m, &err) != GM_OK)
        fprintf(stderr, "obj: %s\n", err.msg);
    free(pos);
    free(off);
    free(idx);
    return m;
}

static gm_mesh *load_mesh(const char *rel)
{
    const char *path = bench_shared(rel);
    size_t size;
    unsigned char *b = path ? read_all(path, &size) : NULL;
    if (!b)
        return NULL;
    gm_mesh *m = NULL;
    if (gm_mesh_parse(b, size, NULL, &m, NULL) != GM_OK)
        m = obj_adhoc((const char *)b);
    free(b);
    return m;
}

/* The "vertex" numbers of a constraints file, in order (a tiny scan, not a JSON parser). */
static size_t constraint_vertices(const char *rel, int64_t *out, size_t max)
{
    const char *path = bench_shared(rel);
    size_t size, k = 0;
    unsigned char *b = path ? read_all(path, &size) : NULL;
    if (!b)
        return 0;
    for (const char *p = (const char *)b; (p = strstr(p, "\"vertex\"")) && k < max;) {
        p = strchr(p, ':');
        if (!p)
            break;
        out[k++] = strtoll(p + 1, NULL, 10);
    }
    free(b);
    return k;
}

/* A smooth deformed sheet in pixel units: two bumps across, one along. */
static double *sheet(int64_t w, int64_t h)
{
    double *xyz = malloc((size_t)(w * h) * 3 * sizeof *xyz);
    const double pi = 3.14159265358979323846;
    for (int64_t j = 0; j < h; j++)
        for (int64_t i = 0; i < w; i++) {
            double *p = xyz + 3 * (j * w + i), u = (double)i / (double)w, v = (double)j / (double)h;
            p[0] = (double)i + 0.02 * (double)w * sin(2 * pi * v);
            p[1] = (double)j;
            p[2] = 0.08 * (double)w * sin(3 * pi * u) * cos(pi * v);
        }
    return xyz;
}

static void grid_sources(int64_t w, int64_t h, size_t k, gm_geosource *src)
{
    unsigned long r = 7;
    for (size_t i = 0; i < k; i++) {
        r = r * 6364136223846793005UL + 1442695040888963407UL;
        double a = (double)(r >> 11) / 9007199254740992.0;
        r = r * 6364136223846793005UL + 1442695040888963407UL;
        double b = (double)(r >> 11) / 9007199254740992.0;
        src[i] = (gm_geosource){.x = 0.5 + a * (double)(w - 1), .y = 0.5 + b * (double)(h - 1)};
    }
}

/* ------------------------------------------------------------------ one timed run */

typedef struct bench_case {
    const char *name;
    const char *mesh; /* shared mesh, or NULL for a grid */
    const char *constraints;
    int64_t grid; /* grid side */
    size_t k;
} bench_case;

static const bench_case CASES[] = {
    {"igea", "meshes/igea_33k.obj", "constraints/igea_33k-512x512-k26.json", 0, 26},
    {"nefertiti", "meshes/nefertiti_subdiv_200k.obj", "constraints/nefertiti_200k-256x256-k24.json",
     0, 24},
    {"grid512", NULL, NULL, 512, 26},
    {"grid2048", NULL, NULL, 2048, 26},
};

static gm_status make_surface(const bench_case *c, const gm_geodesic_params *p, gm_geosurface **s,
                              gm_geosource *src, size_t *k, size_t *points)
{
    gm_error err;
    gm_status st;
    if (c->mesh) {
        gm_mesh *m = load_mesh(c->mesh);
        int64_t v[64];
        *k = constraint_vertices(c->constraints, v, 64);
        if (!m || *k == 0)
            return GM_E_PARSE;
        for (size_t i = 0; i < *k; i++)
            src[i] = (gm_geosource){.vertex = v[i]};
        st = gm_geosurface_from_mesh(m, p, s, &err);
        gm_mesh_free(m);
    } else {
        double *xyz = sheet(c->grid, c->grid);
        *k = c->k;
        grid_sources(c->grid, c->grid, *k, src);
        st = gm_geosurface_from_grid(c->grid, c->grid, xyz, p, s, &err);
        free(xyz);
    }
    if (st != GM_OK)
        fprintf(stderr, "%s: %s\n", c->name, err.msg);
    *points = st == GM_OK ? gm_geosurface_point_count(*s) : 0;
    return st;
}

static int timed_run(const bench_case *c, gm_geodesic_method method, int threads)
{
    gm_geodesic_params p = {.method = method, .threads = threads};
    gm_geosurface *s = NULL;
    gm_geosource src[64];
    size_t k, n;
    if (make_surface(c, &p, &s, src, &k, &n) != GM_OK)
        return 1;
    gm_error err;
    double rss0 = bench_peak_rss_mib(), t0 = bench_now();
    if (gm_geosurface_prepare(s, GM_STAGE_GEODESICS_MESH, NULL, &err) != GM_OK) {
        fprintf(stderr, "%s: prepare: %s\n", c->name, err.msg);
        return 1;
    }
    double t1 = bench_now();
    float *out = malloc(k * n * sizeof *out);
    gmi_geo_stats st;
    if (!out || gmi_geodesics_compute_ex(s, src, k, out, GM_STAGE_GEODESICS_MESH, NULL, &st,
                                         &err) != GM_OK) {
        fprintf(stderr, "%s: compute: %s\n", c->name, err.msg);
        return 1;
    }
    double t2 = bench_now();
    printf("%-10s %-5s %9zu %3zu %9.3f %9.4f %9.3f %8.0f %8.0f\n", c->name,
           gm_geodesic_method_name(method), n, k, t1 - t0, (t2 - t1) / (double)k, t2 - t0,
           bench_peak_rss_mib(), bench_peak_rss_mib() - rss0);
    if (method == GM_GEODESICS_HEAT)
        printf("%-10s       t = %.4g (h = %.4g), %zu flips to intrinsic Delaunay, zero-gradient "
               "triangles %ld, u<=0 %ld, surface %.0f MiB\n",
               c->name, st.heat_t, s->mean_edge, s->heat->flips, st.zero_gradient, st.nonpositive_u,
               (double)gm_geosurface_bytes(s) / 1048576.0);
    fflush(stdout);
    free(out);
    gm_geosurface_free(s);
    return 0;
}

/* ------------------------------------------------------------------ accuracy */

/* `rounds` rounds of 1:4 midpoint subdivision of a triangle mesh; the first nv vertices
 * keep their indices. */
static gm_mesh *subdivide(const gm_mesh *m, int rounds)
{
    size_t nv = gm_mesh_vertex_count(m), nt = gm_mesh_triangle_count(m);
    double *pos = malloc(3 * nv * sizeof *pos);
    memcpy(pos, gm_mesh_positions(m), 3 * nv * sizeof *pos);
    uint32_t *tri = malloc(3 * nt * sizeof *tri);
    memcpy(tri, gm_mesh_triangles(m), 3 * nt * sizeof *tri);
    for (int round = 0; round < rounds; round++) {
        /* midpoints keyed by edge in an open-addressing table */
        size_t cap = 1;
        while (cap < 4 * 3 * nt)
            cap *= 2;
        uint64_t *key = malloc(cap * sizeof *key);
        uint32_t *val = malloc(cap * sizeof *val);
        memset(key, 0xff, cap * sizeof *key);
        size_t nv2 = nv;
        pos = realloc(pos, 3 * (nv + 3 * nt) * sizeof *pos);
        uint32_t *t2 = malloc(12 * nt * sizeof *t2);
        for (size_t t = 0; t < nt; t++) {
            uint32_t mid[3];
            for (int e = 0; e < 3; e++) {
                uint32_t a = tri[3 * t + e], b = tri[3 * t + (e + 1) % 3];
                uint64_t kk = a < b ? ((uint64_t)a << 32 | b) : ((uint64_t)b << 32 | a);
                size_t hsh = (size_t)((kk * 0x9E3779B97F4A7C15ULL) >> 20) & (cap - 1);
                while (key[hsh] != UINT64_MAX && key[hsh] != kk)
                    hsh = (hsh + 1) & (cap - 1);
                if (key[hsh] != kk) {
                    key[hsh] = kk;
                    val[hsh] = (uint32_t)nv2;
                    for (int d = 0; d < 3; d++)
                        pos[3 * nv2 + d] = 0.5 * (pos[3 * a + d] + pos[3 * b + d]);
                    nv2++;
                }
                mid[e] = val[hsh];
            }
            uint32_t a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
            uint32_t q[12] = {a,      mid[0], mid[2], mid[0], b,      mid[1],
                              mid[2], mid[1], c,      mid[0], mid[1], mid[2]};
            memcpy(t2 + 12 * t, q, sizeof q);
        }
        free(key);
        free(val);
        free(tri);
        tri = t2;
        nv = nv2;
        nt *= 4;
    }
    uint32_t *off = malloc((nt + 1) * sizeof *off);
    for (size_t t = 0; t <= nt; t++)
        off[t] = (uint32_t)(3 * t);
    gm_mesh *out = NULL;
    gm_mesh_create(pos, nv, off, tri, nt, &out, NULL);
    free(pos);
    free(tri);
    free(off);
    return out;
}

static void accuracy_mesh(const bench_case *c, int rounds, int threads)
{
    gm_mesh *m = load_mesh(c->mesh);
    int64_t v[64];
    size_t k = constraint_vertices(c->constraints, v, 64);
    if (!m || !k) {
        printf("# %s accuracy: data not found\n", c->name);
        return;
    }
    size_t n = gm_mesh_vertex_count(m);
    gm_geosource src[64];
    for (size_t i = 0; i < k; i++)
        src[i] = (gm_geosource){.vertex = v[i]};
    double t0 = bench_now();
    gm_mesh *fine = subdivide(m, rounds);
    gm_geodesic_params pf = {.method = GM_GEODESICS_FMM, .threads = threads};
    gm_geosurface *sf = NULL;
    size_t nf = gm_mesh_vertex_count(fine);
    float *ref = malloc(k * nf * sizeof *ref);
    gm_geosurface_from_mesh(fine, &pf, &sf, NULL);
    gm_geodesics_compute(sf, src, k, ref, GM_STAGE_GEODESICS_MESH, NULL, NULL);
    printf("# %s reference: fmm on the %dx subdivided mesh (%zu vertices), %.2f s\n", c->name,
           1 << (2 * rounds), nf, bench_now() - t0);
    /* 1-rings of the sources, excluded (the heat method's error there is of its own kind) */
    uint8_t *ring = calloc(k * n, 1);
    const uint32_t *tri = gm_mesh_triangles(m);
    for (size_t t = 0; t < gm_mesh_triangle_count(m); t++)
        for (size_t i = 0; i < k; i++)
            for (int a = 0; a < 3; a++)
                if (tri[3 * t + a] == (uint32_t)v[i])
                    for (int b = 0; b < 3; b++)
                        ring[i * n + tri[3 * t + b]] = 1;
    for (int method = 0; method < 2; method++) {
        gm_geodesic_params p = {.method = (gm_geodesic_method)method, .threads = threads};
        gm_geosurface *s = NULL;
        float *out = malloc(k * n * sizeof *out);
        gm_geosurface_from_mesh(m, &p, &s, NULL);
        gm_geodesics_compute(s, src, k, out, GM_STAGE_GEODESICS_MESH, NULL, NULL);
        double sum = 0.0, mx = 0.0, sum1 = 0.0;
        long cnt = 0, cnt1 = 0;
        for (size_t i = 0; i < k; i++)
            for (size_t u = 0; u < n; u++) {
                double r = ref[i * nf + u], e = fabs(out[i * n + u] - r) / r;
                if (!(r > 0.0) || !isfinite(r))
                    continue;
                sum1 += e;
                cnt1++;
                if (ring[i * n + u])
                    continue;
                sum += e;
                cnt++;
                mx = e > mx ? e : mx;
            }
        printf("# %s accuracy %-4s: mean relative error %.3f %% (%.3f %% with the 1-rings), "
               "max %.2f %%\n",
               c->name, gm_geodesic_method_name(p.method), 100 * sum / (double)cnt,
               100 * sum1 / (double)cnt1, 100 * mx);
        free(out);
        gm_geosurface_free(s);
    }
    free(ring);
    free(ref);
    gm_geosurface_free(sf);
    gm_mesh_free(fine);
    gm_mesh_free(m);
}

/* Heat against fmm on the deformed 512² sheet. */
static void consistency_sheet(int threads)
{
    const bench_case *c = &CASES[2];
    float *f[2] = {NULL, NULL};
    size_t n = 0, k = 0;
    for (int method = 0; method < 2; method++) {
        gm_geodesic_params p = {.method = (gm_geodesic_method)method, .threads = threads};
        gm_geosurface *s;
        gm_geosource src[64];
        if (make_surface(c, &p, &s, src, &k, &n) != GM_OK)
            return;
        f[method] = malloc(k * n * sizeof *f[method]);
        gm_geodesics_compute(s, src, k, f[method], GM_STAGE_GEODESICS_IMAGE, NULL, NULL);
        gm_geosurface_free(s);
    }
    double sum = 0.0, mx = 0.0;
    long cnt = 0;
    for (size_t i = 0; i < k * n; i++) {
        double r = f[1][i], e = fabs(f[0][i] - r);
        if (!(r > 2.0))
            continue;
        sum += e / r;
        cnt++;
        mx = e > mx ? e : mx;
    }
    printf("# sheet 512 heat vs fmm: mean relative difference %.3f %%, max %.2f px\n",
           100 * sum / (double)cnt, mx);
    free(f[0]);
    free(f[1]);
}

int main(int argc, char **argv)
{
    bench_header("geodesics", argc, argv);
    fflush(stdout);
    int quick = 0, threads = 0, heat2048 = 0;
    const char *only = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--quick"))
            quick = 1;
        else if (!strcmp(argv[i], "--case") && i + 1 < argc)
            only = argv[++i];
        else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
            threads = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--heat-2048"))
            heat2048 = 1;
    }
    printf("%-10s %-5s %9s %3s %9s %9s %9s %8s %8s\n", "case", "meth", "points", "k", "prepare",
           "s/source", "total", "peakMiB", "+MiB");
    for (size_t ci = 0; ci < sizeof CASES / sizeof CASES[0]; ci++) {
        const bench_case *c = &CASES[ci];
        if ((only && strcmp(only, c->name)) || (quick && (c->grid > 1024 || ci == 1)))
            continue;
        for (int method = 1; method >= 0; method--) {
            if (method == GM_GEODESICS_HEAT && c->grid > 1024 && !heat2048) {
                printf("%-10s heat  (skipped: about 11 GB; --heat-2048 runs it)\n", c->name);
                continue;
            }
            fflush(stdout);
            pid_t pid = fork();
            if (pid == 0)
                _exit(timed_run(c, (gm_geodesic_method)method, threads));
            int status;
            waitpid(pid, &status, 0);
        }
    }
    if (!only || !strcmp(only, "igea"))
        accuracy_mesh(&CASES[0], 2, threads);
    if ((!only && !quick) || (only && !strcmp(only, "nefertiti")))
        accuracy_mesh(&CASES[1], 1, threads);
    if (!only || !strcmp(only, "grid512"))
        consistency_sheet(threads);
    return 0;
}
