/* Vertex adjacency over polygon edges (CSR), for walks, breadth-first orders and fills. */
#include <stdlib.h>

#include "mesh_internal.h"

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

gm_status gm_mesh_adjacency(const gm_mesh *mesh, uint32_t **offsets, uint32_t **neighbours,
                            gm_error *err)
{
    *offsets = NULL;
    *neighbours = NULL;
    size_t nv = gm_mesh_vertex_count(mesh), nf = gm_mesh_face_count(mesh);
    const uint32_t *fo = gm_mesh_face_offsets(mesh), *fi = gm_mesh_face_indices(mesh);
    size_t ne = 2 * (size_t)fo[nf];
    uint64_t *e = gmi_malloc_array(ne ? ne : 1, sizeof *e);
    uint32_t *off = gmi_calloc(nv + 1, sizeof *off);
    if (!e || !off) {
        gmi_free(e);
        gmi_free(off);
        return gmi_error_nomem(err, "adjacency");
    }
    size_t n = 0;
    for (size_t f = 0; f < nf; f++)
        for (uint32_t p = fo[f]; p < fo[f + 1]; p++) {
            uint32_t a = fi[p], b = fi[p + 1 < fo[f + 1] ? p + 1 : fo[f]];
            e[n++] = (uint64_t)a << 32 | b;
            e[n++] = (uint64_t)b << 32 | a;
        }
    qsort(e, n, sizeof *e, cmp_u64);
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (i == 0 || e[i] != e[i - 1])
            e[m++] = e[i];
    uint32_t *nb = gmi_malloc_array(m ? m : 1, sizeof *nb);
    if (!nb) {
        gmi_free(e);
        gmi_free(off);
        return gmi_error_nomem(err, "adjacency");
    }
    for (size_t i = 0; i < m; i++) {
        off[(e[i] >> 32) + 1]++;
        nb[i] = (uint32_t)e[i];
    }
    for (size_t v = 0; v < nv; v++)
        off[v + 1] += off[v];
    gmi_free(e);
    *offsets = off;
    *neighbours = nb;
    return GM_OK;
}

void gm_mesh_adjacency_free(uint32_t *offsets, uint32_t *neighbours)
{
    gmi_free(offsets);
    gmi_free(neighbours);
}
