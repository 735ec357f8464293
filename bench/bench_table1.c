/*
 * The paper's Table 1 with the shared constraint files: per-stage seconds in the paper's
 * rows (Deform 1, Mesh Geod, Text Geod, Matching, Deform 2, Total), the paper's 2005
 * figures beside ours, peak RSS, and a re-run with one constraint moved to a neighbouring
 * vertex using kept per-mesh state (geodesic surface, grid, field cache), then moved on four
 * more times to vertices no job has used (each move needs a new distance field, as a person
 * dragging a pin would; moving it back and forth between two vertices measured 0.15 s
 * less, every field cached): the rows give the median of the five. Then issue 9's
 * table: each row's figure before the multigrid solver ("now", measured with the direct
 * solver on this machine kind), its target, and this run's figure. For igea262k the
 * moved-pin job also runs through a real geomaskd (bench/daemon.c): POST -> succeeded with
 * the daemon's kept state warm, beside the cold first job.
 *
 *   bench_table1 [case ...]    cases: face igea65k igea262k male eight spot igea10mp
 *                              (default: all)
 *   options: --geodesics heat|fmm, --threads N, --solver auto|direct|multigrid,
 *            --model auto|camera|isometric|geodesic, --no-initial (outputs without
 *            initial.ply: the camera model then skips the initial deformation)
 * Each case runs in a child process of its own, so peak RSS is the case's.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <geomask/geomask.h>
#include <geomask/pipeline.h>

#include "api_constraints.h"
#include "daemon.h"
#include "reference.h"
#include "util.h"
#include "walk.h"

typedef struct bcase {
    const char *name, *mesh, *image, *constraints;
    double paper[6]; /* Deform 1, Mesh Geod, Text Geod, Matching, Deform 2, Total */
    const char *paper_size;
    int64_t width, height; /* > 0: the image resampled to this size, constraints scaled */
    const char *now;       /* issue 9's "now" (direct solver) and target for this row */
    double target_s, target_mib;
    const char *moved_now; /* the moved-pin row, where the issue has one */
    double moved_target_s;
} bcase;

static const bcase cases[] = {
    {"face",
     "meshes/face.off",
     "images/astronaut_200.png",
     "constraints/face-200x200-k24.json",
     {2.25, 0.12, 15.36, 0.01, 2.23, 19.97},
     "1394 V / 40K px",
     0,
     0,
     "0.70-0.96 s",
     0.2,
     0,
     NULL,
     0},
    {"igea65k",
     "meshes/igea_33k.obj",
     "images/astronaut_256.png",
     "constraints/igea_33k-256x256-k26.json",
     {4.45, 14.38, 27.56, 0.49, 4.52, 51.4},
     "33K V / 65K px",
     0,
     0,
     "2.4 s",
     0.4,
     0,
     NULL,
     0},
    {"igea262k",
     "meshes/igea_33k.obj",
     "images/astronaut.png",
     "constraints/igea_33k-512x512-k26.json",
     {35.03, 14.38, 123.24, 3.36, 36.51, 212.52},
     "33K V / 262K px",
     0,
     0,
     "4.4-5.5 s, 366 MiB",
     1.0,
     250,
     "3.7-4.5 s",
     0.3},
    {"male",
     "meshes/nefertiti_subdiv_200k.obj",
     "images/astronaut_256.png",
     "constraints/nefertiti_200k-256x256-k24.json",
     {4.32, 31.2, 25.44, 1.17, 4.48, 66.61},
     "220K V / 65K px",
     0,
     0,
     "5.8-7.4 s",
     2.0,
     0,
     NULL,
     0},
    {"eight",
     "meshes/eight.off",
     "images/astronaut_256.png",
     "constraints/eight-256x256-k26.json",
     {4.42, 0.312, 27.56, 1.17, 4.48, 36.83},
     "1536 V / 65K px",
     0,
     0,
     "1.2-1.5 s",
     0.4,
     0,
     NULL,
     0},
    {"spot",
     "meshes/spot_quadrangulated.obj",
     "images/spot_texture.png",
     "constraints/spot_quad-1024x1024-k20.json",
     {0, 0, 0, 0, 0, 0},
     "(not in the paper)",
     0,
     0,
     "16.5 s, 1.5 GB",
     1.5,
     400,
     NULL,
     0},
    /* 10 megapixels: astronaut.png resampled bilinearly to 3648 x 2736, Igea's 512² pins
     * scaled with it */
    {"igea10mp",
     "meshes/igea_33k.obj",
     "images/astronaut.png",
     "constraints/igea_33k-512x512-k26.json",
     {0, 0, 0, 0, 0, 0},
     "(not in the paper)",
     3648,
     2736,
     "impossible (direct: ~14 GiB of factor)",
     20.0,
     4096,
     NULL,
     0},
};

