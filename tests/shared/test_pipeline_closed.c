/*
 * Closed surfaces of genus 0, 2 and 4 with constraints on one side (issue 4): spot (genus
 * 0, its shared constraint file is exercised by test_pipeline_shared), eight (genus 2) and
 * fertility (genus 4, no shared constraint file: the test makes one the way the shared ones
 * were made). Each run completes with plausible metrics and auto picks the camera (the pixels
 * are a projection); on fertility's geodesic path, pairs of constraints
 * on either side of a hole are farther apart on the mesh (around the hole) than on the image
 * surface (across it), and the mismatch detection reports them.
 */
#include <stdio.h>

#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

static gm_mesh *load(const char *rel)
{
    const char *p = gmt_shared(rel);
    if (!p)
        return NULL;
    size_t n = 0;
    unsigned char *b = gmt_read_file(p, &n);
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_parse(b, n, NULL, &m, &e), &e);
    free(b);
    return m;
}

/* model: the one asked for; expect: the one that must run (auto picks it) */
static void run_closed(const char *rel, const double view[3], size_t k, gm_model model,
                       gm_model expect, int expect_pairs)
{
    gm_mesh *m = load(rel);
    if (!m)
        GMT_SKIP("shared data not found");
    gm_mesh_summary s;
    CHECK_OK(gm_mesh_summarize(m, &s, NULL), NULL);
    CHECK_EQ_INT(s.boundary_loops, 0);
    gm_constraint *c = gmt_auto_constraints(m, view, 512, k);
    gm_image *img = gmt_test_image(512, 512);
    CHECK(c && img);
    const char *dump = getenv("GM_TEST_DUMP_CONSTRAINTS"); /* to look at a case with geomask run */
    FILE *f = dump && c ? fopen(dump, "w") : NULL;
    for (size_t i = 0; f && i < k; i++)
        fprintf(f, "%s{\"vertex\": %lld, \"pixel\": [%.3f, %.3f]}%s",
                i ? "" : "{\"constraints\": [", (long long)c[i].vertex, c[i].x, c[i].y,
                i + 1 < k ? ",\n" : "]}\n");
    if (f)
        fclose(f);
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = m;
    j.image = img;
    j.constraints = c;
    j.k = k;
    gm_params_init(&j.params);
    j.params.model = model;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        const gm_metrics *mt = &in->metrics;
        fprintf(stderr,
                "%s (genus %lld, model %s): coverage %.3f flipped %.4f residual %.2e fit %.2e, %zu "
                "mismatch pairs, %zu outliers, %lld folded, %.1f s\n",
                rel, (long long)s.genus, gm_model_name(in->model), mt->coverage, mt->uv_flipped,
                mt->constraint_residual, mt->fit_mean, in->n_pairs, in->n_outliers,
                (long long)in->folded, in->total_seconds);
        CHECK_EQ_INT(in->model, expect);
        CHECK(mt->coverage > 0.2 && mt->coverage <= 1.0);
        CHECK(mt->uv_flipped < 0.05);
        CHECK(mt->constraint_residual < 0.05);
        /* the camera's surface passes less close to vertices it sees edge-on (their σ weighs
         * cos θ, SPEC step 5): the eight from +z, 29 % of whose matched vertices are within
         * 6° of edge-on, measured 3.4e-2 (6.3e-3 at full σ); fertility 3.2e-3, kitten 1.9e-3 */
        CHECK(mt->fit_mean < (in->model == GM_MODEL_CAMERA ? 0.045 : 0.02));
        CHECK_EQ_INT(in->n_outliers, 0);
        if (expect_pairs)
            CHECK(in->n_pairs > 0);
    }
    gm_result_free(r);
    gm_image_free(img);
    free(c);
    gm_mesh_free(m);
}

static void test_eight_genus_2(void)
{
    const double front[3] = {0, 0, 1};
    run_closed("meshes/eight.off", front, 20, GM_MODEL_AUTO, GM_MODEL_CAMERA, 0);
}

static void test_fertility_genus_4(void)
{
    const double front[3] = {0, 0, 1};
    /* the pixels are an orthographic projection, so auto takes the camera, which compares no
     * distances; the geodesic path is where the mismatch across a hole shows */
    run_closed("meshes/fertility.off", front, 24, GM_MODEL_AUTO, GM_MODEL_CAMERA, 0);
    run_closed("meshes/fertility.off", front, 24, GM_MODEL_GEODESIC, GM_MODEL_GEODESIC, 1);
}

static void test_kitten_genus_1(void)
{
    const double front[3] = {0, 0, 1};
    run_closed("meshes/kitten_genus1.off", front, 20, GM_MODEL_AUTO, GM_MODEL_CAMERA, 0);
}

GMT_MAIN(GMT_CASE(test_eight_genus_2), GMT_CASE(test_fertility_genus_4),
         GMT_CASE(test_kitten_genus_1))
