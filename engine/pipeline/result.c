/* The result of a run: its arrays, accessors and warnings. */
#include <stdarg.h>
#include <stdio.h>

#include "pipeline/pipeline_internal.h"

void gm_result_free(gm_result *r)
{
    if (!r)
        return;
    gmi_free(r->initial);
    gmi_free(r->surface);
    gmi_free(r->pixels);
    gmi_free(r->uv);
    gmi_free(r->uvpx);
    gmi_free(r->uv_state);
    gmi_free(r->face_textured);
    gmi_free(r->hidden);
    gmi_free(r->pairs);
    gmi_free(r->ratio);
    gmi_free(r->outliers);
    for (size_t i = 0; i < r->info.n_warnings; i++)
        gmi_free(r->warnings[i]);
    gmi_free(r->warnings);
    gmi_kept_free(&r->kept);
    gm_membuf_free(&r->texture_png);
    gmi_free(r);
}

size_t gm_result_bytes(const gm_result *r)
{
    if (!r)
        return 0;
    const gm_result_info *in = &r->info;
    size_t nn = (size_t)in->pixels, nv = (size_t)in->vertices, k = r->kept.k;
    size_t b = sizeof *r + (r->initial ? 24 * nn : 0) + (r->surface ? 24 * nn : 0);
    /* pixels, uvpx, uv and the kept positions (2 doubles each), uv state */
    b += nv * (4 * 16 + 1) + (size_t)in->faces + (size_t)in->triangles;
    b += k * k * sizeof(double) + (k + r->kept.user_k) * (sizeof(gm_constraint) + sizeof(size_t));
    b += in->n_warnings * 160 + r->texture_png.size;
    return b;
}

const gm_result_info *gm_result_info_get(const gm_result *r)
{
    return &r->info;
}
const double *gm_result_surface(const gm_result *r)
{
    return r->surface;
}
const double *gm_result_initial(const gm_result *r)
{
    return r->initial;
}
const double *gm_result_pixels(const gm_result *r)
{
    return r->pixels;
}
const double *gm_result_uv(const gm_result *r)
{
    return r->uv;
}
const uint8_t *gm_result_uv_state(const gm_result *r)
{
    return r->uv_state;
}
const uint8_t *gm_result_face_textured(const gm_result *r)
{
    return r->face_textured;
}

void gmi_warn(gm_result *r, const char *fmt, ...)
{
    char buf[320];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (r->info.n_warnings == r->cap_warnings) {
        size_t cap = r->cap_warnings ? 2 * r->cap_warnings : 8;
        char **w = gmi_realloc(r->warnings, cap * sizeof *w);
        if (!w)
            return;
        r->warnings = w;
        r->cap_warnings = cap;
    }
    char *s = gmi_strdup(buf);
    if (!s)
        return;
    r->warnings[r->info.n_warnings++] = s;
    r->info.warnings = (const char *const *)r->warnings;
}
