/*
 * Kept state (gm_job.previous, SPEC section 2: "changing only ω or σ ... a re-run with
 * kept state redoes that step alone"). Each re-run is compared with a cold run of the
 * same job: with the direct solver bit for bit (the start is ignored, the restored stages
 * are copies of a run with the same inputs); with multigrid, whose warm start changes only
 * where it stops, the surfaces within KEPT_TOLERANCE_PX pixels of the cold ones. A change
 * to anything a stage before the final deformation reads skips nothing.
 */
#include <math.h>
#include <stdlib.h>

#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

/* multigrid stops when an iteration moves no node by more than 0.001 px: two runs from
 * different starts land within a few of those of the exact solution */
#define KEPT_TOLERANCE_PX 0.02
#define UV_TOLERANCE_PX   0.5

#define RESTORED                                                                                   \
    ((1u << GM_STAGE_DEFORM_INITIAL) | (1u << GM_STAGE_GEODESICS_MESH) |                           \
     (1u << GM_STAGE_GEODESICS_IMAGE) | (1u << GM_STAGE_MATCHING))

static gmt_synth make_case(int64_t size, size_t k, size_t points)
{
    gmt_synth c;
    gmt_synth_params p = {GMT_CYLINDER, size, 0, k, points, 4, 1, 120};
    CHECK(gmt_synth_make(&p, &c) == 0);
    return c;
}

static gm_job job_of(const gmt_synth *c, gm_solver solver)
{
    gm_job j = gmt_synth_job(c);
    j.params.solver = solver;
    return j;
}

static gm_result *run(const gm_job *j)
{
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(j, NULL, &r, &e), &e);
    return r;
}

/* Largest node distance between two surfaces, in pixels of the surface (world units per
 * grid step, from the cold surface's mean edge). */
