/*
 * The model choice (SPEC section 2.7), from an overdetermined test of the user's
 * constraints only:
 *   camera     an affine (k >= 6) or perspective (k >= 8) camera whose leave-one-out
 *              reprojection residual stays within max(1 px, 0.5 % of the image's larger
 *              side) and that sees at least half of the constraint vertices (those it cannot see
 * are named in a warning: the shared camelhead file has 3 of 20 behind the ears). Measured: the
 *              shared constraint files (orthographic projections) 0.00–0.01 px; the
 *              astronaut landmarks on Igea (a different person's face) 7.2 px at 512²
 *              (2.8× the threshold); pick noise of 1 px on a photo ≈ 1.5 px.
 *   isometric  the pairs' distance ratios within a mean |log| spread of 1 % (developable
 *              truth cases 0.05–0.16 %, a sphere 8–10 %).
 *   geodesic   otherwise.
 * When both pass, the one further inside its threshold wins (a flat sheet photographed
 * square-on passes both, and both are right). A forced model runs whatever its figures.
 */
#include <math.h>
#include <string.h>

#include "pipeline/pipeline_internal.h"

#define CAMERA_LOO_FLOOR    1.0   /* px */
#define CAMERA_LOO_FRACTION 0.005 /* of the image's larger side */
#define CAMERA_HIDDEN_MAX                                                                          \
    0.5 /* constraints a fitting camera may not see (more: the fit                                 \
           is a coincidence; fewer: misplaced pins, named) */
#define CAMERA_WARN_FACTOR                                                                         \
    4.0 /* a camera within 4× the threshold explains the pins                                     \
           well enough to name those it cannot see */
#define ISOMETRY_SPREAD_MAX 0.01

/* The better of the two fits, or NULL: affine unless perspective is clearly better. */
static const gm_camera_fit *best_camera(const gm_result_info *in)
{
    const gm_camera_fit *a = &in->camera_affine, *p = &in->camera_perspective;
    if (a->ok && p->ok)
        return p->loo_rms < 0.5 * a->loo_rms ? p : a;
    return a->ok ? a : p->ok ? p : NULL;
}

/* Which user constraints (including dropped outliers) the camera does not see. */
static gm_status hidden_constraints(gmi_run *x, const gm_camera *cam, gm_error *err)
{
    const gm_job *job = x->job;
    uint8_t *vis = gmi_malloc_array(x->nv ? x->nv : 1, 1);
    x->r->hidden = gmi_malloc_array(job->k ? job->k : 1, sizeof *x->r->hidden);
    if (!vis || !x->r->hidden) {
        gmi_free(vis);
        return gmi_error_nomem(err, "visibility");
    }
    gm_status st = gm_camera_visibility(job->mesh, cam, x->w, x->h, vis, NULL, err);
    size_t n = 0;
    for (size_t c = 0; st == GM_OK && c < job->k; c++)
        if (!vis[job->constraints[c].vertex])
            x->r->hidden[n++] = c;
    x->r->info.n_hidden = n;
    x->r->info.hidden = x->r->hidden;
    gmi_free(vis);
    return st;
}

/* The camera test on the constraints in use: both fits, the better one oriented. */
typedef struct camera_test {
    const gm_camera_fit *fit; /* NULL: no camera fits */
    gm_camera camera;
    size_t hidden;
    uint8_t *visible; /* per constraint in use: the camera sees its vertex (caller frees) */
    double margin;    /* leave-one-out rms over its threshold */
    int pass;
} camera_test;

static void set_thresholds(gmi_run *x)
{
    gm_result_info *in = &x->r->info;
    in->camera_threshold =
        fmax(CAMERA_LOO_FLOOR, CAMERA_LOO_FRACTION * (double)(x->w > x->h ? x->w : x->h));
    in->isometry_threshold = ISOMETRY_SPREAD_MAX;
}

