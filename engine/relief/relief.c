/* Relief from the image: high-passed luminance sampled at each vertex's uv, displaced along
 * the vertex normals after optional midpoint subdivision (see geomask/relief.h). */
#include <math.h>
#include <string.h>

#include <geomask/relief.h>

#include "core/internal.h"

/* Separable Gaussian, taps to 3 sigma, edges clamped (a border pixel is not detail). */
static void blur_1d(const float *in, float *out, size_t n, size_t stride, const float *k, int r)
{
    for (size_t i = 0; i < n; i++) {
        double s = 0;
        for (int t = -r; t <= r; t++) {
            long j = (long)i + t;
            j = j < 0 ? 0 : (j >= (long)n ? (long)n - 1 : j);
            s += (double)k[t + r] * (double)in[(size_t)j * stride];
        }
        out[i * stride] = (float)s;
    }
}

gm_status gm_relief_detail(const gm_image *image, double sigma, float **out, gm_error *err)
{
    size_t w = (size_t)gm_image_width(image), h = (size_t)gm_image_height(image);
    int ch = gm_image_channels(image);
    const uint8_t *px = gm_image_pixels(image);
    int r = (int)ceil(3 * sigma);
    float *lum = gmi_malloc_array(w * h, sizeof *lum);
    float *tmp = gmi_malloc_array(w * h, sizeof *tmp);
    float *k = gmi_malloc_array((size_t)(2 * r + 1), sizeof *k);
    if (!lum || !tmp || !k) {
        gmi_free(lum);
        gmi_free(tmp);
        gmi_free(k);
        return gmi_error_nomem(err, "relief detail image");
    }
    for (size_t i = 0; i < w * h; i++) {
        const uint8_t *p = px + i * (size_t)ch;
        double l = ch >= 3 ? 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2] : p[0];
        lum[i] = (float)(l / 255.0);
    }
    double ks = 0;
    for (int t = -r; t <= r; t++)
        ks += exp(-0.5 * t * t / (sigma * sigma));
    for (int t = -r; t <= r; t++)
        k[t + r] = (float)(exp(-0.5 * t * t / (sigma * sigma)) / ks);
    for (size_t y = 0; y < h; y++)
        blur_1d(lum + y * w, tmp + y * w, w, 1, k, r);
    float *blur = *out = gmi_malloc_array(w * h, sizeof *blur);
    if (!blur) {
        gmi_free(lum);
        gmi_free(tmp);
        gmi_free(k);
        return gmi_error_nomem(err, "relief detail image");
    }
    for (size_t x = 0; x < w; x++)
        blur_1d(tmp + x, blur + x, h, w, k, r);
    for (size_t i = 0; i < w * h; i++)
        blur[i] = lum[i] - blur[i];
    gmi_free(lum);
    gmi_free(tmp);
    gmi_free(k);
    return GM_OK;
}

/* Bilinear between pixel centres ((i + 0.5, j + 0.5)), clamped at the border. */
static double sample(const float *d, size_t w, size_t h, double u, double v)
{
    double x = u * (double)w - 0.5, y = (1.0 - v) * (double)h - 0.5;
    x = x < 0 ? 0 : (x > (double)(w - 1) ? (double)(w - 1) : x);
    y = y < 0 ? 0 : (y > (double)(h - 1) ? (double)(h - 1) : y);
    size_t i = (size_t)x, j = (size_t)y;
    size_t i1 = i + 1 < w ? i + 1 : i, j1 = j + 1 < h ? j + 1 : j;
    double fx = x - (double)i, fy = y - (double)j;
    double a = (double)d[j * w + i] * (1 - fx) + (double)d[j * w + i1] * fx;
    double b = (double)d[j1 * w + i] * (1 - fx) + (double)d[j1 * w + i1] * fx;
    return a * (1 - fy) + b * fy;
}

/* The working triangle mesh: positions, uv, has_uv, triangles and per-triangle texture. */
typedef struct tri_mesh {
    double *p, *uv;
    uint8_t *has_uv;
    size_t nv;
    uint32_t *t;
    uint8_t *tex;
    size_t nt;
} tri_mesh;

