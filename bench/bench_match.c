/*
 * Matching speed on a synthetic case of the paper's sizes: an image grid (default 512²)
 * whose FS are distances to k = 26 pixels, and n mesh vertices (default 33,000) scattered
 * over it; the hierarchy search vs brute force on a sample.
 *   bench_match [size] [vertices] [k]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <geomask/geomask.h>
#include <geomask/match.h>

#include "util.h"

int main(int argc, char **argv)
{
    bench_header("match", argc, argv);
    int64_t n = argc > 1 ? strtol(argv[1], NULL, 10) : 512;
    size_t nv = argc > 2 ? (size_t)strtol(argv[2], NULL, 10) : 33000,
           k = argc > 3 ? (size_t)strtol(argv[3], NULL, 10) : 26;
    size_t np = (size_t)(n * n);
    float *fs = malloc(k * np * sizeof *fs), *fm = malloc(k * nv * sizeof *fm);
    double *cp = malloc(2 * k * sizeof *cp), *pix = malloc(2 * nv * sizeof *pix);
    int64_t *cv = malloc(k * sizeof *cv);
    uint8_t *cand = malloc(nv);
    srand(1);
    for (size_t a = 0; a < k; a++) {
        cp[2 * a] = 1 + (double)rand() / RAND_MAX * (double)(n - 2);
        cp[2 * a + 1] = 1 + (double)rand() / RAND_MAX * (double)(n - 2);
        cv[a] = (int64_t)a;
    }
    for (size_t j = 0; j < np; j++)
        for (size_t a = 0; a < k; a++)
            fs[a * np + j] = (float)hypot((double)(j % (size_t)n) + 0.5 - cp[2 * a],
                                          (double)(j / (size_t)n) + 0.5 - cp[2 * a + 1]);
    for (size_t v = 0; v < nv; v++) {
        /* vertices along a raster so consecutive ones are neighbours, as on a mesh */
        double x = v < k ? cp[2 * v] : 0.5 + fmod((double)v * 0.37, (double)n - 1);
        double y = v < k ? cp[2 * v + 1] : 0.5 + (double)v / (double)nv * ((double)n - 1);
        cand[v] = v >= k;
        for (size_t a = 0; a < k; a++)
            fm[a * nv + v] = (float)(hypot(x - cp[2 * a], y - cp[2 * a + 1]) *
                                     (1 + 0.01 * ((double)rand() / RAND_MAX - 0.5)));
    }
    gm_match_input in = {k, nv, fm, n, n, fs, cv, cp, cand, NULL, NULL};
    for (int threads = 1; threads <= 2; threads++)
        for (int sub = 0; sub <= 1; sub++) {
            gm_match_params p = {1e9, 0.8, 1.25, sub, threads, 0};
            gm_match_output out = {pix, NULL, NULL, NULL, 0, 0, 0, 0, 0, 0, 0};
            gm_error e;
            double t0 = bench_now();
            if (gm_match(&in, &p, &out, NULL, &e) != GM_OK) {
                fprintf(stderr, "match failed: %s\n", e.msg);
                return 1;
            }
            double t = bench_now() - t0;
            printf("%lldx%lld k=%zu vertices=%zu threads=%d subpixel=%d: total %.3f s "
                   "(build %.3f, queries %.3f = %.2f us/vertex, subpixel %.3f); walk exact "
                   "%.1f%%; peak RSS %.0f MiB\n",
                   (long long)n, (long long)n, k, nv, threads, sub, t, out.build_seconds,
                   out.query_seconds, 1e6 * out.query_seconds / (double)out.candidates,
                   out.subpixel_seconds, 100.0 * (double)out.walk_exact / (double)out.candidates,
                   bench_peak_rss_mib());
        }
    return 0;
}
