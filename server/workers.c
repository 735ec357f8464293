/*
 * The engine worker pool (workers.h). One job's life on a worker:
 *   claim (store, BEGIN IMMEDIATE) -> load inputs (mesh from the cache, image from its
 *   blob, constraints and parameters from the row) -> cached state (grid per size; the
 *   shared mesh surface unless every field is cached; the last result on the same mesh
 *   and image) -> gm_pipeline_run ->
 *   gm_pipeline_write into blobs + report.json -> one transaction recording artifacts
 *   and the final state. Cancellation (user, shutdown, timeout, lost lease) is the engine's
 *   cooperative flag; the reason decides the outcome.
 */
#include "workers.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <geomask/pipeline.h>

#include "api_job.h"
#include "artifacts.h"
#include "log.h"
#include "membudget.h"

#define REAP_EVERY_MS       30000
#define IDEMPOTENCY_KEEP_MS (24LL * 3600 * 1000)
/* Recording an outcome is retried (the store may be restarting, busy or full) for at
 * least this long, and then as long as the lease holds. */
#define RECORD_MIN_MS 2000

enum { WHY_NONE = 0, WHY_USER, WHY_SHUTDOWN, WHY_TIMEOUT, WHY_LOST, WHY_PREPARE };

typedef struct slot {
    struct srv_workers *w;
    pthread_t thread;
    pthread_mutex_t lock; /* the live fields */
    int64_t seq;          /* 0 when idle */
    uint64_t gen;         /* claims so far: a stale heartbeat answer never hits a new run */
    int index;
    char owner[160];     /* the claim token of the run: node/boot/slot.gen */
    int64_t lease_until; /* the lease as last renewed (ms): the run stops before it ends */
    char id[40];
    char stage[24];
    double progress;
    int64_t rev;
    int64_t started_ms;
    atomic_int cancel;
    atomic_int why;
} slot;

struct srv_workers {
    const srv_config *cfg;
    store *st;
    blobs *b;
    srv_cache *cache;
    srv_hub *hub;
    srv_metrics *m;
    char boot[40];
    int reap_every_ms;
    gm_mesh_limits mesh_limits;
    gm_image_limits image_limits;
    int n;
    slot *slots;
    pthread_mutex_t lock;
    pthread_cond_t wake; /* a job was queued / drain */
    int draining, stop_beat, pending;
    int joined; /* the worker threads have been joined (drain) */
    pthread_cond_t beat_wake;
    pthread_t beat;
    atomic_int running;
    srv_membudget *mem; /* max_job_memory: the running jobs' estimates together */
};

static int64_t new_rev(int64_t old)
{
    int64_t now = srv_now_us();
    return now > old ? now : old + 1;
}

static void raise_cancel(slot *s, int why)
{
    int none = WHY_NONE;
    atomic_compare_exchange_strong(&s->why, &none, why); /* the first reason wins */
    atomic_store(&s->cancel, 1);
}

/* ------------------------------------------------------------------ engine callbacks */

static void on_progress(void *user, gm_stage stage, double fraction)
{
    slot *s = user;
    pthread_mutex_lock(&s->lock);
    snprintf(s->stage, sizeof s->stage, "%s", gm_stage_name(stage));
    s->progress = fraction;
    s->rev = new_rev(s->rev);
    int64_t rev = s->rev;
    char id[40];
    memcpy(id, s->id, sizeof id);
    pthread_mutex_unlock(&s->lock);
    srv_hub_publish(s->w->hub, id, rev);
}

typedef struct job_cache {
    srv_cache *c;
    srv_lru_entry *surface; /* shared surface (NULL: every field was cached) */
    const gm_progress *pr;
    slot *s;
    int tried;
    double prepare_seconds;
    gm_status prepare_status;
    gm_error prepare_err;
} job_cache;