/* A bilinear resampling of img to w x h (the bench's stand-in for a large photo). */
static gm_image *resample(const gm_image *img, int64_t w, int64_t h)
{
    const int ch = gm_image_channels(img);
    uint8_t *px = malloc((size_t)(w * h) * (size_t)ch);
    if (!px)
        return NULL;
    const double sx = (double)gm_image_width(img) / (double)w,
                 sy = (double)gm_image_height(img) / (double)h;
    for (int64_t j = 0; j < h; j++)
        for (int64_t i = 0; i < w; i++) {
            uint8_t rgba[4];
            gm_image_sample(img, ((double)i + 0.5) * sx, ((double)j + 0.5) * sy, rgba);
            memcpy(px + (size_t)ch * (size_t)(j * w + i), rgba, (size_t)ch);
        }
    gm_image *out = NULL;
    gm_error e;
    if (gm_image_create(w, h, ch, px, &out, &e) != GM_OK)
        out = NULL;
    free(px);
    return out;
}

static void print_row(const char *label, const gm_result_info *in)
{
    const int st[5] = {GM_STAGE_DEFORM_INITIAL, GM_STAGE_GEODESICS_MESH, GM_STAGE_GEODESICS_IMAGE,
                       GM_STAGE_MATCHING, GM_STAGE_DEFORM_FINAL};
    printf("  %-10s", label);
    double sum = 0;
    for (int i = 0; i < 5; i++) {
        printf(" %8.3f", in->seconds[st[i]]);
        sum += in->seconds[st[i]];
    }
    printf(" %8.3f   (+ uv %.3f; cache hits %zu / misses %zu)\n", sum + in->seconds[GM_STAGE_UV],
           in->seconds[GM_STAGE_UV], in->cache_hits, in->cache_misses);
}

/* What a case reports to the summary table (written by the child to the parent's pipe). */
typedef struct case_figures {
    double total, rss_mib, moved, moved_cpu, omega, omega_cpu, cpu;
    double moved_cold, moved_cold_cpu, omega_cold, omega_cold_cpu;
    double moved_uv_max, moved_uv_p99, omega_uv_max; /* px, kept against cold */
    double moved_min, moved_median;                  /* the moved pin repeated (repeat_moves) */
    double moved_all;    /* one more move with every output (initial.ply too) */
    size_t moved_fields; /* the first move's computed distance fields */
    int moved_n;
    size_t moved_one_only, omega_one_only; /* vertices with uv in one of the two runs */
    char solver[16], model[16];
    int iterations[2], moved_iterations[2], moved_cold_iterations[2];
    unsigned omega_skipped;
    int daemon_ran; /* 1: measured, 0: not built with geomaskd and libcurl, -1: failed */
    bench_daemon_figures daemon;
} case_figures;

static double cpu_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* uv distance in pixels between two runs over the vertices both give uv: max and 99th
 * percentile; *one_only counts the vertices with uv in one run only. */
static void uv_gap(const gm_result *a, const gm_result *b, size_t nv, int64_t w, int64_t h,
                   double *max, double *p99, size_t *one_only)
{
    const double *ua = gm_result_uv(a), *ub = gm_result_uv(b);
    const uint8_t *sa = gm_result_uv_state(a), *sb = gm_result_uv_state(b);
    double *d = malloc((nv ? nv : 1) * sizeof *d);
    size_t n = 0;
    *max = *p99 = NAN;
    if (!d)
        return;
    *one_only = 0;
    for (size_t v = 0; v < nv; v++) {
        if (!sa[v] != !sb[v])
            ++*one_only;
        else if (sa[v])
            d[n++] = hypot((ua[2 * v] - ub[2 * v]) * (double)w,
                           (ua[2 * v + 1] - ub[2 * v + 1]) * (double)h);
    }
    qsort(d, n, sizeof *d, cmp_double);
    if (n) {
        *max = d[n - 1];
        *p99 = d[(size_t)(0.99 * (double)(n - 1))];
    }
    free(d);
}

/* The same job without the previous result (mesh surface, grid and field cache still
 * kept): what the kept state saves, and how far its result lies from a cold one. */
