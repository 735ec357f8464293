/*
 * The multigrid hierarchy of the deformation system K = SᵀS + CᵀW²C (SPEC section 2, steps
 * 1 and 5; the solver "multigrid" of geomask/grid.h).
 *
 * Levels: vertex-based coarsening by 2 (coarse node I is fine node 2I, W_c = ⌊W/2⌋ + 1, so
 * an even grid's coarse grid reaches half a cell beyond it), bilinear prolongation P,
 * restriction Pᵀ, down to a grid of at most GMI_MG_COARSEST on each side, which is solved
 * densely. The smoothness part of every coarse operator is Galerkin's PᵀA_fP: it keeps the
 * null space of the thin-plate energy (the affine maps, which P reproduces exactly), which
 * is what makes the nearly singular system (26 anchors on 10⁶ nodes: κ ~ N²) solvable by
 * multigrid at all. A rediscretised coarse operator would not see the fine grid's borders.
 * Each PᵀAP entry is computed directly as Σ P_iI A_ij P_jK over the 3 × 3 fine rows i of a
 * coarse node (≈ 900 flops per node), and only for the nodes near a border: the stencil is
 * the same everywhere else (its rows i are all interior), with margin m_c = ⌈(m_f + 2) / 2⌉
 * (2 on every level, as on the fine grid where the 13-point stencil of either operator is
 * constant from two nodes in). The hierarchy depends on W × H and the smoothness kind only
 * and is kept in the gm_grid.
 *
 * Anchors, per anchor set (gmi_mg_create): an anchor row w·c at fine position g becomes the
 * bilinear row at g / 2^l on level l exactly (a coarse piecewise-bilinear function is
 * bilinear on every fine cell, so c·P x_c interpolates x_c at g/2); its term uuᵀ is merged
 * with the others of the same cell into one 4 × 4 block, so that the coarse levels, visited
 * 2^l times per W-cycle, cost nodes, not anchors. The smoother's Jacobi diagonal includes
 * the blocks; its bound λmax(D⁻¹A) is Gershgorin's (tight for the thin-plate stencil:
 * 64/20 on the fine grid).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "grid/grid_internal.h"

/* ------------------------------------------------------------------ hierarchy */

static void level_dims(gmi_mg_level *L, int64_t w, int64_t h, int64_t m)
{
    L->w = w;
    L->h = h;
    L->n = w * h;
    L->m = m;
    L->full = 2 * m + 1 > w || 2 * m + 1 > h;
    L->nband = L->full ? L->n : 2 * m * w + (h - 2 * m) * 2 * m;
}

static void finish_ref(gmi_mg_level *L)
{
    L->nref = 0;
    for (int k = 0; k < 25; k++) {
        if (L->ref[k] == 0.0)
            continue;
        L->ref_dx[L->nref] = k % 5 - 2;
        L->ref_dy[L->nref] = k / 5 - 2;
        L->ref_c[L->nref] = L->ref[k];
        L->nref++;
    }
}

/* Bilinear prolongation weight of coarse coordinate I for fine coordinate i. */
static inline double pw(int64_t i, int64_t I)
{
    int64_t d = i - 2 * I;
    return d == 0 ? 1.0 : (d == 1 || d == -1) ? 0.5 : 0.0;
}

/* Row of PᵀA_fP at coarse node (I, J): acc[(dy + 2)·5 + dx + 2] for node (I + dx, J + dy). */
static void galerkin_row(const gmi_mg_level *F, const gmi_mg_level *C, int64_t I, int64_t J,
                         double acc[25])
{
    memset(acc, 0, 25 * sizeof *acc);
    for (int64_t iy = 2 * J - 1; iy <= 2 * J + 1; iy++) {
        if (iy < 0 || iy >= F->h)
            continue;
        for (int64_t ix = 2 * I - 1; ix <= 2 * I + 1; ix++) {
            if (ix < 0 || ix >= F->w)
                continue;
            double wi = pw(ix, I) * pw(iy, J);
            const double *row = gmi_mg_stencil(F, ix, iy);
            for (int k = 0; k < 25; k++) {
                if (row[k] == 0.0)
                    continue;
                int64_t jx = ix + k % 5 - 2, jy = iy + k / 5 - 2;
                double a = wi * row[k];
                int64_t kx0 = jx >> 1, kx1 = (jx + 1) >> 1, ky0 = jy >> 1, ky1 = (jy + 1) >> 1;
                double wx = kx0 == kx1 ? 1.0 : 0.5, wy = ky0 == ky1 ? 1.0 : 0.5;
                for (int64_t ky = ky0; ky <= ky1; ky++)
                    for (int64_t kx = kx0; kx <= kx1; kx++)
                        if (kx < C->w && ky < C->h)
                            acc[(ky - J + 2) * 5 + (kx - I + 2)] += a * wx * wy;
            }
        }
    }
}

