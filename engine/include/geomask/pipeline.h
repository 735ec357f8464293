/*
 * The whole method (SPEC section 2) as one call, over parsed inputs in memory:
 *   deform_initial   thin-plate (or paper) deformation of the image grid onto the k
 *                    constraints                                         (grid.h)
 *   geodesics_mesh   distances from the constraint vertices over the mesh, taken from the
 *                    caller's field cache when present                   (geodesics.h)
 *   geodesics_image  distances from the constraint pixels over the initial surface
 *   matching         mismatch detection, exact matching, subpixel refinement (match.h)
 *   deform_final     the deformation onto constraints (ω) and matches (σ)
 *   uv               texture coordinates and the harmonic fill           (uv.h)
 * then the metrics of SPEC section 3 (metrics.h). Artifacts are written afterwards, through
 * caller-supplied sinks (gm_pipeline_write); report.json is the caller's (api/ renders it
 * from gm_result_info), because the engine has no JSON.
 *
 * Reusable state — the per-mesh gm_geosurface, the per-size gm_grid, the distance-field
 * cache and the previous result on the same mesh and image size — is passed in by the
 * caller (the daemon keeps it across jobs); anything not passed is made for the run and
 * freed with it.
 *
 * A previous result (gm_job.previous) is the kept state of SPEC section 2: its surfaces
 * start both deformations (multigrid then needs a few iterations, not a full solve), and
 * when the new job differs from the one that made it only in omega, sigma, outputs or
 * threads — the constraints, the mesh, the image and every other parameter the same —
 * the stages before the final deformation are not run again: their results are taken
 * from it (gm_result_info.stages_skipped), because ω and σ shape the final surface only.
 */
#ifndef GM_PIPELINE_H
#define GM_PIPELINE_H

#include <stddef.h>
#include <stdint.h>

#include "constraints.h"
#include "geodesics.h"
#include "grid.h"
#include "image.h"
#include "match.h"
#include "mesh.h"
#include "metrics.h"
#include "model.h"
#include "progress.h"
#include "sink.h"
#include "status.h"
#include "uv.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Artifacts (SPEC section 4); `outputs` is a mask of these. */
enum {
    GM_OUTPUT_SURFACE = 1 << 0,      /* surface.ply */
    GM_OUTPUT_INITIAL = 1 << 1,      /* initial.ply */
    GM_OUTPUT_TEXTURED_OBJ = 1 << 2, /* textured.obj + textured.mtl + texture.png */
    GM_OUTPUT_TEXTURED_PLY = 1 << 3, /* textured.ply (+ texture.png) */
    GM_OUTPUT_REPORT = 1 << 4,       /* report.json (written by the caller) */
    GM_OUTPUT_TEXTURED_GLB = 1 << 5, /* textured.glb (texture embedded) */
    GM_OUTPUT_RELIEF_PLY = 1 << 6,   /* relief.ply (only when relief_amplitude != 0) */
    GM_OUTPUT_RELIEF_GLB = 1 << 7,   /* relief.glb (idem; not for a point cloud) */
    GM_OUTPUT_ALL = (1 << 8) - 1
};

/* The file name of one output bit ("surface.ply", ...); NULL for an unknown bit. */
const char *gm_output_name(unsigned bit);
/* Parse an artifact name ("surface.ply", "textured.obj", ..., also "textured.mtl" and
 * "texture.png" which map to their owner); 0 on success, -1 unknown. */
int gm_output_parse(const char *name, unsigned *bit);

