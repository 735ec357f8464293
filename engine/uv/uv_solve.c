/*
 * The robust uv solve (beyond the paper's step 6): texture coordinates that follow the
 * matches without their cracks. The matching's argmin jumps between neighbours (a crack:
 * two neighbours sent to far-apart pixels) and piles up on the image border, so its raw
 * positions are soft targets, not the answer:
 *
 *   min  Σ_T A_T ‖J_T(u) − s·R_T‖²  +  λ·c Σ_i w_i ‖u_i − m_i‖²,   u_pin = p_pin,
 *
 * an as-rigid-as-possible energy (Liu et al. 2008: J_T the Jacobian of the 3D → image map
 * of triangle T in its own frame, R_T the rotation nearest to it, s pixels per mesh unit)
 * plus the matches m_i as soft targets, solved by local/global iterations: R_T from the
 * current map (closed form in 2-D), then one linear solve with the matrix Σ A_T G_Tᵀ G_T +
 * λ·c·W, factored once (it does not depend on R). The rigid energy cannot collapse or
 * fold the way a harmonic energy with robust data terms does (measured on the astronaut
 * on Igea: the quadratic harmonic smoothing left 0.12–0.52 % cracks; this one 0.03 %).
 * c, the median diagonal of the rigid part, makes λ independent of mesh size and units.
 * λ = 0.002: on the astronaut landmarks on Igea 0.01 left 0.03 % cracks and p95 conformal
 * 2.76, 0.003 0.022 % and 2.37, 0.002 0.018 % and 2.22 (flips 0.02–0.03 % throughout); on
 * the wave truth case at 512² (k = 12) 0.01 gave 0.32 px mean, 0.002 0.26, 0.001 0.23.
 *
 * As similar as possible (scale_range > 1): s·R_T becomes s_T·R_T, the similarity nearest
 * J_T (unclamped, the minimum over s_T and R_T is LSCM's conformal energy), with s_T clamped
 * to [s / range, s · range]. It is the geodesic model's energy: there the image is another
 * object's (a face photo pressed on a bust) and its proportions differ from the mesh's; a
 * rigid map spreads the difference as stretch (squeezed eyes), a similar one as scale.
 * On the astronaut landmarks: conformal p95 2.22 (rigid, λ 0.002) → 1.44 at range 2 and
 * λ 1e-4, cracks 0.018 % → 0, flipped 0.027 % → 0.067 %; pinned LSCM over the same
 * triangles (their least conformal energy) has 1.25. Unclamped, the scale wanders: 0.24–0.33 %
 * cracks (an edge's stretch over 4× the median) at λ 1e-4–0.002; range 1.5 measured 1.50
 * and 0 cracks, range 3 (λ 1e-6) 1.38 and 0. λ at range 2: 0.002 2.03 (cracks 0.029 %),
 * 0.0005 1.63 (0.011 %), 0.0001 1.44 (0), 1e-6 1.45 (0, flipped 0.088 %).
 * With λ this small the map leans on the pins: its uv are 6.3 px (median) from the matches
 * where the rigid map's are 1.9, and 0.75 % of the matched vertices land outside the image
 * (they get no uv: coverage 0.731 → 0.725). It converges slowly (a low-frequency drift): at
 * the 30 iterations' cap the last move is 0.18 px, and converged (422 iterations) the
 * figures are the same to 0.001. The cost is the geodesic sphere, whose approximate truth
 * is a geodesic polar map (not conformal: 1.57 at its rim): 1.53 px mean (rigid) → 4.38,
 * 4.17 converged (tests/accuracy/test_truth.c).
 * A map that mirrors the mesh (pixel y runs down) is solved with y negated, so that R_T
 * stays a rotation.
 */
#include <math.h>
#include <string.h>

#include <geomask/uv.h>

#include "core/dense.h"
#include "core/internal.h"
#include "solver/solver.h"