static gm_result *cold_twin(gm_job *job, double *wall, double *cpu)
{
    const gm_result *prev = job->previous;
    gm_result *r = NULL;
    gm_error e;
    job->previous = NULL;
    double t = bench_now(), c = cpu_seconds();
    if (gm_pipeline_run(job, NULL, &r, &e) != GM_OK)
        printf("  cold run failed: %s\n", e.msg);
    *wall = bench_now() - t;
    *cpu = cpu_seconds() - c;
    job->previous = prev;
    return r;
}

/* What the web page asks for when it re-runs on an edit (web/app.js LIVE_OUTPUTS): every
 * artifact but initial.ply, which it does not show (with the camera model the initial
 * deformation is then not needed). */
static unsigned page_rerun_outputs(unsigned outputs)
{
    return outputs & ~(unsigned)GM_OUTPUT_INITIAL;
}

/* The pin moved on MOVE_REPEATS more times along the walk (bench_pin_walk), each job on the
 * previous one's result, as the daemon's row does (bench/daemon.c): one run on a VM varies
 * by ±15 %, so the row also gives the median of these and the first move. Takes r (the
 * first move's result) and frees the chain; leaves con as it found it. */
#define MOVE_REPEATS 4
static void repeat_moves(gm_job *job, const gm_mesh *mesh, gm_constraint *con, size_t k,
                         gm_result *r, unsigned all_outputs, case_figures *fig)
{
    gm_constraint *walk = malloc((MOVE_REPEATS + 3) * k * sizeof *walk);
    double walls[MOVE_REPEATS + 1] = {fig->moved};
    char each[256]; /* every move's seconds and the distance fields it computed */
    int n = 1, at = snprintf(each, sizeof each, "%.3f (%zu)", fig->moved, fig->moved_fields);
    if (walk) {
        bench_pin_walk(mesh, con, k, MOVE_REPEATS + 2, walk);
        for (int i = 0; i < MOVE_REPEATS; i++) {
            gm_result *next = NULL;
            gm_error e;
            job->constraints = walk + (size_t)(i + 2) * k;
            job->previous = r;
            double t = bench_now();
            if (gm_pipeline_run(job, NULL, &next, &e) != GM_OK) {
                printf("  repeated moved-pin run failed: %s\n", e.msg);
                break;
            }
            walls[n++] = bench_now() - t;
            if (at > 0 && (size_t)at < sizeof each)
                at += snprintf(each + at, sizeof each - (size_t)at, ", %.3f (%zu)", walls[n - 1],
                               gm_result_info_get(next)->cache_misses);
            gm_result_free(r);
            r = next;
        }
        /* one more move on, with every output (initial.ply too) */
        unsigned page = job->params.outputs;
        gm_result *next = NULL;
        gm_error e;
        job->params.outputs = all_outputs;
        job->constraints = walk + (size_t)(MOVE_REPEATS + 2) * k;
        job->previous = r;
        double t = bench_now();
        if (n == MOVE_REPEATS + 1 && gm_pipeline_run(job, NULL, &next, &e) == GM_OK) {
            fig->moved_all = bench_now() - t;
        }
        gm_result_free(next);
        job->params.outputs = page;
        job->constraints = con;
    }
    gm_result_free(r);
    free(walk);
    qsort(walls, (size_t)n, sizeof walls[0], cmp_double);
    fig->moved_n = n;
    fig->moved_min = walls[0];
    fig->moved_median = n % 2 ? walls[n / 2] : 0.5 * (walls[n / 2 - 1] + walls[n / 2]);
    printf("  %-10s moved on %d more times, each job on the previous one's state: min %.3f s, "
           "median %.3f s of %d moves; one more with every output (initial.ply too) %.3f s\n"
           "  %-10s   each move's seconds (and mesh distance fields computed): %s\n",
           "", n - 1, fig->moved_min, fig->moved_median, n, fig->moved_all, "", each);
}

/*
 * The interactive rows, on the daemon's code path: each job gets the previous job's result
 * as kept state (gm_job.previous), beside the kept mesh surface, grid and field cache.
 * First constraint 0 moves (both deformations warm-started); then, from the first run, ω
 * alone changes (the stages before the final deformation are taken from the kept result).
 * Each beside the same job without the previous result.
 */
