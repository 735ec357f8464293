/*
 * Deformation of the image grid (SPEC section 2, steps 1 and 5).
 *
 * The image is a W × H grid of nodes, node (i, j) at the centre (i + 0.5, j + 0.5) of pixel
 * (i, j), node index j·W + i. A deformation solves, in the least-squares sense,
 *     S P = 0  (smoothness rows)   together with   w_a (c_a · P) = w_a t_a  (anchors),
 * i.e. (SᵀS + Σ w_a² c_a c_aᵀ) P = Σ w_a² c_a t_aᵀ, one SPD system with three right-hand
 * sides (x, y, z). c_a holds the bilinear weights of the 4 node centres around the anchor's
 * pixel position.
 *
 * Two objects, split by what can be reused:
 *   gm_grid    per grid size: what a solver can keep across anchor sets. For the direct
 *              solver the symbolic analysis (a geometric nested-dissection ordering of the
 *              grid, then CHOLMOD's supernodal analysis; it depends only on W × H — both
 *              smoothness operators and every anchor set share one sparsity pattern); for
 *              multigrid the hierarchy of coarse smoothness operators of each smoothness
 *              kind. Each is built on first use and kept; one gm_grid may serve several
 *              threads at once.
 *   gm_deform  one anchor set: the numeric factorization and its solution (direct), or the
 *              anchors on every level, the smoothers and the coarsest factor (multigrid).
 *              Anchors can be added or removed afterwards. Direct: by rank-one corrections
 *              instead of a new factorization: each change is a rank-one term applied
 *              through the Woodbury identity on the unchanged supernodal factor (measured
 *              cheaper than CHOLMOD's update/downdate, whose supernodal → simplicial
 *              conversion costs 0.9 s and +230 MiB at 512²); after 32 changes the current
 *              anchor set is refactored numerically on the kept analysis. Multigrid: the
 *              levels' anchors are remade at the next solve (cheap).
 * The solve is organised for accuracy (SᵀS with few anchors is nearly singular): it solves
 * for the displacement from the best affine fit of the anchors and applies iterative
 * refinement until the normal-equation residual stops improving; the residual is reported.
 */
#ifndef GM_GRID_H
#define GM_GRID_H

#include <stddef.h>
#include <stdint.h>

#include "progress.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gm_smoothness {
    GM_SMOOTHNESS_THIN_PLATE = 0, /* ¼·(P_xx, P_yy, √2·P_xy): null space = affine maps */
    GM_SMOOTHNESS_PAPER = 1       /* the paper's L = I − D⁻¹A on the 4-neighbour grid */
} gm_smoothness;

/* "thin_plate" / "paper". */
const char *gm_smoothness_name(gm_smoothness s);
/* Parse a name; returns 0 on success, -1 for an unknown name. */
int gm_smoothness_parse(const char *name, gm_smoothness *out);

/*
 * Which solver runs a deformation (params.solver, SPEC section 1):
 *   direct     CHOLMOD's supernodal Cholesky factorization with iterative refinement:
 *              exact to rounding, the reference; its factor grows as N log N (6 GiB at
 *              2048²), so it stops at a few megapixels;
 *   multigrid  preconditioned conjugate gradients with a geometric multigrid W-cycle
 *              (Galerkin coarse operators, Chebyshev–Jacobi smoothing, grid_mg*.c): O(N)
 *              time and memory, stopped when the solution changes by less than
 *              GM_MULTIGRID_TOLERANCE_PX pixels in an iteration; warm-startable;
 *   auto       multigrid, except direct on grids below GM_AUTO_DIRECT_NODES nodes (where
 *              the factorization costs next to nothing).
 */
typedef enum gm_solver {
    GM_SOLVER_AUTO = 0,
    GM_SOLVER_DIRECT = 1,
    GM_SOLVER_MULTIGRID = 2
} gm_solver;

/* "auto" / "direct" / "multigrid". */
const char *gm_solver_name(gm_solver s);
/* Parse a name; returns 0 on success, -1 for an unknown name. */
int gm_solver_parse(const char *name, gm_solver *out);

/* Multigrid stops once an iteration moves no node by more than this many pixels (a pixel
 * measured on the anchors' affine fit, in world units per node). */
#define GM_MULTIGRID_TOLERANCE_PX 1e-3
/* Multigrid solves the three coordinates side by side, one thread each (up to three), on
 * grids of up to this many nodes, and one after another with every thread in each above it
 * (grid_mg_solve.c). */
