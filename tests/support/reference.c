#include "reference.h"

#include <stdlib.h>
#include <string.h>

/* Midpoints are keyed by edge in an open-addressing table. */
static uint32_t midpoint(uint64_t *key, uint32_t *val, size_t cap, double *pos, size_t *nv,
                         uint32_t a, uint32_t b)
{
    uint64_t k = a < b ? ((uint64_t)a << 32 | b) : ((uint64_t)b << 32 | a);
    size_t h = (size_t)((k * 0x9E3779B97F4A7C15ULL) >> 20) & (cap - 1);
    while (key[h] != UINT64_MAX && key[h] != k)
        h = (h + 1) & (cap - 1);
    if (key[h] != k) {
        key[h] = k;
        val[h] = (uint32_t)*nv;
        for (int d = 0; d < 3; d++)
            pos[3 * *nv + d] = 0.5 * (pos[3 * a + d] + pos[3 * b + d]);
        (*nv)++;
    }
    return val[h];
}

gm_mesh *gmt_subdivide(const gm_mesh *m, int rounds)
{
    size_t nv = gm_mesh_vertex_count(m), nt = gm_mesh_triangle_count(m);
    double *pos = malloc(3 * nv * sizeof *pos);
    uint32_t *tri = malloc(3 * nt * sizeof *tri), *off = NULL;
    gm_mesh *out = NULL;
    if (!pos || !tri)
        goto done;
    memcpy(pos, gm_mesh_positions(m), 3 * nv * sizeof *pos);
    memcpy(tri, gm_mesh_triangles(m), 3 * nt * sizeof *tri);
    for (int round = 0; round < rounds; round++) {
        size_t cap = 1;
        while (cap < 4 * 3 * nt)
            cap *= 2;
        uint64_t *key = malloc(cap * sizeof *key);
        uint32_t *val = malloc(cap * sizeof *val), *t2 = malloc(12 * nt * sizeof *t2);
        double *p2 = realloc(pos, 3 * (nv + 3 * nt) * sizeof *pos);
        if (p2)
            pos = p2;
        if (!key || !val || !t2 || !p2) {
            free(key), free(val), free(t2);
            goto done;
        }
        memset(key, 0xff, cap * sizeof *key);
        for (size_t t = 0; t < nt; t++) {
            uint32_t a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
            uint32_t ab = midpoint(key, val, cap, pos, &nv, a, b);
            uint32_t bc = midpoint(key, val, cap, pos, &nv, b, c);
            uint32_t ca = midpoint(key, val, cap, pos, &nv, c, a);
            uint32_t q[12] = {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca};
            memcpy(t2 + 12 * t, q, sizeof q);
        }
        free(key);
        free(val);
        free(tri);
        tri = t2;
        nt *= 4;
    }
    off = malloc((nt + 1) * sizeof *off);
    if (!off)
        goto done;
    for (size_t t = 0; t <= nt; t++)
        off[t] = (uint32_t)(3 * t);
    gm_mesh_create(pos, nv, off, tri, nt, &out, NULL);
done:
    free(pos);
    free(tri);
    free(off);
    return out;
}

static int mc_load(void *user, const gm_geofield_header *key, float *field)
{
    gmt_mem_cache *m = user;
    for (size_t i = 0; i < m->n; i++)
        if (m->vertex[i] == key->source_vertex) {
            memcpy(field, m->field[i], key->count * sizeof *field);
            return 1;
        }
    return 0;
}

static void mc_store(void *user, const gm_geofield_header *key, const float *field)
{
    gmt_mem_cache *m = user;
    if (m->n == m->cap) {
        size_t cap = m->cap ? 2 * m->cap : 32;
        int64_t *v = realloc(m->vertex, cap * sizeof *v);
        if (v)
            m->vertex = v;
        float **f = realloc(m->field, cap * sizeof *f);
        if (f)
            m->field = f;
        if (!v || !f)
            return; /* a cache may forget */
        m->cap = cap;
    }
    float *copy = malloc(key->count * sizeof *copy);
    if (!copy)
        return;
    memcpy(copy, field, key->count * sizeof *copy);
    m->vertex[m->n] = key->source_vertex;
    m->field[m->n++] = copy;
}

gm_field_cache gmt_mem_cache_hooks(gmt_mem_cache *mc)
{
    return (gm_field_cache){mc, mc_load, mc_store};
}

void gmt_mem_cache_free(gmt_mem_cache *mc)
{
    for (size_t i = 0; i < mc->n; i++)
        free(mc->field[i]);
    free(mc->field);
    free(mc->vertex);
    memset(mc, 0, sizeof *mc);
}

float *gmt_mesh_distances(const gm_mesh *m, gm_geodesic_method method, const gm_geosource *src,
                          size_t k, gm_error *err)
{
    gm_geodesic_params p = {.method = method};
    gm_geosurface *s = NULL;
    float *d = malloc(k * gm_mesh_vertex_count(m) * sizeof *d);
    if (!d || gm_geosurface_from_mesh(m, &p, &s, err) != GM_OK ||
        gm_geodesics_compute(s, src, k, d, GM_STAGE_GEODESICS_MESH, NULL, err) != GM_OK) {
        free(d);
        d = NULL;
    }
    gm_geosurface_free(s);
    return d;
}
