/*
 * Deformation of the image grid (SPEC section 2, steps 1 and 5; geomask/grid.h):
 * gm_grid (the symbolic analysis, per W × H) and gm_deform (one anchor set's factor and
 * solve).
 *
 * The solve. K = SᵀS + CᵀW²C is nearly singular when the anchors are few: its smallest
 * eigenvalues are those of SᵀS, O(N⁻²) relative to the largest, so a plain solve loses
 * digits as the grid grows. Two measures keep the result accurate at every size:
 *   - the unknown is the displacement D from the weighted best affine fit A of the anchors:
 *     K(A + D) = b  ⇔  K D = b - K A = Σ w²c (t - A(g)) - SᵀS A, where the last term
 *     vanishes identically for thin_plate (it annihilates affine maps) and A(g) = c·A
 *     exactly, so the right-hand side is formed from the anchors' fit residuals, without
 *     the cancellation of b - K A, and D is small;
 *   - iterative refinement: r = b_D - K D with K applied matrix-free (S row by row), one
 *     more solve per step, until the correction is negligible (see refine()).
 * The residual reported is ‖b - K P‖ / ‖b‖ of the original normal equations, which r
 * equals in exact arithmetic.
 */
#include <math.h>
#include <pthread.h>
#include <string.h>
#include <time.h>

#include "grid/grid_internal.h"

/* Fractions of the stage: assembly, factorization (gm_deform_create), solve. */
#define F_ASSEMBLED 0.10
#define F_FACTORED  0.80
#define MAX_REFINE  8
/* Refinement stops once the predicted error is below this, relative to the solution's
 * scale: far under any use of the surface, and well above rounding. */
#define CORRECTION_GOAL 1e-10

static const char *const smoothness_names[] = {"thin_plate", "paper"};

const char *gm_smoothness_name(gm_smoothness s)
{
    return (unsigned)s < 2 ? smoothness_names[s] : "unknown";
}

int gm_smoothness_parse(const char *name, gm_smoothness *out)
{
    for (int i = 0; name && i < 2; i++) {
        if (strcmp(name, smoothness_names[i]) == 0) {
            *out = (gm_smoothness)i;
            return 0;
        }
    }
    return -1;
}

/* ------------------------------------------------------------------ anchors */

gm_status gmi_deform_anchor_in(const gm_grid *grid, const gm_grid_anchor *a, size_t index,
                               gmi_anchor *out, gm_error *err)
{
    if (!isfinite(a->x) || !isfinite(a->y) || a->x < 0.0 || a->y < 0.0 || a->x > (double)grid->w ||
        a->y > (double)grid->h)
        return gmi_error_element(err, GM_E_INVALID_ARG, (long)index,
                                 "anchor %zu: pixel (%g, %g) is outside the %lld x %lld image",
                                 index, a->x, a->y, (long long)grid->w, (long long)grid->h);
    if (!isfinite(a->weight) || !(a->weight > 0.0))
        return gmi_error_element(err, GM_E_INVALID_ARG, (long)index,
                                 "anchor %zu: weight %g is not a positive number", index,
                                 a->weight);
    for (int c = 0; c < 3; c++)
        if (!isfinite(a->target[c]))
            return gmi_error_element(err, GM_E_INVALID_ARG, (long)index,
                                     "anchor %zu: target is not finite", index);
    gmi_grid_bilinear(grid->w, grid->h, a->x, a->y, out);
    out->w = a->weight;
    memcpy(out->t, a->target, sizeof out->t);
    return GM_OK;
}