void gm_uv_solve_params_init(gm_uv_solve_params *p, gm_uv_solve_mode mode)
{
    int similar = mode == GM_UV_SOLVE_ASAP;
    p->data_weight = similar ? 1e-4 : 0.002;
    p->scale_range = similar ? 2.0 : 1.0;
    p->iterations = 30;
    p->scale = 0;
    p->tolerance = 1e-3;
}

typedef struct tri_op {
    uint32_t v[3];
    double area;
    double gx[3], gy[3]; /* gradient of the three hat functions in the triangle's frame */
} tri_op;

/* The gradient operator of a triangle in its own orthonormal frame; 0 when degenerate. */
static int triangle_op(const double *pos, const uint32_t *c, tri_op *op)
{
    gmi_frame f;
    if (!gmi_triangle_frame(pos + 3 * c[0], pos + 3 * c[1], pos + 3 * c[2], 1e-20, &f))
        return 0;
    const double l1 = f.l1, x2 = f.x2, y2 = f.y2;
    /* J = [u1 − u0, u2 − u0] · inv([l1 x2; 0 y2]) */
    double i11 = 1 / l1, i12 = -x2 / (l1 * y2), i22 = 1 / y2;
    memcpy(op->v, c, sizeof op->v);
    op->area = 0.5 * l1 * y2;
    op->gx[0] = -i11, op->gx[1] = i11, op->gx[2] = 0;
    op->gy[0] = -i12 - i22, op->gy[1] = i12, op->gy[2] = i22;
    return 1;
}

static uint32_t find(uint32_t *parent, uint32_t x)
{
    while (parent[x] != x)
        x = parent[x] = parent[parent[x]];
    return x;
}

typedef struct solve {
    size_t nv, nt;
    tri_op *ops;
    int32_t *slot; /* free unknown index, -1 fixed or unused */
    uint8_t *used, *fixed;
    size_t nfree;
    double *u; /* 2 per vertex, y negated when flip */
    double flip;
    gmi_factor *fac;
    double *rhs;   /* 2 × nfree */
    double *wdata; /* per vertex λ·c·w */
} solve;

static void solve_free(solve *s)
{
    gmi_free(s->ops);
    gmi_free(s->slot);
    gmi_free(s->used);
    gmi_free(s->fixed);
    gmi_free(s->u);
    gmi_free(s->rhs);
    gmi_free(s->wdata);
    gmi_factor_free(s->fac);
}

/* Triangles of the region, vertices in use, and components without data dropped. */
static gm_status collect(solve *s, const gm_mesh *mesh, const uint8_t *region, const double *w,
                         gm_error *err)
{
    const double *pos = gm_mesh_positions(mesh);
    const uint32_t *t = gm_mesh_triangles(mesh);
    size_t nt = gm_mesh_triangle_count(mesh);
    s->ops = gmi_malloc_array(nt ? nt : 1, sizeof *s->ops);
    uint32_t *parent = gmi_malloc_array(s->nv ? s->nv : 1, sizeof *parent);
    uint8_t *has_data = gmi_calloc(s->nv ? s->nv : 1, 1);
    if (!s->ops || !parent || !has_data) {
        gmi_free(parent), gmi_free(has_data);
        return gmi_error_nomem(err, "uv solve");
    }
    for (size_t v = 0; v < s->nv; v++)
        parent[v] = (uint32_t)v;
    s->nt = 0;
    for (size_t i = 0; i < nt; i++) {
        const uint32_t *c = t + 3 * i;
        if (!region[c[0]] || !region[c[1]] || !region[c[2]])
            continue;
        if (!triangle_op(pos, c, &s->ops[s->nt]))
            continue;
        s->nt++;
        for (int k = 0; k < 3; k++) {
            s->used[c[k]] = 1;
            uint32_t a = find(parent, c[0]), b = find(parent, c[k]);
            if (a != b)
                parent[b] = a;
        }
    }
    for (size_t v = 0; v < s->nv; v++)
        if (s->used[v] && (s->fixed[v] || w[v] > 0))
            has_data[find(parent, (uint32_t)v)] = 1;
    for (size_t v = 0; v < s->nv; v++)
        if (s->used[v] && !has_data[find(parent, (uint32_t)v)])
            s->used[v] = 0;
    gmi_free(parent), gmi_free(has_data);
    return GM_OK;
}