static void tri_free(tri_mesh *m)
{
    gmi_free(m->p);
    gmi_free(m->uv);
    gmi_free(m->has_uv);
    gmi_free(m->t);
    gmi_free(m->tex);
    memset(m, 0, sizeof *m);
}

static gm_status tri_alloc(tri_mesh *m, size_t nv, size_t nt, gm_error *err)
{
    m->nv = nv;
    m->nt = nt;
    m->p = gmi_malloc_array(3 * (nv ? nv : 1), sizeof *m->p);
    m->uv = gmi_malloc_array(2 * (nv ? nv : 1), sizeof *m->uv);
    m->has_uv = gmi_malloc(nv ? nv : 1);
    m->t = gmi_malloc_array(3 * (nt ? nt : 1), sizeof *m->t);
    m->tex = gmi_malloc(nt ? nt : 1);
    if (!m->p || !m->uv || !m->has_uv || !m->t || !m->tex) {
        tri_free(m);
        return gmi_error_nomem(err, "relief mesh");
    }
    return GM_OK;
}

/* One midpoint level: each edge gets its midpoint (uv too where both ends have uv), each
 * triangle four. Edges found through per-vertex lists keyed on the lower index. */
static gm_status midpoint(const tri_mesh *in, tri_mesh *out, gm_error *err)
{
    size_t ne_max = 3 * in->nt;
    uint32_t *head = gmi_malloc_array(in->nv ? in->nv : 1, sizeof *head);
    uint32_t *next = gmi_malloc_array(ne_max ? ne_max : 1, sizeof *next);
    uint32_t *hi = gmi_malloc_array(ne_max ? ne_max : 1, sizeof *hi);
    uint32_t *mid = gmi_malloc_array(ne_max ? ne_max : 1, sizeof *mid);
    gm_status st = GM_OK;
    if (!head || !next || !hi || !mid) {
        st = gmi_error_nomem(err, "relief subdivision");
        goto done;
    }
    if (in->nv + ne_max > UINT32_MAX) {
        st = gmi_error(err, GM_E_LIMIT, "relief subdivision: too many vertices");
        goto done;
    }
    memset(head, 0xff, in->nv * sizeof *head);
    size_t ne = 0;
    for (size_t f = 0; f < in->nt; f++)
        for (int k = 0; k < 3; k++) {
            uint32_t a = in->t[3 * f + (size_t)k], b = in->t[3 * f + (size_t)(k + 1) % 3];
            uint32_t lo = a < b ? a : b, up = a < b ? b : a, e = head[lo];
            while (e != UINT32_MAX && hi[e] != up)
                e = next[e];
            if (e == UINT32_MAX) {
                hi[ne] = up;
                next[ne] = head[lo];
                head[lo] = (uint32_t)ne;
                mid[ne] = (uint32_t)(in->nv + ne);
                ne++;
            }
        }
    st = tri_alloc(out, in->nv + ne, 4 * in->nt, err);
    if (st != GM_OK)
        goto done;
    memcpy(out->p, in->p, 3 * in->nv * sizeof *out->p);
    memcpy(out->uv, in->uv, 2 * in->nv * sizeof *out->uv);
    memcpy(out->has_uv, in->has_uv, in->nv);
    for (size_t lo = 0; lo < in->nv; lo++)
        for (uint32_t e = head[lo]; e != UINT32_MAX; e = next[e]) {
            size_t m = mid[e], up = hi[e];
            for (int d = 0; d < 3; d++)
                out->p[3 * m + (size_t)d] =
                    0.5 * (in->p[3 * lo + (size_t)d] + in->p[3 * up + (size_t)d]);
            out->has_uv[m] = (uint8_t)(in->has_uv[lo] && in->has_uv[up]);
            for (int d = 0; d < 2; d++)
                out->uv[2 * m + (size_t)d] =
                    out->has_uv[m] ? 0.5 * (in->uv[2 * lo + (size_t)d] + in->uv[2 * up + (size_t)d])
                                   : 0;
        }
    for (size_t f = 0; f < in->nt; f++) {
        uint32_t c[3], m[3];
        for (int k = 0; k < 3; k++) {
            uint32_t a = in->t[3 * f + (size_t)k], b = in->t[3 * f + (size_t)(k + 1) % 3];
            uint32_t lo = a < b ? a : b, up = a < b ? b : a, e = head[lo];
            while (hi[e] != up)
                e = next[e];
            c[k] = a;
            m[k] = mid[e]; /* midpoint of edge c[k] c[k+1] */
        }
        const uint32_t q[4][3] = {
            {c[0], m[0], m[2]}, {m[0], c[1], m[1]}, {m[2], m[1], c[2]}, {m[0], m[1], m[2]}};
        for (int s = 0; s < 4; s++) {
            memcpy(out->t + 3 * (4 * f + (size_t)s), q[s], sizeof q[s]);
            out->tex[4 * f + (size_t)s] = in->tex[f];
        }
    }
done:
    gmi_free(head);
    gmi_free(next);
    gmi_free(hi);
    gmi_free(mid);
    return st;
}

