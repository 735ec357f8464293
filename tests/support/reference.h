/*
 * Helpers shared by the tests and the benchmark programs (bench/ compiles reference.c too):
 * a reference geometry and a stand-in for the daemon's field cache.
 */
#ifndef GM_TEST_REFERENCE_H
#define GM_TEST_REFERENCE_H

#include <stddef.h>
#include <stdint.h>

#include <geomask/geodesics.h>
#include <geomask/mesh.h>
#include <geomask/pipeline.h>

/* `rounds` rounds of 1:4 midpoint subdivision of m's triangulation: the same polyhedral
 * surface (every new vertex is flat), 4^rounds times the triangles; the first vertices keep
 * their indices. NULL when out of memory. */
gm_mesh *gmt_subdivide(const gm_mesh *m, int rounds);

/* k distance fields over m (k × V floats, source after source) by `method` with default
 * parameters; NULL with err set on failure (the caller frees). */
float *gmt_mesh_distances(const gm_mesh *m, gm_geodesic_method method, const gm_geosource *src,
                          size_t k, gm_error *err);

/* Distance fields kept in memory by source vertex, as the daemon keeps them on disk. */
typedef struct gmt_mem_cache {
    size_t n, cap;
    int64_t *vertex;
    float **field;
} gmt_mem_cache;

/* A gm_field_cache over mc (zero-initialised by the caller). */
gm_field_cache gmt_mem_cache_hooks(gmt_mem_cache *mc);
void gmt_mem_cache_free(gmt_mem_cache *mc);

#endif
