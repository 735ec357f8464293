/*
 * The report describes the file a user gets (issue 8): textured.obj is written through the
 * pipeline's artifact writer, read back here (its vt lines and which faces carry them),
 * and SPEC section 3's uv measures — flipped, degenerate at the written precision,
 * conformal mean and p95, cracks — are recomputed from it with code of this file's own
 * and compared with report's `metrics`. Cases: a closed sphere whose far side the image
 * does not reach (untextured faces, the geodesic model), a cylinder (the isometric
 * model) and a quad wave sheet (polygons kept in the file).
 */
#include <stdio.h>

#include <geomask/pipeline.h>
#include <geomask/sink.h>

#include "harness.h"
#include "synth.h"

typedef struct files {
    gm_membuf obj;
    int other; /* other artifacts are discarded */
} files;

static int discard(void *user, const void *data, size_t size)
{
    (void)user, (void)data, (void)size;
    return 0;
}

static gm_status open_artifact(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)err;
    files *f = user;
    if (!strcmp(name, "textured.obj"))
        *sink = gm_membuf_sink(&f->obj);
    else
        *sink = (gm_sink){discard, NULL};
    return GM_OK;
}

static gm_status close_artifact(void *user, const char *name, int ok, gm_error *err)
{
    (void)user, (void)name, (void)err;
    return ok ? GM_OK : GM_E_CALLBACK;
}

typedef struct obj_uv {
    double *uv;        /* 2 per vertex */
    uint8_t *textured; /* per face: written with vt */
    size_t faces, vts;
} obj_uv;

/* The first vertex index of a face line "f a[/b] ..." (1-based in the file). */
static long first_index(const char *p)
{
    return strtol(p + 2, NULL, 10);
}

/* The vt lines (one per vertex) and which faces are written with /vt corners. The writer
 * groups faces by material, each group in input order, so the file's face lines are two
 * interleaved runs of the input faces: input face f is the head of one of them. */
static int read_obj(const char *text, const gm_mesh *m, obj_uv *o)
{
    size_t nv = gm_mesh_vertex_count(m), nf = gm_mesh_face_count(m);
    const uint32_t *off = gm_mesh_face_offsets(m), *idx = gm_mesh_face_indices(m);
    o->uv = calloc(2 * nv, sizeof *o->uv);
    o->textured = calloc(nf ? nf : 1, 1);
    const char **run[2];
    size_t n[2] = {0, 0}, at[2] = {0, 0};
    run[0] = malloc((nf ? nf : 1) * sizeof *run[0]);
    run[1] = malloc((nf ? nf : 1) * sizeof *run[1]);
    o->faces = o->vts = 0;
    for (const char *p = text; *p;) {
        const char *eol = strchr(p, '\n');
        size_t len = eol ? (size_t)(eol - p) : strlen(p);
        if (len > 3 && p[0] == 'v' && p[1] == 't' && p[2] == ' ' && o->vts < nv) {
            if (sscanf(p + 3, "%lf %lf", &o->uv[2 * o->vts], &o->uv[2 * o->vts + 1]) != 2)
                return -1;
            o->vts++;
        } else if (len > 2 && p[0] == 'f' && p[1] == ' ' && o->faces < nf) {
            int t = memchr(p, '/', len) != NULL;
            run[t][n[t]++] = p;
            o->faces++;
        }
        p += len + (eol ? 1 : 0);
    }
    int ok = o->vts == nv && o->faces == nf;
    for (size_t f = 0; ok && f < nf; f++) {
        long want = (long)idx[off[f]] + 1;
        int t = at[1] < n[1] && first_index(run[1][at[1]]) == want ? 1 : 0;
        if (!t && !(at[0] < n[0] && first_index(run[0][at[0]]) == want))
            ok = 0;
        at[t]++;
        o->textured[f] = (uint8_t)t;
    }
    free(run[0]), free(run[1]);
    return ok ? 0 : -1;
}

