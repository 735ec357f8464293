/*
 * Engine internals shared across files: allocation wrappers, error helpers, progress
 * ticking, timing. Nothing here is part of the public API (engine/include/geomask).
 *
 * Rules (docs/ARCHITECTURE.md): engine code allocates only through gmi_malloc & co. so
 * that the fault-injection tests reach every allocation; it never calls malloc/free
 * directly.
 */
#ifndef GM_INTERNAL_H
#define GM_INTERNAL_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <geomask/progress.h>
#include <geomask/status.h>

#if defined(__GNUC__)
#define GMI_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define GMI_PRINTF(a, b)
#endif

/* ---- allocation (core/alloc.c) ---- */
void *gmi_malloc(size_t size);
void *gmi_calloc(size_t count, size_t size);
void *gmi_realloc(void *ptr, size_t size);
void gmi_free(void *ptr);
/* count * size with overflow check; NULL (and no allocation) on overflow. */
void *gmi_malloc_array(size_t count, size_t size);
char *gmi_strdup(const char *s);
/* Ask for transparent huge pages on the page-aligned interior of [p, p + bytes) (a hint;
 * gmi_malloc & co. already do it for blocks of 4 MiB and more). */
void gmi_hugepages_hint(void *p, size_t bytes);
/* Install the current hooks into SuiteSparse_config; called by the solver before use. */
void gmi_alloc_install_suitesparse(void);

/*
 * Allocation accounting (core/alloc.c): the bytes a run holds, measured where they are
 * allocated, so a report can put the measured peak beside the estimate (pipeline/
 * estimate.c) and a test can check that the estimate bounds it. An account is active on
 * the threads that entered it (the run's thread and the engine threads it starts through
 * gmi_thread_create); every gmi_ allocation or free on such a thread moves its live count
 * by the block's usable size (malloc_usable_size), and the peak follows the live count.
 * Frees count against the freeing thread's account, so `live` is the run's net footprint.
 * Accounting is on only with the C library's allocator (custom hooks may not be
 * malloc-compatible for malloc_usable_size).
 */
#include <pthread.h>
#include <stdatomic.h>

typedef struct gmi_account {
    atomic_llong live; /* bytes allocated minus freed on the account's threads */
    atomic_llong peak; /* the most `live` has been since the last gmi_account_mark */
    atomic_llong high; /* the most `live` has been */
} gmi_account;

/* The account of the calling thread (NULL when none), and entering one (NULL leaves it). */
gmi_account *gmi_account_current(void);
void gmi_account_enter(gmi_account *a);
/* The peak since the last mark, then restart the peak at the current live count. */
long long gmi_account_mark(gmi_account *a);

/* pthread_create/join that carry the creator's account into the new thread. `t` must stay
 * put until joined (it holds the start routine's arguments). */
typedef struct gmi_thread {
    pthread_t id;
    void *(*fn)(void *);
    void *arg;
    gmi_account *account;
} gmi_thread;

int gmi_thread_create(gmi_thread *t, void *(*fn)(void *), void *arg);
int gmi_thread_join(gmi_thread *t);

/* ---- errors (core/status.c) ---- */
/* Fill err (if non-NULL) with a formatted message; line 0, element -1. Returns status. */
gm_status gmi_error(gm_error *err, gm_status status, const char *fmt, ...) GMI_PRINTF(3, 4);
/* Same, naming a line of a text input. */
gm_status gmi_error_line(gm_error *err, gm_status status, long line, const char *fmt, ...)
    GMI_PRINTF(4, 5);
/* Same, naming an element (binary record, JSON entry). */
gm_status gmi_error_element(gm_error *err, gm_status status, long element, const char *fmt, ...)
    GMI_PRINTF(4, 5);
/* Out of memory, with what was being allocated. */
gm_status gmi_error_nomem(gm_error *err, const char *what);

/*
 * "Cannot happen" checks that must not crash a release build (SQLite's ALWAYS/NEVER):
 * if (GMI_NEVER(x)) return gmi_error(err, GM_E_INTERNAL, ...);
 */
#ifdef NDEBUG
#define GMI_NEVER(x) (x)
#else
#include <assert.h>
#define GMI_NEVER(x) ((x) ? (assert(!#x), 1) : 0)
#endif

/* ---- progress (core/progress.c) ---- */
typedef struct gmi_ticker {
    const gm_progress *progress; /* may be NULL */
    gm_stage stage;
    double last_fraction;
    double last_time;
} gmi_ticker;

void gmi_ticker_init(gmi_ticker *t, const gm_progress *progress, gm_stage stage);
/* Report `fraction` when 1 % or 250 ms have passed since the last report, and poll the
 * cancellation flag. Returns GM_OK or GM_E_CANCELED. Call from the calling thread only. */
gm_status gmi_tick(gmi_ticker *t, double fraction);
/* Report unconditionally (stage start/end) and poll cancellation. */
gm_status gmi_tick_force(gmi_ticker *t, double fraction);
/* Nonzero when cancellation was requested; safe from any thread. */
int gmi_canceled(const gm_progress *progress);

/* ---- time ---- */
/* Monotonic seconds. */
double gmi_now(void);

/* ---- geometry ---- */
/* Triangle (a, b, c) in its own plane: a at the origin, b at (l1, 0), c at (x2, y2), y2 > 0.
 * Returns 0 (f untouched) when a = b or when y2² ≤ min_rel·|c − a|² (c on the line ab to
 * within that relative squared sine: the uv solve skips below 1e-20, the metrics measure
 * down to 1e-24). */
typedef struct gmi_frame {
    double l1, x2, y2;
} gmi_frame;
int gmi_triangle_frame(const double *a, const double *b, const double *c, double min_rel,
                       gmi_frame *f);
/* Area-weighted sums of the triangle normals (twice the area, the triangles' winding) at
 * each vertex: nt triangles t over nv positions p, 3 doubles per vertex into n. */
void gmi_vertex_normal_sums(const double *p, size_t nv, const uint32_t *t, size_t nt, double *n);
/* The same normalised; a vertex in no proper triangle gets +z. */
void gmi_vertex_normals(const double *p, size_t nv, const uint32_t *t, size_t nt, double *n);

/* ---- misc ---- */
/* INFINITY and NAN are float constants; these avoid -Wdouble-promotion noise. */
#define GMI_INF       ((double)INFINITY)
#define GMI_NAN       ((double)NAN)
#define GMI_MIN(a, b) ((a) < (b) ? (a) : (b))
#define GMI_MAX(a, b) ((a) > (b) ? (a) : (b))

#endif
