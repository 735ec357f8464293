/*
 * Stages geodesics_image and matching for each model (SPEC sections 2.2–2.4, 2.7), then
 * the robust uv solve over the matches (uv_solve.c):
 *   geodesic   distances over the initial surface from the constraint pixels; the exact
 *              argmin match with sub-pixel refinement (match.h); the fold check.
 *   isometric  distances on the flat image × the fitted scale (the metric an isometric
 *              bending has, whatever its shape), the same argmin, then the match refined
 *              on those exact straight-line distances (a two-unknown least squares per
 *              vertex), which the bilinear interpolant of a grid field cannot give.
 *   camera     no image distances: a visible vertex's match is its projection.
 * Matches on the image's outer pixel ring are dropped: an argmin pinned to the border
 * means the true place is outside the image (measured on the astronaut on Igea: 978 such
 * matches, the cracks' main source after the solve).
 */
#include <math.h>
#include <string.h>

#include "core/dense.h"
#include "pipeline/pipeline_internal.h"

/* Image geodesics are measured on about this many grid nodes (params.image_step 0), then
 * interpolated. The uv error of the ground-truth cases moved by < 0.1 px between 256² and
 * 32² nodes, and 128² would save 0.4 s of a 4 s Igea 512² job, but camelhead (the hardest
 * shared case) lost coverage beyond 256²: 0.384 at step 2, 0.335 at 3, 0.332 at 4. */
#define GMI_IMAGE_NODES 65536.0

/* Flat distances × scale: the isometric model's image fields, on every node. */
static void flat_fields(gmi_run *x)
{
    size_t np = (size_t)(x->w * x->h);
    for (size_t c = 0; c < x->k; c++) {
        float *f = x->fs + c * np;
        double cx = x->cons[c].x, cy = x->cons[c].y;
        for (int64_t j = 0; j < x->h; j++)
            for (int64_t i = 0; i < x->w; i++)
                f[j * x->w + i] =
                    (float)(x->iso_scale * hypot((double)i + 0.5 - cx, (double)j + 0.5 - cy));
    }
}

gm_status gmi_run_geodesics_image(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_GEODESICS_IMAGE, &tk, &t0);
    if (st != GM_OK || x->model == GM_MODEL_CAMERA)
        return st == GM_OK ? gmi_stage_end(x, GM_STAGE_GEODESICS_IMAGE, &tk, t0) : st;
    size_t np = (size_t)(x->w * x->h);
    x->fs = gmi_malloc_array(x->k * np, sizeof *x->fs);
    if (!x->fs)
        return gmi_error_nomem(err, "image distance fields");
    if (x->model == GM_MODEL_ISOMETRIC) {
        x->r->info.image_step = 1;
        flat_fields(x);
        return gmi_stage_end(x, GM_STAGE_GEODESICS_IMAGE, &tk, t0);
    }
    gm_geodesic_params gp = job->params.geodesics;
    gp.threads = job->params.threads;
    gm_geosource *src = gmi_malloc_array(x->k, sizeof *src);
    if (!src)
        return gmi_error_nomem(err, "image distance fields");
    for (size_t c = 0; c < x->k; c++)
        src[c] = (gm_geosource){-1, x->cons[c].x, x->cons[c].y};
    int64_t step = job->params.image_step;
    if (step == 0) { /* automatic: about GMI_IMAGE_NODES measured nodes per image */
        step = (int64_t)floor(sqrt((double)np / GMI_IMAGE_NODES) + 0.5);
        step = step < 1 ? 1 : step > 8 ? 8 : step;
    }
    x->r->info.image_step = step;
    st = gmi_grid_geodesics(x->w, x->h, x->r->initial, &gp, step, src, x->k, x->fs,
                            &x->r->info.geodesics_image_prepare_seconds, x->progress, err);
    gmi_free(src);
    if (st != GM_OK)
        return st;
    return gmi_stage_end(x, GM_STAGE_GEODESICS_IMAGE, &tk, t0);
}

/* Gauss-Newton on Σ_a (s·|p − c_a| − d_a)² from the grid match; a step is kept only when
 * it lowers the sum. */
