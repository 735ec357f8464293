/*
 * The paper's Table 1 with the shared constraint files: per-stage seconds in the paper's
 * rows (Deform 1, Mesh Geod, Text Geod, Matching, Deform 2, Total), the paper's 2005
 * figures beside ours, peak RSS, and a re-run with one constraint moved to a neighbouring
 * vertex using kept per-mesh state (geodesic surface, grid analysis, field cache).
 *
 *   bench_table1 [case ...]    cases: face igea65k igea262k male eight (default: all)
 *   options: --geodesics heat|fmm, --threads N
 * Each case runs in this process in turn; peak RSS is the process's high-water mark so far.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <geomask/geomask.h>
#include <geomask/pipeline.h>

#include "api_constraints.h"
#include "reference.h"
#include "util.h"

typedef struct bcase {
    const char *name, *mesh, *image, *constraints;
    double paper[6]; /* Deform 1, Mesh Geod, Text Geod, Matching, Deform 2, Total */
    const char *paper_size;
} bcase;

static const bcase cases[] = {
    {"face",
     "meshes/face.off",
     "images/astronaut_200.png",
     "constraints/face-200x200-k24.json",
     {2.25, 0.12, 15.36, 0.01, 2.23, 19.97},
     "1394 V / 40K px"},
    {"igea65k",
     "meshes/igea_33k.obj",
     "images/astronaut_256.png",
     "constraints/igea_33k-256x256-k26.json",
     {4.45, 14.38, 27.56, 0.49, 4.52, 51.4},
     "33K V / 65K px"},
    {"igea262k",
     "meshes/igea_33k.obj",
     "images/astronaut.png",
     "constraints/igea_33k-512x512-k26.json",
     {35.03, 14.38, 123.24, 3.36, 36.51, 212.52},
     "33K V / 262K px"},
    {"male",
     "meshes/nefertiti_subdiv_200k.obj",
     "images/astronaut_256.png",
     "constraints/nefertiti_200k-256x256-k24.json",
     {4.32, 31.2, 25.44, 1.17, 4.48, 66.61},
     "220K V / 65K px"},
    {"eight",
     "meshes/eight.off",
     "images/astronaut_256.png",
     "constraints/eight-256x256-k26.json",
     {4.42, 0.312, 27.56, 1.17, 4.48, 36.83},
     "1536 V / 65K px"},
};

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

static int run_case(const bcase *c, const gm_params *base)
{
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
    gm_grid_free(grid); /* the first run analyses the grid itself, as a cold job would */
    grid = NULL;
    job.mesh_surface = gs;
    job.cache = &cache;
    gm_result *r = NULL;
    printf("%s (%s here: %zu V, %lldx%lld px, k = %zu)\n", c->name, c->paper_size,
           gm_mesh_vertex_count(mesh), (long long)gm_image_width(img),
           (long long)gm_image_height(img), k);
    printf("  %-10s %8s %8s %8s %8s %8s %8s\n", "", "Deform1", "MeshGeod", "TextGeod", "Matching",
           "Deform2", "Total");
    printf("  %-10s", "paper");
    for (int i = 0; i < 6; i++)
        printf(" %8.2f", c->paper[i]);
    printf("\n");
    if (ok && gm_pipeline_run(&job, NULL, &r, &e) == GM_OK) {
        print_row("geomask", gm_result_info_get(r));
        const gm_result_info *in = gm_result_info_get(r);
        printf("  %-10s load %.3f s, grid analysis %.3f s, coverage %.3f, flipped %.4f, "
               "residual %.2e, %zu mismatch pairs, peak RSS %.0f MiB\n",
               "", load, in->grid.analyse_seconds, in->metrics.coverage, in->metrics.uv_flipped,
               in->metrics.constraint_residual, in->n_pairs, bench_peak_rss_mib());
    } else {
        printf("  run failed: %s\n", e.msg);
        ok = 0;
    }
    if (ok) {
        /* re-run: constraint 0 moves to a neighbouring vertex; mesh state, grid and fields kept */
        if (gm_grid_create(gm_image_width(img), gm_image_height(img), &grid, NULL, &e) == GM_OK)
            job.grid = grid;
        const uint32_t *fo = gm_mesh_face_offsets(mesh), *fi = gm_mesh_face_indices(mesh);
        for (size_t f = 0; f < gm_mesh_face_count(mesh); f++)
            if (fi[fo[f]] == (uint32_t)con[0].vertex) {
                int64_t nb = fi[fo[f] + 1];
                int used = 0;
                for (size_t q = 0; q < k; q++)
                    used |= con[q].vertex == nb;
                if (!used) {
                    con[0].vertex = nb;
                    con[0].x += 1.0;
                    break;
                }
            }
        gm_result *r2 = NULL;
        double t1 = bench_now();
        if (gm_pipeline_run(&job, NULL, &r2, &e) == GM_OK) {
            double wall = bench_now() - t1;
            print_row("re-run", gm_result_info_get(r2));
            printf("  %-10s one constraint moved: %.3f s wall with kept state\n", "", wall);
        } else {
            printf("  re-run failed: %s\n", e.msg);
        }
        gm_result_free(r2);
    }
    gm_result_free(r);
    gm_grid_free(grid);
    gm_geosurface_free(gs);
    gmt_mem_cache_free(&mc);
    gm_mesh_free(mesh);
    gm_image_free(img);
    free(con);
    return ok ? 0 : 1;
}

int main(int argc, char **argv)
{
    bench_header("table1", argc, argv);
    gm_params p;
    gm_params_init(&p);
    const char *want[16];
    int nwant = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--geodesics") && i + 1 < argc)
            gm_geodesic_method_parse(argv[++i], &p.geodesics.method);
        else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
            p.threads = (int)strtol(argv[++i], NULL, 10);
        else if (nwant < 16)
            want[nwant++] = argv[i];
    }
    printf("# geodesics %s; seconds; paper: AMD Opteron-250 (2005)\n",
           gm_geodesic_method_name(p.geodesics.method));
    int rc = 0;
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        int sel = nwant == 0;
        for (int w = 0; w < nwant; w++)
            sel |= !strcmp(want[w], cases[c].name);
        if (sel)
            rc |= run_case(&cases[c], &p);
    }
    return rc;
}
