/*
 * Internals of the grid deformation (geomask/grid.h, SPEC section 2 steps 1 and 5), shared by
 * engine/grid_*.c and used directly by the grid tests and bench/bench_deform.c:
 *   grid_operator.c  the smoothness rows, SᵀS + CᵀC assembled by stencil, K·x matrix-free,
 *                    bilinear weights;
 *   grid_order.c     geometric nested dissection of the grid (diagonal separators);
 *   grid_deform.c    gm_grid / gm_deform, the solve with affine split and refinement;
 *   grid_update.c    adding / removing anchors (low-rank correction or CHOLMOD updown);
 *   grid_mg.c        the multigrid hierarchy (Galerkin coarse operators) and its per-anchor-set
 *                    levels; grid_mg_cycle.c the operators, smoother and W-cycle;
 *                    grid_mg_solve.c preconditioned conjugate gradients on them;
 *   grid_pool.c      the worker threads of the multigrid loops.
 */
#ifndef GM_GRID_INTERNAL_H
#define GM_GRID_INTERNAL_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

#include <geomask/grid.h>

#include "core/internal.h"
#include "solver/solver.h"

/* ---- operator (grid_operator.c) ---- */

/* One anchor as it enters the system: its 4 nodes, bilinear weights, the clamped position
 * in node coordinates (node (i, j) at (i, j)), its row weight and target. */
typedef struct gmi_anchor {
    int64_t node[4];
    double c[4];
    double gx, gy;
    double w;
    double t[3];
} gmi_anchor;

/* Bilinear weights of the 4 node centres around pixel position (x, y), clamped to the grid
 * (SPEC section 1, Constraints). Pre: w, h >= 2, x and y finite. */
void gmi_grid_bilinear(int64_t w, int64_t h, double x, double y, gmi_anchor *out);

/* Stored nonzeros of one triangle of the 13-point pattern of a w × h grid. */
int64_t gmi_grid_pattern_nnz(int64_t w, int64_t h);

/* K = SᵀS + Σ w_a² c_a c_aᵀ over the 13-point pattern, lower triangle, in elimination
 * order: column k is node perm[k], pinv its inverse (both NULL: node order). Without
 * anchors, the pattern for the analysis. Ticks `ticker` (may be NULL) from f0 to f1
 * (GM_E_CANCELED). */
gm_status gmi_grid_assemble(int64_t w, int64_t h, const int64_t *perm, const int64_t *pinv,
                            gm_smoothness kind, const gmi_anchor *anchors, size_t n,
                            gmi_ticker *ticker, double f0, double f1, gmi_spmat **out,
                            gm_error *err);

/* y += sign·SᵀS·x for 3 column-major columns of length w·h, matrix-free: S·x row by row,
 * then Sᵀ of it, which keeps the rounding of a near-null-space x at the size of S·x.
 * Pre: x and y do not overlap. */
void gmi_grid_apply_smooth(int64_t w, int64_t h, gm_smoothness kind, double sign, const double *x,
                           double *y);

/* The smoothness part of column (x, y) of K: entry for node (x + dx, y + dy) at
 * acc[(dy + 2)·5 + dx + 2] (zero outside the grid). */
void gmi_grid_smooth_column(int64_t w, int64_t h, gm_smoothness kind, int64_t x, int64_t y,
                            double acc[25]);

/* y += sign · Σ w_a² c_a (c_a·x) over anchors, 3 columns. */
void gmi_grid_apply_anchors(int64_t w, int64_t h, const gmi_anchor *anchors, size_t n, double sign,
                            const double *x, double *y);

/* ---- ordering (grid_order.c) ---- */

/* Default leaf size of the nested dissection (nodes; leaves keep their natural order). */
#define GMI_GRID_ND_LEAF 32

/* Nested dissection of a w × h grid for the 13-point stencil, with diagonal separators two
 * lines wide (see grid_order.c). perm[k] = node eliminated k-th.
 * Pre: w, h >= 1, perm has w·h entries; leaf is raised to 16 at least. */
void gmi_grid_nd_order(int64_t w, int64_t h, int64_t leaf, int64_t *perm);

