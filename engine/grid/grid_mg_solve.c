/*
 * Conjugate gradients preconditioned by one multigrid W-cycle (grid_mg_cycle.c), each column
 * (x, y, z) its own system: on small grids the columns side by side, one thread each; on
 * large ones one after another, each with every thread (below, "How a solve shares its
 * threads").
 *
 * Start: a full multigrid pass (the coarsest solve, then on each finer level the
 * prolongated solution corrected by one cycle), which halves the iterations against a zero
 * start (prototype: 22 → 10 at 2048²); or the caller's surface corrected by such a pass on
 * its residual (a moved anchor: the previous solution is already close, and the stopping
 * test, absolute in pixels, is met sooner).
 *
 * Stop: when the remaining error, estimated from the last step, is below `tol` (world units;
 * the caller turns pixels into world units). The relative residual of the normal equations
 * is a poor test here: with few anchors the system's condition grows as N², and the
 * prototype measured 1e-6 leaving 0.6–1.7 px of error at 2048² while a full multigrid start
 * already met it with many anchors. With the contraction ρ of the last two steps, the error
 * left after a step of size s is about s·ρ / (1 − ρ): a step alone underestimated it 8× at
 * 2048² with 20,000 anchors (ρ ≈ 0.8: 8.3e-3 px left after a 1e-3 px step), and
 * overestimates it where the cycle contracts well (ρ ≈ 0.1–0.3, 26 anchors).
 */
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "grid/grid_internal.h"

enum { MAX_WORKERS = 64 };

typedef struct pcg_ctx {
    int64_t w;
    const double *a, *b;
    double *x, *y;
    double alpha;
    double part[MAX_WORKERS];
    double part2[MAX_WORKERS];
} pcg_ctx;

static void k_dot(void *vc, int64_t j0, int64_t j1, int worker)
{
    pcg_ctx *c = vc;
    double s = 0.0;
    for (int64_t q = j0 * c->w; q < j1 * c->w; q++)
        s += c->a[q] * c->b[q];
    c->part[worker] = s;
}

/* x += α a (a = p); y −= α b (y = r, b = q); part: max |α a| */
static void k_step(void *vc, int64_t j0, int64_t j1, int worker)
{
    pcg_ctx *c = vc;
    double mx = 0.0;
    const double al = c->alpha;
    for (int64_t q = j0 * c->w; q < j1 * c->w; q++) {
        double dx = al * c->a[q];
        c->x[q] += dx;
        c->y[q] -= al * c->b[q];
        mx = GMI_MAX(mx, fabs(dx));
    }
    c->part[worker] = mx;
}

/* y = a + α y */
static void k_dir(void *vc, int64_t j0, int64_t j1, int worker)
{
    (void)worker;
    pcg_ctx *c = vc;
    for (int64_t q = j0 * c->w; q < j1 * c->w; q++)
        c->y[q] = c->a[q] + c->alpha * c->y[q];
}

static double reduce(const pcg_ctx *c, const gmi_mg *m, int use_max)
{
    double s = 0.0;
    for (int i = 0; i < gmi_pool_threads(m->pool); i++)
        s = use_max ? GMI_MAX(s, c->part[i]) : s + c->part[i];
    return s;
}

static double dot(gmi_mg *m, const double *a, const double *b)
{
    const gmi_mg_level *L = m->lv[0].op;
    pcg_ctx c = {.w = L->w, .a = a, .b = b};
    memset(c.part, 0, sizeof c.part);
    gmi_pool_run(m->pool, L->h, 0, k_dot, &c);
    return reduce(&c, m, 0);
}

