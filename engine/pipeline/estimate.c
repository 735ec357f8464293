/*
 * Memory admission (geomask/pipeline.h, gm_estimate_memory): what a run will need, from the
 * sizes alone, before anything is allocated.
 *
 * The model follows the pipeline's stages: each stage's peak is what it allocates at its
 * worst plus what earlier stages left alive (the initial surface and the grid analysis
 * live to the end of the run, the mesh distance fields and the mesh's geodesic state from
 * geodesics_mesh on, the image fields until matching ends). The run's estimate is the
 * largest stage. Every coefficient is a byte count read off the code's arrays where they
 * are plain (4 bytes per float field entry, 24 per node position, 48 per anchor) and fitted
 * to measured peaks where a library decides (CHOLMOD's factor and workspace, the geodesic
 * state), then rounded up. Measured with the engine's own accounting (gm_result_info.
 * memory_peak) and the maximum RSS of `geomask run` (report.json memory.peak_rss_bytes), on
 * the command's example face (96² cells, k = 12) at 64² .. 2048² and on the shared cases
 * with every solver and model. Multigrid (auto from 64²): the run's peak was 30-54 % of
 * `run` up to 256², where the fixed margin dominates, and 82-89 % from 512² to 2048²
 * (2048²: 773 MB peak, 866 MB estimated); on the shared cases 25-91 % (spot 1024² with the
 * geodesic model the tightest; nefertiti 200K the loosest, where the auto model's bound
 * covers a uv solve the camera does not run). Direct: 52-85 % (spot 1024²: 1431 MiB of
 * 1684). The peak RSS stayed below `total` in every case. test_memory and
 * test_pipeline_shared check the bound; docs/SERVICE.md "Limits" has the figures.
 *
 * N = W × H grid nodes, V vertices, T triangles, C polygon corners, k constraints.
 *
 * Solvers. The deformations are the largest term of most jobs, and each solver has its own
 * (deform_term below). The direct path (CHOLMOD's supernodal Cholesky on the nested-
 * dissection ordering) is measured: nnz(L) grows as N·log N on the grid — for square
 * grids nnz(L)/N rose from 50.6 at 64² to 108.3 at 1024², 14.5 per doubling of the side;
 * elongated grids stayed below the square grid of the same N (1024×256: 23.0 M against
 * 24.5 M at 512²) — and a deformation holds 9 bytes per nonzero (values, supernodal
 * indices, the update workspace) and 470 per node (the assembled matrix, its pattern for
 * the analysis, right-hand sides, solution and refinement vectors). The multigrid solver
 * is O(N): about 140 bytes per node and 0.1 KB per anchor and level (deform_multigrid).
 *
 * Models and the uv solve. The estimate bounds every model the job may run: auto chooses
 * after the mesh geodesics, so its figure is the geodesic path's (the image fields, the
 * matching and the uv solve), which bounds the camera's (no image fields, no uv solve,
 * a visibility pass of 48 bytes per vertex) and the isometric model's (flat fields of the
 * same size, no geodesic state). The robust uv solve (params.uv_solve other than none)
 * factors a Laplacian over the mesh after the image fields are freed (uv_solve_term;
 * measured 760 bytes per vertex on nefertiti 200K).
 */
#include <math.h>
#include <string.h>

#include <geomask/pipeline.h>

#include "core/internal.h"

#define MIB ((int64_t)1 << 20)

/* What a process holds besides the run: code and libraries (about 10 MiB resident,
 * measured), OpenBLAS's per-thread buffers as CHOLMOD's supernodal factorization touches
 * them, thread stacks. */
#define PROCESS_BYTES (48 * MIB)

/* The measured figures are rounded up by this fraction and a fixed slack, for allocator
 * rounding and the small arrays the model leaves out. */
#define MARGIN_FRACTION 0.10
#define MARGIN_BYTES    (4 * MIB)

static double log2_at_least(double x, double lo)
{
    return x > lo ? log2(x) : log2(lo);
}

/* nnz(L) of the grid's factor on the nested-dissection ordering (see above): an upper
 * bound fitted to the measured square grids, N·(15·log2 √N − 38). */
static double direct_nnz_l(double n)
{
    double per_node = 15.0 * 0.5 * log2_at_least(n, 16.0) - 38.0;
    return n * (per_node > 16.0 ? per_node : 16.0);
}

