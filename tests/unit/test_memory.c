/*
 * Memory admission and welding (issue 13): the estimate made before a run bounds the peak
 * the engine's own accounting measures, overall and per stage, on synthetic cases of
 * several sizes, both geodesic methods, few and many constraints, welded or not; the
 * accounting sees the arrays it must; the bounded parameters; welding merges exactly the
 * copies, drops the faces it collapses, and fails cleanly at every allocation.
 */
#include <math.h>

#include <geomask/pipeline.h>

#include "harness.h"
#include "synth.h"

typedef struct variant {
    gm_solver solver;
    gm_model model;
    gm_uv_solve_mode uv_solve;
    gm_smoothness smoothness;
} variant;

static const variant DEFAULTS = {GM_SOLVER_AUTO, GM_MODEL_AUTO, GM_UV_SOLVE_AUTO,
                                 GM_SMOOTHNESS_THIN_PLATE};

static void check_variant(int64_t size, size_t points, size_t k, gm_geodesic_method method,
                          int weld, variant va)
{
    gmt_synth_params sp = {GMT_CYLINDER, size, 1, k, points, 6.0, 3, 100.0};
    gmt_synth c;
    CHECK(gmt_synth_make(&sp, &c) == 0);
    gm_job job;
    memset(&job, 0, sizeof job);
    job.mesh = c.mesh;
    job.image = c.image;
    job.constraints = c.constraints;
    job.k = c.k;
    gm_params_init(&job.params);
    job.params.geodesics.method = method;
    job.params.weld = weld;
    job.params.solver = va.solver;
    job.params.model = va.model;
    job.params.uv_solve = va.uv_solve;
    job.params.smoothness = va.smoothness;
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&job, NULL, &r, &e), &e);
    if (!r) {
        gmt_synth_free(&c);
        return;
    }
    const gm_result_info *in = gm_result_info_get(r);
    const gm_memory_estimate *est = &in->memory_estimate;
    double n = (double)(size * size);
    fprintf(
        stderr,
        "%4lld^2 k %3zu %-4s %-9s %-9s %-4s %-10s run estimate %7.2f MiB, peak %7.2f (%3.0f %%)\n",
        (long long)size, k, gm_geodesic_method_name(method), gm_solver_name(va.solver),
        gm_model_name(in->model), gm_uv_solve_name(va.uv_solve), gm_smoothness_name(va.smoothness),
        (double)est->run / 1048576.0, (double)in->memory_peak / 1048576.0,
        100.0 * (double)in->memory_peak / (double)est->run);
    /* the accounting sees at least the two surfaces (3 doubles per node each) */
    CHECK_MSG((double)in->memory_peak >= 48.0 * n, "peak %lld for %g nodes",
              (long long)in->memory_peak, n);
    CHECK_MSG(in->memory_peak <= est->run,
              "%lld^2 k %zu %s %s %s: peak %lld over the estimate %lld", (long long)size, k,
              gm_geodesic_method_name(method), gm_solver_name(va.solver), gm_model_name(in->model),
              (long long)in->memory_peak, (long long)est->run);
    for (int s = 0; s < GM_STAGE_WRITE; s++)
        CHECK_MSG(in->memory_stage_peak[s] <= est->stage[s], "%lld^2 %s %s %s: %lld over %lld",
                  (long long)size, gm_solver_name(va.solver), gm_model_name(in->model),
                  gm_stage_name((gm_stage)s), (long long)in->memory_stage_peak[s],
                  (long long)est->stage[s]);
    CHECK(est->total == est->inputs + est->run + est->process);
    CHECK(est->stage[est->peak_stage] == est->run);
    gm_result_free(r);
    gmt_synth_free(&c);
}

static void check_run(int64_t size, size_t points, size_t k, gm_geodesic_method method, int weld)
{
    check_variant(size, points, k, method, weld, DEFAULTS);
}

static void test_estimate_bounds_the_peak(void)
{
    check_run(48, 400, 5, GM_GEODESICS_FMM, 0);
    check_run(96, 900, 12, GM_GEODESICS_FMM, 0);
    check_run(96, 900, 60, GM_GEODESICS_FMM, 0);
    check_run(96, 900, 8, GM_GEODESICS_HEAT, 0);
    check_run(160, 1500, 8, GM_GEODESICS_FMM, 1);
}