#define GM_MULTIGRID_SIDE_BY_SIDE_NODES (1 << 20)
/* auto picks the direct solver below this many grid nodes. */
#define GM_AUTO_DIRECT_NODES 4096

typedef struct gm_grid gm_grid;

typedef struct gm_grid_stats {
    double analyse_seconds;   /* ordering + symbolic analysis (direct solver) */
    double nnz_l;             /* nonzeros of the Cholesky factor */
    double flops;             /* flops of one numeric factorization */
    double multigrid_seconds; /* building the multigrid hierarchies */
    size_t bytes;             /* memory held by the gm_grid */
} gm_grid_stats;

/*
 * A width × height grid (both >= 3). GM_E_INVALID_ARG for smaller grids, GM_E_LIMIT when
 * the grid would not be addressable, GM_E_NOMEM. The per-size state of each solver is made
 * by the first deformation that needs it and kept (under a lock: a grid may still be shared
 * by threads): the direct solver's ordering and symbolic analysis, the multigrid
 * hierarchy of each smoothness operator. `stats` receives what exists at creation (only
 * bytes); gm_grid_stats_get tells what has been built since.
 */
gm_status gm_grid_create(int64_t width, int64_t height, gm_grid **out, gm_grid_stats *stats,
                         gm_error *err);
void gm_grid_free(gm_grid *grid);
int64_t gm_grid_width(const gm_grid *grid);
int64_t gm_grid_height(const gm_grid *grid);
/* Bytes held now (grows as solvers' per-size state is built). */
size_t gm_grid_bytes(const gm_grid *grid);
/* The figures of what the grid holds now. */
void gm_grid_stats_get(const gm_grid *grid, gm_grid_stats *stats);
/* The solver `requested` resolves to on this grid (auto: see gm_solver). */
gm_solver gm_grid_pick_solver(const gm_grid *grid, gm_solver requested);

/* A soft positional constraint: pull the surface point at pixel position (x, y) towards
 * `target` with row weight `weight` (> 0; it enters the normal equations squared). */
typedef struct gm_grid_anchor {
    double x, y;
    double target[3];
    double weight;
} gm_grid_anchor;

typedef struct gm_deform gm_deform;

typedef struct gm_deform_stats {
    gm_solver solver;        /* the solver that ran: direct or multigrid */
    double setup_seconds;    /* per-size state built by this deformation (0: kept) */
    double assemble_seconds; /* building SᵀS + CᵀC (direct) or the levels' anchors (multigrid) */
    double factor_seconds;   /* numeric factorization (or updates); multigrid: 0 */
    double solve_seconds;    /* solves, refinement included */
    int refinement_steps;    /* direct: iterative-refinement steps taken */
    int iterations;          /* multigrid: conjugate-gradient iterations (max over x, y, z) */
    int warm_start;          /* multigrid: started from a given surface */
    double residual;   /* ‖b − A·P‖ / ‖b‖ of the normal equations, max over x, y, z */
    double anchor_rms; /* RMS distance of the anchored points to their targets */
    int grid_step;     /* the pipeline's grid step (1: every node; see "Grid steps") */
    double upsample_seconds; /* interpolating the stepped solve to every node */
} gm_deform_stats;

/*
 * Assemble and factor the system for `anchors` (n >= 3, not all collinear in the image;
 * GM_E_INVALID_ARG otherwise). The grid is retained (it must outlive the deform); the
 * anchors are copied. Reports progress on `stage` (deform_initial or deform_final).
 * GM_E_SOLVER if the system is not positive definite, GM_E_CANCELED, GM_E_NOMEM.
 */
gm_status gm_deform_create(const gm_grid *grid, gm_smoothness smoothness,
                           const gm_grid_anchor *anchors, size_t n, gm_stage stage,
                           const gm_progress *progress, gm_deform **out, gm_error *err);

/* The choices of gm_deform_create_ex; gm_deform_options_init gives the defaults. */
typedef struct gm_deform_options {
    gm_smoothness smoothness; /* [thin_plate] */
    gm_solver solver;         /* [auto] */
    double tolerance_px;      /* multigrid stopping test [GM_MULTIGRID_TOLERANCE_PX] */
    int threads;              /* multigrid worker threads [0 = online cores] */
} gm_deform_options;

void gm_deform_options_init(gm_deform_options *o);

/* gm_deform_create with the solver chosen (the direct solver factors here, multigrid only
 * prepares its levels). */
