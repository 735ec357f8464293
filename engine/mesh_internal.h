/*
 * Mesh internals shared by the parsers (mesh_obj.c, mesh_ply.c, mesh_off.c) and the core
 * (mesh.c): parsers collect arrays and hand them to gmi_mesh_finish, which owns them from
 * then on, validates, and triangulates.
 */
#ifndef GM_MESH_INTERNAL_H
#define GM_MESH_INTERNAL_H

#include <geomask/mesh.h>

#include "internal.h"

/* Defaults of gm_mesh_limits (a zero field takes these). */
#define GMI_MESH_DEFAULT_MAX_BYTES ((size_t)512 << 20)
#define GMI_MESH_DEFAULT_MAX_VERTICES 20000000
#define GMI_MESH_DEFAULT_MAX_FACES 40000000
#define GMI_MESH_DEFAULT_MAX_DEGREE 1024

/* limits with defaults filled in. */
gm_mesh_limits gmi_mesh_limits_resolve(const gm_mesh_limits *limits);

/*
 * Take ownership of the arrays (allocated with gmi_malloc; freed here on failure too):
 * positions (3 × n_vertices), face_offsets (n_faces + 1), face_indices. Drops repeated
 * corners inside a face (keeping the first occurrence), checks coordinates are finite,
 * indices in range and every face has >= 3 distinct corners (element = face index on
 * error), triangulates, stores `digest` (32 bytes).
 */
gm_status gmi_mesh_finish(double *positions, size_t n_vertices, uint32_t *face_offsets,
                          uint32_t *face_indices, size_t n_faces, gm_mesh_format format,
                          const uint8_t *digest, gm_mesh **out, gm_error *err);

/* Triangulate one polygon of n >= 3 corners (vertex ids `corners`, positions `pos`),
 * writing n − 2 triangles (3 ids each) to `tris`. Deterministic. */
void gmi_mesh_triangulate_polygon(const double *pos, const uint32_t *corners, uint32_t n,
                                  uint32_t *tris);

#endif
