/*
 * Process-wide allocator hooks.
 *
 * Every allocation of the engine, CHOLMOD's included, goes through these hooks. They are
 * process-wide rather than per call because CHOLMOD's own hooks (SuiteSparse_config) are
 * process-wide: a per-context allocator could not cover the largest allocations we make.
 * Tests use them to fail the n-th allocation and check that every failure is reported as
 * GM_E_NOMEM with nothing leaked.
 */
#ifndef GM_ALLOC_H
#define GM_ALLOC_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct gm_allocator {
    void *(*malloc_fn)(size_t size);
    void *(*calloc_fn)(size_t count, size_t size);
    void *(*realloc_fn)(void *ptr, size_t size);
    void (*free_fn)(void *ptr);
} gm_allocator;

/*
 * Install allocator hooks for the engine and CHOLMOD. NULL restores the C library's.
 * Pre: no engine object is alive (memory must be freed by the allocator that made it)
 * and no other thread is inside the engine.
 */
void gm_set_allocator(const gm_allocator *allocator);

#ifdef __cplusplus
}
#endif

#endif
