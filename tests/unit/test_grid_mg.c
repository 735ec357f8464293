/*
 * The multigrid deformation solver (engine/grid/grid_mg*.c) against known answers: its
 * coarse operators against PᵀAP formed densely, its solutions against the direct CHOLMOD
 * solve on odd and even grids with few and many anchors and both smoothness operators, warm
 * starts, the columns solved side by side (the one-thread answer bit for bit, canceled at
 * every report, every allocation failing), anchor updates, cancellation and every
 * allocation failure; the worker pool's
 * hand-over, spinning and sleeping, alone and with more pool threads than cores.
 */
#include <math.h>
#include <pthread.h>

#include <geomask/geomask.h>
#include <geomask/grid.h>

#include "grid/grid_internal.h"
#include "harness.h"

static unsigned long long rng = 0x9E3779B97F4A7C15ULL;
static double rnd(void)
{
    rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(rng >> 11) / 9007199254740992.0;
}

/* n anchors at random pixels in the central 80 %, on a bent and warped sheet. */
static void anchors_on_sheet(int64_t w, int64_t h, gm_grid_anchor *a, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        double u = 0.1 + 0.8 * rnd(), v = 0.1 + 0.8 * rnd();
        a[k].x = u * (double)w;
        a[k].y = v * (double)h;
        a[k].weight = 1.0;
        double t = 1.2 * (u - 0.5);
        a[k].target[0] = sin(t) / 1.2;
        a[k].target[1] = 0.8 * v;
        a[k].target[2] = (1 - cos(t)) / 1.2 + 0.05 * sin(3 * u + 2 * v);
    }
}

static double bilinear_p(int64_t i, int64_t I)
{
    int64_t d = i - 2 * I;
    return d == 0 ? 1.0 : (d == 1 || d == -1) ? 0.5 : 0.0;
}

/* Every entry of levels 1 and 2 equals (PᵀAP) formed densely from the level above: the
 * band and the constant interior (its margin) are right. */
static void test_galerkin_matches_dense(void)
{
    const int64_t sizes[3][2] = {{50, 38}, {49, 41}, {63, 30}};
    for (int kind = 0; kind < 2; kind++)
        for (int s = 0; s < 3; s++) {
            gmi_mg_hier *h = NULL;
            gm_error err;
            CHECK_OK(gmi_mg_hier_create(sizes[s][0], sizes[s][1], (gm_smoothness)kind, &h, &err),
                     &err);
            if (!h)
                continue;
            CHECK(h->nl >= 2);
            for (int l = 0; l + 1 < h->nl && l < 2; l++) {
                const gmi_mg_level *F = &h->lv[l], *C = &h->lv[l + 1];
                const int64_t nf = F->n, nc = C->n;
                double *A = calloc((size_t)(nf * nf), sizeof *A);
                double *AP = calloc((size_t)(nf * nc), sizeof *AP);
                for (int64_t j = 0; j < F->h; j++)
                    for (int64_t i = 0; i < F->w; i++) {
                        const double *st = gmi_mg_stencil(F, i, j);
                        for (int k = 0; k < 25; k++) {
                            int64_t x = i + k % 5 - 2, y = j + k / 5 - 2;
                            if (x >= 0 && y >= 0 && x < F->w && y < F->h)
                                A[(j * F->w + i) * nf + y * F->w + x] = st[k];
                            else
                                CHECK(st[k] == 0.0);
                        }
                    }
                /* AP = A · P, then compare Pᵀ (AP) with the coarse stencils */
                for (int64_t r = 0; r < nf; r++)
                    for (int64_t q = 0; q < nf; q++) {
                        double a = A[r * nf + q];
                        if (a == 0.0)
                            continue;
                        int64_t qi = q % F->w, qj = q / F->w;
                        for (int64_t J = qj / 2; J <= (qj + 1) / 2 && J < C->h; J++)
                            for (int64_t I = qi / 2; I <= (qi + 1) / 2 && I < C->w; I++)
                                AP[r * nc + J * C->w + I] +=
                                    a * bilinear_p(qi, I) * bilinear_p(qj, J);
                    }
                double worst = 0.0, scale = 0.0;
                for (int64_t J = 0; J < C->h; J++)
                    for (int64_t I = 0; I < C->w; I++) {
                        const double *st = gmi_mg_stencil(C, I, J);
                        for (int k = 0; k < 25; k++) {
                            int64_t X = I + k % 5 - 2, Y = J + k / 5 - 2;
                            if (X < 0 || Y < 0 || X >= C->w || Y >= C->h)
                                continue;
                            double v = 0.0;
                            for (int64_t r = 0; r < nf; r++)
                                v += bilinear_p(r % F->w, I) * bilinear_p(r / F->w, J) *
                                     AP[r * nc + Y * C->w + X];
                            worst = fmax(worst, fabs(v - st[k]));
                            scale = fmax(scale, fabs(v));
                        }
                    }
                CHECK_MSG(worst <= 1e-12 * scale, "%s %lldx%lld level %d: |PtAP - stencil| %g",
                          gm_smoothness_name((gm_smoothness)kind), (long long)sizes[s][0],
                          (long long)sizes[s][1], l + 1, worst);
                free(A);
                free(AP);
            }
            gmi_mg_hier_free(h);
        }
}