static gm_status level_alloc(gmi_mg_level *L, gm_error *err)
{
    L->band = gmi_malloc_array((size_t)L->nband, 25 * sizeof *L->band);
    return L->band ? GM_OK : gmi_error_nomem(err, "multigrid levels");
}

/* Fill the band (and ref) of level L by fn(i, j, acc). */
typedef struct fill_ctx {
    gmi_mg_level *L;
    const gmi_mg_level *F; /* Galerkin: the finer level; NULL on the fine level */
    int64_t w, h;
    gm_smoothness kind;
} fill_ctx;

static void fill_node(const fill_ctx *c, int64_t i, int64_t j, double *acc)
{
    if (c->F)
        galerkin_row(c->F, c->L, i, j, acc);
    else
        gmi_grid_smooth_column(c->w, c->h, c->kind, i, j, acc);
}

static void fill_level(const fill_ctx *c)
{
    gmi_mg_level *L = c->L;
    if (!L->full) {
        fill_node(c, L->m, L->m, L->ref);
        finish_ref(L);
    }
    for (int64_t j = 0; j < L->h; j++) {
        int middle = !L->full && j >= L->m && j < L->h - L->m;
        for (int64_t i = 0; i < L->w; i++) {
            if (middle && i == L->m)
                i = L->w - L->m; /* skip the interior of the row */
            fill_node(c, i, j, L->band + 25 * gmi_mg_band_index(L, i, j));
        }
    }
}

void gmi_mg_hier_free(gmi_mg_hier *h)
{
    if (!h)
        return;
    for (int l = 0; l < h->nl; l++)
        gmi_free(h->lv[l].band);
    gmi_free(h);
}

gm_status gmi_mg_hier_create(int64_t w, int64_t h, gm_smoothness kind, gmi_mg_hier **out,
                             gm_error *err)
{
    *out = NULL;
    double t0 = gmi_now();
    gmi_mg_hier *H = gmi_calloc(1, sizeof *H);
    if (!H)
        return gmi_error_nomem(err, "multigrid levels");
    H->kind = kind;
    int64_t lw = w, lh = h, m = 2;
    for (;;) {
        gmi_mg_level *L = &H->lv[H->nl];
        level_dims(L, lw, lh, m);
        gm_status st = level_alloc(L, err);
        if (st != GM_OK) {
            gmi_mg_hier_free(H);
            return st;
        }
        H->nl++;
        fill_ctx c = {L, H->nl > 1 ? &H->lv[H->nl - 2] : NULL, w, h, kind};
        fill_level(&c);
        H->bytes += (size_t)L->nband * 25 * sizeof *L->band;
        if ((lw <= GMI_MG_COARSEST && lh <= GMI_MG_COARSEST) || H->nl == GMI_MG_MAX_LEVELS)
            break;
        lw = lw / 2 + 1;
        lh = lh / 2 + 1;
        m = (m + 3) / 2;
    }
    H->bytes += sizeof *H;
    H->seconds = gmi_now() - t0;
    *out = H;
    return GM_OK;
}

/* ------------------------------------------------------------------ one anchor set */

typedef struct cell_term {
    int64_t cell;
    double u[4];
} cell_term;

/* Where anchor a sits on a level (its cell, s = 2^-l of the fine coordinates) and its four
 * bilinear weights. */
static int64_t anchor_cell(const gmi_mg_level *L, double s, const gmi_anchor *a, double u[4])
{
    double gx = a->gx * s, gy = a->gy * s;
    int64_t i0 = (int64_t)floor(gx), j0 = (int64_t)floor(gy);
    i0 = i0 > L->w - 2 ? L->w - 2 : i0 < 0 ? 0 : i0;
    j0 = j0 > L->h - 2 ? L->h - 2 : j0 < 0 ? 0 : j0;
    double fx = gx - (double)i0, fy = gy - (double)j0;
    u[0] = a->w * (1.0 - fx) * (1.0 - fy);
    u[1] = a->w * fx * (1.0 - fy);
    u[2] = a->w * (1.0 - fx) * fy;
    u[3] = a->w * fx * fy;
    return j0 * L->w + i0;
}

