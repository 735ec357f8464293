/* The artifacts of SPEC section 4 through the caller's sinks (report.json is the caller's). */
#include <math.h>

#include <geomask/io.h>
#include <geomask/relief.h>

#include "io/io_internal.h"
#include "pipeline/pipeline_internal.h"

typedef gm_status (*write_fn)(const gm_result *r, const gm_job *job, const gm_sink *s,
                              gm_error *err);

static gm_status write_surface(const gm_result *r, const gm_job *job, const gm_sink *s,
                               gm_error *err)
{
    return gm_write_surface_ply(job->image, r->surface, s, err);
}

static gm_status write_initial(const gm_result *r, const gm_job *job, const gm_sink *s,
                               gm_error *err)
{
    return gm_write_surface_ply(job->image, r->initial, s, err);
}

static gm_status write_obj(const gm_result *r, const gm_job *job, const gm_sink *s, gm_error *err)
{
    return gm_write_textured_obj(job->mesh, r->uv, r->uv_state, r->face_textured, "textured.mtl",
                                 "geomask", s, err);
}

static gm_status write_mtl(const gm_result *r, const gm_job *job, const gm_sink *s, gm_error *err)
{
    (void)r;
    (void)job;
    return gm_write_mtl("geomask", "texture.png", s, err);
}

static gm_status write_texture(const gm_result *r, const gm_job *job, const gm_sink *s,
                               gm_error *err)
{
    (void)job;
    if (s->write(s->user, r->texture_png.data, r->texture_png.size) != 0)
        return gmi_error(err, GM_E_CALLBACK, "writing the PNG: the sink reported a failure");
    return GM_OK;
}

static gm_status write_ply(const gm_result *r, const gm_job *job, const gm_sink *s, gm_error *err)
{
    return gm_write_textured_ply(job->mesh, r->uv, r->uv_state, job->image, "texture.png", s, err);
}

static gm_status write_glb(const gm_result *r, const gm_job *job, const gm_sink *s, gm_error *err)
{
    (void)job;
    return gmi_io_write_textured_glb_png(job->mesh, r->uv, r->uv_state, r->face_textured,
                                         r->texture_png.data, r->texture_png.size, s, err);
}

/*
 * The texture as PNG into r->texture_png, once per job for texture.png and the glbs:
 * libpng's deflate of a 512² image takes 60-90 ms here, half the write stage, and the
 * glb embeds the same file. A kept result (gm_job.previous) that encoded the same image
 * (by content digest) gives its bytes instead, so a re-run on one image (a moved pin on
 * the web page) encodes nothing; the bytes are the same either way.
 */
static gm_status texture_png(gm_result *r, const gm_job *job, gm_error *err)
{
    const uint8_t *digest = gm_image_digest(job->image);
    const gm_result *p = job->previous;
    if (r->texture_png.size && !memcmp(r->texture_digest, digest, sizeof r->texture_digest))
        return GM_OK;
    gm_membuf_free(&r->texture_png);
    gm_status st;
    if (p && p->texture_png.size && !memcmp(p->texture_digest, digest, sizeof p->texture_digest)) {
        st = gm_membuf_append(&r->texture_png, p->texture_png.data, p->texture_png.size);
        if (st != GM_OK)
            st = gmi_error_nomem(err, "the texture");
    } else {
        gm_sink sink = gm_membuf_sink(&r->texture_png);
        st = gm_image_write_png(job->image, &sink, err);
        if (st == GM_E_CALLBACK) /* a membuf sink fails only when it cannot grow */
            st = gmi_error_nomem(err, "the texture");
    }
    if (st != GM_OK) {
        gm_membuf_free(&r->texture_png);
        return st;
    }
    memcpy(r->texture_digest, digest, sizeof r->texture_digest);
    return GM_OK;
}

static gm_status write_one(const gm_result *r, const gm_job *job, const gm_artifact_writer *w,
                           const char *name, write_fn fn, gm_error *err)
{
    gm_sink sink;
    gm_status st = w->open(w->user, name, &sink, err);
    if (st != GM_OK)
        return st;
    st = fn(r, job, &sink, err);
    gm_status cst = w->close(w->user, name, st == GM_OK, st == GM_OK ? err : NULL);
    return st != GM_OK ? st : cst;
}

