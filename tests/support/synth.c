/* Synthetic ground-truth cases (see synth.h); the same constructions as the reference
 * prototype's gt_cases.py, written independently. */
#include "synth.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "raster.h"
#include "reference.h"

#define WORLD_WIDTH 2.0 /* world length of the image width laid flat */
#define WAVE_A      0.10
#define WAVE_LAMBDA 0.70
#define GMT_PI      3.14159265358979323846

static unsigned long rng;
static double urand(void)
{
    rng = rng * 6364136223846793005UL + 1442695040888963407UL;
    return (double)(rng >> 11) / 9007199254740992.0;
}

gm_image *gmt_test_image(int64_t w, int64_t h)
{
    uint8_t *px = malloc((size_t)(w * h * 3));
    if (!px)
        return NULL;
    int64_t cell = w / 16 > 4 ? w / 16 : 4;
    for (int64_t j = 0; j < h; j++)
        for (int64_t i = 0; i < w; i++) {
            double x = ((double)i + 0.5) / (double)w, y = ((double)j + 0.5) / (double)h;
            double c[3] = {0.15 + 0.85 * x, 0.15 + 0.85 * y, 0.15 + 0.85 * (1 - 0.5 * (x + y))};
            int light = ((i / cell) + (j / cell)) % 2 == 0;
            int line = i % (4 * cell) == 0 || j % (4 * cell) == 0;
            for (int k = 0; k < 3; k++) {
                double v = line ? 0 : light ? c[k] : 0.35 * c[k];
                px[3 * (j * w + i) + k] = (uint8_t)(255.0 * v + 0.5);
            }
        }
    gm_image *img = NULL;
    gm_image_create(w, h, 3, px, &img, NULL);
    free(px);
    return img;
}

/* arc length of the wave from 0 to X, and its inverse by bisection on a fine integral */
static double wave_arc(double X)
{
    const int n = 2000;
    double k = 2 * GMT_PI / WAVE_LAMBDA, s = 0, h = X / n;
    for (int i = 0; i < n; i++) { /* Simpson on each step */
        double a = i * h, m = a + h / 2, b = a + h;
        double fa = sqrt(1 + pow(WAVE_A * k * cos(k * a), 2));
        double fm = sqrt(1 + pow(WAVE_A * k * cos(k * m), 2));
        double fb = sqrt(1 + pow(WAVE_A * k * cos(k * b), 2));
        s += h / 6 * (fa + 4 * fm + fb);
    }
    return s;
}