static gm_status from_mesh(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                           const uint8_t *face_textured, tri_mesh *m, gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh);
    gm_status st = tri_alloc(m, nv, nt, err);
    if (st != GM_OK)
        return st;
    memcpy(m->p, gm_mesh_positions(mesh), 3 * nv * sizeof *m->p);
    memcpy(m->t, gm_mesh_triangles(mesh), 3 * nt * sizeof *m->t);
    for (size_t v = 0; v < nv; v++) {
        m->has_uv[v] = (uint8_t)(!has_uv || has_uv[v]);
        m->uv[2 * v] = m->has_uv[v] ? uv[2 * v] : 0;
        m->uv[2 * v + 1] = m->has_uv[v] ? uv[2 * v + 1] : 0;
    }
    const uint32_t *tf = gm_mesh_triangle_faces(mesh);
    for (size_t f = 0; f < nt; f++) {
        const uint32_t *c = m->t + 3 * f;
        int corners = m->has_uv[c[0]] && m->has_uv[c[1]] && m->has_uv[c[2]];
        m->tex[f] = (uint8_t)(face_textured && tf ? face_textured[tf[f]] && corners : corners);
    }
    return GM_OK;
}

static double mean_edge(const tri_mesh *m)
{
    double s = 0;
    for (size_t f = 0; f < m->nt; f++)
        for (int k = 0; k < 3; k++) {
            const double *a = m->p + 3 * m->t[3 * f + (size_t)k];
            const double *b = m->p + 3 * m->t[3 * f + (size_t)(k + 1) % 3];
            s += sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                      (a[2] - b[2]) * (a[2] - b[2]));
        }
    return m->nt ? s / (double)(3 * m->nt) : 0;
}

void gm_relief_free(gm_relief *r)
{
    if (!r)
        return;
    gm_mesh_free(r->mesh);
    gmi_free(r->uv);
    gmi_free(r->has_uv);
    gmi_free(r->moved);
    gmi_free(r->displacement);
    gmi_free(r->normals);
    memset(r, 0, sizeof *r);
}