/* The full multigrid start for A x = b on the fine level (r, z: fine scratch). */
static void fmg(gmi_mg *m, const double *b, double *x, double *r, double *z)
{
    const int nl = m->nl;
    if (nl == 1) {
        gmi_mg_dense_solve(m, b, x);
        return;
    }
    gmi_mg_restrict(m, 0, b, m->lv[1].b);
    for (int l = 1; l + 1 < nl; l++)
        gmi_mg_restrict(m, l, m->lv[l].b, m->lv[l + 1].b);
    gmi_mg_dense_solve(m, m->lv[nl - 1].b, m->lv[nl - 1].x);
    for (int l = nl - 2; l >= 0; l--) {
        gmi_mg_lv *lv = &m->lv[l];
        double *xl = l == 0 ? x : lv->x, *rl = l == 0 ? r : lv->r2, *el = l == 0 ? z : lv->e;
        const double *bl = l == 0 ? b : lv->b;
        const size_t n = (size_t)lv->op->n;
        gmi_mg_prolong(m, l, m->lv[l + 1].x, xl, 0);
        gmi_mg_apply(m, l, xl, bl, rl);
        gmi_mg_cycle(m, l, rl, el);
        for (size_t q = 0; q < n; q++)
            xl[q] += el[q];
    }
}

/*
 * How a solve shares its threads. The three columns are independent systems with the same
 * operator. On grids of up to GM_MULTIGRID_SIDE_BY_SIDE_NODES nodes they are solved side by
 * side, each on one thread with its own work vectors (gmi_mg_twin), every loop inline: there
 * a loop of the cycle lasts microseconds to a fraction of a millisecond, and splitting each
 * loop over two threads gained nothing (bench_table1 igea262k, the moved pin's final
 * deformation on 257² nodes: 0.21 s on one thread, 0.22 s on two; side by side 0.14 s). On
 * larger grids each column's loops are split over every thread instead, one column after
 * another: a loop is long enough to split, and the columns' unequal iteration counts would
 * leave a thread idle. A column's iterates do not depend on the thread that runs it (each
 * of its loops runs on one thread side by side, or is split the same way for every column).
 */

/* What the threads of one solve share. */
typedef struct solve_ctl {
    gmi_mg *m; /* the levels (the caller's thread uses their work vectors) */
    const double *b;
    double *x;
    int warm;
    double tol;
    int max_iter;
    int order[3];     /* the columns, the one expected to take longest first */
    atomic_int next;  /* the next of them to take */
    atomic_int steps; /* iterations done, over all columns (progress) */
    atomic_int stop;  /* the caller's thread was canceled: the others stop too */
    int iters[3], conv[3];
    double resid[3];
    gmi_ticker *tk; /* ticked on the caller's thread only */
    double f0, f1;
    pthread_mutex_t mu;
    pthread_cond_t done;
    int running; /* helper threads not finished (under mu) */
} solve_ctl;

/* One thread's part: its levels' work vectors and scratch (the caller's m, or a twin). */
typedef struct solver_thread {
    solve_ctl *ctl;
    gmi_mg *m;
    int caller; /* the thread that ticks (a helper never fails: it only stops) */
    gmi_thread thread;
} solver_thread;

static gm_status tick(solve_ctl *c)
{
    /* progress: about 20 iterations a column are expected (a final deformation's take 8-29) */
    double done = (double)atomic_load(&c->steps) / (3.0 * 20.0);
    gm_status st = gmi_tick(c->tk, c->f0 + (c->f1 - c->f0) * GMI_MIN(0.95, done));
    if (st != GM_OK)
        atomic_store(&c->stop, 1);
    return st;
}