static void moved_pin(const bcase *c, gm_job *job, const gm_mesh *mesh, gm_constraint *con,
                      size_t k, const gm_result *first, case_figures *fig)
{
    (void)c;
    gm_error e;
    gm_result *r2 = NULL, *r3 = NULL;
    gm_constraint pin = con[0];
    bench_move_pin(mesh, con, k);
    /* as the web page re-runs on an edit, this row and every one after it (the last move
     * of repeat_moves has every output, as the page's Run button asks) */
    const unsigned all = job->params.outputs;
    job->params.outputs = page_rerun_outputs(all);
    job->previous = first;
    double t1 = bench_now(), c1 = cpu_seconds();
    if (gm_pipeline_run(job, NULL, &r2, &e) != GM_OK) {
        printf("  moved-pin run failed: %s\n", e.msg);
        return;
    }
    fig->moved = bench_now() - t1;
    fig->moved_cpu = cpu_seconds() - c1;
    const gm_result_info *in = gm_result_info_get(r2);
    fig->moved_fields = in->cache_misses;
    fig->moved_iterations[0] = in->deform_initial.iterations;
    fig->moved_iterations[1] = in->deform_final.iterations;
    print_row("moved pin", in);
    printf("  %-10s one constraint moved: %.3f s wall (CPU %.2f) with kept state, %d + %d "
           "iterations warm, model %s, outputs as the page's re-run (all but initial.ply)\n",
           "", fig->moved, fig->moved_cpu, fig->moved_iterations[0], fig->moved_iterations[1],
           gm_model_name(in->model));
    size_t nv = gm_mesh_vertex_count(mesh);
    int64_t w = in->width, h = in->height;
    gm_result *cold = cold_twin(job, &fig->moved_cold, &fig->moved_cold_cpu);
    if (cold) {
        const gm_result_info *ci = gm_result_info_get(cold);
        fig->moved_cold_iterations[0] = ci->deform_initial.iterations;
        fig->moved_cold_iterations[1] = ci->deform_final.iterations;
        uv_gap(r2, cold, nv, w, h, &fig->moved_uv_max, &fig->moved_uv_p99, &fig->moved_one_only);
        printf("  %-10s the same cold (caches kept): %.3f s wall (CPU %.2f), %d + %d "
               "iterations; uv kept vs cold: max %.3g px, p99 %.3g px, %zu of %zu vertices "
               "with uv in one only\n",
               "", fig->moved_cold, fig->moved_cold_cpu, fig->moved_cold_iterations[0],
               fig->moved_cold_iterations[1], fig->moved_uv_max, fig->moved_uv_p99,
               fig->moved_one_only, nv);
        gm_result_free(cold);
    }
    /* ω from the first (cold) run, the pin back: the kept state a cold run made, so that
     * the uv compare with a cold run's exactly (from the moved-pin run they would follow
     * its warm-started initial surface) */
    con[0] = pin;
    job->previous = first;
    job->params.omega *= 2.0;
    t1 = bench_now(), c1 = cpu_seconds();
    if (gm_pipeline_run(job, NULL, &r3, &e) == GM_OK) {
        fig->omega = bench_now() - t1;
        fig->omega_cpu = cpu_seconds() - c1;
        in = gm_result_info_get(r3);
        fig->omega_skipped = in->stages_skipped;
        print_row("omega x2", in);
        printf("  %-10s omega alone changed: %.3f s wall (CPU %.2f), stages skipped:", "",
               fig->omega, fig->omega_cpu);
        for (int s = 0; s < GM_STAGE_COUNT; s++)
            if (in->stages_skipped & (1u << s))
                printf(" %s", gm_stage_name((gm_stage)s));
        printf("\n");
        cold = cold_twin(job, &fig->omega_cold, &fig->omega_cold_cpu);
        if (cold) {
            double p99;
            uv_gap(r3, cold, nv, w, h, &fig->omega_uv_max, &p99, &fig->omega_one_only);
            printf("  %-10s the same cold (caches kept): %.3f s wall (CPU %.2f); uv kept vs "
                   "cold: max %.3g px, %zu vertices with uv in one only\n",
                   "", fig->omega_cold, fig->omega_cold_cpu, fig->omega_uv_max,
                   fig->omega_one_only);
            gm_result_free(cold);
        }
    } else {
        printf("  omega run failed: %s\n", e.msg);
    }
    job->params.omega /= 2.0;
    gm_result_free(r3);
    repeat_moves(job, mesh, con, k, r2, all, fig);
    job->previous = NULL;
    job->params.outputs = all;
}