/* relief.ply and relief.glb from one displaced mesh, through the textured writers. */
static gm_status write_relief(gm_result *r, const gm_job *job, const gm_artifact_writer *w,
                              unsigned o, gm_error *err)
{
    const gm_params *p = &job->params;
    gm_relief_params rp = {p->relief_amplitude, p->relief_scale, p->relief_subdivide};
    gm_relief rel;
    double t0 = gmi_now();
    gm_status st = gm_relief_build(job->mesh, r->uv, r->uv_state, r->face_textured, job->image, &rp,
                                   &rel, err);
    if (st != GM_OK)
        return st;
    size_t nv = gm_mesh_vertex_count(rel.mesh);
    r->info.relief_vertices = (int64_t)nv;
    r->info.relief_triangles = (int64_t)gm_mesh_triangle_count(rel.mesh);
    r->info.relief_mean_edge = rel.mean_edge;
    r->info.relief_subdivide = gm_mesh_is_cloud(job->mesh) ? 0 : p->relief_subdivide;
    for (size_t v = 0; v < nv; v++)
        if (fabs(rel.displacement[v]) > r->info.relief_max_displacement)
            r->info.relief_max_displacement = fabs(rel.displacement[v]);
    for (int i = 0; i < 2 && st == GM_OK; i++) {
        if (!(o & (i ? GM_OUTPUT_RELIEF_GLB : GM_OUTPUT_RELIEF_PLY)))
            continue;
        const char *name = i ? "relief.glb" : "relief.ply";
        gm_sink sink;
        st = w->open(w->user, name, &sink, err);
        if (st != GM_OK)
            break;
        st = i ? gmi_io_write_textured_glb_png(rel.mesh, rel.uv, rel.has_uv, NULL,
                                               r->texture_png.data, r->texture_png.size, &sink, err)
               : gm_write_textured_ply(rel.mesh, rel.uv, rel.has_uv, job->image, "texture.png",
                                       &sink, err);
        gm_status cst = w->close(w->user, name, st == GM_OK, st == GM_OK ? err : NULL);
        st = st != GM_OK ? st : cst;
    }
    gm_relief_free(&rel);
    r->info.relief_seconds = gmi_now() - t0;
    return st;
}

gm_status gm_pipeline_write(gm_result *r, const gm_job *job, const gm_artifact_writer *w,
                            const gm_progress *progress, gm_error *err)
{
    unsigned o = job->params.outputs;
    if (job->initial_only)
        o &= GM_OUTPUT_INITIAL;
    if (gm_mesh_is_cloud(job->mesh)) /* OBJ and glTF need faces: a cloud has none */
        o &= ~(unsigned)(GM_OUTPUT_TEXTURED_OBJ | GM_OUTPUT_TEXTURED_GLB | GM_OUTPUT_RELIEF_GLB);
    if (job->params.relief_amplitude == 0) /* relief only when asked for */
        o &= ~(unsigned)(GM_OUTPUT_RELIEF_PLY | GM_OUTPUT_RELIEF_GLB);
    const struct {
        unsigned mask;
        const char *name;
        write_fn fn;
    } items[] = {
        {GM_OUTPUT_SURFACE, "surface.ply", write_surface},
        {GM_OUTPUT_INITIAL, "initial.ply", write_initial},
        {GM_OUTPUT_TEXTURED_OBJ, "textured.obj", write_obj},
        {GM_OUTPUT_TEXTURED_OBJ, "textured.mtl", write_mtl},
        {GM_OUTPUT_TEXTURED_OBJ | GM_OUTPUT_TEXTURED_PLY, "texture.png", write_texture},
        {GM_OUTPUT_TEXTURED_PLY, "textured.ply", write_ply},
        {GM_OUTPUT_TEXTURED_GLB, "textured.glb", write_glb},
    };
    gmi_ticker tk;
    gmi_ticker_init(&tk, progress, GM_STAGE_WRITE);
    double t0 = gmi_now();
    gmi_account *caller = gmi_account_current();
    gmi_account_enter(&r->account);
    gmi_account_mark(&r->account);
    gm_status st = gmi_tick_force(&tk, 0.0);
    const unsigned textured = GM_OUTPUT_TEXTURED_OBJ | GM_OUTPUT_TEXTURED_PLY |
                              GM_OUTPUT_TEXTURED_GLB | GM_OUTPUT_RELIEF_GLB;
    if (st == GM_OK && (o & textured))
        st = texture_png(r, job, err);
    size_t n = sizeof items / sizeof items[0];
    for (size_t i = 0; i < n && st == GM_OK; i++) {
        if (!(o & items[i].mask))
            continue;
        st = write_one(r, job, w, items[i].name, items[i].fn, err);
        if (st == GM_OK)
            st = gmi_tick_force(&tk, (double)(i + 1) / (double)n);
    }
    if (st == GM_OK && (o & (GM_OUTPUT_RELIEF_PLY | GM_OUTPUT_RELIEF_GLB)))
        st = write_relief(r, job, w, o, err);
    r->info.seconds[GM_STAGE_WRITE] = gmi_now() - t0;
    r->info.total_seconds += r->info.seconds[GM_STAGE_WRITE];
    r->info.memory_stage_peak[GM_STAGE_WRITE] = gmi_account_mark(&r->account);
    r->info.memory_peak = atomic_load(&r->account.high);
    gmi_account_enter(caller);
    return st;
}
