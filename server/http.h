/*
 * The HTTP front end on libmicrohttpd (the only module that includes <microhttpd.h>):
 * internal polling thread pool with poll(), suspend/resume, connection / per-IP / memory /
 * timeout limits. It turns requests into api_request, runs api_prepare on the headers
 * (early 401/404/413 before any body byte), accumulates bodies within their limits, and
 * dispatches:
 *   - inline on the polling thread for cheap routes (store reads/writes),
 *   - on the srv_exec pool for API_ROUTE_OFFLOAD routes (engine parsing), with the
 *     connection suspended meanwhile,
 *   - deferred long-polls: the connection is suspended and a hub waiter resumes it when
 *     the job changes or the deadline passes, then the request is run again,
 *   - SSE streams: a callback response pulling api_stream_read, suspending the
 *     connection whenever the stream has nothing to say.
 * Engine work never runs on the polling threads.
 */
#ifndef GM_SRV_HTTP_H
#define GM_SRV_HTTP_H

#include <stdatomic.h>

#include "api_routes.h"
#include "config.h"
#include "hub.h"
#include "metrics.h"
#include "srv.h"

typedef struct srv_http srv_http;

typedef struct srv_http_env {
    const srv_config *cfg;
    const api_service *api;
    srv_hub *hub;
    srv_metrics *m;
    atomic_llong *inflight; /* request body bytes held, against max_upload_inflight */
} srv_http_env;

srv_status srv_http_start(const srv_http_env *env, srv_http **out, srv_error *err);
/* The bound port (useful with port 0). */
int srv_http_port(const srv_http *h);
/* Stop accepting connections; open ones are served on. */
void srv_http_quiesce(srv_http *h);
/* End streams and long-polls, finish offloaded requests, resume every suspended
 * connection, then stop the daemon (libmicrohttpd forbids stopping with suspended
 * connections) and free. */
void srv_http_stop(srv_http *h);

#endif
