/*
 * Texture coordinates and the harmonic fill of unmatched vertices (SPEC section 2.6).
 * Uniform weights keep the fill well defined on any polygon mesh (cotan weights need
 * triangles and go negative on obtuse ones); the fill only covers the few vertices the
 * matching left out, next to matched ones.
 */
#include <math.h>
#include <string.h>

#include <geomask/uv.h>

#include "core/internal.h"
#include "solver/solver.h"

const char *gm_uv_fill_name(gm_uv_fill f)
{
    return f == GM_UV_FILL_NONE ? "none" : "harmonic";
}

const char *gm_uv_solve_name(gm_uv_solve_mode m)
{
    return m == GM_UV_SOLVE_NONE   ? "none"
           : m == GM_UV_SOLVE_ASAP ? "asap"
           : m == GM_UV_SOLVE_AUTO ? "auto"
                                   : "arap";
}

int gm_uv_solve_parse(const char *name, gm_uv_solve_mode *out)
{
    if (!strcmp(name, "arap"))
        *out = GM_UV_SOLVE_ARAP;
    else if (!strcmp(name, "none"))
        *out = GM_UV_SOLVE_NONE;
    else if (!strcmp(name, "asap"))
        *out = GM_UV_SOLVE_ASAP;
    else if (!strcmp(name, "auto"))
        *out = GM_UV_SOLVE_AUTO;
    else
        return -1;
    return 0;
}

int gm_uv_fill_parse(const char *name, gm_uv_fill *out)
{
    if (!strcmp(name, "harmonic"))
        *out = GM_UV_FILL_HARMONIC;
    else if (!strcmp(name, "none"))
        *out = GM_UV_FILL_NONE;
    else
        return -1;
    return 0;
}

/* Mark free vertices reachable from a fixed one (a component without any fixed vertex has
 * no harmonic extension). */
static size_t reachable_free(size_t nv, const uint32_t *off, const uint32_t *nb,
                             const uint8_t *state, const uint8_t *in_face, const uint8_t *fillable,
                             int32_t *slot, uint32_t *queue)
{
    size_t head = 0, tail = 0, nfree = 0;
    for (size_t v = 0; v < nv; v++) {
        slot[v] = -1;
        if (state[v] == 1)
            queue[tail++] = (uint32_t)v;
    }
    while (head < tail) {
        uint32_t v = queue[head++];
        for (uint32_t p = off[v]; p < off[v + 1]; p++) {
            uint32_t u = nb[p];
            if (state[u] == 0 && in_face[u] && slot[u] < 0 && (!fillable || fillable[u])) {
                slot[u] = (int32_t)nfree++;
                queue[tail++] = u;
            }
        }
    }
    return nfree;
}

static gm_status harmonic(const gm_mesh *mesh, const uint8_t *fillable, double *uv, uint8_t *state,
                          size_t *filled, gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh);
    uint32_t *off = NULL, *nb = NULL;
    gm_status st = gm_mesh_adjacency(mesh, &off, &nb, err);
    if (st != GM_OK)
        return st;
    int32_t *slot = gmi_malloc_array(nv ? nv : 1, sizeof *slot);
    uint32_t *queue = gmi_malloc_array(nv ? nv : 1, sizeof *queue);
    uint8_t *in_face = gmi_malloc_array(nv ? nv : 1, 1);
    gmi_triplets t = {0};
    gmi_spmat *a = NULL;
    gmi_symbolic *sym = NULL;
    gmi_factor *fac = NULL;
    double *rhs = NULL;
    if (!slot || !queue || !in_face) {
        st = gmi_error_nomem(err, "harmonic fill");
        goto done;
    }
    for (size_t v = 0; v < nv; v++)
        in_face[v] = (uint8_t)gm_mesh_vertex_in_face(mesh, v);
    size_t nfree = reachable_free(nv, off, nb, state, in_face, fillable, slot, queue);
    if (nfree == 0)
        goto done;
    rhs = gmi_calloc(2 * nfree, sizeof *rhs);
    if (!rhs || (st = gmi_triplets_init(&t, (int64_t)nfree, 8 * nfree, err)) != GM_OK) {
        st = st != GM_OK ? st : gmi_error_nomem(err, "harmonic fill");
        goto done;
    }
    for (size_t v = 0; v < nv && st == GM_OK; v++) {
        if (slot[v] < 0)
            continue;
        int64_t i = slot[v];
        double deg = 0;
        for (uint32_t p = off[v]; p < off[v + 1] && st == GM_OK; p++) {
            uint32_t u = nb[p];
            if (slot[u] >= 0) {
                deg += 1;
                if (slot[u] > i)
                    st = gmi_triplets_add(&t, i, slot[u], -1.0);
            } else if (state[u] == 1) {
                deg += 1;
                rhs[i] += uv[2 * u];
                rhs[nfree + (size_t)i] += uv[2 * u + 1];
            } /* neighbours without uv that cannot be filled do not pull */
        }
        if (st == GM_OK)
            st = gmi_triplets_add(&t, i, i, deg);
    }
    if (st != GM_OK) {
        st = st == GM_E_NOMEM ? gmi_error_nomem(err, "harmonic fill") : st;
        goto done;
    }
    if ((st = gmi_spmat_from_triplets(&t, &a, err)) != GM_OK ||
        (st = gmi_symbolic_create(a, NULL, GMI_ORDER_AMD, 0, &sym, NULL, err)) != GM_OK ||
        (st = gmi_factor_create(sym, a, &fac, err)) != GM_OK ||
        (st = gmi_factor_solve(fac, 2, rhs, rhs, err)) != GM_OK)
        goto done;
    for (size_t v = 0; v < nv; v++) {
        if (slot[v] < 0)
            continue;
        uv[2 * v] = rhs[slot[v]];
        uv[2 * v + 1] = rhs[nfree + (size_t)slot[v]];
        state[v] = 2;
    }
    *filled = nfree;
done:
    gmi_factor_free(fac);
    gmi_symbolic_free(sym);
    gmi_spmat_free(a);
    gmi_triplets_free(&t);
    gmi_free(rhs);
    gmi_free(slot);
    gmi_free(queue);
    gmi_free(in_face);
    gm_mesh_adjacency_free(off, nb);
    return st;
}

gm_status gm_uv_compute(const gm_mesh *mesh, const double *pixel, int64_t width, int64_t height,
                        gm_uv_fill fill, const uint8_t *fillable, double *uv, uint8_t *state,
                        size_t *filled, gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh);
    *filled = 0;
    if (width < 1 || height < 1)
        return gmi_error(err, GM_E_INVALID_ARG, "gm_uv_compute: empty image");
    for (size_t v = 0; v < nv; v++) {
        double x = pixel[2 * v], y = pixel[2 * v + 1];
        if (isfinite(x) && isfinite(y)) {
            uv[2 * v] = x / (double)width;
            uv[2 * v + 1] = 1.0 - y / (double)height;
            state[v] = 1;
        } else {
            uv[2 * v] = uv[2 * v + 1] = 0.0;
            state[v] = 0;
        }
    }
    if (fill == GM_UV_FILL_NONE)
        return GM_OK;
    return harmonic(mesh, fillable, uv, state, filled, err);
}
