/*
 * Geodesic distances on a flat 2048² grid from a corner source (SPEC section 2, step 2):
 * distances up to 2896 px, where a heat solution with t = h² would underflow. Fast
 * marching (the default method for grids this size): mean relative error <= 0.5 %, max
 * <= 2 px, every pixel reached. The heat method is not run at this size here: its three
 * factorizations of 4.2M unknowns take about 10 GB; bench/bench_geodesics.c measures it.
 */
#include <geomask/geodesics.h>
#include <geomask/geomask.h>

#include "geodesics_internal.h"
#include "harness.h"

static void test_corner_2048_fmm(void)
{
    const int n = 2048;
    double *xyz = malloc(sizeof *xyz * 3 * (size_t)n * n);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double *p = xyz + 3 * ((size_t)j * n + i);
            p[0] = i;
            p[1] = j;
            p[2] = 0.0;
        }
    gm_geodesic_params p = {.method = GM_GEODESICS_FMM};
    gm_geosurface *s = NULL;
    gm_error err;
    CHECK_OK(gm_geosurface_from_grid(n, n, xyz, &p, &s, &err), &err);
    free(xyz);
    const gm_geosource src[2] = {{.x = 0.5, .y = 0.5}, {.x = 2047.9, .y = 0.1}};
    float *d = malloc(sizeof *d * 2 * (size_t)n * n);
    CHECK_OK(gm_geodesics_compute(s, src, 2, d, GM_STAGE_GEODESICS_IMAGE, NULL, &err), &err);
    for (int k = 0; k < 2; k++) {
        /* pixel positions outside the node rectangle are clamped onto it */
        double gx = fmin(fmax(src[k].x - 0.5, 0.0), n - 1.0);
        double gy = fmin(fmax(src[k].y - 0.5, 0.0), n - 1.0);
        double sum = 0.0, mx = 0.0;
        long cnt = 0, unreached = 0;
        for (int j = 0; j < n; j++)
            for (int i = 0; i < n; i++) {
                double v = d[(size_t)k * n * n + (size_t)j * n + i], ex = hypot(i - gx, j - gy);
                unreached += !isfinite(v);
                double e = fabs(v - ex);
                mx = e > mx ? e : mx;
                if (ex >= 1.0) {
                    sum += e / ex;
                    cnt++;
                }
            }
        fprintf(stderr, "  corner 2048 fmm source %d: mean relative %.5f %%, max %.4f px\n", k,
                100.0 * sum / (double)cnt, mx);
        CHECK_EQ_INT(unreached, 0);
        CHECK(sum / (double)cnt <= 0.005);
        CHECK(mx <= 2.0);
    }
    free(d);
    gm_geosurface_free(s);
}

GMT_MAIN(GMT_CASE(test_corner_2048_fmm))
