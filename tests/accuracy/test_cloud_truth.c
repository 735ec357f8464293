/*
 * The whole method on a point cloud (SPEC section 1, point clouds): the truth cases of
 * test_truth — the 120° cylinder arc and the wave sheet — given as their vertices only, run
 * beside the same case as a mesh. The written texture coordinates must be within 1.5× the
 * mesh case's uv error (mean and p95, and at most 0.1 px worse where the mesh's error is
 * tiny), under model auto (which must pick the same model) and on the paper's path (model
 * geodesic, uv straight from the matches). The camera model runs its visibility test on
 * the cloud's triangulation: a cloud of an orthographic view is seen whole.
 */
#include <geomask/io.h>
#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

typedef struct truth_run {
    gmt_uv_error uv;
    double coverage;
    gm_model model;
    int64_t faces, triangles, without_uv;
} truth_run;

/* The artifacts in memory: textured.ply kept, the others' names. */
typedef struct files {
    gm_membuf ply;
    char names[256];
} files;

static int discard(void *user, const void *data, size_t size)
{
    (void)user, (void)data, (void)size;
    return 0;
}

static gm_status open_artifact(void *user, const char *name, gm_sink *sink, gm_error *err)
{
    (void)err;
    files *f = user;
    strncat(f->names, name, sizeof f->names - strlen(f->names) - 2);
    strcat(f->names, " ");
    *sink = !strcmp(name, "textured.ply") ? gm_membuf_sink(&f->ply) : (gm_sink){discard, NULL};
    return GM_OK;
}

static gm_status close_artifact(void *user, const char *name, int ok, gm_error *err)
{
    (void)user, (void)name, (void)err;
    return ok ? GM_OK : GM_E_CALLBACK;
}

/* A cloud's artifacts: no OBJ/MTL/GLB; textured.ply is the points (it reads back as the
 * same cloud) with the result's uv as s t, a colour and unit normals. */
static void check_cloud_artifacts(gm_result *r, const gm_job *j)
{
    files f;
    memset(&f, 0, sizeof f);
    gm_artifact_writer w = {&f, open_artifact, close_artifact, 0};
    gm_error e;
    CHECK_OK(gm_pipeline_write(r, j, &w, NULL, &e), &e);
    CHECK_MSG(!strstr(f.names, "textured.obj") && !strstr(f.names, "textured.mtl") &&
                  !strstr(f.names, "textured.glb"),
              "written: %s", f.names);
    CHECK_MSG(strstr(f.names, "textured.ply") && strstr(f.names, "texture.png") &&
                  strstr(f.names, "surface.ply"),
              "written: %s", f.names);
    const char *d = (const char *)f.ply.data;
    const char *end = d ? strstr(d, "end_header\n") : NULL;
    CHECK(end != NULL);
    if (!end) {
        gm_membuf_free(&f.ply);
        return;
    }
    CHECK(strstr(d, "element face") == NULL || strstr(d, "element face") > end);
    CHECK(strstr(d, "property float nx") != NULL);
    gm_mesh *back = NULL;
    CHECK_OK(gm_mesh_parse(f.ply.data, f.ply.size, NULL, &back, &e), &e);
    size_t nv = gm_mesh_vertex_count(j->mesh);
    if (back) {
        CHECK(gm_mesh_is_cloud(back));
        CHECK_EQ_INT(gm_mesh_vertex_count(back), nv);
        gm_mesh_free(back);
    }
    /* records: x y z (float) r g b (uchar) s t (float) nx ny nz (float) = 35 bytes */
    const unsigned char *rec = (const unsigned char *)end + strlen("end_header\n");
    CHECK_EQ_INT((size_t)(f.ply.data + f.ply.size - rec), 35 * nv);
    const double *uv = gm_result_uv(r);
    const uint8_t *state = gm_result_uv_state(r);
    size_t bad = 0;
    for (size_t v = 0; v < nv && (size_t)(f.ply.data + f.ply.size - rec) == 35 * nv; v++) {
        const unsigned char *q = rec + 35 * v;
        double s = gmt_f32le(q + 15), t = gmt_f32le(q + 19);
        double nx = gmt_f32le(q + 23), ny = gmt_f32le(q + 27), nz = gmt_f32le(q + 31);
        if (state[v])
            bad += fabs(s - uv[2 * v]) > 1e-6 || fabs(t - uv[2 * v + 1]) > 1e-6;
        bad += fabs(sqrt(nx * nx + ny * ny + nz * nz) - 1) > 1e-5;
    }
    CHECK_EQ_INT(bad, 0);
    gm_membuf_free(&f.ply);
    /* asked directly, the face formats refuse a cloud */
    gm_membuf junk = {0};
    gm_sink js = gm_membuf_sink(&junk);
    CHECK(gm_write_textured_obj(j->mesh, uv, state, NULL, NULL, NULL, &js, &e) == GM_E_UNSUPPORTED);
    CHECK(gm_write_textured_glb(j->mesh, uv, state, NULL, j->image, &js, &e) == GM_E_UNSUPPORTED);
    CHECK_CONTAINS(e.msg, "point cloud");
    gm_membuf_free(&junk);
}

