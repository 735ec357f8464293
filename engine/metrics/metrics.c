/*
 * SPEC section 3 metrics. Triangles are those of the mesh's internal triangulation; uv
 * quantities use pixel coordinates (x, y), which only flips every orientation alike.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/metrics.h>

#include "core/dense.h"
#include "core/internal.h"

void gm_surface_sample(const double *s, int64_t w, int64_t h, double x, double y, double out[3])
{
    double gx = x - 0.5, gy = y - 0.5;
    gx = gx < 0 ? 0 : gx > (double)(w - 1) ? (double)(w - 1) : gx;
    gy = gy < 0 ? 0 : gy > (double)(h - 1) ? (double)(h - 1) : gy;
    int64_t i0 = (int64_t)gx, j0 = (int64_t)gy;
    if (i0 > w - 2)
        i0 = w - 2;
    if (j0 > h - 2)
        j0 = h - 2;
    double fx = gx - (double)i0, fy = gy - (double)j0;
    const double *p00 = s + 3 * (j0 * w + i0), *p10 = p00 + 3, *p01 = p00 + 3 * w, *p11 = p01 + 3;
    for (int c = 0; c < 3; c++)
        out[c] = (1 - fx) * (1 - fy) * p00[c] + fx * (1 - fy) * p10[c] + (1 - fx) * fy * p01[c] +
                 fx * fy * p11[c];
}

/* Linear-interpolation percentile (numpy's default) of v[0 .. n), which it reorders. */
static double percentile(double *v, size_t n, double q)
{
    return n ? gmi_percentile(v, n, q) : GMI_NAN;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

static double dist3(const double *a, const double *b)
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                (a[2] - b[2]) * (a[2] - b[2]));
}

/* σ1/σ2 of the linear map taking the 3D triangle (a, b, c) to the uv triangle, and the
 * two areas. Returns 0 when the 3D triangle is degenerate. */
static int triangle_map(const double *a, const double *b, const double *c, const double *ua,
                        const double *ub, const double *uc, double *ratio, double *area3,
                        double *area_uv)
{
    gmi_frame f;
    if (!gmi_triangle_frame(a, b, c, 1e-24, &f))
        return 0;
    const double l1 = f.l1, x2 = f.x2, y2 = f.y2;
    /* X = [l1 x2; 0 y2] in the triangle's frame, U = [du1 du2; dv1 dv2]; J = U X⁻¹ */
    double du1 = ub[0] - ua[0], dv1 = ub[1] - ua[1], du2 = uc[0] - ua[0], dv2 = uc[1] - ua[1];
    double j11 = du1 / l1, j21 = dv1 / l1;
    double j12 = (du2 - j11 * x2) / y2, j22 = (dv2 - j21 * x2) / y2;
    double fro = j11 * j11 + j12 * j12 + j21 * j21 + j22 * j22;
    double det = fabs(j11 * j22 - j12 * j21);
    double disc = sqrt(fmax(0.0, fro * fro - 4 * det * det));
    double s1 = sqrt(0.5 * (fro + disc)), s2 = sqrt(fmax(0.0, 0.5 * (fro - disc)));
    *ratio = s2 > 0 ? s1 / s2 : GMI_INF;
    *area3 = 0.5 * l1 * y2;
    *area_uv = 0.5 * fabs(du1 * dv2 - du2 * dv1);
    return 1;
}

/* Unique edges of the measured triangles, packed (lo << 32 | hi), sorted. */
static size_t measured_edges(const uint32_t *t, size_t nt, const uint8_t *tri_ok, uint64_t *e)
{
    size_t n = 0;
    for (size_t i = 0; i < nt; i++) {
        if (!tri_ok[i])
            continue;
        for (int k = 0; k < 3; k++) {
            uint32_t a = t[3 * i + (size_t)k], b = t[3 * i + (size_t)(k + 1) % 3];
            e[n++] = a < b ? (uint64_t)a << 32 | b : (uint64_t)b << 32 | a;
        }
    }
    qsort(e, n, sizeof *e, cmp_u64);
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (m == 0 || e[i] != e[m - 1])
            e[m++] = e[i];
    return m;
}

