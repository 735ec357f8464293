/*
 * Ground truth: developable surfaces with known texture coordinates — the image plane bent
 * isometrically into a 120° cylinder arc, a wave sheet z = A sin(2πx/λ) with arc length as
 * x, each as a triangulated jittered grid and as quads — and an icosphere with an
 * approximate truth. k constraints at true positions.
 *
 * The default (model auto) must find the isometric model on the developable cases and
 * bring the written texture coordinates within the issue-8 bounds: mean <= 0.3 px, p95 <=
 * 0.8 px at 256² and 512², k = 12 and 48, coverage >= 0.99, nothing flipped. The paper's
 * path (model geodesic, uv straight from the matches) keeps its own regression bounds,
 * measured on issue 4 with the thin-plate initial surface.
 */
#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

typedef struct truth_run {
    gmt_uv_error uv;      /* the written texture coordinates */
    gmt_uv_error matches; /* the matches they follow */
    double coverage, flipped;
    size_t pairs;
    gm_model model;
    gm_uv_solve_mode energy; /* the uv solve's energy that ran */
} truth_run;

static truth_run run_case(gmt_synth_params p, const char *name, gm_model model,
                          gm_uv_solve_mode uv_solve)
{
    truth_run t;
    memset(&t, 0, sizeof t);
    gmt_synth c;
    if (gmt_synth_make(&p, &c) != 0) {
        CHECK(0);
        return t;
    }
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = c.mesh;
    j.image = c.image;
    j.constraints = c.constraints;
    j.k = c.k;
    gm_params_init(&j.params);
    j.params.model = model;
    j.params.uv_solve = uv_solve;
    const char *method = getenv("GM_TEST_GEODESICS"); /* compare methods by hand */
    if (method)
        gm_geodesic_method_parse(method, &j.params.geodesics.method);
    const char *solver = getenv("GM_TEST_SOLVER"); /* multigrid (default) against direct */
    if (solver)
        gm_solver_parse(solver, &j.params.solver);
    const char *step = getenv("GM_TEST_IMAGE_STEP");
    if (step)
        j.params.image_step = (int)strtol(step, NULL, 10);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        size_t nv = gm_mesh_vertex_count(c.mesh);
        uint8_t *skip = calloc(nv, 1);
        double *px = malloc(2 * nv * sizeof *px);
        const uint8_t *state = gm_result_uv_state(r);
        const double *uv = gm_result_uv(r);
        for (size_t v = 0; v < nv; v++) {
            skip[v] = state[v] != 1; /* vertices with a match */
            px[2 * v] = uv[2 * v] * (double)c.width;
            px[2 * v + 1] = (1.0 - uv[2 * v + 1]) * (double)c.height;
        }
        for (size_t q = 0; q < c.k; q++)
            skip[c.constraints[q].vertex] = 1;
        t.uv = gmt_uv_error_of(&c, px, skip);
        t.matches = gmt_uv_error_of(&c, gm_result_pixels(r), skip);
        t.coverage = in->metrics.coverage;
        t.flipped = in->metrics.uv_flipped;
        t.pairs = in->n_pairs;
        t.model = in->model;
        t.energy = in->uv_energy;
        fprintf(stderr,
                "%-22s %4lld px k=%2zu %-9s %-4s: uv error mean %.3f p95 %.3f max %.2f px (n=%zu; "
                "matches %.3f / %.3f), coverage %.3f, flipped %.4f, pairs %zu, %.2f s\n",
                name, (long long)p.size, c.k, gm_model_name(in->model),
                gm_uv_solve_name(in->uv_energy), t.uv.mean, t.uv.p95, t.uv.max, t.uv.n,
                t.matches.mean, t.matches.p95, t.coverage, t.flipped, t.pairs, in->total_seconds);
        free(skip);
        free(px);
    }
    gm_result_free(r);
    gmt_synth_free(&c);
    return t;
}

