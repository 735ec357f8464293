/* report.json from a gm_result (SPEC sections 3 and 4). */
#include <math.h>

#include <geomask/hash.h>
#include <geomask/system.h>

#include "api_json.h"
#include "api_params.h"
#include "api_report.h"

json_t *api_json_number(double v)
{
    return isfinite(v) ? json_real(v) : json_null();
}

json_t *api_memory_json(const gm_result_info *in)
{
    const gm_memory_estimate *e = &in->memory_estimate;
    json_t *stages = json_object();
    for (int s = 0; s < GM_STAGE_COUNT; s++)
        if (e->stage[s] || in->memory_stage_peak[s])
            json_object_set_new(stages, gm_stage_name((gm_stage)s),
                                json_pack("{s:I, s:I}", "estimate_bytes", (json_int_t)e->stage[s],
                                          "peak_bytes", (json_int_t)in->memory_stage_peak[s]));
    return json_pack("{s:I, s:I, s:I, s:I, s:s, s:I, s:o}", "estimate_bytes", (json_int_t)e->total,
                     "estimate_inputs_bytes", (json_int_t)e->inputs, "estimate_process_bytes",
                     (json_int_t)e->process, "estimate_run_bytes", (json_int_t)e->run,
                     "estimate_peak_stage", gm_stage_name(e->peak_stage), "peak_run_bytes",
                     (json_int_t)in->memory_peak, "stages", stages);
}

static json_t *deform_json(const gm_deform_stats *d)
{
    return json_pack("{s:s, s:o, s:o, s:o, s:o, s:i, s:i, s:b, s:o, s:o, s:i, s:o}", "solver",
                     gm_solver_name(d->solver), "setup_seconds", api_json_seconds(d->setup_seconds),
                     "assemble_seconds", api_json_seconds(d->assemble_seconds), "factor_seconds",
                     api_json_seconds(d->factor_seconds), "solve_seconds",
                     api_json_seconds(d->solve_seconds), "refinement_steps", d->refinement_steps,
                     "iterations", d->iterations, "warm_start", d->warm_start, "residual",
                     api_json_number(d->residual), "anchor_rms", api_json_number(d->anchor_rms),
                     "grid_step", d->grid_step, "upsample_seconds",
                     api_json_seconds(d->upsample_seconds));
}

/* SPEC section 3 over one set of triangles (every textured one, or the matched region). */
static json_t *metrics_json(const gm_result_info *in, const gm_metrics *m, int pairs_too)
{
    json_t *o = json_pack(
        "{s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:o, s:I, s:I, s:I}",
        "constraint_residual", api_json_number(m->constraint_residual), "fit_mean",
        api_json_number(m->fit_mean), "fit_p95", api_json_number(m->fit_p95), "coverage",
        api_json_number(m->coverage), "uv_flipped", api_json_number(m->uv_flipped), "uv_degenerate",
        api_json_number(m->uv_degenerate), "conformal_mean", api_json_number(m->conformal_mean),
        "conformal_p95", api_json_number(m->conformal_p95), "area_p5", api_json_number(m->area_p5),
        "area_p95", api_json_number(m->area_p95), "cracks", api_json_number(m->cracks),
        "shared_pixels", (json_int_t)m->shared_pixels, "triangles",
        (json_int_t)m->triangles_measured, "edges", (json_int_t)m->edges_measured);
    if (!o || !pairs_too)
        return o;
    json_t *pairs = json_array(), *ratios = json_array();
    for (size_t i = 0; i < in->n_pairs; i++) {
        uint32_t a = in->pairs[2 * i], b = in->pairs[2 * i + 1];
        json_array_append_new(pairs, json_pack("[i,i]", (int)a, (int)b));
        json_array_append_new(ratios, api_json_number(in->ratio[a * (size_t)in->k + b]));
    }
    json_object_set_new(o, "mismatch_pairs", pairs);
    json_object_set_new(o, "mismatch_ratios", ratios);
    return o;
}

static json_t *camera_fit_json(const gm_camera_fit *f)
{
    if (!f->ok)
        return json_null();
    return json_pack("{s:o, s:o, s:o}", "rms_px", api_json_number(f->rms), "loo_rms_px",
                     api_json_number(f->loo_rms), "max_px", api_json_number(f->max));
}