/* Each solver, model and uv solve on its own (auto takes multigrid from 64², direct below) */
static void test_estimate_bounds_every_solver_and_model(void)
{
    const variant vs[] = {
        {GM_SOLVER_DIRECT, GM_MODEL_AUTO, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_MULTIGRID, GM_MODEL_AUTO, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_MULTIGRID, GM_MODEL_AUTO, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_PAPER},
        {GM_SOLVER_AUTO, GM_MODEL_GEODESIC, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_AUTO, GM_MODEL_GEODESIC, GM_UV_SOLVE_ASAP, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_AUTO, GM_MODEL_GEODESIC, GM_UV_SOLVE_NONE, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_AUTO, GM_MODEL_ISOMETRIC, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_THIN_PLATE},
        {GM_SOLVER_AUTO, GM_MODEL_CAMERA, GM_UV_SOLVE_ARAP, GM_SMOOTHNESS_THIN_PLATE},
    };
    for (size_t i = 0; i < sizeof vs / sizeof vs[0]; i++)
        check_variant(128, 1200, 10, GM_GEODESICS_FMM, 0, vs[i]);
    check_variant(40, 300, 6, GM_GEODESICS_FMM, 0, vs[1]); /* multigrid on a small grid */
}

static void test_estimate_grows_with_the_job(void)
{
    gmt_synth_params sp = {GMT_CYLINDER, 64, 1, 5, 400, 6.0, 3, 100.0};
    gmt_synth c;
    CHECK(gmt_synth_make(&sp, &c) == 0);
    gm_params p;
    gm_params_init(&p);
    gm_memory_estimate a, b, big, direct, heat, stepped;
    gm_estimate_memory(c.mesh, 256, 256, 5, &p, &a);
    gm_estimate_memory(c.mesh, 256, 256, 200, &p, &b);
    gm_estimate_memory(c.mesh, 10000, 10000, 5, &p, &stepped); /* automatic grid step: 16 */
    p.grid_step = 1;                                           /* every node */
    gm_estimate_memory(c.mesh, 10000, 10000, 5, &p, &big);
    p.solver = GM_SOLVER_DIRECT;
    gm_estimate_memory(c.mesh, 10000, 10000, 5, &p, &direct);
    p.solver = GM_SOLVER_AUTO;
    p.grid_step = 0;
    p.geodesics.method = GM_GEODESICS_HEAT;
    gm_estimate_memory(c.mesh, 256, 256, 5, &p, &heat);
    CHECK(b.run > a.run && heat.run > a.run);
    /* the 291 KB image bomb, 10000 x 10000: the direct solver's factor (N log N)
     * needs far more than any machine here; multigrid (auto) about 200 bytes per pixel */
    CHECK_MSG(direct.total > ((int64_t)100 << 30), "10000^2 direct: %lld", (long long)direct.total);
    CHECK_MSG(big.total > ((int64_t)16 << 30) && big.total < direct.total / 4,
              "10000^2 multigrid: %lld", (long long)big.total);
    CHECK(big.peak_stage == GM_STAGE_DEFORM_INITIAL || big.peak_stage == GM_STAGE_DEFORM_FINAL);
    /* on the automatic lattice (626², step 16) the deformations shrink to megabytes and the
     * per-pixel image fields of the matching lead: still gigabytes, refused on a small
     * budget, but no longer the solver's */
    CHECK_MSG(stepped.total < big.total / 2 && stepped.total > ((int64_t)2 << 30),
              "10000^2 stepped: %lld", (long long)stepped.total);
    CHECK(stepped.peak_stage != GM_STAGE_DEFORM_INITIAL &&
          stepped.peak_stage != GM_STAGE_DEFORM_FINAL);
    gmt_synth_free(&c);
}

