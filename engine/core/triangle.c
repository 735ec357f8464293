/* Triangle geometry the engine shares (core/internal.h). gmi_triangle_frame: the one frame
 * the uv solve's gradient operators and the metrics' Jacobians are both written in, so the
 * two agree on which triangles have a shape at all. gmi_vertex_normal_sums: the
 * area-weighted sums that textured.glb's and the relief's normals (gmi_vertex_normals), a
 * point cloud's surface normals and the camera's facing test all start from. */
#include <math.h>
#include <string.h>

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

void gmi_vertex_normal_sums(const double *p, size_t nv, const uint32_t *t, size_t nt, double *n)
{
    memset(n, 0, 3 * nv * sizeof *n);
    for (size_t f = 0; f < nt; f++) {
        const double *a = p + 3 * t[3 * f], *b = p + 3 * t[3 * f + 1], *c = p + 3 * t[3 * f + 2];
        double e[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        double g[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double x[3] = {e[1] * g[2] - e[2] * g[1], e[2] * g[0] - e[0] * g[2],
                       e[0] * g[1] - e[1] * g[0]};
        for (int k = 0; k < 3; k++)
            for (int d = 0; d < 3; d++)
                n[3 * t[3 * f + (size_t)k] + (size_t)d] += x[d];
    }
}

void gmi_vertex_normals(const double *p, size_t nv, const uint32_t *t, size_t nt, double *n)
{
    gmi_vertex_normal_sums(p, nv, t, nt, n);
    for (size_t v = 0; v < nv; v++) {
        double *m = n + 3 * v, l = sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
        if (l > 0 && isfinite(l)) {
            m[0] /= l;
            m[1] /= l;
            m[2] /= l;
        } else {
            m[0] = m[1] = 0;
            m[2] = 1;
        }
    }
}
