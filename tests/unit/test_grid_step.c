/*
 * Grid steps (geomask/grid.h, grid_step.c): the automatic step, the interpolation, and a
 * stepped solve against the full one on a smooth problem with both smoothness kinds. The
 * last one also solves with the anchors' weights left unscaled, and checks that it is far
 * worse: the weight scaling is what keeps the fine energy's minimizer.
 */
#include <math.h>

#include <geomask/geomask.h>
#include <geomask/grid.h>

#include "harness.h"

static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;
static double rnd(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (double)(rng_state >> 11) / 9007199254740992.0;
}

static void test_extent_and_auto_step(void)
{
    CHECK_EQ_INT(gm_grid_step_extent(512, 1), 512);
    CHECK_EQ_INT(gm_grid_step_extent(512, 2), 257); /* last node at 512, one beyond 511 */
    CHECK_EQ_INT(gm_grid_step_extent(513, 2), 257);
    CHECK_EQ_INT(gm_grid_step_extent(3648, 12), 305);
    CHECK_EQ_INT(gm_grid_auto_step(256, 256, 26), 1);
    CHECK_EQ_INT(gm_grid_auto_step(200, 200, 1400), 1);
    CHECK_EQ_INT(gm_grid_auto_step(512, 512, 26), 2);
    CHECK_EQ_INT(gm_grid_auto_step(512, 512, 14000), 2);
    CHECK_EQ_INT(gm_grid_auto_step(512, 512, 20000), 1); /* 4 nodes per anchor */
    CHECK_EQ_INT(gm_grid_auto_step(1024, 1024, 1200), 4);
    CHECK_EQ_INT(gm_grid_auto_step(3648, 2736, 14000), 12);
    CHECK_EQ_INT(gm_grid_auto_step(40000, 40000, 10), GM_GRID_STEP_MAX);
    CHECK_EQ_INT(gm_grid_step_clamp(5, 100, 4), 3); /* 5 wide: step 3 keeps 3 nodes */
    CHECK_EQ_INT(gm_grid_step_clamp(3, 3, 16), 1);
}

/* Catmull–Rom passes through the coarse nodes and reproduces affine surfaces, extension
 * beyond the lattice included. */
static void test_upsample(void)
{
    const int64_t w = 23, h = 17;
    const int step = 3;
    const int64_t cw = gm_grid_step_extent(w, step), ch = gm_grid_step_extent(h, step);
    double coarse[3 * 9 * 7], fine[3 * 23 * 17], back[3 * 9 * 7];
    CHECK_EQ_INT(cw, 9);
    CHECK_EQ_INT(ch, 7);
    gm_error e;
    for (int64_t q = 0; q < 3 * cw * ch; q++)
        coarse[q] = rnd() * 10 - 5;
    CHECK_OK(gm_grid_step_upsample(coarse, w, h, step, fine, &e), &e);
    for (int64_t J = 0; J < ch; J++)
        for (int64_t I = 0; I < cw; I++)
            if (I * step < w && J * step < h)
                for (int c = 0; c < 3; c++)
                    CHECK_NEAR(fine[3 * (J * step * w + I * step) + c],
                               coarse[3 * (J * cw + I) + c], 1e-12);
    /* sampling the interpolated surface gives the coarse nodes back (inside the image) */
    gm_grid_step_sample(fine, w, h, step, back);
    CHECK_NEAR(back[3 * (2 * cw + 5) + 1], coarse[3 * (2 * cw + 5) + 1], 1e-12);
    /* affine */
    for (int64_t J = 0; J < ch; J++)
        for (int64_t I = 0; I < cw; I++) {
            double x = (double)(I * step), y = (double)(J * step);
            double *p = coarse + 3 * (J * cw + I);
            p[0] = 2 * x - y + 1, p[1] = 0.5 * x + 3 * y, p[2] = -x + 0.25 * y - 7;
        }
    CHECK_OK(gm_grid_step_upsample(coarse, w, h, step, fine, &e), &e);
    double worst = 0;
    for (int64_t j = 0; j < h; j++)
        for (int64_t i = 0; i < w; i++) {
            const double *p = fine + 3 * (j * w + i), x = (double)i, y = (double)j;
            worst = fmax(worst, fabs(p[0] - (2 * x - y + 1)));
            worst = fmax(worst, fabs(p[1] - (0.5 * x + 3 * y)));
            worst = fmax(worst, fabs(p[2] - (-x + 0.25 * y - 7)));
        }
    CHECK_MSG(worst < 1e-9, "affine surface off by %g", worst);
    /* step 1: a copy of a surface of the grid's own size */
    double copy[3 * 23 * 17];
    CHECK_OK(gm_grid_step_upsample(fine, w, h, 1, copy, &e), &e);
    CHECK_NEAR(copy[3 * (16 * w + 22) + 2], fine[3 * (16 * w + 22) + 2], 0);
}

