/*
 * The method end to end (SPEC section 2, steps 1–7, and section 3), see pipeline.h. This
 * file drives the stages and holds the deformations and the mesh geodesics; the model
 * choice, the image side and the matching, the texture and the report's warnings have
 * files of their own (pipeline_internal.h). Each stage is timed, reports progress on its
 * own stage and can be canceled; every exit path frees what the run made (the caller's
 * reusable state is only borrowed).
 */
#include <math.h>
#include <string.h>

#include <geomask/pipeline.h>

#include "geodesics/geodesics_internal.h"
#include "pipeline/pipeline_internal.h"

/* A stage's memory peak is taken since the previous stage ended (no mark here), so what
 * runs between two stages (the outlier re-solve, the model choice) counts in the next. */
gm_status gmi_stage_begin(gmi_run *x, gm_stage s, gmi_ticker *tk, double *t0)
{
    gmi_ticker_init(tk, x->progress, s);
    *t0 = gmi_now();
    return gmi_tick_force(tk, 0.0);
}

gm_status gmi_stage_end(gmi_run *x, gm_stage s, gmi_ticker *tk, double t0)
{
    x->r->info.seconds[s] = gmi_now() - t0;
    x->r->info.memory_stage_peak[s] = gmi_account_mark(&x->r->account);
    return gmi_tick_force(tk, 1.0);
}

/* The lattice step of a deformation with n anchors (params.grid_step; 0: automatic). */
static int grid_step_of(const gmi_run *x, size_t n)
{
    int s = x->job->params.grid_step;
    return s > 0 ? gm_grid_step_clamp(x->w, x->h, s) : gm_grid_auto_step(x->w, x->h, n);
}

/* The run's coarse lattice for `step`, made on first use (its solvers' state is built by
 * the first deformation on it, as on the full grid; a few milliseconds at 257²). */
static gm_status step_grid(gmi_run *x, int step, const gm_grid **out, gm_error *err)
{
    int slot = GMI_STEP_GRIDS - 1;
    for (int i = 0; i < GMI_STEP_GRIDS; i++) {
        if (x->step_grid[i] && x->step_of[i] == step) {
            *out = x->step_grid[i];
            return GM_OK;
        }
        if (!x->step_grid[i] && slot == GMI_STEP_GRIDS - 1)
            slot = i;
    }
    gm_grid_free(x->step_grid[slot]);
    x->step_grid[slot] = NULL;
    gm_grid_stats gs;
    gm_status st = gm_grid_create(gm_grid_step_extent(x->w, step), gm_grid_step_extent(x->h, step),
                                  &x->step_grid[slot], &gs, err);
    x->step_of[slot] = step;
    *out = x->step_grid[slot];
    return st;
}

/* One deformation onto anchors, xyz the W × H surface; `start` (NULL: none) is a surface
 * to start from (a kept result's, or this run's before a re-solve), which multigrid
 * converges from in fewer iterations (the direct solver ignores it). With a grid step above
 * 1 the solve runs on the coarse lattice (grid.h, "Grid steps") and is interpolated. */
static gm_status deform(gmi_run *x, gm_stage s, const gm_grid_anchor *a, size_t n,
                        const double *start, double *xyz, gm_deform_stats *stats, gm_error *err)
{
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.smoothness = x->job->params.smoothness;
    o.solver = x->job->params.solver;
    o.threads = x->job->params.threads;
    const int step = grid_step_of(x, n);
    gm_status st;
    if (step > 1) {
        const gm_grid *g = NULL;
        if ((st = step_grid(x, step, &g, err)) != GM_OK)
            return st;
        return gm_deform_stepped(g, x->w, x->h, step, &o, a, n, s, x->progress, start, xyz, stats,
                                 err);
    }
    gm_deform *d = NULL;
    st = gm_deform_create_ex(x->grid, &o, a, n, s, x->progress, &d, err);
    if (st == GM_OK && start) {
        if (start != xyz)
            memcpy(xyz, start, (size_t)(x->w * x->h) * 3 * sizeof *xyz);
        st = gm_deform_solve_from(d, xyz, stats, x->progress, err);
    } else if (st == GM_OK) {
        st = gm_deform_solve(d, xyz, stats, x->progress, err);
    }
    gm_deform_free(d);
    stats->grid_step = 1;
    stats->upsample_seconds = 0;
    return st;
}