static gm_status column(solver_thread *t, int col, gm_error *err)
{
    solve_ctl *c = t->ctl;
    gmi_mg *m = t->m;
    const gmi_mg_level *L = m->lv[0].op;
    const int64_t w = L->w, h = L->h;
    const size_t n = (size_t)(w * h);
    const double *b = c->b + col * n;
    double *v = m->scratch, *x = c->x + col * n, *r = v, *z = v + n, *p = v + 2 * n, *q = v + 3 * n;
    if (!c->warm) {
        fmg(m, b, x, r, z);
    } else {
        /* the full multigrid pass on the start's residual: a moved anchor leaves a local
         * residual whose correction is smooth, which one pass mostly removes (a plain PCG
         * from the start measured more iterations than the cold start with its pass) */
        gmi_mg_apply(m, 0, x, b, q);
        fmg(m, q, p, r, z);
        for (size_t i = 0; i < n; i++)
            x[i] += p[i];
    }
    gmi_mg_apply(m, 0, x, b, r);
    int iters = 0, conv = 0;
    double rz = 0.0, last = 0.0;
    for (int it = 1; it <= c->max_iter; it++) {
        gmi_mg_cycle(m, 0, r, z);
        double rzn = dot(m, r, z);
        if (it == 1) {
            memcpy(p, z, n * sizeof *p);
        } else {
            pcg_ctx d = {.w = w, .a = z, .y = p, .alpha = rzn / rz};
            gmi_pool_run(m->pool, h, 0, k_dir, &d);
        }
        rz = rzn;
        if (!(rz > 0.0)) { /* r = 0: solved (or the preconditioner lost definiteness) */
            conv = rz == 0.0;
            break;
        }
        gmi_mg_apply(m, 0, p, NULL, q);
        double pq = dot(m, p, q);
        if (!(pq > 0.0))
            break;
        pcg_ctx s = {.w = w, .a = p, .b = q, .x = x, .y = r, .alpha = rz / pq};
        memset(s.part, 0, sizeof s.part);
        gmi_pool_run(m->pool, h, 0, k_step, &s);
        double moved = reduce(&s, m, 1);
        iters = it;
        atomic_fetch_add(&c->steps, 1);
        /* the first step has no contraction yet: it counts as the error itself */
        double rho = it == 1 || !(last > 0.0) ? 0.5 : GMI_MIN(0.95, moved / last);
        last = moved;
        if (moved * rho / (1.0 - rho) <= c->tol) {
            conv = 1;
            break;
        }
        if (t->caller) {
            gm_status st = tick(c);
            if (st != GM_OK)
                return gmi_error(err, st, "deformation canceled");
        } else if (atomic_load(&c->stop)) {
            break;
        }
    }
    c->iters[col] = iters;
    c->conv[col] = conv;
    if (!conv && atomic_load(&c->stop))
        return GM_OK; /* stopped: no report will read it */
    /* the true residual, for the report */
    gmi_mg_apply(m, 0, x, b, q);
    c->resid[col] = sqrt(dot(m, q, q));
    return GM_OK;
}

/* Longest first, so that two threads finish together: a column's iterations grow with the
 * log of its right-hand side against the tolerance, and the columns' sides differ by orders
 * of magnitude (the surface's depth is most of the displacement from the anchors' affine
 * map: igea262k ‖b‖ 1e7, 1e3, 2e2 tolerances, 24–29 against 8–16 iterations). Taken in
 * order x, y, z, two threads measured the sum of two long columns. */
static void order_columns(gmi_mg *m, const double *b, int order[3])
{
    const size_t n = (size_t)m->lv[0].op->n;
    double norm[3];
    for (int c = 0; c < 3; c++) {
        norm[c] = dot(m, b + c * n, b + c * n);
        order[c] = c;
    }
    for (int i = 1; i < 3; i++)
        for (int j = i; j > 0 && norm[order[j]] > norm[order[j - 1]]; j--) {
            int t = order[j];
            order[j] = order[j - 1];
            order[j - 1] = t;
        }
}

/* Take columns until none is left (or the solve stopped). */
static gm_status take_columns(solver_thread *t, gm_error *err)
{
    solve_ctl *c = t->ctl;
    for (;;) {
        if (atomic_load(&c->stop))
            return GM_OK;
        int k = atomic_fetch_add(&c->next, 1);
        if (k >= 3)
            return GM_OK;
        int col = c->order[k];
        gm_status st = column(t, col, err);
        if (st != GM_OK)
            return st;
    }
}

static void *helper_main(void *arg)
{
    solver_thread *t = arg;
    gm_error unused;
    (void)take_columns(t, &unused);
    pthread_mutex_lock(&t->ctl->mu);
    t->ctl->running--;
    pthread_cond_signal(&t->ctl->done);
    pthread_mutex_unlock(&t->ctl->mu);
    return NULL;
}

/* The caller's thread, its columns done, waits for the helpers' and keeps ticking (a
 * cancellation reaches them at their next iteration). */