static gm_status crack_metric(const gm_metrics_input *in, const double *px, const uint8_t *tri_ok,
                              gm_metrics *m, gm_error *err)
{
    const gm_mesh *mesh = in->mesh;
    size_t nt = gm_mesh_triangle_count(mesh);
    const double *pos = gm_mesh_positions(mesh);
    uint64_t *e = gmi_malloc_array(nt ? 3 * nt : 1, sizeof *e);
    double *q = gmi_malloc_array(nt ? 3 * nt : 1, sizeof *q);
    if (!e || !q) {
        gmi_free(e), gmi_free(q);
        return gmi_error_nomem(err, "metrics");
    }
    size_t ne = measured_edges(gm_mesh_triangles(mesh), nt, tri_ok, e), nq = 0;
    for (size_t i = 0; i < ne; i++) {
        size_t a = (size_t)(e[i] >> 32), b = (size_t)(e[i] & 0xffffffffu);
        double l3 = dist3(pos + 3 * a, pos + 3 * b);
        double lu = hypot(px[2 * a] - px[2 * b], px[2 * a + 1] - px[2 * b + 1]);
        if (l3 > 0)
            q[nq++] = lu / l3;
    }
    m->edges_measured = (int64_t)nq;
    double med = percentile(q, nq, 50);
    size_t long_n = 0;
    for (size_t i = 0; i < nq; i++)
        long_n += q[i] > 4 * med;
    m->cracks = nq ? (double)long_n / (double)nq : GMI_NAN;
    gmi_free(e), gmi_free(q);
    return GM_OK;
}