/* ---- objects (grid_deform.c) ---- */

/* Ordering of the analysis: the geometric nested dissection (default), or CHOLMOD's own,
 * kept to compare against in bench_deform. */
typedef enum gmi_grid_ordering {
    GMI_GRID_ORDER_ND = 0,
    GMI_GRID_ORDER_AMD = 1,
    GMI_GRID_ORDER_METIS = 2
} gmi_grid_ordering;

/* gm_grid_create with a chosen ordering and leaf size (leaf used by ND only), the direct
 * solver's analysis made at once (stats has its figures). */
gm_status gmi_grid_create_ordered(int64_t width, int64_t height, gmi_grid_ordering ordering,
                                  int64_t leaf, gm_grid **out, gm_grid_stats *stats, gm_error *err);

/* How gm_deform_add_anchor / remove_anchor change the factored operator. */
typedef enum gmi_update_mode {
    /* Keep the supernodal factor of the creation-time operator K0 and correct its solves
     * by Woodbury with the (few) rank-one changes since: no conversion, fast solves. */
    GMI_UPDATE_WOODBURY = 0,
    /* CHOLMOD's rank-one update/downdate of the factor (converted to simplicial LDLᵀ on
     * first use). */
    GMI_UPDATE_UPDOWN = 1
} gmi_update_mode;

/* Select the update mode; only before the first add/remove. GM_E_INVALID_ARG after. */
gm_status gmi_deform_set_update_mode(gm_deform *d, gmi_update_mode mode, gm_error *err);

/* ---- deform internals shared by grid_deform.c and grid_update.c ---- */

/* A rank-one correction column of the Woodbury form: sign·u uᵀ with u = w·c. */
typedef struct gmi_corr {
    int64_t node[4];
    double u[4];
    double sign; /* +1 added anchor, -1 removed creation-time anchor */
    double *z;   /* K0⁻¹ u, length w·h (owned) */
} gmi_corr;

/* ---- worker threads (grid_pool.c) ---- */

typedef struct gmi_pool gmi_pool;
/* One chunk [begin, end) of a loop; `worker` in 0 .. threads-1 (for per-thread partials). */
typedef void gmi_pool_fn(void *ctx, int64_t begin, int64_t end, int worker);
/* Start threads - 1 workers (fewer when threads cannot be started; never an error). */
gm_status gmi_pool_create(int threads, gmi_pool **out, gm_error *err);
void gmi_pool_free(gmi_pool *p);
int gmi_pool_threads(const gmi_pool *p);
/* Run fn over [0, n) in one contiguous chunk per thread (the caller runs chunk 0), or
 * entirely on the calling thread when n < serial_below or p is NULL. */
void gmi_pool_run(gmi_pool *p, int64_t n, int64_t serial_below, gmi_pool_fn *fn, void *ctx);

/* ---- multigrid (grid_mg.c, grid_mg_cycle.c, grid_mg_solve.c) ---- */

#define GMI_MG_MAX_LEVELS 40
/* Grids whose sides are both at most this are solved densely (the coarsest level). */
#define GMI_MG_COARSEST 24

/* One level's smoothness operator: a 25-point stencil per node, the same `ref` on every
 * node at least `m` from each border (interior), stored per node only in the border band. */
typedef struct gmi_mg_level {
    int64_t w, h, n;
    int64_t m;
    int full; /* no interior: every node stored */
    double ref[25];
    int nref; /* nonzero entries of ref, as offsets and coefficients */
    int ref_dx[25], ref_dy[25];
    double ref_c[25];
    double *band; /* 25 per band node */
    int64_t nband;
} gmi_mg_level;

/* The per-size, per-smoothness hierarchy (kept in gm_grid; immutable once built). */
typedef struct gmi_mg_hier {
    gm_smoothness kind;
    int nl;
    gmi_mg_level lv[GMI_MG_MAX_LEVELS];
    size_t bytes;
    double seconds;
} gmi_mg_hier;

gm_status gmi_mg_hier_create(int64_t w, int64_t h, gm_smoothness kind, gmi_mg_hier **out,
                             gm_error *err);
