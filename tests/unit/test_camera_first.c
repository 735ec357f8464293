/*
 * The camera first (SPEC section 2.7, model auto): when a camera passes on all the user's
 * constraints and sees them all, the mesh distance fields are computed only until the
 * isometry's spread is bounded below past the camera's margin. Known answers:
 * gm_isometry_bound never exceeds the full test's spread (random asymmetric fields without
 * chords; a sphere's marcher fields with chords; random subsets known) and equals it with
 * all fields; on photos of a sphere (exact picks and picks with 0.6 px of noise) auto runs
 * the camera from fewer fields than constraints, makes the decision the full test makes with
 * every field, and its texture and surfaces are the forced camera's bit for bit (which
 * computes no field); fields a cache holds are used before any is computed; a pin picked
 * through the sphere takes the full path; on the developable cylinder (no camera passes)
 * every field is computed and the isometry's spread is exact.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/geodesics.h>
#include <geomask/model.h>
#include <geomask/pipeline.h>

#include "harness.h"
#include "photo.h"
#include "reference.h"
#include "synth.h"

static void test_bound_random(void)
{
    enum { K = 9, NV = 40 };
    srand(7);
    for (int trial = 0; trial < 50; trial++) {
        gm_constraint c[K];
        float fm[K * NV];
        for (size_t a = 0; a < K; a++)
            c[a] = (gm_constraint){(int64_t)(a * 4 + (size_t)trial % 3), 10.0 + rand() % 200,
                                   10.0 + rand() % 200};
        for (size_t i = 0; i < K * NV; i++)
            fm[i] = (float)(1.0 + (rand() % 1000) / 10.0);
        gm_isometry_fit full, b;
        gm_isometry_fit_pairs(fm, NV, c, K, &full);
        CHECK_EQ_INT(full.fields, K);
        CHECK(!full.spread_is_bound);
        uint8_t known[K];
        memset(known, 0, sizeof known);
        CHECK(gm_isometry_bound(fm, NV, c, K, known, NULL, &b) == 0);
        CHECK(isnan(b.spread) && b.fields == 0 && b.pairs == 0);
        for (int sub = 0; sub < 40; sub++) { /* random subsets of known fields */
            size_t f = 0;
            for (size_t a = 0; a < K; a++)
                f += known[a] = (uint8_t)(rand() % 2);
            if (f == K)
                continue;
            CHECK(gm_isometry_bound(fm, NV, c, K, known, NULL, &b) == 0);
            CHECK(b.spread_is_bound && b.fields == f && b.pairs == f * (f - 1) / 2);
            if (f < 2) {
                CHECK(isnan(b.spread)); /* no pair of known fields yet */
                continue;
            }
            CHECK_MSG(b.spread <= full.spread * (1 + 1e-12), "%zu fields: %g > %g", f, b.spread,
                      full.spread);
            CHECK(f < 3 || b.spread > 0); /* one pair sits on its own median */
        }
        memset(known, 1, sizeof known);
        CHECK(gm_isometry_bound(fm, NV, c, K, known, NULL, &b) == 0);
        CHECK(b.spread == full.spread && b.scale == full.scale && !b.spread_is_bound);
    }
}

typedef struct photo_case {
    gm_mesh *mesh;
    gmt_photo photo;
    gm_constraint cons[24];
    size_t k;
} photo_case;

static int photo_make(double noise, photo_case *pc)
{
    memset(pc, 0, sizeof *pc);
    pc->mesh = gmt_icosphere(1);
    gmt_frame fr = {20, 10, {0, 0, 0}, 256, 256, 0.08, 0};
    gmt_camera cam;
    if (!pc->mesh || gmt_camera_frame(pc->mesh, &fr, &cam) ||
        gmt_photo_render(pc->mesh, &cam, NULL, &pc->photo))
        return -1;
    gmt_pick pick = {16, 0.5, 0, noise, 11};
    pc->k = gmt_photo_pick(&pc->photo, &pick, pc->cons);
    return pc->k == 16 ? 0 : -1;
}

static void photo_free(photo_case *pc)
{
    gmt_photo_free(&pc->photo);
    gm_mesh_free(pc->mesh);
}

static gm_result *run_cached(const photo_case *pc, gm_model model, const gm_constraint *cons,
                             gmt_mem_cache *mc)
{
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = pc->mesh;
    j.image = pc->photo.image;
    j.constraints = cons;
    j.k = pc->k;
    gm_params_init(&j.params);
    j.params.threads = 2;
    j.params.model = model;
    gm_field_cache cache = gmt_mem_cache_hooks(mc);
    j.cache = &cache;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    return r;
}