static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int cmpu(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

static double pct(const double *v, size_t n, double q)
{
    double pos = q / 100 * (double)(n - 1);
    size_t i = (size_t)pos;
    return i + 1 >= n ? v[n - 1] : v[i] + (pos - (double)i) * (v[i + 1] - v[i]);
}

typedef struct measures {
    size_t triangles;
    double flipped, degenerate, conformal_mean, conformal_p95, cracks;
} measures;

/* SPEC section 3 over the triangles of the faces written with vt, from the file's uv. */
static measures recompute(const gm_mesh *m, const obj_uv *o, int64_t w, int64_t h)
{
    measures r = {0, 0, 0, 0, 0, 0};
    size_t nt = gm_mesh_triangle_count(m), nv = gm_mesh_vertex_count(m);
    const uint32_t *t = gm_mesh_triangles(m), *tf = gm_mesh_triangle_faces(m);
    const double *x = gm_mesh_positions(m);
    double *px = malloc(2 * nv * sizeof *px), *ratio = malloc(nt * sizeof *ratio);
    for (size_t v = 0; v < nv; v++)
        px[2 * v] = o->uv[2 * v] * (double)w, px[2 * v + 1] = (1 - o->uv[2 * v + 1]) * (double)h;
    double delta = 1e-9 * (double)(w > h ? w : h);
    size_t pos = 0, neg = 0, degen = 0, nr = 0;
    uint64_t *edges = malloc(3 * nt * sizeof *edges);
    size_t ne = 0;
    for (size_t i = 0; i < nt; i++) {
        if (!o->textured[tf[i]])
            continue;
        r.triangles++;
        const uint32_t *c = t + 3 * i;
        const double *a = px + 2 * c[0], *b = px + 2 * c[1], *d = px + 2 * c[2];
        double ar = (b[0] - a[0]) * (d[1] - a[1]) - (b[1] - a[1]) * (d[0] - a[0]);
        double lmax = fmax(hypot(b[0] - a[0], b[1] - a[1]),
                           fmax(hypot(d[0] - b[0], d[1] - b[1]), hypot(a[0] - d[0], a[1] - d[1])));
        int dg = !(fabs(ar) > 2 * delta * lmax);
        degen += dg;
        if (!dg)
            pos += ar > 0, neg += ar < 0;
        for (int k = 0; k < 3; k++) {
            uint32_t p = c[k], q = c[(k + 1) % 3];
            edges[ne++] = p < q ? (uint64_t)p << 32 | q : (uint64_t)q << 32 | p;
        }
        if (dg)
            continue;
        /* σ1/σ2 of the map from the triangle's plane: Gram matrices of both edge pairs */
        const double *A = x + 3 * c[0], *B = x + 3 * c[1], *C = x + 3 * c[2];
        double e1[3] = {B[0] - A[0], B[1] - A[1], B[2] - A[2]},
               e2[3] = {C[0] - A[0], C[1] - A[1], C[2] - A[2]};
        double g11 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2];
        double g12 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
        double g22 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
        double u1[2] = {b[0] - a[0], b[1] - a[1]}, u2[2] = {d[0] - a[0], d[1] - a[1]};
        double h11 = u1[0] * u1[0] + u1[1] * u1[1], h12 = u1[0] * u2[0] + u1[1] * u2[1];
        double h22 = u2[0] * u2[0] + u2[1] * u2[1];
        /* the eigenvalues of G⁻¹H are σ1², σ2² */
        double dg3 = g11 * g22 - g12 * g12;
        if (!(dg3 > 0))
            continue;
        double tr = (g22 * h11 - 2 * g12 * h12 + g11 * h22) / dg3;
        double det = (h11 * h22 - h12 * h12) / dg3;
        double disc = sqrt(fmax(0, tr * tr - 4 * det));
        double l1 = 0.5 * (tr + disc), l2 = 0.5 * (tr - disc);
        if (l2 > 0)
            ratio[nr++] = sqrt(l1 / l2);
    }
    r.flipped = r.triangles ? (double)(pos >= neg ? neg : pos) / (double)r.triangles : NAN;
    r.degenerate = r.triangles ? (double)degen / (double)r.triangles : NAN;
    qsort(ratio, nr, sizeof *ratio, cmpd);
    double s = 0;
    for (size_t i = 0; i < nr; i++)
        s += ratio[i];
    r.conformal_mean = nr ? s / (double)nr : NAN;
    r.conformal_p95 = nr ? pct(ratio, nr, 95) : NAN;
    qsort(edges, ne, sizeof *edges, cmpu);
    size_t nu = 0;
    for (size_t i = 0; i < ne; i++)
        if (nu == 0 || edges[i] != edges[nu - 1])
            edges[nu++] = edges[i];
    double *q = malloc((nu ? nu : 1) * sizeof *q);
    size_t nq = 0;
    for (size_t i = 0; i < nu; i++) {
        size_t a = (size_t)(edges[i] >> 32), b = (size_t)(edges[i] & 0xffffffffu);
        double l3 = sqrt((x[3 * a] - x[3 * b]) * (x[3 * a] - x[3 * b]) +
                         (x[3 * a + 1] - x[3 * b + 1]) * (x[3 * a + 1] - x[3 * b + 1]) +
                         (x[3 * a + 2] - x[3 * b + 2]) * (x[3 * a + 2] - x[3 * b + 2]));
        if (l3 > 0)
            q[nq++] = hypot(px[2 * a] - px[2 * b], px[2 * a + 1] - px[2 * b + 1]) / l3;
    }
    qsort(q, nq, sizeof *q, cmpd);
    double med = nq ? pct(q, nq, 50) : NAN;
    size_t cracks = 0;
    for (size_t i = 0; i < nq; i++)
        cracks += q[i] > 4 * med;
    r.cracks = nq ? (double)cracks / (double)nq : NAN;
    free(px), free(ratio), free(edges), free(q);
    return r;
}

