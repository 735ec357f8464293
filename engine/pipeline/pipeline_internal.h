/* Pipeline internals shared by its files (engine/pipeline/). */
#ifndef GM_PIPELINE_INTERNAL_H
#define GM_PIPELINE_INTERNAL_H

#include <geomask/geodesics.h>
#include <geomask/mesh.h>
#include <geomask/metrics.h>
#include <geomask/pipeline.h>
#include <geomask/progress.h>
#include <geomask/sink.h>

#include "core/internal.h"

/*
 * Distances from k pixel sources over the w × h grid surface xyz, measured on every
 * `step`-th node (1 = all) and interpolated (see pipeline_grid_geodesics.c). out holds
 * k × w·h floats, source-major. Progress on GM_STAGE_GEODESICS_IMAGE.
 */
gm_status gmi_grid_geodesics(int64_t w, int64_t h, const double *xyz, const gm_geodesic_params *gp,
                             int64_t step, const gm_geosource *src, size_t k, float *out,
                             double *prepare_seconds, const gm_progress *progress, gm_error *err);

/*
 * Unmatch (NaN) the matched vertices lying in more uv-flipped than well-oriented matched
 * triangles, repeatedly (match_folds.c). pixel: 2 per vertex, constraints already set;
 * is_constraint: never unmatched. *dropped receives the count.
 */
gm_status gmi_drop_folds(const gm_mesh *mesh, double *pixel, const uint8_t *is_constraint,
                         size_t *dropped, gm_error *err);

/* What a result keeps for a later run (kept.c): the job that made it and the state its
 * stages before the final deformation left, beyond what the result shows anyway. */
typedef struct gmi_kept {
    int complete; /* every stage ran (not initial_only) */
    uint8_t mesh_digest[32], image_digest[32];
    gm_params params;
    gm_constraint *user; /* the job's constraints */
    size_t user_k;
    gm_constraint *cons; /* the constraints in use, their index in the user's list */
    size_t *origin;
    size_t k;
    gm_camera camera;             /* model camera */
    uint8_t *tri_visible;         /* model camera: per internal triangle */
    double *uvpx;                 /* 2 per vertex: the positions the matching stage left */
    gm_mesh_summary mesh_summary; /* of the mesh with mesh_digest (a function of it alone) */
} gmi_kept;

struct gm_result {
    gm_result_info info;
    double *initial, *surface; /* 3 per node */
    double *pixels;            /* 2 per vertex: the match (the data the uv follow) */
    double *uvpx;              /* 2 per vertex: the final texture position in pixels */
    double *uv;                /* 2 per vertex */
    uint8_t *uv_state;
    uint8_t *face_textured; /* per polygon face */
    uint32_t *pairs;
    double *ratio;
    gm_outlier *outliers;
    size_t *hidden;
    char **warnings;
    size_t cap_warnings;
    gmi_account account; /* the run's allocations, write included (core/internal.h) */
    gmi_kept kept;
    /* texture.png as written (write.c): the glb embeds the same bytes, and a later job on
     * the same image (texture_digest) takes them from its kept result */
    gm_membuf texture_png;
    uint8_t texture_digest[32];
};

/* One run of gm_pipeline_run: the job, what the stages made so far. */
/* Coarse lattices a run keeps (the initial and final deformations may differ in step). */
#define GMI_STEP_GRIDS 4

typedef struct gmi_run {
    const gm_job *job;
    const gm_progress *progress;
    gm_result *r;
    const gm_grid *grid;
    gm_grid *own_grid;
    gm_grid *step_grid[GMI_STEP_GRIDS]; /* coarse lattices made for stepped deformations */
    int step_of[GMI_STEP_GRIDS];
    gm_geosurface *mesh_surface, *own_mesh_surface;
    float *fm, *fs;
    size_t nv;
    int64_t w, h;
    gm_constraint *cons; /* the constraints in use: the user's minus dropped outliers */
    size_t k;
    size_t *origin; /* index in the user's list of each constraint in use */
    gm_mesh_summary mesh_summary;
    gm_model model;             /* the model that runs */
    gm_camera camera;           /* the fitted camera when model is camera */
    uint8_t *tri_visible;       /* camera: per internal triangle */
    uint8_t *has_data;          /* per vertex: a match or a constraint */
    int initial_deferred;       /* the initial surface waits for the model choice (pipeline.c) */
    double iso_scale;           /* mesh units per pixel of the isometric fit */
    uint8_t *fm_known;          /* per constraint: its mesh distance field is in fm */
    uint8_t *fm_probed;         /* per constraint: the cache was asked for it and had none */
    double camera_first_margin; /* the camera first (model_choice.c): the camera that passed
                                   on all the user's constraints and sees them all */
} gmi_run;

