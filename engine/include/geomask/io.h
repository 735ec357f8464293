/*
 * Artifact writers (SPEC section 4). They write through a gm_sink and never open files.
 * Every file loads as-is in MeshLab, Blender and three.js.
 *
 *   surface.ply / initial.ply   the deformed image grid: W × H vertices (float x y z, uchar
 *                               red green blue from the pixel, float texture_u texture_v
 *                               at the pixel centre), two triangles per cell,
 *                               binary_little_endian.
 *   textured.obj + textured.mtl the input mesh with its polygons and per-vertex texture
 *                               coordinates (`vt` per vertex, `f v/vt`), material
 *                               "geomask" with map_Kd texture.png.
 *   textured.ply                the input mesh with texture_u texture_v, red green blue
 *                               sampled from the image, `comment TextureFile texture.png`.
 * uv are texture coordinates: u = x / W, v = 1 − y / H (SPEC section 1).
 */
#ifndef GM_IO_H
#define GM_IO_H

#include <stddef.h>
#include <stdint.h>

#include "image.h"
#include "mesh.h"
#include "sink.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* surface.ply / initial.ply. xyz: 3 doubles per node j·W + i; the image gives the size and
 * the colours. */
gm_status gm_write_surface_ply(const gm_image *image, const double *xyz, const gm_sink *sink,
                               gm_error *err);

/*
 * textured.obj. uv: 2 doubles per vertex (u, v); has_uv[v] nonzero where vertex v has
 * texture coordinates (NULL: all have). Faces whose corners all have uv are written
 * `f v/vt ...`; the others `f v ...` (untextured), which every loader accepts.
 * `mtl_file` and `material` name the .mtl and its material (NULL: "textured.mtl",
 * "geomask").
 */
gm_status gm_write_textured_obj(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                                const char *mtl_file, const char *material, const gm_sink *sink,
                                gm_error *err);

/* textured.mtl: one material with map_Kd `texture_file` (NULL: "texture.png"). */
gm_status gm_write_mtl(const char *material, const char *texture_file, const gm_sink *sink,
                       gm_error *err);

/* textured.ply (binary little-endian): polygons kept; vertices without uv get (0, 0) and
 * mid-grey. */
gm_status gm_write_textured_ply(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                                const gm_image *image, const char *texture_file,
                                const gm_sink *sink, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