/* Σ A_T G_Tᵀ G_T + diag(λ·c·w) over the free unknowns, factored; c from the rigid part. */
static gm_status assemble(solve *s, const double *w, double lambda, gm_error *err)
{
    double *diag = gmi_calloc(s->nv ? s->nv : 1, sizeof *diag);
    if (!diag)
        return gmi_error_nomem(err, "uv solve");
    for (size_t i = 0; i < s->nt; i++) {
        const tri_op *o = &s->ops[i];
        if (!s->used[o->v[0]])
            continue;
        for (int a = 0; a < 3; a++)
            diag[o->v[a]] += o->area * (o->gx[a] * o->gx[a] + o->gy[a] * o->gy[a]);
    }
    size_t n = 0;
    for (size_t v = 0; v < s->nv; v++)
        if (s->used[v])
            diag[n++] = diag[v];
    double c = n ? gmi_median(diag, n) : 1.0;
    gmi_free(diag);
    s->nfree = 0;
    for (size_t v = 0; v < s->nv; v++) {
        s->slot[v] = s->used[v] && !s->fixed[v] ? (int32_t)s->nfree++ : -1;
        s->wdata[v] = s->used[v] && w[v] > 0 ? lambda * c * w[v] : 0;
    }
    if (s->nfree == 0)
        return GM_OK;
    gmi_triplets tr = {0};
    gm_status st = gmi_triplets_init(&tr, (int64_t)s->nfree, 6 * s->nt + s->nfree, err);
    for (size_t i = 0; i < s->nt && st == GM_OK; i++) {
        const tri_op *o = &s->ops[i];
        for (int a = 0; a < 3 && st == GM_OK; a++) {
            int32_t ia = s->slot[o->v[a]];
            if (ia < 0)
                continue;
            for (int b = a; b < 3 && st == GM_OK; b++) {
                int32_t ib = s->slot[o->v[b]];
                if (ib < 0)
                    continue;
                double val = o->area * (o->gx[a] * o->gx[b] + o->gy[a] * o->gy[b]);
                st = gmi_triplets_add(&tr, ia, ib, val);
            }
        }
    }
    for (size_t v = 0; v < s->nv && st == GM_OK; v++)
        if (s->slot[v] >= 0)
            st = gmi_triplets_add(&tr, s->slot[v], s->slot[v], s->wdata[v]);
    gmi_spmat *a = NULL;
    gmi_symbolic *sym = NULL;
    if (st == GM_OK && (st = gmi_spmat_from_triplets(&tr, &a, err)) == GM_OK &&
        (st = gmi_symbolic_create(a, NULL, GMI_ORDER_AMD, 1, &sym, NULL, err)) == GM_OK)
        st = gmi_factor_create(sym, a, &s->fac, err);
    if (st == GM_E_NOMEM)
        st = gmi_error_nomem(err, "uv solve");
    gmi_triplets_free(&tr);
    gmi_spmat_free(a);
    gmi_symbolic_free(sym);
    return st;
}

/* One local/global iteration; returns the largest move of a free vertex (px). range > 1:
 * each triangle at the scale of its nearest similarity, [a −b; b a] with a, b the means of
 * J's diagonal and of its antidiagonal's difference: s_T = |(a, b)| = a·cos + b·sin for the
 * rotation nearest J, clamped around `scale`. */
