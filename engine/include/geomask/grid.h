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
 *   gm_grid    per grid size: the symbolic analysis (a geometric nested-dissection
 *              ordering of the grid, then CHOLMOD's supernodal analysis). It depends only
 *              on W × H — both smoothness operators and every anchor set share one sparsity
 *              pattern — so it is computed once and kept. Immutable; one gm_grid may serve
 *              several threads at once.
 *   gm_deform  one anchor set: the numeric factorization and its solution. Anchors can be
 *              added or removed afterwards by rank-one corrections instead of a new
 *              factorization: each change is a rank-one term applied through the
 *              Woodbury identity on the unchanged supernodal factor (measured cheaper
 *              than CHOLMOD's update/downdate, whose supernodal → simplicial conversion
 *              costs 0.9 s and +230 MiB at 512²); after 32 changes the current anchor set
 *              is refactored numerically on the kept analysis.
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

typedef struct gm_grid gm_grid;

typedef struct gm_grid_stats {
    double analyse_seconds; /* ordering + symbolic analysis */
    double nnz_l;           /* nonzeros of the Cholesky factor */
    double flops;           /* flops of one numeric factorization */
    size_t bytes;           /* memory held by the gm_grid */
} gm_grid_stats;

/*
 * Analyse a width × height grid (both >= 3). GM_E_INVALID_ARG for smaller grids,
 * GM_E_LIMIT when the factor would not be addressable, GM_E_NOMEM.
 */
gm_status gm_grid_create(int64_t width, int64_t height, gm_grid **out, gm_grid_stats *stats,
                         gm_error *err);
void gm_grid_free(gm_grid *grid);
int64_t gm_grid_width(const gm_grid *grid);
int64_t gm_grid_height(const gm_grid *grid);
size_t gm_grid_bytes(const gm_grid *grid);

/* A soft positional constraint: pull the surface point at pixel position (x, y) towards
 * `target` with row weight `weight` (> 0; it enters the normal equations squared). */
typedef struct gm_grid_anchor {
    double x, y;
    double target[3];
    double weight;
} gm_grid_anchor;

typedef struct gm_deform gm_deform;

typedef struct gm_deform_stats {
    double assemble_seconds; /* building SᵀS + CᵀC */
    double factor_seconds;   /* numeric factorization (or updates) */
    double solve_seconds;    /* solves, refinement included */
    int refinement_steps;    /* iterative-refinement steps taken */
    double residual;   /* ‖b − A·P‖ / ‖b‖ of the normal equations, max over x, y, z */
    double anchor_rms; /* RMS distance of the anchored points to their targets */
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
void gm_deform_free(gm_deform *d);

/* Solve for the node positions: xyz receives 3 doubles per node, node j·W + i. */
gm_status gm_deform_solve(gm_deform *d, double *xyz, gm_deform_stats *stats,
                          const gm_progress *progress, gm_error *err);

/* Add one anchor by a rank-one correction (no refactorization; see above). */
gm_status gm_deform_add_anchor(gm_deform *d, const gm_grid_anchor *anchor, gm_error *err);
/* Remove anchor `index` (order of creation, then of additions; later indices shift down)
 * by a rank-one correction. GM_E_INVALID_ARG when fewer than 3 anchors would remain. */
gm_status gm_deform_remove_anchor(gm_deform *d, size_t index, gm_error *err);
size_t gm_deform_anchor_count(const gm_deform *d);
/* Statistics of the last create/update/solve. */
const gm_deform_stats *gm_deform_last_stats(const gm_deform *d);

#ifdef __cplusplus
}
#endif

#endif
