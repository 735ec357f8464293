/*
 * Matching mesh vertices to image pixels by their geodesic-distance vectors (SPEC section
 * 2, steps 3 and 4).
 *
 * Every mesh vertex i has FM_i ∈ R^k (its distances to the k constraint vertices) and every
 * grid node j has FS_j ∈ R^k (its distances to the k constraint pixels on the deformed
 * image surface). Vertex i is matched to j = argmin ‖FM_i − FS_j‖ when that minimum is
 * within TH.
 *
 * Mismatch detection (step 3): for constraints a ≠ b, r_ab = d_M(v_a, v_b) / d_S(p_a, p_b)
 * (both symmetrised). A pair outside [ratio_lo, ratio_hi] is flagged; then every vertex and
 * node whose nearest constraint (by its own distances) is a drops entry b, and every one
 * nearest b drops a, when vectors are compared. A comparison keeping m of the k entries
 * uses ‖·‖ over the kept entries scaled by k / m (TH is thereby scaled by the kept
 * fraction).
 *
 * The argmin is exact. The search uses a bounding-volume hierarchy over rectangles of the
 * pixel grid (the FS_j form a smooth 2-D sheet in R^k, so a block of pixels has a tight box)
 * and seeds each query with a greedy walk on the grid from a neighbouring vertex's match;
 * the walk only supplies an upper bound, the hierarchy proves the minimum. With subpixel
 * refinement the match moves to the fractional position near the best node that minimises
 * the distance to the bilinear interpolation of FS (a few Gauss-Newton steps, kept only
 * when they lower it).
 */
#ifndef GM_MATCH_H
#define GM_MATCH_H

#include <stddef.h>
#include <stdint.h>

#include "progress.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct gm_match_input {
    size_t k; /* constraints (sources) */
    size_t n_vertices;
    const float *fm;                   /* k × n_vertices, source-major: fm[a·n_vertices + i] */
    int64_t width, height;             /* the grid */
    const float *fs;                   /* k × (width·height), source-major */
    const int64_t *constraint_vertex;  /* k vertex ids */
    const double *constraint_pixel;    /* 2k: x, y of each constraint pixel */
    const uint8_t *candidate;          /* n_vertices flags: 1 = match this vertex (in a face,
                                          not a constraint) */
    const uint32_t *neighbour_offsets; /* optional vertex adjacency (CSR, n_vertices + 1): */
    const uint32_t *neighbours;        /* used to order queries so walks start close by */
} gm_match_input;

typedef struct gm_match_params {
    double threshold;          /* TH, absolute (SPEC: threshold × diag × k) */
    double ratio_lo, ratio_hi; /* mismatch window [0.8, 1.25] */
    int subpixel;              /* refine to fractional positions */
    int threads;               /* 0 = online cores */
    int brute_force;           /* tests: plain exhaustive search instead of the hierarchy */
} gm_match_params;

typedef struct gm_match_output {
    double *pixel;     /* caller buffer, 2 × n_vertices: the matched pixel position (x, y)
                          (node centre, or fractional with subpixel); NaN when unmatched
                          (also for non-candidates) */
    float *score;      /* caller buffer or NULL, n_vertices: the scaled distance compared
                          with TH; +inf when no node was comparable */
    double *ratio;     /* caller buffer or NULL, k × k: r_ab (NaN on the diagonal) */
    uint32_t *pairs;   /* caller buffer or NULL, 2 × k(k−1)/2: flagged pairs (a < b) */
    size_t n_pairs;    /* flagged pairs */
    size_t matched;    /* candidates matched within TH */
    size_t candidates; /* candidates considered */
    size_t walk_exact; /* queries where the walk's seed was already the minimum */
    double build_seconds, query_seconds, subpixel_seconds;
} gm_match_output;

/*
 * Run mismatch detection and matching. GM_E_INVALID_ARG for inconsistent inputs (k < 3,
 * a constraint out of range, threshold not positive, bad window), GM_E_CANCELED,
 * GM_E_NOMEM. Reports progress on GM_STAGE_MATCHING.
 */
gm_status gm_match(const gm_match_input *in, const gm_match_params *params, gm_match_output *out,
                   const gm_progress *progress, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
