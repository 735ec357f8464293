/*
 * What a fitted camera sees of the mesh. A vertex is occluded when a triangle not its own
 * covers its exact projection nearer the camera: every triangle is binned by its screen
 * bounding box into a grid of cells (about four triangles per cell), and a vertex is
 * tested exactly (point in triangle, depth at the point: linear for an affine camera, as
 * 1/depth for a perspective one) against the triangles of its cell. A depth buffer is not
 * enough: a triangle seen edge-on at a silhouette covers no pixel centre yet hides what is
 * behind it (measured against an exact ray test on photos of Igea, Spot and Nefertiti: a
 * z-buffer with a neighbourhood and a tolerance let 3–404 hidden vertices through, just
 * behind silhouettes).
 */
#include <math.h>
#include <string.h>

#include <geomask/model.h>

#include "core/internal.h"

typedef struct view {
    const gm_mesh *mesh;
    const gm_camera *cam;
    int64_t w, h;
    double *px;                  /* 2 per vertex */
    double *depth;               /* per vertex; NaN behind a perspective camera */
    double *normal;              /* 3 per vertex, area weighted, the mesh's winding */
    double cell;                 /* bin size, px */
    int64_t bw, bh;              /* bins */
    uint32_t *bin_off, *bin_tri; /* CSR: the triangles whose box meets each bin */
    double tol;
} view;

/* The bins a triangle's screen box meets (clipped to the image); 0 when it is behind a
 * perspective camera or not finite. */
static int tri_bins(const view *vw, const uint32_t *c, int64_t *b)
{
    for (int k = 0; k < 3; k++)
        if (!isfinite(vw->depth[c[k]]) || (vw->cam->perspective && !(vw->depth[c[k]] > 0)))
            return 0;
    double xmin = GMI_INF, xmax = -GMI_INF, ymin = GMI_INF, ymax = -GMI_INF;
    for (int k = 0; k < 3; k++) {
        const double *p = vw->px + 2 * c[k];
        xmin = fmin(xmin, p[0]), xmax = fmax(xmax, p[0]);
        ymin = fmin(ymin, p[1]), ymax = fmax(ymax, p[1]);
    }
    if (xmax < 0 || ymax < 0 || xmin > (double)vw->w || ymin > (double)vw->h)
        return 0;
    b[0] = (int64_t)fmax(0.0, floor(xmin / vw->cell));
    b[1] = (int64_t)fmin((double)(vw->bw - 1), floor(xmax / vw->cell));
    b[2] = (int64_t)fmax(0.0, floor(ymin / vw->cell));
    b[3] = (int64_t)fmin((double)(vw->bh - 1), floor(ymax / vw->cell));
    return 1;
}

static gm_status bin_triangles(view *vw, gm_error *err)
{
    size_t nt = gm_mesh_triangle_count(vw->mesh);
    const uint32_t *t = gm_mesh_triangles(vw->mesh);
    vw->cell = fmax(1.0, sqrt(4.0 * (double)(vw->w * vw->h) / (double)(nt ? nt : 1)));
    vw->bw = (int64_t)ceil((double)vw->w / vw->cell);
    vw->bh = (int64_t)ceil((double)vw->h / vw->cell);
    size_t nb = (size_t)(vw->bw * vw->bh);
    vw->bin_off = gmi_calloc(nb + 1, sizeof *vw->bin_off);
    if (!vw->bin_off)
        return gmi_error_nomem(err, "visibility");
    size_t total = 0;
    int64_t b[4];
    for (size_t i = 0; i < nt; i++)
        if (tri_bins(vw, t + 3 * i, b))
            for (int64_t y = b[2]; y <= b[3]; y++)
                for (int64_t x = b[0]; x <= b[1]; x++, total++)
                    vw->bin_off[y * vw->bw + x + 1]++;
    if (total > UINT32_MAX)
        return gmi_error(err, GM_E_LIMIT, "visibility: too many triangle bins");
    for (size_t i = 0; i < nb; i++)
        vw->bin_off[i + 1] += vw->bin_off[i];
    vw->bin_tri = gmi_malloc_array(total ? total : 1, sizeof *vw->bin_tri);
    uint32_t *fill = gmi_malloc_array(nb, sizeof *fill);
    if (!vw->bin_tri || !fill) {
        gmi_free(fill);
        return gmi_error_nomem(err, "visibility");
    }
    memcpy(fill, vw->bin_off, nb * sizeof *fill);
    for (size_t i = 0; i < nt; i++)
        if (tri_bins(vw, t + 3 * i, b))
            for (int64_t y = b[2]; y <= b[3]; y++)
                for (int64_t x = b[0]; x <= b[1]; x++)
                    vw->bin_tri[fill[y * vw->bw + x]++] = (uint32_t)i;
    gmi_free(fill);
    return GM_OK;
}

