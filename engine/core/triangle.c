/* A triangle's own planar frame (core/internal.h, gmi_triangle_frame): the one frame the uv
 * solve's gradient operators and the metrics' Jacobians are both written in, so the two
 * agree on which triangles have a shape at all. */
#include <math.h>

#include "core/internal.h"

int gmi_triangle_frame(const double *a, const double *b, const double *c, double min_rel,
                       gmi_frame *f)
{
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    if (!(l1 > 0))
        return 0;
    double x2 = (e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / l1;
    double n2 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
    double y2sq = n2 - x2 * x2;
    if (!(y2sq > min_rel * n2))
        return 0;
    f->l1 = l1, f->x2 = x2, f->y2 = sqrt(y2sq);
    return 1;
}