static gm_status iterate(solve *s, const double *target, double scale, double range, double *moved,
                         gm_error *err)
{
    memset(s->rhs, 0, 2 * s->nfree * sizeof *s->rhs);
    for (size_t i = 0; i < s->nt; i++) {
        const tri_op *o = &s->ops[i];
        if (!s->used[o->v[0]])
            continue;
        double j[4] = {0}; /* [du/dx du/dy; dv/dx dv/dy] */
        for (int a = 0; a < 3; a++) {
            const double *u = s->u + 2 * o->v[a];
            j[0] += o->gx[a] * u[0], j[1] += o->gy[a] * u[0];
            j[2] += o->gx[a] * u[1], j[3] += o->gy[a] * u[1];
        }
        double co, si;
        gmi_rotation2(j[0], j[1], j[2], j[3], &co, &si);
        double sc = scale;
        if (range > 1)
            sc = fmin(fmax(0.5 * (co * (j[0] + j[3]) + si * (j[2] - j[1])), scale / range),
                      scale * range);
        double r[4] = {sc * co, -sc * si, sc * si, sc * co};
        for (int a = 0; a < 3; a++) {
            uint32_t v = o->v[a];
            double gu = o->area * (o->gx[a] * r[0] + o->gy[a] * r[1]);
            double gv = o->area * (o->gx[a] * r[2] + o->gy[a] * r[3]);
            if (s->slot[v] >= 0) {
                s->rhs[s->slot[v]] += gu;
                s->rhs[s->nfree + (size_t)s->slot[v]] += gv;
            }
            /* fixed neighbours move to the right-hand side */
            for (int b = 0; b < 3; b++) {
                uint32_t q = o->v[b];
                if (s->slot[v] < 0 || !s->fixed[q])
                    continue;
                double l = o->area * (o->gx[a] * o->gx[b] + o->gy[a] * o->gy[b]);
                s->rhs[s->slot[v]] -= l * s->u[2 * q];
                s->rhs[s->nfree + (size_t)s->slot[v]] -= l * s->u[2 * q + 1];
            }
        }
    }
    for (size_t v = 0; v < s->nv; v++) {
        if (s->slot[v] < 0 || !(s->wdata[v] > 0))
            continue;
        s->rhs[s->slot[v]] += s->wdata[v] * target[2 * v];
        s->rhs[s->nfree + (size_t)s->slot[v]] += s->wdata[v] * s->flip * target[2 * v + 1];
    }
    gm_status st = gmi_factor_solve(s->fac, 2, s->rhs, s->rhs, err);
    if (st != GM_OK)
        return st;
    double m = 0;
    for (size_t v = 0; v < s->nv; v++) {
        if (s->slot[v] < 0)
            continue;
        double x = s->rhs[s->slot[v]], y = s->rhs[s->nfree + (size_t)s->slot[v]];
        m = fmax(m, fmax(fabs(x - s->u[2 * v]), fabs(y - s->u[2 * v + 1])));
        s->u[2 * v] = x, s->u[2 * v + 1] = y;
    }
    *moved = m;
    return GM_OK;
}

/* The side (y up or down) on which the targets keep the mesh's orientation, and the
 * scale (px per mesh unit) they imply: both from the triangles with three targets. */
static void orientation_scale(const solve *s, const double *target, double *flip, double *scale)
{
    size_t pos_n = 0, neg_n = 0, n = 0;
    double *dets = gmi_malloc_array(s->nt ? s->nt : 1, sizeof *dets);
    for (size_t i = 0; i < s->nt; i++) {
        const tri_op *o = &s->ops[i];
        double j[4] = {0};
        int ok = 1;
        for (int a = 0; a < 3; a++) {
            const double *u = target + 2 * o->v[a];
            ok &= isfinite(u[0]) && isfinite(u[1]);
            j[0] += o->gx[a] * u[0], j[1] += o->gy[a] * u[0];
            j[2] += o->gx[a] * u[1], j[3] += o->gy[a] * u[1];
        }
        if (!ok)
            continue;
        double det = j[0] * j[3] - j[1] * j[2];
        pos_n += det > 0, neg_n += det < 0;
        if (dets && det != 0)
            dets[n++] = sqrt(fabs(det));
    }
    *flip = neg_n > pos_n ? -1.0 : 1.0;
    if (!(*scale > 0))
        *scale = dets && n ? gmi_median(dets, n) : 1.0;
    gmi_free(dets);
}

