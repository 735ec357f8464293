/* The handler thread pool (exec.h). */
#include "exec.h"

#include <pthread.h>
#include <stdlib.h>

typedef struct task {
    srv_task_fn *fn;
    void *arg;
    struct task *next;
} task;

struct srv_exec {
    pthread_mutex_t lock;
    pthread_cond_t cond;
    task *head, *tail;
    int busy, stop, n;
    pthread_t *threads;
};

static void *exec_main(void *arg)
{
    srv_exec *x = arg;
    pthread_mutex_lock(&x->lock);
    for (;;) {
        while (!x->head && !x->stop)
            pthread_cond_wait(&x->cond, &x->lock);
        task *t = x->head;
        if (!t)
            break; /* stopping and drained */
        x->head = t->next;
        if (!x->head)
            x->tail = NULL;
        pthread_mutex_unlock(&x->lock);
        t->fn(t->arg);
        free(t);
        pthread_mutex_lock(&x->lock);
        x->busy--;
    }
    pthread_mutex_unlock(&x->lock);
    return NULL;
}

srv_status srv_exec_create(int threads, srv_exec **out, srv_error *err)
{
    *out = NULL;
    srv_exec *x = calloc(1, sizeof *x);
    if (!x || !(x->threads = calloc((size_t)threads, sizeof *x->threads))) {
        free(x);
        return srv_fail(err, SRV_E_NOMEM, "out of memory");
    }
    pthread_mutex_init(&x->lock, NULL);
    pthread_cond_init(&x->cond, NULL);
    for (; x->n < threads; x->n++)
        if (pthread_create(&x->threads[x->n], NULL, exec_main, x)) {
            srv_exec_destroy(x);
            return srv_fail(err, SRV_E_NOMEM, "cannot start handler threads");
        }
    *out = x;
    return SRV_OK;
}

int srv_exec_submit(srv_exec *x, srv_task_fn *fn, void *arg)
{
    task *t = malloc(sizeof *t);
    if (!t)
        return -1;
    t->fn = fn;
    t->arg = arg;
    t->next = NULL;
    pthread_mutex_lock(&x->lock);
    if (x->stop) {
        pthread_mutex_unlock(&x->lock);
        free(t);
        return -1;
    }
    if (x->tail)
        x->tail->next = t;
    else
        x->head = t;
    x->tail = t;
    x->busy++;
    pthread_cond_signal(&x->cond);
    pthread_mutex_unlock(&x->lock);
    return 0;
}

int srv_exec_busy(srv_exec *x)
{
    pthread_mutex_lock(&x->lock);
    int b = x->busy;
    pthread_mutex_unlock(&x->lock);
    return b;
}

void srv_exec_destroy(srv_exec *x)
{
    if (!x)
        return;
    pthread_mutex_lock(&x->lock);
    x->stop = 1;
    pthread_cond_broadcast(&x->cond);
    pthread_mutex_unlock(&x->lock);
    for (int i = 0; i < x->n; i++)
        pthread_join(x->threads[i], NULL);
    pthread_mutex_destroy(&x->lock);
    pthread_cond_destroy(&x->cond);
    free(x->threads);
    free(x);
}
