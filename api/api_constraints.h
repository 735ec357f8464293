/*
 * Constraint files (SPEC section 1) from JSON:
 *   {"constraints": [{"vertex": 1207, "pixel": [311.5, 140.0]}, ...]}
 * Only the shape is checked here; the rules against a mesh and an image
 * (gm_constraints_validate) are the engine's.
 */
#ifndef GM_API_CONSTRAINTS_H
#define GM_API_CONSTRAINTS_H

#include <stddef.h>

#include <geomask/constraints.h>

/* Most entries accepted in one constraint set: far above any useful k (each constraint
 * costs a geodesic field per surface), low enough that a hostile body stays cheap. */
#define API_CONSTRAINTS_MAX 10000

/*
 * Parse a constraint document.
 *   text, len  the JSON bytes (need not be NUL-terminated); borrowed for the call
 *   out        receives k entries on GM_OK, allocated with malloc (api/ is outside the
 *              engine's allocator): the caller frees it with free(); NULL otherwise
 *   k          receives the number of entries (0 on failure)
 *   err        may be NULL; on failure msg names the entry and field, e.g.
 *              "constraints[3].pixel: expected an array of two numbers, got a string",
 *              element is the entry index (-1 when the fault is not in one entry), line is
 *              set for JSON syntax errors ("line 4 column 10: JSON syntax error: ...")
 * The document is an object whose only member is "constraints", a non-empty array of
 * objects with exactly the members "vertex" (a non-negative integer; an integral number
 * such as 12.0 is accepted) and "pixel" (an array of two numbers). Duplicate keys are
 * syntax errors.
 * Returns GM_OK; GM_E_PARSE for any syntax or shape error; GM_E_LIMIT for more than
 * API_CONSTRAINTS_MAX entries; GM_E_NOMEM.
 */
gm_status api_constraints_parse(const char *text, size_t len, gm_constraint **out, size_t *k,
                                gm_error *err);

#endif
