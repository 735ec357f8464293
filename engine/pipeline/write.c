/*
 * The artifacts of SPEC section 4 through the caller's sinks (report.json is the caller's).
 *
 * With a concurrent writer (gm_artifact_writer.concurrent) two threads share the artifacts,
 * each taking the next one from a list sorted by size, largest first: formatting, hashing
 * and the system calls of one artifact run beside another's (measured through geomaskd on
 * Igea 33K at 512², all outputs: the write stage 0.11 s one at a time, most of it the two
 * 12.8 MB surfaces). Opens and closes stay on the calling thread, in the order a
 * sequential write has, so the artifacts are listed the same way. The texture's PNG, when it
 * is not a kept result's, is encoded by the helper thread first, beside the calling thread's
 * first surface; the artifacts that embed it wait for it.
 */
#include <math.h>
#include <stdatomic.h>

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

typedef struct write_item {
    unsigned mask;
    const char *name;
    write_fn fn;
    int rank; /* 0 = the largest: taken first */
    int png;  /* reads r->texture_png (texture_png() first) */
} write_item;

enum { MAX_ITEMS = 8 };

/* Two lists, each in order of size: the items that do not read the texture's PNG (q = 0)
 * and those that do (q = 1), which wait until the helper thread has encoded it. */
typedef struct share {
    gm_result *r;
    const gm_job *job;
    const write_item *const *item; /* the caller's list */
    gm_sink sink[MAX_ITEMS];
    gm_status st[MAX_ITEMS];
    gm_error err[MAX_ITEMS];
    size_t n[2];
    size_t order[2][MAX_ITEMS];
    atomic_size_t next[2]; /* the next item to take from each list */
    int encode;            /* texture_png() is still to run */
    gm_status png_st;
    gm_error png_err;
} share;

static void take_items(share *s, int q)
{
    for (size_t k; (k = atomic_fetch_add(&s->next[q], 1)) < s->n[q];) {
        size_t i = s->order[q][k];
        gm_error_clear(&s->err[i]);
        if (q && s->png_st != GM_OK) { /* the PNG they read could not be made */
            s->st[i] = s->png_st;
            s->err[i] = s->png_err;
            continue;
        }
        s->st[i] = s->item[i]->fn(s->r, s->job, &s->sink[i], &s->err[i]);
    }
}

/* The PNG (when still to make), then both lists. */
static void *take_main(void *arg)
{
    share *s = arg;
    if (s->encode) {
        gm_error_clear(&s->png_err);
        s->png_st = texture_png(s->r, s->job, &s->png_err);
    }
    take_items(s, 0);
    take_items(s, 1);
    return NULL;
}

/* Every item opened, written on two threads, closed; the first failure (in list order) is
 * the one reported. encode: the texture's PNG is still to make (texture_png), which the
 * helper thread does first while the calling thread starts on the surfaces. */
static gm_status write_shared(gm_result *r, const gm_job *job, const gm_artifact_writer *w,
                              const write_item *const *item, size_t n, int encode, gmi_ticker *tk,
                              gm_error *err)
{
    share *s = gmi_calloc(1, sizeof *s);
    if (!s)
        return gmi_error_nomem(err, "artifacts");
    s->r = r;
    s->job = job;
    s->encode = encode;
    s->item = item;
    atomic_init(&s->next[0], 0);
    atomic_init(&s->next[1], 0);
    size_t opened = 0;
    gm_status st = GM_OK;
    for (; opened < n; opened++)
        if ((st = w->open(w->user, item[opened]->name, &s->sink[opened], err)) != GM_OK)
            break;
    if (st == GM_OK) {
        for (size_t i = 0; i < n; i++) { /* by rank: insertion into its list, n <= 8 */
            size_t *o = s->order[item[i]->png != 0], j = s->n[item[i]->png != 0]++;
            for (; j > 0 && item[o[j - 1]]->rank > item[i]->rank; j--)
                o[j] = o[j - 1];
            o[j] = i;
        }
        gmi_thread th;
        if (gmi_thread_create(&th, take_main, s) == 0) {
            take_items(s, 0);
            gmi_thread_join(&th); /* the PNG made, so the rest of list 1 may go */
            take_items(s, 1);
        } else {
            take_main(s);
        }
    }
    gm_status first = st;
    for (size_t i = 0; i < opened; i++) {
        int ok = st == GM_OK && s->st[i] == GM_OK;
        if (first == GM_OK && !ok) {
            first = s->st[i];
            *err = s->err[i];
        }
        gm_status c = w->close(w->user, item[i]->name, ok, ok ? err : NULL);
        if (first == GM_OK && c != GM_OK)
            first = c;
        if (first == GM_OK)
            first = gmi_tick_force(tk, (double)(i + 1) / (double)n);
    }
    if (first == GM_OK && s->png_st != GM_OK) { /* the relief's glb would have read it */
        first = s->png_st;
        *err = s->png_err;
    }
    gmi_free(s);
    return first;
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
    static const write_item items[] = {
        {GM_OUTPUT_SURFACE, "surface.ply", write_surface, 0, 0},
        {GM_OUTPUT_INITIAL, "initial.ply", write_initial, 1, 0},
        {GM_OUTPUT_TEXTURED_OBJ, "textured.obj", write_obj, 2, 0},
        {GM_OUTPUT_TEXTURED_OBJ, "textured.mtl", write_mtl, 6, 0},
        {GM_OUTPUT_TEXTURED_OBJ | GM_OUTPUT_TEXTURED_PLY, "texture.png", write_texture, 5, 1},
        {GM_OUTPUT_TEXTURED_PLY, "textured.ply", write_ply, 4, 0},
        {GM_OUTPUT_TEXTURED_GLB, "textured.glb", write_glb, 3, 1},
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
    size_t n = sizeof items / sizeof items[0];
    _Static_assert(sizeof items / sizeof items[0] <= MAX_ITEMS, "MAX_ITEMS");
    const write_item *sel[MAX_ITEMS];
    size_t ns = 0;
    for (size_t i = 0; i < n; i++)
        if (o & items[i].mask)
            sel[ns++] = &items[i];
    const int shared = w->concurrent && ns > 1;
    if (st == GM_OK && (o & textured) && !shared)
        st = texture_png(r, job, err);
    if (st == GM_OK && shared) {
        st = write_shared(r, job, w, sel, ns, (o & textured) != 0, &tk, err);
    } else {
        for (size_t i = 0; i < ns && st == GM_OK; i++) {
            st = write_one(r, job, w, sel[i]->name, sel[i]->fn, err);
            if (st == GM_OK)
                st = gmi_tick_force(&tk, (double)(i + 1) / (double)ns);
        }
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