static void refine_isometric(const gmi_run *x, size_t v, double *p)
{
    const double s = x->iso_scale;
    double cur = 0;
    for (size_t a = 0; a < x->k; a++) {
        double e =
            s * hypot(p[0] - x->cons[a].x, p[1] - x->cons[a].y) - (double)x->fm[a * x->nv + v];
        cur += e * e;
    }
    for (int it = 0; it < 10; it++) {
        double a11 = 0, a12 = 0, a22 = 0, b1 = 0, b2 = 0;
        for (size_t a = 0; a < x->k; a++) {
            double dx = p[0] - x->cons[a].x, dy = p[1] - x->cons[a].y, d = hypot(dx, dy);
            if (!(d > 1e-9))
                continue;
            double e = s * d - (double)x->fm[a * x->nv + v];
            double jx = s * dx / d, jy = s * dy / d;
            a11 += jx * jx, a12 += jx * jy, a22 += jy * jy;
            b1 += jx * e, b2 += jy * e;
        }
        double det = a11 * a22 - a12 * a12;
        if (!(det > 1e-12 * (a11 + a22) * (a11 + a22)))
            return;
        double q[2] = {p[0] - (a22 * b1 - a12 * b2) / det, p[1] - (a11 * b2 - a12 * b1) / det};
        double next = 0;
        for (size_t a = 0; a < x->k; a++) {
            double e =
                s * hypot(q[0] - x->cons[a].x, q[1] - x->cons[a].y) - (double)x->fm[a * x->nv + v];
            next += e * e;
        }
        if (!(next < cur))
            return;
        double moved = fabs(q[0] - p[0]) + fabs(q[1] - p[1]);
        p[0] = q[0], p[1] = q[1], cur = next;
        if (moved < 1e-6)
            return;
    }
}

/* The geodesic and isometric matching: gm_match over the image fields. */
static gm_status match_fields(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    size_t k = x->k;
    int64_t *cv = gmi_malloc_array(k, sizeof *cv);
    double *cp = gmi_malloc_array(2 * k, sizeof *cp);
    uint8_t *cand = gmi_malloc_array(x->nv ? x->nv : 1, 1);
    uint32_t *off = NULL, *nb = NULL;
    x->r->ratio = gmi_malloc_array(k * k, sizeof(double));
    x->r->pairs = gmi_malloc_array(k * k, sizeof(uint32_t));
    gm_status st = GM_OK;
    if (!cv || !cp || !cand || !x->r->ratio || !x->r->pairs) {
        st = gmi_error_nomem(err, "matching");
        goto done;
    }
    for (size_t v = 0; v < x->nv; v++)
        cand[v] = (uint8_t)gm_mesh_vertex_in_face(job->mesh, v);
    for (size_t c = 0; c < k; c++) {
        cv[c] = x->cons[c].vertex;
        cp[2 * c] = x->cons[c].x;
        cp[2 * c + 1] = x->cons[c].y;
        cand[cv[c]] = 0;
    }
    if ((st = gm_mesh_adjacency(job->mesh, &off, &nb, err)) != GM_OK)
        goto done;
    gm_match_input in = {k, x->nv, x->fm, x->w, x->h, x->fs, cv, cp, cand, off, nb};
    gm_match_params mp = {x->r->info.threshold_abs,      job->params.mismatch_ratio[0],
                          job->params.mismatch_ratio[1], job->params.subpixel,
                          job->params.threads,           0};
    gm_match_output out = {x->r->pixels, NULL, x->r->ratio, x->r->pairs, 0, 0, 0, 0, 0, 0, 0};
    if ((st = gm_match(&in, &mp, &out, x->progress, err)) != GM_OK)
        goto done;
    gm_result_info *info = &x->r->info;
    info->candidates = (int64_t)out.candidates;
    info->matched = (int64_t)out.matched;
    info->unmatched = (int64_t)(out.candidates - out.matched);
    info->n_pairs = out.n_pairs;
    info->pairs = x->r->pairs;
    info->ratio = x->r->ratio;
    info->match_walk_exact = out.walk_exact;
    info->match_build_seconds = out.build_seconds;
    info->match_query_seconds = out.query_seconds;
    info->match_subpixel_seconds = out.subpixel_seconds;
    if (x->model == GM_MODEL_ISOMETRIC && job->params.subpixel) {
        double t0 = gmi_now();
        for (size_t v = 0; v < x->nv; v++)
            if (cand[v] && isfinite(x->r->pixels[2 * v]))
                refine_isometric(x, v, x->r->pixels + 2 * v);
        info->match_subpixel_seconds += gmi_now() - t0;
    }
    for (size_t c = 0; c < k; c++) {
        x->r->pixels[2 * cv[c]] = cp[2 * c];
        x->r->pixels[2 * cv[c] + 1] = cp[2 * c + 1];
    }
    if (!job->params.keep_folds) {
        /* cand is free now: reuse it as the constraint mask */
        memset(cand, 0, x->nv ? x->nv : 1);
        for (size_t c = 0; c < k; c++)
            cand[cv[c]] = 1;
        size_t folded = 0;
        if ((st = gmi_drop_folds(job->mesh, x->r->pixels, cand, &folded, err)) != GM_OK)
            goto done;
        info->folded = (int64_t)folded;
        info->matched -= (int64_t)folded;
        info->unmatched += (int64_t)folded;
    }
done:
    gmi_free(cv);
    gmi_free(cp);
    gmi_free(cand);
    gm_mesh_adjacency_free(off, nb);
    return st;
}

