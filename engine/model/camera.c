/*
 * Cameras fitted to the user's constraint pairs (SPEC section 2.7, model "camera").
 *
 * Affine (8 DOF): pixel = M X + t by linear least squares on centred coordinates; the
 * leave-one-out residual is exact through the hat matrix (r_i / (1 − h_ii)). A coplanar
 * set of vertices leaves the depth direction undetermined and is refused.
 * Perspective (11 DOF): the direct linear transform on Hartley-normalised coordinates (the
 * eigenvector of the smallest eigenvalue of AᵀA), refined by Levenberg-Marquardt on the
 * reprojection error; its leave-one-out residual is the first-order one, (I − H_ii)⁻¹ r_i
 * with H the 2 × 2 diagonal blocks of J (JᵀJ)⁺ Jᵀ.
 */
#include <math.h>
#include <string.h>

#include <geomask/model.h>

#include "core/dense.h"
#include "core/internal.h"

const char *gm_model_name(gm_model m)
{
    switch (m) {
    case GM_MODEL_GEODESIC:
        return "geodesic";
    case GM_MODEL_ISOMETRIC:
        return "isometric";
    case GM_MODEL_CAMERA:
        return "camera";
    default:
        return "auto";
    }
}

int gm_model_parse(const char *name, gm_model *out)
{
    static const gm_model all[] = {GM_MODEL_AUTO, GM_MODEL_GEODESIC, GM_MODEL_ISOMETRIC,
                                   GM_MODEL_CAMERA};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
        if (!strcmp(name, gm_model_name(all[i]))) {
            *out = all[i];
            return 0;
        }
    return -1;
}

void gm_camera_project(const gm_camera *c, const double xyz[3], double px[2], double *depth)
{
    double h[3];
    for (int r = 0; r < 3; r++)
        h[r] = c->p[r][0] * xyz[0] + c->p[r][1] * xyz[1] + c->p[r][2] * xyz[2] + c->p[r][3];
    if (c->perspective) {
        px[0] = h[0] / h[2];
        px[1] = h[1] / h[2];
        if (depth)
            *depth = h[2];
    } else {
        px[0] = h[0];
        px[1] = h[1];
        if (depth)
            *depth = -(c->view[0] * xyz[0] + c->view[1] * xyz[1] + c->view[2] * xyz[2]);
    }
}

void gm_camera_ray(const gm_camera *c, const double xyz[3], double d[3])
{
    for (int a = 0; a < 3; a++)
        d[a] = c->perspective ? c->centre[a] - xyz[a] : c->view[a];
}