static double surface_gap_px(const double *a, const double *b, int64_t w, int64_t h)
{
    double gap = 0, edge = 0;
    for (int64_t q = 0; q < w * h; q++) {
        const double *p = a + 3 * q, *s = b + 3 * q;
        gap = fmax(gap, sqrt((p[0] - s[0]) * (p[0] - s[0]) + (p[1] - s[1]) * (p[1] - s[1]) +
                             (p[2] - s[2]) * (p[2] - s[2])));
        if (q % w + 1 < w)
            edge += sqrt((b[3 * q + 3] - s[0]) * (b[3 * q + 3] - s[0]) +
                         (b[3 * q + 4] - s[1]) * (b[3 * q + 4] - s[1]) +
                         (b[3 * q + 5] - s[2]) * (b[3 * q + 5] - s[2]));
    }
    edge /= (double)((w - 1) * h);
    return gap / edge;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* uv distance (px) between two runs over the vertices both give uv: the 99th percentile;
 * *differ counts the vertices with uv in one run only. */
static double uv_p99_px(const gm_result *a, const gm_result *b, size_t nv, int64_t size,
                        size_t *differ)
{
    const double *ua = gm_result_uv(a), *ub = gm_result_uv(b);
    const uint8_t *sa = gm_result_uv_state(a), *sb = gm_result_uv_state(b);
    double *d = malloc((nv ? nv : 1) * sizeof *d);
    size_t n = 0;
    *differ = 0;
    if (!d)
        return NAN;
    for (size_t v = 0; v < nv; v++) {
        if (!sa[v] != !sb[v])
            ++*differ;
        else if (sa[v])
            d[n++] = (double)size * hypot(ua[2 * v] - ub[2 * v], ua[2 * v + 1] - ub[2 * v + 1]);
    }
    qsort(d, n, sizeof *d, cmp_double);
    double p = n ? d[(size_t)(0.99 * (double)(n - 1))] : 0;
    free(d);
    return p;
}

static int same_doubles(const double *a, const double *b, size_t n)
{
    return (a == NULL) == (b == NULL) && (!a || !memcmp(a, b, n * sizeof *a));
}

/* The per-vertex and per-face results of two runs agree exactly. */
static void check_same_texture(const gm_result *a, const gm_result *b, const gm_mesh *mesh)
{
    size_t nv = gm_mesh_vertex_count(mesh), nf = gm_mesh_face_count(mesh);
    CHECK(same_doubles(gm_result_uv(a), gm_result_uv(b), 2 * nv));
    CHECK(!memcmp(gm_result_uv_state(a), gm_result_uv_state(b), nv));
    CHECK(!memcmp(gm_result_face_textured(a), gm_result_face_textured(b), nf));
    /* NaN pixels compare by bits: the same computation made them */
    CHECK(same_doubles(gm_result_pixels(a), gm_result_pixels(b), 2 * nv));
    const gm_result_info *x = gm_result_info_get(a), *y = gm_result_info_get(b);
    CHECK_EQ_INT(x->matched, y->matched);
    CHECK_EQ_INT(x->k, y->k);
    CHECK_EQ_INT(x->model, y->model);
    CHECK_EQ_INT(x->uv_energy, y->uv_energy);
    CHECK_EQ_INT(x->n_pairs, y->n_pairs);
    CHECK_EQ_INT(x->n_warnings, y->n_warnings);
    CHECK_EQ_INT(x->metrics.triangles_measured, y->metrics.triangles_measured);
    CHECK(x->metrics.coverage == y->metrics.coverage);
    CHECK(x->metrics.uv_flipped == y->metrics.uv_flipped);
    CHECK(x->metrics.conformal_mean == y->metrics.conformal_mean);
}

/* ω alone, then σ alone: the four stages before deform_final are taken from the kept
 * result (reported begun and done, 0 s), the rest runs, and the result is a cold run's.
 * With the geodesic model the kept run also restores the uv energy that ran with the
 * matching (the similarity one; the cylinder's own model, isometric, runs the rigid one,
 * which is also the field's zero value and so cannot show a lost copy). */
static void omega_only(gm_solver solver, int64_t size, gm_model model)
{
    gmt_synth c = make_case(size, 10, 600);
    gm_job j = job_of(&c, solver);
    j.params.model = model;
    gm_result *first = run(&j);
    j.previous = first;
    j.params.omega = 3.0;
    gm_result *kept = run(&j);
    j.previous = NULL;
    gm_result *cold = run(&j);
    if (first && kept && cold) {
        const gm_result_info *in = gm_result_info_get(kept);
        CHECK_EQ_INT(in->stages_skipped, RESTORED);
        CHECK_EQ_INT(in->previous_used, 1);
        CHECK_EQ_INT(gm_result_info_get(cold)->stages_skipped, 0);
        for (int s = GM_STAGE_DEFORM_INITIAL; s <= GM_STAGE_MATCHING; s++)
            CHECK(in->seconds[s] == 0.0);
        CHECK(in->seconds[GM_STAGE_DEFORM_FINAL] > 0 && in->seconds[GM_STAGE_UV] > 0);
        CHECK_EQ_INT(in->cache_misses, 0); /* no mesh field was even looked up */
        CHECK_EQ_INT(in->uv_energy, model == GM_MODEL_GEODESIC ? GM_UV_SOLVE_ASAP
                                    : model == GM_MODEL_CAMERA ? GM_UV_SOLVE_NONE
                                                               : GM_UV_SOLVE_ARAP);
        check_same_texture(kept, cold, c.mesh);
        /* the initial surface is the first run's, made on the same inputs */
        CHECK(same_doubles(gm_result_initial(kept), gm_result_initial(cold),
                           3 * (size_t)size * (size_t)size));
        double gap = surface_gap_px(gm_result_surface(kept), gm_result_surface(cold), size, size);
        fprintf(stderr,
                "%s %lld²: ω-only final surface %.3g px from the cold run's (%d + %d it "
                "cold, %d warm)\n",
                gm_solver_name(gm_result_info_get(cold)->deform_final.solver), (long long)size, gap,
                gm_result_info_get(cold)->deform_initial.iterations,
                gm_result_info_get(cold)->deform_final.iterations, in->deform_final.iterations);
        if (solver == GM_SOLVER_DIRECT)
            CHECK(same_doubles(gm_result_surface(kept), gm_result_surface(cold),
                               3 * (size_t)size * (size_t)size));
        else
            CHECK_MSG(gap <= KEPT_TOLERANCE_PX, "gap %g px", gap);
        /* the final surface follows ω: it is not the first run's */
        CHECK(!same_doubles(gm_result_surface(kept), gm_result_surface(first),
                            3 * (size_t)size * (size_t)size));
        /* fit_mean reads the final surface: the same within the surface's tolerance */
        double fm = gm_result_info_get(cold)->metrics.fit_mean;
        CHECK_MSG(fabs(in->metrics.fit_mean - fm) <= (solver == GM_SOLVER_DIRECT ? 0 : 1e-2) * fm,
                  "fit_mean %g, cold %g", in->metrics.fit_mean, fm);
    }
    /* σ from the kept re-run (itself restored): still skipped */
    gm_result *sigma = NULL;
    if (kept) {
        j.previous = kept;
        j.params.sigma = 0.5;
        j.params.outputs = GM_OUTPUT_REPORT;
        sigma = run(&j);
        if (sigma)
            CHECK_EQ_INT(gm_result_info_get(sigma)->stages_skipped, RESTORED);
        if (sigma && cold)
            check_same_texture(sigma, cold, c.mesh);
    }
    gm_result_free(sigma);
    gm_result_free(cold);
    gm_result_free(kept);
    gm_result_free(first);
    gmt_synth_free(&c);
}

static void test_omega_only_direct(void)
{
    omega_only(GM_SOLVER_DIRECT, 48, GM_MODEL_AUTO);
}

static void test_omega_only_geodesic(void)
{
    omega_only(GM_SOLVER_DIRECT, 48, GM_MODEL_GEODESIC);
}

/* The camera model weighs each match by its facing (SPEC step 5): the restored camera must
 * give the kept run the cold run's weights, so the same surface bit for bit. */
static void test_omega_only_camera(void)
{
    omega_only(GM_SOLVER_DIRECT, 48, GM_MODEL_CAMERA);
}

static void test_omega_only_multigrid(void)
{
    omega_only(GM_SOLVER_MULTIGRID, 96, GM_MODEL_AUTO);
}

typedef enum change {
    CHANGE_CONSTRAINT,
    CHANGE_THRESHOLD,
    CHANGE_SMOOTHNESS,
    CHANGE_MODEL,
    CHANGE_UV_SOLVE,
    CHANGE_IMAGE,
    CHANGE_COUNT
} change;

static const char *change_name[CHANGE_COUNT] = {"constraint", "threshold", "smoothness",
                                                "model",      "uv_solve",  "image"};

/* Anything a stage before deform_final reads: nothing skipped, the warm starts used, and
 * the result a cold run's (exactly with the direct solver, within the tolerance with
 * multigrid, whose uv then follow surfaces that differ by that much). */
static void changed_input(gm_solver solver, int64_t size)
{
    gmt_synth c = make_case(size, 10, 600);
    gm_job j = job_of(&c, solver);
    j.params.omega = 2.0;
    gm_result *first = run(&j);
    /* the same size, one pixel's colour changed: another image (by its digest) */
    gm_image *other = NULL;
    gm_error e;
    size_t bytes = (size_t)(size * size * gm_image_channels(c.image));
    uint8_t *px = malloc(bytes);
    if (px) {
        memcpy(px, gm_image_pixels(c.image), bytes);
        px[0] ^= 0xff;
        CHECK_OK(gm_image_create(size, size, gm_image_channels(c.image), px, &other, &e), &e);
        free(px);
    }
    for (int ch = 0; ch < CHANGE_COUNT && first; ch++) {
        gm_job m = j;
        gm_constraint con[16];
        memcpy(con, c.constraints, c.k * sizeof *con);
        m.constraints = con;
        m.params.omega = 4.0; /* with ω: the change alone must stop the restore */
        switch ((change)ch) {
        case CHANGE_CONSTRAINT: {
            int64_t v = con[3].vertex + 1; /* a neighbour in the jittered grid, its true pixel */
            con[3] = (gm_constraint){v, c.truth[2 * v], c.truth[2 * v + 1]};
            break;
        }
        case CHANGE_THRESHOLD:
            m.params.threshold *= 0.5;
            break;
        case CHANGE_SMOOTHNESS:
            m.params.smoothness = GM_SMOOTHNESS_PAPER;
            break;
        case CHANGE_MODEL:
            m.params.model = GM_MODEL_GEODESIC;
            break;
        case CHANGE_UV_SOLVE:
            m.params.uv_solve = GM_UV_SOLVE_NONE;
            break;
        default:
            if (!other)
                continue;
            m.image = other;
            break;
        }
        m.previous = first;
        gm_result *kept = run(&m);
        m.previous = NULL;
        gm_result *cold = run(&m);
        if (kept && cold) {
            const gm_result_info *in = gm_result_info_get(kept);
            CHECK_MSG(in->stages_skipped == 0, "%s: skipped %#x", change_name[ch],
                      in->stages_skipped);
            CHECK_MSG(in->previous_used == 1, "%s", change_name[ch]);
            CHECK(in->seconds[GM_STAGE_DEFORM_INITIAL] > 0 && in->seconds[GM_STAGE_MATCHING] > 0);
            size_t nn = (size_t)size * (size_t)size;
            double gi =
                       surface_gap_px(gm_result_initial(kept), gm_result_initial(cold), size, size),
                   gf =
                       surface_gap_px(gm_result_surface(kept), gm_result_surface(cold), size, size);
            fprintf(stderr,
                    "%s %-10s: warm %d + %d it, cold %d + %d; surfaces %.2g / %.2g px apart\n",
                    gm_solver_name(in->deform_initial.solver), change_name[ch],
                    in->deform_initial.iterations, in->deform_final.iterations,
                    gm_result_info_get(cold)->deform_initial.iterations,
                    gm_result_info_get(cold)->deform_final.iterations, gi, gf);
            if (solver == GM_SOLVER_DIRECT) {
                CHECK(same_doubles(gm_result_initial(kept), gm_result_initial(cold), 3 * nn));
                CHECK(same_doubles(gm_result_surface(kept), gm_result_surface(cold), 3 * nn));
                check_same_texture(kept, cold, c.mesh);
            } else {
                /* the matching follows the initial surface: its argmin and threshold turn
                 * a surface within the tolerance into uv within UV_TOLERANCE_PX at p99, and
                 * a vertex on the threshold's edge may be matched in one run only */
                size_t nv = gm_mesh_vertex_count(c.mesh), differ = 0;
                double p99 = uv_p99_px(kept, cold, nv, size, &differ);
                fprintf(stderr,
                        "          uv p99 %.3g px, %zu of %zu vertices with uv in one only\n", p99,
                        differ, nv);
                CHECK_MSG(p99 <= UV_TOLERANCE_PX && differ <= nv / 100, "%s: uv p99 %g px, %zu",
                          change_name[ch], p99, differ);
                CHECK_MSG(gi <= KEPT_TOLERANCE_PX, "%s: initial %g px", change_name[ch], gi);
                CHECK(in->deform_initial.warm_start && in->deform_final.warm_start);
            }
        }
        gm_result_free(kept);
        gm_result_free(cold);
    }
    gm_image_free(other);
    gm_result_free(first);
    gmt_synth_free(&c);
}

static void test_changed_input_direct(void)
{
    changed_input(GM_SOLVER_DIRECT, 48);
}

static void test_changed_input_multigrid(void)
{
    changed_input(GM_SOLVER_MULTIGRID, 96);
}

/* A previous result from another mesh or another image size is not used at all; one from
 * an initial_only run only warm-starts. */
static void test_unrelated_previous_ignored(void)
{
    gmt_synth a = make_case(48, 8, 300), b = make_case(40, 8, 300), d = make_case(48, 8, 500);
    gm_job ja = job_of(&a, GM_SOLVER_AUTO), jb = job_of(&b, GM_SOLVER_AUTO);
    gm_result *ra = run(&ja);
    jb.previous = ra;
    gm_result *rb = run(&jb);
    gm_job jd = job_of(&d, GM_SOLVER_AUTO);
    jd.previous = ra;
    gm_result *rd = run(&jd);
    ja.initial_only = 1;
    gm_result *ri = run(&ja);
    ja.initial_only = 0;
    ja.previous = ri;
    gm_result *rw = run(&ja);
    if (rb)
        CHECK(gm_result_info_get(rb)->previous_used == 0 &&
              gm_result_info_get(rb)->stages_skipped == 0);
    if (rd)
        CHECK(gm_result_info_get(rd)->previous_used == 0 &&
              gm_result_info_get(rd)->stages_skipped == 0);
    if (rw)
        CHECK(gm_result_info_get(rw)->previous_used == 1 &&
              gm_result_info_get(rw)->stages_skipped == 0);
    /* the mesh summary (the report's diag and warnings) is taken from a previous result on
     * the same mesh only: each run's diag is its own mesh's */
    const gmt_synth *cs[3] = {&b, &d, &a};
    const gm_result *rs[3] = {rb, rd, rw};
    for (int i = 0; i < 3; i++) {
        gm_mesh_summary sm;
        CHECK(gm_mesh_summarize(cs[i]->mesh, &sm, NULL) == GM_OK);
        if (rs[i])
            CHECK_MSG(gm_result_info_get(rs[i])->diag == sm.diagonal,
                      "run %d: diag %.17g, its mesh's %.17g", i, gm_result_info_get(rs[i])->diag,
                      sm.diagonal);
    }
    CHECK(ra && rd && gm_result_info_get(ra)->diag != gm_result_info_get(rd)->diag);
    gm_result_free(rw), gm_result_free(ri), gm_result_free(rd), gm_result_free(rb);
    gm_result_free(ra);
    gmt_synth_free(&a), gmt_synth_free(&b), gmt_synth_free(&d);
}

/* The artifacts written, by name, into one buffer each. */
#define ARTIFACTS_MAX 12
typedef struct written {
    const char *name[ARTIFACTS_MAX];
    gm_membuf buf[ARTIFACTS_MAX];
    int n;
} written;

static gm_status w_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)err;
    written *w = user;
    if (w->n == ARTIFACTS_MAX)
        return GM_E_INVALID_ARG;
    w->name[w->n] = name;
    memset(&w->buf[w->n], 0, sizeof w->buf[w->n]);
    *sink = gm_membuf_sink(&w->buf[w->n]);
    w->n++;
    return GM_OK;
}