gm_status gmi_deform_check_spread(const gmi_anchor *anchors, size_t n, size_t skip, gm_error *err)
{
    size_t m = n - (skip < n);
    if (m < 3)
        return gmi_error(err, GM_E_INVALID_ARG, "at least 3 anchors are needed (got %zu)", m);
    /* Geometric, unweighted: the thin-plate null space (affine maps) is pinned iff the
     * anchors' effective (clamped) positions span the plane; weights only scale. */
    double mx = 0.0, my = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (i != skip) {
            mx += anchors[i].gx;
            my += anchors[i].gy;
        }
    }
    mx /= (double)m;
    my /= (double)m;
    double sxx = 0.0, sxy = 0.0, syy = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (i == skip)
            continue;
        double dx = anchors[i].gx - mx, dy = anchors[i].gy - my;
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    double tr = sxx + syy, det = sxx * syy - sxy * sxy;
    if (!(tr > 0.0) || det <= 1e-12 * tr * tr)
        return gmi_error(err, GM_E_INVALID_ARG,
                         "the %zu anchors are collinear in the image (they must span the "
                         "plane)",
                         m);
    return GM_OK;
}

/* ------------------------------------------------------------------ gm_deform */

gm_status gmi_deform_refactor(gm_deform *d, gm_error *err)
{
    double t0 = gmi_now();
    gmi_spmat *k = NULL;
    gm_status st = gmi_grid_assemble(d->grid->w, d->grid->h, d->grid->perm, d->grid->pinv, d->kind,
                                     d->anchors, d->n, NULL, 0.0, 0.0, &k, err);
    double t1 = gmi_now();
    gmi_factor *f = NULL;
    if (st == GM_OK)
        st = gmi_factor_create(d->grid->sym, k, &f, err);
    gmi_spmat_free(k);
    if (st != GM_OK)
        return st;
    gmi_factor_free(d->factor);
    d->factor = f;
    gmi_deform_clear_corr(d);
    for (size_t i = 0; i < d->n; i++)
        d->corr_of[i] = -1;
    d->stats.assemble_seconds = t1 - t0;
    return GM_OK;
}

void gm_deform_free(gm_deform *d)
{
    if (!d)
        return;
    gmi_mg_free(d->mg);
    gmi_deform_clear_corr(d);
    gmi_free(d->corr);
    gmi_factor_free(d->factor);
    gmi_free(d->anchors);
    gmi_free(d->corr_of);
    gmi_free(d);
}

static gm_status deform_alloc(const gm_grid *grid, gm_smoothness smoothness,
                              const gm_grid_anchor *anchors, size_t n, gm_stage stage,
                              gm_deform **out, gm_error *err)
{
    gm_deform *d = gmi_calloc(1, sizeof *d);
    if (!d)
        return gmi_error_nomem(err, "deformation");
    d->grid = grid;
    d->kind = smoothness;
    d->stage = stage;
    d->cap = n + 8;
    d->anchors = gmi_malloc_array(d->cap, sizeof *d->anchors);
    d->corr_of = gmi_malloc_array(d->cap, sizeof *d->corr_of);
    if (!d->anchors || !d->corr_of) {
        gm_deform_free(d);
        return gmi_error_nomem(err, "deformation anchors");
    }
    for (size_t i = 0; i < n; i++) {
        gm_status st = gmi_deform_anchor_in(grid, &anchors[i], i, &d->anchors[i], err);
        if (st != GM_OK) {
            gm_deform_free(d);
            return st;
        }
        d->corr_of[i] = -1;
    }
    d->n = n;
    gm_status st = gmi_deform_check_spread(d->anchors, n, n, err);
    if (st != GM_OK) {
        gm_deform_free(d);
        return st;
    }
    *out = d;
    return GM_OK;
}

/* ------------------------------------------------------------------ factorization */

/* The numeric factorization is one CHOLMOD call that cannot report or stop (seconds to a
 * minute on large grids). It runs on a worker thread while the calling thread keeps
 * reporting progress (an estimate from the flop count) and polling cancellation; a
 * cancellation takes effect when the call returns. */
typedef struct factor_job {
    const gmi_symbolic *sym;
    const gmi_spmat *k;
    gmi_factor *f;
    gm_status st;
    gm_error err;
    int done;
    pthread_mutex_t mu;
    pthread_cond_t cv;
} factor_job;