/* SPEC section 1 parameters. gm_params_init gives the defaults in brackets. */
typedef struct gm_params {
    gm_smoothness smoothness;     /* [thin_plate] */
    gm_solver solver;             /* [auto] the deformations' solver (grid.h) */
    double omega;                 /* [1.0] weight of the k user constraints, final solve */
    double sigma;                 /* [1.0] weight of the matches; 0 = the initial surface */
    double threshold;             /* [0.01] TH = threshold × diag × k */
    double mismatch_ratio[2];     /* [0.8, 1.25] */
    gm_geodesic_params geodesics; /* method and its parameters (same on both surfaces) */
    int subpixel;                 /* [1] */
    gm_uv_fill uv_fill;           /* [harmonic] */
    unsigned outputs;             /* [GM_OUTPUT_ALL] */
    int threads;                  /* [0 = online cores] for the parallel stages */
    int image_step;               /* [0] image geodesics measured on every n-th grid node and
                                     interpolated (1 = every node); 0 = automatic, about
                                     256 × 256 measured nodes (512² → 2, 1024² → 4); the
                                     uv error moved by < 0.1 px up to step 4 (test_truth) */
    int grid_step;                /* [0] both deformations solved on every n-th grid node and
                                     interpolated (grid.h, "Grid steps"; 1 = every node);
                                     0 = automatic: gm_grid_auto_step of the size and the
                                     anchors (512² → 2, 10 MP → 12; grids up to 256² → 1) */
    int keep_folds;               /* [0] 0: unmatch vertices lying mostly in uv-flipped
                                     triangles (a far side matched mirror-wise; beyond the
                                     SPEC, see match_folds.c); 1: keep every match */
    int keep_outliers;            /* [0] 0: drop outlier constraints (see gm_outlier);
                                     1: keep them and only report them */
    gm_model model;               /* [auto] how texture coordinates are found (model.h) */
    gm_uv_solve_mode uv_solve;    /* [auto] the robust uv solve over the matches (uv.h):
                                     arap, asap, or auto (by model); none: uv straight
                                     from the matches (the paper's) */
    int weld;                     /* [0] 1: run on the mesh with vertices at one position
                                     merged (gm_mesh_weld); results are given for every
                                     vertex as read (copies share their vertex's uv) */
    double relief_amplitude;      /* [0] relief.ply/.glb displacement, in mean edge lengths
                                     per luminance unit (relief.h); 0: no relief */
    double relief_scale;          /* [8] the relief's high-pass sigma, pixels (0, 64] */
    int relief_subdivide;         /* [0] midpoint subdivision levels before displacing, 0..4 */
} gm_params;

/*
 * Bounds of the numeric parameters: every value is checked finite and in range where it
 * enters (a job submission, the command line), so nothing passes there that fails later.
 * The weights enter the normal equations squared next to the smoothness rows (entries of
 * order 1): beyond 1e4 (1e8 squared) the factorization loses the smoothness term to
 * rounding. threshold 10 already accepts every match (TH = threshold × diag × k); a
 * mismatch window wider than 1e-6 .. 1e6 flags nothing more.
 */
#define GM_PARAM_WEIGHT_MAX    1e4
#define GM_PARAM_THRESHOLD_MAX 10.0
#define GM_PARAM_RATIO_MAX     1e6
#define GM_PARAM_HEAT_TIME_MAX 1e6

/* The smallest image side a job takes: the deformation grid needs 3 × 3 nodes (gm_grid). */
#define GM_IMAGE_MIN_SIDE 3

void gm_params_init(gm_params *p);
/* Range checks with a message naming the parameter (GM_E_INVALID_ARG). */
gm_status gm_params_check(const gm_params *p, gm_error *err);

/* The constraints against the mesh and image size as the run will check them: on the welded
 * mesh when params->weld (gm_mesh_weld), where copies of one point become one vertex. */
gm_status gm_pipeline_check_constraints(const gm_constraint *constraints, size_t k,
                                        const gm_mesh *mesh, int64_t width, int64_t height,
                                        const gm_params *params, gm_error *err);

/* A per-mesh distance-field cache kept by the caller (SPEC section 2: fields are cached
 * per mesh content hash, method, method parameters and source vertex). */
typedef struct gm_field_cache {
    void *user;
    /* Copy the field for `key` (key->count floats) into `field`; return 1 when found and
     * valid, 0 otherwise. Called from the pipeline's thread. */
    int (*load)(void *user, const gm_geofield_header *key, float *field);
    /* Offer a freshly computed field (the cache's failures are its own business). */
    void (*store)(void *user, const gm_geofield_header *key, const float *field);
} gm_field_cache;

/*
 * An outlier constraint: its mesh geodesic distances to the other constraints disagree
 * with its image distances by more than 2× (relative to the median ratio of all pairs) for
 * more than half of them — typically a vertex picked through the mesh, on its far side.
 * Beyond the SPEC: such a constraint folds the initial surface through the mesh and ruins
 * the matching around it, so by default it is dropped (not used in any stage) and
 * reported; keep_outliers keeps it.
 */
typedef struct gm_outlier {
    size_t index; /* in the job's constraint list */
    int64_t vertex;
    size_t disagreeing;  /* constraints it disagrees with */
    size_t compared;     /* constraints it was compared with */
    double median_ratio; /* its median (mesh / image distance) relative to all pairs' */
    int dropped;
} gm_outlier;

typedef struct gm_result gm_result;