static double max_diff(const double *a, const double *b, size_t n)
{
    double m = 0.0;
    for (size_t i = 0; i < n; i++)
        m = fmax(m, fabs(a[i] - b[i]));
    return m;
}

/* One deformation with options o; `solved_on` (optional) receives the threads a multigrid
 * solve ran on. */
static gm_status solve_opts(const gm_grid *g, const gm_deform_options *o, const gm_grid_anchor *a,
                            size_t n, double *xyz, gm_deform_stats *s, const gm_progress *pr,
                            int *solved_on)
{
    gm_deform *d = NULL;
    gm_error err;
    gm_status st = gm_deform_create_ex(g, o, a, n, GM_STAGE_DEFORM_INITIAL, NULL, &d, &err);
    if (st == GM_OK)
        st = gm_deform_solve(d, xyz, s, pr, &err);
    if (st != GM_OK && st != GM_E_CANCELED && st != GM_E_NOMEM)
        fprintf(stderr, "solve: %s\n", err.msg);
    if (st == GM_OK && solved_on)
        *solved_on = d->solved_on;
    gm_deform_free(d);
    return st;
}

static gm_status solve_with(const gm_grid *g, gm_smoothness kind, gm_solver solver,
                            const gm_grid_anchor *a, size_t n, double *xyz, gm_deform_stats *s)
{
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.smoothness = kind;
    o.solver = solver;
    return solve_opts(g, &o, a, n, xyz, s, NULL, NULL);
}

/* Multigrid on `threads` threads. */
static gm_status solve_on(const gm_grid *g, const gm_grid_anchor *a, size_t n, int threads,
                          double *xyz, gm_deform_stats *s, const gm_progress *pr, int *solved_on)
{
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.solver = GM_SOLVER_MULTIGRID;
    o.threads = threads;
    return solve_opts(g, &o, a, n, xyz, s, pr, solved_on);
}

/* Multigrid and CHOLMOD agree within the stopping tolerance (in pixels of the sheet). */
static void test_matches_direct(void)
{
    const int64_t sizes[4][2] = {{96, 80}, {129, 97}, {200, 131}, {257, 256}};
    const size_t counts[2] = {26, 3000};
    for (int kind = 0; kind < 2; kind++)
        for (int s = 0; s < 4; s++)
            for (int c = 0; c < 2; c++) {
                const int64_t w = sizes[s][0], h = sizes[s][1];
                const size_t nn = (size_t)(w * h), n = counts[c];
                gm_grid *g = NULL;
                gm_error err;
                CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
                gm_grid_anchor *a = malloc(n * sizeof *a);
                anchors_on_sheet(w, h, a, n);
                double *xm = malloc(3 * nn * sizeof *xm), *xd = malloc(3 * nn * sizeof *xd);
                gm_deform_stats sm, sd;
                CHECK_OK(solve_with(g, (gm_smoothness)kind, GM_SOLVER_MULTIGRID, a, n, xm, &sm),
                         NULL);
                CHECK_OK(solve_with(g, (gm_smoothness)kind, GM_SOLVER_DIRECT, a, n, xd, &sd), NULL);
                CHECK(sm.solver == GM_SOLVER_MULTIGRID && sd.solver == GM_SOLVER_DIRECT);
                double px = 0.8 / (double)h, diff = max_diff(xm, xd, 3 * nn) / px;
                CHECK_MSG(diff < 0.01, "%s %lldx%lld, %zu anchors: multigrid - direct %.2e px",
                          gm_smoothness_name((gm_smoothness)kind), (long long)w, (long long)h, n,
                          diff);
                /* W-cycle: iterations stay few at every size */
                CHECK_MSG(sm.iterations >= 1 && sm.iterations <= 20, "%d iterations",
                          sm.iterations);
                /* no accuracy test (grid_mg_solve.c): it only rules out a runaway */
                CHECK_MSG(sm.residual < 1e-4, "%s %lldx%lld, %zu anchors: residual %.1e",
                          gm_smoothness_name((gm_smoothness)kind), (long long)w, (long long)h, n,
                          sm.residual);
                free(a);
                free(xm);
                free(xd);
                gm_grid_free(g);
            }
}