/*
 * The anchors at level l's positions, merged per cell. They are grouped by a counting sort,
 * which keeps the caller's order within a cell (as the stable merge sort it replaced did, so
 * each block sums its anchors in the same order): sorting 33K anchors by comparison on each
 * of six levels was about a fifth of making the levels (bench_table1 igea262k, a moved pin's
 * final deformation: 0.021-0.028 s, 0.017-0.024 s with the counting sort). Each anchor's
 * cell is found twice, to count and to place, rather than stored (a few floor()s against
 * 16 bytes per anchor). `tmp` has room for n terms, `count` for the finest level's nodes + 1.
 */
static gm_status level_blocks(gmi_mg_lv *lv, int l, const gmi_anchor *an, size_t n, cell_term *tmp,
                              size_t *count, gm_error *err)
{
    const gmi_mg_level *L = lv->op;
    const double s = ldexp(1.0, -l);
    const size_t ncell = (size_t)(L->w * L->h);
    double u[4];
    memset(count, 0, (ncell + 1) * sizeof *count);
    for (size_t a = 0; a < n; a++)
        count[anchor_cell(L, s, &an[a], u) + 1]++;
    size_t cells = 0;
    for (size_t c = 0; c < ncell; c++) {
        cells += count[c + 1] > 0;
        count[c + 1] += count[c];
    }
    for (size_t a = 0; a < n; a++) {
        int64_t c = anchor_cell(L, s, &an[a], u);
        cell_term *t = &tmp[count[c]++];
        t->cell = c;
        memcpy(t->u, u, sizeof u);
    }
    lv->blk = gmi_calloc(cells ? cells : 1, sizeof *lv->blk);
    if (!lv->blk)
        return gmi_error_nomem(err, "multigrid anchors");
    size_t b = 0;
    for (size_t a = 0; a < n; a++) {
        if (a > 0 && tmp[a].cell != tmp[a - 1].cell)
            b++;
        gmi_mg_block *k = &lv->blk[b];
        k->node = tmp[a].cell;
        const double *v = tmp[a].u;
        int e = 0;
        for (int p = 0; p < 4; p++)
            for (int q = p; q < 4; q++)
                k->a[e++] += v[p] * v[q];
    }
    lv->nblk = cells;
    return GM_OK;
}

/* Entry (p, q) of a block. */
static inline double blk_at(const gmi_mg_block *k, int p, int q)
{
    static const int at[4][4] = {{0, 1, 2, 3}, {1, 4, 5, 6}, {2, 5, 7, 8}, {3, 6, 8, 9}};
    return k->a[at[p][q]];
}

static inline int64_t blk_node(const gmi_mg_block *k, int64_t w, int p)
{
    return k->node + (p & 1) + (p >> 1) * w;
}

/* The Jacobi diagonal (inverted) and Gershgorin's bound on λmax(D⁻¹A). `abs` is scratch of
 * n doubles. */
static void level_diag(gmi_mg_lv *lv, double *abs)
{
    const gmi_mg_level *L = lv->op;
    const int64_t w = L->w;
    double rd = L->ref[12], ra = 0.0;
    for (int k = 0; k < 25; k++)
        ra += fabs(L->ref[k]);
    for (int64_t j = 0; j < L->h; j++)
        for (int64_t i = 0; i < w; i++) {
            const double *s = gmi_mg_stencil(L, i, j);
            double a = 0.0;
            if (s != L->ref)
                for (int k = 0; k < 25; k++)
                    a += fabs(s[k]);
            lv->dinv[j * w + i] = s == L->ref ? rd : s[12];
            abs[j * w + i] = s == L->ref ? ra : a;
        }
    for (size_t b = 0; b < lv->nblk; b++) {
        const gmi_mg_block *k = &lv->blk[b];
        for (int p = 0; p < 4; p++) {
            int64_t q = blk_node(k, w, p);
            lv->dinv[q] += blk_at(k, p, p);
            for (int r = 0; r < 4; r++)
                abs[q] += fabs(blk_at(k, p, r));
        }
    }
    double lmax = 0.0;
    for (int64_t q = 0; q < L->n; q++) {
        double d = lv->dinv[q];
        /* a node no row touches (cannot happen for >= 3x3 grids) is left alone */
        lv->dinv[q] = d > 0.0 ? 1.0 / d : 0.0;
        if (d > 0.0)
            lmax = GMI_MAX(lmax, abs[q] / d);
    }
    lv->lmax = lmax;
}

