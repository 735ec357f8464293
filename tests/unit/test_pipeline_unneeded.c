/*
 * A stage nothing asks for is skipped (gm_result_info.stages_unneeded): with the camera
 * model the matches are projections and the initial surface is read by nobody, so unless
 * initial.ply is among the outputs the initial deformation does not run. Each job is
 * compared with the same job asking for every output: the texture, the final surface and
 * the other artifacts are the same bit for bit; only initial.ply (and the initial surface)
 * are missing. A model that reads the initial surface (auto on a case it does not take the
 * camera for, or a forced geodesic model) still solves it, after the model choice.
 */
#include <math.h>
#include <string.h>

#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

#define INITIAL_BIT (1u << GM_STAGE_DEFORM_INITIAL)

static gm_job job_of(const gmt_synth *c, gm_model model, unsigned outputs)
{
    gm_job j = gmt_synth_job(c);
    j.params.solver = GM_SOLVER_MULTIGRID;
    j.params.model = model;
    j.params.outputs = outputs;
    return j;
}

static gm_result *run(const gm_job *j)
{
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(j, NULL, &r, &e), &e);
    return r;
}

/* The artifacts written, by name, into one buffer each (at most 8). */
typedef struct written {
    const char *name[8];
    gm_membuf buf[8];
    int n;
} written;

static gm_status w_open(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)err;
    written *w = user;
    if (w->n == 8)
        return GM_E_INVALID_ARG;
    w->name[w->n] = name;
    *sink = gm_membuf_sink(&w->buf[w->n]);
    w->n++;
    return GM_OK;
}

static gm_status w_close(void *user, const char *name, int ok, gm_error *err)
{
    (void)user, (void)name, (void)err;
    return ok ? GM_OK : GM_E_CALLBACK;
}

static const gm_membuf *artifact(const written *w, const char *name)
{
    for (int i = 0; i < w->n; i++)
        if (!strcmp(w->name[i], name))
            return &w->buf[i];
    return NULL;
}

static void write_all(gm_result *r, const gm_job *j, written *w)
{
    memset(w, 0, sizeof *w);
    gm_artifact_writer aw = {w, w_open, w_close, 0};
    gm_error e;
    CHECK_OK(gm_pipeline_write(r, j, &aw, NULL, &e), &e);
}

static void written_free(written *w)
{
    for (int i = 0; i < w->n; i++)
        gm_membuf_free(&w->buf[i]);
}

static int same_bytes(const gm_membuf *a, const gm_membuf *b)
{
    return a && b && a->size == b->size && !memcmp(a->data, b->data, a->size);
}

static int same_doubles(const double *a, const double *b, size_t n)
{
    return a && b && !memcmp(a, b, n * sizeof *a);
}

/* The job without initial.ply against the same job with every output. */
static void compare(const gmt_synth *c, gm_model model, int expect_skip)
{
    const unsigned without = GM_OUTPUT_ALL & ~(unsigned)GM_OUTPUT_INITIAL;
    gm_job all = job_of(c, model, GM_OUTPUT_ALL), lean = job_of(c, model, without);
    gm_result *ra = run(&all), *rl = run(&lean);
    if (!ra || !rl) {
        gm_result_free(ra), gm_result_free(rl);
        return;
    }
    const gm_result_info *ia = gm_result_info_get(ra), *il = gm_result_info_get(rl);
    CHECK_EQ_INT(ia->model, il->model);
    CHECK_EQ_INT(ia->stages_skipped, 0);
    CHECK_EQ_INT(ia->stages_unneeded, 0);
    CHECK(gm_result_initial(ra) != NULL);
    const size_t nn = (size_t)(c->width * c->height), nv = gm_mesh_vertex_count(c->mesh);
    if (expect_skip) {
        CHECK_EQ_INT(il->model, GM_MODEL_CAMERA);
        CHECK_EQ_INT(il->stages_skipped, INITIAL_BIT);
        CHECK_EQ_INT(il->stages_unneeded, INITIAL_BIT);
        CHECK(gm_result_initial(rl) == NULL);
        CHECK(il->seconds[GM_STAGE_DEFORM_INITIAL] == 0.0);
        CHECK_EQ_INT(il->deform_initial.iterations, 0);
    } else {
        CHECK(il->model != GM_MODEL_CAMERA);
        CHECK_EQ_INT(il->stages_skipped, 0);
        CHECK(same_doubles(gm_result_initial(rl), gm_result_initial(ra), 3 * nn));
        CHECK(il->seconds[GM_STAGE_DEFORM_INITIAL] > 0.0);
    }
    CHECK(same_doubles(gm_result_surface(rl), gm_result_surface(ra), 3 * nn));
    CHECK(same_doubles(gm_result_uv(rl), gm_result_uv(ra), 2 * nv));
    CHECK_EQ_INT(il->matched, ia->matched);
    CHECK(il->metrics.coverage == ia->metrics.coverage);
    CHECK(il->metrics.fit_mean == ia->metrics.fit_mean);
    /* the promised artifacts are written, the same bytes; initial.ply only when asked */
    written wa, wl;
    write_all(ra, &all, &wa);
    write_all(rl, &lean, &wl);
    CHECK(artifact(&wa, "initial.ply") != NULL);
    CHECK(artifact(&wl, "initial.ply") == NULL);
    static const char *const same[] = {"surface.ply", "textured.obj", "textured.ply",
                                       "texture.png"};
    for (size_t i = 0; i < sizeof same / sizeof *same; i++)
        CHECK_MSG(same_bytes(artifact(&wl, same[i]), artifact(&wa, same[i])), "%s differs",
                  same[i]);
    written_free(&wa);
    written_free(&wl);
    gm_result_free(ra);
    gm_result_free(rl);
}