gm_status gmi_solve_initial(gmi_run *x, gm_stage stage, const double *start, gm_error *err)
{
    const double *pos = gm_mesh_positions(x->job->mesh);
    gm_grid_anchor *a = gmi_malloc_array(x->k, sizeof *a);
    if (!a)
        return gmi_error_nomem(err, "initial deformation");
    for (size_t c = 0; c < x->k; c++) {
        const double *p = pos + 3 * x->cons[c].vertex;
        a[c] = (gm_grid_anchor){x->cons[c].x, x->cons[c].y, {p[0], p[1], p[2]}, 1.0};
    }
    gm_status st = deform(x, stage, a, x->k, start, x->r->initial, &x->r->info.deform_initial, err);
    gmi_free(a);
    return st;
}

/* The caller's grid for this size, or one made for the run. */
static gm_status take_grid(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    if (job->grid && gm_grid_width(job->grid) == x->w && gm_grid_height(job->grid) == x->h) {
        x->grid = job->grid;
        x->r->info.grid_reused = 1;
        return GM_OK;
    }
    gm_status st = gm_grid_create(x->w, x->h, &x->own_grid, &x->r->info.grid, err);
    x->grid = x->own_grid;
    return st;
}

static gm_status solve_initial_warm(gmi_run *x, gm_stage stage, gm_error *err)
{
    x->r->initial = gmi_malloc_array((size_t)(x->w * x->h), 3 * sizeof(double));
    if (!x->r->initial)
        return gmi_error_nomem(err, "initial deformation");
    const gm_result *prev = gmi_kept_warm(x);
    return gmi_solve_initial(x, stage, prev ? prev->initial : NULL, err);
}

/* Whether the initial solve may wait for the model choice: with the camera model nothing
 * reads the initial surface (the matches are projections), so unless initial.ply is asked
 * for, a job whose model may be the camera solves it only once another model is chosen.
 * Measured on Igea 33K, 512², camera: 0.43 s of a 3.0 s cold job, 0.68 s of a moved pin. */
static int initial_may_wait(const gmi_run *x)
{
    const gm_params *p = &x->job->params;
    return !x->job->initial_only && !(p->outputs & GM_OUTPUT_INITIAL) &&
           (p->model == GM_MODEL_AUTO || p->model == GM_MODEL_CAMERA);
}

static gm_status deform_initial(gmi_run *x, gm_error *err)
{
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_DEFORM_INITIAL, &tk, &t0);
    if (st != GM_OK || (st = take_grid(x, err)) != GM_OK)
        return st;
    if (initial_may_wait(x))
        x->initial_deferred = 1;
    else if ((st = solve_initial_warm(x, GM_STAGE_DEFORM_INITIAL, err)) != GM_OK)
        return st;
    return gmi_stage_end(x, GM_STAGE_DEFORM_INITIAL, &tk, t0);
}

/* After the model choice (and the outlier check: the constraints in use are final). The
 * late solve counts as initial deformation; its progress is reported at the start of the
 * image-geodesics stage, as the outlier check's re-solve, so that stages stay in order. */
gm_status gmi_initial_when_needed(gmi_run *x, gm_error *err)
{
    if (!x->initial_deferred)
        return GM_OK;
    x->initial_deferred = 0;
    gm_result_info *in = &x->r->info;
    if (x->model == GM_MODEL_CAMERA) {
        in->stages_skipped |= 1u << GM_STAGE_DEFORM_INITIAL;
        in->stages_unneeded |= 1u << GM_STAGE_DEFORM_INITIAL;
        in->seconds[GM_STAGE_DEFORM_INITIAL] = 0;
        return GM_OK;
    }
    double t0 = gmi_now();
    gm_status st = solve_initial_warm(x, GM_STAGE_GEODESICS_IMAGE, err);
    in->seconds[GM_STAGE_DEFORM_INITIAL] += gmi_now() - t0;
    return st;
}

/* The fields of constraints list[0 .. n) into fm, from the cache or computed (and cached);
 * each one marked known. With compute = 0, only those the cache has. */