void gmi_mg_hier_free(gmi_mg_hier *h);

/* Index of node (i, j) in the band storage, or -1 for an interior node. */
static inline int64_t gmi_mg_band_index(const gmi_mg_level *L, int64_t i, int64_t j)
{
    if (L->full)
        return j * L->w + i;
    const int64_t m = L->m, w = L->w, h = L->h;
    if (j < m)
        return j * w + i;
    if (j >= h - m)
        return m * w + (h - 2 * m) * 2 * m + (j - (h - m)) * w + i;
    if (i < m)
        return m * w + (j - m) * 2 * m + i;
    if (i >= w - m)
        return m * w + (j - m) * 2 * m + m + (i - (w - m));
    return -1;
}

static inline const double *gmi_mg_stencil(const gmi_mg_level *L, int64_t i, int64_t j)
{
    int64_t b = gmi_mg_band_index(L, i, j);
    return b < 0 ? L->ref : L->band + 25 * b;
}

typedef struct gmi_mg gmi_mg;

/* Fine vectors of scratch a solving thread needs beside its levels' (grid_mg_solve.c). */
#define GMI_MG_SCRATCH 4

/* The levels of one anchor set over hierarchy h (retained): anchors merged per cell on
 * every level, Jacobi diagonals, Chebyshev bounds, the coarsest dense factor, and one
 * block with the work vectors of the cycle and the solve's scratch. GM_E_SOLVER when the
 * coarsest system is not positive definite. */
gm_status gmi_mg_create(const gmi_mg_hier *h, const gmi_anchor *anchors, size_t n, gmi_mg **out,
                        gm_error *err);
void gmi_mg_free(gmi_mg *m);
size_t gmi_mg_bytes(const gmi_mg *m);
/* A second set of m's work vectors and scratch, for a thread solving beside m's
 * (grid_mg_solve.c): the same levels, anchors and factor (read only during a solve), its own
 * vectors. Freed by gmi_mg_free, before m. */
gm_status gmi_mg_twin(const gmi_mg *m, gmi_mg **out, gm_error *err);

typedef struct gmi_mg_result {
    int iterations;     /* max over the columns */
    double residual[3]; /* ‖b − K x‖ per column */
    int converged;
    int threads; /* that solved: side by side the caller's and its helpers, else the pool's */
} gmi_mg_result;

/*
 * Solve K x = b for 3 column-major columns (length w·h each). x holds the start on entry
 * when `warm`, else it is made by a full multigrid pass. Stops per column once an
 * iteration changes no entry by more than tol (world units), or after max_iter. Ticks
 * `tk` from f0 to f1 between iterations (GM_E_CANCELED).
 */
gm_status gmi_mg_solve(gmi_mg *m, const double *b, double *x, int warm, double tol, int max_iter,
                       int threads, gmi_ticker *tk, double f0, double f1, gmi_mg_result *res,
                       gm_error *err);

/* ---- the cycle (grid_mg_cycle.c), used by grid_mg_solve.c ---- */

/* The per-anchor-set part of a level (grid_mg.c fills it). */
typedef struct gmi_mg_block {
    int64_t node; /* lower-left node of the cell; the 4 are node, +1, +w, +w+1 */
    double a[10]; /* symmetric 4 × 4 Σ u uᵀ: (0,0) (0,1) (0,2) (0,3) (1,1) (1,2) (1,3) (2,2)
                     (2,3) (3,3) */
} gmi_mg_block;

typedef struct gmi_mg_lv {
    const gmi_mg_level *op;
    gmi_mg_block *blk;
    size_t nblk;
    double *dinv;
    double lmax;
    double *b, *x, *r, *d, *t, *e, *r2; /* work (level 0: only r, d, t) */
} gmi_mg_lv;