static void *factor_main(void *arg)
{
    factor_job *job = arg;
    gm_status st = gmi_factor_create(job->sym, job->k, &job->f, &job->err);
    pthread_mutex_lock(&job->mu);
    job->st = st;
    job->done = 1;
    pthread_cond_signal(&job->cv);
    pthread_mutex_unlock(&job->mu);
    return NULL;
}

/* Wait for the job, ticking from f0 towards f1; returns GM_E_CANCELED if it was raised. */
static gm_status factor_wait(factor_job *job, gmi_ticker *tk, double flops, double f0, double f1)
{
    const double t0 = gmi_now(), expected = flops / 4e9 + 0.1; /* a modest 4 Gflop/s */
    gm_status st = GM_OK;
    pthread_mutex_lock(&job->mu);
    while (!job->done) {
        struct timespec ts;
        clock_gettime(CLOCK_MONOTONIC, &ts);
        ts.tv_nsec += 100000000L;
        if (ts.tv_nsec >= 1000000000L) {
            ts.tv_sec++;
            ts.tv_nsec -= 1000000000L;
        }
        pthread_cond_timedwait(&job->cv, &job->mu, &ts);
        if (job->done || st != GM_OK)
            continue;
        pthread_mutex_unlock(&job->mu);
        double frac = GMI_MIN(0.95, (gmi_now() - t0) / expected);
        st = gmi_tick(tk, f0 + (f1 - f0) * frac);
        pthread_mutex_lock(&job->mu);
    }
    pthread_mutex_unlock(&job->mu);
    return st;
}

static gm_status factor_with_progress(const gm_grid *grid, const gmi_spmat *k, gmi_ticker *tk,
                                      gmi_factor **out, gm_error *err)
{
    *out = NULL;
    if (!tk->progress) /* nobody listens: no thread */
        return gmi_factor_create(grid->sym, k, out, err);
    factor_job job = {grid->sym,
                      k,
                      NULL,
                      GM_OK,
                      {{0}, 0, -1},
                      0,
                      PTHREAD_MUTEX_INITIALIZER,
                      PTHREAD_COND_INITIALIZER};
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&job.cv, &ca);
    pthread_condattr_destroy(&ca);
    gmi_thread th;
    gm_status st;
    if (gmi_thread_create(&th, factor_main, &job) != 0) {
        st = gmi_factor_create(grid->sym, k, out, err); /* no thread: no reports */
    } else {
        gm_status wait = factor_wait(&job, tk, grid->stats.flops, F_ASSEMBLED, F_FACTORED);
        gmi_thread_join(&th);
        st = job.st;
        if (st != GM_OK && err)
            *err = job.err;
        if (st == GM_OK && wait != GM_OK) {
            gmi_factor_free(job.f);
            job.f = NULL;
            st = gmi_error(err, wait, "deformation canceled");
        }
        *out = job.f;
    }
    pthread_cond_destroy(&job.cv);
    pthread_mutex_destroy(&job.mu);
    return st;
}

void gm_deform_options_init(gm_deform_options *o)
{
    memset(o, 0, sizeof *o);
    o->smoothness = GM_SMOOTHNESS_THIN_PLATE;
    o->solver = GM_SOLVER_AUTO;
    o->tolerance_px = GM_MULTIGRID_TOLERANCE_PX;
}

gm_status gm_deform_create(const gm_grid *grid, gm_smoothness smoothness,
                           const gm_grid_anchor *anchors, size_t n, gm_stage stage,
                           const gm_progress *progress, gm_deform **out, gm_error *err)
{
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.smoothness = smoothness;
    o.solver = GM_SOLVER_DIRECT;
    return gm_deform_create_ex(grid, &o, anchors, n, stage, progress, out, err);
}