/* The moved-pin job through a real geomaskd (bench/daemon.c), after the in-process rows. */
static void through_daemon(const bench_daemon_case *dc, case_figures *fig)
{
#ifdef GM_BENCH_DAEMON
    bench_daemon_figures *d = &fig->daemon;
    fflush(stdout);
    fig->daemon_ran = bench_daemon_moved_pin(dc, d) ? -1 : 1;
    if (fig->daemon_ran < 0) {
        printf("  %-10s geomaskd: %s\n", "", d->error);
        return;
    }
    const bench_daemon_job *j[2] = {&d->cold, &d->moved};
    const char *what[2] = {"first job (cold daemon)", "moved pin (kept state warm)"};
    printf("  %-10s through geomaskd (engine_threads %d, outputs: %s):\n", "", dc->engine_threads,
           d->outputs);
    const int st[5] = {GM_STAGE_DEFORM_INITIAL, GM_STAGE_GEODESICS_MESH, GM_STAGE_GEODESICS_IMAGE,
                       GM_STAGE_MATCHING, GM_STAGE_DEFORM_FINAL};
    for (int i = 0; i < 2; i++) {
        printf("  %-10s", i ? "daemon mv" : "daemon 1st");
        double sum = 0;
        for (int s = 0; s < 5; s++) {
            printf(" %8.3f", j[i]->seconds[st[s]]);
            sum += j[i]->seconds[st[s]];
        }
        printf(" %8.3f   (+ uv %.3f, load %.3f, write %.3f)\n", sum + j[i]->seconds[GM_STAGE_UV],
               j[i]->seconds[GM_STAGE_UV], j[i]->load, j[i]->write);
    }
    for (int i = 0; i < 2; i++)
        printf("  %-10s   %-28s POST -> succeeded %.3f s: POST answered %.3f s, queued %.3f s, "
               "worker run %.3f s (job's own %.3f s: load %.3f, write %.3f), seen %.3f s after; "
               "previous used %s, %d stages skipped\n",
               "", what[i], j[i]->wall, j[i]->post, j[i]->queued, j[i]->run, j[i]->job_total,
               j[i]->load, j[i]->write, j[i]->seen, j[i]->previous_used ? "yes" : "no",
               __builtin_popcount(j[i]->skipped));
    printf(
        "  %-10s   moved-pin jobs (the walk), each on the previous one's state: min %.3f s, median "
        "%.3f s of %d; then report.json + textured.glb (the page's reads) %.3f s\n",
        "", d->moved_min, d->moved_median, d->n_moved, d->fetch);
#else
    (void)dc;
    (void)fig;
#endif
}