static gm_status fields_for(gmi_run *x, const size_t *list, size_t n, int compute, gm_error *err)
{
    const gm_job *job = x->job;
    gm_geosource *src = gmi_malloc_array(n ? n : 1, sizeof *src);
    size_t *slot = gmi_malloc_array(n ? n : 1, sizeof *slot);
    float *tmp = NULL;
    gm_status st = GM_OK;
    if (!src || !slot) {
        st = gmi_error_nomem(err, "mesh distance fields");
        goto done;
    }
    gm_geofield_header key;
    memset(&key, 0, sizeof key);
    memcpy(key.mesh_digest, gm_mesh_digest(job->mesh), sizeof key.mesh_digest);
    key.params = job->params.geodesics;
    key.params.threads = 0;
    key.count = x->nv;
    size_t missing = 0;
    for (size_t i = 0; i < n; i++) {
        size_t c = list[i];
        key.source_vertex = x->cons[c].vertex;
        if (job->cache && job->cache->load && !x->fm_probed[c] &&
            job->cache->load(job->cache->user, &key, x->fm + c * x->nv)) {
            x->r->info.cache_hits++;
            x->fm_known[c] = 1;
            continue;
        }
        x->fm_probed[c] = 1; /* one lookup each: a miss is not asked again (nor counted) */
        src[missing] = (gm_geosource){x->cons[c].vertex, 0, 0};
        slot[missing++] = c;
    }
    if (!compute || !missing)
        goto done;
    x->r->info.cache_misses += missing;
    double tp = gmi_now();
    if ((st = gm_geosurface_prepare(x->mesh_surface, GM_STAGE_GEODESICS_MESH, x->progress, err)) !=
        GM_OK)
        goto done;
    x->r->info.geodesics_mesh_prepare_seconds += gmi_now() - tp;
    tmp = gmi_malloc_array(missing * x->nv, sizeof *tmp);
    if (!tmp) {
        st = gmi_error_nomem(err, "mesh distance fields");
        goto done;
    }
    if ((st = gm_geodesics_compute(x->mesh_surface, src, missing, tmp, GM_STAGE_GEODESICS_MESH,
                                   x->progress, err)) != GM_OK)
        goto done;
    for (size_t m = 0; m < missing; m++) {
        memcpy(x->fm + slot[m] * x->nv, tmp + m * x->nv, x->nv * sizeof *tmp);
        x->fm_known[slot[m]] = 1;
        if (job->cache && job->cache->store) {
            key.source_vertex = src[m].vertex;
            job->cache->store(job->cache->user, &key, tmp + m * x->nv);
        }
    }
done:
    gmi_free(src);
    gmi_free(slot);
    gmi_free(tmp);
    return st;
}

/* Up to `most` constraints whose field is not known yet, in order, into list; how many. */
static size_t unknown_fields(const gmi_run *x, size_t most, size_t *list)
{
    size_t n = 0;
    for (size_t c = 0; c < x->k && n < most; c++)
        if (!x->fm_known[c])
            list[n++] = c;
    return n;
}

/* Stage geodesics_mesh: every constraint's field, or (the camera first, model_choice.c)
 * only as many as show that the camera runs; *camera = 1 then. */
static gm_status geodesics_mesh(gmi_run *x, int *camera, gm_error *err)
{
    const gm_job *job = x->job;
    *camera = 0;
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_GEODESICS_MESH, &tk, &t0);
    if (st != GM_OK)
        return st;
    gm_geodesic_params gp = job->params.geodesics;
    gp.threads = job->params.threads;
    if (job->mesh_surface && gm_geosurface_point_count(job->mesh_surface) == x->nv) {
        x->mesh_surface = job->mesh_surface;
        x->r->info.mesh_surface_reused = 1;
    } else {
        if ((st = gm_geosurface_from_mesh(job->mesh, &gp, &x->own_mesh_surface, err)) != GM_OK)
            return st;
        x->mesh_surface = x->own_mesh_surface;
    }
    x->fm = gmi_malloc_array(x->k * x->nv, sizeof *x->fm);
    x->fm_known = gmi_calloc(x->k ? x->k : 1, 1);
    x->fm_probed = gmi_calloc(x->k ? x->k : 1, 1);
    size_t *list = gmi_malloc_array(x->k ? x->k : 1, sizeof *list);
    if (!x->fm || !x->fm_known || !x->fm_probed || !list) {
        gmi_free(list);
        return gmi_error_nomem(err, "mesh distance fields");
    }
    double need;
    st = gmi_camera_first(x, &need, err);
    /* the camera first: the fields the cache has cost nothing, then a batch at a time */
    if (st == GM_OK && need > 0)
        st = fields_for(x, list, unknown_fields(x, x->k, list), 0, err);
    /* a batch: one source per thread the marcher spreads them over */
    for (size_t batch = (size_t)gmi_geo_threads(x->mesh_surface, x->k); st == GM_OK && need >= 0;) {
        if ((st = gmi_camera_settle(x, need, camera, err)) != GM_OK || *camera)
            break;
        size_t n = unknown_fields(x, batch, list);
        if (!n)
            break;
        st = fields_for(x, list, n, 1, err);
    }
    if (st == GM_OK && !*camera)
        st = fields_for(x, list, unknown_fields(x, x->k, list), 1, err);
    gmi_free(list);
    if (st != GM_OK)
        return st;
    return gmi_stage_end(x, GM_STAGE_GEODESICS_MESH, &tk, t0);
}

