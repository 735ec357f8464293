/*
 * A point cloud's triangulation and statistics (mesh.h, "point cloud"): a kd-tree over the
 * points; one pass for the spacing, duplicates, the normals (given, or fitted) and the
 * components of the k-nearest-neighbour graph; one pass for each point's tangent-plane
 * Delaunay star (cloud_star.c); the stars merged into one oriented edge-manifold
 * triangulation (cloud_assemble.c). The point normals are then the given ones, or the
 * area-weighted normals of the oriented triangles (a fitted plane's normal for a point in
 * no triangle). Both passes run over the points on the available cores.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mesh/cloud_internal.h"

enum { KNN_GRAPH_K = 8, SPACING_K = 6 };

typedef struct pass {
    const double *pos;
    const double *given;
    size_t n;
    const gmi_kdtree *kd;
    double eps2;     /* squared distance under which two points coincide */
    double *normal;  /* 3 per point: tangent plane normals */
    double *nearest; /* per point: distance to the nearest other (distinct) point */
    double *spacing; /* per point: median distance to the SPACING_K nearest */
    uint8_t *dup;    /* per point: at the position of an earlier point */
    uint32_t *graph; /* KNN_GRAPH_K neighbours per point (UINT32_MAX: none) */
    /* stars */
    uint32_t *count; /* per point: star triangles */
    int threads;
} pass;

/* One thread's share: the points [lo, hi), and (stars) its pairs in order. */
typedef struct worker {
    pass *p;
    size_t lo, hi;
    int stars;
    uint32_t *ab;
    size_t n_ab, cap_ab; /* pairs */
    int failed;
} worker;

enum { MAX_THREADS = 16 };