static void test_parameters_bounded(void)
{
    gm_params p;
    gm_params_init(&p);
    CHECK_OK(gm_params_check(&p, NULL), NULL);
    double *fields[] = {&p.omega, &p.sigma, &p.threshold, &p.geodesics.heat_time,
                        &p.mismatch_ratio[1]};
    for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
        double keep = *fields[i];
        double bad[] = {1e308, INFINITY, NAN, 2e6};
        for (size_t b = 0; b < sizeof bad / sizeof bad[0]; b++) {
            *fields[i] = bad[b];
            CHECK_MSG(gm_params_check(&p, NULL) == GM_E_INVALID_ARG, "field %zu = %g accepted", i,
                      bad[b]);
        }
        *fields[i] = keep;
    }
    p.omega = GM_PARAM_WEIGHT_MAX;
    p.sigma = GM_PARAM_WEIGHT_MAX;
    p.threshold = GM_PARAM_THRESHOLD_MAX;
    CHECK_OK(gm_params_check(&p, NULL), NULL);
}

/* Two triangles sharing an edge, written with their own copies (6 vertices), plus a sliver
 * whose two corners are copies of one point. */
static gm_mesh *soup(void)
{
    double pos[] = {0, 0, 0, 1, 0,    0, 0, 1, 0, 1, 0, 0, 1, 1,
                    0, 0, 1, 0, -0.0, 0, 0, 0, 0, 0, 2, 2, 0};
    uint32_t off[] = {0, 3, 6, 9}, idx[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    gm_mesh *m = NULL;
    CHECK_OK(gm_mesh_create(pos, 9, off, idx, 3, &m, NULL), NULL);
    return m;
}

static void test_weld(void)
{
    gm_mesh *m = soup();
    if (!m)
        return;
    gm_mesh_summary s;
    CHECK_OK(gm_mesh_summarize(m, &s, NULL), NULL);
    CHECK_EQ_INT(s.duplicate_vertices, 4); /* 3 (1,0,0), 5 (0,1,0), 6 (-0,0,0), 7 (0,0,0) */
    char text[200];
    CHECK(gm_mesh_summary_warning(&s, 0, text, sizeof text) && strstr(text, "4 vertices share"));
    uint32_t map[9];
    size_t merged = 0;
    gm_mesh *w = NULL;
    CHECK_OK(gm_mesh_weld(m, &w, map, &merged, NULL), NULL);
    CHECK_EQ_INT(merged, 4);
    CHECK_EQ_INT(gm_mesh_vertex_count(w), 5);
    CHECK(map[3] == map[1] && map[5] == map[2] && map[6] == map[0] && map[7] == map[0]);
    CHECK_EQ_INT(gm_mesh_face_count(w), 2); /* the sliver (0, 0, (2,2)) collapsed */
    gm_mesh_summary ws;
    CHECK_OK(gm_mesh_summarize(w, &ws, NULL), NULL);
    CHECK_EQ_INT(ws.duplicate_vertices, 0);
    CHECK_EQ_INT(ws.components, 1);
    CHECK_EQ_INT(ws.edges, 5);
    gm_mesh_free(w);
    gm_mesh_free(m);
}

static gm_mesh *fault_mesh;

static gm_status weld_body(void *ctx)
{
    (void)ctx;
    gm_mesh *w = NULL;
    gm_status st = gm_mesh_weld(fault_mesh, &w, NULL, NULL, NULL);
    CHECK(st == GM_OK ? w != NULL : w == NULL);
    gm_mesh_free(w);
    gm_mesh_summary s;
    if (st == GM_OK)
        st = gm_mesh_summarize(fault_mesh, &s, NULL);
    return st;
}

static void test_weld_allocation_failures(void)
{
    fault_mesh = soup();
    if (fault_mesh)
        CHECK(gmt_fault_loop(weld_body, NULL, GM_OK) > 0);
    gm_mesh_free(fault_mesh);
}

GMT_MAIN(GMT_CASE(test_estimate_bounds_the_peak),
         GMT_CASE(test_estimate_bounds_every_solver_and_model),
         GMT_CASE(test_estimate_grows_with_the_job), GMT_CASE(test_parameters_bounded),
         GMT_CASE(test_weld), GMT_CASE(test_weld_allocation_failures))