static gm_status wait_helpers(solve_ctl *c, gm_error *err)
{
    gm_status st = GM_OK;
    pthread_mutex_lock(&c->mu);
    while (c->running > 0) {
        struct timespec until;
        clock_gettime(CLOCK_MONOTONIC, &until);
        until.tv_nsec += 5 * 1000000L;
        if (until.tv_nsec >= 1000000000L) {
            until.tv_sec++;
            until.tv_nsec -= 1000000000L;
        }
        pthread_cond_timedwait(&c->done, &c->mu, &until);
        if (c->running > 0 && !atomic_load(&c->stop)) {
            pthread_mutex_unlock(&c->mu);
            if ((st = tick(c)) != GM_OK)
                gmi_error(err, st, "deformation canceled");
            pthread_mutex_lock(&c->mu);
        }
    }
    pthread_mutex_unlock(&c->mu);
    return st;
}

/* Helpers for the columns beside the caller's thread: each a twin of the levels, scratch and
 * a one-thread pool (counted among the process's running solver threads). One that cannot
 * be set up or started only means fewer helpers. */
static int start_helpers(solve_ctl *c, solver_thread *hs, int want)
{
    int started = 0;
    for (int i = 0; i < want; i++) {
        solver_thread *t = &hs[started];
        *t = (solver_thread){.ctl = c};
        gm_error e;
        if (gmi_mg_twin(c->m, &t->m, &e) != GM_OK)
            break;
        if (gmi_pool_create(1, &t->m->pool, &e) != GM_OK) {
            gmi_mg_free(t->m);
            break;
        }
        pthread_mutex_lock(&c->mu);
        c->running++;
        pthread_mutex_unlock(&c->mu);
        if (gmi_thread_create(&t->thread, helper_main, t) != 0) {
            pthread_mutex_lock(&c->mu);
            c->running--;
            pthread_mutex_unlock(&c->mu);
            gmi_pool_free(t->m->pool);
            gmi_mg_free(t->m);
            break;
        }
        started++;
    }
    return started;
}

gm_status gmi_mg_solve(gmi_mg *m, const double *b, double *x, int warm, double tol, int max_iter,
                       int threads, gmi_ticker *tk, double f0, double f1, gmi_mg_result *res,
                       gm_error *err)
{
    memset(res, 0, sizeof *res);
    const size_t n = (size_t)m->lv[0].op->n;
    if (threads <= 0) {
        long c = sysconf(_SC_NPROCESSORS_ONLN);
        threads = c > 0 ? (int)c : 1;
    }
    if (threads > MAX_WORKERS)
        threads = MAX_WORKERS;
    const int side_by_side = threads > 1 && n <= GM_MULTIGRID_SIDE_BY_SIDE_NODES;
    solver_thread self = {.m = m, .caller = 1};
    gm_status st = gmi_pool_create(side_by_side || n < 16384 ? 1 : threads, &m->pool, err);
    if (st != GM_OK)
        return st;
    solve_ctl c = {.m = m,
                   .b = b,
                   .x = x,
                   .warm = warm,
                   .tol = tol,
                   .max_iter = max_iter,
                   .tk = tk,
                   .f0 = f0,
                   .f1 = f1};
    order_columns(m, b, c.order);
    atomic_init(&c.next, 0);
    atomic_init(&c.steps, 0);
    atomic_init(&c.stop, 0);
    pthread_mutex_init(&c.mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC); /* a wall-clock step must not stall ticks */
    pthread_cond_init(&c.done, &ca);
    pthread_condattr_destroy(&ca);
    self.ctl = &c;
    solver_thread helpers[2];
    int nh = side_by_side ? start_helpers(&c, helpers, GMI_MIN(threads, 3) - 1) : 0;
    res->threads = side_by_side ? 1 + nh : gmi_pool_threads(m->pool);
    st = take_columns(&self, err);
    gm_status wst = wait_helpers(&c, err);
    if (st == GM_OK)
        st = wst;
    for (int i = 0; i < nh; i++) {
        gmi_thread_join(&helpers[i].thread);
        gmi_pool_free(helpers[i].m->pool);
        gmi_mg_free(helpers[i].m);
    }
    pthread_cond_destroy(&c.done);
    pthread_mutex_destroy(&c.mu);
    res->converged = st == GM_OK;
    for (int col = 0; col < 3; col++) {
        res->iterations = GMI_MAX(res->iterations, c.iters[col]);
        res->converged &= c.conv[col];
        res->residual[col] = c.resid[col];
    }
    gmi_pool_free(m->pool);
    m->pool = NULL;
    return st;
}
