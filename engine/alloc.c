/*
 * Allocation hooks (see geomask/alloc.h). The hooks are read on every call; they are set
 * only while no engine work is in flight, so plain loads are enough.
 */
#include <SuiteSparse_config.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/alloc.h>

#include "internal.h"

static gm_allocator hooks = {malloc, calloc, realloc, free};

void gm_set_allocator(const gm_allocator *allocator)
{
    if (allocator)
        hooks = *allocator;
    else
        hooks = (gm_allocator){malloc, calloc, realloc, free};
    gmi_alloc_install_suitesparse();
}

void *gmi_malloc(size_t size)
{
    return hooks.malloc_fn(size ? size : 1);
}

void *gmi_calloc(size_t count, size_t size)
{
    if (count == 0 || size == 0)
        count = size = 1;
    return hooks.calloc_fn(count, size);
}

void *gmi_realloc(void *ptr, size_t size)
{
    return hooks.realloc_fn(ptr, size ? size : 1);
}

void gmi_free(void *ptr)
{
    if (ptr)
        hooks.free_fn(ptr);
}

void *gmi_malloc_array(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size)
        return NULL;
    return gmi_malloc(count * size);
}

char *gmi_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = gmi_malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

/* SuiteSparse 5.x keeps its hooks in a global struct; CHOLMOD reads them at each call. */
static void *ss_malloc(size_t size)
{
    return gmi_malloc(size);
}
static void *ss_calloc(size_t count, size_t size)
{
    return gmi_calloc(count, size);
}
static void *ss_realloc(void *ptr, size_t size)
{
    return gmi_realloc(ptr, size);
}
static void ss_free(void *ptr)
{
    gmi_free(ptr);
}

void gmi_alloc_install_suitesparse(void)
{
    SuiteSparse_config.malloc_func = ss_malloc;
    SuiteSparse_config.calloc_func = ss_calloc;
    SuiteSparse_config.realloc_func = ss_realloc;
    SuiteSparse_config.free_func = ss_free;
}