/* The camera model: visible vertices take their projection. */
static gm_status match_camera(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    uint8_t *vis = gmi_malloc_array(x->nv ? x->nv : 1, 1);
    x->tri_visible = gmi_malloc_array(gm_mesh_triangle_count(job->mesh) + 1, 1);
    if (!vis || !x->tri_visible) {
        gmi_free(vis);
        return gmi_error_nomem(err, "visibility");
    }
    gm_status st =
        gm_camera_visibility(job->mesh, &x->camera, x->w, x->h, vis, x->tri_visible, err);
    const double *pos = gm_mesh_positions(job->mesh);
    gm_result_info *info = &x->r->info;
    for (size_t v = 0; st == GM_OK && v < x->nv; v++) {
        double *p = x->r->pixels + 2 * v;
        p[0] = p[1] = GMI_NAN;
        info->candidates += gm_mesh_vertex_in_face(job->mesh, v);
        if (!vis[v])
            continue;
        info->visible++;
        gm_camera_project(&x->camera, pos + 3 * v, p, NULL);
    }
    for (size_t c = 0; st == GM_OK && c < x->k; c++) {
        size_t v = (size_t)x->cons[c].vertex;
        info->candidates -= 1;
        x->r->pixels[2 * v] = x->cons[c].x;
        x->r->pixels[2 * v + 1] = x->cons[c].y;
    }
    gmi_free(vis);
    return st;
}

/* Matches within half a pixel of the outermost pixel centres become unmatched. */
static void drop_border(gmi_run *x)
{
    const double lo = 1.0, hx = (double)x->w - 1.0, hy = (double)x->h - 1.0;
    uint8_t *is_c = x->has_data; /* scratch: cleared by the caller afterwards */
    memset(is_c, 0, x->nv);
    for (size_t c = 0; c < x->k; c++)
        is_c[x->cons[c].vertex] = 1;
    for (size_t v = 0; v < x->nv; v++) {
        double *p = x->r->pixels + 2 * v;
        if (is_c[v] || !isfinite(p[0]))
            continue;
        if (p[0] < lo || p[1] < lo || p[0] > hx || p[1] > hy) {
            p[0] = p[1] = GMI_NAN;
            x->r->info.border_matches++;
        }
    }
    x->r->info.matched -= x->r->info.border_matches;
    x->r->info.unmatched += x->r->info.border_matches;
}

/* The energy of the final uv (SPEC 2.6): none with the camera model (its matches are the
 * projection, the truth for what it sees) and with uv_solve none; auto: as rigid as
 * possible with the isometric model, whose test found the image's metric to be the mesh's,
 * as similar as possible with the geodesic one. */
static gm_uv_solve_mode uv_energy(const gmi_run *x)
{
    gm_uv_solve_mode m = x->job->params.uv_solve;
    if (x->model == GM_MODEL_CAMERA || m == GM_UV_SOLVE_NONE)
        return GM_UV_SOLVE_NONE;
    if (m == GM_UV_SOLVE_AUTO)
        return x->model == GM_MODEL_ISOMETRIC ? GM_UV_SOLVE_ARAP : GM_UV_SOLVE_ASAP;
    return m;
}