static gm_status run_camera_test(gmi_run *x, camera_test *t, gm_error *err)
{
    const gm_job *job = x->job;
    gm_result_info *in = &x->r->info;
    memset(t, 0, sizeof *t);
    double *xyz = gmi_malloc_array(x->k, 3 * sizeof *xyz), *px = gmi_malloc_array(x->k, 16);
    int64_t *vv = gmi_malloc_array(x->k, sizeof *vv);
    t->visible = gmi_calloc(x->k ? x->k : 1, 1);
    if (!xyz || !px || !vv || !t->visible) {
        gmi_free(xyz), gmi_free(px), gmi_free(vv);
        return gmi_error_nomem(err, "model choice");
    }
    const double *pos = gm_mesh_positions(job->mesh);
    for (size_t c = 0; c < x->k; c++) {
        memcpy(xyz + 3 * c, pos + 3 * x->cons[c].vertex, 3 * sizeof *xyz);
        px[2 * c] = x->cons[c].x;
        px[2 * c + 1] = x->cons[c].y;
        vv[c] = x->cons[c].vertex;
    }
    gm_status st = gm_camera_fit_pairs(xyz, px, x->k, 0, &in->camera_affine, err);
    if (st == GM_OK)
        st = gm_camera_fit_pairs(xyz, px, x->k, 1, &in->camera_perspective, err);
    t->fit = st == GM_OK ? best_camera(in) : NULL;
    if (t->fit) {
        t->camera = t->fit->camera;
        st = gm_camera_orient(&t->camera, job->mesh, x->w, x->h, vv, x->k, &t->hidden, t->visible,
                              err);
    }
    gmi_free(xyz), gmi_free(px), gmi_free(vv);
    t->margin = t->fit ? t->fit->loo_rms / in->camera_threshold : GMI_INF;
    t->pass = t->fit && t->margin <= 1.0 && (double)t->hidden <= CAMERA_HIDDEN_MAX * (double)x->k;
    return st;
}

/* Model m runs: record it, and name the constraints a camera that fits well does not see. */
static gm_status choose(gmi_run *x, gm_model m, const camera_test *t, double t0, gm_error *err)
{
    gm_result_info *in = &x->r->info;
    if (m == GM_MODEL_CAMERA && !t->fit)
        return gmi_error(err, GM_E_INVALID_ARG,
                         "model camera: the constraints do not determine a camera (at least %d "
                         "pairs whose vertices are not all on one plane are needed)",
                         GM_CAMERA_AFFINE_MIN_K);
    if (m == GM_MODEL_ISOMETRIC && !(in->isometry.scale > 0))
        return gmi_error(err, GM_E_INVALID_ARG,
                         "model isometric: the constraints' mesh distances give no scale");
    x->model = m;
    in->model = m;
    if (m == GM_MODEL_CAMERA) {
        x->camera = t->camera;
        in->camera_is_perspective = t->camera.perspective;
    }
    /* the constraints a camera that fits well does not see, by their index in the user's
     * list: from the test's own visibility, unless outliers were dropped before it (they are
     * named too, so the user's whole list is tested) */
    if (t->fit && t->margin <= CAMERA_WARN_FACTOR && x->k < x->job->k) {
        gm_status st = hidden_constraints(x, &t->camera, err);
        in->model_seconds += gmi_now() - t0;
        return st;
    }
    if (t->fit && t->margin <= CAMERA_WARN_FACTOR && t->hidden) {
        x->r->hidden = gmi_malloc_array(t->hidden, sizeof *x->r->hidden);
        if (!x->r->hidden)
            return gmi_error_nomem(err, "model choice");
        size_t n = 0;
        for (size_t c = 0; c < x->k; c++)
            if (!t->visible[c])
                x->r->hidden[n++] = c;
        in->n_hidden = n;
        in->hidden = x->r->hidden;
    }
    in->model_seconds += gmi_now() - t0;
    return GM_OK;
}