/*
 * Kept state (kept.c). gmi_kept_warm: the previous result's surfaces may start this run's
 * deformations (same mesh and image size). gmi_kept_restore: when only ω, σ, outputs or
 * threads changed, take the results of every stage before the final deformation from it
 * (returns GM_OK with *restored = 0 when it cannot). gmi_kept_matched: what the matching
 * left, kept at its end; gmi_kept_record: the job, kept at the end of a complete run.
 * gmi_kept_mesh_summary: the previous result's mesh summary when it is of this job's mesh
 * (by content), else NULL.
 */
const gm_result *gmi_kept_warm(const gmi_run *x);
const gm_mesh_summary *gmi_kept_mesh_summary(const gm_job *job);
gm_status gmi_kept_restore(gmi_run *x, int *restored, gm_error *err);
gm_status gmi_kept_matched(gmi_run *x, gm_error *err);
gm_status gmi_kept_record(gmi_run *x, gm_error *err);
void gmi_kept_free(gmi_kept *k);

/* Warnings are best effort: one that cannot be stored for lack of memory is dropped. */
void gmi_warn(gm_result *r, const char *fmt, ...) GMI_PRINTF(2, 3);

gm_status gmi_stage_begin(gmi_run *x, gm_stage s, gmi_ticker *tk, double *t0);
gm_status gmi_stage_end(gmi_run *x, gm_stage s, gmi_ticker *tk, double t0);

/* The initial surface on the constraints in use; `stage` carries its progress; `start`
 * (NULL: none) a surface to start from. */
gm_status gmi_solve_initial(gmi_run *x, gm_stage stage, const double *start, gm_error *err);

/* The initial surface when its solve waited for the model choice: solved now unless the
 * model is the camera (pipeline.c). */
gm_status gmi_initial_when_needed(gmi_run *x, gm_error *err);

/* Drop outlier constraints (outliers.c); re-solves the initial surface when any was. */
gm_status gmi_run_outliers(gmi_run *x, gm_error *err);

/* Choose the model (model_choice.c): fits, tests, warnings about hidden constraints. */
gm_status gmi_run_model_choice(gmi_run *x, gm_error *err);
/* Before the mesh fields: *need < 0 when the full path runs (no camera passes on all the
 * user's constraints and sees them all, or the model is neither auto nor camera), else the
 * isometry spread a
 * bound must reach for the camera to win (0: forced camera). gmi_camera_settle, with the
 * fields x->fm_known marks: *decided = 1 when the camera runs (the model is chosen, the
 * outlier check and gmi_run_model_choice are not run). */
gm_status gmi_camera_first(gmi_run *x, double *need, gm_error *err);
gm_status gmi_camera_settle(gmi_run *x, double need, int *decided, gm_error *err);

/* Stages geodesics_image and matching, per model (matching.c). */
gm_status gmi_run_geodesics_image(gmi_run *x, gm_error *err);
gm_status gmi_run_matching(gmi_run *x, gm_error *err);

/* Stage uv: texture coordinates, textured faces, metrics (texture.c); and the report's
 * warnings (advise.c). */
gm_status gmi_run_texture(gmi_run *x, gm_error *err);
void gmi_advise(gmi_run *x);

/* params.weld (pipeline_weld.c): the job on the welded mesh, and its per-vertex results
 * spread back onto the vertices as given. */
typedef struct gmi_welded {
    gm_job job; /* the caller's job on the welded mesh and remapped constraints */
    gm_mesh *mesh;
    gm_constraint *constraints;
    uint32_t *map; /* given vertex -> welded vertex */
    size_t merged;
} gmi_welded;

gm_status gmi_weld_job(const gm_job *job, gmi_welded *w, gm_error *err);
/* Carry r's per-vertex arrays (pixels, uvpx, uv, uv_state) and per-face flags
 * (face_textured) from the welded mesh over to `given`, and the outliers' vertices back to
 * the given constraints' (welding drops faces left with fewer than 3 distinct corners). */
gm_status gmi_unweld(const gmi_welded *w, const gm_job *given, gm_result *r, gm_error *err);
void gmi_weld_free(gmi_welded *w);

#endif