static gm_status w_close(void *user, const char *name, int ok, gm_error *err)
{
    (void)user, (void)name, (void)err;
    return ok ? GM_OK : GM_E_CALLBACK;
}

static void written_free(written *w)
{
    for (int i = 0; i < w->n; i++)
        gm_membuf_free(&w->buf[i]);
    w->n = 0;
}

static gm_status write_with(gm_result *r, const gm_job *j, written *w, int concurrent)
{
    memset(w, 0, sizeof *w);
    gm_artifact_writer aw = {w, w_open, w_close, concurrent};
    gm_status st = gm_pipeline_write(r, j, &aw, NULL, NULL);
    if (st != GM_OK)
        written_free(w);
    return st;
}

static gm_status write_all(gm_result *r, const gm_job *j, written *w)
{
    memset(w, 0, sizeof *w);
    gm_artifact_writer aw = {w, w_open, w_close, 0};
    gm_status st = gm_pipeline_write(r, j, &aw, NULL, NULL);
    if (st != GM_OK)
        written_free(w);
    return st;
}

static const gm_membuf *artifact(const written *w, const char *name)
{
    for (int i = 0; i < w->n; i++)
        if (!strcmp(w->name[i], name))
            return &w->buf[i];
    return NULL;
}

static int same_bytes(const gm_membuf *a, const gm_membuf *b)
{
    return a && b && a->size == b->size && !memcmp(a->data, b->data, a->size);
}

