/*
 * A small pool of threads for request handlers that must not run on the HTTP polling
 * threads (uploads and job submission parse with the engine: seconds for a large mesh).
 * FIFO; srv_exec_destroy runs what is queued, then joins.
 */
#ifndef GM_SRV_EXEC_H
#define GM_SRV_EXEC_H

#include "srv.h"

typedef struct srv_exec srv_exec;
typedef void srv_task_fn(void *arg);

srv_status srv_exec_create(int threads, srv_exec **out, srv_error *err);
/* 0, or -1 when shutting down or out of memory (the task is not run). */
int srv_exec_submit(srv_exec *x, srv_task_fn *fn, void *arg);
/* Tasks queued or running. */
int srv_exec_busy(srv_exec *x);
void srv_exec_destroy(srv_exec *x);

#endif