/* The direct solver's numeric factorization of the anchors' system. */
static gm_status create_direct(gm_deform *d, gmi_ticker *tk, gm_error *err)
{
    const gm_grid *grid = d->grid;
    double t0 = gmi_now();
    gmi_spmat *k = NULL;
    gm_status st = gmi_grid_need_direct(grid, &d->setup, err);
    if (st == GM_OK)
        st = gmi_grid_assemble(grid->w, grid->h, grid->perm, grid->pinv, d->kind, d->anchors, d->n,
                               tk, 0.0, F_ASSEMBLED, &k, err);
    if (st != GM_OK)
        return st;
    double t1 = gmi_now();
    if ((st = gmi_tick_force(tk, F_ASSEMBLED)) != GM_OK) {
        gmi_spmat_free(k);
        return gmi_error(err, st, "deformation canceled");
    }
    st = factor_with_progress(grid, k, tk, &d->factor, err);
    gmi_spmat_free(k);
    d->stats.assemble_seconds = t1 - t0 - d->setup;
    d->stats.factor_seconds = gmi_now() - t1;
    return st;
}

/* Multigrid: the hierarchy (kept in the grid) and this anchor set's levels. */
static gm_status make_mg(gm_deform *d, double *setup, gm_error *err)
{
    const gmi_mg_hier *h = NULL;
    gm_status st = gmi_grid_need_mg(d->grid, d->kind, &h, setup, err);
    double t0 = gmi_now();
    if (st == GM_OK && !d->mg)
        st = gmi_mg_create(h, d->anchors, d->n, &d->mg, err);
    d->stats.assemble_seconds = gmi_now() - t0;
    d->stats.factor_seconds = 0.0;
    return st;
}

gm_status gm_deform_create_ex(const gm_grid *grid, const gm_deform_options *opt,
                              const gm_grid_anchor *anchors, size_t n, gm_stage stage,
                              const gm_progress *progress, gm_deform **out, gm_error *err)
{
    *out = NULL;
    if (!grid || !opt || (!anchors && n > 0))
        return gmi_error(err, GM_E_INVALID_ARG, "no grid, options or anchors");
    if ((unsigned)opt->smoothness > GM_SMOOTHNESS_PAPER)
        return gmi_error(err, GM_E_INVALID_ARG, "unknown smoothness %d", (int)opt->smoothness);
    if ((unsigned)opt->solver > GM_SOLVER_MULTIGRID)
        return gmi_error(err, GM_E_INVALID_ARG, "unknown solver %d", (int)opt->solver);
    if (!(opt->tolerance_px > 0.0) || !isfinite(opt->tolerance_px))
        return gmi_error(err, GM_E_INVALID_ARG, "multigrid tolerance must be a positive number");
    gm_deform *d = NULL;
    gm_status st = deform_alloc(grid, opt->smoothness, anchors, n, stage, &d, err);
    if (st != GM_OK)
        return st;
    d->solver = gm_grid_pick_solver(grid, opt->solver);
    d->tolerance_px = opt->tolerance_px;
    d->threads = opt->threads;
    d->stats.solver = d->solver;
    gmi_ticker tk;
    gmi_ticker_init(&tk, progress, stage);
    if ((st = gmi_tick_force(&tk, 0.0)) != GM_OK) {
        gmi_error(err, st, "deformation canceled");
        goto fail;
    }
    st = d->solver == GM_SOLVER_DIRECT ? create_direct(d, &tk, err) : make_mg(d, &d->setup, err);
    if (st != GM_OK)
        goto fail;
    d->stats.setup_seconds = d->setup;
    if ((st = gmi_tick_force(&tk, F_FACTORED)) != GM_OK) {
        gmi_error(err, st, "deformation canceled");
        goto fail;
    }
    *out = d;
    return GM_OK;
fail:
    gm_deform_free(d);
    return st;
}

gm_solver gm_deform_solver(const gm_deform *d)
{
    return d->solver;
}

size_t gm_deform_anchor_count(const gm_deform *d)
{
    return d->n;
}

const gm_deform_stats *gm_deform_last_stats(const gm_deform *d)
{
    return &d->stats;
}