typedef struct gm_job {
    const gm_mesh *mesh;
    const gm_image *image;
    const gm_constraint *constraints;
    size_t k;
    gm_params params;
    double load_seconds; /* the caller's parse time, reported as stage "load" */
    int initial_only;    /* stop after deform_initial (geomask deform) */
    /* optional reusable state; NULL = made for this run */
    gm_geosurface *mesh_surface; /* from gm_geosurface_from_mesh(mesh, &params.geodesics) */
    const gm_grid *grid;         /* for the image's width × height */
    const gm_field_cache *cache; /* mesh distance fields */
    /* optional: the result of an earlier run, used when it was made on the same mesh (by
     * content) and image size, its stages kept when on the same image too (see above);
     * borrowed and only read, so one result may serve several runs at once */
    const gm_result *previous;
} gm_job;

/*
 * The memory a run needs, estimated before it starts from the sizes alone (W × H, V,
 * faces and triangles, k, the parameters and the solver), so that a caller can refuse or
 * queue a job that would not fit instead of finding out from the kernel's OOM killer.
 * Each figure is an upper bound calibrated against measured peaks (engine/pipeline/
 * estimate.c says how): `run` bounds the run's own engine allocations
 * (gm_result_info.memory_peak), `total` the peak resident size of a process that holds
 * the inputs and does the run.
 */
typedef struct gm_memory_estimate {
    int64_t total;                 /* inputs + run + process */
    int64_t inputs;                /* the parsed mesh and the decoded image */
    int64_t run;                   /* the engine's allocations at the run's peak, write included */
    int64_t process;               /* what a process holds besides: code, libraries, BLAS buffers */
    int64_t stage[GM_STAGE_COUNT]; /* the run's allocations at each stage's peak */
    gm_stage peak_stage;           /* the stage of the largest */
} gm_memory_estimate;

/* The estimate for `mesh` on a width × height image with k constraints. */
void gm_estimate_memory(const gm_mesh *mesh, int64_t width, int64_t height, size_t k,
                        const gm_params *params, gm_memory_estimate *out);

/* What a report needs (api/ renders it as report.json). Pointers stay valid while the
 * result lives. */
typedef struct gm_result_info {
    double seconds[GM_STAGE_COUNT]; /* per stage; write is filled by gm_pipeline_write */
    double total_seconds;
    int64_t width, height, pixels;
    int64_t vertices, faces, triangles;
    int point_cloud;    /* the mesh is a point cloud (faces 0, triangles its triangulation's;
                           textured.obj/.mtl and textured.glb are not written) */
    int64_t k;          /* constraints in use (given minus dropped outliers) */
    int64_t k_given;    /* constraints given */
    int64_t candidates; /* vertices to match (in a face, not a constraint) */
    int64_t matched, unmatched, filled, without_uv;
    int64_t folded;           /* matches removed as folds (counted in unmatched) */
    int64_t border_matches;   /* matches on the image's outer pixel ring, dropped (their argmin
                                 lies on the border because the true place is outside) */
    int64_t untextured_faces; /* faces written without texture (a corner without uv, or
                                 not seen by the camera) */
    double diag;              /* mesh bounding-box diagonal */
    double threshold_abs;     /* TH */
    gm_deform_stats deform_initial, deform_final;
    gm_grid_stats grid; /* analysis figures (0 when the grid was reused) */
    int grid_reused, mesh_surface_reused;
    double geodesics_mesh_prepare_seconds, geodesics_image_prepare_seconds;
    int64_t image_step; /* grid step the image geodesics were measured on */
    size_t cache_hits, cache_misses;
    size_t match_walk_exact; /* queries the greedy walk already answered */
    double match_build_seconds, match_query_seconds, match_subpixel_seconds;
    /* the model (SPEC section 2.7): which ran and the figures that chose it */
    gm_model model;
    gm_camera_fit camera_affine, camera_perspective; /* fits to the constraints in use */
    int camera_is_perspective;                       /* the camera that ran (model camera) */
    double camera_threshold;    /* leave-one-out rms (px) a camera must stay within */
    gm_isometry_fit isometry;   /* on the constraints in use */
    double isometry_threshold;  /* spread an isometry must stay within */
    double model_seconds;       /* fits and tests, counted in geodesics_image */
    int64_t visible;            /* model camera: vertices the camera sees */
    size_t n_hidden;            /* user constraints hidden from the fitted camera */
    const size_t *hidden;       /* their indices in the user's list */
    gm_uv_solve_stats uv_solve; /* the robust uv solve (iterations 0 when it did not run) */
    gm_uv_solve_mode uv_energy; /* the energy that ran (arap, asap), or none: the uv are the
                                   matches (uv_solve none, or the camera model) */
    double uv_shift_median, uv_shift_p95, uv_shift_max; /* px: final uv against the matches */
    size_t n_outliers;
    const gm_outlier *outliers;
    size_t n_pairs;
    const uint32_t *pairs;      /* 2 × n_pairs flagged pairs (indices among those in use) */
    const double *ratio;        /* k × k r_ab */
    gm_metrics metrics;         /* SPEC section 3 over every triangle written with uv */
    gm_metrics metrics_matched; /* the same over the matched region (corners with data) */
    size_t n_warnings;
    const char *const *warnings;
    /* Memory (bytes): the estimate made before the run, and the peak of the run's engine
     * allocations as measured (the inputs passed in are not counted; 0 when accounting is
     * off, i.e. under custom allocator hooks), overall and per stage. */
    gm_memory_estimate memory_estimate;
    int64_t memory_peak;
    int64_t memory_stage_peak[GM_STAGE_COUNT];
    int64_t welded; /* params.weld: vertices merged (counts above are the welded mesh's) */
    /* kept state (gm_job.previous): whether a previous result was used, and the stages
     * whose results were taken from it or not needed, a mask of 1 << gm_stage (their
     * seconds are 0); stages_unneeded, a subset of it: those skipped because nothing asked
     * for their result (deform_initial with the camera model when initial.ply is not among
     * the outputs: the camera gives the matches, and gm_result_initial is NULL) */
    int previous_used;
    unsigned stages_skipped;
    unsigned stages_unneeded;
    /* relief.ply / relief.glb (filled by gm_pipeline_write; 0 when not written) */
    int64_t relief_vertices, relief_triangles;
    int relief_subdivide; /* levels applied (0 for a point cloud, never subdivided) */
    double relief_mean_edge, relief_max_displacement, relief_seconds;
} gm_result_info;

