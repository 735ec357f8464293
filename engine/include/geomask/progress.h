/*
 * Progress reporting and cooperative cancellation (SPEC section 5).
 *
 * Long engine calls take a `const gm_progress *` (NULL = no reporting, no cancellation).
 * They call `fn` with the current stage and a fraction in [0, 1] at least every 1 % of the
 * stage or every 250 ms, and poll `cancel` at the same points; when it reads nonzero the
 * call frees what it allocated and returns GM_E_CANCELED.
 */
#ifndef GM_PROGRESS_H
#define GM_PROGRESS_H

#include <stdatomic.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Pipeline stages, in order (SPEC section 5). */
typedef enum gm_stage {
    GM_STAGE_LOAD = 0,
    GM_STAGE_DEFORM_INITIAL,
    GM_STAGE_GEODESICS_MESH,
    GM_STAGE_GEODESICS_IMAGE,
    GM_STAGE_MATCHING,
    GM_STAGE_DEFORM_FINAL,
    GM_STAGE_UV,
    GM_STAGE_WRITE,
    GM_STAGE_COUNT
} gm_stage;

/* "load", "deform_initial", ... as in SPEC section 5; "unknown" out of range. */
const char *gm_stage_name(gm_stage stage);

/*
 * Progress callback. Called from the thread that runs the engine call (never from a
 * worker thread of a parallel stage). Must be quick and must not call back into the
 * engine object being worked on.
 */
typedef void gm_progress_fn(void *user, gm_stage stage, double fraction);

typedef struct gm_progress {
    gm_progress_fn *fn;       /* may be NULL */
    void *user;               /* passed to fn */
    const atomic_int *cancel; /* may be NULL; nonzero requests cancellation */
} gm_progress;

#ifdef __cplusplus
}
#endif

#endif
