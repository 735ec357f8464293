/*
 * A job's artifacts as blobs: the gm_artifact_writer geomaskd's workers hand to
 * gm_pipeline_write. It is a concurrent writer (gm_pipeline_write keeps several artifacts
 * open at once and writes their sinks from two threads, each blob writer from one), so
 * each open artifact has its slot, found again by name at its close; the closed ones are
 * listed in arts[], in the order they were closed.
 */
#ifndef GM_SRV_ARTIFACTS_H
#define GM_SRV_ARTIFACTS_H

#include <stddef.h>

#include <geomask/pipeline.h>

#include "api_backend.h"
#include "blobs.h"

typedef struct srv_artifacts {
    blobs *b; /* set by the caller; the rest zero to start */
    blobs_writer *open[API_MAX_ARTIFACTS];
    char open_name[API_MAX_ARTIFACTS][sizeof(((api_artifact *)0)->name)];
    api_artifact arts[API_MAX_ARTIFACTS];
    size_t n;
} srv_artifacts;

/* The writer over a (which must outlive its use). */
gm_artifact_writer srv_artifacts_writer(srv_artifacts *a);

#endif