static int jc_load(void *user, const gm_geofield_header *key, float *field)
{
    job_cache *j = user;
    if (srv_cache_field_load(j->c, key, field))
        return 1;
    /* the pipeline prepares the surface next: do it here, under the entry's lock, so two
     * jobs never prepare one shared surface at once (cache.h) */
    if (j->surface && !j->tried) {
        j->tried = 1;
        double sec = 0;
        j->prepare_status =
            srv_cache_surface_prepare(j->c, j->surface, j->pr, &sec, &j->prepare_err);
        j->prepare_seconds = sec;
        if (j->prepare_status != GM_OK)
            raise_cancel(j->s, WHY_PREPARE); /* keep the pipeline off the shared surface */
    }
    return 0;
}

static void jc_store(void *user, const gm_geofield_header *key, const float *field)
{
    job_cache *j = user;
    srv_cache_field_store(j->c, key, field);
}

/* ------------------------------------------------------------------ one job */

typedef struct run {
    slot *s;
    store_claim *cl;
    const gm_mesh *mesh;
    gm_image *image;
    gm_constraint *c;
    size_t k;
    gm_params params;
    srv_lru_entry *mesh_ref, *grid_ref, *surface_ref;
    srv_kept *kept; /* the last result on this mesh and image (gm_job.previous) */
    const gm_result *previous;
    const gm_grid *grid;
    gm_geosurface *surface;
    gm_grid_stats grid_built;
    int mesh_hit, grid_hit, surface_hit;
    double load_seconds;
    char failed_stage[24];
    int64_t mem_reserved; /* bytes of the memory budget this run holds */
} run;

/* Hold the job's memory estimate in the budget before the memory-hungry steps (the grid
 * analysis, the run), waiting behind earlier jobs until it fits (membudget.h). */
static gm_status admit(srv_workers *w, run *r, gm_error *e)
{
    gm_memory_estimate est;
    gm_estimate_memory(r->mesh, gm_image_width(r->image), gm_image_height(r->image), r->k,
                       &r->params, &est);
    int64_t need = est.inputs + est.run, waited = 0;
    int rc = srv_membudget_acquire(w->mem, need, &r->s->cancel, &waited);
    if (rc == SRV_MEM_NEVER) {
        snprintf(e->msg, sizeof e->msg,
                 "the job needs about %.2f GiB of memory, more than max_job_memory (%.2f GiB)",
                 (double)need / (1 << 30), (double)srv_job_memory(w->cfg) / (1 << 30));
        return GM_E_LIMIT;
    }
    if (rc == SRV_MEM_STOPPED) {
        snprintf(e->msg, sizeof e->msg, "stopped while waiting for memory");
        return GM_E_CANCELED;
    }
    r->mem_reserved = need;
    if (waited > 0) {
        SRV_INFO("job waited for memory", "job=%s need=%lld ms=%lld", r->s->id, (long long)need,
                 (long long)waited);
        pthread_mutex_lock(&r->s->lock);
        r->s->started_ms = srv_now_ms(); /* job_timeout counts the run, not the wait */
        pthread_mutex_unlock(&r->s->lock);
    }
    return GM_OK;
}