/* One direct deformation at its peak: factor, matrix, vectors (the grid analysis made in
 * the same stage included). */
static double deform_direct(double n)
{
    return 9.0 * direct_nnz_l(n) + 470.0 * n;
}

/* The multigrid hierarchy (grid_mg.c), replayed from the grid's size: its levels, the bands
 * of border stencils it keeps (25 doubles per node within 2 of a border, on every level)
 * and the coarsest level's node count. */
typedef struct mg_shape {
    double levels, band_nodes, coarsest;
} mg_shape;

static mg_shape mg_shape_of(double w, double h)
{
    mg_shape m = {0, 0, 0};
    for (;;) {
        double n = w * h;
        m.levels++;
        m.band_nodes += 5.0 > w || 5.0 > h ? n : 4.0 * w + (h - 4.0) * 4.0;
        m.coarsest = n;
        if ((w <= 24.0 && h <= 24.0) || m.levels == 40)
            break;
        w = floor(w / 2.0) + 1.0;
        h = floor(h / 2.0) + 1.0;
    }
    return m;
}

/* What the grid keeps for the solver from the first deformation to the end of the run: the
 * direct solver's ordering and symbolic analysis, or the multigrid hierarchy's bands. */
static double grid_kept(gm_solver solver, double w, double h)
{
    if (solver == GM_SOLVER_DIRECT)
        return 90.0 * w * h;
    return 200.0 * mg_shape_of(w, h).band_nodes;
}

/*
 * One multigrid deformation at its peak (grid_mg.c, grid_mg_solve.c, grid_deform.c): per
 * fine node the Jacobi diagonal and 3 work vectors (32 bytes), the coarse levels' diagonal
 * and 7 vectors (64 bytes per node of about N/3 coarse nodes, rounded up to 25 per fine
 * node), the conjugate gradients' 4 vectors (32) and the solve's right-hand sides and
 * iterates (6 columns, 9 for the paper operator's affine term: 48 or 72); per anchor one
 * merged 4 × 4 block (88 bytes) on every level and the sort's scratch (40); the coarsest
 * level's dense matrix. Measured 110-140 bytes per node (issue 9; spot 1024²: 138). On
 * grids where the coordinates are solved side by side (GM_MULTIGRID_SIDE_BY_SIDE_NODES),
 * each thread beside the caller's holds its own work vectors and scratch: 3 + 4 fine and 7
 * coarse vectors, measured 75 bytes per node on square lattices and up to 84 on strips a few
 * nodes high (their coarse levels stop shrinking), counted as 96 (up to two such threads;
 * params.threads 0 may mean any number of cores).
 */
static double deform_multigrid(const gm_params *p, double w, double h, double anchors)
{
    mg_shape m = mg_shape_of(w, h);
    double per_node = 32.0 + 25.0 + 32.0 + (p->smoothness == GM_SMOOTHNESS_PAPER ? 72.0 : 48.0);
    if (w * h <= (double)GM_MULTIGRID_SIDE_BY_SIDE_NODES && p->threads != 1)
        per_node += 96.0 * (p->threads == 2 ? 1 : 2);
    return per_node * w * h + anchors * (88.0 * m.levels + 40.0) + 8.0 * m.coarsest * m.coarsest;
}

/* The solver params->solver resolves to on a w × h grid (gm_grid_pick_solver's rule). */
static gm_solver solver_of(const gm_params *p, double n)
{
    if (p->solver != GM_SOLVER_AUTO)
        return p->solver;
    return n < (double)GM_AUTO_DIRECT_NODES ? GM_SOLVER_DIRECT : GM_SOLVER_MULTIGRID;
}

/* The deformation term of the solver the job runs with, for `anchors` anchors. */
static double deform_term(const gm_params *p, double w, double h, double anchors)
{
    if (solver_of(p, w * h) == GM_SOLVER_DIRECT)
        return deform_direct(w * h);
    return deform_multigrid(p, w, h, anchors);
}

/* Geodesic state over the mesh (gm_geosurface, kept to the end of the run): fast marching
 * keeps per-triangle normals, flags and the vertex-triangle lists (measured 255 bytes per
 * vertex on nefertiti 200K); heat keeps its factorizations, which grow as V·log V (1640
 * bytes per vertex measured at 33K, 1800 at 200K). */