/* The final positions: the robust uv solve over the matches and the holes between them. */
static gm_status solve_uv(gmi_run *x, gm_uv_solve_mode energy, gm_error *err)
{
    const gm_job *job = x->job;
    size_t nv1 = x->nv ? x->nv : 1;
    uint8_t *region = gmi_malloc_array(nv1, 1);
    double *w = gmi_malloc_array(nv1, sizeof *w);
    int64_t *pin = gmi_malloc_array(x->k, sizeof *pin);
    double *pin_px = gmi_malloc_array(x->k, 2 * sizeof *pin_px);
    double *shift = gmi_malloc_array(nv1, sizeof *shift);
    gm_status st = GM_OK;
    if (!region || !w || !pin || !pin_px || !shift) {
        st = gmi_error_nomem(err, "uv solve");
        goto done;
    }
    size_t holes = 0;
    if (job->params.uv_fill == GM_UV_FILL_HARMONIC)
        st = gm_uv_holes(job->mesh, x->has_data, 0.05, region, &holes, err);
    else
        memset(region, 0, nv1);
    for (size_t v = 0; st == GM_OK && v < x->nv; v++) {
        region[v] |= x->has_data[v];
        w[v] = x->has_data[v] ? 1.0 : 0.0;
    }
    for (size_t c = 0; c < x->k; c++) {
        pin[c] = x->cons[c].vertex;
        pin_px[2 * c] = x->cons[c].x;
        pin_px[2 * c + 1] = x->cons[c].y;
    }
    gm_uv_solve_params up;
    gm_uv_solve_params_init(&up, energy);
    up.scale = x->iso_scale > 0 ? 1.0 / x->iso_scale : 0;
    if (st == GM_OK)
        st = gm_uv_solve(job->mesh, x->r->pixels, w, region, pin, pin_px, x->k, &up, x->r->uvpx,
                         &x->r->info.uv_solve, err);
    size_t n = 0;
    for (size_t v = 0; st == GM_OK && v < x->nv; v++)
        if (x->has_data[v] && isfinite(x->r->uvpx[2 * v]))
            shift[n++] = hypot(x->r->uvpx[2 * v] - x->r->pixels[2 * v],
                               x->r->uvpx[2 * v + 1] - x->r->pixels[2 * v + 1]);
    if (n) {
        gm_result_info *in = &x->r->info;
        in->uv_shift_max = 0;
        for (size_t i = 0; i < n; i++)
            in->uv_shift_max = fmax(in->uv_shift_max, shift[i]);
        in->uv_shift_p95 = gmi_percentile(shift, n, 95);
        in->uv_shift_median = gmi_percentile(shift, n, 50);
    }
done:
    gmi_free(region), gmi_free(w), gmi_free(pin), gmi_free(pin_px), gmi_free(shift);
    return st;
}

gm_status gmi_run_matching(gmi_run *x, gm_error *err)
{
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_MATCHING, &tk, &t0);
    if (st != GM_OK)
        return st;
    size_t nv1 = x->nv ? x->nv : 1;
    x->r->pixels = gmi_malloc_array(nv1, 2 * sizeof(double));
    x->r->uvpx = gmi_malloc_array(nv1, 2 * sizeof(double));
    x->has_data = gmi_malloc_array(nv1, 1);
    if (!x->r->pixels || !x->r->uvpx || !x->has_data)
        return gmi_error_nomem(err, "matching");
    const gm_uv_solve_mode energy = x->r->info.uv_energy = uv_energy(x);
    if (x->model == GM_MODEL_CAMERA) {
        st = match_camera(x, err);
    } else {
        st = match_fields(x, err);
        if (st == GM_OK && energy != GM_UV_SOLVE_NONE)
            drop_border(x); /* the paper's path keeps them */
    }
    gmi_free(x->fs); /* the largest array of a run: gone before the final solve */
    x->fs = NULL;
    if (st != GM_OK)
        return st;
    for (size_t v = 0; v < x->nv; v++)
        x->has_data[v] = isfinite(x->r->pixels[2 * v]) && isfinite(x->r->pixels[2 * v + 1]);
    if (x->model == GM_MODEL_CAMERA) {
        int64_t n = 0;
        for (size_t v = 0; v < x->nv; v++)
            n += x->has_data[v];
        x->r->info.matched = n - (int64_t)x->k;
        x->r->info.unmatched = x->r->info.candidates - x->r->info.matched;
    }
    if (energy != GM_UV_SOLVE_NONE)
        st = solve_uv(x, energy, err);
    else
        memcpy(x->r->uvpx, x->r->pixels, 2 * x->nv * sizeof(double));
    if (st != GM_OK)
        return st;
    return gmi_stage_end(x, GM_STAGE_MATCHING, &tk, t0);
}