/* Inputs and cached state. GM_OK, or a status with `e` saying what failed. */
static gm_status prepare_run(srv_workers *w, run *r, gm_error *e)
{
    double t0 = srv_mono();
    srv_error se;
    void *data = NULL;
    size_t n = 0;
    if (srv_cache_mesh(w->cache, r->cl->mesh, &r->mesh, &r->mesh_ref, &r->mesh_hit, &se) !=
            SRV_OK ||
        blobs_read_verified(w->b, r->cl->image, &data, &n, &se) != SRV_OK) {
        snprintf(e->msg, sizeof e->msg, "loading the inputs: %.220s", se.msg);
        return GM_E_CALLBACK;
    }
    gm_status st = gm_image_decode(data, n, &w->image_limits, &r->image, e);
    free(data);
    if (st == GM_OK)
        st = api_job_inputs(r->cl->constraints_json, r->cl->params_json, &r->c, &r->k, &r->params,
                            e);
    if (st != GM_OK)
        return st;
    /* The server decides (openapi Params.threads): submission stored this same value, but a
     * job queued before a restart runs with the setting of the daemon running it, and
     * report.json's params show what was used. */
    r->params.threads = srv_engine_threads(w->cfg);
    if ((st = admit(w, r, e)) != GM_OK)
        return st;
    r->load_seconds = srv_mono() - t0;
    if (srv_cache_grid(w->cache, gm_image_width(r->image), gm_image_height(r->image), &r->grid,
                       &r->grid_ref, &r->grid_hit, &r->grid_built, &se) != SRV_OK)
        r->grid = NULL; /* the pipeline makes its own (and reports the reason) */
    /* Kept state per (mesh, image), not per API key or an explicit previous job: a page
     * re-submitting on every drag gets it with no field of its own, and so does a script;
     * what it can change is only how fast the job runs, never its result beyond the
     * multigrid tolerance (gm_job.previous), like the mesh fields shared by content. */
    r->kept = srv_cache_result_get(w->cache, r->cl->mesh, r->cl->image, &r->previous);
    /* The shared surface is only worth pinning when some field must be computed. */
    gm_geofield_header key;
    memset(&key, 0, sizeof key);
    memcpy(key.mesh_digest, gm_mesh_digest(r->mesh), sizeof key.mesh_digest);
    key.params = r->params.geodesics;
    key.params.threads = 0;
    key.count = gm_mesh_vertex_count(r->mesh);
    int all = 1;
    for (size_t i = 0; all && i < r->k; i++) {
        key.source_vertex = r->c[i].vertex;
        all = srv_cache_field_present(w->cache, &key);
    }
    if (!all) {
        gm_geodesic_params gp = r->params.geodesics;
        gp.threads = r->params.threads;
        if (srv_cache_surface(w->cache, r->mesh, &gp, &r->surface, &r->surface_ref, &r->surface_hit,
                              &se) != SRV_OK)
            r->surface = NULL;
    }
    return GM_OK;
}

static void free_run(srv_workers *w, run *r)
{
    if (r->mem_reserved)
        srv_membudget_release(w->mem, r->mem_reserved);
    srv_cache_release(w->cache, r->surface_ref);
    srv_cache_release(w->cache, r->grid_ref);
    srv_cache_release(w->cache, r->mesh_ref);
    srv_cache_result_release(r->kept);
    gm_image_free(r->image);
    free(r->c);
}

typedef struct outcome {
    const char *state; /* succeeded, failed, canceled; NULL = re-queue */
    int refund;        /* re-queue giving the attempt back (shutdown) */
    int64_t run_at;    /* re-queue: not before */
    char *error_json, *metrics_json, *timings_json;
    srv_artifacts art;
    const gm_result_info *info;
} outcome;

