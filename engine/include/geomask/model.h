/*
 * How texture coordinates are found (SPEC section 2.7). The paper's geodesic matching
 * assumes the image bends onto the mesh like a sheet; two common inputs have a better,
 * checkable answer:
 *   camera     the image is a photo of the object: a camera maps every visible vertex to
 *              its pixel. Fitted to the k pairs (affine, 8 DOF, k >= 6; perspective, 11
 *              DOF, k >= 8) and tested by its leave-one-out reprojection residual: each
 *              pair predicted by the camera fitted to the others, so a wrong model cannot
 *              pass by fitting its own data.
 *   isometric  the mesh is (nearly) developable and the image wrapped without stretch: the
 *              pairs' distance ratios r_ab = d_M / d_I agree with one fitted scale.
 *   geodesic   otherwise, the paper's path.
 * The tests use only the user's constraints (and the mesh's geodesics between them), never
 * the result's self-consistency: a sheet snapped onto a mesh matches itself well while
 * being wrong.
 */
#ifndef GM_MODEL_H
#define GM_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "constraints.h"
#include "mesh.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gm_model {
    GM_MODEL_AUTO = 0,
    GM_MODEL_GEODESIC = 1,
    GM_MODEL_ISOMETRIC = 2,
    GM_MODEL_CAMERA = 3
} gm_model;

/* "auto", "geodesic", "isometric", "camera". */
const char *gm_model_name(gm_model m);
/* 0 on success, -1 for an unknown name. */
int gm_model_parse(const char *name, gm_model *out);

/* Pairs needed by each camera kind (an overdetermined fit leaves residuals to test). */
#define GM_CAMERA_AFFINE_MIN_K      6
#define GM_CAMERA_PERSPECTIVE_MIN_K 8

/*
 * A camera: pixel (x right, y down) = (p[0]·X̃, p[1]·X̃) / (p[2]·X̃) with X̃ = (X, 1). An
 * affine camera has p[2] = (0, 0, 0, 1). `depth` grows away from the camera: for a
 * perspective camera p[2]·X̃ (signed so the constraints are in front), for an affine one
 * the distance along `view`. `view` is the unit direction from the scene towards an affine
 * camera; `centre` the perspective camera's position. An affine camera cannot tell a view
 * from the front from a mirrored view from the back; the fit takes the side from which the
 * constraint vertices are seen (not hidden behind the rest of the mesh).
 */
typedef struct gm_camera {
    int perspective;
    double p[3][4];
    double view[3];
    double centre[3];
    int normals_inward; /* the mesh's faces are wound so their normals point away from the
                           side the constraints are seen from (an inward-oriented mesh) */
} gm_camera;

typedef struct gm_camera_fit {
    int ok; /* enough pairs, well conditioned (not all vertices coplanar) */
    gm_camera camera;
    double rms;     /* reprojection residual over the pairs, px */
    double loo_rms; /* leave-one-out residual, px: each pair against the camera fitted
                       without it (exact for the affine fit, first order for perspective) */
    double max;     /* largest reprojection residual, px */
    size_t worst;   /* the pair with the largest leave-one-out residual */
} gm_camera_fit;

/*
 * Fit a camera to k pairs: xyz (3 per pair, the constraint vertices) and px (2 per pair).
 * perspective = 0 affine, 1 perspective (direct linear transform on normalised
 * coordinates, then Gauss-Newton on the reprojection error). When there are too few pairs
 * or they are degenerate, out->ok = 0 and GM_OK is returned; GM_E_NOMEM on allocation
 * failure. The side the camera looks from is not decided here (gm_camera_orient).
 */
gm_status gm_camera_fit_pairs(const double *xyz, const double *px, size_t k, int perspective,
                              gm_camera_fit *out, gm_error *err);

/* Project a point; *depth (optional) grows away from the camera. */
void gm_camera_project(const gm_camera *c, const double xyz[3], double px[2], double *depth);

/* The direction from xyz towards the camera, not normalised: `view` for an affine camera,
 * centre − xyz for a perspective one. */
void gm_camera_ray(const gm_camera *c, const double xyz[3], double d[3]);