static truth_run run_on(const gmt_synth *c, const gm_mesh *mesh, gm_model model,
                        gm_uv_solve_mode uv_solve)
{
    truth_run t;
    memset(&t, 0, sizeof t);
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = mesh;
    j.image = c->image;
    j.constraints = c->constraints;
    j.k = c->k;
    gm_params_init(&j.params);
    j.params.model = model;
    j.params.uv_solve = uv_solve;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (!r)
        return t;
    const gm_result_info *in = gm_result_info_get(r);
    if (gm_mesh_is_cloud(mesh))
        check_cloud_artifacts(r, &j);
    size_t nv = gm_mesh_vertex_count(mesh);
    uint8_t *skip = calloc(nv, 1);
    double *px = malloc(2 * nv * sizeof *px);
    const uint8_t *state = gm_result_uv_state(r);
    const double *uv = gm_result_uv(r);
    for (size_t v = 0; v < nv; v++) {
        skip[v] = state[v] == 0;
        px[2 * v] = uv[2 * v] * (double)c->width;
        px[2 * v + 1] = (1.0 - uv[2 * v + 1]) * (double)c->height;
    }
    for (size_t q = 0; q < c->k; q++)
        skip[c->constraints[q].vertex] = 1;
    t.uv = gmt_uv_error_of(c, px, skip);
    t.coverage = in->metrics.coverage;
    t.model = in->model;
    t.faces = in->faces;
    t.triangles = in->triangles;
    t.without_uv = in->without_uv;
    free(skip);
    free(px);
    gm_result_free(r);
    return t;
}

static gm_mesh *cloud_of(const gm_mesh *m)
{
    gm_mesh *c = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create_cloud(gm_mesh_positions(m), NULL, gm_mesh_vertex_count(m), &c, &e), &e);
    return c;
}

static void compare(gmt_shape shape, const char *name, gm_model model, gm_uv_solve_mode uv_solve)
{
    gmt_synth_params p = {shape, 256, 0, 12, 1500, 8, 0, 120};
    gmt_synth c;
    if (gmt_synth_make(&p, &c) != 0) {
        CHECK(0);
        return;
    }
    gm_mesh *cloud = cloud_of(c.mesh);
    if (cloud) {
        truth_run tm = run_on(&c, c.mesh, model, uv_solve);
        truth_run tc = run_on(&c, cloud, model, uv_solve);
        fprintf(stderr,
                "%-9s %-9s mesh : uv error mean %.3f p95 %.3f max %.2f px (n=%zu), coverage "
                "%.3f\n"
                "%-9s %-9s cloud: uv error mean %.3f p95 %.3f max %.2f px (n=%zu), coverage "
                "%.3f, %lld triangles, %lld points without uv\n",
                name, gm_model_name(tm.model), tm.uv.mean, tm.uv.p95, tm.uv.max, tm.uv.n,
                tm.coverage, name, gm_model_name(tc.model), tc.uv.mean, tc.uv.p95, tc.uv.max,
                tc.uv.n, tc.coverage, (long long)tc.triangles, (long long)tc.without_uv);
        CHECK_EQ_INT(tc.model, tm.model);
        CHECK_EQ_INT(tc.faces, 0);
        CHECK(tc.triangles > 0);
        CHECK_MSG(tc.uv.mean <= fmax(1.5 * tm.uv.mean, tm.uv.mean + 0.1), "mean %.3f vs %.3f",
                  tc.uv.mean, tm.uv.mean);
        CHECK_MSG(tc.uv.p95 <= fmax(1.5 * tm.uv.p95, tm.uv.p95 + 0.1), "p95 %.3f vs %.3f",
                  tc.uv.p95, tm.uv.p95);
        CHECK_MSG(tc.uv.n >= tm.uv.n * 98 / 100, "%zu points with uv, mesh %zu", tc.uv.n, tm.uv.n);
    }
    gm_mesh_free(cloud);
    gmt_synth_free(&c);
}

static void test_cylinder_auto(void)
{
    compare(GMT_CYLINDER, "cylinder", GM_MODEL_AUTO, GM_UV_SOLVE_ARAP);
}

static void test_wave_auto(void)
{
    compare(GMT_WAVE, "wave", GM_MODEL_AUTO, GM_UV_SOLVE_ARAP);
}

static void test_cylinder_paper(void)
{
    compare(GMT_CYLINDER, "cylinder", GM_MODEL_GEODESIC, GM_UV_SOLVE_NONE);
}

static void test_wave_paper(void)
{
    compare(GMT_WAVE, "wave", GM_MODEL_GEODESIC, GM_UV_SOLVE_NONE);
}

static void test_cylinder_camera(void)
{
    compare(GMT_CYLINDER, "cylinder", GM_MODEL_CAMERA, GM_UV_SOLVE_ARAP);
}

GMT_MAIN(GMT_CASE(test_cylinder_auto), GMT_CASE(test_wave_auto), GMT_CASE(test_cylinder_paper),
         GMT_CASE(test_wave_paper), GMT_CASE(test_cylinder_camera))