/* gm_pipeline_run + gm_pipeline_write + report.json. */
static gm_status execute(srv_workers *w, run *r, outcome *o, gm_result **res, gm_error *e)
{
    slot *s = r->s;
    gm_progress pr = {on_progress, s, &s->cancel};
    job_cache jc = {w->cache, r->surface_ref, &pr, s, 0, 0, GM_OK, {{0}, 0, -1}};
    gm_field_cache fc = {&jc, jc_load, jc_store};
    gm_job job = {r->mesh, r->image,   r->c,    r->k, r->params,  r->load_seconds,
                  0,       r->surface, r->grid, &fc,  r->previous};
    gm_status st = gm_pipeline_run(&job, &pr, res, e);
    if (jc.prepare_status != GM_OK) { /* the real reason behind the cancel we raised */
        st = jc.prepare_status;
        *e = jc.prepare_err;
    }
    o->art.b = w->b;
    gm_artifact_writer aw = srv_artifacts_writer(&o->art);
    if (st == GM_OK)
        st = gm_pipeline_write(*res, &job, &aw, &pr, e);
    if (st != GM_OK)
        return st;
    o->info = gm_result_info_get(*res);
    api_run_facts f = {s->id,
                       r->cl->attempt,
                       (double)(s->started_ms - r->cl->created_ms) / 1000.0,
                       r->grid_hit && r->grid,
                       r->grid_hit || !r->grid ? NULL : &r->grid_built,
                       r->surface_ref ? r->surface_hit : 0,
                       jc.prepare_seconds,
                       r->mesh_hit};
    char *report = NULL;
    if (api_job_outputs(&job, *res, &f, &report, &o->metrics_json, &o->timings_json)) {
        snprintf(e->msg, sizeof e->msg, "out of memory rendering report.json");
        return GM_E_NOMEM;
    }
    api_artifact *a = &o->art.arts[o->art.n];
    srv_error se;
    if (o->art.n == API_MAX_ARTIFACTS ||
        blobs_put(w->b, report, strlen(report), a->sha256, &se) != SRV_OK) {
        free(report);
        snprintf(e->msg, sizeof e->msg, "writing report.json failed");
        return GM_E_CALLBACK;
    }
    snprintf(a->name, sizeof a->name, "report.json");
    snprintf(a->media_type, sizeof a->media_type, "application/json");
    a->size = (int64_t)strlen(report);
    o->art.n++;
    free(report);
    return GM_OK;
}

/* What a status (and the cancel reason) means for the job. */
static void decide(srv_workers *w, run *r, gm_status st, const gm_error *e, outcome *o)
{
    slot *s = r->s;
    int why = atomic_load(&s->why);
    pthread_mutex_lock(&s->lock);
    char stage[24];
    memcpy(stage, s->stage, sizeof stage);
    pthread_mutex_unlock(&s->lock);
    if (st == GM_OK) {
        o->state = "succeeded";
    } else if (st == GM_E_CANCELED && why == WHY_SHUTDOWN) {
        o->state = NULL; /* not the job's fault: run it again after the restart */
        o->refund = 1;
        o->run_at = srv_now_ms();
    } else if (st == GM_E_CANCELED && why == WHY_LOST) {
        o->state = NULL; /* the lease could not be renewed: hand the job back (counted) */
        o->run_at = srv_now_ms();
    } else if (st == GM_E_CANCELED && why == WHY_TIMEOUT) {
        o->state = "failed";
        char msg[160];
        snprintf(msg, sizeof msg, "the job ran longer than job_timeout (%d s)",
                 w->cfg->job_timeout);
        o->error_json = api_problem_text(API_P_TIMEOUT, msg, stage);
    } else if (st == GM_E_CANCELED) {
        o->state = "canceled";
        o->error_json = api_problem_text(API_P_CANCELED, "canceled on request", stage);
    } else if ((st == GM_E_NOMEM || st == GM_E_CALLBACK) && r->cl->attempt < r->cl->max_attempts) {
        /* possibly transient (memory, disk): back off and try again */
        int sh = r->cl->attempt < 6 ? r->cl->attempt : 6;
        o->state = NULL;
        o->run_at = srv_now_ms() + 1000LL * (1LL << sh);
        o->error_json = api_job_error_text(api_problem_of_status(st), st, e, stage);
    } else {
        o->state = "failed";
        o->error_json = api_job_error_text(api_problem_of_status(st), st, e, stage);
    }
}

/* Write the outcome, retrying while the lease holds (a store restarting, busy or full):
 * until then the job is ours. An outcome that cannot be written is not lost for good: the
 * lease expires and a reaper (this daemon's too) re-queues the job. */