struct gmi_mg {
    const gmi_mg_hier *h;
    int nl;
    gmi_mg_lv lv[GMI_MG_MAX_LEVELS];
    double *chol; /* coarsest level, dense lower Cholesky factor, row-major */
    int64_t nd;
    int64_t band;   /* its lower bandwidth: entries further from the diagonal are zero */
    gmi_pool *pool; /* during a solve */
    size_t bytes;
    double *block;         /* every level's work vectors, then the scratch */
    double *scratch;       /* GMI_MG_SCRATCH fine vectors for the conjugate gradients */
    const gmi_mg *twin_of; /* a twin (gmi_mg_twin): owns its work vectors only */
};

/* y = A x, or y = b − A x when b != NULL, on level l (stencil + anchor blocks). */
void gmi_mg_apply(gmi_mg *m, int l, const double *x, const double *b, double *y);
/* One W-cycle for A_l x = b on level l (x is overwritten). */
void gmi_mg_cycle(gmi_mg *m, int l, const double *b, double *x);
/* x_fine (+)= P x_coarse, and b_coarse = Pᵀ r_fine, between levels l and l + 1. */
void gmi_mg_prolong(gmi_mg *m, int l, const double *xc, double *xf, int add);
void gmi_mg_restrict(gmi_mg *m, int l, const double *rf, double *bc);
/* The coarsest level's dense solve. */
void gmi_mg_dense_solve(const gmi_mg *m, const double *b, double *x);

struct gm_grid {
    int64_t w, h;
    /* built on first use, under mu (see grid.h) */
    pthread_mutex_t mu;
    int64_t *perm;     /* elimination order: perm[k] is the node of factor column k */
    int64_t *pinv;     /* its inverse */
    gmi_symbolic *sym; /* of K in elimination order (natural for CHOLMOD) */
    gmi_grid_ordering ordering;
    int64_t leaf;
    gmi_mg_hier *mg[2]; /* per smoothness kind */
    gm_grid_stats stats;
};

/* Make the direct solver's analysis (once); *seconds receives the time this call spent. */
gm_status gmi_grid_need_direct(const gm_grid *grid, double *seconds, gm_error *err);
/* The multigrid hierarchy of `kind` (made once). */
gm_status gmi_grid_need_mg(const gm_grid *grid, gm_smoothness kind, const gmi_mg_hier **out,
                           double *seconds, gm_error *err);

struct gm_deform {
    const gm_grid *grid; /* retained */
    gm_smoothness kind;
    gm_solver solver; /* direct or multigrid */
    double tolerance_px;
    int threads;
    int solved_on; /* threads the last multigrid solve ran on (gmi_mg_result.threads) */
    gmi_mg *mg;    /* multigrid levels of the current anchors; NULL: remade at the solve */
    double setup;  /* per-size seconds spent at creation */
    gm_stage stage;
    gmi_anchor *anchors; /* current anchors, in the order of grid.h */
    int *corr_of;        /* per anchor: its correction column, or -1 when in K0 */
    size_t n, cap;
    gmi_factor *factor; /* of K0 (Woodbury) or of the current operator (updown) */
    gmi_update_mode mode;
    int updated;    /* an add/remove happened (mode is fixed from then on) */
    gmi_corr *corr; /* Woodbury corrections */
    size_t ncorr, corr_cap;
    gm_deform_stats stats;
};

/* Apply the inverse of the current operator to 3 columns in node order, in place (factor
 * solve plus the Woodbury correction); `work` holds 3·w·h doubles of scratch. */
gm_status gmi_deform_inverse(gm_deform *d, double *x, double *work, gm_error *err);

/* Check an anchor given by the caller and convert it. `index` names it in messages. */
gm_status gmi_deform_anchor_in(const gm_grid *grid, const gm_grid_anchor *a, size_t index,
                               gmi_anchor *out, gm_error *err);

/* GM_E_INVALID_ARG unless the anchors (skipping `skip`, or none when skip >= n) are at
 * least 3 and not all collinear. */
gm_status gmi_deform_check_spread(const gmi_anchor *anchors, size_t n, size_t skip, gm_error *err);

/* Reassemble and refactor the current anchors into K0, dropping all corrections. */
gm_status gmi_deform_refactor(gm_deform *d, gm_error *err);

/* Free the Woodbury corrections. */
void gmi_deform_clear_corr(gm_deform *d);

#endif