/* b's bytes occur in a */
static int contains(const gm_membuf *a, const gm_membuf *b)
{
    for (size_t i = 0; a && b && b->size && i + b->size <= a->size; i++)
        if (!memcmp(a->data + i, b->data, b->size))
            return 1;
    return 0;
}

/* texture.png is encoded once per job and taken from a kept result on the same image: a
 * moved pin's artifacts are those of the same job without it, byte for byte (direct
 * solver), the glb embeds texture.png's bytes, and a kept result on another image of the
 * same size gives its image's texture to nobody. */
static void test_texture_from_kept(void)
{
    gmt_synth c = make_case(48, 8, 300);
    gm_job j = job_of(&c, GM_SOLVER_DIRECT);
    gm_result *first = run(&j);
    written wf, wm, wc, wo;
    CHECK(first && write_all(first, &j, &wf) == GM_OK);
    gm_constraint moved[8];
    memcpy(moved, c.constraints, c.k * sizeof *moved);
    moved[0].x += 1.0;
    j.constraints = moved;
    j.previous = first;
    gm_result *rm = run(&j);
    CHECK(rm && write_all(rm, &j, &wm) == GM_OK);
    j.previous = NULL;
    gm_result *rc = run(&j);
    CHECK(rc && write_all(rc, &j, &wc) == GM_OK);
    gm_membuf fresh;
    memset(&fresh, 0, sizeof fresh);
    gm_sink fs = gm_membuf_sink(&fresh);
    gm_error e;
    CHECK_OK(gm_image_write_png(c.image, &fs, &e), &e);
    CHECK(same_bytes(artifact(&wm, "texture.png"), &fresh));
    CHECK(same_bytes(artifact(&wf, "texture.png"), &fresh));
    CHECK(contains(artifact(&wm, "textured.glb"), &fresh));
    CHECK(wm.n == wc.n && wm.n >= 7);
    for (int i = 0; i < wm.n && i < wc.n; i++)
        CHECK_MSG(!strcmp(wm.name[i], wc.name[i]) && same_bytes(&wm.buf[i], &wc.buf[i]),
                  "%s: kept and cold differ", wm.name[i]);
    /* another image of the same size, the kept result of the first */
    size_t n = (size_t)(gm_image_width(c.image) * gm_image_height(c.image)) *
               (size_t)gm_image_channels(c.image);
    uint8_t *px = malloc(n);
    gm_image *other = NULL;
    if (px) {
        for (size_t i = 0; i < n; i++)
            px[i] = (uint8_t)(255 - gm_image_pixels(c.image)[i]);
        CHECK_OK(gm_image_create(gm_image_width(c.image), gm_image_height(c.image),
                                 gm_image_channels(c.image), px, &other, &e),
                 &e);
    }
    gm_membuf ofresh;
    memset(&ofresh, 0, sizeof ofresh);
    gm_sink os = gm_membuf_sink(&ofresh);
    if (other) {
        CHECK_OK(gm_image_write_png(other, &os, &e), &e);
        j.image = other;
        j.previous = first;
        gm_result *ro = run(&j);
        CHECK(ro && write_all(ro, &j, &wo) == GM_OK);
        CHECK(same_bytes(artifact(&wo, "texture.png"), &ofresh));
        CHECK(contains(artifact(&wo, "textured.glb"), &ofresh));
        CHECK(!contains(artifact(&wo, "textured.glb"), &fresh));
        written_free(&wo);
        gm_result_free(ro);
    }
    gm_membuf_free(&ofresh), gm_membuf_free(&fresh);
    gm_image_free(other);
    free(px);
    written_free(&wf), written_free(&wm), written_free(&wc);
    gm_result_free(rc), gm_result_free(rm), gm_result_free(first);
    gmt_synth_free(&c);
}