gm_status gm_uv_solve(const gm_mesh *mesh, const double *target, const double *weight,
                      const uint8_t *region, const int64_t *pin_vertex, const double *pin_px,
                      size_t npins, const gm_uv_solve_params *p, double *out,
                      gm_uv_solve_stats *stats, gm_error *err)
{
    memset(stats, 0, sizeof *stats);
    double t0 = gmi_now();
    solve s;
    memset(&s, 0, sizeof s);
    s.nv = gm_mesh_vertex_count(mesh);
    size_t nv1 = s.nv ? s.nv : 1;
    s.slot = gmi_malloc_array(nv1, sizeof *s.slot);
    s.used = gmi_calloc(nv1, 1);
    s.fixed = gmi_calloc(nv1, 1);
    s.u = gmi_malloc_array(nv1, 2 * sizeof *s.u);
    s.wdata = gmi_malloc_array(nv1, sizeof *s.wdata);
    gm_status st = GM_OK;
    if (!s.slot || !s.used || !s.fixed || !s.u || !s.wdata) {
        st = gmi_error_nomem(err, "uv solve");
        goto done;
    }
    for (size_t c = 0; c < npins; c++)
        if (region[pin_vertex[c]])
            s.fixed[pin_vertex[c]] = 1;
    if ((st = collect(&s, mesh, region, weight, err)) != GM_OK)
        goto done;
    double scale = p->scale;
    orientation_scale(&s, target, &s.flip, &scale);
    stats->scale = scale;
    stats->data_weight = p->data_weight;
    stats->scale_range = p->scale_range;
    stats->mirrored = s.flip < 0;
    /* start from the targets; free vertices without one from the mean of the pins */
    double mx = 0, my = 0;
    for (size_t c = 0; c < npins; c++)
        mx += pin_px[2 * c], my += pin_px[2 * c + 1];
    mx = npins ? mx / (double)npins : 0, my = npins ? my / (double)npins : 0;
    for (size_t v = 0; v < s.nv; v++) {
        int t = isfinite(target[2 * v]) && isfinite(target[2 * v + 1]);
        s.u[2 * v] = t ? target[2 * v] : mx;
        s.u[2 * v + 1] = s.flip * (t ? target[2 * v + 1] : my);
    }
    for (size_t c = 0; c < npins; c++) {
        s.u[2 * pin_vertex[c]] = pin_px[2 * c];
        s.u[2 * pin_vertex[c] + 1] = s.flip * pin_px[2 * c + 1];
    }
    if ((st = assemble(&s, weight, p->data_weight, err)) != GM_OK)
        goto done;
    if (s.nfree) {
        s.rhs = gmi_malloc_array(s.nfree, 2 * sizeof *s.rhs);
        if (!s.rhs) {
            st = gmi_error_nomem(err, "uv solve");
            goto done;
        }
    }
    for (int it = 0; s.nfree && it < p->iterations; it++) {
        double moved = 0;
        if ((st = iterate(&s, target, scale, p->scale_range, &moved, err)) != GM_OK)
            goto done;
        stats->iterations = it + 1;
        stats->last_move = moved;
        if (moved < p->tolerance) {
            stats->converged = 1;
            break;
        }
    }
    for (size_t v = 0; v < s.nv; v++) {
        if (!s.used[v]) {
            out[2 * v] = out[2 * v + 1] = GMI_NAN;
            continue;
        }
        out[2 * v] = s.u[2 * v];
        out[2 * v + 1] = s.flip * s.u[2 * v + 1];
        stats->vertices++;
    }
    stats->triangles = s.nt;
done:
    stats->seconds = gmi_now() - t0;
    solve_free(&s);
    return st;
}
