/*
 * A deformation solved on every s-th node (geomask/grid.h, "Grid steps"). The surface is a
 * thin plate pulled by anchors: between anchors a few pixels apart it is smooth far below the
 * pixel scale, so solving the same energy on a coarser lattice and interpolating it costs a
 * fraction of the full solve (s² fewer unknowns) for an answer within a small part of a
 * pixel — measured per case in bench_table1 and in test_grid_step.
 *
 * The same energy on the coarse lattice: both smoothness operators are second differences,
 * which at spacing s read s² times the pixel-spacing ones on s⁻² as many nodes, so the
 * coarse smoothness energy is s² times the fine one. Scaling every anchor's row weight by s
 * (its square by s²) keeps the fine energy's minimizer.
 *
 * Coarse node (I, J) sits on fine node (I·s, J·s); the lattice reaches one node beyond the
 * image where s does not divide W − 1. Interpolation is Catmull–Rom, separable: it passes
 * through the coarse nodes (so a kept surface sampled at them is the coarse solution again,
 * and a warm start starts where the last solve stopped) and is C¹, so shading of the
 * interpolated surface shows no lattice.
 */
#include <math.h>
#include <string.h>

#include "grid/grid_internal.h"

int64_t gm_grid_step_extent(int64_t n, int step)
{
    return step <= 1 ? n : (n - 1 + step - 1) / step + 1;
}

int gm_grid_auto_step(int64_t w, int64_t h, size_t anchors)
{
    double want = GMI_MAX((double)GM_GRID_STEP_MIN_NODES, 4.0 * (double)anchors);
    double s = floor(sqrt((double)w * (double)h / want));
    return gm_grid_step_clamp(w, h, s < 1 ? 1 : s > GM_GRID_STEP_MAX ? GM_GRID_STEP_MAX : (int)s);
}

int gm_grid_step_clamp(int64_t w, int64_t h, int step)
{
    /* the coarse lattice keeps at least 3 nodes a side (a grid's minimum) */
    while (step > 1 && (gm_grid_step_extent(w, step) < 3 || gm_grid_step_extent(h, step) < 3))
        step--;
    return step < 1 ? 1 : step;
}

void gm_grid_step_anchors(const gm_grid_anchor *a, size_t n, int step, gm_grid_anchor *out)
{
    const double s = step;
    for (size_t i = 0; i < n; i++) {
        out[i] = a[i];
        /* pixel position: node i's centre is i + 0.5, coarse node I's is I·s + 0.5 */
        out[i].x = (a[i].x - 0.5) / s + 0.5;
        out[i].y = (a[i].y - 0.5) / s + 0.5;
        out[i].weight = a[i].weight * s;
    }
}

void gm_grid_step_sample(const double *fine, int64_t w, int64_t h, int step, double *coarse)
{
    const int64_t cw = gm_grid_step_extent(w, step), ch = gm_grid_step_extent(h, step);
    for (int64_t J = 0; J < ch; J++) {
        int64_t j = GMI_MIN(J * step, h - 1);
        for (int64_t I = 0; I < cw; I++) {
            int64_t i = GMI_MIN(I * step, w - 1);
            memcpy(coarse + 3 * (J * cw + I), fine + 3 * (j * w + i), 3 * sizeof *fine);
        }
    }
}

/* Catmull–Rom weights at t ∈ [0, 1) between nodes 1 and 2 of four. */
static void cr_weights(double t, double c[4])
{
    double t2 = t * t, t3 = t2 * t;
    c[0] = 0.5 * (-t3 + 2 * t2 - t);
    c[1] = 0.5 * (3 * t3 - 5 * t2 + 2);
    c[2] = 0.5 * (-3 * t3 + 4 * t2 + t);
    c[3] = 0.5 * (t3 - t2);
}

/* Along a row: n fine samples from m coarse ones (3 coordinates each); beyond the lattice the end
 * values are extended linearly (a thin plate's natural boundary is straight). */
static void axis(const double *src, int64_t m, int64_t n, int step, double *dst)
{
    for (int64_t i = 0; i < n; i++) {
        int64_t I = i / step;
        double t = (double)(i - I * step) / step, c[4];
        cr_weights(t, c);
        double v[3] = {0, 0, 0};
        for (int k = 0; k < 4; k++) {
            int64_t q = I - 1 + k;
            for (int d = 0; d < 3; d++) {
                double x;
                if (q < 0)
                    x = 2 * src[d] - src[3 + d];
                else if (q >= m)
                    x = 2 * src[3 * (m - 1) + d] - src[3 * (m - 2) + d];
                else
                    x = src[3 * q + d];
                v[d] += c[k] * x;
            }
        }
        for (int d = 0; d < 3; d++)
            dst[3 * i + d] = v[d];
    }
}