/* The coarsest level densely, then its Cholesky factor in place. */
static gm_status coarsest_factor(gmi_mg *m, gm_error *err)
{
    const gmi_mg_lv *lv = &m->lv[m->nl - 1];
    const gmi_mg_level *L = lv->op;
    const int64_t n = L->n, w = L->w;
    double *A = gmi_calloc((size_t)(n * n), sizeof *A);
    if (!A)
        return gmi_error_nomem(err, "multigrid coarsest level");
    for (int64_t j = 0; j < L->h; j++)
        for (int64_t i = 0; i < w; i++) {
            const double *s = gmi_mg_stencil(L, i, j);
            for (int k = 0; k < 25; k++) {
                int64_t x = i + k % 5 - 2, y = j + k / 5 - 2;
                if (s[k] != 0.0 && x >= 0 && y >= 0 && x < w && y < L->h)
                    A[(j * w + i) * n + y * w + x] += s[k];
            }
        }
    for (size_t b = 0; b < lv->nblk; b++)
        for (int p = 0; p < 4; p++)
            for (int q = 0; q < 4; q++)
                A[blk_node(&lv->blk[b], w, p) * n + blk_node(&lv->blk[b], w, q)] +=
                    blk_at(&lv->blk[b], p, q);
    /* symmetrise the rounding of the two triangles, then factor A = L Lᵀ (lower, in place) */
    double dmax = 0.0;
    for (int64_t i = 0; i < n; i++) {
        dmax = GMI_MAX(dmax, A[i * n + i]);
        for (int64_t k = 0; k < i; k++)
            A[i * n + k] = A[k * n + i] = 0.5 * (A[i * n + k] + A[k * n + i]);
    }
    /* The matrix is banded: a 5 × 5 stencil couples nodes at most 2w + 2 apart in row-major
     * order, an anchor's cell w + 1. Its factor has the same band (the products outside
     * it are exact zeros), so the loops skip them: the same bits, w/n of the work. */
    const int64_t bw = 2 * w + 2;
    for (int64_t j = 0; j < n; j++) {
        const int64_t k0 = j > bw ? j - bw : 0;
        double s = A[j * n + j];
        for (int64_t k = k0; k < j; k++)
            s -= A[j * n + k] * A[j * n + k];
        if (!(s > 1e-15 * dmax)) {
            gmi_free(A);
            return gmi_error(err, GM_E_SOLVER,
                             "multigrid: the coarsest system is not positive definite");
        }
        double d = sqrt(s);
        A[j * n + j] = d;
        for (int64_t i = j + 1; i < n && i <= j + bw; i++) {
            double t = A[i * n + j];
            for (int64_t k = i > bw ? i - bw : 0; k < j; k++)
                t -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = t / d;
        }
    }
    m->chol = A;
    m->nd = n;
    m->band = bw;
    m->bytes += (size_t)(n * n) * sizeof *A;
    return GM_OK;
}

void gmi_mg_dense_solve(const gmi_mg *m, const double *b, double *x)
{
    const int64_t n = m->nd, bw = m->band;
    const double *A = m->chol;
    for (int64_t i = 0; i < n; i++) {
        double s = b[i];
        for (int64_t k = i > bw ? i - bw : 0; k < i; k++)
            s -= A[i * n + k] * x[k];
        x[i] = s / A[i * n + i];
    }
    for (int64_t i = n - 1; i >= 0; i--) {
        double s = x[i];
        for (int64_t k = i + 1; k < n && k <= i + bw; k++)
            s -= A[k * n + i] * x[k];
        x[i] = s / A[i * n + i];
    }
}

void gmi_mg_free(gmi_mg *m)
{
    if (!m)
        return;
    for (int l = 0; l < m->nl; l++) {
        gmi_mg_lv *lv = &m->lv[l];
        if (!m->twin_of) {
            gmi_free(lv->blk);
            gmi_free(lv->dinv);
        }
    }
    gmi_free(m->block);
    if (!m->twin_of)
        gmi_free(m->chol);
    gmi_free(m);
}