/* Which model ran (SPEC section 2.7) and the figures that chose it. */
static json_t *model_json(const gm_job *job, const gm_result_info *in)
{
    json_t *hidden = json_array();
    for (size_t i = 0; i < in->n_hidden; i++)
        json_array_append_new(hidden, json_integer((json_int_t)in->hidden[i]));
    json_t *o = json_pack("{s:s, s:s, s:{s:o, s:o, s:o, s:o}, s:{s:o, s:o, s:o}, s:o}", "used",
                          gm_model_name(in->model), "requested", gm_model_name(job->params.model),
                          "camera", "affine", camera_fit_json(&in->camera_affine), "perspective",
                          camera_fit_json(&in->camera_perspective), "threshold_loo_rms_px",
                          api_json_number(in->camera_threshold), "hidden_constraints", hidden,
                          "isometry", "scale", api_json_number(in->isometry.scale), "spread",
                          api_json_number(in->isometry.spread), "threshold_spread",
                          api_json_number(in->isometry_threshold), "seconds",
                          api_json_number(in->model_seconds));
    if (o && in->model == GM_MODEL_CAMERA)
        json_object_set_new(json_object_get(o, "camera"), "used",
                            json_string(in->camera_is_perspective ? "perspective" : "affine"));
    if (o && in->model == GM_MODEL_CAMERA)
        json_object_set_new(o, "visible_vertices", json_integer((json_int_t)in->visible));
    json_t *iso = o ? json_object_get(o, "isometry") : NULL;
    if (iso) { /* a camera that passed first: the spread is a bound from the fields computed */
        json_object_set_new(iso, "spread_is_lower_bound",
                            json_boolean(in->isometry.spread_is_bound));
        json_object_set_new(iso, "fields", json_integer((json_int_t)in->isometry.fields));
    }
    return o;
}

static json_t *uv_solve_json(const gm_result_info *in)
{
    const gm_uv_solve_stats *u = &in->uv_solve;
    int ran = in->uv_energy != GM_UV_SOLVE_NONE; /* else the parameters are not the run's */
    return json_pack(
        "{s:s, s:o, s:o, s:b, s:i, s:o, s:o, s:b, s:I, s:o, s:o, s:o, s:o}", "used",
        gm_uv_solve_name(in->uv_energy), "data_weight", api_json_number(ran ? u->data_weight : NAN),
        "scale_range", api_json_number(ran ? u->scale_range : NAN), "converged", u->converged,
        "iterations", u->iterations, "last_move_px", api_json_number(u->last_move),
        "scale_px_per_unit", api_json_number(u->scale), "mirrored", u->mirrored, "vertices",
        (json_int_t)u->vertices, "seconds", api_json_number(u->seconds), "shift_median_px",
        api_json_number(in->uv_shift_median), "shift_p95_px", api_json_number(in->uv_shift_p95),
        "shift_max_px", api_json_number(in->uv_shift_max));
}

