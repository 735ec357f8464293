/*
 * User constraints: mesh vertex ↔ image pixel pairs (SPEC section 1). Parsing the JSON is
 * api/'s job (it owns jansson); the rules live here so that every front-end applies the
 * same ones.
 */
#ifndef GM_CONSTRAINTS_H
#define GM_CONSTRAINTS_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct gm_constraint {
    int64_t vertex; /* 0-based vertex index into the mesh as read */
    double x, y;    /* pixel position: x right, y down, origin at the image's top-left corner;
                       may be fractional (bilinear weights of the 4 nearest pixel centres) */
} gm_constraint;

/* Smallest k accepted. */
#define GM_CONSTRAINTS_MIN 3

/*
 * Check a constraint set against a mesh and an image size: k >= 3; every vertex in range
 * and a corner of some face; every pixel finite and inside [0, width] × [0, height]; no
 * vertex twice; no pixel position twice; not all pixels collinear (the smallest singular
 * value of the centred pixel set must exceed a millionth of the largest, so three nearly
 * collinear points are rejected too).
 * On failure err->element names the offending entry (the second of a duplicate pair) and
 * the message says what is wrong, e.g. "constraint 4: vertex 99999 out of range (mesh has
 * 33000 vertices)". Returns GM_OK, GM_E_INVALID_ARG, or GM_E_NOMEM (k > 64 needs a
 * temporary sort buffer).
 */
gm_status gm_constraints_validate(const gm_constraint *constraints, size_t k, const gm_mesh *mesh,
                                  int64_t width, int64_t height, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