size_t gmi_mg_bytes(const gmi_mg *m)
{
    return m ? m->bytes : 0;
}

/* Work vectors, every level's in one block with the solve's scratch (GMI_MG_SCRATCH fine
 * vectors) at its end: level 0 needs r, d, t (b and x are the caller's), coarser levels all
 * 7. One block is large enough for the huge-page hint (core/alloc.c) where a level's alone
 * was not: on 257² nodes the vectors in 4 KiB pages took 1,100-1,300 faults per solve and
 * thread, several milliseconds, where the block takes 0-830 (getrusage; bench_table1
 * igea262k, its solves in one process: the first two 700-830, the later 0-310). */
static gm_status work_block(gmi_mg *m, gm_error *err)
{
    size_t len = GMI_MG_SCRATCH * (size_t)m->lv[0].op->n;
    for (int l = 0; l < m->nl; l++)
        len += (l == 0 ? 3 : 7) * (size_t)m->lv[l].op->n;
    double *v = gmi_malloc_array(len, sizeof *v);
    if (!v)
        return gmi_error_nomem(err, "multigrid work vectors");
    m->block = v;
    for (int l = 0; l < m->nl; l++) {
        gmi_mg_lv *lv = &m->lv[l];
        const size_t n = (size_t)lv->op->n;
        lv->r = v;
        lv->d = v + n;
        lv->t = v + 2 * n;
        if (l > 0) {
            lv->b = v + 3 * n;
            lv->x = v + 4 * n;
            lv->e = v + 5 * n;
            lv->r2 = v + 6 * n;
        }
        v += (l == 0 ? 3 : 7) * n;
    }
    m->scratch = v;
    m->bytes += len * sizeof *v;
    return GM_OK;
}

gm_status gmi_mg_twin(const gmi_mg *m, gmi_mg **out, gm_error *err)
{
    *out = NULL;
    gmi_mg *t = gmi_malloc_array(1, sizeof *t);
    if (!t)
        return gmi_error_nomem(err, "multigrid work vectors");
    *t = *m;
    t->twin_of = m;
    t->pool = NULL;
    t->block = NULL;
    t->bytes = sizeof *t;
    gm_status st = work_block(t, err);
    if (st != GM_OK) {
        gmi_mg_free(t);
        return st;
    }
    *out = t;
    return GM_OK;
}

gm_status gmi_mg_create(const gmi_mg_hier *h, const gmi_anchor *anchors, size_t n, gmi_mg **out,
                        gm_error *err)
{
    *out = NULL;
    gmi_mg *m = gmi_calloc(1, sizeof *m);
    cell_term *tmp = gmi_malloc_array(n ? n : 1, sizeof *tmp);
    size_t *count = gmi_malloc_array((size_t)h->lv[0].n + 1, sizeof *count);
    if (!m || !tmp || !count) {
        gmi_free(m);
        gmi_free(tmp);
        gmi_free(count);
        return gmi_error_nomem(err, "multigrid anchors");
    }
    m->h = h;
    m->nl = h->nl;
    gm_status st = GM_OK;
    for (int l = 0; l < h->nl && st == GM_OK; l++) {
        gmi_mg_lv *lv = &m->lv[l];
        lv->op = &h->lv[l];
        const size_t nn = (size_t)lv->op->n;
        if ((st = level_blocks(lv, l, anchors, n, tmp, count, err)) != GM_OK)
            break;
        lv->dinv = gmi_malloc_array(nn, sizeof *lv->dinv);
        if (!lv->dinv) {
            st = gmi_error_nomem(err, "multigrid levels");
            break;
        }
        m->bytes += lv->nblk * sizeof *lv->blk + nn * sizeof *lv->dinv;
    }
    gmi_free(tmp);
    gmi_free(count);
    if (st == GM_OK && (st = work_block(m, err)) == GM_OK)
        for (int l = 0; l < m->nl; l++)
            level_diag(&m->lv[l], m->lv[l].r); /* r is free scratch until the first cycle */
    if (st == GM_OK)
        st = coarsest_factor(m, err);
    if (st != GM_OK) {
        gmi_mg_free(m);
        return st;
    }
    m->bytes += sizeof *m;
    *out = m;
    return GM_OK;
}