json_t *api_report_json(const gm_job *job, const gm_result *r)
{
    const gm_result_info *in = gm_result_info_get(r);
    json_t *timings = json_object();
    for (int s = 0; s < GM_STAGE_COUNT; s++)
        json_object_set_new(timings, gm_stage_name((gm_stage)s), api_json_seconds(in->seconds[s]));
    json_object_set_new(timings, "total", api_json_seconds(in->total_seconds));
    char mesh_hex[65], image_hex[65];
    gm_sha256_hex(gm_mesh_digest(job->mesh), mesh_hex);
    gm_sha256_hex(gm_image_digest(job->image), image_hex);
    json_t *warnings = json_array();
    for (size_t i = 0; i < in->n_warnings; i++)
        json_array_append_new(warnings, json_string(in->warnings[i]));
    gm_system_info si;
    gm_system_info_get(&si);
    json_t *rep = json_pack(
        "{s:s, s:o, s:{s:{s:s, s:I, s:I, s:I}, s:{s:s, s:I, s:I}, s:I}, s:o, s:{s:I, s:I, s:I, "
        "s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:I, s:I}, s:o, s:o}",
        "geomask", gm_version(), "params", api_params_to_json(&job->params), "inputs", "mesh",
        "sha256", mesh_hex, "vertices", (json_int_t)in->vertices, "faces", (json_int_t)in->faces,
        "triangles", (json_int_t)in->triangles, "image", "sha256", image_hex, "width",
        (json_int_t)in->width, "height", (json_int_t)in->height, "constraints", (json_int_t)in->k,
        "timings", timings, "counts", "vertices", (json_int_t)in->vertices, "faces",
        (json_int_t)in->faces, "triangles", (json_int_t)in->triangles, "pixels",
        (json_int_t)in->pixels, "constraints", (json_int_t)in->k, "candidates",
        (json_int_t)in->candidates, "matched", (json_int_t)in->matched, "unmatched",
        (json_int_t)in->unmatched, "folded", (json_int_t)in->folded, "filled",
        (json_int_t)in->filled, "without_uv", (json_int_t)in->without_uv, "border_matches",
        (json_int_t)in->border_matches, "untextured_faces", (json_int_t)in->untextured_faces,
        "threshold", api_json_number(in->threshold_abs), "diag", api_json_number(in->diag));
    if (!rep)
        return NULL;
    json_object_set_new(json_object_get(json_object_get(rep, "inputs"), "mesh"), "kind",
                        json_string(in->point_cloud ? "point_cloud" : "mesh"));
    if (in->relief_vertices)
        json_object_set_new(
            rep, "relief",
            json_pack("{s:I, s:I, s:i, s:o, s:o, s:o}", "vertices", (json_int_t)in->relief_vertices,
                      "triangles", (json_int_t)in->relief_triangles, "subdivide",
                      in->relief_subdivide, "mean_edge", api_json_number(in->relief_mean_edge),
                      "max_displacement", api_json_number(in->relief_max_displacement), "seconds",
                      api_json_number(in->relief_seconds)));
    if (!job->initial_only) {
        json_object_set_new(rep, "model", model_json(job, in));
        json_object_set_new(rep, "metrics", metrics_json(in, &in->metrics, 1));
        json_object_set_new(rep, "metrics_matched", metrics_json(in, &in->metrics_matched, 0));
        json_object_set_new(rep, "uv_solve", uv_solve_json(in));
    }
    json_t *solver = json_pack(
        "{s:s, s:o, s:{s:b, s:o, s:o, s:o, s:o}}", "requested", gm_solver_name(job->params.solver),
        "deform_initial", deform_json(&in->deform_initial), "grid", "reused", in->grid_reused,
        "analyse_seconds", api_json_seconds(in->grid.analyse_seconds), "nnz_l",
        api_json_number(in->grid.nnz_l), "flops", api_json_number(in->grid.flops),
        "multigrid_seconds", api_json_seconds(in->grid.multigrid_seconds));
    if (!job->initial_only)
        json_object_set_new(solver, "deform_final", deform_json(&in->deform_final));
    json_object_set_new(rep, "solver", solver);
    if (!job->initial_only) {
        json_object_set_new(
            rep, "geodesics",
            json_pack("{s:s, s:b, s:o, s:o, s:I}", "method",
                      gm_geodesic_method_name(job->params.geodesics.method), "mesh_state_reused",
                      in->mesh_surface_reused, "mesh_prepare_seconds",
                      api_json_seconds(in->geodesics_mesh_prepare_seconds), "image_prepare_seconds",
                      api_json_seconds(in->geodesics_image_prepare_seconds), "image_step",
                      (json_int_t)in->image_step));
        json_object_set_new(rep, "cache",
                            json_pack("{s:I, s:I}", "hits", (json_int_t)in->cache_hits, "misses",
                                      (json_int_t)in->cache_misses));
        json_object_set_new(rep, "matching",
                            json_pack("{s:o, s:o, s:o, s:I}", "build_seconds",
                                      api_json_seconds(in->match_build_seconds), "query_seconds",
                                      api_json_seconds(in->match_query_seconds), "subpixel_seconds",
                                      api_json_seconds(in->match_subpixel_seconds), "walk_exact",
                                      (json_int_t)in->match_walk_exact));
    }
    json_object_set_new(rep, "memory", api_memory_json(in));
    json_t *outl = json_array();
    for (size_t i = 0; i < in->n_outliers; i++) {
        const gm_outlier *o = &in->outliers[i];
        json_array_append_new(outl,
                              json_pack("{s:I, s:I, s:I, s:I, s:o, s:b}", "constraint",
                                        (json_int_t)o->index, "vertex", (json_int_t)o->vertex,
                                        "disagreeing", (json_int_t)o->disagreeing, "compared",
                                        (json_int_t)o->compared, "median_ratio",
                                        api_json_number(o->median_ratio), "dropped", o->dropped));
    }
    /* kept state (SPEC section 2): the stages whose results a previous run's were taken
     * for, in stage order, and whether a previous result was used at all (warm starts) */
    json_t *skipped = json_array(), *why = json_object();
    for (int s = 0; s < GM_STAGE_COUNT; s++) {
        if (!(in->stages_skipped & (1u << s)))
            continue;
        json_array_append_new(skipped, json_string(gm_stage_name((gm_stage)s)));
        json_object_set_new(why, gm_stage_name((gm_stage)s),
                            json_string(in->stages_unneeded & (1u << s) ? "not needed" : "kept"));
    }
    json_object_set_new(rep, "stages_skipped", skipped);
    json_object_set_new(rep, "stages_skipped_reasons", why);
    json_object_set_new(rep, "previous_used", json_boolean(in->previous_used));
    json_object_set_new(rep, "outlier_constraints", outl);
    json_object_set_new(rep, "warnings", warnings);
    json_object_set_new(rep, "system",
                        json_pack("{s:s, s:b, s:i, s:s}", "blas", si.blas, "blas_is_openblas",
                                  si.blas_is_openblas, "cpus", si.cpus, "cholmod", si.cholmod));
    return rep;
}