/* auto is direct on tiny grids, multigrid above; the report says which ran. */
static void test_auto_and_names(void)
{
    gm_solver s;
    CHECK(gm_solver_parse("multigrid", &s) == 0 && s == GM_SOLVER_MULTIGRID);
    CHECK(gm_solver_parse("direct", &s) == 0 && s == GM_SOLVER_DIRECT);
    CHECK(gm_solver_parse("auto", &s) == 0 && s == GM_SOLVER_AUTO);
    CHECK(gm_solver_parse("cg", &s) == -1);
    CHECK(!strcmp(gm_solver_name(GM_SOLVER_MULTIGRID), "multigrid"));
    gm_grid *small = NULL, *big = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(40, 40, &small, NULL, &err), &err);
    CHECK_OK(gm_grid_create(80, 80, &big, NULL, &err), &err);
    CHECK(gm_grid_pick_solver(small, GM_SOLVER_AUTO) == GM_SOLVER_DIRECT);
    CHECK(gm_grid_pick_solver(big, GM_SOLVER_AUTO) == GM_SOLVER_MULTIGRID);
    CHECK(gm_grid_pick_solver(small, GM_SOLVER_MULTIGRID) == GM_SOLVER_MULTIGRID);
    gm_grid_anchor a[8];
    anchors_on_sheet(80, 80, a, 8);
    double *xyz = malloc(3 * 80 * 80 * sizeof *xyz);
    gm_deform_stats st;
    CHECK_OK(solve_with(big, GM_SMOOTHNESS_THIN_PLATE, GM_SOLVER_AUTO, a, 8, xyz, &st), NULL);
    CHECK(st.solver == GM_SOLVER_MULTIGRID);
    CHECK(st.setup_seconds >= 0.0);
    gm_grid_stats gs;
    gm_grid_stats_get(big, &gs);
    CHECK(gs.nnz_l == 0.0); /* multigrid made no CHOLMOD analysis */
    CHECK(gs.bytes > sizeof(gm_grid));
    /* a bad tolerance is refused */
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.tolerance_px = 0.0;
    gm_deform *d = NULL;
    CHECK(gm_deform_create_ex(big, &o, a, 8, GM_STAGE_DEFORM_INITIAL, NULL, &d, &err) ==
              GM_E_INVALID_ARG &&
          !d);
    free(xyz);
    gm_grid_free(small);
    gm_grid_free(big);
}

/* A warm start from the solution with one anchor moved reaches the cold answer in fewer
 * iterations; from the exact solution it stops at once. */
static void test_warm_start(void)
{
    const int64_t w = 200, h = 150;
    const size_t nn = (size_t)(w * h);
    gm_grid *g = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
    gm_grid_anchor a[26];
    anchors_on_sheet(w, h, a, 26);
    double *x0 = malloc(3 * nn * sizeof *x0), *x1 = malloc(3 * nn * sizeof *x1),
           *xw = malloc(3 * nn * sizeof *xw);
    gm_deform_stats cold, warm;
    CHECK_OK(solve_with(g, GM_SMOOTHNESS_THIN_PLATE, GM_SOLVER_MULTIGRID, a, 26, x0, &cold), NULL);
    a[3].x += 1.5;
    a[3].target[2] += 0.002;
    CHECK_OK(solve_with(g, GM_SMOOTHNESS_THIN_PLATE, GM_SOLVER_MULTIGRID, a, 26, x1, &cold), NULL);
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.solver = GM_SOLVER_MULTIGRID;
    gm_deform *d = NULL;
    CHECK_OK(gm_deform_create_ex(g, &o, a, 26, GM_STAGE_DEFORM_INITIAL, NULL, &d, &err), &err);
    memcpy(xw, x0, 3 * nn * sizeof *xw);
    CHECK_OK(gm_deform_solve_from(d, xw, &warm, NULL, &err), &err);
    CHECK(warm.warm_start == 1 && cold.warm_start == 0);
    double px = 0.8 / (double)h;
    CHECK_MSG(max_diff(xw, x1, 3 * nn) / px < 0.01, "warm - cold %.2e px",
              max_diff(xw, x1, 3 * nn) / px);
    CHECK_MSG(warm.iterations <= cold.iterations, "warm %d, cold %d iterations", warm.iterations,
              cold.iterations);
    /* from the converged answer: one iteration confirms it */
    CHECK_OK(gm_deform_solve_from(d, xw, &warm, NULL, &err), &err);
    CHECK_MSG(warm.iterations <= 2, "%d iterations from the solution", warm.iterations);
    gm_deform_free(d);
    free(x0);
    free(x1);
    free(xw);
    gm_grid_free(g);
}