/* Issue 8, kind 1: a texture wrapped isometrically, the default parameters. */
static void test_isometric_truth_cases(void)
{
    static const gmt_shape shapes[] = {GMT_CYLINDER, GMT_WAVE};
    static const int64_t sizes[] = {256, 512};
    static const size_t ks[] = {12, 48};
    for (size_t s = 0; s < 2; s++)
        for (size_t z = 0; z < 2; z++)
            for (size_t q = 0; q < 2; q++) {
                gmt_synth_params p = {shapes[s], sizes[z], 0, ks[q], 1500, 8, 0, 120};
                truth_run t = run_case(p, shapes[s] == GMT_CYLINDER ? "cylinder" : "wave",
                                       GM_MODEL_AUTO, GM_UV_SOLVE_AUTO);
                CHECK_EQ_INT(t.model, GM_MODEL_ISOMETRIC);
                CHECK_EQ_INT(t.energy, GM_UV_SOLVE_ARAP);
                CHECK_MSG(t.uv.mean <= 0.3, "mean %.3f px", t.uv.mean);
                CHECK_MSG(t.uv.p95 <= 0.8, "p95 %.3f px", t.uv.p95);
                CHECK(t.coverage >= 0.99);
                CHECK(t.flipped == 0);
            }
    gmt_synth_params p = {GMT_WAVE, 256, 1, 12, 1500, 8, 0, 0};
    truth_run t = run_case(p, "wave (quads)", GM_MODEL_AUTO, GM_UV_SOLVE_AUTO);
    CHECK_EQ_INT(t.model, GM_MODEL_ISOMETRIC);
    CHECK(t.uv.mean <= 0.3 && t.uv.p95 <= 0.8);
    CHECK(t.coverage >= 0.99 && t.flipped == 0);
}

/* The paper's path: the geodesic model, uv straight from the matches. */
static truth_run paper(gmt_synth_params p, const char *name)
{
    return run_case(p, name, GM_MODEL_GEODESIC, GM_UV_SOLVE_NONE);
}

static void test_paper_cylinder_256(void)
{
    gmt_synth_params p = {GMT_CYLINDER, 256, 0, 12, 1500, 8, 0, 120};
    truth_run t = paper(p, "cylinder");
    CHECK(t.uv.mean <= 2.5);
    CHECK(t.uv.p95 <= 5.5);
    CHECK(t.coverage >= 0.99);
    CHECK(t.flipped == 0);
}

static void test_paper_cylinder_quads_256(void)
{
    gmt_synth_params p = {GMT_CYLINDER, 256, 1, 12, 1500, 8, 0, 120};
    truth_run t = paper(p, "cylinder (quads)");
    CHECK(t.uv.mean <= 2.5);
    CHECK(t.uv.p95 <= 5.5);
    CHECK(t.coverage >= 0.99);
    CHECK(t.flipped == 0);
}

static void test_paper_cylinder_512(void)
{
    gmt_synth_params p = {GMT_CYLINDER, 512, 0, 12, 1500, 8, 0, 120};
    truth_run t = paper(p, "cylinder");
    CHECK(t.uv.mean <= 5.0);
    CHECK(t.uv.p95 <= 12.0);
    CHECK(t.coverage >= 0.99);
    CHECK(t.flipped == 0);
}

/* The waves and the sphere: regression bounds from the figures measured with the defaults
 * (fmm; heat measured worse on every case, see the note on issue 4), a little slack on top.
 * With k = 12 the thin-plate initial surface cannot follow 2.5 periods of the wave (its
 * metric is ~15 % short), which dominates the error; k = 48 resolves it. */
static void test_paper_wave_256(void)
{
    gmt_synth_params p = {GMT_WAVE, 256, 0, 12, 1500, 8, 0, 0};
    truth_run t = paper(p, "wave");
    CHECK(t.uv.mean <= 17.0);
    CHECK(t.uv.p95 <= 29.0);
    CHECK(t.coverage >= 0.90);
    CHECK(t.flipped <= 0.006);
    gmt_synth_params q = {GMT_WAVE, 256, 1, 12, 1500, 8, 0, 0};
    t = paper(q, "wave (quads)");
    CHECK(t.uv.mean <= 17.0);
    CHECK(t.coverage >= 0.90);
    CHECK(t.flipped <= 0.006);
    gmt_synth_params r = {GMT_WAVE, 256, 0, 48, 1500, 8, 0, 0};
    t = paper(r, "wave");
    CHECK(t.uv.mean <= 6.0);
    CHECK(t.uv.p95 <= 10.0);
    CHECK(t.coverage >= 0.99);
    CHECK(t.flipped <= 0.01);
}