/* z of a smooth height field over the image, in pixels */
static double bump(double x, double y)
{
    return 12.0 * sin(x / 23.0) * cos(y / 31.0) + 0.02 * x * y / 10.0;
}

/* Largest |z| difference (pixels) between the stepped and the full solve over the nodes
 * inside the anchors' box (beyond the data the thin plate extrapolates, and there the two
 * discretizations differ in slope: not what a step is judged by). */
static double stepped_error(gm_smoothness kind, double weight, int step, int scale_weights)
{
    const int64_t w = 129, h = 97;
    enum { N = 160 };
    gm_grid_anchor a[N];
    rng_state = 12345;
    for (int i = 0; i < N; i++) {
        double x = 10 + rnd() * ((double)w - 20), y = 10 + rnd() * ((double)h - 20);
        /* unscaled: divide here what gm_deform_stepped multiplies */
        a[i] = (gm_grid_anchor){x, y, {x, y, bump(x, y)}, scale_weights ? weight : weight / step};
    }
    gm_error e;
    gm_grid *full = NULL, *coarse = NULL;
    CHECK_OK(gm_grid_create(w, h, &full, NULL, &e), &e);
    CHECK_OK(gm_grid_create(gm_grid_step_extent(w, step), gm_grid_step_extent(h, step), &coarse,
                            NULL, &e),
             &e);
    gm_deform_options o;
    gm_deform_options_init(&o);
    o.smoothness = kind;
    o.solver = GM_SOLVER_DIRECT;
    double *xf = malloc((size_t)(w * h) * 3 * sizeof *xf);
    double *xs = malloc((size_t)(w * h) * 3 * sizeof *xs);
    gm_deform *d = NULL;
    gm_deform_stats st;
    gm_grid_anchor fa[N];
    for (int i = 0; i < N; i++)
        fa[i] = a[i], fa[i].weight = weight;
    CHECK_OK(gm_deform_create_ex(full, &o, fa, N, GM_STAGE_DEFORM_FINAL, NULL, &d, &e), &e);
    CHECK_OK(gm_deform_solve(d, xf, &st, NULL, &e), &e);
    gm_deform_free(d);
    CHECK_OK(gm_deform_stepped(coarse, w, h, step, &o, a, N, GM_STAGE_DEFORM_FINAL, NULL, NULL, xs,
                               &st, &e),
             &e);
    CHECK_EQ_INT(st.grid_step, step);
    double worst = 0;
    for (int64_t j = 10; j < h - 10; j++)
        for (int64_t i = 10; i < w - 10; i++)
            for (int c = 0; c < 3; c++)
                worst = fmax(worst, fabs(xf[3 * (j * w + i) + c] - xs[3 * (j * w + i) + c]));
    /* a lattice that does not fit the grid is refused */
    CHECK_EQ_INT(gm_deform_stepped(coarse, w + 7, h, step, &o, a, N, GM_STAGE_DEFORM_FINAL, NULL,
                                   NULL, xs, &st, &e),
                 GM_E_INVALID_ARG);
    free(xf), free(xs);
    gm_grid_free(full), gm_grid_free(coarse);
    return worst;
}

static void test_stepped_solve(void)
{
    const gm_smoothness kinds[2] = {GM_SMOOTHNESS_THIN_PLATE, GM_SMOOTHNESS_PAPER};
    for (int k = 0; k < 2; k++) {
        for (int step = 2; step <= 4; step += 2) {
            /* weight 0.05: the smoothness term shapes the answer, so its scale shows */
            double good = stepped_error(kinds[k], 0.05, step, 1);
            double bad = stepped_error(kinds[k], 0.05, step, 0);
            double firm = stepped_error(kinds[k], 1.0, step, 1);
            printf("%-10s step %d: max |stepped - full| %.4f px (weight 0.05), %.4f px (weight "
                   "1); weights unscaled %.4f px\n",
                   gm_smoothness_name(kinds[k]), step, good, firm, bad);
            CHECK_MSG(good < 0.1 * step, "step %d: %g px", step, good);
            CHECK_MSG(firm < 0.1 * step, "step %d: %g px", step, firm);
            CHECK_MSG(bad > 3 * good, "unscaled %g px, scaled %g px", bad, good);
        }
    }
}

GMT_MAIN(GMT_CASE(test_extent_and_auto_step), GMT_CASE(test_upsample), GMT_CASE(test_stepped_solve))
