/*
 * The pinned-LSCM peer (issue 8): least-squares conformal maps (Lévy, Petitjean, Ray and
 * Maillot, SIGGRAPH 2002) over a set of a mesh's triangles, with pinned vertices held at given
 * pixel positions (hard constraints), solved with CHOLMOD through the engine's solver wrapper.
 * It is a yardstick, written apart from the engine on purpose: it shares no code with what it
 * measures.
 *
 * Per triangle T (area A, its own orthonormal frame), with u, v linear on T, the conformal
 * energy is  E_C = ½ Σ_T A |∇v − s·R∇u|²  (R: rotation by +90°, s = ±1 the parity) and the
 * Dirichlet energy  E_D = ½ Σ_T A (|∇u|² + |∇v|²);  E_C = E_D − s·(signed uv area), so
 * E_C / E_D is 0 for a conformal map and 2 for a mirrored one. The uv minimise E_C with the
 * pins fixed: one sparse SPD solve.
 *
 * Output uv are pixel coordinates (x right, y down, as the pins), NaN for vertices in no
 * triangle of the patch.
 */
#ifndef GM_TEST_LSCM_H
#define GM_TEST_LSCM_H

#include <stddef.h>
#include <stdint.h>

#include <geomask/constraints.h>
#include <geomask/mesh.h>
#include <geomask/status.h>

/* Which orientation the map keeps. A photograph of a mesh whose faces are counter-clockwise
 * seen from outside is MIRROR in pixel coordinates (y points down); igl::lscm given pixel
 * pins as they are computes DIRECT. AUTO solves both and keeps the lower E_C. On a patch without
 * boundary (a closed mesh) the signed area vanishes: both parities are one problem, which is
 * solved once, for u and v apart, and reported as MIRROR. */
typedef enum gmt_lscm_parity {
    GMT_LSCM_AUTO = 0,
    GMT_LSCM_DIRECT = 1,  /* s = +1: conformal in (x, y) */
    GMT_LSCM_MIRROR = -1, /* s = −1: conformal in (x, −y) */
} gmt_lscm_parity;

typedef struct gmt_lscm_info {
    int parity;         /* the one solved: +1 or −1 */
    size_t triangles;   /* triangles used (the patch's, less those of zero 3D area) */
    size_t degenerate;  /* triangles of the patch skipped for zero 3D area */
    size_t vertices;    /* vertices given uv */
    size_t pins_used;   /* pins on a vertex of the patch (the others are ignored) */
    size_t components;  /* edge-connected components of the patch */
    double energy;      /* E_C / E_D of the result */
    double energy_conj; /* AUTO: E_C / E_D of the parity not kept (NaN otherwise; equal to
                           energy on a closed patch) */
} gmt_lscm_info;

/*
 * Pinned LSCM over the triangles of gm_mesh_triangles(mesh) with tri_mask[t] set (NULL: all),
 * uv (2 per vertex) written for every vertex. Errors: GM_E_INVALID_ARG when a pin names a
 * vertex out of range or a vertex twice at two places, or when an edge-connected component of
 * the patch has fewer than 2 pinned vertices (the map would be free to rotate and scale there:
 * a singular system; the message says how many triangles and pins that component has);
 * GM_E_SOLVER when the factorisation fails anyway; GM_E_NOMEM. info may be NULL.
 */
gm_status gmt_lscm(const gm_mesh *mesh, const uint8_t *tri_mask, const gm_constraint *pins,
                   size_t k, gmt_lscm_parity parity, double *uv, gmt_lscm_info *info,
                   gm_error *err);

/* E_C of uv for parity ±1 (the definitions above) over the masked triangles (NULL: all) with
 * uv at their corners and a nonzero 3D area; *dirichlet gets E_D when not NULL. */
double gmt_lscm_energy(const gm_mesh *mesh, const uint8_t *tri_mask, const double *uv, int parity,
                       double *dirichlet);

/* Edge-connected components of the masked triangles (NULL: all): triangles sharing an edge
 * (two vertices) are connected; sharing one vertex is not. comp[t] gets the component
 * (0-based, in order of first triangle) or UINT32_MAX outside the mask. Returns the number of
 * components, or SIZE_MAX when out of memory. */
size_t gmt_edge_components(const gm_mesh *mesh, const uint8_t *tri_mask, uint32_t *comp);

/* npin[c] (c < nc) = distinct vertices with pinned[v] set on component c's triangles (comp as
 * gmt_edge_components makes it; a vertex shared by two components counts in both). Returns 0,
 * or -1 when out of memory. */
int gmt_component_pins(const gm_mesh *mesh, const uint32_t *comp, size_t nc, const uint8_t *pinned,
                       size_t *npin);

/* The part of the masked triangles (NULL: all) gmt_lscm can place: those of edge-connected
 * components with two pinned vertices or more, written to out (one byte per triangle).
 * Returns their count, or SIZE_MAX when out of memory. */
size_t gmt_lscm_placeable(const gm_mesh *mesh, const uint8_t *mask, const gm_constraint *pins,
                          size_t k, uint8_t *out);

/* An affine camera fitted to pins by least squares: pixel ≈ m[·][0..2]·X + m[·][3]. With
 * coplanar pins the minimal-norm fit is taken (its rows lie in the pins' plane). view is the
 * unit cross product of the two rows, signed so that the pins' vertex normals face it (a
 * direction from the mesh towards the viewer); rms is the reprojection residual in pixels. */
typedef struct gmt_affine_camera {
    double m[2][4];
    double view[3];
    double rms;
} gmt_affine_camera;

/* Returns 0, or -1 with fewer than 3 pins or pins that do not span a plane. */
int gmt_affine_fit(const gm_mesh *mesh, const gm_constraint *pins, size_t k,
                   gmt_affine_camera *out);

/* The "front" a user would select before unwrapping: the triangles facing view (n·view > 0),
 * restricted to the edge-connected component touching the most pins (ties: the larger).
 * Writes mask (one byte per triangle) and returns its triangle count (0: no pin touches a
 * facing triangle, or out of memory). */
size_t gmt_front_patch(const gm_mesh *mesh, const double view[3], const gm_constraint *pins,
                       size_t k, uint8_t *mask);

/* LSCM-front: the view from gmt_affine_fit, its front patch, gmt_lscm on it. The patch is
 * written to mask when mask is not NULL (one byte per triangle). GM_E_INVALID_ARG when the
 * pins give no view or no patch. */
gm_status gmt_lscm_front(const gm_mesh *mesh, const gm_constraint *pins, size_t k,
                         gmt_lscm_parity parity, double *uv, uint8_t *mask, gmt_lscm_info *info,
                         gm_error *err);

/* SPEC §3's uv measures of a result, computed here independently of the engine, over the
 * masked triangles (NULL: all) with uv at all three corners. */
typedef struct gmt_uv_stats {
    size_t triangles;
    double flipped;                       /* fraction whose uv orientation is the minority's */
    double degenerate;                    /* fraction of zero uv area (|2·area| <= 1e-9 px²) */
    double conformal_mean, conformal_p95; /* σ1/σ2 of the 3D → uv map, non-degenerate ones */
} gmt_uv_stats;

gmt_uv_stats gmt_uv_stats_of(const gm_mesh *mesh, const uint8_t *tri_mask, const double *uv);

#endif