gm_status gmi_deform_set_update_mode(gm_deform *d, gmi_update_mode mode, gm_error *err)
{
    if (d->updated && mode != d->mode)
        return gmi_error(err, GM_E_INVALID_ARG, "update mode fixed after the first update");
    d->mode = mode;
    return GM_OK;
}

/* ------------------------------------------------------------------ solve */

/* Weighted least-squares affine map of the anchors: value_c(x, y) =
 * t0[c] + ax[c]·(x - x0) + ay[c]·(y - y0), in node coordinates. */
typedef struct affine {
    double x0, y0, t0[3], ax[3], ay[3];
} affine;

static void affine_fit(const gmi_anchor *a, size_t n, affine *f)
{
    double sw = 0.0, x0 = 0.0, y0 = 0.0, t0[3] = {0.0, 0.0, 0.0};
    for (size_t i = 0; i < n; i++) {
        double w2 = a[i].w * a[i].w;
        sw += w2;
        x0 += w2 * a[i].gx;
        y0 += w2 * a[i].gy;
        for (int c = 0; c < 3; c++)
            t0[c] += w2 * a[i].t[c];
    }
    f->x0 = x0 / sw;
    f->y0 = y0 / sw;
    double sxx = 0.0, sxy = 0.0, syy = 0.0, sxt[3] = {0, 0, 0}, syt[3] = {0, 0, 0};
    for (int c = 0; c < 3; c++)
        f->t0[c] = t0[c] / sw;
    for (size_t i = 0; i < n; i++) {
        double w2 = a[i].w * a[i].w, dx = a[i].gx - f->x0, dy = a[i].gy - f->y0;
        sxx += w2 * dx * dx;
        sxy += w2 * dx * dy;
        syy += w2 * dy * dy;
        for (int c = 0; c < 3; c++) {
            sxt[c] += w2 * dx * (a[i].t[c] - f->t0[c]);
            syt[c] += w2 * dy * (a[i].t[c] - f->t0[c]);
        }
    }
    double det = sxx * syy - sxy * sxy, tr = sxx + syy;
    /* Any affine map is a valid split (D absorbs the rest); a degenerate weighted fit only
     * falls back to the weighted mean. */
    int ok = tr > 0.0 && det > 1e-14 * tr * tr;
    for (int c = 0; c < 3; c++) {
        f->ax[c] = ok ? (syy * sxt[c] - sxy * syt[c]) / det : 0.0;
        f->ay[c] = ok ? (sxx * syt[c] - sxy * sxt[c]) / det : 0.0;
    }
}

static inline double affine_at(const affine *f, int c, double x, double y)
{
    return f->t0[c] + f->ax[c] * (x - f->x0) + f->ay[c] * (y - f->y0);
}

/* Work arrays of a solve, 3 column-major columns each. */
typedef struct solve_ws {
    double *b;       /* right-hand side of the displacement system */
    double *p;       /* displacement D */
    double *r;       /* residual */
    double *t;       /* correction */
    double bnorm[3]; /* ‖b_c‖ of the original normal equations */
} solve_ws;

/* r = b - K p; returns max_c ‖r_c‖ / ‖b_c‖ (see grid.h). */
static double residual(const gm_deform *d, solve_ws *ws)
{
    const int64_t w = d->grid->w, h = d->grid->h;
    const size_t nn = (size_t)(w * h);
    memcpy(ws->r, ws->b, 3 * nn * sizeof *ws->r);
    gmi_grid_apply_smooth(w, h, d->kind, -1.0, ws->p, ws->r);
    gmi_grid_apply_anchors(w, h, d->anchors, d->n, -1.0, ws->p, ws->r);
    double worst = 0.0, bmax = GMI_MAX(ws->bnorm[0], GMI_MAX(ws->bnorm[1], ws->bnorm[2]));
    for (int c = 0; c < 3; c++) {
        double s = 0.0;
        for (size_t i = 0; i < nn; i++)
            s += ws->r[c * nn + i] * ws->r[c * nn + i];
        s = sqrt(s);
        /* a coordinate whose b vanishes is measured against the others' scale */
        double den = ws->bnorm[c] > 0.0 ? ws->bnorm[c] : bmax;
        double rel = den > 0.0 ? s / den : s;
        worst = GMI_MAX(worst, rel);
    }
    return worst;
}