static int64_t I_clamp(int64_t q, int64_t m)
{
    return q < 0 ? 0 : q >= m ? m - 1 : q;
}

gm_status gm_grid_step_upsample(const double *coarse, int64_t w, int64_t h, int step, double *fine,
                                gm_error *err)
{
    const int64_t cw = gm_grid_step_extent(w, step), ch = gm_grid_step_extent(h, step);
    if (step <= 1) {
        memcpy(fine, coarse, (size_t)(w * h) * 3 * sizeof *fine);
        return GM_OK;
    }
    /* rows first (ch rows of w samples), then columns */
    double *rows = gmi_malloc_array((size_t)(ch * w), 3 * sizeof *rows);
    if (!rows)
        return gmi_error_nomem(err, "surface interpolation");
    for (int64_t J = 0; J < ch; J++)
        axis(coarse + 3 * J * cw, cw, w, step, rows + 3 * J * w);
    /* each fine row from four interpolated rows, whole rows at a time (contiguous) */
    const size_t rw = 3 * (size_t)w;
    for (int64_t j = 0; j < h; j++) {
        int64_t J = j / step;
        double c[4];
        cr_weights((double)(j - J * step) / step, c);
        double *out = fine + 3 * j * w;
        memset(out, 0, rw * sizeof *out);
        for (int k = 0; k < 4; k++) {
            int64_t q = I_clamp(J - 1 + k, ch);
            const double *r = rows + (size_t)q * rw;
            if (J - 1 + k < 0 || J - 1 + k >= ch) { /* linear extension: 2·end − next */
                const double *r2 = rows + (size_t)(q == 0 ? 1 : ch - 2) * rw;
                for (size_t e = 0; e < rw; e++)
                    out[e] += c[k] * (2 * r[e] - r2[e]);
            } else {
                for (size_t e = 0; e < rw; e++)
                    out[e] += c[k] * r[e];
            }
        }
    }
    gmi_free(rows);
    return GM_OK;
}

gm_status gm_deform_stepped(const gm_grid *coarse, int64_t w, int64_t h, int step,
                            const gm_deform_options *opt, const gm_grid_anchor *a, size_t n,
                            gm_stage stage, const gm_progress *progress, const double *start,
                            double *xyz, gm_deform_stats *stats, gm_error *err)
{
    if (!coarse || !opt || !xyz || !stats || step < 1 || (n && !a) ||
        gm_grid_width(coarse) != gm_grid_step_extent(w, step) ||
        gm_grid_height(coarse) != gm_grid_step_extent(h, step))
        return gmi_error(err, GM_E_INVALID_ARG,
                         "gm_deform_stepped: the lattice is not the %lld x %lld grid at step %d",
                         (long long)w, (long long)h, step);
    const size_t cn = (size_t)(gm_grid_width(coarse) * gm_grid_height(coarse));
    gm_grid_anchor *ca = gmi_malloc_array(n ? n : 1, sizeof *ca);
    double *cxyz = gmi_malloc_array(cn, 3 * sizeof *cxyz);
    gm_deform *d = NULL;
    gm_status st = GM_OK;
    if (!ca || !cxyz) {
        st = gmi_error_nomem(err, "deformation on the coarse lattice");
        goto done;
    }
    gm_grid_step_anchors(a, n, step, ca);
    if ((st = gm_deform_create_ex(coarse, opt, ca, n, stage, progress, &d, err)) != GM_OK)
        goto done;
    if (start) {
        gm_grid_step_sample(start, w, h, step, cxyz);
        st = gm_deform_solve_from(d, cxyz, stats, progress, err);
    } else {
        st = gm_deform_solve(d, cxyz, stats, progress, err);
    }
    if (st == GM_OK) {
        double t0 = gmi_now();
        st = gm_grid_step_upsample(cxyz, w, h, step, xyz, err);
        stats->upsample_seconds = gmi_now() - t0;
        stats->grid_step = step;
    }
done:
    gm_deform_free(d);
    gmi_free(ca), gmi_free(cxyz);
    return st;
}