static void record(srv_workers *w, run *r, outcome *o)
{
    slot *s = r->s;
    srv_error se;
    srv_status st = SRV_E_DB;
    int64_t rev = 0;
    pthread_mutex_lock(&s->lock);
    int64_t t0 = srv_now_ms(), until = s->lease_until - w->cfg->heartbeat_ms;
    pthread_mutex_unlock(&s->lock);
    if (until < t0 + RECORD_MIN_MS)
        until = t0 + RECORD_MIN_MS;
    for (int t = 0; st != SRV_OK && st != SRV_E_LOST; t++) {
        if (t) {
            if (srv_now_ms() >= until)
                break;
            long ms = t < 10 ? 100L * t : 1000L;
            nanosleep(&(struct timespec){ms / 1000, (ms % 1000) * 1000000L}, NULL);
        }
        pthread_mutex_lock(&s->lock);
        int64_t min_rev = new_rev(s->rev);
        char stage[24];
        memcpy(stage, s->stage, sizeof stage);
        double progress = s->progress;
        pthread_mutex_unlock(&s->lock);
        if (o->state && !strcmp(o->state, "succeeded"))
            stage[0] = 0; /* no stage runs any more; a failed job keeps the one it stopped in */
        if (o->state) {
            store_finish f = {o->state, o->error_json, o->metrics_json, o->timings_json,
                              stage,    progress,      o->art.arts,     o->art.n};
            st =
                store_job_finish(w->st, r->cl->seq, s->owner, srv_now_ms(), min_rev, &f, &rev, &se);
        } else {
            st = store_job_requeue(w->st, r->cl->seq, s->owner, srv_now_ms(), o->run_at, o->refund,
                                   o->error_json, min_rev, &rev, &se);
        }
        if (st != SRV_OK && st != SRV_E_LOST && t == 0)
            SRV_WARN("job outcome not recorded yet, retrying", "job=%s err=\"%s\"", s->id, se.msg);
    }
    double run_s = (double)(srv_now_ms() - s->started_ms) / 1000.0;
    const char *what = o->state ? o->state : "requeued";
    if (st != SRV_OK) {
        SRV_ERROR("job outcome not recorded", "job=%s outcome=%s err=\"%s\" then=\"%s\"", s->id,
                  what, se.msg,
                  st == SRV_E_LOST ? "another run owns the job"
                                   : "the job is re-queued when its lease expires");
        return;
    }
    srv_hub_publish(w->hub, s->id, rev);
    srv_metrics_job(w->m, what, run_s);
    if (o->info && o->state && !strcmp(o->state, "succeeded"))
        for (int g = 0; g < GM_STAGE_COUNT; g++)
            srv_metrics_stage(w->m, g, o->info->seconds[g]);
    SRV_INFO("job finished", "job=%s outcome=%s attempt=%d seconds=%.3f", s->id, what,
             r->cl->attempt, run_s);
}

static void run_job(srv_workers *w, slot *s, store_claim *cl)
{
    run r;
    memset(&r, 0, sizeof r);
    r.s = s;
    r.cl = cl;
    outcome o;
    memset(&o, 0, sizeof o);
    gm_error e;
    gm_error_clear(&e);
    gm_result *res = NULL;
    SRV_INFO("job started", "job=%s attempt=%d", cl->id, cl->attempt);
    gm_status st = prepare_run(w, &r, &e);
    if (st == GM_OK)
        st = execute(w, &r, &o, &res, &e);
    decide(w, &r, st, &e, &o);
    if (!o.state || strcmp(o.state, "succeeded") != 0)
        o.art.n = 0; /* blobs of a failed run stay unreferenced (immutable, harmless) */
    srv_kept *mine = NULL;
    if (res && o.state && !strcmp(o.state, "succeeded") &&
        (mine = srv_cache_result_put(w->cache, cl->mesh, cl->image, res)))
        res = NULL; /* kept before the outcome is visible: a client's next job finds it */
    record(w, &r, &o);
    srv_cache_result_release(mine);
    gm_result_free(res);
    free_run(w, &r);
    free(o.error_json);
    free(o.metrics_json);
    free(o.timings_json);
}

/* ------------------------------------------------------------------ threads */