/*
 * Run the method. On GM_OK *out holds the result (free with gm_result_free). Errors:
 * GM_E_INVALID_ARG (constraints or parameters; element names the constraint), GM_E_LIMIT,
 * GM_E_SOLVER, GM_E_CANCELED (everything freed), GM_E_NOMEM.
 */
gm_status gm_pipeline_run(const gm_job *job, const gm_progress *progress, gm_result **out,
                          gm_error *err);
void gm_result_free(gm_result *r);
/* Memory the result holds (a cache of kept results budgets by it). */
size_t gm_result_bytes(const gm_result *r);

const gm_result_info *gm_result_info_get(const gm_result *r);
/* Final / initial surface: 3 doubles per node j·W + i (final is NULL with initial_only). */
const double *gm_result_surface(const gm_result *r);
const double *gm_result_initial(const gm_result *r);
/* Per vertex: matched pixel (2 doubles, NaN when none; constraints carry their pixel; with
 * the camera model the projection of a visible vertex), uv (2 doubles: the final texture
 * coordinates, after the robust uv solve), uv state (0 none, 1 matched or constraint,
 * 2 filled). */
const double *gm_result_pixels(const gm_result *r);
const double *gm_result_uv(const gm_result *r);
const uint8_t *gm_result_uv_state(const gm_result *r);
/* Per polygon face: 1 when it is written with the texture (every corner has uv and, with
 * the camera model, the camera sees it), 0 when written untextured. */
const uint8_t *gm_result_face_textured(const gm_result *r);

/* Where gm_pipeline_write puts the files: one sink per artifact name. */
typedef struct gm_artifact_writer {
    void *user;
    /* Open `name` ("surface.ply", "textured.obj", "textured.mtl", "texture.png", ...). */
    gm_status (*open)(void *user, const char *name, gm_sink *sink, gm_error *err);
    /* Finish `name`; ok = 0 when writing failed (the writer should discard the file). */
    gm_status (*close)(void *user, const char *name, int ok, gm_error *err);
    /* Nonzero: the writer keeps several artifacts open at once and their sinks may be
     * written at the same time from two threads (each sink from one thread). Then
     * gm_pipeline_write opens every artifact first, writes them on two threads, and closes
     * them, all opens and closes on the calling thread in the same order as without. 0:
     * one artifact at a time (open, write, close) on the calling thread. */
    int concurrent;
} gm_artifact_writer;

/* Write the artifacts selected by job->params.outputs (except report.json) and record the
 * write stage's seconds in the result. Reports progress on GM_STAGE_WRITE. */
gm_status gm_pipeline_write(gm_result *r, const gm_job *job, const gm_artifact_writer *w,
                            const gm_progress *progress, gm_error *err);

#ifdef __cplusplus
}
#endif

#endif