/* The sheet with its depth varied far more than its x, y: columns of unequal effort. */
static void deep_sheet(int64_t w, int64_t h, gm_grid_anchor *a, size_t n)
{
    anchors_on_sheet(w, h, a, n);
    for (size_t i = 0; i < n; i++)
        a[i].target[2] += 0.3 * sin(0.7 * (double)i);
}

/* Below GM_MULTIGRID_SIDE_BY_SIDE_NODES the three coordinates are solved side by side, each
 * on one thread: the answer is the one-thread answer bit for bit, whatever the thread count
 * (split over threads, each loop's partial sums would differ in rounding). */
static void test_columns_side_by_side(void)
{
    const int64_t w = 200, h = 150;
    const size_t nn = (size_t)(w * h);
    CHECK(nn <= GM_MULTIGRID_SIDE_BY_SIDE_NODES && nn >= 16384);
    gm_grid *g = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
    gm_grid_anchor a[26];
    deep_sheet(w, h, a, 26);
    double *one = malloc(3 * nn * sizeof *one), *x = malloc(3 * nn * sizeof *x);
    const int threads[] = {1, 2, 3, 5};
    gm_deform_stats s1 = {0};
    for (int t = 0; t < 4; t++) {
        gm_deform_stats st;
        int on = 0;
        CHECK_OK(solve_on(g, a, 26, threads[t], t == 0 ? one : x, &st, NULL, &on), NULL);
        /* the helpers ran: the answer below is not the one thread's again */
        CHECK_EQ_INT(on, threads[t] < 3 ? threads[t] : 3);
        if (t == 0) {
            s1 = st;
            continue;
        }
        CHECK_MSG(memcmp(one, x, 3 * nn * sizeof *x) == 0, "%d threads: max %.3g from one thread",
                  threads[t], max_diff(one, x, 3 * nn));
        CHECK_EQ_INT(st.iterations, s1.iterations);
    }
    free(one);
    free(x);
    gm_grid_free(g);
}

typedef struct cancel_ctx {
    atomic_int cancel;
    int reports, after; /* cancel_after: at report number `after` */
} cancel_ctx;

static void cancel_after(void *user, gm_stage stage, double fraction)
{
    (void)stage, (void)fraction;
    cancel_ctx *c = user;
    if (++c->reports >= c->after)
        atomic_store(&c->cancel, 1);
}

/* Side by side, a cancellation at any progress report ends in GM_E_CANCELED with nothing
 * left allocated, or, raised after the last iteration, in the full answer; and every
 * allocation that fails either fails the solve with GM_E_NOMEM or only means fewer helpers,
 * the answer the one thread's bit for bit. */