static double mesh_state(const gm_params *p, double v, double t)
{
    if (p->geodesics.method == GM_GEODESICS_HEAT)
        return v * (900.0 + 60.0 * log2_at_least(v, 2.0)) + 40.0 * t;
    return 120.0 * v + 80.0 * t;
}

/* Geodesics over the initial surface, measured on nc nodes: fast marching's state, or the
 * heat method's factorizations (2500–2700 bytes per node measured at 65536 nodes). */
static double image_state(const gm_params *p, double nc, double k)
{
    if (p->geodesics.method == GM_GEODESICS_HEAT)
        return nc * (1300.0 + 100.0 * log2_at_least(nc, 2.0)) + 4.0 * k * nc;
    return 200.0 * nc + 4.0 * k * nc;
}

/* The image-geodesics grid step, as geodesics_image chooses it (pipeline.c). */
static double image_nodes(const gm_params *p, double n)
{
    double step = p->image_step;
    if (step <= 0) {
        step = floor(sqrt(n / 65536.0) + 0.5);
        step = step < 1 ? 1 : step > 8 ? 8 : step;
    }
    return step > 1 ? ceil(n / (step * step)) + 2.0 * sqrt(n) / step + 1.0 : n;
}

/* The robust uv solve over the matches (uv_solve.c, params.uv_solve other than none): its
 * Laplacian over the mesh factored by CHOLMOD (V·log V, as the harmonic fill's),
 * per-triangle local rotations and per-vertex targets, weights and unknowns. */
static double uv_solve_term(double v, double t)
{
    return v * (300.0 + 30.0 * log2_at_least(v, 2.0)) + 120.0 * t;
}

/* The lattice a deformation with `anchors` anchors runs on (pipeline.c's grid_step_of). */
typedef struct lattice {
    int step;
    double w, h;
    gm_solver solver;
} lattice;

static lattice lattice_of(const gm_params *p, int64_t width, int64_t height, double anchors)
{
    lattice l = {1, 0, 0, GM_SOLVER_AUTO};
    if (width >= 3 && height >= 3)
        l.step = p->grid_step > 0 ? gm_grid_step_clamp(width, height, p->grid_step)
                                  : gm_grid_auto_step(width, height, (size_t)anchors);
    l.w = (double)(width > 0 ? gm_grid_step_extent(width, l.step) : 0);
    l.h = (double)(height > 0 ? gm_grid_step_extent(height, l.step) : 0);
    l.solver = solver_of(p, l.w * l.h);
    return l;
}

/* A stepped solve's own arrays: the coarse surface, the interpolation's rows (ch × W), the
 * anchors mapped onto the lattice. */
static double stepped_extra(const lattice *l, double w, double anchors)
{
    return l->step > 1 ? 24.0 * l->w * l->h + 24.0 * l->h * w + 48.0 * anchors : 0.0;
}

static int64_t bytes(double x)
{
    double b = x * (1.0 + MARGIN_FRACTION) + (double)MARGIN_BYTES;
    return b < 9.0e18 ? (int64_t)ceil(b) : INT64_C(9000000000000000000);
}