static gm_status prepare(view *vw, gm_error *err)
{
    const gm_mesh *m = vw->mesh;
    size_t nv = gm_mesh_vertex_count(m), nt = gm_mesh_triangle_count(m);
    const double *pos = gm_mesh_positions(m);
    const uint32_t *t = gm_mesh_triangles(m);
    vw->px = gmi_malloc_array(nv ? nv : 1, 2 * sizeof *vw->px);
    vw->depth = gmi_malloc_array(nv ? nv : 1, sizeof *vw->depth);
    vw->normal = gmi_malloc_array(nv ? 3 * nv : 1, sizeof *vw->normal);
    if (!vw->px || !vw->depth || !vw->normal)
        return gmi_error_nomem(err, "visibility");
    for (size_t v = 0; v < nv; v++)
        gm_camera_project(vw->cam, pos + 3 * v, vw->px + 2 * v, vw->depth + v);
    gmi_vertex_normal_sums(pos, nv, t, nt, vw->normal); /* only their sign is read */
    double edges = 0;
    for (size_t i = 0; i < nt; i++) {
        const double *a = pos + 3 * t[3 * i], *b = pos + 3 * t[3 * i + 1];
        edges += sqrt((b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]) +
                      (b[2] - a[2]) * (b[2] - a[2]));
    }
    /* numerical slack only: coincident vertices and rounding (the mean edge is 500–1,000
     * times longer on the shared meshes) */
    vw->tol = nt ? 1e-3 * edges / (double)nt : 0;
    return bin_triangles(vw, err);
}

static void view_free(view *vw)
{
    gmi_free(vw->px);
    gmi_free(vw->depth);
    gmi_free(vw->normal);
    gmi_free(vw->bin_off);
    gmi_free(vw->bin_tri);
}

/* Depth of triangle c at screen point (x, y) when the point is inside it (else NaN). */
static double depth_at(const view *vw, const uint32_t *c, double x, double y)
{
    const double *p0 = vw->px + 2 * c[0], *p1 = vw->px + 2 * c[1], *p2 = vw->px + 2 * c[2];
    double area = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]);
    if (!(fabs(area) > 1e-12))
        return GMI_NAN;
    double w0 = ((p2[0] - p1[0]) * (y - p1[1]) - (p2[1] - p1[1]) * (x - p1[0])) / area;
    double w1 = ((p0[0] - p2[0]) * (y - p2[1]) - (p0[1] - p2[1]) * (x - p2[0])) / area;
    double w2 = 1 - w0 - w1;
    if (w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9)
        return GMI_NAN;
    double z0 = vw->depth[c[0]], z1 = vw->depth[c[1]], z2 = vw->depth[c[2]];
    if (vw->cam->perspective)
        return 1 / (w0 / z0 + w1 / z1 + w2 / z2);
    return w0 * z0 + w1 * z1 + w2 * z2;
}

static int incident(const uint32_t *c, size_t v)
{
    return c[0] == v || c[1] == v || c[2] == v;
}

/* Not behind another part of the mesh (and inside the image, in front of the camera). With
 * behind = 1, for the affine camera looking the other way (its view negated: the same
 * projection and bins, depth negated), so a triangle covers it when farther along. */
static int unoccluded_from(const view *vw, size_t v, int behind)
{
    double x = vw->px[2 * v], y = vw->px[2 * v + 1], z = vw->depth[v];
    if (!(x >= 0 && y >= 0 && x <= (double)vw->w && y <= (double)vw->h) || !isfinite(z))
        return 0;
    if (vw->cam->perspective && !(z > 0))
        return 0;
    const uint32_t *t = gm_mesh_triangles(vw->mesh);
    int64_t bx = (int64_t)fmin((double)(vw->bw - 1), floor(x / vw->cell));
    int64_t by = (int64_t)fmin((double)(vw->bh - 1), floor(y / vw->cell));
    size_t bin = (size_t)(by * vw->bw + bx);
    for (uint32_t q = vw->bin_off[bin]; q < vw->bin_off[bin + 1]; q++) {
        const uint32_t *c = t + 3 * (size_t)vw->bin_tri[q];
        if (incident(c, v))
            continue;
        double d = depth_at(vw, c, x, y);
        if (isfinite(d) && (behind ? d > z + vw->tol : d < z - vw->tol))
            return 0;
    }
    return 1;
}

static int unoccluded(const view *vw, size_t v)
{
    return unoccluded_from(vw, v, 0);
}

/* Facing the camera, with the winding convention the orientation chose. */
static int facing(const view *vw, const double *n, const double *x)
{
    double r[3];
    gm_camera_ray(vw->cam, x, r);
    double d = n[0] * r[0] + n[1] * r[1] + n[2] * r[2];
    return vw->cam->normals_inward ? d < 0 : d > 0;
}