/* ws->b = Σ w²c (t - A(g)) - SᵀS A, and the norms of the original b = Σ w²c t. */
static void displacement_rhs(const gm_deform *d, const affine *f, solve_ws *ws)
{
    const int64_t w = d->grid->w, h = d->grid->h;
    const size_t nn = (size_t)(w * h);
    memset(ws->b, 0, 3 * nn * sizeof *ws->b);
    for (size_t i = 0; i < d->n; i++) {
        const gmi_anchor *a = &d->anchors[i];
        for (int c = 0; c < 3; c++)
            for (int j = 0; j < 4; j++)
                ws->b[c * nn + (size_t)a->node[j]] += a->w * a->w * a->c[j] * a->t[c];
    }
    for (int c = 0; c < 3; c++) {
        double s = 0.0;
        for (size_t i = 0; i < nn; i++)
            s += ws->b[c * nn + i] * ws->b[c * nn + i];
        ws->bnorm[c] = sqrt(s);
    }
    memset(ws->b, 0, 3 * nn * sizeof *ws->b);
    for (size_t i = 0; i < d->n; i++) {
        const gmi_anchor *a = &d->anchors[i];
        for (int c = 0; c < 3; c++) {
            double res = a->t[c] - affine_at(f, c, a->gx, a->gy);
            for (int j = 0; j < 4; j++)
                ws->b[c * nn + (size_t)a->node[j]] += a->w * a->w * a->c[j] * res;
        }
    }
    if (d->kind == GM_SMOOTHNESS_THIN_PLATE)
        return; /* SᵀS A = 0 identically; computing it would only add rounding */
    for (int64_t q = 0; q < w * h; q++)
        for (int c = 0; c < 3; c++)
            ws->t[(size_t)c * nn + (size_t)q] = affine_at(f, c, (double)(q % w), (double)(q / w));
    gmi_grid_apply_smooth(w, h, d->kind, -1.0, ws->t, ws->b);
}

static double max_abs(const double *v, size_t n)
{
    double m = 0.0;
    for (size_t i = 0; i < n; i++)
        m = GMI_MAX(m, fabs(v[i]));
    return m;
}

/*
 * Solve K p = b by the factor, then refine: r = b - K p, p += K⁻¹ r. The residual is no
 * measure of accuracy here: a backward-stable solve leaves it at rounding level while the
 * error is cond(K)·eps (measured 3e-9 at 256², where the first residual is 6e-15). The
 * correction δ is: it is about the error of the iterate it corrects, and each step shrinks
 * the error by the relative error of one solve, ρ ≈ ‖δ‖ / ‖p‖. So there is always one step,
 * and more while the predicted remaining error ρ·‖δ‖ exceeds CORRECTION_GOAL of the
 * solution's scale, unless the corrections stop shrinking or the residual grows (a
 * diverging update correction: that step is undone).
 */