static int close_to(double a, double b)
{
    return (isnan(a) && isnan(b)) || fabs(a - b) <= 1e-9 * fmax(1, fabs(b));
}

static void check_case(gmt_synth_params p, const char *name, gm_model expect)
{
    gmt_synth c;
    if (gmt_synth_make(&p, &c) != 0) {
        CHECK(0);
        return;
    }
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = c.mesh, j.image = c.image, j.constraints = c.constraints, j.k = c.k;
    gm_params_init(&j.params);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    files f;
    memset(&f, 0, sizeof f);
    gm_artifact_writer w = {&f, open_artifact, close_artifact, 0};
    if (r)
        CHECK_OK(gm_pipeline_write(r, &j, &w, NULL, &e), &e);
    obj_uv o = {NULL, NULL, 0, 0};
    if (r && f.obj.data) {
        char *text = malloc(f.obj.size + 1);
        memcpy(text, f.obj.data, f.obj.size);
        text[f.obj.size] = 0;
        CHECK(read_obj(text, c.mesh, &o) == 0);
        free(text);
        const gm_result_info *in = gm_result_info_get(r);
        const gm_metrics *m = &in->metrics;
        measures got = recompute(c.mesh, &o, c.width, c.height);
        size_t untextured = 0;
        for (size_t q = 0; q < gm_mesh_face_count(c.mesh); q++)
            untextured += !o.textured[q];
        fprintf(stderr,
                "%-10s %-9s: file %zu triangles (%zu faces untextured), flipped %.5f degenerate "
                "%.5f conformal %.4f / %.4f cracks %.5f; report %lld, %.5f %.5f %.4f / %.4f "
                "%.5f\n",
                name, gm_model_name(in->model), got.triangles, untextured, got.flipped,
                got.degenerate, got.conformal_mean, got.conformal_p95, got.cracks,
                (long long)m->triangles_measured, m->uv_flipped, m->uv_degenerate,
                m->conformal_mean, m->conformal_p95, m->cracks);
        CHECK_EQ_INT(in->model, expect);
        CHECK_EQ_INT((int64_t)got.triangles, m->triangles_measured);
        CHECK_EQ_INT((int64_t)untextured, in->untextured_faces);
        CHECK(close_to(got.flipped, m->uv_flipped));
        CHECK(close_to(got.degenerate, m->uv_degenerate));
        CHECK(fabs(got.conformal_mean - m->conformal_mean) <= 1e-6 * m->conformal_mean);
        CHECK(fabs(got.conformal_p95 - m->conformal_p95) <= 1e-6 * m->conformal_p95);
        CHECK(close_to(got.cracks, m->cracks));
    }
    free(o.uv), free(o.textured);
    gm_membuf_free(&f.obj);
    gm_result_free(r);
    gmt_synth_free(&c);
}

static void test_report_is_the_written_file(void)
{
    gmt_synth_params sphere = {GMT_SPHERE, 128, 0, 12, 0, 8, 0, 0};
    check_case(sphere, "sphere", GM_MODEL_GEODESIC);
    gmt_synth_params cyl = {GMT_CYLINDER, 128, 0, 12, 900, 8, 0, 120};
    check_case(cyl, "cylinder", GM_MODEL_ISOMETRIC);
    gmt_synth_params wave = {GMT_WAVE, 128, 1, 12, 900, 8, 0, 0};
    check_case(wave, "wave quads", GM_MODEL_ISOMETRIC);
}

GMT_MAIN(GMT_CASE(test_report_is_the_written_file))
