/*
 * The pipeline on small synthetic cases: every stage runs, σ = 0 reproduces the initial
 * surface, parameters and constraints are checked up front, a canceled run returns its own
 * status and frees everything, every allocation failure is GM_E_NOMEM without leaks, and
 * the distance-field cache is consulted per constraint vertex.
 */
#include <geomask/pipeline.h>

#include "harness.h"
#include "reference.h"
#include "synth.h"

static gmt_synth small_case(int64_t size, size_t k, size_t points)
{
    gmt_synth c;
    gmt_synth_params p = {GMT_CYLINDER, size, 0, k, points, 4, 1, 120};
    CHECK(gmt_synth_make(&p, &c) == 0);
    return c;
}

static gm_job job_of(const gmt_synth *c)
{
    gm_job j = gmt_synth_job(c);
    return j;
}

static void test_runs_every_stage(void)
{
    gmt_synth c = small_case(48, 8, 300);
    gm_job j = job_of(&c);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (!r)
        return;
    const gm_result_info *in = gm_result_info_get(r);
    CHECK_EQ_INT(in->vertices, (int64_t)gm_mesh_vertex_count(c.mesh));
    CHECK(in->matched > 0.9 * (double)in->candidates);
    CHECK(in->metrics.coverage > 0.9);
    CHECK(in->metrics.constraint_residual < 0.05);
    CHECK(in->seconds[GM_STAGE_DEFORM_INITIAL] > 0 && in->seconds[GM_STAGE_MATCHING] > 0);
    CHECK_EQ_INT(in->cache_hits, 0);
    CHECK_EQ_INT(in->cache_misses, 8);
    const uint8_t *state = gm_result_uv_state(r);
    const double *uv = gm_result_uv(r);
    size_t with_uv = 0;
    for (size_t v = 0; v < gm_mesh_vertex_count(c.mesh); v++)
        if (state[v]) {
            with_uv++;
            CHECK(uv[2 * v] >= 0 && uv[2 * v] <= 1 && uv[2 * v + 1] >= 0 && uv[2 * v + 1] <= 1);
        }
    CHECK_EQ_INT(with_uv, gm_mesh_vertex_count(c.mesh)); /* harmonic fill covers the rest */
    gm_result_free(r);
    gmt_synth_free(&c);
}

/* SPEC section 1: what the mesh summary finds is reported in the run's warnings, not only
 * by `info` and the upload: the synthetic mesh with one vertex no face uses and a second
 * copy of its first face's corners as a separate triangle far away. */
static void test_mesh_findings_are_warnings(void)
{
    gmt_synth c = small_case(40, 6, 200);
    size_t nv = gm_mesh_vertex_count(c.mesh), nf = gm_mesh_face_count(c.mesh);
    const uint32_t *fo = gm_mesh_face_offsets(c.mesh), *fi = gm_mesh_face_indices(c.mesh);
    double *pos = malloc(sizeof *pos * 3 * (nv + 4));
    uint32_t *off = malloc(sizeof *off * (nf + 2)), *idx = malloc(sizeof *idx * (fo[nf] + 3));
    memcpy(pos, gm_mesh_positions(c.mesh), sizeof *pos * 3 * nv);
    memcpy(off, fo, sizeof *off * (nf + 1));
    memcpy(idx, fi, sizeof *idx * fo[nf]);
    for (int q = 0; q < 4; q++) /* three far corners and one unreferenced vertex */
        for (int d = 0; d < 3; d++)
            pos[3 * (nv + q) + d] = pos[3 * idx[q % 3] + d] + 50.0 * (d == 2);
    for (uint32_t q = 0; q < 3; q++)
        idx[fo[nf] + q] = (uint32_t)nv + q;
    off[nf + 1] = fo[nf] + 3;
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(pos, nv + 4, off, idx, nf + 1, &m, &e), &e);
    gm_job j = job_of(&c);
    j.mesh = m;
    gm_result *r = NULL;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    const gm_result_info *in = r ? gm_result_info_get(r) : NULL;
    int unreferenced = 0, components = 0;
    for (size_t w = 0; in && w < in->n_warnings; w++) {
        unreferenced |= !strcmp(in->warnings[w], "mesh: 1 unreferenced vertex (in no face)");
        components |= !strcmp(in->warnings[w], "mesh: 2 connected components");
    }
    CHECK(unreferenced && components);
    gm_result_free(r);
    /* the clean mesh has no such warning */
    j.mesh = c.mesh;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    in = r ? gm_result_info_get(r) : NULL;
    for (size_t w = 0; in && w < in->n_warnings; w++)
        CHECK_MSG(strncmp(in->warnings[w], "mesh: ", 6), "warning '%s'", in->warnings[w]);
    gm_result_free(r);
    gm_mesh_free(m);
    free(pos);
    free(off);
    free(idx);
    gmt_synth_free(&c);
}

static void test_sigma_zero_reproduces_initial(void)
{
    gmt_synth c = small_case(40, 6, 200);
    gm_job j = job_of(&c);
    j.params.sigma = 0;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (!r)
        return;
    const double *a = gm_result_initial(r), *b = gm_result_surface(r);
    double worst = 0, scale = 0;
    for (size_t i = 0; i < 3 * 40 * 40; i++) {
        worst = fmax(worst, fabs(a[i] - b[i]));
        scale = fmax(scale, fabs(a[i]));
    }
    CHECK_MSG(worst <= 1e-9 * scale, "initial and final differ by %g", worst);
    gm_result_free(r);
    gmt_synth_free(&c);
}