static gmt_synth make_case(gmt_shape shape)
{
    gmt_synth c;
    gmt_synth_params p = {shape, 48, 0, 12, 600, 4, 3, 120};
    CHECK(gmt_synth_make(&p, &c) == 0);
    return c;
}

static void test_camera_skips_initial(void)
{
    gmt_synth c = make_case(GMT_CYLINDER);
    compare(&c, GM_MODEL_CAMERA, 1);
    gmt_synth_free(&c);
}

static void test_other_models_solve_initial(void)
{
    gmt_synth c = make_case(GMT_CYLINDER);
    compare(&c, GM_MODEL_GEODESIC, 0);
    compare(&c, GM_MODEL_ISOMETRIC, 0);
    /* auto takes the isometric model on a developable cylinder: the initial solve waited
     * for the model choice and ran after it, with the same result */
    compare(&c, GM_MODEL_AUTO, 0);
    gmt_synth_free(&c);
}

/* Kept state from a camera job without an initial surface: an ω-only re-run is restored
 * (deform_initial still not needed), one that asks for initial.ply runs cold. */
static void test_kept_without_initial(void)
{
    gmt_synth c = make_case(GMT_CYLINDER);
    const unsigned without = GM_OUTPUT_ALL & ~(unsigned)GM_OUTPUT_INITIAL;
    gm_job j = job_of(&c, GM_MODEL_CAMERA, without);
    gm_result *first = run(&j), *omega = NULL, *asks = NULL;
    if (first) {
        j.previous = first;
        j.params.omega *= 2.0;
        omega = run(&j);
        j.params.outputs = GM_OUTPUT_ALL;
        asks = run(&j);
    }
    if (omega) {
        const gm_result_info *in = gm_result_info_get(omega);
        CHECK_EQ_INT(in->stages_skipped, INITIAL_BIT | (1u << GM_STAGE_GEODESICS_MESH) |
                                             (1u << GM_STAGE_GEODESICS_IMAGE) |
                                             (1u << GM_STAGE_MATCHING));
        CHECK_EQ_INT(in->stages_unneeded, INITIAL_BIT);
        CHECK(gm_result_initial(omega) == NULL);
        CHECK(same_doubles(gm_result_uv(omega), gm_result_uv(first),
                           2 * gm_mesh_vertex_count(c.mesh)));
    }
    if (asks) {
        const gm_result_info *in = gm_result_info_get(asks);
        CHECK_EQ_INT(in->stages_skipped, 0);
        CHECK_EQ_INT(in->previous_used, 1); /* the final deformation still starts warm */
        CHECK(gm_result_initial(asks) != NULL);
    }
    gm_result_free(asks);
    gm_result_free(omega);
    gm_result_free(first);
    gmt_synth_free(&c);
}

GMT_MAIN(GMT_CASE(test_camera_skips_initial), GMT_CASE(test_other_models_solve_initial),
         GMT_CASE(test_kept_without_initial))
