/*
 * Kept state (SPEC section 2: "a re-run with kept state redoes that step alone"): what a
 * previous result, passed as gm_job.previous, offers a run.
 *
 * Warm starts: the result of a job on the same mesh (by content) and image size holds
 * surfaces close to this run's whenever a few constraints moved; multigrid starts from
 * them (gm_deform_solve_from). A start only changes how many iterations the solve takes,
 * never what it converges to, so any previous result of the right size is a valid one.
 *
 * Skipped stages: ω and σ weigh the final deformation only; the texture positions come
 * from the matching, which precedes it (SPEC 2.5). So when the job differs from the one
 * that made the previous result in omega, sigma, outputs or threads alone, the stages
 * deform_initial, geodesics_mesh, geodesics_image and matching would compute exactly what
 * the previous run computed, and their results are copied from it instead: the initial
 * surface, the constraints in use (after the outlier check), the model and its camera,
 * the matches and the positions the uv solve gave them, with their figures. The image
 * must be the same by content (its digest): no stage before the final deformation reads
 * its pixels today, but "the same job with another ω" is the contract, not "any image of
 * that size". The solver counts: direct and multigrid surfaces differ within the
 * multigrid tolerance, and the matching follows the initial surface.
 */
#include <math.h>
#include <string.h>

#include "pipeline/pipeline_internal.h"

/* The stages a restored run takes from the previous result. */
#define RESTORED_STAGES                                                                            \
    ((1u << GM_STAGE_DEFORM_INITIAL) | (1u << GM_STAGE_GEODESICS_MESH) |                           \
     (1u << GM_STAGE_GEODESICS_IMAGE) | (1u << GM_STAGE_MATCHING))

void gmi_kept_free(gmi_kept *k)
{
    gmi_free(k->user);
    gmi_free(k->cons);
    gmi_free(k->origin);
    gmi_free(k->tri_visible);
    gmi_free(k->uvpx);
    memset(k, 0, sizeof *k);
}

const gm_result *gmi_kept_warm(const gmi_run *x)
{
    const gm_result *p = x->job->previous;
    if (!p || !(p->initial || p->surface) || p->info.width != x->w || p->info.height != x->h ||
        memcmp(p->kept.mesh_digest, gm_mesh_digest(x->job->mesh), sizeof p->kept.mesh_digest))
        return NULL;
    return p;
}

const gm_mesh_summary *gmi_kept_mesh_summary(const gm_job *job)
{
    const gm_result *p = job->previous; /* its digest and summary are recorded together */
    if (!p || memcmp(p->kept.mesh_digest, gm_mesh_digest(job->mesh), sizeof p->kept.mesh_digest))
        return NULL;
    return &p->kept.mesh_summary;
}

static int same_geodesics(const gm_geodesic_params *a, const gm_geodesic_params *b)
{
    return a->method == b->method && a->heat_time == b->heat_time;
}

/* A field added to gm_params must be sorted here: read by a stage before the final
 * deformation (compared below) or not (omega, sigma, outputs, threads, relief_*: written
 * after every stage). 64-bit layout. */
_Static_assert(sizeof(void *) != 8 || sizeof(gm_params) == 144,
               "gm_params changed: decide whether same_params compares the new field");

/* Every parameter a stage before the final deformation reads. */
static int same_params(const gm_params *a, const gm_params *b)
{
    return a->smoothness == b->smoothness && a->solver == b->solver &&
           a->threshold == b->threshold && a->mismatch_ratio[0] == b->mismatch_ratio[0] &&
           a->mismatch_ratio[1] == b->mismatch_ratio[1] &&
           same_geodesics(&a->geodesics, &b->geodesics) && a->subpixel == b->subpixel &&
           a->uv_fill == b->uv_fill && a->image_step == b->image_step &&
           a->grid_step == b->grid_step && a->keep_folds == b->keep_folds &&
           a->keep_outliers == b->keep_outliers && a->model == b->model &&
           a->uv_solve == b->uv_solve && a->weld == b->weld;
}

static int same_constraints(const gm_constraint *a, const gm_constraint *b, size_t k)
{
    for (size_t c = 0; c < k; c++)
        if (a[c].vertex != b[c].vertex || a[c].x != b[c].x || a[c].y != b[c].y)
            return 0;
    return 1;
}

static void *dup(const void *src, size_t n, size_t size, int *ok)
{
    if (!src || n == 0)
        return NULL;
    void *d = gmi_malloc_array(n, size);
    if (d)
        memcpy(d, src, n * size);
    else
        *ok = 0;
    return d;
}