static gm_status refine(gm_deform *d, solve_ws *ws, double scale, gmi_ticker *tk, int *steps,
                        double *res, gm_error *err)
{
    const size_t nn = (size_t)(d->grid->w * d->grid->h), len = 3 * nn;
    memcpy(ws->p, ws->b, len * sizeof *ws->p);
    gm_status st = gmi_deform_inverse(d, ws->p, ws->r, err);
    if (st != GM_OK)
        return st;
    double r = residual(d, ws), last = HUGE_VAL;
    *steps = 0;
    for (int k = 0; k < MAX_REFINE; k++) {
        double frac = F_FACTORED + (1.0 - F_FACTORED) * (double)(k + 1) / (MAX_REFINE + 1);
        if ((st = gmi_tick_force(tk, frac)) != GM_OK)
            return gmi_error(err, st, "deformation canceled");
        memcpy(ws->t, ws->r, len * sizeof *ws->t); /* r is scratch until recomputed */
        if ((st = gmi_deform_inverse(d, ws->t, ws->r, err)) != GM_OK)
            return st;
        for (size_t i = 0; i < len; i++)
            ws->p[i] += ws->t[i];
        double rn = residual(d, ws), corr = max_abs(ws->t, len);
        if (!(rn <= 2.0 * r)) { /* diverging: undo (r is recomputed for the report) */
            for (size_t i = 0; i < len; i++)
                ws->p[i] -= ws->t[i];
            r = residual(d, ws);
            break;
        }
        (*steps)++;
        r = rn;
        double size = max_abs(ws->p, len), rho = size > corr ? corr / size : 1.0;
        if (rho * corr <= CORRECTION_GOAL * scale || corr > 0.5 * last)
            break;
        last = corr;
    }
    *res = r;
    return GM_OK;
}

static double anchor_rms(const gm_deform *d, const double *xyz)
{
    double s = 0.0;
    for (size_t i = 0; i < d->n; i++) {
        const gmi_anchor *a = &d->anchors[i];
        for (int c = 0; c < 3; c++) {
            double v = 0.0;
            for (int j = 0; j < 4; j++)
                v += a->c[j] * xyz[3 * (size_t)a->node[j] + (size_t)c];
            s += (v - a->t[c]) * (v - a->t[c]);
        }
    }
    return sqrt(s / (double)d->n);
}

/* Multigrid's conjugate-gradient stop, in world units: tolerance_px pixels of the anchors'
 * affine fit (its gradient is world units per node), or of the targets' extent over the
 * grid when the fit is flat. */
static double mg_tolerance(const gm_deform *d, const affine *f)
{
    double g = 0.0;
    for (int c = 0; c < 3; c++)
        g += f->ax[c] * f->ax[c] + f->ay[c] * f->ay[c];
    g = sqrt(0.5 * g);
    if (!(g > 0.0)) {
        double lo[3] = {GMI_INF, GMI_INF, GMI_INF}, hi[3] = {-GMI_INF, -GMI_INF, -GMI_INF}, e = 0;
        for (size_t i = 0; i < d->n; i++)
            for (int c = 0; c < 3; c++) {
                lo[c] = GMI_MIN(lo[c], d->anchors[i].t[c]);
                hi[c] = GMI_MAX(hi[c], d->anchors[i].t[c]);
            }
        for (int c = 0; c < 3; c++)
            e = GMI_MAX(e, hi[c] - lo[c]);
        g = e / (double)GMI_MAX(d->grid->w, d->grid->h);
    }
    return GMI_MAX(d->tolerance_px * g, 1e-300);
}

#define MG_MAX_ITER 200

/* Multigrid solve of the displacement (ws->b given; ws->p holds the start when warm). */
static gm_status solve_mg(gm_deform *d, solve_ws *ws, const affine *f, int warm, gmi_ticker *tk,
                          double *res, gm_error *err)
{
    double setup = 0.0;
    gm_status st = GM_OK;
    if (!d->mg && (st = make_mg(d, &setup, err)) != GM_OK)
        return st;
    d->stats.setup_seconds += setup;
    gmi_mg_result r;
    st = gmi_mg_solve(d->mg, ws->b, ws->p, warm, mg_tolerance(d, f), MG_MAX_ITER, d->threads, tk,
                      F_FACTORED, 1.0, &r, err);
    if (st != GM_OK)
        return st;
    d->stats.iterations = r.iterations;
    d->solved_on = r.threads;
    if (!r.converged)
        return gmi_error(err, GM_E_SOLVER,
                         "multigrid did not converge in %d iterations (use solver 'direct')",
                         r.iterations);
    double worst = 0.0, bmax = GMI_MAX(ws->bnorm[0], GMI_MAX(ws->bnorm[1], ws->bnorm[2]));
    for (int c = 0; c < 3; c++) {
        double den = ws->bnorm[c] > 0.0 ? ws->bnorm[c] : bmax;
        worst = GMI_MAX(worst, den > 0.0 ? r.residual[c] / den : r.residual[c]);
    }
    *res = worst;
    return GM_OK;
}