gm_status gm_camera_visibility(const gm_mesh *mesh, const gm_camera *cam, int64_t width,
                               int64_t height, uint8_t *vertex_visible, uint8_t *triangle_visible,
                               gm_error *err)
{
    if (width < 1 || height < 1)
        return gmi_error(err, GM_E_INVALID_ARG, "visibility: empty image");
    view vw = {mesh, cam, width, height, NULL, NULL, NULL, 0, 0, 0, NULL, NULL, 0};
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh);
    gm_status st = prepare(&vw, err);
    if (st != GM_OK) {
        view_free(&vw);
        return st;
    }
    const double *pos = gm_mesh_positions(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    for (size_t v = 0; v < nv; v++)
        vertex_visible[v] = gm_mesh_vertex_in_face(mesh, v) && unoccluded(&vw, v) &&
                            facing(&vw, vw.normal + 3 * v, pos + 3 * v);
    for (size_t i = 0; triangle_visible && i < nt; i++) {
        const uint32_t *c = t + 3 * i;
        int vis = vertex_visible[c[0]] && vertex_visible[c[1]] && vertex_visible[c[2]];
        if (vis) {
            const double *a = pos + 3 * c[0], *b = pos + 3 * c[1], *d = pos + 3 * c[2];
            double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            double e2[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                           e1[0] * e2[1] - e1[1] * e2[0]};
            double g[3] = {(a[0] + b[0] + d[0]) / 3, (a[1] + b[1] + d[1]) / 3,
                           (a[2] + b[2] + d[2]) / 3};
            vis = facing(&vw, n, g);
        }
        triangle_visible[i] = (uint8_t)vis;
    }
    view_free(&vw);
    return GM_OK;
}

/* Per constraint vertex, bits: 1 unoccluded, 2 facing (the mesh's winding); 4 and 8 the
 * same for the camera looking the other way (affine only). One preparation serves both
 * sides: they share the projection and the bins. */
enum { SEEN = 1, FACES = 2, SEEN_BEHIND = 4, FACES_BEHIND = 8 };

static gm_status pins_seen(const gm_mesh *mesh, const gm_camera *cam, int64_t w, int64_t h,
                           const int64_t *vertices, size_t k, uint8_t *state, gm_error *err)
{
    view vw = {mesh, cam, w, h, NULL, NULL, NULL, 0, 0, 0, NULL, NULL, 0};
    gm_status st = prepare(&vw, err);
    const double *pos = gm_mesh_positions(mesh);
    for (size_t c = 0; st == GM_OK && c < k; c++) {
        size_t v = (size_t)vertices[c];
        const double *n = vw.normal + 3 * v, *x = pos + 3 * v;
        int f = facing(&vw, n, x);
        state[c] = (uint8_t)((unoccluded(&vw, v) ? SEEN : 0) | (f ? FACES : 0));
        if (!cam->perspective) {
            double d = n[0] * cam->view[0] + n[1] * cam->view[1] + n[2] * cam->view[2];
            state[c] |= (uint8_t)((unoccluded_from(&vw, v, 1) ? SEEN_BEHIND : 0) |
                                  (d < 0 ? FACES_BEHIND : 0));
        }
    }
    view_free(&vw);
    return st;
}

gm_status gm_camera_orient(gm_camera *cam, const gm_mesh *mesh, int64_t width, int64_t height,
                           const int64_t *vertices, size_t k, size_t *hidden, uint8_t *visible,
                           gm_error *err)
{
    cam->normals_inward = 0;
    uint8_t *state = gmi_malloc_array(k ? k : 1, 1);
    if (!state)
        return gmi_error_nomem(err, "visibility");
    gm_status st = pins_seen(mesh, cam, width, height, vertices, k, state, err);
    if (st != GM_OK) {
        gmi_free(state);
        return st;
    }
    size_t seen[2] = {0, 0}, face[2] = {0, 0};
    for (size_t c = 0; c < k; c++)
        for (int b = 0; b < 2; b++)
            if (state[c] & (SEEN << 2 * b)) {
                seen[b]++;
                face[b] += (state[c] & (FACES << 2 * b)) != 0;
            }
    int behind =
        !cam->perspective && (seen[1] > seen[0] || (seen[1] == seen[0] && face[1] > face[0]));
    if (behind)
        for (int a = 0; a < 3; a++)
            cam->view[a] = -cam->view[a];
    int b = behind;
    cam->normals_inward = 2 * face[b] < seen[b];
    *hidden = 0;
    for (size_t c = 0; c < k; c++) {
        int s = (state[c] >> 2 * b) & 3;
        int vis = (s & SEEN) && ((s & FACES) != 0) != cam->normals_inward &&
                  gm_mesh_vertex_in_face(mesh, (size_t)vertices[c]);
        *hidden += !vis;
        if (visible)
            visible[c] = (uint8_t)vis;
    }
    gmi_free(state);
    return GM_OK;
}
