/*
 * A small pool of worker threads for the multigrid solver's data-parallel loops (grid_mg*.c):
 * one call splits a range of rows into one contiguous chunk per thread, the calling thread
 * takes chunk 0, and the call returns when every chunk is done. A solve dispatches a few
 * hundred such loops of a millisecond or less each, so the workers are started once per
 * solve. Between dispatches they first spin on the dispatch counter for a bounded time and
 * only then sleep on a condition variable, and the caller waits for the chunks the same way:
 * on this project's 2-core VMs a futex wake-up (a context switch through the hypervisor)
 * measured a large part of a small level's loop, and the next dispatch usually comes within
 * microseconds (measured, bench_table1 igea262k, medians of 5 moved pins: 0.53 → 0.43 s
 * in process, 0.65 → 0.57 s through the daemon; ω alone 0.23 → 0.20 s). The spin is bounded
 * (SPIN_NS), and there is none while the process's running pools have more threads than the machine
 * has cores (two daemon jobs solving at once): a thread spinning for one that is not running only
 * delays it. The chunks are the same as without spinning: results do not depend on it. Workers only
 * compute: they never allocate, report or poll cancellation; the calling thread does all of that
 * between dispatches.
 */
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <time.h>
#include <unistd.h>

#include "grid/grid_internal.h"

enum { MAX_POOL = 64 };

/* How long a worker (or the caller) spins before it sleeps. */
#define SPIN_NS 200000L
/* After this long a spinner also yields its core at each look at the clock: the thread it
 * waits for may be waiting for that core. OpenBLAS's idle threads spin (yielding) for a
 * while after the library loads, so a fresh process has three busy threads on two cores;
 * a spinner that never yielded kept the one it waited for off a core until the next tick
 * (the Face case at 200², a fresh process: 0.09 s with OPENBLAS_NUM_THREADS=1, 0.18 s
 * without; 0.10 s yielding). */
#define YIELD_AFTER_NS 20000L

/* The threads of every pool alive in the process, and the cores to compare them with. */
static atomic_int live_threads;
static atomic_int cores;

static int may_spin(void)
{
    int c = atomic_load_explicit(&cores, memory_order_relaxed);
    return c > 0 && atomic_load_explicit(&live_threads, memory_order_relaxed) <= c;
}

typedef struct pool_arg {
    struct gmi_pool *p;
    int index;
} pool_arg;

struct gmi_pool {
    int threads; /* workers + the calling thread */
    pthread_t tid[MAX_POOL];
    pool_arg args[MAX_POOL];
    int started;
    pthread_mutex_t mu;
    pthread_cond_t go, done;
    atomic_ulong generation; /* bumped per dispatch, after fn, ctx and n are set */
    atomic_int pending;      /* chunks not finished yet */
    atomic_int sleepers;     /* workers asleep (or about to be) on go */
    atomic_int waiting;      /* the caller asleep (or about to be) on done */
    atomic_int quit;
    gmi_pool_fn *fn;
    void *ctx;
    int64_t n;
};

static void chunk(int64_t n, int parts, int i, int64_t *b, int64_t *e)
{
    *b = n * i / parts;
    *e = n * (i + 1) / parts;
}

static long now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)t.tv_sec * 1000000000L + t.tv_nsec;
}

static inline void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

/* What a worker waits for: the dispatch counter past `seen` (or the pool quitting). */
static int dispatched(gmi_pool *p, unsigned long seen)
{
    return atomic_load_explicit(&p->generation, memory_order_acquire) != seen ||
           atomic_load_explicit(&p->quit, memory_order_acquire);
}

/* What the caller waits for: every chunk done. */
static int all_done(gmi_pool *p, unsigned long unused)
{
    (void)unused;
    return atomic_load_explicit(&p->pending, memory_order_acquire) == 0;
}

/* Spin until ready(p, arg), for at most SPIN_NS (none when may_spin says no); 1 if it became
 * ready. The clock is read every 64 turns. */
static int spin(gmi_pool *p, int (*ready)(gmi_pool *, unsigned long), unsigned long arg)
{
    if (!may_spin())
        return ready(p, arg);
    long t0 = 0;
    for (unsigned k = 0;; k++) {
        if (ready(p, arg))
            return 1;
        cpu_relax();
        if ((k & 63) == 0) {
            long t = now_ns();
            if (!t0)
                t0 = t;
            else if (t - t0 > SPIN_NS)
                return 0;
            else if (t - t0 > YIELD_AFTER_NS)
                sched_yield(); /* the thread we wait for may be waiting for this core */
        }
    }
}