static int valid_normal(const double *g, double *out)
{
    double l = sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    if (!isfinite(l) || !(l > 0))
        return 0;
    for (int a = 0; a < 3; a++)
        out[a] = g[a] / l;
    return 1;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Pass 1 for point i. */
static void survey(pass *p, size_t i, gmi_star_ws *ws)
{
    size_t k = GMI_MIN((size_t)GMI_CLOUD_K, p->n - 1);
    size_t got = gmi_kd_knn(p->kd, i, k, ws->idx, ws->d2);
    uint32_t keep[GMI_CLOUD_K];
    double dist[GMI_CLOUD_K];
    size_t m = 0;
    p->dup[i] = 0;
    for (size_t j = 0; j < got; j++) {
        if (ws->d2[j] <= p->eps2) {
            if (ws->idx[j] < i)
                p->dup[i] = 1;
            continue;
        }
        keep[m] = ws->idx[j];
        dist[m++] = sqrt(ws->d2[j]);
    }
    p->nearest[i] = m ? dist[0] : GMI_INF;
    size_t s = GMI_MIN(m, (size_t)SPACING_K);
    p->spacing[i] = s ? dist[(s - 1) / 2] : GMI_INF;
    for (size_t j = 0; j < KNN_GRAPH_K; j++)
        p->graph[KNN_GRAPH_K * i + j] = j < m ? keep[j] : UINT32_MAX;
    if (!p->given || !valid_normal(p->given + 3 * i, p->normal + 3 * i))
        gmi_cloud_pca_normal(p->pos, i, keep, GMI_MIN(m, (size_t)GMI_CLOUD_K_PCA),
                             p->normal + 3 * i);
}

static int reserve(worker *w, size_t pairs)
{
    if (w->n_ab + pairs <= w->cap_ab)
        return 1;
    size_t c = GMI_MAX(2 * w->cap_ab, w->n_ab + pairs);
    c = GMI_MAX(c, (size_t)1024);
    uint32_t *a = gmi_realloc(w->ab, c * 2 * sizeof *a);
    if (!a)
        return 0;
    w->ab = a;
    w->cap_ab = c;
    return 1;
}

static void *run_worker(void *arg)
{
    worker *w = arg;
    pass *p = w->p;
    gmi_star_ws *ws = gmi_malloc(sizeof *ws);
    if (!ws) {
        w->failed = 1;
        return NULL;
    }
    for (size_t i = w->lo; i < w->hi; i++) {
        if (!w->stars) {
            survey(p, i, ws);
            continue;
        }
        p->count[i] = 0;
        if (p->dup[i] || !isfinite(p->spacing[i]))
            continue;
        if (!reserve(w, GMI_CLOUD_K_MAX)) {
            w->failed = 1;
            break;
        }
        p->count[i] =
            (uint32_t)gmi_cloud_star(p->kd, p->pos, p->n, i, p->normal + 3 * i, p->spacing[i],
                                     p->dup, ws, w->ab + 2 * w->n_ab, GMI_CLOUD_K_MAX);
        w->n_ab += p->count[i];
    }
    gmi_free(ws);
    return NULL;
}

/* Run one pass over the points in p->threads blocks (on threads where they start);
 * nonzero when a worker ran out of memory. */
static int run_pass(pass *p, worker *w, int stars)
{
    pthread_t th[MAX_THREADS];
    int started[MAX_THREADS] = {0};
    for (int t = 0; t < p->threads; t++) {
        w[t].p = p;
        w[t].stars = stars;
        w[t].lo = p->n * (size_t)t / (size_t)p->threads;
        w[t].hi = p->n * (size_t)(t + 1) / (size_t)p->threads;
    }
    for (int t = 1; t < p->threads; t++)
        started[t] = pthread_create(&th[t], NULL, run_worker, &w[t]) == 0;
    run_worker(&w[0]);
    for (int t = 1; t < p->threads; t++)
        if (started[t])
            pthread_join(th[t], NULL);
        else
            run_worker(&w[t]); /* a thread that could not start: its share here */
    int failed = 0;
    for (int t = 0; t < p->threads; t++)
        failed |= w[t].failed;
    return failed;
}

static uint32_t find(uint32_t *par, uint32_t x)
{
    while (par[x] != x) {
        par[x] = par[par[x]];
        x = par[x];
    }
    return x;
}

/* Components of the symmetric k-NN graph over the distinct points, spacing statistics. */
static gm_status statistics(const pass *p, gm_cloud_summary *s, gm_error *err)
{
    size_t n = p->n;
    uint32_t *par = gmi_malloc_array(n ? n : 1, sizeof *par);
    double *d = gmi_malloc_array(n ? n : 1, sizeof *d);
    if (!par || !d) {
        gmi_free(par);
        gmi_free(d);
        return gmi_error_nomem(err, "point cloud statistics");
    }
    for (size_t i = 0; i < n; i++)
        par[i] = (uint32_t)i;
    for (size_t i = 0; i < n; i++)
        for (int j = 0; j < KNN_GRAPH_K && !p->dup[i]; j++) {
            uint32_t u = p->graph[KNN_GRAPH_K * i + (size_t)j];
            if (u == UINT32_MAX || p->dup[u])
                continue;
            uint32_t a = find(par, (uint32_t)i), b = find(par, u);
            if (a != b)
                par[a < b ? b : a] = a < b ? a : b;
        }
    uint32_t *size = (uint32_t *)d; /* reused below for the spacing */
    memset(size, 0, n * sizeof *size);
    s->knn_k = KNN_GRAPH_K;
    for (size_t i = 0; i < n; i++) {
        if (p->dup[i])
            continue;
        uint32_t r = find(par, (uint32_t)i);
        s->knn_components += r == i;
        size[r]++;
    }
    for (size_t i = 0; i < n; i++)
        s->knn_largest = GMI_MAX(s->knn_largest, (int64_t)size[i]);
    size_t m = 0;
    double sum = 0;
    for (size_t i = 0; i < n; i++)
        if (!p->dup[i] && isfinite(p->nearest[i])) {
            d[m++] = p->nearest[i];
            sum += p->nearest[i];
        }
    if (m) {
        qsort(d, m, sizeof *d, cmp_d);
        s->spacing_min = d[0];
        s->spacing_max = d[m - 1];
        s->spacing_median = d[(m - 1) / 2];
        s->spacing_p95 = d[(size_t)floor(0.95 * (double)(m - 1))];
        s->spacing_mean = sum / (double)m;
    }
    gmi_free(par);
    gmi_free(d);
    return GM_OK;
}

/* Point normals from the oriented triangles (area-weighted), or the given ones. */
static void point_normals(const pass *p, const uint32_t *tri, size_t nt, double *out)
{
    size_t n = p->n;
    gmi_vertex_normal_sums(p->pos, n, tri, nt, out);
    for (size_t i = 0; i < n; i++) {
        double g[3];
        if (p->given && valid_normal(p->given + 3 * i, g)) {
            memcpy(out + 3 * i, g, sizeof g);
            continue;
        }
        if (!valid_normal(out + 3 * i, out + 3 * i))
            memcpy(out + 3 * i, p->normal + 3 * i, 3 * sizeof *out);
    }
}

static int threads_for(size_t n)
{
    long c = sysconf(_SC_NPROCESSORS_ONLN);
    int t = c > 0 ? (int)GMI_MIN(c, (long)MAX_THREADS) : 1;
    return n < 20000 ? 1 : t;
}

gm_status gmi_cloud_build(const double *pos, size_t n, const double *normals, gmi_cloud_result *out,
                          gm_error *err)
{
    memset(out, 0, sizeof *out);
    double t0 = gmi_now();
    double lo[3] = {GMI_INF, GMI_INF, GMI_INF}, hi[3] = {-GMI_INF, -GMI_INF, -GMI_INF};
    for (size_t i = 0; i < n; i++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], pos[3 * i + (size_t)a]);
            hi[a] = fmax(hi[a], pos[3 * i + (size_t)a]);
        }
    double diag2 = 0;
    for (int a = 0; a < 3 && n; a++)
        diag2 += (hi[a] - lo[a]) * (hi[a] - lo[a]);
    pass p = {0};
    p.pos = pos;
    p.given = normals;
    p.n = n;
    p.eps2 = 1e-20 * diag2; /* 1e-10 of the diagonal */
    p.threads = threads_for(n);
    gmi_kdtree *kd = NULL;
    gm_status st = gmi_kd_build(pos, n, &kd, err);
    p.kd = kd;
    uint32_t *star_off = NULL, *star_ab = NULL;
    worker w[MAX_THREADS];
    memset(w, 0, sizeof w);
    if (st == GM_OK) {
        p.normal = gmi_malloc_array(n, 3 * sizeof *p.normal);
        p.nearest = gmi_malloc_array(n, sizeof *p.nearest);
        p.spacing = gmi_malloc_array(n, sizeof *p.spacing);
        p.dup = gmi_malloc_array(n, 1);
        p.graph = gmi_malloc_array(n, KNN_GRAPH_K * sizeof *p.graph);
        p.count = gmi_malloc_array(n, sizeof *p.count);
        star_off = gmi_malloc_array(n + 1, sizeof *star_off);
        out->normals = gmi_malloc_array(n, 3 * sizeof *out->normals);
        if (!p.normal || !p.nearest || !p.spacing || !p.dup || !p.graph || !p.count || !star_off ||
            !out->normals)
            st = gmi_error_nomem(err, "point cloud triangulation");
    }
    if (st == GM_OK) {
        if (run_pass(&p, w, 0) || run_pass(&p, w, 1))
            st = gmi_error_nomem(err, "point cloud triangulation");
    }
    if (st == GM_OK)
        st = statistics(&p, &out->stats, err);
    if (st == GM_OK) {
        /* the blocks' pairs one after another, in point order */
        size_t total = 0;
        for (int t = 0; t < p.threads; t++)
            total += w[t].n_ab;
        star_ab = gmi_malloc_array(total ? 2 * total : 2, sizeof *star_ab);
        if (!star_ab)
            st = gmi_error_nomem(err, "point cloud triangulation");
        size_t at = 0;
        for (int t = 0; t < p.threads && st == GM_OK; t++) {
            if (w[t].n_ab)
                memcpy(star_ab + 2 * at, w[t].ab, 2 * w[t].n_ab * sizeof *star_ab);
            at += w[t].n_ab;
        }
        star_off[0] = 0;
        for (size_t i = 0; i < n; i++)
            star_off[i + 1] = star_off[i] + p.count[i];
    }
    if (st == GM_OK) {
        st = gmi_cloud_assemble(pos, n, p.normal, normals != NULL, star_off, star_ab, &out->tri,
                                &out->nt, err);
    }
    if (st == GM_OK) {
        point_normals(&p, out->tri, out->nt, out->normals);
        gm_cloud_summary *s = &out->stats;
        s->normals_given = normals != NULL;
        uint8_t *used = p.dup; /* reused: dup is counted first */
        for (size_t i = 0; i < n; i++)
            s->duplicates += p.dup[i];
        memset(used, 0, n);
        for (size_t x = 0; x < 3 * out->nt; x++)
            used[out->tri[x]] = 1;
        for (size_t i = 0; i < n; i++)
            s->isolated += !used[i];
        s->seconds = gmi_now() - t0;
    }
    gmi_kd_free(kd);
    gmi_free(p.normal);
    gmi_free(p.nearest);
    gmi_free(p.spacing);
    gmi_free(p.dup);
    gmi_free(p.graph);
    gmi_free(p.count);
    for (int t = 0; t < MAX_THREADS; t++)
        gmi_free(w[t].ab);
    gmi_free(star_ab);
    gmi_free(star_off);
    if (st != GM_OK) {
        gmi_free(out->tri);
        gmi_free(out->normals);
        memset(out, 0, sizeof *out);
    }
    return st;
}