static gm_status triangle_metrics(const gm_metrics_input *in, const double *px, uint8_t *tri_ok,
                                  gm_metrics *m, gm_error *err)
{
    const gm_mesh *mesh = in->mesh;
    size_t nt = gm_mesh_triangle_count(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    const double *pos = gm_mesh_positions(mesh);
    double *ratio = gmi_malloc_array(nt ? nt : 1, sizeof *ratio);
    double *a3 = gmi_malloc_array(nt ? nt : 1, sizeof *a3);
    double *au = gmi_malloc_array(nt ? nt : 1, sizeof *au);
    if (!ratio || !a3 || !au) {
        gmi_free(ratio), gmi_free(a3), gmi_free(au);
        return gmi_error_nomem(err, "metrics");
    }
    const double delta = 1e-9 * (double)(in->width > in->height ? in->width : in->height);
    size_t n = 0, pos_n = 0, neg_n = 0, degen = 0, nr = 0, na = 0;
    double sum3 = 0, sumuv = 0;
    for (size_t i = 0; i < nt; i++) {
        const uint32_t *c = t + 3 * i;
        if (in->triangle)
            tri_ok[i] = in->triangle[i];
        else
            tri_ok[i] = isfinite(px[2 * c[0]]) && isfinite(px[2 * c[1]]) && isfinite(px[2 * c[2]]);
        if (!tri_ok[i])
            continue;
        n++;
        const double *ua = px + 2 * c[0], *ub = px + 2 * c[1], *uc = px + 2 * c[2];
        double ar = (ub[0] - ua[0]) * (uc[1] - ua[1]) - (ub[1] - ua[1]) * (uc[0] - ua[0]);
        double lmax =
            fmax(hypot(ub[0] - ua[0], ub[1] - ua[1]),
                 fmax(hypot(uc[0] - ub[0], uc[1] - ub[1]), hypot(ua[0] - uc[0], ua[1] - uc[1])));
        int degenerate = !(fabs(ar) > 2 * delta * lmax);
        if (degenerate)
            degen++;
        else
            pos_n += ar > 0, neg_n += ar < 0;
        double r, x3, xu;
        if (triangle_map(pos + 3 * c[0], pos + 3 * c[1], pos + 3 * c[2], ua, ub, uc, &r, &x3,
                         &xu)) {
            if (!degenerate && isfinite(r))
                ratio[nr++] = r;
            a3[na] = x3;
            au[na++] = xu;
            sum3 += x3;
            sumuv += xu;
        }
    }
    m->triangles_measured = (int64_t)n;
    m->uv_flipped = n ? (double)(pos_n >= neg_n ? neg_n : pos_n) / (double)n : GMI_NAN;
    m->uv_degenerate = n ? (double)degen / (double)n : GMI_NAN;
    double s = 0;
    for (size_t i = 0; i < nr; i++)
        s += ratio[i];
    m->conformal_mean = nr ? s / (double)nr : GMI_NAN;
    m->conformal_p95 = percentile(ratio, nr, 95);
    for (size_t i = 0; i < na; i++) /* share of uv area over share of 3D area */
        ratio[i] = sum3 > 0 && sumuv > 0 && a3[i] > 0 ? (au[i] / sumuv) / (a3[i] / sum3) : GMI_NAN;
    size_t m2 = 0;
    for (size_t i = 0; i < na; i++)
        if (isfinite(ratio[i]))
            ratio[m2++] = ratio[i];
    m->area_p5 = percentile(ratio, m2, 5);
    m->area_p95 = percentile(ratio, m2, 95);
    gmi_free(ratio), gmi_free(a3), gmi_free(au);
    return crack_metric(in, px, tri_ok, m, err);
}

gm_status gm_metrics_compute(const gm_metrics_input *in, gm_metrics *m, gm_error *err)
{
    memset(m, 0, sizeof *m);
    const gm_mesh *mesh = in->mesh;
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh);
    const double *pos = gm_mesh_positions(mesh);
    const double diag = in->diag > 0 ? in->diag : 1.0;
    double *px = gmi_malloc_array(nv ? 2 * nv : 1, sizeof *px);
    uint8_t *is_c = gmi_calloc(nv ? nv : 1, 1), *tri_ok = gmi_malloc_array(nt ? nt : 1, 1);
    double *fit = gmi_malloc_array(nv ? nv : 1, sizeof *fit);
    int64_t *cells = gmi_malloc_array(nv ? nv : 1, sizeof *cells);
    gm_status st = GM_OK;
    if (!px || !is_c || !tri_ok || !fit || !cells) {
        st = gmi_error_nomem(err, "metrics");
        goto done;
    }
    memcpy(px, in->pixel, 2 * nv * sizeof *px);
    m->constraint_residual = 0;
    for (size_t c = 0; c < in->k; c++) {
        size_t v = (size_t)in->constraints[c].vertex;
        is_c[v] = 1;
        px[2 * v] = in->constraints[c].x;
        px[2 * v + 1] = in->constraints[c].y;
        double p[3];
        gm_surface_sample(in->surface, in->width, in->height, in->constraints[c].x,
                          in->constraints[c].y, p);
        m->constraint_residual = fmax(m->constraint_residual, dist3(p, pos + 3 * v) / diag);
    }
    size_t nfit = 0, ncell = 0;
    for (size_t v = 0; v < nv; v++) {
        m->vertices_in_faces += gm_mesh_vertex_in_face(mesh, v);
        int finite = isfinite(px[2 * v]) && isfinite(px[2 * v + 1]);
        if (!finite || (in->matched ? !in->matched[v] : is_c[v]))
            continue;
        int64_t i = (int64_t)floor(px[2 * v]), j = (int64_t)floor(px[2 * v + 1]);
        cells[ncell++] = j * in->width + i;
        if (is_c[v])
            continue;
        double p[3];
        gm_surface_sample(in->surface, in->width, in->height, px[2 * v], px[2 * v + 1], p);
        fit[nfit++] = dist3(p, pos + 3 * v) / diag;
    }
    m->matched = (int64_t)nfit;
    m->constraint_vertices = (int64_t)in->k;
    m->coverage = m->vertices_in_faces
                      ? (double)(m->matched + (int64_t)in->k) / (double)m->vertices_in_faces
                      : GMI_NAN;
    double s = 0;
    for (size_t i = 0; i < nfit; i++)
        s += fit[i];
    m->fit_mean = nfit ? s / (double)nfit : GMI_NAN;
    m->fit_p95 = percentile(fit, nfit, 95);
    if (!in->matched)
        for (size_t c = 0; c < in->k && ncell < nv; c++)
            cells[ncell++] = (int64_t)floor(in->constraints[c].y) * in->width +
                             (int64_t)floor(in->constraints[c].x);
    qsort(cells, ncell, sizeof *cells, cmp_i64);
    for (size_t i = 1; i < ncell; i++)
        if (cells[i] == cells[i - 1] && (i == 1 || cells[i - 1] != cells[i - 2]))
            m->shared_pixels++;
    st = triangle_metrics(in, px, tri_ok, m, err);
done:
    gmi_free(px), gmi_free(is_c), gmi_free(tri_ok), gmi_free(fit), gmi_free(cells);
    return st;
}