/* The sphere's approximate truth is a geodesic polar map of the hemisphere (distances from
 * the pole kept; not conformal: 1.57 at the rim), the one case where the geodesic matching
 * is the answer. The default (auto: as similar as possible on the geodesic path) keeps
 * angles instead, measured 4.38 px mean, p95 7.42; as rigid as possible stays nearer the
 * matches, 1.53 / 3.70 (the matches themselves 3.46 / 7.72). SPEC 2.6 says why the default
 * is the conformal one (a different image pressed on: the astronaut on Igea, conformal p95
 * 2.22 -> 1.44); both keep their regression bounds here. Coverage: 0.580 against the rigid
 * map's 0.609 — the similar map, leaning on the pins, puts more rim vertices outside the
 * image, and those get no uv. */
static void test_sphere_256(void)
{
    gmt_synth_params p = {GMT_SPHERE, 256, 0, 12, 0, 8, 0, 0};
    truth_run t = run_case(p, "sphere (approx. truth)", GM_MODEL_AUTO, GM_UV_SOLVE_AUTO);
    CHECK_EQ_INT(t.model, GM_MODEL_GEODESIC); /* not developable: no isometry passes */
    CHECK_EQ_INT(t.energy, GM_UV_SOLVE_ASAP);
    CHECK(t.uv.mean <= 5.0);
    CHECK(t.uv.p95 <= 8.5);
    CHECK(t.coverage >= 0.55 && t.coverage <= 0.68);
    CHECK(t.flipped <= 0.002);
    t = run_case(p, "sphere (approx. truth)", GM_MODEL_AUTO, GM_UV_SOLVE_ARAP);
    CHECK_EQ_INT(t.energy, GM_UV_SOLVE_ARAP);
    CHECK(t.uv.mean <= 2.0);
    CHECK(t.uv.p95 <= 4.5);
    CHECK(t.coverage >= 0.58 && t.coverage <= 0.68);
    CHECK(t.flipped <= 0.002);
}

/* The image wrapped once around a closed tube: constraints on both sides of the seam are
 * close on the mesh and far apart in the image, so their pairs must be flagged (SPEC 2.3),
 * and only such pairs; with the entries dropped the match must stay good away from it. */
static void test_tube_seam_flags_mismatches(void)
{
    gmt_synth_params p = {GMT_TUBE, 256, 0, 16, 1600, 8, 0, 0};
    gmt_synth c;
    if (gmt_synth_make(&p, &c) != 0) {
        CHECK(0);
        return;
    }
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = c.mesh;
    j.image = c.image;
    j.constraints = c.constraints;
    j.k = c.k;
    gm_params_init(&j.params);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        CHECK(in->n_pairs > 0);
        size_t straddle = 0;
        for (size_t q = 0; q < in->n_pairs; q++) {
            double xa = c.constraints[in->pairs[2 * q]].x,
                   xb = c.constraints[in->pairs[2 * q + 1]].x;
            straddle += fabs(xa - xb) > 0.5 * (double)c.width;
        }
        fprintf(stderr, "tube: %zu flagged pairs, %zu straddle the seam; coverage %.3f\n",
                in->n_pairs, straddle, in->metrics.coverage);
        CHECK_EQ_INT(straddle, in->n_pairs);
        CHECK(in->metrics.coverage > 0.5);
    }
    gm_result_free(r);
    gmt_synth_free(&c);
}

GMT_MAIN(GMT_CASE(test_isometric_truth_cases), GMT_CASE(test_tube_seam_flags_mismatches),
         GMT_CASE(test_paper_cylinder_256), GMT_CASE(test_paper_cylinder_quads_256),
         GMT_CASE(test_paper_cylinder_512), GMT_CASE(test_paper_wave_256),
         GMT_CASE(test_sphere_256))
