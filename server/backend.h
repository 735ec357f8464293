/*
 * The api_backend (api/api_backend.h) over the daemon's store, blobs, caches and workers:
 * what the route handlers reach storage and queues through.
 */
#ifndef GM_SRV_BACKEND_H
#define GM_SRV_BACKEND_H

#include <stdatomic.h>

#include "api_backend.h"
#include "blobs.h"
#include "cache.h"
#include "config.h"
#include "hub.h"
#include "metrics.h"
#include "store.h"
#include "workers.h"

typedef struct srv_backend {
    const srv_config *cfg;
    store *st;
    blobs *b;
    srv_cache *cache;
    srv_workers *workers;
    srv_hub *hub;
    srv_metrics *m;
    atomic_int shutting_down; /* readyz fails, new jobs get 503 */
    atomic_llong inflight;    /* request body bytes held (server/http.c) */
} srv_backend;

/* The function table over `b` (b must outlive its use). */
api_backend srv_backend_api(srv_backend *b);

#endif
