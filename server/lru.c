/* Byte-bounded LRU of engine objects (lru.h). A list, not a hash: caches hold tens of
 * entries (meshes, surfaces, grid sizes), and a scan is simpler than any index. */
#include "lru.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct srv_lru {
    pthread_mutex_t lock;
    srv_lru_entry *head;
    size_t budget, bytes, count;
    uint64_t tick;
    srv_lru_free_fn *free_value;
};

srv_lru *srv_lru_create(size_t budget, srv_lru_free_fn *free_value)
{
    srv_lru *l = calloc(1, sizeof *l);
    if (!l)
        return NULL;
    pthread_mutex_init(&l->lock, NULL);
    l->budget = budget;
    l->free_value = free_value;
    return l;
}

static void drop(srv_lru *l, srv_lru_entry *e)
{
    if (e->value)
        l->free_value(e->value);
    l->bytes -= e->bytes;
    l->count--;
    pthread_mutex_destroy(&e->build);
    free(e);
}

void srv_lru_destroy(srv_lru *l)
{
    if (!l)
        return;
    while (l->head) {
        srv_lru_entry *e = l->head;
        l->head = e->next;
        drop(l, e);
    }
    pthread_mutex_destroy(&l->lock);
    free(l);
}

srv_lru_entry *srv_lru_acquire(srv_lru *l, const char *key, int *was_there)
{
    *was_there = 0;
    pthread_mutex_lock(&l->lock);
    srv_lru_entry *e = l->head;
    while (e && strcmp(e->key, key) != 0)
        e = e->next;
    if (e) {
        /* bytes (not value) under this lock: the user still locks `build` before use */
        *was_there = e->bytes > 0;
    } else if ((e = calloc(1, sizeof *e))) {
        snprintf(e->key, sizeof e->key, "%s", key);
        pthread_mutex_init(&e->build, NULL);
        e->next = l->head;
        l->head = e;
        l->count++;
    }
    if (e) {
        e->refs++;
        e->used = ++l->tick;
    }
    pthread_mutex_unlock(&l->lock);
    return e;
}

void srv_lru_set(srv_lru *l, srv_lru_entry *e, void *value, size_t bytes)
{
    pthread_mutex_lock(&l->lock);
    e->value = value;
    size_t nb = value ? (bytes ? bytes : 1) : 0; /* nonzero bytes mark a built entry */
    l->bytes = l->bytes - e->bytes + nb;
    e->bytes = nb;
    pthread_mutex_unlock(&l->lock);
}

void srv_lru_resize(srv_lru *l, srv_lru_entry *e, size_t bytes)
{
    pthread_mutex_lock(&l->lock);
    l->bytes = l->bytes - e->bytes + bytes;
    e->bytes = bytes;
    pthread_mutex_unlock(&l->lock);
}

/* Evict unpinned entries, oldest first, while over budget; drop failed builds. Lock held. */
static void trim(srv_lru *l)
{
    for (;;) {
        srv_lru_entry **victim = NULL;
        for (srv_lru_entry **p = &l->head; *p; p = &(*p)->next) {
            srv_lru_entry *e = *p;
            if (e->refs)
                continue;
            if (!e->value) { /* its build failed: nobody will use it */
                victim = p;
                break;
            }
            if (l->bytes > l->budget && (!victim || e->used < (*victim)->used))
                victim = p;
        }
        if (!victim)
            return;
        srv_lru_entry *e = *victim;
        *victim = e->next;
        drop(l, e);
    }
}

void srv_lru_release(srv_lru *l, srv_lru_entry *e)
{
    if (!e)
        return;
    pthread_mutex_lock(&l->lock);
    e->refs--;
    trim(l);
    pthread_mutex_unlock(&l->lock);
}

size_t srv_lru_bytes(srv_lru *l)
{
    pthread_mutex_lock(&l->lock);
    size_t b = l->bytes;
    pthread_mutex_unlock(&l->lock);
    return b;
}

size_t srv_lru_count(srv_lru *l)
{
    pthread_mutex_lock(&l->lock);
    size_t n = l->count;
    pthread_mutex_unlock(&l->lock);
    return n;
}
