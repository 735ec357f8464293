/*
 * Output sinks: the engine writes artifacts through a callback and never opens files.
 * gm_membuf is a growable in-memory sink for callers who want bytes.
 */
#ifndef GM_SINK_H
#define GM_SINK_H

#include <stddef.h>

#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Write `size` bytes; return 0 on success, nonzero on failure (reported as GM_E_CALLBACK). */
typedef int gm_sink_write_fn(void *user, const void *data, size_t size);

typedef struct gm_sink {
    gm_sink_write_fn *write;
    void *user;
} gm_sink;

/* A growable byte buffer. Zero-initialise, use gm_membuf_sink, free with gm_membuf_free. */
typedef struct gm_membuf {
    unsigned char *data; /* owned; NULL until the first write */
    size_t size;         /* bytes written */
    size_t capacity;     /* bytes allocated */
} gm_membuf;

/* A sink that appends to `buf` (retained: buf must outlive the sink's use). */
gm_sink gm_membuf_sink(gm_membuf *buf);

/* Append bytes. Returns GM_OK or GM_E_NOMEM (buf unchanged). */
gm_status gm_membuf_append(gm_membuf *buf, const void *data, size_t size);

/* Free the buffer's memory and zero it. buf may be NULL. */
void gm_membuf_free(gm_membuf *buf);

#ifdef __cplusplus
}
#endif

#endif