static gm_result *run(const photo_case *pc, gm_model model)
{
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = pc->mesh;
    j.image = pc->photo.image;
    j.constraints = pc->cons;
    j.k = pc->k;
    gm_params_init(&j.params);
    j.params.threads = 2;
    j.params.model = model;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    return r;
}

static int same_doubles(const double *a, const double *b, size_t n)
{
    return (!a && !b) || (a && b && memcmp(a, b, n * sizeof *a) == 0);
}

/* The full test's decision from every field, as gmi_run_model_choice takes it. */
static gm_model full_decision(const photo_case *pc, const gm_result_info *in, double *spread)
{
    gm_params dp;
    gm_params_init(&dp);
    gm_geodesic_params gp = dp.geodesics;
    gm_geosurface *s = NULL;
    gm_error e;
    size_t nv = gm_mesh_vertex_count(pc->mesh);
    float *fm = malloc(pc->k * nv * sizeof *fm);
    gm_geosource src[24];
    for (size_t c = 0; c < pc->k; c++)
        src[c] = (gm_geosource){pc->cons[c].vertex, 0, 0};
    CHECK_OK(gm_geosurface_from_mesh(pc->mesh, &gp, &s, &e), &e);
    CHECK_OK(gm_geodesics_compute(s, src, pc->k, fm, GM_STAGE_GEODESICS_MESH, NULL, &e), &e);
    gm_isometry_fit full;
    gm_isometry_fit_pairs(fm, nv, pc->cons, pc->k, &full);
    /* with chords for the pairs of unknown fields (real marcher fields: none is shorter
     * than its chord), still never above the full spread */
    uint8_t known[24];
    srand(5);
    for (int sub = 0; sub < 60; sub++) {
        for (size_t c = 0; c < pc->k; c++)
            known[c] = (uint8_t)(rand() % 4 == 0);
        gm_isometry_fit b;
        CHECK(gm_isometry_bound(fm, nv, pc->cons, pc->k, known, gm_mesh_positions(pc->mesh), &b) ==
              0);
        CHECK(!(b.spread > full.spread)); /* NaN below two known fields */
    }
    free(fm);
    gm_geosurface_free(s);
    *spread = full.spread;
    const gm_camera_fit *a = &in->camera_affine, *p = &in->camera_perspective;
    const gm_camera_fit *cam = a->ok && p->ok ? (p->loo_rms < 0.5 * a->loo_rms ? p : a)
                               : a->ok        ? a
                               : p->ok        ? p
                                              : NULL;
    double cm = cam ? cam->loo_rms / in->camera_threshold : INFINITY;
    double im = full.spread / in->isometry_threshold;
    int cam_pass = cm <= 1.0 && 2 * in->n_hidden <= pc->k, iso_pass = im <= 1.0;
    return cam_pass && (!iso_pass || cm <= im) ? GM_MODEL_CAMERA
           : iso_pass                          ? GM_MODEL_ISOMETRIC
                                               : GM_MODEL_GEODESIC;
}

static void check_photo(double noise)
{
    photo_case pc;
    CHECK(photo_make(noise, &pc) == 0);
    gm_result *ra = run(&pc, GM_MODEL_AUTO), *rc = run(&pc, GM_MODEL_CAMERA);
    if (ra && rc) {
        const gm_result_info *ia = gm_result_info_get(ra), *ic = gm_result_info_get(rc);
        double spread;
        gm_model want = full_decision(&pc, ia, &spread);
        CHECK_EQ_INT(want, GM_MODEL_CAMERA);
        CHECK_EQ_INT(ia->model, want);
        CHECK(ia->isometry.spread_is_bound);
        CHECK_MSG(ia->isometry.fields >= 2 && ia->isometry.fields < pc.k, "%zu fields of %zu",
                  ia->isometry.fields, pc.k);
        CHECK_EQ_INT(ia->cache_misses, ia->isometry.fields);
        CHECK(ia->isometry.spread <= spread);
        CHECK_EQ_INT(ic->isometry.fields, 0); /* a forced camera needs no field */
        CHECK(isnan(ic->isometry.spread));
        size_t nv = gm_mesh_vertex_count(pc.mesh);
        size_t nn = (size_t)(pc.photo.camera.width * pc.photo.camera.height);
        CHECK(same_doubles(gm_result_uv(ra), gm_result_uv(rc), 2 * nv));
        CHECK(same_doubles(gm_result_surface(ra), gm_result_surface(rc), 3 * nn));
        printf("photo noise %.1f px: camera margin %.3f, isometry bound %.4f from %zu of %zu "
               "fields (full %.4f)\n",
               noise, ia->camera_affine.loo_rms / ia->camera_threshold, ia->isometry.spread,
               ia->isometry.fields, pc.k, spread);
    }
    gm_result_free(ra);
    gm_result_free(rc);
    photo_free(&pc);
}