/* Displace, recompute normals and make the output mesh (triangles, or a cloud). */
static gm_status displace(tri_mesh *m, const float *detail, size_t w, size_t h, double scale,
                          int cloud, const double *cloud_normals, gm_relief *out, gm_error *err)
{
    size_t nv = m->nv;
    double *n = gmi_malloc_array(3 * (nv ? nv : 1), sizeof *n);
    out->uv = gmi_malloc_array(2 * (nv ? nv : 1), sizeof *out->uv);
    out->has_uv = gmi_malloc(nv ? nv : 1);
    out->moved = gmi_calloc(nv ? nv : 1, 1);
    out->displacement = gmi_calloc(nv ? nv : 1, sizeof *out->displacement);
    out->normals = gmi_malloc_array(3 * (nv ? nv : 1), sizeof *out->normals);
    uint32_t *off = gmi_malloc_array(m->nt + 1, sizeof *off);
    gm_status st = GM_OK;
    if (!n || !out->uv || !out->has_uv || !out->moved || !out->displacement || !out->normals ||
        !off) {
        st = gmi_error_nomem(err, "relief");
        goto done;
    }
    if (cloud)
        memcpy(n, cloud_normals, 3 * nv * sizeof *n);
    else
        gmi_vertex_normals(m->p, nv, m->t, m->nt, n);
    for (size_t f = 0; f < m->nt; f++)
        if (m->tex[f])
            for (int k = 0; k < 3; k++)
                out->moved[m->t[3 * f + (size_t)k]] = 1;
    for (size_t v = 0; v < nv; v++) {
        if (!out->moved[v])
            continue;
        double d = scale * sample(detail, w, h, m->uv[2 * v], m->uv[2 * v + 1]);
        out->displacement[v] = d;
        for (int k = 0; k < 3; k++)
            m->p[3 * v + (size_t)k] += d * n[3 * v + (size_t)k];
    }
    memcpy(out->uv, m->uv, 2 * nv * sizeof *out->uv);
    memcpy(out->has_uv, m->has_uv, nv);
    if (cloud) {
        memcpy(out->normals, n, 3 * nv * sizeof *n);
        st = gm_mesh_create_cloud(m->p, n, nv, &out->mesh, err);
    } else {
        gmi_vertex_normals(m->p, nv, m->t, m->nt, out->normals);
        for (size_t f = 0; f <= m->nt; f++)
            off[f] = (uint32_t)(3 * f);
        st = gm_mesh_create(m->p, nv, off, m->t, m->nt, &out->mesh, err);
    }
done:
    gmi_free(n);
    gmi_free(off);
    return st;
}

gm_status gm_relief_build(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                          const uint8_t *face_textured, const gm_image *image,
                          const gm_relief_params *p, gm_relief *out, gm_error *err)
{
    memset(out, 0, sizeof *out);
    if (!(p->scale > 0 && p->scale <= GM_RELIEF_MAX_SCALE))
        return gmi_error(err, GM_E_INVALID_ARG, "relief_scale must be in (0, %g], got %g",
                         GM_RELIEF_MAX_SCALE, p->scale);
    if (!(fabs(p->amplitude) <= GM_RELIEF_MAX_AMPLITUDE))
        return gmi_error(err, GM_E_INVALID_ARG, "relief_amplitude must be in [-%g, %g], got %g",
                         GM_RELIEF_MAX_AMPLITUDE, GM_RELIEF_MAX_AMPLITUDE, p->amplitude);
    if (p->subdivide < 0 || p->subdivide > GM_RELIEF_MAX_SUBDIVIDE)
        return gmi_error(err, GM_E_INVALID_ARG, "relief_subdivide must be 0..%d, got %d",
                         GM_RELIEF_MAX_SUBDIVIDE, p->subdivide);
    int cloud = gm_mesh_is_cloud(mesh);
    tri_mesh m = {0};
    float *detail = NULL;
    gm_status st = from_mesh(mesh, uv, has_uv, face_textured, &m, err);
    if (st != GM_OK)
        return st;
    out->mean_edge = mean_edge(&m);
    for (int l = 0; l < (cloud ? 0 : p->subdivide) && st == GM_OK; l++) {
        tri_mesh s = {0};
        st = midpoint(&m, &s, err);
        tri_free(&m);
        m = s;
    }
    if (st == GM_OK)
        st = gm_relief_detail(image, p->scale, &detail, err);
    if (st == GM_OK)
        st = displace(&m, detail, (size_t)gm_image_width(image), (size_t)gm_image_height(image),
                      p->amplitude * out->mean_edge, cloud, gm_mesh_normals(mesh), out, err);
    gmi_free(detail);
    tri_free(&m);
    if (st != GM_OK)
        gm_relief_free(out);
    return st;
}