/* With the camera model, a matched vertex's σ is multiplied by how squarely the camera sees
 * it (gm_camera_facing of its area-weighted normal), at least GMI_FACING_FLOOR.
 * The final surface is one height field over the image; a vertex seen edge-on packs a
 * long stretch of depth into a pixel or two, so anchoring it at full σ pulls the thin
 * plate into combs and spikes along every silhouette. An anchor weighing σ·cos θ (a row
 * weight: σ² cos² θ in the normal equations) lets the surface pass smoothly by them.
 * Measured, the grid's second differences p99.9 in median edges / fit_mean (of the
 * diagonal), full σ → cos θ → cos² θ: spot 1024² 2.33 / 8.5e-4 → 0.80 / 3.9e-3 → 0.47 /
 * 6.7e-3, camelhead 24.6 / 1.7e-3 → 11.3 / 7.3e-3 → 8.6 / 1.4e-2, igea 512² 4.14 / 8.0e-4
 * → 1.69 / 1.5e-3 → 0.97 / 2.6e-3, eight from +z (test_pipeline_closed) fit 6.3e-3 →
 * 3.4e-2 → 5.4e-2 (29 % of its matched vertices are seen within 6° of edge-on).
 * cos θ: the previews lose their combs at half cos² θ's cost in fit. What it does not see
 * is an occlusion edge between two layers that both face the camera (camelhead's muzzle
 * over its head). The texture does not move: the camera's uv are its projections. */
#define GMI_FACING_FLOOR 0.02

/* The final surface (SPEC step 5): the constraints in use (ω) and every vertex with a
 * match (σ; with the camera model σ·cos θ, see GMI_FACING_FLOOR) at its final texture
 * position, so that the surface passes where the texture puts each vertex. */
static gm_status deform_final(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    const double *pos = gm_mesh_positions(job->mesh);
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_DEFORM_FINAL, &tk, &t0);
    if (st != GM_OK)
        return st;
    /* a position the uv solve put outside the image is not a texture position (stage uv
     * leaves such vertices without uv) */
    for (size_t v = 0; v < x->nv; v++) {
        double *p = x->r->uvpx + 2 * v;
        if (!(p[0] >= 0 && p[1] >= 0 && p[0] <= (double)x->w && p[1] <= (double)x->h))
            p[0] = p[1] = GMI_NAN;
    }
    size_t n = x->k;
    for (size_t v = 0; v < x->nv && job->params.sigma > 0; v++)
        n += x->has_data[v] && isfinite(x->r->uvpx[2 * v]);
    gm_grid_anchor *a = gmi_malloc_array(n, sizeof *a);
    uint8_t *is_constraint = gmi_calloc(x->nv ? x->nv : 1, 1);
    x->r->surface = gmi_malloc_array((size_t)(x->w * x->h), 3 * sizeof(double));
    double *normal = NULL;
    if (x->model == GM_MODEL_CAMERA &&
        (normal = gmi_malloc_array(x->nv ? x->nv : 1, 3 * sizeof *normal)) != NULL)
        gmi_vertex_normal_sums(pos, x->nv, gm_mesh_triangles(job->mesh),
                               gm_mesh_triangle_count(job->mesh), normal);
    if (!a || !is_constraint || !x->r->surface || (x->model == GM_MODEL_CAMERA && !normal)) {
        gmi_free(a), gmi_free(is_constraint), gmi_free(normal);
        return gmi_error_nomem(err, "final deformation");
    }
    size_t m = 0;
    for (size_t c = 0; c < x->k; c++) {
        const double *p = pos + 3 * x->cons[c].vertex;
        is_constraint[x->cons[c].vertex] = 1;
        a[m++] =
            (gm_grid_anchor){x->cons[c].x, x->cons[c].y, {p[0], p[1], p[2]}, job->params.omega};
    }
    for (size_t v = 0; v < x->nv && m < n && job->params.sigma > 0; v++) {
        const double *px = x->r->uvpx + 2 * v;
        if (is_constraint[v] || !x->has_data[v] || !isfinite(px[0]))
            continue;
        const double *p = pos + 3 * v;
        double w = job->params.sigma;
        if (normal)
            w *= fmax(gm_camera_facing(&x->camera, p, normal + 3 * v), GMI_FACING_FLOOR);
        a[m++] = (gm_grid_anchor){px[0], px[1], {p[0], p[1], p[2]}, w};
    }
    gmi_free(is_constraint), gmi_free(normal);
    const gm_result *prev = gmi_kept_warm(x);
    st = deform(x, GM_STAGE_DEFORM_FINAL, a, m, prev ? prev->surface : NULL, x->r->surface,
                &x->r->info.deform_final, err);
    gmi_free(a);
    if (st != GM_OK)
        return st;
    return gmi_stage_end(x, GM_STAGE_DEFORM_FINAL, &tk, t0);
}

