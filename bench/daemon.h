/*
 * The moved-pin job through a real geomaskd (issue 9's daemon row): start the daemon of this
 * build on a free loopback port with a temporary data directory, upload a case's mesh and
 * image, run the first job (cold), then the same job with one constraint moved, each timed
 * from just before its POST until a long-poll (GET /v1/jobs/{id}?wait=30, what a client that
 * cannot hold an event stream uses) reads it succeeded. The daemon's kept state (the last
 * result per mesh and image, the mesh's fields and surface, the grid) is warm for the moved
 * job, as for a person dragging a pin on the web page. Prints nothing; the daemon is stopped
 * and its directory removed before it returns.
 */
#ifndef GM_BENCH_DAEMON_H
#define GM_BENCH_DAEMON_H

#include <stddef.h>

#include <geomask/constraints.h>
#include <geomask/image.h>
#include <geomask/pipeline.h>
#include <geomask/progress.h>

typedef struct bench_daemon_case {
    const char *mesh_path;      /* the mesh file, uploaded as it is */
    const char *image_path;     /* the image file, uploaded as it is (when resampled is NULL) */
    const gm_image *resampled;  /* non-NULL: upload this (as PNG) instead of the file */
    const gm_constraint *first; /* the first job's constraints */
    const gm_constraint *moved; /* the moved-pin jobs': 1 + repeats sets of k, a walk */
    size_t k;
    const gm_params *params;       /* sent as the web page sends them: the members not at default */
    const gm_params *moved_params; /* the moved-pin jobs' (the page's re-run on an edit) */
    int engine_threads;            /* the daemon's engine_threads (the in-process rows' threads) */
    int repeats; /* moved-pin jobs after the first one (the pin moved on each time) */
} bench_daemon_case;

/* One job, timed by the client and by the daemon's own record. */
typedef struct bench_daemon_job {
    int ok;
    double wall;      /* POST sent -> the job read succeeded (client, monotonic) */
    double post;      /* POST sent -> 202 received */
    double queued;    /* created_at -> started_at (the job's record, 1 ms resolution) */
    double run;       /* started_at -> finished_at: the worker's whole run, recording included */
    double job_total; /* timings.total: load .. write, as the engine measured them */
    double write;     /* timings.write: the artifacts */
    double load;      /* timings.load: inputs from the caches and blobs */
    double seen;      /* finished_at -> the client read succeeded */
    double seconds[GM_STAGE_COUNT]; /* timings per stage */
    int previous_used;
    unsigned skipped; /* report.json stages_skipped, bit per gm_stage */
} bench_daemon_job;

typedef struct bench_daemon_figures {
    bench_daemon_job cold, moved;
    double moved_median, moved_min; /* over the first moved job and the repeats */
    int n_moved;
    double fetch;        /* after the moved job: report.json + textured.glb, as the page reads */
    int default_outputs; /* the jobs named no outputs (the web page's request) */
    char outputs[200];   /* the artifacts the first job wrote */
    char moved_outputs[200]; /* the artifacts the moved-pin jobs wrote */
    char error[200];         /* "" when all ran */
} bench_daemon_figures;

/* 0 when every job succeeded; otherwise nonzero with out->error saying what failed. */
int bench_daemon_moved_pin(const bench_daemon_case *c, bench_daemon_figures *out);

#endif
