/*
 * Texture coordinates (SPEC section 2, step 6): uv of a matched vertex from its matched
 * (sub)pixel, of a constraint vertex from its given pixel (u = x / W, v = 1 − y / H), and,
 * with uv_fill = harmonic, the remaining vertices by Laplacian interpolation over the
 * mesh's polygon edges with the known uv fixed.
 */
#ifndef GM_UV_H
#define GM_UV_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gm_uv_fill { GM_UV_FILL_HARMONIC = 0, GM_UV_FILL_NONE = 1 } gm_uv_fill;

/* Whether the final uv follow the matches through the robust uv solve (gm_uv_solve), and
 * with which energy, or are the matches themselves (the paper's step 6). AUTO is resolved
 * per model by the pipeline (SPEC 2.6): ARAP with the isometric model, whose image carries
 * the mesh's own metric, ASAP with the geodesic one, where the image's proportions differ
 * from the mesh's and a similarity energy spreads the difference as scale, not stretch. */
typedef enum gm_uv_solve_mode {
    GM_UV_SOLVE_ARAP = 0,
    GM_UV_SOLVE_NONE = 1,
    GM_UV_SOLVE_ASAP = 2,
    GM_UV_SOLVE_AUTO = 3,
} gm_uv_solve_mode;

/* "arap" / "none" / "asap" / "auto"; parse returns 0 on success, -1 for an unknown name. */
const char *gm_uv_solve_name(gm_uv_solve_mode m);
int gm_uv_solve_parse(const char *name, gm_uv_solve_mode *out);

/* "harmonic" / "none". */
const char *gm_uv_fill_name(gm_uv_fill f);
/* Parse a name; 0 on success, -1 for an unknown name. */
int gm_uv_fill_parse(const char *name, gm_uv_fill *out);

/*
 * Fill `uv` (2 doubles per vertex) and `state` (per vertex: 0 no uv, 1 matched or
 * constraint, 2 filled) from `pixel` (2 doubles per vertex: matched position, NaN when
 * unmatched — constraint vertices must already carry their given pixel). With harmonic
 * fill, every unmatched vertex that is in a face, marked in `fillable` (NULL: all) and
 * connected by edges to a matched one gets the uniform-weight harmonic interpolation of
 * its neighbours (one sparse SPD solve, two right-hand sides). `filled` receives the
 * number of state-2 vertices.
 */
gm_status gm_uv_compute(const gm_mesh *mesh, const double *pixel, int64_t width, int64_t height,
                        gm_uv_fill fill, const uint8_t *fillable, double *uv, uint8_t *state,
                        size_t *filled, gm_error *err);

/*
 * Holes of the matched region (uv_region.c): the unmatched vertices worth filling. The
 * unmatched vertices in faces form components (by mesh edges); a component is a hole when
 * it touches no boundary of the mesh and holds at most `max_fraction` of the vertices in
 * faces. The rest — the far side of a closed mesh, a band along an open mesh's border —
 * is what the image does not reach: filling it would paint a mirrored or smeared copy of
 * the image. hole[v] = 1 for hole vertices; *n receives their count.
 */
gm_status gm_uv_holes(const gm_mesh *mesh, const uint8_t *has_data, double max_fraction,
                      uint8_t *hole, size_t *n, gm_error *err);

/*
 * The robust uv solve (uv_solve.c): texture coordinates in pixels that follow soft
 * targets without their cracks, by an as-rigid-as-possible energy (scale `scale` pixels
 * per mesh unit) or an as-similar-as-possible one (each triangle its own scale, within
 * `scale_range` of it) plus λ·Σ w_i‖u_i − m_i‖², with pins held. Solved over the triangles
 * whose three corners are in `region`; vertices of region parts without any target or
 * pin are left out.
 */
typedef struct gm_uv_solve_params {
    double data_weight; /* λ, relative to the rigid energy's median diagonal
                           [arap 0.002, asap 0.0001] */
    double scale_range; /* 1: as rigid as possible, every triangle at `scale`; > 1: as
                           similar as possible, each triangle at the scale of the similarity
                           nearest its map, clamped to [scale / range, scale · range]
                           [arap 1, asap 2] */
    int iterations;     /* local/global iterations at most [30] */
    double scale;       /* pixels per mesh unit; 0 = implied by the targets */
    double tolerance;   /* stop when no vertex moved more than this (px) [1e-3] */
} gm_uv_solve_params;

/* The defaults of `mode`, GM_UV_SOLVE_ARAP or GM_UV_SOLVE_ASAP (any other: ARAP's). */
void gm_uv_solve_params_init(gm_uv_solve_params *p, gm_uv_solve_mode mode);

typedef struct gm_uv_solve_stats {
    int iterations;
    double last_move;                /* px, the last iteration's largest move */
    int converged;                   /* last_move below the tolerance, else out of iterations */
    double scale;                    /* the scale used */
    double data_weight, scale_range; /* the parameters it ran with */
    int mirrored;                    /* the targets mirror the mesh (solved with y negated) */
    size_t vertices, triangles;
    double seconds;
} gm_uv_solve_stats;

/*
 * target: 2 per vertex (pixel x, y; NaN = none); weight: per vertex (0 = no data); region:
 * per vertex 1 = solve for it; pins: npins vertex ids with their pixels (2 each). out: 2
 * per vertex, NaN where no uv was solved. GM_E_NOMEM, GM_E_SOLVER.
 */
gm_status gm_uv_solve(const gm_mesh *mesh, const double *target, const double *weight,
                      const uint8_t *region, const int64_t *pin_vertex, const double *pin_px,
                      size_t npins, const gm_uv_solve_params *p, double *out,
                      gm_uv_solve_stats *stats, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