static void *pool_main(void *arg)
{
    gmi_pool *p = ((pool_arg *)arg)->p;
    int index = ((pool_arg *)arg)->index;
    unsigned long seen = 0;
    for (;;) {
        if (!spin(p, dispatched, seen)) {
            /* sleep: counted as a sleeper before the last look (the dispatcher bumps the
             * counter, then looks for sleepers: one of the two sees the other) */
            pthread_mutex_lock(&p->mu);
            atomic_fetch_add(&p->sleepers, 1);
            while (!atomic_load(&p->quit) && atomic_load(&p->generation) == seen)
                pthread_cond_wait(&p->go, &p->mu);
            atomic_fetch_sub(&p->sleepers, 1);
            pthread_mutex_unlock(&p->mu);
        }
        if (atomic_load_explicit(&p->quit, memory_order_acquire))
            break;
        seen = atomic_load_explicit(&p->generation, memory_order_acquire);
        int64_t b, e;
        chunk(p->n, p->threads, index, &b, &e);
        if (b < e)
            p->fn(p->ctx, b, e, index);
        if (atomic_fetch_sub(&p->pending, 1) == 1 && atomic_load(&p->waiting)) {
            pthread_mutex_lock(&p->mu);
            pthread_cond_signal(&p->done);
            pthread_mutex_unlock(&p->mu);
        }
    }
    return NULL;
}

gm_status gmi_pool_create(int threads, gmi_pool **out, gm_error *err)
{
    *out = NULL;
    gmi_pool *p = gmi_calloc(1, sizeof *p);
    if (!p)
        return gmi_error_nomem(err, "solver threads");
    threads = threads < 1 ? 1 : threads > MAX_POOL ? MAX_POOL : threads;
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->go, NULL);
    pthread_cond_init(&p->done, NULL);
    atomic_init(&p->generation, 0);
    atomic_init(&p->pending, 0);
    atomic_init(&p->sleepers, 0);
    atomic_init(&p->waiting, 0);
    atomic_init(&p->quit, 0);
    /* a thread that cannot be started only means fewer workers */
    for (int i = 1; i < threads; i++) {
        p->args[i] = (pool_arg){p, i};
        if (pthread_create(&p->tid[p->started], NULL, pool_main, &p->args[i]) != 0)
            break;
        p->started++;
    }
    p->threads = 1 + p->started;
    if (atomic_load_explicit(&cores, memory_order_relaxed) == 0) {
        long c = sysconf(_SC_NPROCESSORS_ONLN);
        atomic_store(&cores, c > 0 ? (int)c : 1);
    }
    atomic_fetch_add(&live_threads, p->threads);
    *out = p;
    return GM_OK;
}

void gmi_pool_free(gmi_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    atomic_store(&p->quit, 1);
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    for (int i = 0; i < p->started; i++)
        pthread_join(p->tid[i], NULL);
    atomic_fetch_sub(&live_threads, p->threads);
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->go);
    pthread_cond_destroy(&p->done);
    gmi_free(p);
}

int gmi_pool_threads(const gmi_pool *p)
{
    return p ? p->threads : 1;
}

void gmi_pool_run(gmi_pool *p, int64_t n, int64_t serial_below, gmi_pool_fn *fn, void *ctx)
{
    if (n <= 0)
        return;
    if (!p || p->threads == 1 || n < serial_below) {
        fn(ctx, 0, n, 0);
        return;
    }
    /* every worker finished the last dispatch (the caller waited for it), so these are
     * free to set; the counter's release publishes them */
    p->fn = fn;
    p->ctx = ctx;
    p->n = n;
    atomic_store_explicit(&p->pending, p->threads - 1, memory_order_relaxed);
    atomic_fetch_add(&p->generation, 1);
    if (atomic_load(&p->sleepers) > 0) {
        pthread_mutex_lock(&p->mu);
        pthread_cond_broadcast(&p->go);
        pthread_mutex_unlock(&p->mu);
    }
    int64_t b, e;
    chunk(n, p->threads, 0, &b, &e);
    if (b < e)
        fn(ctx, b, e, 0);
    if (!spin(p, all_done, 0)) {
        pthread_mutex_lock(&p->mu);
        atomic_store(&p->waiting, 1);
        while (atomic_load(&p->pending) > 0)
            pthread_cond_wait(&p->done, &p->mu);
        atomic_store(&p->waiting, 0);
        pthread_mutex_unlock(&p->mu);
    }
}
