/*
 * The isometric test (SPEC section 2.7, model "isometric"): a developable mesh with the
 * image wrapped on it without stretch has mesh geodesics equal to straight image distances
 * times one scale, so the constraint pairs' ratios r_ab = d_M / d_I agree. The scale is the
 * least-squares factor of d_M ≈ s·d_I; the spread is the mean |log(r_ab / s)|. Measured by
 * the reference prototype: 0.0005–0.0016 on exactly developable cases, 0.08–0.10 on a
 * sphere; a photo's foreshortening or a bust's curvature give several percent.
 */
#include <math.h>
#include <stdlib.h>

#include <geomask/model.h>

#include "core/internal.h"

void gm_isometry_fit_pairs(const float *fm, size_t nv, const gm_constraint *c, size_t k,
                           gm_isometry_fit *out)
{
    double sdi = 0, sii = 0;
    size_t n = 0;
    for (size_t a = 0; a < k; a++)
        for (size_t b = a + 1; b < k; b++) {
            double dm = 0.5 * ((double)fm[a * nv + (size_t)c[b].vertex] +
                               (double)fm[b * nv + (size_t)c[a].vertex]);
            double di = hypot(c[a].x - c[b].x, c[a].y - c[b].y);
            if (!(di > 0) || !isfinite(dm))
                continue;
            sdi += dm * di;
            sii += di * di;
            n++;
        }
    out->pairs = n;
    out->fields = k;
    out->spread_is_bound = 0;
    out->scale = sii > 0 ? sdi / sii : (double)NAN;
    double spread = 0;
    for (size_t a = 0; a < k && n; a++)
        for (size_t b = a + 1; b < k; b++) {
            double dm = 0.5 * ((double)fm[a * nv + (size_t)c[b].vertex] +
                               (double)fm[b * nv + (size_t)c[a].vertex]);
            double di = hypot(c[a].x - c[b].x, c[a].y - c[b].y);
            if (!(di > 0) || !isfinite(dm))
                continue;
            spread += dm > 0 ? fabs(log(dm / (out->scale * di))) : (double)INFINITY;
        }
    out->spread = n ? spread / (double)n : (double)NAN;
}

/* A lower bound on a pair's log ratio where its mesh distance is not known: the chord (or,
 * with one field known, the mean of that field's value and the chord, as the full test
 * symmetrises), a hair shorter for the fields' float rounding. */
#define CHORD_SLACK 1e-6

typedef struct bound_term {
    double v;
    int exact; /* |v − t| (a known pair) or max(0, v − t) (a pair bounded below) */
} bound_term;

static int cmp_term(const void *a, const void *b)
{
    double x = ((const bound_term *)a)->v, y = ((const bound_term *)b)->v;
    return (x > y) - (x < y);
}

/* min over t of Σ_exact |v − t| + Σ_below max(0, v − t): convex and piecewise linear, so
 * the least value is at one of the v (sorted here), found in one sweep. 0 without exact
 * terms (t → ∞). */
static double min_over_t(bound_term *tm, size_t m)
{
    size_t exact = 0;
    for (size_t i = 0; i < m; i++)
        exact += (size_t)tm[i].exact;
    if (!exact)
        return 0;
    qsort(tm, m, sizeof *tm, cmp_term);
    double t = tm[0].v, g = 0;
    for (size_t i = 0; i < m; i++)
        g += tm[i].exact ? fabs(tm[i].v - t) : fmax(0.0, tm[i].v - t);
    double best = g;
    /* the slope on (v_i, v_{i+1}): +1 per exact term at or below v_i, −1 per term of either
     * kind above it (a bounded term below t is 0 and flat) */
    size_t below_exact = 0;
    for (size_t i = 0; i + 1 < m; i++) {
        below_exact += (size_t)tm[i].exact;
        double slope = (double)below_exact - (double)(m - i - 1);
        g += slope * (tm[i + 1].v - tm[i].v);
        best = fmin(best, g);
    }
    return fmax(best, 0.0);
}

int gm_isometry_bound(const float *fm, size_t nv, const gm_constraint *c, size_t k,
                      const uint8_t *known, const double *pos, gm_isometry_fit *out)
{
    size_t fields = 0;
    for (size_t a = 0; a < k; a++)
        fields += known[a] != 0;
    if (fields >= k) {
        gm_isometry_fit_pairs(fm, nv, c, k, out);
        return 0;
    }
    /* chords bound the unknown pairs only when they are finite: a known field that reaches
     * every constraint vertex puts all of them on one component */
    int one_component = 0;
    for (size_t a = 0; a < k && pos && !one_component; a++) {
        if (!known[a])
            continue;
        one_component = 1;
        for (size_t b = 0; b < k; b++)
            one_component &= isfinite(fm[a * nv + (size_t)c[b].vertex]) != 0;
    }
    bound_term *tm = gmi_malloc_array(k * (k - 1) / 2 + 1, sizeof *tm);
    if (!tm)
        return -1;
    double sdi = 0, sii = 0;
    size_t n = 0, m = 0, all = 0, inf = 0;
    for (size_t a = 0; a < k; a++)
        for (size_t b = a + 1; b < k; b++) {
            double di = hypot(c[a].x - c[b].x, c[a].y - c[b].y);
            if (!(di > 0))
                continue;
            all++; /* the full test's mean divides by at most this many pairs */
            if (!known[a] || !known[b]) {
                if (!one_component)
                    continue;
                const double *p = pos + 3 * (size_t)c[a].vertex, *q = pos + 3 * (size_t)c[b].vertex;
                double ch = (1.0 - CHORD_SLACK) *
                            sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                 (p[2] - q[2]) * (p[2] - q[2]));
                double lo = ch;
                if (known[a] || known[b]) {
                    double x = known[a] ? (double)fm[a * nv + (size_t)c[b].vertex]
                                        : (double)fm[b * nv + (size_t)c[a].vertex];
                    lo = 0.5 * (fmax(x, ch) + ch);
                }
                if (lo > 0)
                    tm[m++] = (bound_term){log(lo / di), 0};
                continue;
            }
            double dm = 0.5 * ((double)fm[a * nv + (size_t)c[b].vertex] +
                               (double)fm[b * nv + (size_t)c[a].vertex]);
            if (!isfinite(dm))
                continue;
            sdi += dm * di;
            sii += di * di;
            if (dm > 0) {
                tm[m++] = (bound_term){log(dm / di), 1};
                n++;
            } else {
                inf++;
            }
        }
    out->pairs = n + inf;
    out->fields = fields;
    out->spread_is_bound = 1;
    out->scale = sii > 0 ? sdi / sii : (double)NAN;
    double sum = inf ? (double)INFINITY : min_over_t(tm, m);
    out->spread = all && fields >= 2 ? sum / (double)all : (double)NAN;
    gmi_free(tm);
    return 0;
}