static void test_inputs_checked_up_front(void)
{
    gmt_synth c = small_case(32, 5, 150);
    gm_job j = job_of(&c);
    gm_result *r = NULL;
    gm_error e;
    j.params.omega = -1;
    CHECK_EQ_INT(gm_pipeline_run(&j, NULL, &r, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "omega");
    j.params.omega = 1;
    c.constraints[2].x = 1000;
    CHECK_EQ_INT(gm_pipeline_run(&j, NULL, &r, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(e.element, 2);
    CHECK(r == NULL);
    gmt_synth_free(&c);
}

typedef struct cancel_at {
    atomic_int flag;
    gm_stage stage;
    int seen[GM_STAGE_COUNT];
} cancel_at;

static void on_progress(void *user, gm_stage s, double f)
{
    cancel_at *ca = user;
    ca->seen[s] = 1;
    if (s == ca->stage && f > 0)
        atomic_store(&ca->flag, 1);
}

static void test_cancel_in_every_stage(void)
{
    gmt_synth c = small_case(48, 8, 300);
    for (int s = GM_STAGE_DEFORM_INITIAL; s <= GM_STAGE_UV; s++) {
        gm_job j = job_of(&c);
        cancel_at ca;
        memset(&ca, 0, sizeof ca);
        atomic_init(&ca.flag, 0);
        ca.stage = (gm_stage)s;
        gm_progress pr = {on_progress, &ca, &ca.flag};
        gm_result *r = NULL;
        gm_error e;
        gm_status st = gm_pipeline_run(&j, &pr, &r, &e);
        CHECK_MSG(st == GM_E_CANCELED, "stage %s: %s", gm_stage_name((gm_stage)s),
                  gm_status_name(st));
        CHECK(r == NULL);
        CHECK(ca.seen[s]);
    }
    gmt_synth_free(&c);
}

static void test_field_cache_hits_when_one_constraint_moves(void)
{
    gmt_synth c = small_case(48, 8, 300);
    gmt_mem_cache mc;
    memset(&mc, 0, sizeof mc);
    gm_field_cache cache = gmt_mem_cache_hooks(&mc);
    gm_job j = job_of(&c);
    j.cache = &cache;
    gm_result *r1 = NULL, *r2 = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r1, &e), &e);
    CHECK_EQ_INT(mc.n, 8);
    /* move one constraint to another vertex (its true pixel) */
    size_t nv = gm_mesh_vertex_count(c.mesh);
    int64_t nvtx = (c.constraints[3].vertex + 7) % (int64_t)nv;
    c.constraints[3] = (gm_constraint){nvtx, c.truth[2 * nvtx], c.truth[2 * nvtx + 1]};
    CHECK_OK(gm_pipeline_run(&j, NULL, &r2, &e), &e);
    if (r1 && r2) {
        CHECK_EQ_INT(gm_result_info_get(r2)->cache_hits, 7);
        CHECK_EQ_INT(gm_result_info_get(r2)->cache_misses, 1);
    }
    gm_result_free(r1);
    gm_result_free(r2);
    gmt_mem_cache_free(&mc);
    gmt_synth_free(&c);
}

static gmt_synth fault_case;

static gm_status fault_body(void *ctx)
{
    (void)ctx;
    gm_job j = job_of(&fault_case);
    j.params.threads = 1;
    gm_result *r = NULL;
    gm_status st = gm_pipeline_run(&j, NULL, &r, NULL);
    gm_result_free(r);
    return st;
}

static void test_allocation_failures(void)
{
    fault_case = small_case(12, 4, 36);
    CHECK(gmt_fault_loop(fault_body, NULL, GM_OK) > 20);
    gmt_synth_free(&fault_case);
}

/* The same on the case's vertices as a point cloud (its uv fill, textured triangles and,
 * with the camera model, visibility on the cloud's triangulation), each model. */
static gm_mesh *fault_cloud;

static gm_status fault_cloud_body(void *ctx)
{
    gm_job j = job_of(&fault_case);
    j.mesh = fault_cloud;
    j.params.threads = 1;
    j.params.model = *(const gm_model *)ctx;
    gm_result *r = NULL;
    gm_error e;
    gm_status st = gm_pipeline_run(&j, NULL, &r, &e);
    if (st != GM_OK && st != GM_E_NOMEM)
        fprintf(stderr, "  %s: %s\n", gm_status_name(st), e.msg);
    gm_result_free(r);
    return st;
}

static void test_allocation_failures_point_cloud(void)
{
    fault_case = small_case(16, 6, 48); /* k >= 6 for a camera */
    gm_error e;
    CHECK_OK(gm_mesh_create_cloud(gm_mesh_positions(fault_case.mesh), NULL,
                                  gm_mesh_vertex_count(fault_case.mesh), &fault_cloud, &e),
             &e);
    static const gm_model models[] = {GM_MODEL_AUTO, GM_MODEL_GEODESIC, GM_MODEL_CAMERA};
    for (size_t i = 0; fault_cloud && i < 3; i++)
        CHECK(gmt_fault_loop(fault_cloud_body, (void *)&models[i], GM_OK) > 20);
    gm_mesh_free(fault_cloud);
    gmt_synth_free(&fault_case);
}

GMT_MAIN(GMT_CASE(test_runs_every_stage), GMT_CASE(test_sigma_zero_reproduces_initial),
         GMT_CASE(test_inputs_checked_up_front), GMT_CASE(test_mesh_findings_are_warnings),
         GMT_CASE(test_cancel_in_every_stage),
         GMT_CASE(test_field_cache_hits_when_one_constraint_moves),
         GMT_CASE(test_allocation_failures), GMT_CASE(test_allocation_failures_point_cloud))