/* Stages geodesics_mesh to matching (SPEC steps 2–4, 2.7), what the matching left kept. */
static gm_status match_stages(gmi_run *x, gm_error *err)
{
    int camera = 0;
    gm_status st = geodesics_mesh(x, &camera, err);
    if (st == GM_OK && !camera && (st = gmi_run_outliers(x, err)) == GM_OK)
        st = gmi_run_model_choice(x, err);
    if (st == GM_OK && (st = gmi_initial_when_needed(x, err)) == GM_OK &&
        (st = gmi_run_geodesics_image(x, err)) == GM_OK && (st = gmi_run_matching(x, err)) == GM_OK)
        st = gmi_kept_matched(x, err);
    return st;
}

/* A restored run: the grid for the final deformation, and each stage taken from the kept
 * state reported begun and done, so that progress runs through the stages in order. */
static gm_status skip_restored(gmi_run *x, gm_error *err)
{
    gm_status st = take_grid(x, err);
    for (int s = GM_STAGE_DEFORM_INITIAL; st == GM_OK && s <= GM_STAGE_MATCHING; s++) {
        gmi_ticker tk;
        double t0;
        if ((st = gmi_stage_begin(x, (gm_stage)s, &tk, &t0)) == GM_OK)
            st = gmi_tick_force(&tk, 1.0);
    }
    if (st == GM_OK)
        st = gmi_kept_matched(x, err);
    return st;
}

static gm_status check_job(const gm_job *job, gm_error *err)
{
    if (!job || !job->mesh || !job->image || (!job->constraints && job->k))
        return gmi_error(err, GM_E_INVALID_ARG,
                         "gm_pipeline_run: missing mesh, image or "
                         "constraints");
    gm_status st = gm_params_check(&job->params, err);
    if (st != GM_OK)
        return st;
    if (job->params.weld) /* checked on the welded mesh (gmi_weld_job) */
        return GM_OK;
    return gm_constraints_validate(job->constraints, job->k, job->mesh, gm_image_width(job->image),
                                   gm_image_height(job->image), err);
}

