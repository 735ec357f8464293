/*
 * textured.glb (SPEC section 4): glTF 2.0 binary (the Khronos glTF 2.0 specification,
 * section 4.4 "GLB file format"): a 12-byte header, a JSON chunk and a BIN chunk, each
 * padded to 4 bytes. The BIN chunk holds, in order,
 *
 *   positions  float VEC3 × nv          (accessor bounds: the float values, exactly)
 *   normals    float VEC3 × nv          area-weighted over the engine's triangles, unit
 *   uv         float VEC2 × nv          (u, 1 − v): glTF's uv origin is the top left
 *   indices    uint  × 3 per triangle   textured faces, then the unseen ones
 *   texture    the image as PNG
 *
 * and the JSON describes them. The JSON is an artifact format here, written as text like
 * an MTL; the engine still links no JSON library. A vertex without uv gets (0, 0), which
 * no textured triangle uses; the unseen primitive has no TEXCOORD_0.
 */
#include <math.h>

#include <geomask/io.h>

#include "io/io_internal.h"

enum { VIEW_POS, VIEW_NRM, VIEW_UV, VIEW_TEX, VIEW_UNSEEN, VIEW_PNG, VIEWS };

typedef struct glb {
    const gm_mesh *mesh;
    const double *uv;
    const uint8_t *has_uv;
    const uint8_t *faces_in;        /* the caller's textured faces, or NULL */
    size_t nv, nt, n_tex, n_unseen; /* vertices, triangles, textured / unseen triangles */
    uint8_t *face_textured;
    float *normals; /* 3 per vertex */
    float lo[3], hi[3];
    gm_membuf own_png, json;  /* own_png: the texture when this encodes it */
    const unsigned char *png; /* the texture as PNG (own_png's or the caller's) */
    size_t png_size;
    int nomem; /* one of our own buffers could not grow */
    uint64_t view_off[VIEWS], view_len[VIEWS], bin_len;
    int view_index[VIEWS]; /* -1: not written */
} glb;

/* A sink into one of our buffers that remembers running out of memory, so that a failed
 * append reads as GM_E_NOMEM rather than as the caller's sink failing. */
typedef struct own_sink {
    gm_membuf *buf;
    int *nomem;
} own_sink;

static int own_sink_write(void *user, const void *data, size_t size)
{
    own_sink *o = user;
    if (gm_membuf_append(o->buf, data, size) == GM_OK)
        return 0;
    *o->nomem = 1;
    return -1;
}

/* Area-weighted vertex normals (the cross product of two edges is twice the area along the
 * normal), normalised; a vertex in no triangle, or only in degenerate ones, gets +z. */
static gm_status make_normals(glb *g, gm_error *err)
{
    double *acc = gmi_malloc_array(3 * (g->nv ? g->nv : 1), sizeof *acc);
    g->normals = gmi_malloc_array(3 * (g->nv ? g->nv : 1), sizeof *g->normals);
    if (!acc || !g->normals) {
        gmi_free(acc);
        return gmi_error_nomem(err, "vertex normals");
    }
    gmi_vertex_normals(gm_mesh_positions(g->mesh), g->nv, gm_mesh_triangles(g->mesh), g->nt, acc);
    for (size_t q = 0; q < 3 * g->nv; q++)
        g->normals[q] = (float)acc[q];
    gmi_free(acc);
    return GM_OK;
}

/* Which faces are textured, how many triangles each primitive gets, the position bounds. */
static gm_status classify(glb *g, gm_error *err)
{
    size_t nf = gm_mesh_face_count(g->mesh);
    g->face_textured = gmi_malloc(nf ? nf : 1);
    if (!g->face_textured)
        return gmi_error_nomem(err, "face flags");
    for (size_t f = 0; f < nf; f++)
        g->face_textured[f] =
            (uint8_t)gmi_io_face_textured(g->mesh, g->uv, g->has_uv, g->faces_in, f);
    const uint32_t *tf = gm_mesh_triangle_faces(g->mesh);
    for (size_t i = 0; i < g->nt; i++)
        g->n_tex += g->face_textured[tf[i]];
    g->n_unseen = g->nt - g->n_tex;
    const double *p = gm_mesh_positions(g->mesh);
    for (int d = 0; d < 3; d++)
        g->lo[d] = INFINITY, g->hi[d] = -INFINITY;
    for (size_t v = 0; v < g->nv; v++)
        for (int d = 0; d < 3; d++) {
            float x = (float)p[3 * v + d];
            g->lo[d] = fminf(g->lo[d], x);
            g->hi[d] = fmaxf(g->hi[d], x);
        }
    return GM_OK;
}