/* Every allocation of a restored run and its artifacts (the texture copied from the kept
 * result) failing in turn: GM_E_NOMEM, nothing leaked, the kept result untouched (the
 * last loop round succeeds on it). */

/* A concurrent writer (two threads share the artifacts; the texture's PNG encoded on one
 * of them while the other writes the surfaces) gets the same artifacts, in the same order,
 * byte for byte, as one written one at a time; when one sink fails, the write
 * fails with that artifact's error, and every artifact opened is closed, the failed one
 * with ok = 0. */
typedef struct failing {
    int opens, closes, closed_bad;
    const char *bad_name;
    gm_membuf buf[ARTIFACTS_MAX];
} failing;

static int fail_sink(void *user, const void *data, size_t size)
{
    (void)user, (void)data, (void)size;
    return -1;
}

static gm_status f_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)err;
    failing *f = user;
    if (f->opens == ARTIFACTS_MAX)
        return GM_E_INVALID_ARG;
    *sink =
        !strcmp(name, f->bad_name) ? (gm_sink){fail_sink, NULL} : gm_membuf_sink(&f->buf[f->opens]);
    f->opens++;
    return GM_OK;
}

static gm_status f_close(void *user, const char *name, int ok, gm_error *err)
{
    (void)err;
    failing *f = user;
    f->closes++;
    f->closed_bad += !ok && !strcmp(name, f->bad_name);
    return ok ? GM_OK : GM_E_CALLBACK;
}

