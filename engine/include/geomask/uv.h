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

/* "harmonic" / "none". */
const char *gm_uv_fill_name(gm_uv_fill f);
/* Parse a name; 0 on success, -1 for an unknown name. */
int gm_uv_fill_parse(const char *name, gm_uv_fill *out);

/*
 * Fill `uv` (2 doubles per vertex) and `state` (per vertex: 0 no uv, 1 matched or
 * constraint, 2 filled) from `pixel` (2 doubles per vertex: matched position, NaN when
 * unmatched — constraint vertices must already carry their given pixel). With harmonic
 * fill, every unmatched vertex that is in a face and connected by edges to a matched one
 * gets the uniform-weight harmonic interpolation of its neighbours (one sparse SPD solve,
 * two right-hand sides). `filled` receives the number of state-2 vertices.
 */
gm_status gm_uv_compute(const gm_mesh *mesh, const double *pixel, int64_t width, int64_t height,
                        gm_uv_fill fill, double *uv, uint8_t *state, size_t *filled, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
