/*
 * A buffered writer over a gm_sink for the artifact writers (io_ply.c, io_obj.c,
 * io_gltf.c), and the checks they share: bytes
 * collect in a fixed buffer and reach the sink in large writes. The first sink failure
 * sticks; later writes are dropped and gmi_writer_finish reports GM_E_CALLBACK.
 */
#ifndef GM_IO_INTERNAL_H
#define GM_IO_INTERNAL_H

#include <stdint.h>
#include <string.h>

#include <geomask/mesh.h>
#include <geomask/sink.h>

#include "core/internal.h"

#define GMI_WRITER_BUF 16384

typedef struct gmi_writer {
    const gm_sink *sink;
    size_t used;
    int failed;
    unsigned char buf[GMI_WRITER_BUF];
} gmi_writer;

void gmi_writer_init(gmi_writer *w, const gm_sink *sink);
/* Hand the buffered bytes to the sink. */
void gmi_writer_flush(gmi_writer *w);
/* Flush; GM_OK, or GM_E_CALLBACK when the sink failed at any point. */
gm_status gmi_writer_finish(gmi_writer *w, gm_error *err);

static inline void gmi_write(gmi_writer *w, const void *data, size_t n)
{
    if (w->used + n > GMI_WRITER_BUF) {
        gmi_writer_flush(w);
        if (n > GMI_WRITER_BUF) {
            if (!w->failed && w->sink->write(w->sink->user, data, n) != 0)
                w->failed = 1;
            return;
        }
    }
    memcpy(w->buf + w->used, data, n);
    w->used += n;
}

void gmi_write_str(gmi_writer *w, const char *s);
/* printf-style text; only for integers and strings (numbers with a fraction go through
 * gmi_write_g, which is independent of the locale). */
void gmi_writef(gmi_writer *w, const char *fmt, ...) GMI_PRINTF(2, 3);
/* A decimal unsigned integer. */
void gmi_write_uint(gmi_writer *w, uint64_t v);
/* "%.9g" (enough digits to give back the same float), always with a '.' decimal point. */
void gmi_write_g9(gmi_writer *w, double v);
/* The shortest "%.Ng" (N = 1..17) that reads back as the same double, with a '.' decimal
 * point: for numbers a reader compares exactly (glTF accessor bounds). */
void gmi_write_exact(gmi_writer *w, double v);
void gmi_write_u32le(gmi_writer *w, uint32_t v);
void gmi_write_f32le(gmi_writer *w, float v);

/* Nonzero when name is usable in a header or .mtl line: 1 to 255 printable characters,
 * no blank (loaders split these lines on blanks). */
int gmi_io_name_ok(const char *name);

/* The texture coordinates a textured writer is given: those present (has_uv NULL: all)
 * must be finite (GM_E_INVALID_ARG naming the vertex). */
gm_status gmi_io_check_uv(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                          gm_error *err);
/* Every position fits a float (GM_E_UNSUPPORTED naming the vertex). */
gm_status gmi_io_check_float_positions(const gm_mesh *mesh, gm_error *err);
/* gm_write_textured_glb with the texture already encoded as PNG (png_size bytes, embedded
 * as they are): the pipeline encodes it once for texture.png and the glb (write.c). */
gm_status gmi_io_write_textured_glb_png(const gm_mesh *mesh, const double *uv,
                                        const uint8_t *has_uv, const uint8_t *face_textured,
                                        const void *png, size_t png_size, const gm_sink *sink,
                                        gm_error *err);
/* Nonzero when every corner of face f has uv (uv NULL: none has). */
int gmi_io_face_textured(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                         const uint8_t *face_textured, size_t f);

#endif