static int run_case(const bcase *c, const gm_params *base, case_figures *fig)
{
    memset(fig, 0, sizeof *fig);
    fig->total = fig->moved = fig->omega = fig->moved_cold = fig->omega_cold = NAN;
    fig->moved_uv_max = fig->moved_uv_p99 = fig->omega_uv_max = NAN;
    fig->moved_min = fig->moved_median = fig->moved_all = NAN;
    const char *mp = bench_shared(c->mesh), *ip = bench_shared(c->image),
               *cp = bench_shared(c->constraints);
    if (!mp || !ip || !cp) {
        printf("%s: shared data missing, skipped\n", c->name);
        return 0;
    }
    size_t n;
    gm_error e;
    unsigned char *b = bench_read_file(mp, &n);
    gm_mesh *mesh = NULL;
    gm_image *img = NULL;
    gm_constraint *con = NULL;
    size_t k = 0;
    double t0 = bench_now();
    int ok = b && gm_mesh_parse(b, n, NULL, &mesh, &e) == GM_OK;
    free(b);
    b = bench_read_file(ip, &n);
    ok = ok && b && gm_image_decode(b, n, NULL, &img, &e) == GM_OK;
    free(b);
    b = bench_read_file(cp, &n);
    ok = ok && b && api_constraints_parse((const char *)b, n, &con, &k, &e) == GM_OK;
    free(b);
    if (ok && c->width > 0) { /* a large image: resample, scale the pins with it */
        double fx = (double)c->width / (double)gm_image_width(img),
               fy = (double)c->height / (double)gm_image_height(img);
        gm_image *big = resample(img, c->width, c->height);
        gm_image_free(img);
        img = big;
        ok = img != NULL;
        snprintf(e.msg, sizeof e.msg, "cannot resample the image");
        for (size_t q = 0; q < k; q++) {
            con[q].x *= fx;
            con[q].y *= fy;
        }
    }
    double load = bench_now() - t0;
    if (!ok) {
        printf("%s: cannot load inputs: %s\n", c->name, e.msg);
        return 1;
    }
    gm_job job;
    memset(&job, 0, sizeof job);
    job.mesh = mesh;
    job.image = img;
    job.constraints = con;
    job.k = k;
    job.params = *base;
    job.load_seconds = load;
    /* kept state, as the daemon keeps it across jobs */
    gm_geodesic_params gp = base->geodesics;
    gp.threads = base->threads;
    gm_geosurface *gs = NULL;
    gm_grid *grid = NULL;
    gmt_mem_cache mc;
    memset(&mc, 0, sizeof mc);
    gm_field_cache cache = gmt_mem_cache_hooks(&mc);
    ok = gm_geosurface_from_mesh(mesh, &gp, &gs, &e) == GM_OK &&
         gm_grid_create(gm_image_width(img), gm_image_height(img), &grid, NULL, &e) == GM_OK;
    job.mesh_surface = gs;
    job.grid = grid;
    job.cache = &cache;
    gm_result *r = NULL;
    printf("%s (%s here: %zu V, %lldx%lld px, k = %zu)\n", c->name, c->paper_size,
           gm_mesh_vertex_count(mesh), (long long)gm_image_width(img),
           (long long)gm_image_height(img), k);
    printf("  %-10s %8s %8s %8s %8s %8s %8s\n", "", "Deform1", "MeshGeod", "TextGeod", "Matching",
           "Deform2", "Total");
    if (c->paper[5] > 0) {
        printf("  %-10s", "paper");
        for (int i = 0; i < 6; i++)
            printf(" %8.2f", c->paper[i]);
        printf("\n");
    }
    double c0 = cpu_seconds();
    if (ok && gm_pipeline_run(&job, NULL, &r, &e) == GM_OK) {
        print_row("geomask", gm_result_info_get(r));
        const gm_result_info *in = gm_result_info_get(r);
        fig->cpu = cpu_seconds() - c0;
        fig->total = in->total_seconds - load;
        fig->rss_mib = bench_peak_rss_mib();
        snprintf(fig->solver, sizeof fig->solver, "%s", gm_solver_name(in->deform_final.solver));
        fig->iterations[0] = in->deform_initial.iterations;
        fig->iterations[1] = in->deform_final.iterations;
        snprintf(fig->model, sizeof fig->model, "%s", gm_model_name(in->model));
        printf("  %-10s model %s, load %.3f s, solver %s (%d + %d iterations, grid step %d + %d), "
               "per-size setup %.3f s, "
               "coverage %.3f, flipped %.4f, residual %.2e, %zu mismatch pairs, peak RSS %.0f "
               "MiB, CPU %.2f s\n",
               "", fig->model, load, fig->solver, fig->iterations[0], fig->iterations[1],
               in->deform_initial.grid_step, in->deform_final.grid_step,
               in->deform_initial.setup_seconds + in->deform_final.setup_seconds,
               in->metrics.coverage, in->metrics.uv_flipped, in->metrics.constraint_residual,
               in->n_pairs, fig->rss_mib, fig->cpu);
    } else {
        printf("  run failed: %s\n", e.msg);
        ok = 0;
    }
    /* the in-process rows' constraints and moved pin, for the daemon's jobs */
    gm_constraint *first =
        ok && c->moved_now ? malloc((MOVE_REPEATS + 2) * k * sizeof *first) : NULL;
    if (first)
        bench_pin_walk(mesh, con, k, MOVE_REPEATS + 1, first);
    if (ok && c->moved_now)
        moved_pin(c, &job, mesh, con, k, r, fig);
    if (first) {
        gm_params rerun = *base;
        rerun.outputs = page_rerun_outputs(base->outputs);
        bench_daemon_case dc = {
            mp,
            ip,
            c->width > 0 ? img : NULL,
            first,
            first + k,
            k,
            base,
            &rerun,
            base->threads > 0 ? base->threads : (int)sysconf(_SC_NPROCESSORS_ONLN),
            MOVE_REPEATS};
        through_daemon(&dc, fig);
    }
    free(first);
    gm_result_free(r);
    gm_grid_free(grid);
    gm_geosurface_free(gs);
    gmt_mem_cache_free(&mc);
    gm_mesh_free(mesh);
    gm_image_free(img);
    free(con);
    return ok && fig->daemon_ran >= 0 ? 0 : 1;
}

