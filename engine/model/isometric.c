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

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int gm_isometry_bound(const float *fm, size_t nv, const gm_constraint *c, size_t k,
                      const uint8_t *known, gm_isometry_fit *out)
{
    size_t fields = 0;
    for (size_t a = 0; a < k; a++)
        fields += known[a] != 0;
    if (fields >= k) {
        gm_isometry_fit_pairs(fm, nv, c, k, out);
        return 0;
    }
    double *u = gmi_malloc_array(fields * fields + 1, sizeof *u);
    if (!u)
        return -1;
    double sdi = 0, sii = 0;
    size_t n = 0, all = 0, inf = 0;
    for (size_t a = 0; a < k; a++)
        for (size_t b = a + 1; b < k; b++) {
            double di = hypot(c[a].x - c[b].x, c[a].y - c[b].y);
            if (!(di > 0))
                continue;
            all++; /* the full test's mean divides by at most this many pairs */
            if (!known[a] || !known[b])
                continue;
            double dm = 0.5 * ((double)fm[a * nv + (size_t)c[b].vertex] +
                               (double)fm[b * nv + (size_t)c[a].vertex]);
            if (!isfinite(dm))
                continue;
            sdi += dm * di;
            sii += di * di;
            if (dm > 0)
                u[n++] = log(dm / di);
            else
                inf++;
        }
    out->pairs = n + inf;
    out->fields = fields;
    out->spread_is_bound = 1;
    out->scale = sii > 0 ? sdi / sii : (double)NAN;
    double sum = 0;
    if (inf) {
        sum = (double)INFINITY;
    } else if (n) {
        qsort(u, n, sizeof *u, cmp_double);
        double med = u[n / 2];
        for (size_t i = 0; i < n; i++)
            sum += fabs(u[i] - med);
    }
    out->spread = all && fields >= 2 ? sum / (double)all : (double)NAN;
    gmi_free(u);
    return 0;
}