static void test_photo_exact(void)
{
    check_photo(0.0);
}

static void test_photo_noisy(void)
{
    check_photo(0.6);
}

/* Fields the cache holds are used before any is computed: the same pins in reverse order
 * put the cached ones last, and the second job computes none. */
static void test_cached_fields_first(void)
{
    photo_case pc;
    CHECK(photo_make(0.0, &pc) == 0);
    gmt_mem_cache mc;
    memset(&mc, 0, sizeof mc);
    gm_constraint rev[24];
    for (size_t c = 0; c < pc.k; c++)
        rev[c] = pc.cons[pc.k - 1 - c];
    gm_result *a = run_cached(&pc, GM_MODEL_AUTO, pc.cons, &mc);
    gm_result *b = a ? run_cached(&pc, GM_MODEL_AUTO, rev, &mc) : NULL;
    if (a && b) {
        const gm_result_info *ia = gm_result_info_get(a), *ib = gm_result_info_get(b);
        CHECK_EQ_INT(ia->model, GM_MODEL_CAMERA);
        CHECK_EQ_INT(ib->model, GM_MODEL_CAMERA);
        CHECK_EQ_INT(ia->cache_misses, ia->isometry.fields);
        CHECK_EQ_INT(ib->cache_misses, 0);
        CHECK_EQ_INT(ib->cache_hits, ia->isometry.fields);
        CHECK(ib->isometry.spread == ia->isometry.spread); /* the same pairs */
    }
    gm_result_free(a);
    gm_result_free(b);
    gmt_mem_cache_free(&mc);
    photo_free(&pc);
}

/* A pin picked through the sphere (the hidden vertex behind pin 0's pixel, paired with that
 * pixel): the camera explains it but does not see it, so the full path runs — every field
 * and the outlier check (which keeps it here: on a sphere its distances stay within the
 * window), then the camera, naming it hidden. */
static void test_hidden_pin_takes_the_full_path(void)
{
    photo_case pc;
    CHECK(photo_make(0.0, &pc) == 0);
    const gmt_photo *ph = &pc.photo;
    size_t behind = SIZE_MAX;
    double best = INFINITY;
    for (size_t v = 0; v < ph->n; v++) {
        const double *q = ph->pixel + 2 * v;
        double d = hypot(q[0] - pc.cons[0].x, q[1] - pc.cons[0].y);
        if (!ph->visible[v] && isfinite(d) && d < best)
            best = d, behind = v;
    }
    CHECK(behind != SIZE_MAX && best < 3.0);
    if (behind == SIZE_MAX) {
        photo_free(&pc);
        return;
    }
    pc.cons[0] = (gm_constraint){(int64_t)behind, ph->pixel[2 * behind], ph->pixel[2 * behind + 1]};
    gm_result *r = run(&pc, GM_MODEL_AUTO);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        CHECK_EQ_INT(in->cache_misses, pc.k); /* every field, for the outlier check */
        CHECK_EQ_INT(in->model, GM_MODEL_CAMERA);
        CHECK(!in->isometry.spread_is_bound);
        CHECK(in->n_hidden == 1 && in->hidden[0] == 0);
    }
    gm_result_free(r);
    photo_free(&pc);
}

/* No camera passes on an isometric wrap: every field, the exact spread, the isometry. */
static void test_cylinder_full(void)
{
    gmt_synth c;
    gmt_synth_params p = {GMT_CYLINDER, 48, 0, 12, 600, 4, 3, 120};
    CHECK(gmt_synth_make(&p, &c) == 0);
    gm_job j = gmt_synth_job(&c);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        CHECK_EQ_INT(in->model, GM_MODEL_ISOMETRIC);
        CHECK(!in->isometry.spread_is_bound);
        CHECK_EQ_INT(in->isometry.fields, c.k);
        CHECK_EQ_INT(in->cache_misses, c.k);
    }
    gm_result_free(r);
    gmt_synth_free(&c);
}

GMT_MAIN(GMT_CASE(test_bound_random), GMT_CASE(test_photo_exact), GMT_CASE(test_photo_noisy),
         GMT_CASE(test_cached_fields_first), GMT_CASE(test_hidden_pin_takes_the_full_path),
         GMT_CASE(test_cylinder_full))
