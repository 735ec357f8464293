/*
 * A small software rasterizer for previews (`geomask run --preview FILE.png`): the textured
 * mesh seen along the mean normal of the constrained region, z-buffered, Lambert-shaded,
 * with the texture sampled per pixel through the interpolated uv. Faces without uv are grey.
 * It is for looking at results, not a renderer.
 */
#ifndef GM_CLI_RENDER_H
#define GM_CLI_RENDER_H

#include <geomask/pipeline.h>

/* Render `mesh` with per-vertex uv (state 0 = none) and `texture` to an RGB image of
 * size × size, looking along -view (view = NULL: the mean normal around `focus` vertices).
 * Returns NULL on failure. */
gm_image *cli_render(const gm_mesh *mesh, const double *uv, const uint8_t *uv_state,
                     const gm_image *texture, const int64_t *focus, size_t n_focus,
                     const double *view, int size);

/* Write a PNG preview of a finished run to `path` (side by side: the textured mesh and the
 * final deformed image surface). Returns 0 or -1 (message printed). */
int cli_preview(const char *path, const gm_job *job, const gm_result *r, int size);

#endif