/* How squarely the camera sees a surface at xyz with normal n (any length, either side):
 * |cos| of the angle between n and the ray; 1 when n or the ray is zero. */
double gm_camera_facing(const gm_camera *c, const double xyz[3], const double n[3]);

/*
 * Per-vertex and per-triangle visibility of the mesh in the camera over a width × height
 * image, by a depth buffer of the mesh's triangles at the image's resolution:
 * vertex_visible[v] = 1 when v is in a face, projects inside the image, lies in front of
 * the camera, faces it (its area-weighted normal) and is not behind another part of the
 * mesh (its depth within a tolerance of the nearest surface around its pixel);
 * triangle_visible[t] (optional, internal triangulation) = 1 when its three corners are
 * visible and it faces the camera. Progress-free: about one pass over the triangles.
 */
gm_status gm_camera_visibility(const gm_mesh *mesh, const gm_camera *cam, int64_t width,
                               int64_t height, uint8_t *vertex_visible, uint8_t *triangle_visible,
                               gm_error *err);

/*
 * Decide the side an affine camera looks from (and the winding convention of the mesh's
 * normals) from the constraint vertices, which must be seen: of the two sides, the one
 * from which more of them are unoccluded; then the winding under which most of them face
 * the camera. Perspective cameras only get the winding. `vertices` are the k constraint
 * vertex ids. *hidden receives how many constraint vertices are still not visible;
 * `visible` (k entries, may be NULL) which are, as gm_camera_visibility would say.
 */
gm_status gm_camera_orient(gm_camera *cam, const gm_mesh *mesh, int64_t width, int64_t height,
                           const int64_t *vertices, size_t k, size_t *hidden, uint8_t *visible,
                           gm_error *err);

/*
 * The isometric test: r_ab = d_M(v_a, v_b) / |p_a − p_b| over constraint pairs (d_M from
 * the mesh distance fields, symmetrised), `scale` = the least-squares factor (mesh units
 * per pixel) with d_M ≈ scale · d_I, `spread` = mean |log(r_ab / scale)|.
 */
typedef struct gm_isometry_fit {
    double scale;
    double spread;
    size_t pairs;
    size_t fields;       /* distance fields the pairs came from (k, or fewer for a bound) */
    int spread_is_bound; /* spread is a lower bound of the full test's (gm_isometry_bound) */
} gm_isometry_fit;

/* fm: k × nv distance fields, source-major, from the k constraint vertices. */
void gm_isometry_fit_pairs(const float *fm, size_t nv, const gm_constraint *c, size_t k,
                           gm_isometry_fit *out);

/*
 * The same test with only some of the k fields known (known[a] != 0: row a of fm holds
 * constraint a's field). `spread` is then a lower bound of what gm_isometry_fit_pairs gives
 * with all k: the full mean divides by at most all the pairs, and its sum is at least
 *   min over t of  Σ |log r_ab − t|           (pairs of two known fields: their symmetrised
 *                                             distance is the full test's own)
 *                + Σ max(0, log(l_ab/d_I) − t) (the other pairs, given `pos`)
 * where l_ab ≤ d_M is the chord |v_a − v_b|, or with one known field the mean of its
 * distance and the chord: no surface path is shorter than the chord, and the marcher (fmm)
 * never reports less (measured ≥ 1 − 6e-8 of it at every vertex of every shared mesh; a
 * 1e-6 slack is kept). Pass pos = NULL (mesh positions, 3 per vertex) for a method without
 * that property (heat): the chord terms are left out. They are also left out unless a
 * known field reaches every constraint (an unknown pair could be unreachable and not count
 * in the full test). One direction of a marcher's distance alone is not used as the pair's:
 * the two directions differ (mean |log| 0.2–0.6 % on the shared files, up to 17 % on
 * camelhead). NaN below two known fields; `scale` is the least-squares factor of the
 * known pairs. All k known gives gm_isometry_fit_pairs's answer. 0 on success, −1 out of
 * memory.
 */
int gm_isometry_bound(const float *fm, size_t nv, const gm_constraint *c, size_t k,
                      const uint8_t *known, const double *pos, gm_isometry_fit *out);

#ifdef __cplusplus
}
#endif

#endif
