/*
 * geomask status codes and error details.
 *
 * Every engine function that can fail returns a gm_status and, when given a non-NULL
 * gm_error, fills it with a human-readable message and, for parsers, the line (text
 * formats) or element index (binary formats, JSON arrays) at fault.
 *
 * The enum is append-only: values are never renumbered or removed, because the daemon
 * stores them and clients see their names (gm_status_name).
 */
#ifndef GM_STATUS_H
#define GM_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gm_status {
    GM_OK = 0,
    GM_E_INVALID_ARG = 1, /* a caller passed something the contract forbids */
    GM_E_PARSE = 2,       /* malformed input data (mesh, image, constraints, field file) */
    GM_E_LIMIT = 3,       /* input exceeds a configured limit (bytes, vertices, pixels) */
    GM_E_TOPOLOGY = 4,    /* the mesh cannot be used for this operation */
    GM_E_SOLVER = 5,      /* a factorization or solve failed (not positive definite, ...) */
    GM_E_NOMEM = 6,       /* an allocation failed */
    GM_E_CANCELED = 7,    /* the cancellation flag was raised */
    GM_E_CALLBACK = 8,    /* a caller-supplied callback (sink, cache) reported failure */
    GM_E_INTERNAL = 9,    /* a "cannot happen" check fired: a bug in geomask */
    GM_E_UNSUPPORTED = 10 /* well-formed input using a feature geomask does not support */
} gm_status;

#define GM_STATUS_COUNT 11

/* Size of gm_error.msg, including the terminating NUL. */
#define GM_ERR_LEN 256

typedef struct gm_error {
    char msg[GM_ERR_LEN]; /* NUL-terminated; "" when no detail */
    long line;            /* 1-based line of a text input, or 0 */
    long element;         /* 0-based element/entry index, or -1 */
} gm_error;

/* Short stable identifier ("ok", "parse", "limit", ...); never NULL. */
const char *gm_status_name(gm_status status);

/* One-line description for people; never NULL. */
const char *gm_status_str(gm_status status);

/* Reset err to "no error" (msg "", line 0, element -1). err may be NULL. */
void gm_error_clear(gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
