/*
 * A cache of engine objects bounded in bytes, least recently used out first. Entries are
 * pinned while used (srv_lru_acquire / srv_lru_release) and never evicted while pinned;
 * an entry is built once, by the first user, under its own `build` lock, so two jobs
 * wanting the same object wait for one build instead of making two, while users of other
 * entries go on.
 *
 *   e = srv_lru_acquire(lru, key);
 *   pthread_mutex_lock(&e->build);
 *   if (!e->value) srv_lru_set(lru, e, make(), bytes);   // may fail: value stays NULL
 *   pthread_mutex_unlock(&e->build);
 *   ... use e->value ...
 *   srv_lru_release(lru, e);
 */
#ifndef GM_SRV_LRU_H
#define GM_SRV_LRU_H

#include <pthread.h>
#include <stddef.h>
#include <stdint.h>

typedef struct srv_lru srv_lru;

typedef struct srv_lru_entry {
    char key[160];
    void *value; /* NULL until built; written under `build` */
    size_t bytes;
    pthread_mutex_t build;
    int refs;      /* lru-private */
    uint64_t used; /* lru-private: tick of the last acquire */
    struct srv_lru_entry *next;
} srv_lru_entry;

typedef void srv_lru_free_fn(void *value);

srv_lru *srv_lru_create(size_t budget, srv_lru_free_fn *free_value);
/* Pre: no entry pinned. */
void srv_lru_destroy(srv_lru *l);

/* The pinned entry for key (new and empty when absent; NULL when out of memory).
 * *was_there = 1 when the entry existed with a value. */
srv_lru_entry *srv_lru_acquire(srv_lru *l, const char *key, int *was_there);
/* Record a built value and its size (call with e->build held). */
void srv_lru_set(srv_lru *l, srv_lru_entry *e, void *value, size_t bytes);
/* Update the size of a value that grew (e.g. a surface after its preparation). */
void srv_lru_resize(srv_lru *l, srv_lru_entry *e, size_t bytes);
void srv_lru_release(srv_lru *l, srv_lru_entry *e);

size_t srv_lru_bytes(srv_lru *l);
size_t srv_lru_count(srv_lru *l);

#endif