double gm_camera_facing(const gm_camera *c, const double xyz[3], const double n[3])
{
    double d[3];
    gm_camera_ray(c, xyz, d);
    double ln = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double ld = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(ln > 0 && ld > 0))
        return 1.0;
    return fabs(n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / (ln * ld);
}

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double norm3(const double a[3])
{
    return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/* Residual statistics once every pair's residual and leave-one-out residual is known. */
static void summarise(gm_camera_fit *out, const double *r, const double *loo, size_t k)
{
    double s = 0, sl = 0;
    out->max = 0;
    out->worst = 0;
    double worst = -1;
    for (size_t i = 0; i < k; i++) {
        double e = hypot(r[2 * i], r[2 * i + 1]), el = hypot(loo[2 * i], loo[2 * i + 1]);
        s += e * e;
        sl += el * el;
        out->max = fmax(out->max, e);
        if (!(el <= worst)) { /* NaN (an unpredictable pair) is the worst */
            worst = isfinite(el) ? el : GMI_INF;
            out->worst = i;
        }
    }
    out->rms = sqrt(s / (double)k);
    out->loo_rms = sqrt(sl / (double)k);
}

static void centroid(const double *x, size_t k, int dim, double *c)
{
    for (int d = 0; d < dim; d++) {
        c[d] = 0;
        for (size_t i = 0; i < k; i++)
            c[d] += x[(size_t)dim * i + (size_t)d];
        c[d] /= (double)k;
    }
}

static gm_status fit_affine(const double *xyz, const double *px, size_t k, gm_camera_fit *out,
                            double *r, double *loo)
{
    double c3[3], c2[2];
    centroid(xyz, k, 3, c3);
    centroid(px, k, 2, c2);
    double s[9] = {0}, b[6] = {0}; /* scatter XᵀX and Xᵀx, centred */
    for (size_t i = 0; i < k; i++) {
        double d[3] = {xyz[3 * i] - c3[0], xyz[3 * i + 1] - c3[1], xyz[3 * i + 2] - c3[2]};
        for (int a = 0; a < 3; a++) {
            for (int bb = 0; bb < 3; bb++)
                s[a * 3 + bb] += d[a] * d[bb];
            b[a] += d[a] * (px[2 * i] - c2[0]);
            b[3 + a] += d[a] * (px[2 * i + 1] - c2[1]);
        }
    }
    double ev[3], evec[9], tmp[9];
    memcpy(tmp, s, sizeof tmp);
    gmi_dense_sym_eigen(tmp, 3, ev, evec);
    if (!(ev[0] > 1e-10 * ev[2])) /* coplanar (or collinear) vertices: depth undetermined */
        return GM_OK;
    double inv[9]; /* S⁻¹ from the eigen-decomposition */
    for (int a = 0; a < 3; a++)
        for (int bb = 0; bb < 3; bb++) {
            double v = 0;
            for (int e = 0; e < 3; e++)
                v += evec[a * 3 + e] * evec[bb * 3 + e] / ev[e];
            inv[a * 3 + bb] = v;
        }
    gm_camera *cam = &out->camera;
    memset(cam, 0, sizeof *cam);
    for (int row = 0; row < 2; row++) {
        double t = row == 0 ? c2[0] : c2[1];
        for (int a = 0; a < 3; a++) {
            double m = 0;
            for (int bb = 0; bb < 3; bb++)
                m += inv[a * 3 + bb] * b[3 * row + bb];
            cam->p[row][a] = m;
            t -= m * c3[a];
        }
        cam->p[row][3] = t;
    }
    cam->p[2][3] = 1;
    double m1[3] = {cam->p[0][0], cam->p[0][1], cam->p[0][2]};
    double m2[3] = {cam->p[1][0], cam->p[1][1], cam->p[1][2]};
    cross(m1, m2, cam->view);
    double n = norm3(cam->view);
    if (!(n > 0))
        return GM_OK;
    for (int a = 0; a < 3; a++)
        cam->view[a] /= n;
    for (size_t i = 0; i < k; i++) {
        double q[2];
        gm_camera_project(cam, xyz + 3 * i, q, NULL);
        r[2 * i] = q[0] - px[2 * i];
        r[2 * i + 1] = q[1] - px[2 * i + 1];
        double d[3] = {xyz[3 * i] - c3[0], xyz[3 * i + 1] - c3[1], xyz[3 * i + 2] - c3[2]};
        double h = 1.0 / (double)k;
        for (int a = 0; a < 3; a++)
            for (int bb = 0; bb < 3; bb++)
                h += d[a] * inv[a * 3 + bb] * d[bb];
        double f = h < 1 - 1e-12 ? 1.0 / (1.0 - h) : GMI_NAN;
        loo[2 * i] = r[2 * i] * f;
        loo[2 * i + 1] = r[2 * i + 1] * f;
    }
    out->ok = 1;
    return GM_OK;
}

/* ---------------------------------------------------------------- perspective */

typedef struct norm_data {
    double t2[2], s2, t3[3], s3; /* x_n = s (x − t) */
} norm_data;

static void normalise(const double *xyz, const double *px, size_t k, norm_data *nd)
{
    centroid(px, k, 2, nd->t2);
    centroid(xyz, k, 3, nd->t3);
    double d2 = 0, d3 = 0;
    for (size_t i = 0; i < k; i++) {
        d2 += hypot(px[2 * i] - nd->t2[0], px[2 * i + 1] - nd->t2[1]);
        double e[3] = {xyz[3 * i] - nd->t3[0], xyz[3 * i + 1] - nd->t3[1],
                       xyz[3 * i + 2] - nd->t3[2]};
        d3 += norm3(e);
    }
    nd->s2 = d2 > 0 ? sqrt(2.0) * (double)k / d2 : 1;
    nd->s3 = d3 > 0 ? sqrt(3.0) * (double)k / d3 : 1;
}

/* Residuals (2k) of the normalised camera q (12, row-major 3 × 4) and, when J != NULL,
 * their Jacobian (2k × 12). Returns 0, or -1 when a point is at the camera's plane. */
static int reproject(const double *q, const double *xn, const double *pn, size_t k, double *r,
                     double *jac)
{
    for (size_t i = 0; i < k; i++) {
        const double x[4] = {xn[3 * i], xn[3 * i + 1], xn[3 * i + 2], 1};
        double a = 0, b = 0, c = 0;
        for (int j = 0; j < 4; j++) {
            a += q[j] * x[j];
            b += q[4 + j] * x[j];
            c += q[8 + j] * x[j];
        }
        if (!(fabs(c) > 1e-12))
            return -1;
        r[2 * i] = a / c - pn[2 * i];
        r[2 * i + 1] = b / c - pn[2 * i + 1];
        if (!jac)
            continue;
        double *j0 = jac + 2 * i * 12, *j1 = j0 + 12;
        memset(j0, 0, 24 * sizeof *j0);
        for (int j = 0; j < 4; j++) {
            j0[j] = x[j] / c;
            j0[8 + j] = -a * x[j] / (c * c);
            j1[4 + j] = x[j] / c;
            j1[8 + j] = -b * x[j] / (c * c);
        }
    }
    return 0;
}

static double sumsq(const double *r, size_t n)
{
    double s = 0;
    for (size_t i = 0; i < n; i++)
        s += r[i] * r[i];
    return s;
}

static void unit12(double *q)
{
    double n = sqrt(sumsq(q, 12));
    for (int i = 0; i < 12; i++)
        q[i] /= n;
}

/* Levenberg-Marquardt on the 12 entries, renormalised to unit length after each step (the
 * scale is a gauge freedom, damped away). */
static void refine_lm(double *q, const double *xn, const double *pn, size_t k, double *r,
                      double *jac)
{
    double lambda = 1e-3, cur;
    if (reproject(q, xn, pn, k, r, jac) != 0)
        return;
    cur = sumsq(r, 2 * k);
    for (int it = 0; it < 50; it++) {
        double a[144] = {0}, g[12] = {0};
        for (size_t row = 0; row < 2 * k; row++)
            for (int i = 0; i < 12; i++) {
                g[i] -= jac[row * 12 + i] * r[row];
                for (int j = 0; j < 12; j++)
                    a[i * 12 + j] += jac[row * 12 + i] * jac[row * 12 + j];
            }
        int improved = 0;
        for (int tries = 0; tries < 8 && !improved; tries++) {
            double m[144], step[12], trial[12];
            memcpy(m, a, sizeof m);
            memcpy(step, g, sizeof step);
            for (int i = 0; i < 12; i++)
                m[i * 12 + i] += lambda * (a[i * 12 + i] + 1e-12);
            if (gmi_dense_solve(m, step, 12, 1e-15) != 0) {
                lambda *= 10;
                continue;
            }
            for (int i = 0; i < 12; i++)
                trial[i] = q[i] + step[i];
            unit12(trial);
            double rt[2 * 64];
            double *rr = 2 * k <= 128 ? rt : r; /* large k: evaluate in place, redo below */
            if (reproject(trial, xn, pn, k, rr, NULL) == 0 && sumsq(rr, 2 * k) < cur) {
                memcpy(q, trial, sizeof trial);
                improved = 1;
                lambda = fmax(lambda / 10, 1e-9);
            } else {
                lambda *= 10;
            }
        }
        if (reproject(q, xn, pn, k, r, jac) != 0)
            return;
        double next = sumsq(r, 2 * k);
        if (!improved || !(cur - next > 1e-14 * cur))
            break;
        cur = next;
    }
}

static gm_status fit_perspective(const double *xyz, const double *px, size_t k, gm_camera_fit *out,
                                 double *r, double *loo, gm_error *err)
{
    norm_data nd;
    normalise(xyz, px, k, &nd);
    double *xn = gmi_malloc_array(k, 3 * sizeof *xn), *pn = gmi_malloc_array(k, 2 * sizeof *pn);
    double *jac = gmi_malloc_array(2 * k, 12 * sizeof *jac);
    if (!xn || !pn || !jac) {
        gmi_free(xn), gmi_free(pn), gmi_free(jac);
        return gmi_error_nomem(err, "camera fit");
    }
    for (size_t i = 0; i < k; i++) {
        for (int d = 0; d < 3; d++)
            xn[3 * i + (size_t)d] = nd.s3 * (xyz[3 * i + (size_t)d] - nd.t3[d]);
        for (int d = 0; d < 2; d++)
            pn[2 * i + (size_t)d] = nd.s2 * (px[2 * i + (size_t)d] - nd.t2[d]);
    }
    double ata[144] = {0};
    for (size_t i = 0; i < k; i++) {
        double x[4] = {xn[3 * i], xn[3 * i + 1], xn[3 * i + 2], 1};
        double rows[2][12] = {{0}};
        for (int j = 0; j < 4; j++) {
            rows[0][j] = x[j];
            rows[0][8 + j] = -pn[2 * i] * x[j];
            rows[1][4 + j] = x[j];
            rows[1][8 + j] = -pn[2 * i + 1] * x[j];
        }
        for (int q = 0; q < 2; q++)
            for (int a = 0; a < 12; a++)
                for (int b = 0; b < 12; b++)
                    ata[a * 12 + b] += rows[q][a] * rows[q][b];
    }
    double ev[12], evec[144], q[12];
    gmi_dense_sym_eigen(ata, 12, ev, evec);
    for (int i = 0; i < 12; i++)
        q[i] = evec[i * 12];
    /* a unique null vector: the next eigenvalue must stand clear of the smallest */
    int ok = ev[1] > 1e-10 * ev[11];
    if (ok) {
        refine_lm(q, xn, pn, k, r, jac);
        ok = reproject(q, xn, pn, k, r, jac) == 0;
    }
    if (ok) {
        /* first-order leave-one-out: H_ii = J_i (JᵀJ + q qᵀ)⁻¹ J_iᵀ (q spans the gauge) */
        double a[144] = {0};
        for (size_t row = 0; row < 2 * k; row++)
            for (int i = 0; i < 12; i++)
                for (int j = 0; j < 12; j++)
                    a[i * 12 + j] += jac[row * 12 + i] * jac[row * 12 + j];
        for (int i = 0; i < 12; i++)
            for (int j = 0; j < 12; j++)
                a[i * 12 + j] += q[i] * q[j];
        double inv[144];
        for (int c = 0; c < 12 && ok; c++) {
            double m[144], e[12] = {0};
            memcpy(m, a, sizeof m);
            e[c] = 1;
            ok = gmi_dense_solve(m, e, 12, 1e-15) == 0;
            for (int i = 0; i < 12; i++)
                inv[i * 12 + c] = e[i];
        }
        for (size_t i = 0; i < k && ok; i++) {
            const double *j0 = jac + 2 * i * 12, *j1 = j0 + 12;
            double h[4] = {0};
            for (int s = 0; s < 12; s++)
                for (int t = 0; t < 12; t++) {
                    double v = inv[s * 12 + t];
                    h[0] += j0[s] * v * j0[t];
                    h[1] += j0[s] * v * j1[t];
                    h[2] += j1[s] * v * j0[t];
                    h[3] += j1[s] * v * j1[t];
                }
            double m[4] = {1 - h[0], -h[1], -h[2], 1 - h[3]}, e[2] = {r[2 * i], r[2 * i + 1]};
            double det = m[0] * m[3] - m[1] * m[2];
            if (fabs(det) > 1e-9) {
                loo[2 * i] = (m[3] * e[0] - m[1] * e[1]) / det / nd.s2;
                loo[2 * i + 1] = (-m[2] * e[0] + m[0] * e[1]) / det / nd.s2;
            } else {
                loo[2 * i] = loo[2 * i + 1] = GMI_NAN;
            }
            r[2 * i] /= nd.s2;
            r[2 * i + 1] /= nd.s2;
        }
    }
    if (ok) {
        /* back to pixels and world units: P = T2⁻¹ Q T3 */
        gm_camera *cam = &out->camera;
        memset(cam, 0, sizeof *cam);
        cam->perspective = 1;
        double qt[3][4];
        for (int row = 0; row < 3; row++) {
            for (int j = 0; j < 3; j++)
                qt[row][j] = q[row * 4 + j] * nd.s3;
            qt[row][3] = q[row * 4 + 3];
            for (int j = 0; j < 3; j++)
                qt[row][3] -= q[row * 4 + j] * nd.s3 * nd.t3[j];
        }
        for (int j = 0; j < 4; j++) {
            cam->p[0][j] = qt[0][j] / nd.s2 + nd.t2[0] * qt[2][j];
            cam->p[1][j] = qt[1][j] / nd.s2 + nd.t2[1] * qt[2][j];
            cam->p[2][j] = qt[2][j];
        }
        /* scale so that p[2]·X̃ is the depth along the optical axis, positive in front */
        double n = norm3(cam->p[2]);
        double front = 0;
        for (size_t i = 0; i < k; i++)
            front += cam->p[2][0] * xyz[3 * i] + cam->p[2][1] * xyz[3 * i + 1] +
                                 cam->p[2][2] * xyz[3 * i + 2] + cam->p[2][3] >
                             0
                         ? 1
                         : -1;
        double f = (front >= 0 ? 1 : -1) / n;
        for (int row = 0; row < 3; row++)
            for (int j = 0; j < 4; j++)
                cam->p[row][j] *= f;
        double m[9] = {cam->p[0][0], cam->p[0][1], cam->p[0][2], cam->p[1][0], cam->p[1][1],
                       cam->p[1][2], cam->p[2][0], cam->p[2][1], cam->p[2][2]};
        double c[3] = {-cam->p[0][3], -cam->p[1][3], -cam->p[2][3]};
        ok = gmi_dense_solve(m, c, 3, 1e-14) == 0;
        memcpy(cam->centre, c, sizeof c);
        memcpy(cam->view, cam->p[2], 3 * sizeof(double)); /* optical axis, informative */
    }
    out->ok = ok;
    gmi_free(xn), gmi_free(pn), gmi_free(jac);
    return GM_OK;
}

gm_status gm_camera_fit_pairs(const double *xyz, const double *px, size_t k, int perspective,
                              gm_camera_fit *out, gm_error *err)
{
    memset(out, 0, sizeof *out);
    out->rms = out->loo_rms = out->max = GMI_NAN;
    if (k < (perspective ? GM_CAMERA_PERSPECTIVE_MIN_K : GM_CAMERA_AFFINE_MIN_K))
        return GM_OK;
    double *r = gmi_malloc_array(k, 2 * sizeof *r), *loo = gmi_malloc_array(k, 2 * sizeof *loo);
    if (!r || !loo) {
        gmi_free(r), gmi_free(loo);
        return gmi_error_nomem(err, "camera fit");
    }
    gm_status st = perspective ? fit_perspective(xyz, px, k, out, r, loo, err)
                               : fit_affine(xyz, px, k, out, r, loo);
    if (st == GM_OK && out->ok)
        summarise(out, r, loo, k);
    gmi_free(r), gmi_free(loo);
    return st;
}