static void test_side_by_side_cancel_and_faults(void)
{
    const int64_t w = 130, h = 130;
    const size_t nn = (size_t)(w * h);
    gm_grid *g = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
    gm_grid_anchor a[26];
    deep_sheet(w, h, a, 26);
    double *one = malloc(3 * nn * sizeof *one), *x = malloc(3 * nn * sizeof *x);
    CHECK_OK(solve_on(g, a, 26, 1, one, NULL, NULL, NULL), NULL);
    for (int threads = 2; threads <= 3; threads++) {
        int canceled = 0, finished = 0;
        for (int after = 1; after < 400 && finished < 2; after++) {
            cancel_ctx c = {0, 0, after};
            gm_progress pr = {cancel_after, &c, &c.cancel};
            gmt_fault_arm(0);
            gm_status st = solve_on(g, a, 26, threads, x, NULL, &pr, NULL);
            long live = gmt_fault_disarm();
            CHECK_MSG(live == 0, "%d threads, cancel at report %d: %ld blocks left", threads, after,
                      live);
            CHECK_MSG(st == GM_OK || st == GM_E_CANCELED, "%d threads, report %d: %s", threads,
                      after, gm_status_name(st));
            canceled += st == GM_E_CANCELED;
            if (st == GM_OK) {
                finished++;
                CHECK(memcmp(one, x, 3 * nn * sizeof *x) == 0);
            }
        }
        CHECK_MSG(canceled > 0 && finished == 2, "%d threads: %d canceled, %d finished", threads,
                  canceled, finished);
    }
    int absorbed = 0;
    for (long at = 1;; at++) {
        gmt_fault_arm(at);
        gm_status st = solve_on(g, a, 26, 3, x, NULL, NULL, NULL);
        long calls = atomic_load(&gmt_alloc_calls), live = gmt_fault_disarm();
        CHECK_MSG(live == 0, "allocation %ld failing: %ld blocks left", at, live);
        if (at > calls) {
            CHECK_EQ_INT(st, GM_OK);
            break;
        }
        CHECK_MSG(st == GM_OK || st == GM_E_NOMEM, "allocation %ld failing: %s", at,
                  gm_status_name(st));
        if (st == GM_OK) {
            absorbed++;
            CHECK_MSG(memcmp(one, x, 3 * nn * sizeof *x) == 0,
                      "allocation %ld failing: answered, but not the one thread's", at);
        }
    }
    CHECK_MSG(absorbed > 0, "no failing allocation was a helper's");
    free(one);
    free(x);
    gm_grid_free(g);
}

/* Adding and removing anchors gives the fresh solve of the resulting set. */
static void test_updates(void)
{
    const int64_t w = 120, h = 90;
    const size_t nn = (size_t)(w * h);
    gm_grid *g = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
    gm_grid_anchor a[12];
    anchors_on_sheet(w, h, a, 12);
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.solver = GM_SOLVER_MULTIGRID;
    gm_deform *d = NULL;
    double *x = malloc(3 * nn * sizeof *x), *xf = malloc(3 * nn * sizeof *xf);
    CHECK_OK(gm_deform_create_ex(g, &o, a, 10, GM_STAGE_DEFORM_INITIAL, NULL, &d, &err), &err);
    CHECK_OK(gm_deform_solve(d, x, NULL, NULL, &err), &err);
    CHECK_OK(gm_deform_add_anchor(d, &a[10], &err), &err);
    CHECK_OK(gm_deform_add_anchor(d, &a[11], &err), &err);
    CHECK_OK(gm_deform_remove_anchor(d, 2, &err), &err);
    CHECK(gm_deform_anchor_count(d) == 11);
    CHECK_OK(gm_deform_solve(d, x, NULL, NULL, &err), &err);
    gm_grid_anchor b[11];
    for (int i = 0, k = 0; i < 12; i++)
        if (i != 2)
            b[k++] = a[i];
    CHECK_OK(solve_with(g, GM_SMOOTHNESS_THIN_PLATE, GM_SOLVER_DIRECT, b, 11, xf, NULL), NULL);
    double px = 0.8 / (double)h;
    CHECK_MSG(max_diff(x, xf, 3 * nn) / px < 0.01, "updated - fresh %.2e px",
              max_diff(x, xf, 3 * nn) / px);
    gm_deform_free(d);
    free(x);
    free(xf);
    gm_grid_free(g);
}

static void cancel_late(void *user, gm_stage stage, double fraction)
{
    (void)stage;
    cancel_ctx *c = user;
    if (fraction > 0.8 && fraction < 1.0 && ++c->reports >= 1)
        atomic_store(&c->cancel, 1);
}

/* A cancellation raised during the iterations stops the solve and frees what it made. */
static void test_cancel(void)
{
    const int64_t w = 300, h = 300;
    gm_grid *g = NULL;
    gm_error err;
    CHECK_OK(gm_grid_create(w, h, &g, NULL, &err), &err);
    gm_grid_anchor a[26];
    anchors_on_sheet(w, h, a, 26);
    double *x = malloc(3 * (size_t)(w * h) * sizeof *x);
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.solver = GM_SOLVER_MULTIGRID;
    gm_deform *d = NULL;
    CHECK_OK(gm_deform_create_ex(g, &o, a, 26, GM_STAGE_DEFORM_INITIAL, NULL, &d, &err), &err);
    cancel_ctx c = {0, 0, 0};
    gm_progress pr = {cancel_late, &c, &c.cancel};
    gmt_fault_arm(0);
    gm_status st = gm_deform_solve(d, x, NULL, &pr, &err);
    long live = gmt_fault_disarm();
    CHECK_EQ_INT(st, GM_E_CANCELED);
    CHECK_EQ_INT(live, 0);
    gm_deform_free(d);
    free(x);
    gm_grid_free(g);
}

