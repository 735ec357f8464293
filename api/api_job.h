/*
 * Jobs as JSON: the job object clients see, job submissions (validated up front against
 * the stored mesh and image), and the texts the daemon's workers store (inputs, report,
 * metrics, errors). The server calls these instead of touching JSON itself.
 */
#ifndef GM_API_JOB_H
#define GM_API_JOB_H

#include <stddef.h>

#include <geomask/pipeline.h>

#include "api_backend.h"
#include "api_problem.h"

/* Stored inputs of a job back to engine values (worker side). Errors as
 * api_constraints_parse / api_params_from_json. `c` is malloc'd (free()). */
gm_status api_job_inputs(const char *constraints_json, const char *params_json, gm_constraint **c,
                         size_t *k, gm_params *p, gm_error *err);

/* What the daemon knows about a run beyond the engine's result: what it reused from its
 * caches (the engine sees every cached object as "reused", even on its first job). */
typedef struct api_run_facts {
    const char *job_id;
    int attempt;
    double queue_seconds;           /* created -> started */
    int grid_from_cache;            /* the gm_grid came from an earlier job */
    const gm_grid_stats *grid;      /* analysis made for this job (NULL when cached) */
    int surface_from_cache;         /* the prepared mesh surface came from an earlier job */
    double surface_prepare_seconds; /* spent preparing it in this job (inside geodesics_mesh) */
    int mesh_from_cache;            /* the parsed mesh came from memory */
} api_run_facts;

/* The texts a finished run leaves: report.json (SPEC section 4: the engine's report plus
 * a "service" member saying what came from the daemon's caches), and the job row's metrics
 * (SPEC section 3 metrics, cache hits/misses, counts) and timings (per-stage seconds), all
 * malloc'd. Returns 0, or -1 when out of memory (nothing allocated). */
int api_job_outputs(const gm_job *job, const gm_result *r, const api_run_facts *f, char **report,
                    char **metrics, char **timings);

/* Error object of a failed job: a problem document with the engine's status name, the
 * stage it failed in, and the element/line when the engine named one. malloc'd. */
char *api_job_error_text(api_ptype t, gm_status st, const gm_error *e, const char *stage);

#endif