static double wave_x_of_arc(double a)
{
    double lo = -4, hi = 4;
    for (int it = 0; it < 60; it++) {
        double mid = 0.5 * (lo + hi);
        if (wave_arc(mid) < a)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

static void map_point(const gmt_synth_params *p, double x, double y, double *out)
{
    double W = (double)p->size, H = (double)p->size, s = WORLD_WIDTH / W;
    if (p->shape == GMT_CYLINDER) {
        double ang = (p->angle_deg > 0 ? p->angle_deg : 120.0) * GMT_PI / 180.0;
        double R = W * s / ang, th = (x - 0.5 * W) * s / R;
        out[0] = R * sin(th);
        out[1] = (0.5 * H - y) * s;
        out[2] = R * (1 - cos(th));
    } else {
        double X = wave_x_of_arc((x - 0.5 * W) * s);
        out[0] = X;
        out[1] = (0.5 * H - y) * s;
        out[2] = WAVE_A * sin(2 * GMT_PI * X / WAVE_LAMBDA);
    }
}

/* farthest-point sampling in pixel space, from the point nearest the centre */
static void pick_constraints(gmt_synth *c, const double *pix, const uint8_t *ok, size_t nv,
                             size_t k)
{
    size_t first = 0, *pick = malloc((k ? k : 1) * sizeof *pick);
    double best = INFINITY;
    for (size_t v = 0; v < nv; v++) {
        double e =
            hypot(pix[2 * v] - 0.5 * (double)c->width, pix[2 * v + 1] - 0.5 * (double)c->height);
        if (ok[v] && e < best)
            best = e, first = v;
    }
    c->k = gmt_farthest_points(pix, ok, nv, first, k, pick);
    c->constraints = malloc((k ? k : 1) * sizeof *c->constraints);
    for (size_t i = 0; i < c->k; i++)
        c->constraints[i] =
            (gm_constraint){(int64_t)pick[i], pix[2 * pick[i]], pix[2 * pick[i] + 1]};
    free(pick);
}

static int grid_case(const gmt_synth_params *p, gmt_synth *c)
{
    double inset = p->inset > 0 ? p->inset : 8.0, W = (double)p->size;
    size_t target = p->points ? p->points : 1500;
    int n = (int)round(sqrt((double)target));
    double step = (W - 2 * inset) / (n - 1);
    size_t nv = (size_t)n * (size_t)n;
    double *pos = malloc(3 * nv * sizeof *pos);
    c->truth = malloc(2 * nv * sizeof *c->truth);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double jx = (i == 0 || i == n - 1) ? 0 : (urand() - 0.5) * 0.7 * step;
            double jy = (j == 0 || j == n - 1) ? 0 : (urand() - 0.5) * 0.7 * step;
            double x = inset + i * step + jx, y = inset + j * step + jy;
            size_t v = (size_t)j * (size_t)n + (size_t)i;
            c->truth[2 * v] = x;
            c->truth[2 * v + 1] = y;
            map_point(p, x, y, pos + 3 * v);
        }
    size_t nf =
        p->quads ? (size_t)(n - 1) * (size_t)(n - 1) : 2 * (size_t)(n - 1) * (size_t)(n - 1);
    uint32_t *off = malloc((nf + 1) * sizeof *off), *idx = malloc(4 * nf * sizeof *idx);
    size_t f = 0, q = 0;
    off[0] = 0;
    for (int j = 0; j + 1 < n; j++)
        for (int i = 0; i + 1 < n; i++) {
            uint32_t a = (uint32_t)(j * n + i), b = a + 1, d = a + (uint32_t)n, e = d + 1;
            /* (a, b, e, d) is counter-clockwise with y up in 3D (image y down) */
            if (p->quads) {
                idx[q++] = a, idx[q++] = d, idx[q++] = e, idx[q++] = b;
                off[++f] = (uint32_t)q;
                continue;
            }
            double dae =
                hypot(c->truth[2 * a] - c->truth[2 * e], c->truth[2 * a + 1] - c->truth[2 * e + 1]);
            double dbd =
                hypot(c->truth[2 * b] - c->truth[2 * d], c->truth[2 * b + 1] - c->truth[2 * d + 1]);
            if (dae <= dbd) {
                idx[q++] = a, idx[q++] = d, idx[q++] = e, off[++f] = (uint32_t)q;
                idx[q++] = a, idx[q++] = e, idx[q++] = b, off[++f] = (uint32_t)q;
            } else {
                idx[q++] = a, idx[q++] = d, idx[q++] = b, off[++f] = (uint32_t)q;
                idx[q++] = b, idx[q++] = d, idx[q++] = e, off[++f] = (uint32_t)q;
            }
        }
    gm_error e;
    int rc = gm_mesh_create(pos, nv, off, idx, nf, &c->mesh, &e) == GM_OK ? 0 : -1;
    if (rc)
        fprintf(stderr, "synth: %s\n", e.msg);
    uint8_t *ok = malloc(nv);
    memset(ok, 1, nv);
    if (!rc)
        pick_constraints(c, c->truth, ok, nv, p->k);
    free(ok), free(pos), free(off), free(idx);
    return rc;
}

static int sphere_case(const gmt_synth_params *p, gmt_synth *c)
{
    /* icosphere, level 4 (2562 vertices) */
    size_t cap = 12 + 30 * 256 + 16, nf = 20;
    double *v = malloc(3 * cap * sizeof *v);
    uint32_t *f = malloc(3 * 20 * 256 * sizeof *f), *g = malloc(3 * 20 * 256 * sizeof *g);
    double t = (1 + sqrt(5.0)) / 2;
    double base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                          {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                          {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    uint32_t tri[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                           {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                           {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                           {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    size_t nv = 12;
    for (int i = 0; i < 12; i++) {
        double l =
            sqrt(base[i][0] * base[i][0] + base[i][1] * base[i][1] + base[i][2] * base[i][2]);
        for (int k = 0; k < 3; k++)
            v[3 * i + k] = base[i][k] / l;
    }
    memcpy(f, tri, sizeof tri);
    for (int level = 0; level < 4; level++) {
        /* edge midpoints found by a linear scan of a small map (sizes are tiny) */
        size_t ne = 0, ecap = nf * 3;
        uint64_t *ek = malloc(ecap * sizeof *ek);
        uint32_t *ev = malloc(ecap * sizeof *ev);
        size_t ng = 0;
        for (size_t i = 0; i < nf; i++) {
            uint32_t m[3];
            for (int s = 0; s < 3; s++) {
                uint32_t a = f[3 * i + s], b = f[3 * i + (s + 1) % 3];
                uint64_t key = a < b ? (uint64_t)a << 32 | b : (uint64_t)b << 32 | a;
                size_t e;
                for (e = 0; e < ne && ek[e] != key; e++)
                    ;
                if (e == ne) {
                    double x = v[3 * a] + v[3 * b], y = v[3 * a + 1] + v[3 * b + 1],
                           z = v[3 * a + 2] + v[3 * b + 2];
                    double l = sqrt(x * x + y * y + z * z);
                    v[3 * nv] = x / l, v[3 * nv + 1] = y / l, v[3 * nv + 2] = z / l;
                    ek[ne] = key;
                    ev[ne++] = (uint32_t)nv++;
                }
                m[s] = ev[e];
            }
            uint32_t a = f[3 * i], b = f[3 * i + 1], cc = f[3 * i + 2];
            uint32_t nt[4][3] = {
                {a, m[0], m[2]}, {b, m[1], m[0]}, {cc, m[2], m[1]}, {m[0], m[1], m[2]}};
            memcpy(g + 3 * ng, nt, sizeof nt);
            ng += 4;
        }
        free(ek), free(ev);
        uint32_t *tmp = f;
        f = g, g = tmp;
        nf = ng;
    }
    double W = (double)p->size, inset = p->inset > 0 ? p->inset : 8.0;
    c->truth = malloc(2 * nv * sizeof *c->truth);
    uint8_t *ok = malloc(nv);
    for (size_t i = 0; i < nv; i++) {
        double th = acos(fmax(-1, fmin(1, v[3 * i + 2]))), ph = atan2(v[3 * i + 1], v[3 * i]);
        double rho = th / (0.5 * GMT_PI) * (0.5 * W - inset);
        ok[i] = th <= 0.5 * GMT_PI;
        c->truth[2 * i] = ok[i] ? 0.5 * W + rho * cos(ph) : NAN;
        c->truth[2 * i + 1] = ok[i] ? 0.5 * W - rho * sin(ph) : NAN;
    }
    uint32_t *off = malloc((nf + 1) * sizeof *off);
    for (size_t i = 0; i <= nf; i++)
        off[i] = (uint32_t)(3 * i);
    gm_error e;
    int rc = gm_mesh_create(v, nv, off, f, nf, &c->mesh, &e) == GM_OK ? 0 : -1;
    if (rc)
        fprintf(stderr, "synth: %s\n", e.msg);
    else
        pick_constraints(c, c->truth, ok, nv, p->k);
    free(v), free(f), free(g), free(off), free(ok);
    return rc;
}

static int tube_case(const gmt_synth_params *p, gmt_synth *c)
{
    double inset = p->inset > 0 ? p->inset : 8.0, W = (double)p->size, s = WORLD_WIDTH / W;
    size_t target = p->points ? p->points : 1500;
    int n = (int)round(sqrt((double)target)); /* n around, n along */
    double R = (W - 2 * inset) * s / (2 * GMT_PI), step = (W - 2 * inset) / (n - 1);
    size_t nv = (size_t)n * (size_t)n;
    double *pos = malloc(3 * nv * sizeof *pos);
    c->truth = malloc(2 * nv * sizeof *c->truth);
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            size_t v = (size_t)j * (size_t)n + (size_t)i;
            double th = 2 * GMT_PI * i / n, y = inset + j * step;
            c->truth[2 * v] = inset + th / (2 * GMT_PI) * (W - 2 * inset);
            c->truth[2 * v + 1] = y;
            pos[3 * v] = R * sin(th);
            pos[3 * v + 1] = (0.5 * W - y) * s;
            pos[3 * v + 2] = R * cos(th);
        }
    size_t nf = 2 * (size_t)n * (size_t)(n - 1);
    uint32_t *off = malloc((nf + 1) * sizeof *off), *idx = malloc(3 * nf * sizeof *idx);
    size_t f = 0;
    off[0] = 0;
    for (int j = 0; j + 1 < n; j++)
        for (int i = 0; i < n; i++) {
            uint32_t a = (uint32_t)(j * n + i), b = (uint32_t)(j * n + (i + 1) % n);
            uint32_t d = a + (uint32_t)n, e = b + (uint32_t)n;
            uint32_t t[6] = {a, d, e, a, e, b};
            memcpy(idx + 3 * f, t, sizeof t);
            off[f + 1] = (uint32_t)(3 * (f + 1));
            off[f + 2] = (uint32_t)(3 * (f + 2));
            f += 2;
        }
    gm_error e;
    int rc = gm_mesh_create(pos, nv, off, idx, nf, &c->mesh, &e) == GM_OK ? 0 : -1;
    if (rc)
        fprintf(stderr, "synth: %s\n", e.msg);
    uint8_t *ok = malloc(nv);
    memset(ok, 1, nv);
    if (!rc)
        pick_constraints(c, c->truth, ok, nv, p->k);
    free(ok), free(pos), free(off), free(idx);
    return rc;
}

int gmt_synth_make(const gmt_synth_params *p, gmt_synth *c)
{
    memset(c, 0, sizeof *c);
    rng = 0x9e3779b97f4a7c15UL ^ p->seed;
    c->width = c->height = p->size;
    c->image = gmt_test_image(p->size, p->size);
    if (!c->image)
        return -1;
    if (p->shape == GMT_SPHERE)
        return sphere_case(p, c);
    if (p->shape == GMT_TUBE)
        return tube_case(p, c);
    return grid_case(p, c);
}

gm_mesh *gmt_icosphere(int rounds)
{
    gmt_synth_params p = {.shape = GMT_SPHERE, .size = 64, .k = 3};
    gmt_synth c;
    if (gmt_synth_make(&p, &c) != 0) {
        gmt_synth_free(&c);
        return NULL;
    }
    gm_mesh *s = gmt_subdivide(c.mesh, rounds), *m = NULL;
    gmt_synth_free(&c);
    if (!s)
        return NULL;
    size_t nv = gm_mesh_vertex_count(s), nt = gm_mesh_triangle_count(s);
    double *pos = malloc(3 * nv * sizeof *pos);
    uint32_t *off = malloc((nt + 1) * sizeof *off);
    for (size_t v = 0; pos && v < nv; v++) {
        const double *x = gm_mesh_positions(s) + 3 * v;
        double l = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
        for (int a = 0; a < 3; a++)
            pos[3 * v + a] = x[a] / l;
    }
    for (size_t i = 0; off && i <= nt; i++)
        off[i] = (uint32_t)(3 * i);
    if (pos && off)
        gm_mesh_create(pos, nv, off, gm_mesh_triangles(s), nt, &m, NULL);
    free(pos), free(off);
    gm_mesh_free(s);
    return m;
}

void gmt_synth_free(gmt_synth *c)
{
    gm_mesh_free(c->mesh);
    gm_image_free(c->image);
    free(c->constraints);
    free(c->truth);
    memset(c, 0, sizeof *c);
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

gmt_uv_error gmt_uv_error_of(const gmt_synth *c, const double *pixel, const uint8_t *skip)
{
    size_t nv = gm_mesh_vertex_count(c->mesh), n = 0;
    double *e = malloc((nv ? nv : 1) * sizeof *e);
    for (size_t v = 0; v < nv; v++) {
        if (skip && skip[v])
            continue;
        if (!isfinite(pixel[2 * v]) || !isfinite(c->truth[2 * v]))
            continue;
        e[n++] = hypot(pixel[2 * v] - c->truth[2 * v], pixel[2 * v + 1] - c->truth[2 * v + 1]);
    }
    qsort(e, n, sizeof *e, cmp_d);
    gmt_uv_error r = {n, 0, 0, 0};
    for (size_t i = 0; i < n; i++)
        r.mean += e[i];
    if (n) {
        r.mean /= (double)n;
        double pos = 0.95 * (double)(n - 1);
        size_t i = (size_t)pos;
        r.p95 = i + 1 < n ? e[i] + (pos - (double)i) * (e[i + 1] - e[i]) : e[n - 1];
        r.max = e[n - 1];
    }
    free(e);
    return r;
}

gm_constraint *gmt_auto_constraints(const gm_mesh *mesh, const double view[3], int64_t size,
                                    size_t k)
{
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh);
    const double *p = gm_mesh_positions(mesh);
    double d[3] = {view[0], view[1], view[2]}, l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    d[0] /= l, d[1] /= l, d[2] /= l;
    double up0[3] = {0, 1, 0};
    if (fabs(d[1]) > 0.9)
        up0[0] = 0, up0[1] = 0, up0[2] = 1;
    double r[3] = {up0[1] * d[2] - up0[2] * d[1], up0[2] * d[0] - up0[0] * d[2],
                   up0[0] * d[1] - up0[1] * d[0]};
    double rl = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    r[0] /= rl, r[1] /= rl, r[2] /= rl;
    double u[3] = {d[1] * r[2] - d[2] * r[1], d[2] * r[0] - d[0] * r[2], d[0] * r[1] - d[1] * r[0]};
    double *q = malloc(3 * nv * sizeof *q), *nrm = gmt_vertex_normals(mesh);
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    for (size_t v = 0; v < nv; v++) {
        const double *x = p + 3 * v;
        q[3 * v] = x[0] * r[0] + x[1] * r[1] + x[2] * r[2];
        q[3 * v + 1] = x[0] * u[0] + x[1] * u[1] + x[2] * u[2];
        q[3 * v + 2] = x[0] * d[0] + x[1] * d[1] + x[2] * d[2]; /* larger = nearer the viewer */
        for (int a = 0; a < 2; a++)
            lo[a] = fmin(lo[a], q[3 * v + a]), hi[a] = fmax(hi[a], q[3 * v + a]);
    }
    /* depth buffer of the projection, one cell per output pixel */
    int64_t n = size;
    double ext = fmax(hi[0] - lo[0], hi[1] - lo[1]), scale = (double)n / ext;
    double *zb = malloc((size_t)(n * n) * sizeof *zb), *sc = malloc(3 * nv * sizeof *sc);
    double *xy = malloc(2 * nv * sizeof *xy);
    for (int64_t i = 0; i < n * n; i++)
        zb[i] = -INFINITY;
    for (size_t v = 0; v < nv; v++) {
        sc[3 * v] = (q[3 * v] - lo[0]) * scale, sc[3 * v + 1] = (q[3 * v + 1] - lo[1]) * scale;
        sc[3 * v + 2] = q[3 * v + 2];
        xy[2 * v] = q[3 * v], xy[2 * v + 1] = q[3 * v + 1];
    }
    gmt_raster(sc, gm_mesh_triangles(mesh), nt, n, n, zb, NULL);
    uint8_t *ok = calloc(nv, 1);
    double depth = 0;
    for (size_t v = 0; v < nv; v++)
        depth = fmax(depth, fabs(q[3 * v + 2]));
    for (size_t v = 0; v < nv; v++) {
        if (!gm_mesh_vertex_in_face(mesh, v))
            continue;
        const double *nn = nrm + 3 * v;
        double nl = sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2]);
        double facing = nl > 0 ? (nn[0] * d[0] + nn[1] * d[1] + nn[2] * d[2]) / nl : 0;
        int64_t x = (int64_t)sc[3 * v], y = (int64_t)sc[3 * v + 1];
        x = x < 0 ? 0 : x >= n ? n - 1 : x;
        y = y < 0 ? 0 : y >= n ? n - 1 : y;
        ok[v] = facing > 0.3 && q[3 * v + 2] >= zb[y * n + x] - 0.01 * depth;
    }
    /* farthest-point sampling in the projection, from the visible vertex nearest the centre */
    double cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]), best = INFINITY;
    size_t cur = nv;
    for (size_t v = 0; v < nv; v++) {
        double e = hypot(q[3 * v] - cx, q[3 * v + 1] - cy);
        if (ok[v] && e < best)
            best = e, cur = v;
    }
    size_t *pick = malloc((k ? k : 1) * sizeof *pick);
    gm_constraint *out = NULL;
    if (cur < nv && gmt_farthest_points(xy, ok, nv, cur, k, pick) == k)
        out = malloc(k * sizeof *out);
    if (out) { /* fit the picked region into the image with an 8 % margin */
        double plo[2] = {INFINITY, INFINITY}, phi[2] = {-INFINITY, -INFINITY};
        for (size_t i = 0; i < k; i++)
            for (int a = 0; a < 2; a++)
                plo[a] = fmin(plo[a], q[3 * pick[i] + a]),
                phi[a] = fmax(phi[a], q[3 * pick[i] + a]);
        double margin = 0.08 * (double)size, span = fmax(phi[0] - plo[0], phi[1] - plo[1]);
        double s = ((double)size - 2 * margin) / span;
        for (size_t i = 0; i < k; i++) {
            const double *x = q + 3 * pick[i];
            out[i].vertex = (int64_t)pick[i];
            out[i].x = margin + (x[0] - plo[0]) * s + 0.5 * (span - (phi[0] - plo[0])) * s;
            out[i].y = margin + (phi[1] - x[1]) * s + 0.5 * (span - (phi[1] - plo[1])) * s;
        }
    }
    free(q), free(nrm), free(zb), free(sc), free(xy), free(ok), free(pick);
    return out;
}

gm_job gmt_synth_job(const gmt_synth *c)
{
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = c->mesh;
    j.image = c->image;
    j.constraints = c->constraints;
    j.k = c->k;
    gm_params_init(&j.params);
    j.params.threads = 2;
    return j;
}
