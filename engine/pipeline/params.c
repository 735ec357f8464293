/* The job's parameters (SPEC section 1) and the artifact names (SPEC section 4). */
#include <string.h>

#include <geomask/pipeline.h>
#include <geomask/relief.h>

#include "core/internal.h"

void gm_params_init(gm_params *p)
{
    memset(p, 0, sizeof *p);
    p->smoothness = GM_SMOOTHNESS_THIN_PLATE;
    p->solver = GM_SOLVER_AUTO;
    p->omega = 1.0;
    p->sigma = 1.0;
    p->threshold = 0.01;
    p->mismatch_ratio[0] = 0.8;
    p->mismatch_ratio[1] = 1.25;
    p->geodesics.method = GM_GEODESICS_FMM; /* beyond the SPEC's "heat": see geodesics.h */
    p->subpixel = 1;
    p->uv_fill = GM_UV_FILL_HARMONIC;
    p->outputs = GM_OUTPUT_ALL;
    p->image_step = 0;
    p->grid_step = 0;
    p->model = GM_MODEL_AUTO;
    p->uv_solve = GM_UV_SOLVE_AUTO;
    p->relief_amplitude = 0;
    p->relief_scale = 8;
    p->relief_subdivide = 0;
}

gm_status gm_params_check(const gm_params *p, gm_error *err)
{
    if (p->smoothness != GM_SMOOTHNESS_THIN_PLATE && p->smoothness != GM_SMOOTHNESS_PAPER)
        return gmi_error(err, GM_E_INVALID_ARG, "smoothness: unknown operator");
    if ((unsigned)p->solver > GM_SOLVER_MULTIGRID)
        return gmi_error(err, GM_E_INVALID_ARG, "solver: unknown solver");
    if (!(p->omega > 0 && p->omega <= GM_PARAM_WEIGHT_MAX))
        return gmi_error(err, GM_E_INVALID_ARG, "omega must be a number in (0, %g], got %g",
                         GM_PARAM_WEIGHT_MAX, p->omega);
    if (!(p->sigma >= 0 && p->sigma <= GM_PARAM_WEIGHT_MAX))
        return gmi_error(err, GM_E_INVALID_ARG, "sigma must be a number in [0, %g], got %g",
                         GM_PARAM_WEIGHT_MAX, p->sigma);
    if (!(p->threshold > 0 && p->threshold <= GM_PARAM_THRESHOLD_MAX))
        return gmi_error(err, GM_E_INVALID_ARG, "threshold must be a number in (0, %g], got %g",
                         GM_PARAM_THRESHOLD_MAX, p->threshold);
    if (!(p->mismatch_ratio[0] >= 1.0 / GM_PARAM_RATIO_MAX) ||
        !(p->mismatch_ratio[0] <= p->mismatch_ratio[1]) ||
        !(p->mismatch_ratio[1] <= GM_PARAM_RATIO_MAX))
        return gmi_error(err, GM_E_INVALID_ARG,
                         "mismatch_ratio must be [lo, hi] with %g <= lo <= hi <= %g, got [%g, %g]",
                         1.0 / GM_PARAM_RATIO_MAX, GM_PARAM_RATIO_MAX, p->mismatch_ratio[0],
                         p->mismatch_ratio[1]);
    if (p->geodesics.method != GM_GEODESICS_HEAT && p->geodesics.method != GM_GEODESICS_FMM)
        return gmi_error(err, GM_E_INVALID_ARG, "geodesics: unknown method");
    if (!(p->geodesics.heat_time >= 0 && p->geodesics.heat_time <= GM_PARAM_HEAT_TIME_MAX))
        return gmi_error(err, GM_E_INVALID_ARG, "heat_time must be a number in [0, %g], got %g",
                         GM_PARAM_HEAT_TIME_MAX, p->geodesics.heat_time);
    if (p->uv_fill != GM_UV_FILL_HARMONIC && p->uv_fill != GM_UV_FILL_NONE)
        return gmi_error(err, GM_E_INVALID_ARG, "uv_fill: unknown mode");
    if (p->outputs & ~(unsigned)GM_OUTPUT_ALL)
        return gmi_error(err, GM_E_INVALID_ARG, "outputs: unknown artifact");
    if (p->image_step < 0 || p->image_step > 16)
        return gmi_error(err, GM_E_INVALID_ARG, "image_step must be 0 (automatic) .. 16, got %d",
                         p->image_step);
    if (p->grid_step < 0 || p->grid_step > GM_GRID_STEP_MAX)
        return gmi_error(err, GM_E_INVALID_ARG, "grid_step must be 0 (automatic) .. %d, got %d",
                         GM_GRID_STEP_MAX, p->grid_step);
    if (p->threads < 0 || p->threads > 256)
        return gmi_error(err, GM_E_INVALID_ARG, "threads must be 0..256");
    if (p->model != GM_MODEL_AUTO && p->model != GM_MODEL_GEODESIC &&
        p->model != GM_MODEL_ISOMETRIC && p->model != GM_MODEL_CAMERA)
        return gmi_error(err, GM_E_INVALID_ARG, "model: unknown model");
    if (p->uv_solve != GM_UV_SOLVE_ARAP && p->uv_solve != GM_UV_SOLVE_NONE &&
        p->uv_solve != GM_UV_SOLVE_ASAP && p->uv_solve != GM_UV_SOLVE_AUTO)
        return gmi_error(err, GM_E_INVALID_ARG, "uv_solve: unknown mode");
    if (p->weld != 0 && p->weld != 1)
        return gmi_error(err, GM_E_INVALID_ARG, "weld must be 0 or 1");
    if (!(fabs(p->relief_amplitude) <= GM_RELIEF_MAX_AMPLITUDE))
        return gmi_error(err, GM_E_INVALID_ARG,
                         "relief_amplitude must be a number in [-%g, %g], got %g",
                         GM_RELIEF_MAX_AMPLITUDE, GM_RELIEF_MAX_AMPLITUDE, p->relief_amplitude);
    if (!(p->relief_scale > 0 && p->relief_scale <= GM_RELIEF_MAX_SCALE))
        return gmi_error(err, GM_E_INVALID_ARG, "relief_scale must be a number in (0, %g], got %g",
                         GM_RELIEF_MAX_SCALE, p->relief_scale);
    if (p->relief_subdivide < 0 || p->relief_subdivide > GM_RELIEF_MAX_SUBDIVIDE)
        return gmi_error(err, GM_E_INVALID_ARG, "relief_subdivide must be 0..%d, got %d",
                         GM_RELIEF_MAX_SUBDIVIDE, p->relief_subdivide);
    return GM_OK;
}

static const char *const output_names[] = {"surface.ply",  "initial.ply", "textured.obj",
                                           "textured.ply", "report.json", "textured.glb",
                                           "relief.ply",   "relief.glb"};

const char *gm_output_name(unsigned bit)
{
    for (unsigned i = 0; i < sizeof output_names / sizeof output_names[0]; i++)
        if (bit == 1u << i)
            return output_names[i];
    return NULL;
}

int gm_output_parse(const char *name, unsigned *bit)
{
    for (unsigned i = 0; i < sizeof output_names / sizeof output_names[0]; i++)
        if (!strcmp(name, output_names[i])) {
            *bit = 1u << i;
            return 0;
        }
    if (!strcmp(name, "textured.mtl") || !strcmp(name, "texture.png")) {
        *bit = GM_OUTPUT_TEXTURED_OBJ;
        return 0;
    }
    return -1;
}