/* Lay out the buffer views (4-byte aligned: every size but the PNG's is a multiple of 4,
 * and the PNG comes last); a view with no data gets no index. */
static void layout(glb *g)
{
    uint64_t len[VIEWS] = {12 * (uint64_t)g->nv,       12 * (uint64_t)g->nv,
                           8 * (uint64_t)g->nv,        12 * (uint64_t)g->n_tex,
                           12 * (uint64_t)g->n_unseen, (uint64_t)g->png_size};
    if (!g->n_tex)
        len[VIEW_UV] = len[VIEW_PNG] = 0; /* nothing textured: no uv, no image */
    uint64_t off = 0;
    int index = 0;
    for (int v = 0; v < VIEWS; v++) {
        g->view_off[v] = off;
        g->view_len[v] = len[v];
        g->view_index[v] = len[v] ? index++ : -1;
        off += len[v];
    }
    g->bin_len = off;
}

static void write_floats(gmi_writer *w, const float *x, int n)
{
    for (int k = 0; k < n; k++) {
        gmi_write_str(w, k ? "," : "");
        gmi_write_exact(w, (double)x[k]);
    }
}

/* The JSON chunk's text. Accessor k is buffer view k (each view holds one accessor). */
static void write_json(gmi_writer *w, const glb *g)
{
    static const char *const type[VIEWS] = {"VEC3", "VEC3", "VEC2", "SCALAR", "SCALAR", ""};
    const int *ix = g->view_index;
    gmi_write_str(w, "{\"asset\":{\"version\":\"2.0\",\"generator\":\"geomask\"},\"scene\":0,"
                     "\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0,\"name\":\"geomask\"}],"
                     "\"meshes\":[{\"name\":\"geomask\",\"primitives\":[");
    int material = 0;
    if (g->n_tex)
        gmi_writef(w,
                   "{\"attributes\":{\"POSITION\":%d,\"NORMAL\":%d,\"TEXCOORD_0\":%d},"
                   "\"indices\":%d,\"material\":%d,\"mode\":4}",
                   ix[VIEW_POS], ix[VIEW_NRM], ix[VIEW_UV], ix[VIEW_TEX], material++);
    if (g->n_unseen)
        gmi_writef(w,
                   "%s{\"attributes\":{\"POSITION\":%d,\"NORMAL\":%d},\"indices\":%d,"
                   "\"material\":%d,\"mode\":4}",
                   g->n_tex ? "," : "", ix[VIEW_POS], ix[VIEW_NRM], ix[VIEW_UNSEEN], material);
    gmi_write_str(w, "]}],\"materials\":[");
    if (g->n_tex)
        gmi_write_str(w, "{\"name\":\"geomask\",\"pbrMetallicRoughness\":{\"baseColorTexture\":"
                         "{\"index\":0},\"metallicFactor\":0,\"roughnessFactor\":1},"
                         "\"doubleSided\":true}");
    if (g->n_unseen) {
        /* glTF colour factors are linear: the sRGB grey of the other artifacts, decoded */
        double s = GM_IO_UNSEEN_GREY;
        double lin = s <= 0.04045 ? s / 12.92 : pow((s + 0.055) / 1.055, 2.4);
        float c[4] = {(float)lin, (float)lin, (float)lin, 1.0f};
        gmi_writef(w, "%s{\"name\":\"%s\",\"pbrMetallicRoughness\":{\"baseColorFactor\":[",
                   g->n_tex ? "," : "", GM_IO_UNSEEN_MATERIAL);
        write_floats(w, c, 4);
        gmi_write_str(w, "],\"metallicFactor\":0,\"roughnessFactor\":1},\"doubleSided\":true}");
    }
    gmi_write_str(w, "]");
    if (g->n_tex)
        /* LINEAR / LINEAR_MIPMAP_LINEAR, CLAMP_TO_EDGE: the image ends at its border */
        gmi_writef(w,
                   ",\"textures\":[{\"sampler\":0,\"source\":0}],\"samplers\":[{\"magFilter\":"
                   "9729,\"minFilter\":9987,\"wrapS\":33071,\"wrapT\":33071}],\"images\":[{"
                   "\"name\":\"texture\",\"bufferView\":%d,\"mimeType\":\"image/png\"}]",
                   ix[VIEW_PNG]);
    gmi_write_str(w, ",\"accessors\":[");
    const char *sep = "";
    for (int v = 0; v < VIEW_PNG; v++) {
        if (ix[v] < 0)
            continue;
        int scalar = v == VIEW_TEX || v == VIEW_UNSEEN;
        uint64_t count = scalar ? g->view_len[v] / 4 : g->nv;
        gmi_writef(w, "%s{\"bufferView\":%d,\"componentType\":%d,\"count\":%llu,\"type\":\"%s\"",
                   sep, ix[v], scalar ? 5125 : 5126, (unsigned long long)count, type[v]);
        if (v == VIEW_POS) { /* required for POSITION, and checked against the data */
            gmi_write_str(w, ",\"min\":[");
            write_floats(w, g->lo, 3);
            gmi_write_str(w, "],\"max\":[");
            write_floats(w, g->hi, 3);
            gmi_write_str(w, "]");
        }
        gmi_write_str(w, "}");
        sep = ",";
    }
    gmi_write_str(w, "],\"bufferViews\":[");
    sep = "";
    for (int v = 0; v < VIEWS; v++) {
        if (ix[v] < 0)
            continue;
        gmi_writef(w, "%s{\"buffer\":0,\"byteOffset\":%llu,\"byteLength\":%llu", sep,
                   (unsigned long long)g->view_off[v], (unsigned long long)g->view_len[v]);
        if (v != VIEW_PNG) /* ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER */
            gmi_writef(w, ",\"target\":%d", v == VIEW_TEX || v == VIEW_UNSEEN ? 34963 : 34962);
        gmi_write_str(w, "}");
        sep = ",";
    }
    gmi_writef(w, "],\"buffers\":[{\"byteLength\":%llu}]}", (unsigned long long)g->bin_len);
}