static gm_status solve(gm_deform *d, double *xyz, int warm, gm_deform_stats *stats,
                       const gm_progress *progress, gm_error *err)
{
    if (!d || !xyz)
        return gmi_error(err, GM_E_INVALID_ARG, "no deformation or no output buffer");
    const int64_t w = d->grid->w, h = d->grid->h;
    const size_t nn = (size_t)(w * h);
    const int mg = d->solver == GM_SOLVER_MULTIGRID;
    gmi_ticker tk;
    gmi_ticker_init(&tk, progress, d->stage);
    gm_status st = gmi_tick_force(&tk, F_FACTORED);
    if (st != GM_OK)
        return gmi_error(err, st, "deformation canceled");
    double t0 = gmi_now();
    solve_ws ws = {0};
    /* multigrid needs b and p, and t for the paper operator's affine term */
    size_t cols = !mg ? 12 : d->kind == GM_SMOOTHNESS_PAPER ? 9 : 6;
    double *mem = gmi_malloc_array(cols * nn, sizeof *mem);
    if (!mem)
        return gmi_error_nomem(err, "deformation solve");
    ws.b = mem;
    ws.p = mem + 3 * nn;
    ws.r = !mg ? mem + 6 * nn : NULL;
    ws.t = !mg ? mem + 9 * nn : cols == 9 ? mem + 6 * nn : NULL;
    affine f;
    affine_fit(d->anchors, d->n, &f);
    displacement_rhs(d, &f, &ws);
    if (mg && warm)
        for (size_t q = 0; q < nn; q++) {
            double x = (double)((int64_t)q % w), y = (double)((int64_t)q / w);
            for (int c = 0; c < 3; c++)
                ws.p[(size_t)c * nn + q] = xyz[3 * q + (size_t)c] - affine_at(&f, c, x, y);
        }
    /* the solution's scale: the targets it passes near */
    double scale = 0.0;
    for (size_t i = 0; i < d->n; i++)
        for (int c = 0; c < 3; c++)
            scale = GMI_MAX(scale, fabs(d->anchors[i].t[c]));
    int steps = 0;
    double res = 0.0;
    d->stats.setup_seconds = d->setup;
    d->stats.warm_start = mg && warm;
    d->stats.iterations = 0;
    if (mg)
        st = solve_mg(d, &ws, &f, warm, &tk, &res, err);
    else
        st = refine(d, &ws, scale, &tk, &steps, &res, err);
    if (st == GM_OK) {
        for (size_t q = 0; q < nn; q++) {
            double x = (double)((int64_t)q % w), y = (double)((int64_t)q / w);
            for (int c = 0; c < 3; c++)
                xyz[3 * q + (size_t)c] = affine_at(&f, c, x, y) + ws.p[(size_t)c * nn + q];
        }
        d->stats.solver = d->solver;
        d->stats.solve_seconds = gmi_now() - t0;
        d->stats.refinement_steps = steps;
        d->stats.residual = res;
        d->stats.anchor_rms = anchor_rms(d, xyz);
        if (stats)
            *stats = d->stats;
        st = gmi_tick_force(&tk, 1.0);
        if (st != GM_OK)
            gmi_error(err, st, "deformation canceled");
    }
    d->setup = 0.0; /* counted once */
    gmi_free(mem);
    return st;
}

gm_status gm_deform_solve(gm_deform *d, double *xyz, gm_deform_stats *stats,
                          const gm_progress *progress, gm_error *err)
{
    return solve(d, xyz, 0, stats, progress, err);
}

gm_status gm_deform_solve_from(gm_deform *d, double *xyz, gm_deform_stats *stats,
                               const gm_progress *progress, gm_error *err)
{
    return solve(d, xyz, 1, stats, progress, err);
}