static void print_summary(const case_figures *fig, const int *ran)
{
    char host[256] = "?", cpu[600] = "?";
    gethostname(host, sizeof host);
    FILE *f = fopen("/proc/cpuinfo", "r");
    char line[512];
    while (f && fgets(line, sizeof line, f))
        if (!strncmp(line, "model name", 10)) {
            char *colon = strchr(line, ':');
            snprintf(cpu, sizeof cpu, "%s", colon ? colon + 2 : line);
            cpu[strcspn(cpu, "\n")] = 0;
            break;
        }
    if (f)
        fclose(f);
    double load[1] = {-1};
    FILE *la = fopen("/proc/loadavg", "r");
    if (la && fscanf(la, "%lf", &load[0]) != 1)
        load[0] = -1;
    if (la)
        fclose(la);
    printf("\n# issue 9: machine %s (%s, %ld cpus), load average %.1f while measuring\n", host, cpu,
           sysconf(_SC_NPROCESSORS_ONLN), load[0]);
    printf("| %-44s | %-22s | %-18s | %-30s |\n", "case", "now (direct)", "target", "this run");
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        if (!ran[c])
            continue;
        const bcase *b = &cases[c];
        const case_figures *x = &fig[c];
        char label[96], target[48], got[96];
        snprintf(label, sizeof label, "%s %lldx%lld", b->name, (long long)b->width,
                 (long long)b->height);
        if (!b->width)
            snprintf(label, sizeof label, "%s (%s)", b->name, b->paper_size);
        if (b->target_mib > 0)
            snprintf(target, sizeof target, "< %.2g s, < %.0f MiB", b->target_s, b->target_mib);
        else
            snprintf(target, sizeof target, "< %.2g s", b->target_s);
        snprintf(got, sizeof got, "%.2f s (CPU %.2f), %.0f MiB, %s, %s", x->total, x->cpu,
                 x->rss_mib, x->model, x->solver);
        printf("| %-44s | %-22s | %-18s | %-30s |\n", label, b->now, target, got);
        if (b->moved_now) {
            char m[96];
            snprintf(m, sizeof m, "%.3f s median of %d moves (first %.3f s, CPU %.2f, %d + %d it)",
                     x->moved_median, x->moved_n, x->moved, x->moved_cpu, x->moved_iterations[0],
                     x->moved_iterations[1]);
            printf("| %-44s | %-22s | < %-16.2g | %-30s |\n", "  one constraint moved, state kept",
                   b->moved_now, b->moved_target_s, m);
            snprintf(m, sizeof m, "%.3f s (one more move)", x->moved_all);
            printf("| %-44s | %-22s | %-18s | %-30s |\n", "    with every output (initial.ply too)",
                   "-", "-", m);
            snprintf(m, sizeof m, "%.3f s (CPU %.2f), %d + %d it", x->moved_cold, x->moved_cold_cpu,
                     x->moved_cold_iterations[0], x->moved_cold_iterations[1]);
            printf("| %-44s | %-22s | %-18s | %-30s |\n", "    the same cold (caches kept)", "-",
                   "-", m);
            snprintf(m, sizeof m, "uv max %.3g px, p99 %.3g px, %zu one only", x->moved_uv_max,
                     x->moved_uv_p99, x->moved_one_only);
            printf("| %-44s | %-22s | %-18s | %-30s |\n", "    kept against cold", "-", "-", m);
            int nskip = 0;
            for (int s = 0; s < GM_STAGE_COUNT; s++)
                nskip += (x->omega_skipped >> s) & 1u;
            snprintf(m, sizeof m, "%.3f s (CPU %.2f), %d stages skipped", x->omega, x->omega_cpu,
                     nskip);
            printf("| %-44s | %-22s | %-18s | %-30s |\n", "  omega alone changed, state kept", "-",
                   "(issue 10)", m);
            snprintf(m, sizeof m, "%.3f s (CPU %.2f); uv max %.3g px", x->omega_cold,
                     x->omega_cold_cpu, x->omega_uv_max);
            printf("| %-44s | %-22s | %-18s | %-30s |\n", "    the same cold (caches kept)", "-",
                   "-", m);
            const bench_daemon_figures *d = &x->daemon;
            if (x->daemon_ran > 0)
                snprintf(m, sizeof m, "%.3f s median of %d moves (first %.3f s, job's own %.3f s)",
                         d->moved_median, d->n_moved, d->moved.wall, d->moved.job_total);
            else
                snprintf(m, sizeof m, "%s",
                         x->daemon_ran < 0 ? "failed (see above)"
                                           : "not measured (built without geomaskd or libcurl)");
            printf("| %-44s | %-22s | < %-16.2g | %-30s |\n",
                   "  the same through geomaskd (POST -> succeeded)", "-", 0.4, m);
            if (x->daemon_ran > 0) {
                snprintf(m, sizeof m, "%.3f s (job's own %.3f s)", d->cold.wall, d->cold.job_total);
                printf("| %-44s | %-22s | %-18s | %-30s |\n", "    first job, cold daemon", "-",
                       "-", m);
                char o[520];
                snprintf(o, sizeof o, "first job %s: %s; moved pins as the page's re-run: %s",
                         d->default_outputs ? "none named (the page's Run)" : "--no-initial",
                         d->outputs, d->moved_outputs);
                printf("| %-44s | %-22s | %-18s | %-30s |\n", "    outputs requested", "-", "-", o);
            }
        }
    }
}