static void write_indices(gmi_writer *w, const glb *g, int textured)
{
    const uint32_t *t = gm_mesh_triangles(g->mesh), *tf = gm_mesh_triangle_faces(g->mesh);
    for (size_t i = 0; i < g->nt && !w->failed; i++)
        if (g->face_textured[tf[i]] == textured)
            for (int k = 0; k < 3; k++)
                gmi_write_u32le(w, t[3 * i + k]);
}

static void write_bin(gmi_writer *w, const glb *g)
{
    const double *p = gm_mesh_positions(g->mesh);
    for (size_t k = 0; k < 3 * g->nv && !w->failed; k++)
        gmi_write_f32le(w, (float)p[k]);
    for (size_t k = 0; k < 3 * g->nv && !w->failed; k++)
        gmi_write_f32le(w, g->normals[k]);
    for (size_t v = 0; g->n_tex && v < g->nv && !w->failed; v++) {
        int has = !g->has_uv || g->has_uv[v];
        gmi_write_f32le(w, has ? (float)g->uv[2 * v] : 0.0f);
        gmi_write_f32le(w, has ? (float)(1.0 - g->uv[2 * v + 1]) : 0.0f);
    }
    write_indices(w, g, 1);
    write_indices(w, g, 0);
    if (g->n_tex)
        gmi_write(w, g->png, g->png_size);
}