void gm_estimate_memory(const gm_mesh *mesh, int64_t width, int64_t height, size_t k,
                        const gm_params *params, gm_memory_estimate *out)
{
    memset(out, 0, sizeof *out);
    gm_params defaults;
    if (!params) {
        gm_params_init(&defaults);
        params = &defaults;
    }
    double n = (double)(width > 0 ? width : 0) * (double)(height > 0 ? height : 0);
    double v = (double)gm_mesh_vertex_count(mesh), t = (double)gm_mesh_triangle_count(mesh);
    double f = (double)gm_mesh_face_count(mesh);
    double c = (double)gm_mesh_face_offsets(mesh)[gm_mesh_face_count(mesh)];
    double kk = (double)k;
    /* per-vertex arrays of the run: distance fields, matched pixels, uv, candidates,
     * adjacency; per corner: the summary's and the adjacency's edge lists */
    double carried = 4.0 * kk * v + 64.0 * v + 16.0 * c;
    double w = (double)(width > 0 ? width : 0);
    /* Each deformation runs on its lattice (grid.h, "Grid steps"): the initial one's step for
     * k anchors, the final one's for at most k + V (more anchors, a finer lattice: the bound).
     * A stepped solve also holds its coarse surface and the interpolation's rows (24 bytes
     * per node each) and the mapped anchors. A direct deformation's figure includes the grid
     * analysis it makes; a multigrid one's leaves out the hierarchy the grid keeps. */
    lattice li = lattice_of(params, width, height, kk),
            lf = lattice_of(params, width, height, kk + v);
    double surfaces = 24.0 * n;
    double kept_i = grid_kept(li.solver, li.w, li.h);
    double kept_f = lf.step == li.step ? 0.0 : grid_kept(lf.solver, lf.w, lf.h);
    double hier_i = li.solver == GM_SOLVER_DIRECT ? 0.0 : kept_i;
    double hier_f = lf.solver == GM_SOLVER_DIRECT ? 0.0 : kept_f;
    double extra_i = stepped_extra(&li, w, kk), extra_f = stepped_extra(&lf, w, kk + v);
    double kept = kept_i + surfaces;
    double mstate = mesh_state(params, v, t);
    double st[GM_STAGE_COUNT] = {0};
    double deform_i = deform_term(params, li.w, li.h, kk) + hier_i + extra_i;
    st[GM_STAGE_LOAD] = 64.0 * v + 16.0 * c;
    st[GM_STAGE_DEFORM_INITIAL] = deform_i + surfaces + 64.0 * v + 16.0 * c;
    st[GM_STAGE_GEODESICS_MESH] = kept + carried + mstate + 4.0 * kk * v;
    /* this stage's figure also covers what runs between geodesics_mesh and it: the initial
     * surface solved again without dropped outliers, and the model choice (the camera's
     * visibility: 48 bytes per vertex, bins of triangles) */
    double before = kept + carried + mstate;
    st[GM_STAGE_GEODESICS_IMAGE] =
        fmax(before + 4.0 * kk * n + image_state(params, image_nodes(params, n), kk),
             fmax(deform_i + surfaces + carried + mstate, before + 64.0 * v + 16.0 * t));
    /* the fields transposed per pixel, the search hierarchy's boxes (2k floats per node of
     * ~N/8), one pattern byte per pixel, the k × k ratios; then (the image fields freed)
     * the uv solve over the matches */
    st[GM_STAGE_MATCHING] =
        fmax(before + 8.0 * kk * n + kk * n + n + 16.0 * kk * kk + 40.0 * v,
             params->uv_solve != GM_UV_SOLVE_NONE ? before + 32.0 * v + uv_solve_term(v, t) : 0.0);
    st[GM_STAGE_DEFORM_FINAL] = deform_term(params, lf.w, lf.h, kk + v) + hier_f + extra_f +
                                kept_i + 2.0 * surfaces + carried + mstate + 48.0 * (kk + v) +
                                16.0 * kk * kk;
    kept += kept_f;
    /* the harmonic fill solves a Laplacian over the mesh (CHOLMOD, V·log V) */
    st[GM_STAGE_UV] = kept + surfaces + carried + mstate + 400.0 * v + 40.0 * c;
    /* the result's arrays; the writers stream through the sinks (a PNG row at a time) */
    st[GM_STAGE_WRITE] = 2.0 * surfaces + 8.0 * n + 64.0 * v + 16.0 * c;
    int last = GM_STAGE_WRITE;
    out->peak_stage = GM_STAGE_DEFORM_INITIAL;
    for (int s = 0; s <= last; s++) {
        out->stage[s] = bytes(st[s]);
        if (out->stage[s] > out->run)
            out->run = out->stage[s], out->peak_stage = (gm_stage)s;
    }
    /* the parsed mesh (positions, polygons, triangulation and its face map) and the image
     * (4 bytes per pixel at most, RGBA) */
    double mesh_bytes = 24.0 * v + 4.0 * (f + 1) + 4.0 * c + 16.0 * t + v / 8.0;
    /* params.weld runs on a welded copy of the mesh (its map: 4 bytes per vertex) */
    out->inputs =
        bytes(mesh_bytes * (params->weld ? 2.0 : 1.0) + (params->weld ? 4.0 * v : 0.0) + 4.0 * n);
    out->process = PROCESS_BYTES;
    out->total = out->inputs + out->run + out->process;
}