static void test_concurrent_writer(void)
{
    gmt_synth c = make_case(48, 8, 300);
    gm_job j = job_of(&c, GM_SOLVER_DIRECT);
    gm_result *r = run(&j), *r2 = run(&j);
    written one, two;
    /* each on a result of its own, so that the shared write encodes the PNG itself (on its
     * helper thread, beside the surfaces) rather than finding it made */
    CHECK(r && r2 && write_with(r2, &j, &two, 1) == GM_OK && write_with(r, &j, &one, 0) == GM_OK);
    CHECK(one.n == two.n && one.n >= 7);
    for (int i = 0; i < one.n && i < two.n; i++)
        CHECK_MSG(!strcmp(one.name[i], two.name[i]) && same_bytes(&one.buf[i], &two.buf[i]),
                  "artifact %d: %s alone, %s shared, or different bytes", i, one.name[i],
                  two.name[i]);
    static const char *bad[] = {"surface.ply", "textured.obj", "textured.glb"};
    for (int b = 0; b < 3 && r; b++) {
        failing f;
        memset(&f, 0, sizeof f);
        f.bad_name = bad[b];
        gm_artifact_writer aw = {&f, f_open, f_close, 1};
        gm_error e;
        gm_error_clear(&e);
        CHECK_MSG(gm_pipeline_write(r, &j, &aw, NULL, &e) != GM_OK, "%s failed unseen", bad[b]);
        CHECK_MSG(f.opens == one.n && f.closes == f.opens && f.closed_bad == 1,
                  "%s: %d opened, %d closed, bad one closed failed %d times", bad[b], f.opens,
                  f.closes, f.closed_bad);
        for (int i = 0; i < ARTIFACTS_MAX; i++)
            gm_membuf_free(&f.buf[i]);
    }
    written_free(&one), written_free(&two);
    gm_result_free(r), gm_result_free(r2);
    gmt_synth_free(&c);
}

