/* Pinned LSCM (see lscm.h): assembly, the singular-patch guard and the uv measures. */
#include "lscm.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core/internal.h"
#include "solver/solver.h"

/* T's corners in its own orthonormal frame, counter-clockwise: p0 = 0, p1 = (|b − a|, 0).
 * Returns twice the area, 0 when (nearly) degenerate. */
static double local_frame(const double *a, const double *b, const double *c, double p[3][2])
{
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double l1 = sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
    double l2sq = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
    if (!(l1 > 0) || !(l2sq > 0))
        return 0;
    double x2 = (e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / l1, y2sq = l2sq - x2 * x2;
    double lmax = fmax(l1 * l1, fmax(l2sq, (x2 - l1) * (x2 - l1) + y2sq));
    if (!(y2sq > 1e-20 * lmax)) /* 2·area / longest² below 1e-10 */
        return 0;
    p[0][0] = 0, p[0][1] = 0, p[1][0] = l1, p[1][1] = 0, p[2][0] = x2, p[2][1] = sqrt(y2sq);
    return l1 * p[2][1];
}

/* The gradients of u and v on T (local frame) from the corner values: ∇f = Σ f_k R e_k / 2A,
 * e_k = p_{k+2} − p_{k+1}, R the rotation by +90°. */
static void gradients(const double p[3][2], double twoA, const double u[3], const double v[3],
                      double gu[2], double gv[2])
{
    gu[0] = gu[1] = gv[0] = gv[1] = 0;
    for (int k = 0; k < 3; k++) {
        const double *q = p[(k + 1) % 3], *r = p[(k + 2) % 3];
        double ex = r[0] - q[0], ey = r[1] - q[1];
        gu[0] -= u[k] * ey, gu[1] += u[k] * ex;
        gv[0] -= v[k] * ey, gv[1] += v[k] * ex;
    }
    gu[0] /= twoA, gu[1] /= twoA, gv[0] /= twoA, gv[1] /= twoA;
}

double gmt_lscm_energy(const gm_mesh *mesh, const uint8_t *mask, const double *uv, int parity,
                       double *dirichlet)
{
    size_t nt = gm_mesh_triangle_count(mesh);
    const double *pos = gm_mesh_positions(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    double ec = 0, ed = 0, s = parity < 0 ? -1 : 1;
    for (size_t i = 0; i < nt; i++) {
        const uint32_t *c = t + 3 * i;
        double p[3][2], u[3], v[3], gu[2], gv[2], twoA;
        int ok = !mask || mask[i];
        for (int k = 0; ok && k < 3; k++)
            u[k] = uv[2 * c[k]], v[k] = uv[2 * c[k] + 1], ok = isfinite(u[k]) && isfinite(v[k]);
        if (!ok || (twoA = local_frame(pos + 3 * c[0], pos + 3 * c[1], pos + 3 * c[2], p)) == 0)
            continue;
        gradients(p, twoA, u, v, gu, gv);
        double half_area = 0.25 * twoA, rx = gv[0] + s * gu[1], ry = gv[1] - s * gu[0];
        ec += half_area * (rx * rx + ry * ry);
        ed += half_area * (gu[0] * gu[0] + gu[1] * gu[1] + gv[0] * gv[0] + gv[1] * gv[1]);
    }
    if (dirichlet)
        *dirichlet = ed;
    return ec;
}

static uint32_t uf_find(uint32_t *parent, uint32_t i)
{
    while (parent[i] != i)
        i = parent[i] = parent[parent[i]];
    return i;
}

typedef struct half_edge {
    uint64_t key;
    uint32_t tri;
} half_edge;

static int cmp_half_edge(const void *a, const void *b)
{
    uint64_t x = ((const half_edge *)a)->key, y = ((const half_edge *)b)->key;
    return (x > y) - (x < y);
}

/* The masked triangles' edges as (sorted vertex pair, triangle), sorted: a key once is a
 * boundary edge, twice an interior one. NULL when out of memory. */
static half_edge *sorted_half_edges(const gm_mesh *mesh, const uint8_t *mask, size_t *nh)
{
    size_t nt = gm_mesh_triangle_count(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    half_edge *h = malloc(3 * (nt ? nt : 1) * sizeof *h);
    *nh = 0;
    for (size_t i = 0; h && i < nt; i++)
        for (int s = 0; (!mask || mask[i]) && s < 3; s++) {
            uint64_t a = t[3 * i + s], b = t[3 * i + (s + 1) % 3];
            h[(*nh)++] = (half_edge){a < b ? a << 32 | b : b << 32 | a, (uint32_t)i};
        }
    if (h)
        qsort(h, *nh, sizeof *h, cmp_half_edge);
    return h;
}

size_t gmt_edge_components(const gm_mesh *mesh, const uint8_t *mask, uint32_t *comp)
{
    size_t nt = gm_mesh_triangle_count(mesh), nh = 0, count = 0;
    half_edge *h = sorted_half_edges(mesh, mask, &nh);
    uint32_t *parent = malloc((nt ? nt : 1) * sizeof *parent);
    if (!h || !parent) {
        free(h), free(parent);
        return SIZE_MAX;
    }
    for (size_t i = 0; i < nt; i++)
        parent[i] = (uint32_t)i;
    for (size_t i = 1; i < nh; i++) /* every triangle on an edge joins the first one */
        if (h[i].key == h[i - 1].key) {
            uint32_t a = uf_find(parent, h[i - 1].tri), b = uf_find(parent, h[i].tri);
            if (a != b)
                parent[a > b ? a : b] = a < b ? a : b;
        }
    for (size_t i = 0; i < nt; i++) { /* roots are each component's first triangle */
        comp[i] = UINT32_MAX;
        if (mask && !mask[i])
            continue;
        uint32_t r = uf_find(parent, (uint32_t)i);
        comp[i] = r == i ? (uint32_t)count++ : comp[r];
    }
    free(h), free(parent);
    return count;
}

/* Edges of the masked triangles used once; SIZE_MAX when out of memory. */
static size_t boundary_edges(const gm_mesh *mesh, const uint8_t *mask)
{
    size_t nh = 0, nb = 0;
    half_edge *h = sorted_half_edges(mesh, mask, &nh);
    if (!h)
        return SIZE_MAX;
    for (size_t i = 0; i < nh; i++)
        nb += (i == 0 || h[i].key != h[i - 1].key) && (i + 1 == nh || h[i].key != h[i + 1].key);
    free(h);
    return nb;
}

typedef struct lscm_problem {
    const gm_mesh *mesh;
    size_t nt;
    uint32_t *tri;  /* the triangles used (3 corners each) */
    uint32_t *orig; /* their indices in the mesh's triangulation */
    uint8_t *used;  /* per mesh triangle: in tri */
    double (*frame)[3][2];
    double *twoA;
    int64_t *index; /* per vertex: unknown pair (free), -1 pinned, -2 not in the patch */
    double *pin;    /* per vertex: the pin's pixel (pinned ones) */
    size_t nfree;
} lscm_problem;

/* Assemble and solve for parity s; uv gets every patch vertex. E_C and E_D out. `closed`: the
 * patch has no boundary, so the u–v coupling (the area term) sums to zero and u and v solve
 * one Laplacian with two right-hand sides, a quarter of the matrix. */
static gm_status solve_parity(const lscm_problem *pb, int s, int closed, double *uv, double *ec,
                              double *ed, gm_error *err)
{
    size_t n = (closed ? 1 : 2) * pb->nfree, nrhs = closed ? 2 : 1, span = closed ? 3 : 6;
    gmi_triplets tr = {0};
    gmi_spmat *a = NULL;
    gmi_symbolic *sym = NULL;
    gmi_factor *f = NULL;
    double *b = calloc(n ? n * nrhs : 1, sizeof *b);
    gm_status st = b ? gmi_triplets_init(&tr, (int64_t)n, 42 * pb->nt + 1, err) : GM_E_NOMEM;
    for (size_t i = 0; st == GM_OK && i < pb->nt; i++) {
        const uint32_t *c = pb->tri + 3 * i;
        const double(*p)[2] = pb->frame[i];
        double w = 1 / sqrt(4 * pb->twoA[i]), row[2][6];
        int64_t idx[6];
        for (int k = 0; k < 3; k++) { /* rows Σ u_k e_k + s·v_k R e_k */
            const double *q = p[(k + 1) % 3], *r = p[(k + 2) % 3];
            double ex = (r[0] - q[0]) * w, ey = (r[1] - q[1]) * w;
            row[0][k] = ex, row[0][3 + k] = -s * ey;
            row[1][k] = ey, row[1][3 + k] = s * ex;
            int64_t j = pb->index[c[k]];
            idx[k] = j < 0 ? -1 : closed ? j : 2 * j, idx[3 + k] = j >= 0 ? 2 * j + 1 : -1;
        }
        for (int r = 0; r < 2 && st == GM_OK; r++)
            for (size_t x = 0; x < span; x++) {
                if (idx[x] < 0)
                    continue;
                for (size_t y = 0; y < span && st == GM_OK; y++) {
                    double m = row[r][x] * row[r][y];
                    if (idx[y] >= 0 && y >= x)
                        st = gmi_triplets_add(&tr, idx[x], idx[y], m);
                    else if (idx[y] < 0 && closed) /* u's block is v's: both pins' coordinates */
                        b[idx[x]] -= m * pb->pin[2 * c[y]],
                            b[n + idx[x]] -= m * pb->pin[2 * c[y] + 1];
                    else if (idx[y] < 0) /* a pinned unknown moves to the right-hand side */
                        b[idx[x]] -= m * (y < 3 ? pb->pin[2 * c[y]] : pb->pin[2 * c[y - 3] + 1]);
                }
            }
    }
    if (st == GM_OK && n)
        st = gmi_spmat_from_triplets(&tr, &a, err);
    if (st == GM_OK && n)
        st = gmi_symbolic_create(a, NULL, GMI_ORDER_AMD, 1, &sym, NULL, err);
    if (st == GM_OK && n)
        st = gmi_factor_create(sym, a, &f, err);
    if (st == GM_OK && n)
        st = gmi_factor_solve(f, nrhs, b, b, err);
    if (st == GM_E_SOLVER && err) {
        char why[sizeof err->msg];
        snprintf(why, sizeof why, "%s", err->msg);
        st = gmi_error(err, st, "LSCM: the system is not positive definite: %s", why);
    }
    if (st == GM_OK) {
        size_t nv = gm_mesh_vertex_count(pb->mesh);
        for (size_t v = 0; v < nv; v++) {
            int64_t j = pb->index[v];
            size_t ju = closed ? (size_t)j : 2 * (size_t)j, jv = closed ? n + (size_t)j : ju + 1;
            uv[2 * v] = j >= 0 ? b[ju] : j == -1 ? pb->pin[2 * v] : NAN;
            uv[2 * v + 1] = j >= 0 ? b[jv] : j == -1 ? pb->pin[2 * v + 1] : NAN;
        }
        *ec = gmt_lscm_energy(pb->mesh, pb->used, uv, s, ed);
    }
    gmi_factor_free(f), gmi_symbolic_free(sym), gmi_spmat_free(a), gmi_triplets_free(&tr);
    free(b);
    return st == GM_E_NOMEM ? gmi_error(err, st, "LSCM: out of memory") : st;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

int gmt_component_pins(const gm_mesh *mesh, const uint32_t *comp, size_t nc, const uint8_t *pinned,
                       size_t *npin)
{
    size_t nt = gm_mesh_triangle_count(mesh), np = 0;
    const uint32_t *t = gm_mesh_triangles(mesh);
    uint64_t *pair = malloc(3 * (nt ? nt : 1) * sizeof *pair); /* comp << 32 | vertex */
    if (!pair)
        return -1;
    for (size_t i = 0; i < nt; i++)
        for (int j = 0; comp[i] != UINT32_MAX && j < 3; j++)
            if (pinned[t[3 * i + j]])
                pair[np++] = (uint64_t)comp[i] << 32 | t[3 * i + j];
    qsort(pair, np, sizeof *pair, cmp_u64);
    memset(npin, 0, nc * sizeof *npin);
    for (size_t i = 0; i < np; i++)
        npin[pair[i] >> 32] += i == 0 || pair[i] != pair[i - 1];
    free(pair);
    return 0;
}

size_t gmt_lscm_placeable(const gm_mesh *mesh, const uint8_t *mask, const gm_constraint *pins,
                          size_t k, uint8_t *out)
{
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh), got = SIZE_MAX;
    uint32_t *comp = malloc((nt ? nt : 1) * sizeof *comp);
    uint8_t *pinned = calloc(nv ? nv : 1, 1);
    size_t nc = comp ? gmt_edge_components(mesh, mask, comp) : SIZE_MAX;
    size_t *npin = nc != SIZE_MAX ? calloc(nc ? nc : 1, sizeof *npin) : NULL;
    if (pinned && npin) {
        for (size_t q = 0; q < k; q++)
            if (pins[q].vertex >= 0 && (size_t)pins[q].vertex < nv)
                pinned[pins[q].vertex] = 1;
        if (gmt_component_pins(mesh, comp, nc, pinned, npin) == 0) {
            got = 0;
            for (size_t t = 0; t < nt; t++)
                got += out[t] = comp[t] != UINT32_MAX && npin[comp[t]] >= 2;
        }
    }
    free(comp), free(pinned), free(npin);
    return got;
}

/* Every edge-connected component needs two pinned vertices, or the map is free to rotate and
 * scale about the one it has: the guard runs before any factorisation. */
static gm_status check_components(const lscm_problem *pb, size_t *ncomp, gm_error *err)
{
    size_t nt = gm_mesh_triangle_count(pb->mesh), nv = gm_mesh_vertex_count(pb->mesh), nc = 0;
    uint8_t *pinned = malloc(nv ? nv : 1);
    uint32_t *comp = malloc((nt ? nt : 1) * sizeof *comp);
    gm_status st = pinned && comp ? GM_OK : GM_E_NOMEM;
    for (size_t v = 0; st == GM_OK && v < nv; v++)
        pinned[v] = pb->index[v] == -1;
    if (st == GM_OK && (nc = gmt_edge_components(pb->mesh, pb->used, comp)) == SIZE_MAX)
        st = GM_E_NOMEM;
    size_t *pins = st == GM_OK ? calloc(nc ? nc : 1, sizeof *pins) : NULL;
    size_t *tris = st == GM_OK ? calloc(nc ? nc : 1, sizeof *tris) : NULL;
    if (st == GM_OK && (!pins || !tris || gmt_component_pins(pb->mesh, comp, nc, pinned, pins)))
        st = GM_E_NOMEM;
    for (size_t i = 0; st == GM_OK && i < pb->nt; i++)
        tris[comp[pb->orig[i]]]++;
    for (size_t c = 0; st == GM_OK && c < nc; c++)
        if (pins[c] < 2)
            st = gmi_error(
                err, GM_E_INVALID_ARG,
                "LSCM: edge-connected part %zu of the patch (%zu triangles) has %zu pinned "
                "vertices; each part needs 2",
                c, tris[c], pins[c]);
    *ncomp = nc;
    free(pinned), free(comp), free(pins), free(tris);
    return st == GM_E_NOMEM ? gmi_error(err, st, "LSCM: out of memory") : st;
}

gm_status gmt_lscm(const gm_mesh *mesh, const uint8_t *mask, const gm_constraint *pins, size_t k,
                   gmt_lscm_parity parity, double *uv, gmt_lscm_info *info, gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh), nt = gm_mesh_triangle_count(mesh);
    const double *pos = gm_mesh_positions(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    gmt_lscm_info inf = {.energy_conj = NAN};
    lscm_problem pb = {.mesh = mesh};
    pb.tri = malloc(3 * (nt ? nt : 1) * sizeof *pb.tri);
    pb.orig = malloc((nt ? nt : 1) * sizeof *pb.orig);
    pb.used = calloc(nt ? nt : 1, 1);
    pb.frame = malloc((nt ? nt : 1) * sizeof *pb.frame);
    pb.twoA = malloc((nt ? nt : 1) * sizeof *pb.twoA);
    pb.index = malloc((nv ? nv : 1) * sizeof *pb.index);
    pb.pin = malloc(2 * (nv ? nv : 1) * sizeof *pb.pin);
    double *other = malloc(2 * (nv ? nv : 1) * sizeof *other);
    gm_status st = GM_OK;
    if (!pb.tri || !pb.orig || !pb.used || !pb.frame || !pb.twoA || !pb.index || !pb.pin ||
        !other) {
        st = gmi_error(err, GM_E_NOMEM, "LSCM: out of memory");
        goto done;
    }
    for (size_t v = 0; v < nv; v++)
        pb.index[v] = -2;
    for (size_t i = 0; i < nt; i++) {
        if (mask && !mask[i])
            continue;
        const uint32_t *c = t + 3 * i;
        double twoA = local_frame(pos + 3 * c[0], pos + 3 * c[1], pos + 3 * c[2], pb.frame[pb.nt]);
        if (twoA == 0) {
            inf.degenerate++;
            continue;
        }
        memcpy(pb.tri + 3 * pb.nt, c, 3 * sizeof *c);
        pb.orig[pb.nt] = (uint32_t)i;
        pb.used[i] = 1;
        pb.twoA[pb.nt++] = twoA;
        for (int j = 0; j < 3; j++)
            pb.index[c[j]] = 0;
    }
    for (size_t i = 0; i < k; i++) {
        int64_t v = pins[i].vertex;
        if (v < 0 || (size_t)v >= nv) {
            st = gmi_error(err, GM_E_INVALID_ARG, "LSCM: pin %zu: vertex %lld out of range", i,
                           (long long)v);
            goto done;
        }
        if (pb.index[v] == -1 && (pb.pin[2 * v] != pins[i].x || pb.pin[2 * v + 1] != pins[i].y)) {
            st = gmi_error(err, GM_E_INVALID_ARG, "LSCM: pin %zu: vertex %lld pinned twice", i,
                           (long long)v);
            goto done;
        }
        if (pb.index[v] == -2) /* not in the patch: ignored */
            continue;
        inf.pins_used += pb.index[v] != -1;
        pb.index[v] = -1, pb.pin[2 * v] = pins[i].x, pb.pin[2 * v + 1] = pins[i].y;
    }
    for (size_t v = 0; v < nv; v++) {
        inf.vertices += pb.index[v] != -2;
        if (pb.index[v] == 0)
            pb.index[v] = (int64_t)pb.nfree++;
    }
    inf.triangles = pb.nt;
    if ((st = check_components(&pb, &inf.components, err)) != GM_OK)
        goto done;
    /* without a boundary the signed uv area is zero whatever the uv, E_C is E_D in either
     * parity: one solve answers both (the photo's parity is reported) */
    size_t nb = boundary_edges(mesh, pb.used);
    if (nb == SIZE_MAX) {
        st = gmi_error(err, GM_E_NOMEM, "LSCM: out of memory");
        goto done;
    }
    double ec, ed, ec2, ed2;
    int s = parity == GMT_LSCM_DIRECT ? 1 : -1;
    if ((st = solve_parity(&pb, s, nb == 0, uv, &ec, &ed, err)) != GM_OK)
        goto done;
    inf.parity = s, inf.energy = ed > 0 ? ec / ed : 0;
    if (parity == GMT_LSCM_AUTO && nb == 0) {
        inf.energy_conj = inf.energy;
    } else if (parity == GMT_LSCM_AUTO) {
        if ((st = solve_parity(&pb, -s, 0, other, &ec2, &ed2, err)) != GM_OK)
            goto done;
        inf.energy_conj = ed2 > 0 ? ec2 / ed2 : 0;
        if (ec2 < ec) {
            memcpy(uv, other, 2 * nv * sizeof *uv);
            inf.parity = -s, inf.energy_conj = inf.energy, inf.energy = ed2 > 0 ? ec2 / ed2 : 0;
        }
    }
done:
    if (info)
        *info = inf;
    free(pb.tri), free(pb.orig), free(pb.used), free(pb.frame), free(pb.twoA), free(pb.index),
        free(pb.pin), free(other);
    return st;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

gmt_uv_stats gmt_uv_stats_of(const gm_mesh *mesh, const uint8_t *mask, const double *uv)
{
    size_t nt = gm_mesh_triangle_count(mesh), pos_n = 0, neg_n = 0, degen = 0, nr = 0;
    const double *pos = gm_mesh_positions(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    gmt_uv_stats r = {0, NAN, NAN, NAN, NAN};
    double *ratio = malloc((nt ? nt : 1) * sizeof *ratio);
    for (size_t i = 0; ratio && i < nt; i++) {
        const uint32_t *c = t + 3 * i;
        double u[3], v[3], p[3][2], gu[2], gv[2];
        int ok = !mask || mask[i];
        for (int j = 0; ok && j < 3; j++)
            u[j] = uv[2 * c[j]], v[j] = uv[2 * c[j] + 1], ok = isfinite(u[j]) && isfinite(v[j]);
        if (!ok)
            continue;
        r.triangles++;
        double ar = (u[1] - u[0]) * (v[2] - v[0]) - (v[1] - v[0]) * (u[2] - u[0]);
        if (fabs(ar) <= 1e-9) {
            degen++;
            continue;
        }
        pos_n += ar > 0, neg_n += ar < 0;
        double twoA = local_frame(pos + 3 * c[0], pos + 3 * c[1], pos + 3 * c[2], p);
        if (twoA == 0)
            continue;
        gradients(p, twoA, u, v, gu, gv); /* J = [gu; gv]: σ from its Frobenius norm and det */
        double fro = gu[0] * gu[0] + gu[1] * gu[1] + gv[0] * gv[0] + gv[1] * gv[1];
        double det = fabs(gu[0] * gv[1] - gu[1] * gv[0]);
        double d = sqrt(fmax(0, fro * fro - 4 * det * det));
        double s1 = sqrt(0.5 * (fro + d)), s2 = det / s1; /* s1·s2 = det */
        if (s2 > 0)
            ratio[nr++] = s1 / s2;
    }
    if (ratio && r.triangles) {
        r.flipped = (double)(pos_n < neg_n ? pos_n : neg_n) / (double)r.triangles;
        r.degenerate = (double)degen / (double)r.triangles;
    }
    if (ratio && nr) {
        qsort(ratio, nr, sizeof *ratio, cmp_double);
        double sum = 0, q = 0.95 * (double)(nr - 1);
        for (size_t i = 0; i < nr; i++)
            sum += ratio[i];
        size_t i = (size_t)q;
        r.conformal_mean = sum / (double)nr;
        r.conformal_p95 =
            i + 1 < nr ? ratio[i] + (q - (double)i) * (ratio[i + 1] - ratio[i]) : ratio[nr - 1];
    }
    free(ratio);
    return r;
}