static gm_status run_stages(const gm_job *job, const gm_progress *progress, gm_result *result,
                            gm_error *err)
{
    gm_status st;
    double t_start = gmi_now();
    gmi_run x;
    memset(&x, 0, sizeof x);
    x.job = job;
    x.progress = progress;
    x.nv = gm_mesh_vertex_count(job->mesh);
    x.w = gm_image_width(job->image);
    x.h = gm_image_height(job->image);
    x.r = result;
    x.k = job->k;
    x.cons = gmi_malloc_array(job->k, sizeof *x.cons);
    x.origin = gmi_malloc_array(job->k, sizeof *x.origin);
    if (!x.cons || !x.origin) {
        gmi_free(x.cons), gmi_free(x.origin);
        return gmi_error_nomem(err, "constraints");
    }
    memcpy(x.cons, job->constraints, job->k * sizeof *x.cons);
    for (size_t c = 0; c < job->k; c++)
        x.origin[c] = c;
    gm_result_info *info = &x.r->info;
    info->seconds[GM_STAGE_LOAD] = job->load_seconds;
    info->k_given = (int64_t)job->k;
    info->width = x.w;
    info->height = x.h;
    info->pixels = x.w * x.h;
    info->vertices = (int64_t)x.nv;
    info->faces = (int64_t)gm_mesh_face_count(job->mesh);
    info->point_cloud = gm_mesh_is_cloud(job->mesh);
    info->triangles = (int64_t)gm_mesh_triangle_count(job->mesh);
    info->k = (int64_t)job->k;
    /* the summary's findings go into the report's warnings (SPEC section 1: reported, not
     * errors); its diagonal is SPEC section 3's diag. A kept result on the same mesh (by
     * content) has it (measured 5.5 ms on Igea 33K, 49 ms on Nefertiti 200K, best of 7) */
    double t_summary = gmi_now();
    const gm_mesh_summary *kept = gmi_kept_mesh_summary(job);
    if (kept) {
        x.mesh_summary = *kept;
    } else if ((st = gm_mesh_summarize(job->mesh, &x.mesh_summary, err)) != GM_OK) {
        gmi_free(x.cons), gmi_free(x.origin);
        return st;
    }
    info->seconds[GM_STAGE_LOAD] += gmi_now() - t_summary;
    info->diag = x.mesh_summary.diagonal;
    info->threshold_abs = job->params.threshold * info->diag * (double)job->k;
    info->previous_used = gmi_kept_warm(&x) != NULL;
    int restored = 0;
    if ((st = gmi_kept_restore(&x, &restored, err)) == GM_OK && restored)
        st = skip_restored(&x, err);
    else if (st == GM_OK && (st = deform_initial(&x, err)) == GM_OK && !job->initial_only)
        st = match_stages(&x, err);
    if (st == GM_OK && !job->initial_only && (st = deform_final(&x, err)) == GM_OK)
        st = gmi_run_texture(&x, err);
    if (st == GM_OK)
        gmi_advise(&x);
    if (st == GM_OK) /* last: it takes the run's constraints and visibility */
        st = gmi_kept_record(&x, err);
    if (x.own_grid)
        gm_grid_stats_get(x.own_grid, &info->grid);
    gmi_free(x.fm);
    gmi_free(x.tri_visible);
    gmi_free(x.fm_known);
    gmi_free(x.fm_probed);
    gmi_free(x.has_data);
    gmi_free(x.fs);
    gmi_free(x.cons);
    gmi_free(x.origin);
    gm_geosurface_free(x.own_mesh_surface);
    gm_grid_free(x.own_grid);
    for (int i = 0; i < GMI_STEP_GRIDS; i++)
        gm_grid_free(x.step_grid[i]);
    if (st != GM_OK)
        return st;
    info->total_seconds = gmi_now() - t_start + job->load_seconds;
    return GM_OK;
}

gm_status gm_pipeline_run(const gm_job *job, const gm_progress *progress, gm_result **out,
                          gm_error *err)
{
    *out = NULL;
    gm_status st = check_job(job, err);
    if (st != GM_OK)
        return st;
    gm_result *r = gmi_calloc(1, sizeof *r);
    if (!r)
        return gmi_error_nomem(err, "result");
    gm_estimate_memory(job->mesh, gm_image_width(job->image), gm_image_height(job->image), job->k,
                       &job->params, &r->info.memory_estimate);
    gmi_account *caller = gmi_account_current();
    gmi_account_enter(&r->account);
    if (!job->params.weld) {
        st = run_stages(job, progress, r, err);
    } else {
        gmi_welded w;
        if ((st = gmi_weld_job(job, &w, err)) == GM_OK) {
            st = run_stages(&w.job, progress, r, err);
            if (st == GM_OK)
                st = gmi_unweld(&w, job, r, err);
            r->info.welded = (int64_t)w.merged;
            if (st == GM_OK && w.merged)
                gmi_warn(r, "welded %zu duplicate vertices (params.weld)", w.merged);
            gmi_weld_free(&w);
        }
    }
    gmi_account_enter(caller);
    r->info.memory_peak = atomic_load(&r->account.high);
    if (st != GM_OK) {
        gm_result_free(r);
        return st;
    }
    *out = r;
    return GM_OK;
}