static void *worker_main(void *arg)
{
    slot *s = arg;
    srv_workers *w = s->w;
    for (;;) {
        pthread_mutex_lock(&w->lock);
        int draining = w->draining;
        pthread_mutex_unlock(&w->lock);
        if (draining)
            break;
        store_claim cl;
        srv_error se;
        int64_t now = srv_now_ms();
        char owner[sizeof s->owner];
        snprintf(owner, sizeof owner, "%s/%s/%d.%llu", w->cfg->node, w->boot, s->index,
                 (unsigned long long)s->gen + 1);
        srv_status st = store_job_claim(w->st, owner, now, w->cfg->lease_seconds * 1000,
                                        srv_now_us(), &cl, &se);
        if (st != SRV_OK) {
            if (st != SRV_E_NOTFOUND)
                SRV_WARN("claim failed", "err=\"%s\"", se.msg);
            /* sleep until a job is queued, or a second (retry backoffs expire by time) */
            pthread_mutex_lock(&w->lock);
            if (!w->draining && !w->pending) {
                struct timespec ts;
                clock_gettime(CLOCK_REALTIME, &ts);
                ts.tv_sec += 1;
                pthread_cond_timedwait(&w->wake, &w->lock, &ts);
            }
            if (w->pending > 0)
                w->pending--;
            pthread_mutex_unlock(&w->lock);
            continue;
        }
        pthread_mutex_lock(&s->lock);
        s->seq = cl.seq;
        s->gen++;
        memcpy(s->owner, owner, sizeof s->owner);
        s->lease_until = now + w->cfg->lease_seconds * 1000LL;
        snprintf(s->id, sizeof s->id, "%s", cl.id);
        s->stage[0] = 0;
        s->progress = 0;
        s->rev = cl.rev;
        s->started_ms = now;
        atomic_store(&s->cancel, 0);
        atomic_store(&s->why, WHY_NONE);
        pthread_mutex_unlock(&s->lock);
        atomic_fetch_add(&w->running, 1);
        srv_hub_publish(w->hub, cl.id, cl.rev);
        run_job(w, s, &cl);
        pthread_mutex_lock(&s->lock);
        s->seq = 0;
        pthread_mutex_unlock(&s->lock);
        atomic_fetch_sub(&w->running, 1);
        store_claim_free(&cl);
    }
    return NULL;
}

/* One heartbeat of slot s: renew the lease, persist progress, read the cancel request. A
 * run whose lease would lapse before the next heartbeat stops itself (fencing): past its
 * lease any node may take the job over, and the job must never run twice at once. */
static void beat(srv_workers *w, slot *s, int64_t now)
{
    pthread_mutex_lock(&s->lock);
    int64_t seq = s->seq, rev = s->rev, started = s->started_ms, until = s->lease_until;
    uint64_t gen = s->gen;
    char stage[24], owner[sizeof s->owner];
    memcpy(stage, s->stage, sizeof stage);
    memcpy(owner, s->owner, sizeof owner);
    double progress = s->progress;
    pthread_mutex_unlock(&s->lock);
    if (!seq)
        return;
    int cancel = 0, why = WHY_NONE;
    int lease_ms = w->cfg->lease_seconds * 1000;
    srv_error se;
    srv_status st =
        store_job_heartbeat(w->st, seq, owner, now, lease_ms, stage, progress, rev, &cancel, &se);
    if (st == SRV_E_LOST) {
        why = WHY_LOST;
    } else if (st == SRV_OK) {
        if (cancel)
            why = WHY_USER;
        pthread_mutex_lock(&s->lock);
        if (s->seq == seq && s->gen == gen)
            s->lease_until = now + lease_ms;
        pthread_mutex_unlock(&s->lock);
    } else {
        SRV_WARN("heartbeat failed", "seq=%lld err=\"%s\"", (long long)seq, se.msg);
        if (srv_now_ms() + 2LL * w->cfg->heartbeat_ms >= until) {
            SRV_ERROR("lease cannot be renewed: stopping the run", "seq=%lld", (long long)seq);
            why = WHY_LOST;
        }
    }
    if (now - started > (int64_t)w->cfg->job_timeout * 1000)
        why = WHY_TIMEOUT;
    if (why == WHY_NONE)
        return;
    pthread_mutex_lock(&s->lock);
    int same = s->seq == seq && s->gen == gen; /* not a later job in this slot */
    pthread_mutex_unlock(&s->lock);
    if (same)
        raise_cancel(s, why);
}