/* Header, JSON chunk (padded with blanks), BIN chunk (padded with zeros). */
static gm_status emit(glb *g, const gm_sink *sink, gm_error *err)
{
    own_sink os = {&g->json, &g->nomem};
    gm_sink js = {own_sink_write, &os};
    gmi_writer w;
    gmi_writer_init(&w, &js);
    write_json(&w, g);
    while (!w.failed && (w.used + g->json.size) % 4)
        gmi_write(&w, " ", 1);
    gm_status st = gmi_writer_finish(&w, err);
    if (st != GM_OK)
        return g->nomem ? gmi_error_nomem(err, "the glTF JSON") : st;
    uint64_t bin_padded = (g->bin_len + 3) / 4 * 4;
    uint64_t total = 12 + 8 + (uint64_t)g->json.size + 8 + bin_padded;
    if (total > UINT32_MAX)
        return gmi_error(err, GM_E_LIMIT, "the glTF binary would be %llu bytes, over 4 GiB",
                         (unsigned long long)total);
    gmi_writer_init(&w, sink);
    gmi_write_u32le(&w, 0x46546C67u); /* "glTF" */
    gmi_write_u32le(&w, 2);
    gmi_write_u32le(&w, (uint32_t)total);
    gmi_write_u32le(&w, (uint32_t)g->json.size);
    gmi_write_u32le(&w, 0x4E4F534Au); /* "JSON" */
    gmi_write(&w, g->json.data, g->json.size);
    gmi_write_u32le(&w, (uint32_t)bin_padded);
    gmi_write_u32le(&w, 0x004E4942u); /* "BIN\0" */
    write_bin(&w, g);
    static const unsigned char zeros[3] = {0, 0, 0};
    gmi_write(&w, zeros, (size_t)(bin_padded - g->bin_len));
    return gmi_writer_finish(&w, err);
}

/* Either texture (encoded here) or png (png_size bytes, the caller's encoding of it). */
static gm_status write_glb(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                           const uint8_t *face_textured, const gm_image *texture, const void *png,
                           size_t png_size, const gm_sink *sink, gm_error *err)
{
    if (gm_mesh_is_cloud(mesh))
        return gmi_error(
            err, GM_E_UNSUPPORTED,
            "a point cloud has no faces to write as glTF (textured.ply holds its points)");
    glb g;
    memset(&g, 0, sizeof g);
    g.mesh = mesh, g.uv = uv, g.has_uv = has_uv, g.faces_in = face_textured;
    g.nv = gm_mesh_vertex_count(mesh);
    g.nt = gm_mesh_triangle_count(mesh);
    if (g.nt == 0)
        return gmi_error(err, GM_E_INVALID_ARG, "a glTF mesh needs at least one triangle");
    if (g.nv > UINT32_MAX - 1) /* 2^32 − 1 is glTF's primitive-restart value */
        return gmi_error(err, GM_E_LIMIT, "%zu vertices do not fit glTF indices", g.nv);
    gm_status st = gmi_io_check_uv(mesh, uv, has_uv, err);
    if (st == GM_OK)
        st = gmi_io_check_float_positions(mesh, err);
    if (st == GM_OK)
        st = classify(&g, err);
    if (st == GM_OK)
        st = make_normals(&g, err);
    if (st == GM_OK && g.n_tex && png) {
        g.png = png;
        g.png_size = png_size;
    } else if (st == GM_OK && g.n_tex) {
        own_sink os = {&g.own_png, &g.nomem};
        gm_sink ps = {own_sink_write, &os};
        st = gm_image_write_png(texture, &ps, err);
        if (st != GM_OK && g.nomem)
            st = gmi_error_nomem(err, "the embedded texture");
        g.png = g.own_png.data;
        g.png_size = g.own_png.size;
    }
    if (st == GM_OK) {
        layout(&g);
        st = emit(&g, sink, err);
    }
    gm_membuf_free(&g.own_png);
    gm_membuf_free(&g.json);
    gmi_free(g.face_textured);
    gmi_free(g.normals);
    return st;
}

gm_status gm_write_textured_glb(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                                const uint8_t *face_textured, const gm_image *texture,
                                const gm_sink *sink, gm_error *err)
{
    if (!mesh || !texture || !sink || !sink->write)
        return gmi_error(err, GM_E_INVALID_ARG, "gm_write_textured_glb: NULL argument");
    return write_glb(mesh, uv, has_uv, face_textured, texture, NULL, 0, sink, err);
}

gm_status gmi_io_write_textured_glb_png(const gm_mesh *mesh, const double *uv,
                                        const uint8_t *has_uv, const uint8_t *face_textured,
                                        const void *png, size_t png_size, const gm_sink *sink,
                                        gm_error *err)
{
    if (!mesh || !png || !png_size || !sink || !sink->write)
        return gmi_error(err, GM_E_INVALID_ARG, "gmi_io_write_textured_glb_png: NULL argument");
    return write_glb(mesh, uv, has_uv, face_textured, NULL, png, png_size, sink, err);
}
