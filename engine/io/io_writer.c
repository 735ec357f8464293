/* The buffered sink writer shared by the artifact writers (io_internal.h). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "core/decimal.h"
#include "io/io_internal.h"

void gmi_writer_init(gmi_writer *w, const gm_sink *sink)
{
    w->sink = sink;
    w->used = 0;
    w->failed = 0;
}

void gmi_writer_flush(gmi_writer *w)
{
    if (w->used && !w->failed && w->sink->write(w->sink->user, w->buf, w->used) != 0)
        w->failed = 1;
    w->used = 0;
}

gm_status gmi_writer_finish(gmi_writer *w, gm_error *err)
{
    gmi_writer_flush(w);
    if (w->failed)
        return gmi_error(err, GM_E_CALLBACK, "the output sink reported a write failure");
    return GM_OK;
}

void gmi_write_str(gmi_writer *w, const char *s)
{
    gmi_write(w, s, strlen(s));
}

void gmi_writef(gmi_writer *w, const char *fmt, ...)
{
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n > 0)
        gmi_write(w, line, (size_t)n < sizeof line ? (size_t)n : sizeof line - 1);
}

void gmi_write_uint(gmi_writer *w, uint64_t v)
{
    char d[24];
    int n = 0;
    do {
        d[sizeof d - 1 - n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v);
    gmi_write(w, d + sizeof d - n, (size_t)n);
}

void gmi_write_g9(gmi_writer *w, double v)
{
    char s[40];
    int n = gmi_g9(v, s, sizeof s); /* '.' already, whatever the locale */
    if (n > 0)
        gmi_write(w, s, (size_t)n);
}

void gmi_write_exact(gmi_writer *w, double v)
{
    char s[40];
    int n = 0;
    /* strtod reads the same locale snprintf wrote, so the round trip is checked as is */
    for (int digits = 1; digits <= 17; digits++) {
        n = snprintf(s, sizeof s, "%.*g", digits, v);
        if (n <= 0 || (size_t)n >= sizeof s)
            return;
        if (!isfinite(v) || strtod(s, NULL) == v)
            break;
    }
    gmi_decimal_point_dot(s, n);
    gmi_write(w, s, (size_t)n);
}

void gmi_write_u32le(gmi_writer *w, uint32_t v)
{
    unsigned char b[4] = {(unsigned char)v, (unsigned char)(v >> 8), (unsigned char)(v >> 16),
                          (unsigned char)(v >> 24)};
    gmi_write(w, b, 4);
}

void gmi_write_f32le(gmi_writer *w, float v)
{
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    gmi_write_u32le(w, u);
}

int gmi_io_name_ok(const char *name)
{
    size_t n = name ? strlen(name) : 0;
    if (n == 0 || n > 255)
        return 0;
    for (size_t i = 0; i < n; i++)
        if ((unsigned char)name[i] <= 0x20 || name[i] == 0x7f)
            return 0;
    return 1;
}

gm_status gmi_io_check_uv(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                          gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh);
    for (size_t v = 0; uv && v < nv; v++)
        if ((!has_uv || has_uv[v]) && (!isfinite(uv[2 * v]) || !isfinite(uv[2 * v + 1])))
            return gmi_error_element(err, GM_E_INVALID_ARG, (long)v,
                                     "vertex %zu has non-finite texture coordinates", v);
    return GM_OK;
}

gm_status gmi_io_check_float_positions(const gm_mesh *mesh, gm_error *err)
{
    size_t nv = gm_mesh_vertex_count(mesh);
    const double *pos = gm_mesh_positions(mesh);
    for (size_t k = 0; k < 3 * nv; k++)
        if (!isfinite(pos[k]) || fabs(pos[k]) > (double)FLT_MAX)
            return gmi_error_element(err, GM_E_UNSUPPORTED, (long)(k / 3),
                                     "vertex %zu has a coordinate too large for a float", k / 3);
    return GM_OK;
}

int gmi_io_face_textured(const gm_mesh *mesh, const double *uv, const uint8_t *has_uv,
                         const uint8_t *face_textured, size_t f)
{
    if (!uv || (face_textured && !face_textured[f]))
        return 0;
    const uint32_t *off = gm_mesh_face_offsets(mesh), *idx = gm_mesh_face_indices(mesh);
    for (uint32_t k = off[f]; has_uv && k < off[f + 1]; k++)
        if (!has_uv[idx[k]])
            return 0;
    return 1;
}
