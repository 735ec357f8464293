/*
 * Stage uv (SPEC section 2.6): texture coordinates from the final positions, the faces
 * written with the texture, and the metrics of SPEC section 3 — over every triangle that
 * is written with uv and, separately, over the matched region. Coordinates are rounded
 * here to the 9 significant digits the writers print (gmi_round9: the value strtod reads
 * from "%.9g", without the C library's conversions), so that the metrics describe the
 * file a user gets (a sliver of collinear matches became a different sliver after
 * rounding, and conformal_mean could not be reproduced from the written OBJ).
 */
#include <math.h>
#include <string.h>

#include "core/decimal.h"
#include "pipeline/pipeline_internal.h"

/* uv and their state from the final positions: inside the image only (a position
 * outside would sample whatever the viewer's wrap mode repeats there). */
static void coordinates(gmi_run *x)
{
    gm_result *r = x->r;
    for (size_t v = 0; v < x->nv; v++) {
        double *p = r->uvpx + 2 * v;
        int ok = r->uv_state[v] && isfinite(p[0]) && isfinite(p[1]) && p[0] >= 0 && p[1] >= 0 &&
                 p[0] <= (double)x->w && p[1] <= (double)x->h;
        if (!ok) {
            r->uv_state[v] = 0;
            r->uv[2 * v] = r->uv[2 * v + 1] = 0;
            p[0] = p[1] = GMI_NAN;
            continue;
        }
        double u = gmi_round9(p[0] / (double)x->w), w = gmi_round9(1.0 - p[1] / (double)x->h);
        r->uv[2 * v] = u;
        r->uv[2 * v + 1] = w;
        p[0] = u * (double)x->w;
        p[1] = (1.0 - w) * (double)x->h;
    }
}

static gm_status fill_state(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    gm_result *r = x->r;
    if (x->model != GM_MODEL_CAMERA && job->params.uv_solve == GM_UV_SOLVE_NONE &&
        job->params.uv_fill == GM_UV_FILL_HARMONIC) {
        /* the paper's uv: the matches, and a harmonic fill of the holes between them */
        uint8_t *holes = gmi_malloc_array(x->nv ? x->nv : 1, 1);
        if (!holes)
            return gmi_error_nomem(err, "texture coordinates");
        size_t n = 0, filled = 0;
        gm_status st = gm_uv_holes(job->mesh, x->has_data, 0.05, holes, &n, err);
        if (st == GM_OK)
            st = gm_uv_compute(job->mesh, r->pixels, x->w, x->h, GM_UV_FILL_HARMONIC, holes, r->uv,
                               r->uv_state, &filled, err);
        gmi_free(holes);
        if (st != GM_OK)
            return st;
        for (size_t v = 0; v < x->nv; v++)
            if (r->uv_state[v] == 2) {
                r->uvpx[2 * v] = r->uv[2 * v] * (double)x->w;
                r->uvpx[2 * v + 1] = (1.0 - r->uv[2 * v + 1]) * (double)x->h;
            }
        return GM_OK;
    }
    for (size_t v = 0; v < x->nv; v++)
        r->uv_state[v] = !isfinite(r->uvpx[2 * v]) ? 0 : x->has_data[v] ? 1 : 2;
    return GM_OK;
}

gm_status gmi_run_texture(gmi_run *x, gm_error *err)
{
    const gm_job *job = x->job;
    gm_result *r = x->r;
    gmi_ticker tk;
    double t0;
    gm_status st = gmi_stage_begin(x, GM_STAGE_UV, &tk, &t0);
    if (st != GM_OK)
        return st;
    size_t nf = gm_mesh_face_count(job->mesh), nt = gm_mesh_triangle_count(job->mesh);
    r->uv = gmi_malloc_array(x->nv ? 2 * x->nv : 2, sizeof(double));
    r->uv_state = gmi_malloc_array(x->nv ? x->nv : 1, 1);
    r->face_textured = gmi_malloc_array(nf ? nf : 1, 1);
    uint8_t *tri_w = gmi_malloc_array(nt ? nt : 1, 1), *tri_m = gmi_malloc_array(nt ? nt : 1, 1);
    if (!r->uv || !r->uv_state || !r->face_textured || !tri_w || !tri_m) {
        st = gmi_error_nomem(err, "texture coordinates");
        goto done;
    }
    if ((st = fill_state(x, err)) != GM_OK)
        goto done;
    coordinates(x);
    gm_result_info *in = &r->info;
    in->filled = in->without_uv = 0;
    for (size_t v = 0; v < x->nv; v++) {
        in->filled += r->uv_state[v] == 2;
        in->without_uv += r->uv_state[v] == 0 && gm_mesh_vertex_in_face(job->mesh, v);
    }
    const uint32_t *off = gm_mesh_face_offsets(job->mesh), *idx = gm_mesh_face_indices(job->mesh);
    const uint32_t *tface = gm_mesh_triangle_faces(job->mesh), *tri = gm_mesh_triangles(job->mesh);
    for (size_t f = 0; f < nf; f++) {
        int ok = 1;
        for (uint32_t k = off[f]; k < off[f + 1] && ok; k++)
            ok = r->uv_state[idx[k]] != 0;
        r->face_textured[f] = (uint8_t)ok;
    }
    for (size_t t = 0; x->tri_visible && tface && t < nt; t++)
        if (!x->tri_visible[t])
            r->face_textured[tface[t]] = 0;
    in->untextured_faces = 0;
    for (size_t f = 0; f < nf; f++)
        in->untextured_faces += !r->face_textured[f];
    for (size_t t = 0; t < nt; t++) {
        const uint32_t *c = tri + 3 * t;
        if (tface) /* a mesh: as its polygon is written */
            tri_w[t] = r->face_textured[tface[t]];
        else /* a point cloud (no polygons): its triangulation's triangle, as a face would be */
            tri_w[t] = r->uv_state[c[0]] && r->uv_state[c[1]] && r->uv_state[c[2]] &&
                       (!x->tri_visible || x->tri_visible[t]);
        tri_m[t] = tri_w[t] && x->has_data[c[0]] && x->has_data[c[1]] && x->has_data[c[2]];
    }
    gm_metrics_input mi = {job->mesh, x->w,    x->h,        r->surface, x->cons,
                           x->k,      r->uvpx, x->has_data, tri_w,      in->diag};
    if ((st = gm_metrics_compute(&mi, &in->metrics, err)) != GM_OK)
        goto done;
    mi.triangle = tri_m;
    if ((st = gm_metrics_compute(&mi, &in->metrics_matched, err)) != GM_OK)
        goto done;
    st = gmi_stage_end(x, GM_STAGE_UV, &tk, t0);
done:
    gmi_free(tri_w), gmi_free(tri_m);
    return st;
}