static gm_status fault_body(void *p)
{
    const gm_grid_anchor *a = p;
    gm_grid *g = NULL;
    gm_deform *d = NULL;
    double *xyz = malloc(3 * 70 * 66 * sizeof *xyz);
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.solver = GM_SOLVER_MULTIGRID;
    o.smoothness = GM_SMOOTHNESS_PAPER;
    gm_status st = xyz ? gm_grid_create(70, 66, &g, NULL, NULL) : GM_E_NOMEM;
    if (st == GM_OK)
        st = gm_deform_create_ex(g, &o, a, 8, GM_STAGE_DEFORM_INITIAL, NULL, &d, NULL);
    if (st == GM_OK)
        st = gm_deform_solve(d, xyz, NULL, NULL, NULL);
    if (st == GM_OK)
        st = gm_deform_add_anchor(d, &a[8], NULL);
    if (st == GM_OK)
        st = gm_deform_solve_from(d, xyz, NULL, NULL, NULL);
    gm_deform_free(d);
    gm_grid_free(g);
    free(xyz);
    return st;
}

static void test_every_allocation_failure_is_nomem(void)
{
    gm_grid_anchor a[9];
    anchors_on_sheet(70, 66, a, 9);
    CHECK(gmt_fault_loop(fault_body, a, GM_OK) > 10);
}

/* ---- the worker pool (grid_pool.c) ---- */

typedef struct pool_work {
    int64_t *row; /* row[j] = j * round + j % 7 after dispatch `round` */
    int64_t round;
} pool_work;

static void pool_fill(void *vc, int64_t j0, int64_t j1, int worker)
{
    (void)worker;
    pool_work *c = vc;
    for (int64_t j = j0; j < j1; j++)
        c->row[j] = j * c->round + j % 7;
}

/* Many dispatches on one pool, each reading the last one's rows and the caller's writes
 * between them: a chunk run twice, skipped, or returned from early shows as a wrong row. */
static int pool_rounds(int threads, int rounds, int pause_every)
{
    enum { N = 1000 };
    gmi_pool *p = NULL;
    int64_t row[N];
    pool_work c = {row, 0};
    if (gmi_pool_create(threads, &p, NULL) != GM_OK)
        return 1;
    int bad = 0;
    for (int r = 1; r <= rounds && !bad; r++) {
        c.round = r; /* written by the caller, read by every worker */
        gmi_pool_run(p, N, 0, pool_fill, &c);
        for (int64_t j = 0; j < N; j++)
            bad |= row[j] != j * r + j % 7;
        if (pause_every && r % pause_every == 0) /* long enough for the workers to sleep */
            nanosleep(&(struct timespec){0, 2000000}, NULL);
    }
    gmi_pool_free(p);
    return bad;
}

static void *pool_thread(void *arg)
{
    *(int *)arg = pool_rounds(3, 3000, 500);
    return NULL;
}

static void test_pool_hand_over(void)
{
    /* one pool: its workers spin between back-to-back dispatches (when the machine has a
     * core per thread) and sleep across the pauses */
    CHECK_EQ_INT(pool_rounds(2, 20000, 1000), 0);
    CHECK_EQ_INT(pool_rounds(4, 5000, 250), 0);
    /* four pools at once: more pool threads than this machine's cores, so nobody spins */
    pthread_t t[4];
    int bad[4] = {1, 1, 1, 1};
    for (int i = 0; i < 4; i++)
        CHECK_EQ_INT(pthread_create(&t[i], NULL, pool_thread, &bad[i]), 0);
    for (int i = 0; i < 4; i++) {
        pthread_join(t[i], NULL);
        CHECK_EQ_INT(bad[i], 0);
    }
}

GMT_MAIN(GMT_CASE(test_galerkin_matches_dense), GMT_CASE(test_matches_direct),
         GMT_CASE(test_auto_and_names), GMT_CASE(test_warm_start),
         GMT_CASE(test_columns_side_by_side), GMT_CASE(test_side_by_side_cancel_and_faults),
         GMT_CASE(test_updates), GMT_CASE(test_cancel),
         GMT_CASE(test_every_allocation_failure_is_nomem), GMT_CASE(test_pool_hand_over))