/* The previous run's figures of the restored stages; their times are this run's (none). */
static void restore_info(gm_result_info *in, const gm_result_info *p)
{
    in->k = p->k;
    in->threshold_abs = p->threshold_abs;
    in->candidates = p->candidates;
    in->matched = p->matched;
    in->unmatched = p->unmatched;
    in->folded = p->folded;
    in->border_matches = p->border_matches;
    in->deform_initial = p->deform_initial;
    in->deform_initial.setup_seconds = in->deform_initial.assemble_seconds = 0;
    in->deform_initial.factor_seconds = in->deform_initial.solve_seconds = 0;
    in->image_step = p->image_step;
    in->match_walk_exact = p->match_walk_exact;
    in->model = p->model;
    in->camera_affine = p->camera_affine;
    in->camera_perspective = p->camera_perspective;
    in->camera_is_perspective = p->camera_is_perspective;
    in->camera_threshold = p->camera_threshold;
    in->isometry = p->isometry;
    in->isometry_threshold = p->isometry_threshold;
    in->visible = p->visible;
    in->uv_solve = p->uv_solve;
    in->uv_solve.seconds = 0;
    in->uv_energy = p->uv_energy;
    in->uv_shift_median = p->uv_shift_median;
    in->uv_shift_p95 = p->uv_shift_p95;
    in->uv_shift_max = p->uv_shift_max;
    in->n_hidden = p->n_hidden;
    in->n_outliers = p->n_outliers;
    in->n_pairs = p->n_pairs;
    in->stages_skipped = RESTORED_STAGES;
    in->stages_unneeded = p->stages_unneeded;
}

gm_status gmi_kept_restore(gmi_run *x, int *restored, gm_error *err)
{
    *restored = 0;
    const gm_job *job = x->job;
    const gm_result *p = gmi_kept_warm(x);
    if (!p || job->initial_only || !p->kept.complete || p->kept.user_k != job->k ||
        memcmp(p->kept.image_digest, gm_image_digest(job->image), sizeof p->kept.image_digest) ||
        !same_params(&p->kept.params, &job->params) ||
        !same_constraints(p->kept.user, job->constraints, job->k) ||
        (!p->initial && (job->params.outputs & GM_OUTPUT_INITIAL)))
        return GM_OK; /* (a camera job without initial.ply has no initial surface to give) */
    const gmi_kept *k = &p->kept;
    gm_result *r = x->r;
    const size_t nv = x->nv, nn = (size_t)(x->w * x->h), nt = gm_mesh_triangle_count(job->mesh);
    int ok = 1;
    r->initial = dup(p->initial, nn, 3 * sizeof(double), &ok);
    r->pixels = dup(p->pixels, nv, 2 * sizeof(double), &ok);
    r->uvpx = dup(k->uvpx, nv, 2 * sizeof(double), &ok);
    r->hidden = dup(p->hidden, p->info.n_hidden, sizeof *p->hidden, &ok);
    r->outliers = dup(p->outliers, p->info.n_outliers, sizeof *p->outliers, &ok);
    r->pairs = dup(p->pairs, 2 * p->info.n_pairs, sizeof *p->pairs, &ok);
    r->ratio = dup(p->ratio, k->k * k->k, sizeof *p->ratio, &ok);
    x->tri_visible = dup(k->tri_visible, nt + 1, 1, &ok);
    x->has_data = gmi_malloc_array(nv ? nv : 1, 1);
    gm_constraint *cons = dup(k->cons, k->k, sizeof *k->cons, &ok);
    size_t *origin = dup(k->origin, k->k, sizeof *k->origin, &ok);
    if (!ok || !x->has_data || (p->initial && !r->initial) || !r->uvpx || !r->pixels ||
        (k->k && (!cons || !origin))) {
        gmi_free(cons), gmi_free(origin);
        return gmi_error_nomem(err, "kept state");
    }
    gmi_free(x->cons), gmi_free(x->origin);
    x->cons = cons;
    x->origin = origin;
    x->k = k->k;
    for (size_t v = 0; v < nv; v++)
        x->has_data[v] = isfinite(r->pixels[2 * v]) && isfinite(r->pixels[2 * v + 1]);
    x->model = p->info.model;
    x->camera = k->camera;
    x->iso_scale = p->info.isometry.scale;
    restore_info(&r->info, &p->info);
    r->info.hidden = r->hidden;
    r->info.outliers = r->outliers;
    r->info.pairs = r->pairs;
    r->info.ratio = r->ratio;
    *restored = 1;
    return GM_OK;
}

gm_status gmi_kept_matched(gmi_run *x, gm_error *err)
{
    gmi_kept *k = &x->r->kept;
    gmi_free(k->uvpx);
    k->uvpx = gmi_malloc_array(x->nv ? x->nv : 1, 2 * sizeof(double));
    if (!k->uvpx)
        return gmi_error_nomem(err, "kept state");
    memcpy(k->uvpx, x->r->uvpx, 2 * x->nv * sizeof(double));
    return GM_OK;
}

gm_status gmi_kept_record(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    gmi_kept *k = &x->r->kept;
    int ok = 1;
    memcpy(k->mesh_digest, gm_mesh_digest(job->mesh), sizeof k->mesh_digest);
    memcpy(k->image_digest, gm_image_digest(job->image), sizeof k->image_digest);
    k->params = job->params;
    k->user = dup(job->constraints, job->k, sizeof *job->constraints, &ok);
    k->user_k = job->k;
    if (!ok)
        return gmi_error_nomem(err, "kept state");
    /* the run's own arrays move into the result: the run is over */
    k->cons = x->cons;
    k->origin = x->origin;
    k->k = x->k;
    k->tri_visible = x->tri_visible;
    x->cons = NULL;
    x->origin = NULL;
    x->tri_visible = NULL;
    k->camera = x->camera;
    k->mesh_summary = x->mesh_summary;
    k->complete = !job->initial_only && k->uvpx != NULL;
    return GM_OK;
}