int main(int argc, char **argv)
{
    gm_system_limit_openmp(argv);
    gm_params p;
    gm_params_init(&p);
    const char *want[16];
    int nwant = 0, child = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--geodesics") && i + 1 < argc)
            gm_geodesic_method_parse(argv[++i], &p.geodesics.method);
        else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
            p.threads = (int)strtol(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--solver") && i + 1 < argc)
            gm_solver_parse(argv[++i], &p.solver);
        else if (!strcmp(argv[i], "--model") && i + 1 < argc)
            gm_model_parse(argv[++i], &p.model);
        else if (!strcmp(argv[i], "--no-initial"))
            p.outputs &= ~(unsigned)GM_OUTPUT_INITIAL;
        else if (!strcmp(argv[i], "--child-fd") && i + 1 < argc)
            child = (int)strtol(argv[++i], NULL, 10);
        else if (nwant < 16)
            want[nwant++] = argv[i];
    }
    if (child >= 0) { /* one case, figures to the parent */
        for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++)
            if (nwant == 1 && !strcmp(want[0], cases[c].name)) {
                case_figures fig;
                int rc = run_case(&cases[c], &p, &fig);
                fflush(stdout);
                if (write(child, &fig, sizeof fig) != (ssize_t)sizeof fig)
                    rc = 1;
                return rc;
            }
        return 2;
    }
    bench_header("table1", argc, argv);
    printf("# geodesics %s, solver %s, model %s, outputs %s; seconds; paper: AMD Opteron-250 "
           "(2005)\n",
           gm_geodesic_method_name(p.geodesics.method), gm_solver_name(p.solver),
           gm_model_name(p.model), p.outputs & GM_OUTPUT_INITIAL ? "all" : "without initial.ply");
    int rc = 0;
    enum { NCASES = sizeof cases / sizeof cases[0] };
    case_figures fig[NCASES];
    int ran[NCASES];
    memset(ran, 0, sizeof ran);
    for (size_t c = 0; c < NCASES; c++) {
        int sel = nwant == 0;
        for (int w = 0; w < nwant; w++)
            sel |= !strcmp(want[w], cases[c].name);
        if (!sel)
            continue;
        int fd[2];
        if (pipe(fd) != 0)
            return 1;
        fflush(stdout);
        pid_t pid = fork();
        if (pid == 0) {
            close(fd[0]);
            char fdarg[16];
            snprintf(fdarg, sizeof fdarg, "%d", fd[1]);
            char *av[16];
            int n = 0;
            av[n++] = argv[0];
            av[n++] = (char *)cases[c].name;
            av[n++] = "--child-fd";
            av[n++] = fdarg;
            av[n++] = "--geodesics";
            av[n++] = (char *)gm_geodesic_method_name(p.geodesics.method);
            av[n++] = "--solver";
            av[n++] = (char *)gm_solver_name(p.solver);
            av[n++] = "--model";
            av[n++] = (char *)gm_model_name(p.model);
            char th[16];
            snprintf(th, sizeof th, "%d", p.threads);
            av[n++] = "--threads";
            av[n++] = th;
            if (!(p.outputs & GM_OUTPUT_INITIAL))
                av[n++] = "--no-initial";
            av[n] = NULL;
            execv("/proc/self/exe", av);
            _exit(127);
        }
        close(fd[1]);
        ran[c] = read(fd[0], &fig[c], sizeof fig[c]) == (ssize_t)sizeof fig[c];
        close(fd[0]);
        int status = 0;
        waitpid(pid, &status, 0);
        rc |= !WIFEXITED(status) || WEXITSTATUS(status) != 0;
    }
    print_summary(fig, ran);
    return rc;
}