gm_status gmi_run_model_choice(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    gm_result_info *in = &x->r->info;
    double t0 = gmi_now();
    set_thresholds(x);
    gm_isometry_fit_pairs(x->fm, x->nv, x->cons, x->k, &in->isometry);
    x->iso_scale = in->isometry.scale;
    camera_test t;
    gm_status st = run_camera_test(x, &t, err);
    if (st != GM_OK) {
        gmi_free(t.visible);
        return st;
    }
    double iso_margin = in->isometry.spread / in->isometry_threshold;
    int iso_pass = isfinite(iso_margin) && iso_margin <= 1.0;
    gm_model m = job->params.model;
    if (m == GM_MODEL_AUTO)
        m = t.pass && (!iso_pass || t.margin <= iso_margin) ? GM_MODEL_CAMERA
            : iso_pass                                      ? GM_MODEL_ISOMETRIC
                                                            : GM_MODEL_GEODESIC;
    st = choose(x, m, &t, t0, err);
    gmi_free(t.visible);
    return st;
}

/*
 * The camera first (auto or camera, before the mesh fields): a camera that passes on all
 * the user's constraints needs no mesh distance fields, and the isometry can take its
 * place only if its spread is further inside its threshold. So the fields are computed a
 * batch at a time (the cached ones first: they cost nothing) only until gm_isometry_bound
 * shows the spread at least threshold × min(1, camera margin) (gmi_camera_settle): none
 * for a forced camera; on the shared photo files (camera margins ≈ 0.002) one batch of
 * two, the chords bounding the other pairs; a photo picked with 0.6 px of noise (margin
 * 0.8) 4 of 16. Measured on nefertiti 200K, k = 24: the stage 3.96 s → 0.50 s, every
 * artifact the same bytes. Only when the camera sees every pin: the outlier check (mesh
 * distances between constraints) is then not run, as a constraint the camera explains and
 * sees is in its place; a pin it cannot see may have been picked through the mesh, and the
 * full path (fields, outlier check, model choice) runs as before (camelhead: 3 such pins).
 */
gm_status gmi_camera_first(gmi_run *x, double *need, gm_error *err)
{
    *need = -1;
    gm_model m = x->job->params.model;
    if ((m != GM_MODEL_AUTO && m != GM_MODEL_CAMERA) || x->k < GM_CAMERA_AFFINE_MIN_K)
        return GM_OK;
    double t0 = gmi_now();
    set_thresholds(x);
    camera_test t;
    gm_status st = run_camera_test(x, &t, err);
    x->r->info.model_seconds += gmi_now() - t0;
    /* a pin the camera cannot see may be one picked through the mesh, which the outlier
     * check drops: the full path then runs, as before */
    gmi_free(t.visible);
    if (st != GM_OK || !t.pass || t.hidden)
        return st;
    x->camera = t.camera;
    x->camera_first_margin = t.margin;
    *need = m == GM_MODEL_CAMERA ? 0 : x->r->info.isometry_threshold * fmin(1.0, t.margin);
    return GM_OK;
}

gm_status gmi_camera_settle(gmi_run *x, double need, int *decided, gm_error *err)
{
    gm_result_info *in = &x->r->info;
    *decided = 0;
    size_t fields = 0;
    for (size_t c = 0; c < x->k; c++)
        fields += x->fm_known[c] != 0;
    if (fields >= x->k) /* all fields known: the full test decides (gmi_run_model_choice) */
        return GM_OK;
    double t0 = gmi_now();
    const gm_job *job = x->job;
    const double *pos = job->params.geodesics.method == GM_GEODESICS_FMM
                            ? gm_mesh_positions(job->mesh)
                            : NULL; /* the heat method may cut below a chord */
    if (gm_isometry_bound(x->fm, x->nv, x->cons, x->k, x->fm_known, pos, &in->isometry))
        return gmi_error_nomem(err, "model choice");
    x->iso_scale = in->isometry.scale;
    if (need > 0 && !(in->isometry.spread >= need)) {
        in->model_seconds += gmi_now() - t0;
        return GM_OK;
    }
    *decided = 1;
    camera_test t = {NULL, x->camera, 0, NULL, x->camera_first_margin, 1}; /* sees every pin */
    t.fit = best_camera(in);
    return choose(x, GM_MODEL_CAMERA, &t, t0, err);
}