gm_status gm_deform_create_ex(const gm_grid *grid, const gm_deform_options *opt,
                              const gm_grid_anchor *anchors, size_t n, gm_stage stage,
                              const gm_progress *progress, gm_deform **out, gm_error *err);
void gm_deform_free(gm_deform *d);
/* The solver this deformation uses (direct or multigrid). */
gm_solver gm_deform_solver(const gm_deform *d);

/* Solve for the node positions: xyz receives 3 doubles per node, node j·W + i. */
gm_status gm_deform_solve(gm_deform *d, double *xyz, gm_deform_stats *stats,
                          const gm_progress *progress, gm_error *err);
/* The same, starting from the surface xyz holds on entry (e.g. the previous solution when
 * a few anchors moved): multigrid then needs a few iterations instead of a full start. The
 * direct solver ignores the start. */
gm_status gm_deform_solve_from(gm_deform *d, double *xyz, gm_deform_stats *stats,
                               const gm_progress *progress, gm_error *err);

/* Add one anchor by a rank-one correction (no refactorization; see above). */
gm_status gm_deform_add_anchor(gm_deform *d, const gm_grid_anchor *anchor, gm_error *err);
/* Remove anchor `index` (order of creation, then of additions; later indices shift down)
 * by a rank-one correction. GM_E_INVALID_ARG when fewer than 3 anchors would remain. */
gm_status gm_deform_remove_anchor(gm_deform *d, size_t index, gm_error *err);
size_t gm_deform_anchor_count(const gm_deform *d);
/* Statistics of the last create/update/solve. */
const gm_deform_stats *gm_deform_last_stats(const gm_deform *d);

/*
 * Grid steps (grid_step.c): a deformation solved on every step-th node and interpolated.
 * The coarse lattice has gm_grid_step_extent(W, step) × gm_grid_step_extent(H, step)
 * nodes, coarse node (I, J) on fine node (I·step, J·step); its anchors are the fine ones
 * with positions mapped onto it and row weights × step, which keeps the fine energy's
 * minimizer (both smoothness operators are second differences). gm_grid_upsample fills
 * the W × H surface by Catmull–Rom interpolation (through the coarse nodes, C¹).
 */
#define GM_GRID_STEP_MAX 16
/* The automatic step keeps at least this many nodes, and 4 per anchor. */
#define GM_GRID_STEP_MIN_NODES 65536

/* Nodes along an axis of n fine nodes at this step (n when step <= 1). */
int64_t gm_grid_step_extent(int64_t n, int step);
/* The automatic step for a w × h grid and this many anchors: the largest (<= 16) that
 * keeps max(GM_GRID_STEP_MIN_NODES, 4·anchors) nodes; 1 on small grids. */
int gm_grid_auto_step(int64_t w, int64_t h, size_t anchors);
/* The step lowered until the coarse lattice has at least 3 nodes a side; at least 1. */
int gm_grid_step_clamp(int64_t w, int64_t h, int step);
/* out[i]: anchor i on the coarse lattice (out may not alias a). */
void gm_grid_step_anchors(const gm_grid_anchor *a, size_t n, int step, gm_grid_anchor *out);
/* A W × H surface (3 doubles per node) read at the coarse nodes (those beyond the image
 * take the nearest edge node): a warm start for the coarse solve. */
void gm_grid_step_sample(const double *fine, int64_t w, int64_t h, int step, double *coarse);
/* The W × H surface interpolated from the coarse one. GM_E_NOMEM. */
gm_status gm_grid_step_upsample(const double *coarse, int64_t w, int64_t h, int step, double *fine,
                                gm_error *err);
/* A deformation of the w × h grid onto `anchors` solved on `coarse` (the lattice of that
 * grid at `step`, e.g. from gm_grid_create(gm_grid_step_extent(w, step), ...)) and
 * interpolated into xyz (w·h nodes, 3 doubles each). `start` (NULL: none) is a w × h
 * surface to start from (multigrid; read at the coarse nodes). Errors as gm_deform_create_ex
 * and gm_deform_solve; GM_E_INVALID_ARG when `coarse` does not fit w, h and step. */
gm_status gm_deform_stepped(const gm_grid *coarse, int64_t w, int64_t h, int step,
                            const gm_deform_options *opt, const gm_grid_anchor *anchors, size_t n,
                            gm_stage stage, const gm_progress *progress, const double *start,
                            double *xyz, gm_deform_stats *stats, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