static gmt_synth fault_case;
static gm_result *fault_previous;

/* Sinks that allocate nothing, so that every failed allocation is the engine's. */
static int count_write(void *user, const void *data, size_t size)
{
    (void)data;
    *(size_t *)user += size;
    return 0;
}

static gm_status count_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)name, (void)err;
    *sink = (gm_sink){count_write, user};
    return GM_OK;
}

static gm_status fault_body(void *ctx)
{
    (void)ctx;
    gm_job j = job_of(&fault_case, GM_SOLVER_AUTO);
    j.params.threads = 1;
    j.params.omega = 2.0;
    j.previous = fault_previous;
    gm_result *r = NULL;
    gm_status st = gm_pipeline_run(&j, NULL, &r, NULL);
    if (r)
        CHECK_EQ_INT(gm_result_info_get(r)->stages_skipped, RESTORED);
    size_t bytes = 0;
    gm_artifact_writer aw = {&bytes, count_open, w_close, 0};
    if (st == GM_OK)
        st = gm_pipeline_write(r, &j, &aw, NULL, NULL);
    gm_result_free(r);
    return st;
}

static void test_allocation_failures_restored(void)
{
    fault_case = make_case(12, 4, 36);
    gm_job j = job_of(&fault_case, GM_SOLVER_AUTO);
    j.params.threads = 1;
    fault_previous = run(&j);
    written w;
    CHECK(fault_previous && write_all(fault_previous, &j, &w) == GM_OK);
    written_free(&w);
    if (fault_previous)
        CHECK(gmt_fault_loop(fault_body, NULL, GM_OK) > 10);
    gm_result_free(fault_previous);
    gmt_synth_free(&fault_case);
}

GMT_MAIN(GMT_CASE(test_omega_only_direct), GMT_CASE(test_omega_only_multigrid),
         GMT_CASE(test_omega_only_geodesic), GMT_CASE(test_omega_only_camera),
         GMT_CASE(test_changed_input_direct), GMT_CASE(test_changed_input_multigrid),
         GMT_CASE(test_unrelated_previous_ignored), GMT_CASE(test_allocation_failures_restored),
         GMT_CASE(test_texture_from_kept), GMT_CASE(test_concurrent_writer))