static void *beat_main(void *arg)
{
    srv_workers *w = arg;
    int64_t last_reap = 0;
    pthread_mutex_lock(&w->lock);
    while (!w->stop_beat) {
        pthread_mutex_unlock(&w->lock);
        int64_t now = srv_now_ms();
        for (int i = 0; i < w->n; i++)
            beat(w, &w->slots[i], now);
        if (now - last_reap >= w->reap_every_ms) {
            last_reap = now;
            int rq = 0, failed = 0;
            char *fail = api_problem_text(API_P_ATTEMPTS,
                                          "the job's worker stopped (lease "
                                          "expired) max_attempts times",
                                          NULL);
            char *cancel = api_problem_text(API_P_CANCELED, "canceled on request", NULL);
            srv_error se;
            if (store_recover(w->st, now, 1, fail, cancel, srv_now_us(), &rq, &failed, &se) ==
                    SRV_OK &&
                (rq || failed))
                SRV_WARN("expired leases recovered", "requeued=%d failed=%d", rq, failed);
            free(fail);
            free(cancel);
            store_sweep(w->st, now - IDEMPOTENCY_KEEP_MS, NULL);
            if (rq)
                srv_workers_notify(w);
        }
        pthread_mutex_lock(&w->lock);
        if (w->stop_beat)
            break;
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        int64_t ns = ts.tv_nsec + (int64_t)w->cfg->heartbeat_ms * 1000000LL;
        ts.tv_sec += (time_t)(ns / 1000000000LL);
        ts.tv_nsec = (long)(ns % 1000000000LL);
        pthread_cond_timedwait(&w->beat_wake, &w->lock, &ts);
    }
    pthread_mutex_unlock(&w->lock);
    return NULL;
}

srv_status srv_workers_start(const srv_config *cfg, store *st, blobs *b, srv_cache *c, srv_hub *hub,
                             srv_metrics *m, const char *boot_id, srv_workers **out, srv_error *err)
{
    *out = NULL;
    srv_workers *w = calloc(1, sizeof *w);
    int n = srv_config_runs_jobs(cfg) ? cfg->workers : 0; /* an api node only reaps */
    if (!w || !(w->slots = calloc((size_t)(n ? n : 1), sizeof *w->slots))) {
        free(w);
        return srv_fail(err, SRV_E_NOMEM, "out of memory");
    }
    w->cfg = cfg;
    w->st = st;
    w->b = b;
    w->cache = c;
    w->hub = hub;
    w->m = m;
    snprintf(w->boot, sizeof w->boot, "%s", boot_id);
    /* expired leases are looked for twice per lease, at least every 30 s */
    w->reap_every_ms =
        cfg->lease_seconds * 500 < REAP_EVERY_MS ? cfg->lease_seconds * 500 : REAP_EVERY_MS;
    srv_config_limits(cfg, &w->mesh_limits, &w->image_limits);
    if (!(w->mem = srv_membudget_create(srv_job_memory(cfg)))) {
        free(w->slots);
        free(w);
        return srv_fail(err, SRV_E_NOMEM, "out of memory");
    }
    pthread_mutex_init(&w->lock, NULL);
    pthread_cond_init(&w->wake, NULL);
    pthread_cond_init(&w->beat_wake, NULL);
    atomic_init(&w->running, 0);
    for (int i = 0; i < n; i++) {
        slot *s = &w->slots[i];
        s->w = w;
        s->index = i;
        pthread_mutex_init(&s->lock, NULL);
        atomic_init(&s->cancel, 0);
        atomic_init(&s->why, WHY_NONE);
    }
    /* workers first: the heartbeat thread reads w->n without a lock */
    for (; w->n < n; w->n++)
        if (pthread_create(&w->slots[w->n].thread, NULL, worker_main, &w->slots[w->n]))
            break;
    if (w->n < n || pthread_create(&w->beat, NULL, beat_main, w)) {
        srv_workers_drain(w, 0);
        for (int i = 0; i < n; i++)
            pthread_mutex_destroy(&w->slots[i].lock);
        srv_membudget_destroy(w->mem);
        free(w->slots);
        free(w);
        return srv_fail(err, SRV_E_NOMEM, "cannot start the worker threads");
    }
    *out = w;
    return SRV_OK;
}

void srv_workers_notify(srv_workers *w)
{
    pthread_mutex_lock(&w->lock);
    if (w->pending < w->n)
        w->pending++;
    pthread_cond_signal(&w->wake);
    pthread_mutex_unlock(&w->lock);
}

static slot *find_slot(srv_workers *w, int64_t seq)
{
    for (int i = 0; i < w->n; i++) {
        slot *s = &w->slots[i];
        pthread_mutex_lock(&s->lock);
        int hit = s->seq == seq;
        pthread_mutex_unlock(&s->lock);
        if (hit)
            return s;
    }
    return NULL;
}

int srv_workers_cancel(srv_workers *w, int64_t seq)
{
    slot *s = find_slot(w, seq);
    if (s)
        raise_cancel(s, WHY_USER);
    return s != NULL;
}

int srv_workers_live(srv_workers *w, int64_t seq, srv_live *out)
{
    for (int i = 0; i < w->n; i++) {
        slot *s = &w->slots[i];
        pthread_mutex_lock(&s->lock);
        int hit = s->seq == seq;
        if (hit) {
            memcpy(out->stage, s->stage, sizeof out->stage);
            out->progress = s->progress;
            out->rev = s->rev;
        }
        pthread_mutex_unlock(&s->lock);
        if (hit)
            return 1;
    }
    return 0;
}

int srv_workers_running(srv_workers *w)
{
    return atomic_load(&w->running);
}

void srv_workers_drain(srv_workers *w, int grace_s)
{
    pthread_mutex_lock(&w->lock);
    w->draining = 1;
    pthread_cond_broadcast(&w->wake);
    pthread_mutex_unlock(&w->lock);
    double until = srv_mono() + grace_s;
    while (atomic_load(&w->running) > 0 && srv_mono() < until)
        nanosleep(&(struct timespec){0, 50000000L}, NULL);
    if (atomic_load(&w->running) > 0)
        SRV_WARN("grace period over: re-queueing running jobs", "running=%d",
                 atomic_load(&w->running));
    for (int i = 0; i < w->n; i++) {
        slot *s = &w->slots[i];
        pthread_mutex_lock(&s->lock);
        int busy = s->seq != 0;
        pthread_mutex_unlock(&s->lock);
        if (busy)
            raise_cancel(s, WHY_SHUTDOWN);
    }
    if (!w->joined)
        for (int i = 0; i < w->n; i++)
            pthread_join(w->slots[i].thread, NULL);
    w->joined = 1;
}

void srv_workers_stop(srv_workers *w)
{
    if (!w)
        return;
    pthread_mutex_lock(&w->lock);
    w->stop_beat = 1;
    pthread_cond_broadcast(&w->beat_wake);
    pthread_mutex_unlock(&w->lock);
    pthread_join(w->beat, NULL);
    for (int i = 0; i < w->n; i++)
        pthread_mutex_destroy(&w->slots[i].lock);
    pthread_mutex_destroy(&w->lock);
    pthread_cond_destroy(&w->wake);
    pthread_cond_destroy(&w->beat_wake);
    srv_membudget_destroy(w->mem);
    free(w->slots);
    free(w);
}

void srv_workers_memory(srv_workers *w, int64_t *budget, int64_t *held, int *waiting)
{
    srv_membudget_stats(w->mem, budget, held, waiting);
}
