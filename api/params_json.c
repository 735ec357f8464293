/* Job parameters <-> JSON (SPEC section 1). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "api_params.h"

static const char *type_name(const json_t *v)
{
    switch (json_typeof(v)) {
    case JSON_OBJECT:
        return "an object";
    case JSON_ARRAY:
        return "an array";
    case JSON_STRING:
        return "a string";
    case JSON_INTEGER:
    case JSON_REAL:
        return "a number";
    case JSON_TRUE:
    case JSON_FALSE:
        return "a boolean";
    default:
        return "null";
    }
}

static gm_status fail(gm_error *err, gm_status st, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static gm_status fail(gm_error *err, gm_status st, const char *fmt, ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        err->line = 0;
        err->element = -1;
    }
    return st;
}

static gm_status number(const char *key, const json_t *v, double *out, gm_error *err)
{
    if (!json_is_number(v))
        return fail(err, GM_E_PARSE, "params.%s: expected a number, got %s", key, type_name(v));
    *out = json_number_value(v);
    return GM_OK;
}

/* The accepted names of params.outputs, for messages: every output bit's name
 * (gm_output_name, so a new artifact is listed without an edit here), then the companion
 * files gm_output_parse also takes. */
static void output_names(char *buf, size_t cap)
{
    static const char *const companions[] = {"textured.mtl", "texture.png"};
    size_t n = 0;
    buf[0] = 0;
    for (unsigned b = 1; b & GM_OUTPUT_ALL; b <<= 1) {
        const char *name = gm_output_name(b);
        if (name && n < cap)
            n += (size_t)snprintf(buf + n, cap - n, "%s\"%s\"", n ? ", " : "", name);
    }
    for (size_t i = 0; i < sizeof companions / sizeof *companions; i++) {
        unsigned bit;
        if (!gm_output_parse(companions[i], &bit) && n < cap)
            n += (size_t)snprintf(buf + n, cap - n, ", \"%s\"", companions[i]);
    }
}

/* Apply one member. `i` gets the failing index of an array member (else -1). */
static gm_status apply(const char *key, const json_t *v, gm_params *p, long *i, gm_error *err)
{
    *i = -1;
    if (!strcmp(key, "smoothness") || !strcmp(key, "geodesics") || !strcmp(key, "uv_fill") ||
        !strcmp(key, "model") || !strcmp(key, "uv_solve") || !strcmp(key, "solver")) {
        if (!json_is_string(v))
            return fail(err, GM_E_PARSE, "params.%s: expected a string, got %s", key, type_name(v));
        const char *s = json_string_value(v);
        int bad;
        if (!strcmp(key, "smoothness"))
            bad = gm_smoothness_parse(s, &p->smoothness);
        else if (!strcmp(key, "geodesics"))
            bad = gm_geodesic_method_parse(s, &p->geodesics.method);
        else if (!strcmp(key, "model"))
            bad = gm_model_parse(s, &p->model);
        else if (!strcmp(key, "uv_solve"))
            bad = gm_uv_solve_parse(s, &p->uv_solve);
        else if (!strcmp(key, "solver"))
            bad = gm_solver_parse(s, &p->solver);
        else
            bad = gm_uv_fill_parse(s, &p->uv_fill);
        if (bad)
            return fail(err, GM_E_PARSE, "params.%s: unknown value \"%s\" (expected %s)", key, s,
                        !strcmp(key, "smoothness")  ? "\"thin_plate\" or \"paper\""
                        : !strcmp(key, "geodesics") ? "\"heat\" or \"fmm\""
                        : !strcmp(key, "model")
                            ? "\"auto\", \"geodesic\", \"isometric\" or \"camera\""
                        : !strcmp(key, "uv_solve") ? "\"auto\", \"arap\", \"asap\" or \"none\""
                        : !strcmp(key, "solver")   ? "\"auto\", \"direct\" or \"multigrid\""
                                                   : "\"harmonic\" or \"none\"");
        return GM_OK;
    }
    if (!strcmp(key, "omega"))
        return number(key, v, &p->omega, err);
    if (!strcmp(key, "sigma"))
        return number(key, v, &p->sigma, err);
    if (!strcmp(key, "threshold"))
        return number(key, v, &p->threshold, err);
    if (!strcmp(key, "relief_amplitude"))
        return number(key, v, &p->relief_amplitude, err);
    if (!strcmp(key, "relief_scale"))
        return number(key, v, &p->relief_scale, err);
    if (!strcmp(key, "relief_subdivide")) {
        if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > 4)
            return fail(
                err, GM_E_PARSE,
                "params.relief_subdivide: expected an integer 0 (none) .. 4 (midpoint levels)");
        p->relief_subdivide = (int)json_integer_value(v);
        return GM_OK;
    }
    if (!strcmp(key, "heat_time"))
        return number(key, v, &p->geodesics.heat_time, err);
    if (!strcmp(key, "mismatch_ratio")) {
        if (!json_is_array(v) || json_array_size(v) != 2 || !json_is_number(json_array_get(v, 0)) ||
            !json_is_number(json_array_get(v, 1)))
            return fail(err, GM_E_PARSE, "params.mismatch_ratio: expected an array of two numbers");
        p->mismatch_ratio[0] = json_number_value(json_array_get(v, 0));
        p->mismatch_ratio[1] = json_number_value(json_array_get(v, 1));
        return GM_OK;
    }
    if (!strcmp(key, "folds") || !strcmp(key, "outliers")) {
        const char *o = json_is_string(v) ? json_string_value(v) : "";
        if (strcmp(o, "drop") && strcmp(o, "keep"))
            return fail(err, GM_E_PARSE, "params.%s: expected \"drop\" or \"keep\"", key);
        *(!strcmp(key, "folds") ? &p->keep_folds : &p->keep_outliers) = !strcmp(o, "keep");
        return GM_OK;
    }
    if (!strcmp(key, "subpixel") || !strcmp(key, "weld")) {
        if (!json_is_boolean(v))
            return fail(err, GM_E_PARSE, "params.%s: expected a boolean, got %s", key,
                        type_name(v));
        *(!strcmp(key, "weld") ? &p->weld : &p->subpixel) = json_is_true(v);
        return GM_OK;
    }
    if (!strcmp(key, "outputs")) {
        if (!json_is_array(v))
            return fail(err, GM_E_PARSE, "params.outputs: expected an array of names");
        unsigned mask = 0;
        size_t k;
        json_t *e;
        json_array_foreach(v, k, e)
        {
            unsigned bit;
            if (!json_is_string(e) || gm_output_parse(json_string_value(e), &bit)) {
                char names[256];
                output_names(names, sizeof names);
                *i = (long)k;
                return fail(err, GM_E_PARSE, "params.outputs[%zu]: expected one of %s", k, names);
            }
            mask |= bit;
        }
        p->outputs = mask | GM_OUTPUT_REPORT; /* the report is always written */
        return GM_OK;
    }
    if (!strcmp(key, "image_step")) {
        if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > 16)
            return fail(err, GM_E_PARSE,
                        "params.image_step: expected an integer 0 (automatic) .. 16");
        p->image_step = (int)json_integer_value(v);
        return GM_OK;
    }
    if (!strcmp(key, "grid_step")) {
        if (!json_is_integer(v) || json_integer_value(v) < 0 ||
            json_integer_value(v) > GM_GRID_STEP_MAX)
            return fail(err, GM_E_PARSE,
                        "params.grid_step: expected an integer 0 (automatic) .. 16");
        p->grid_step = (int)json_integer_value(v);
        return GM_OK;
    }
    if (!strcmp(key, "threads")) {
        if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > 256)
            return fail(err, GM_E_PARSE, "params.threads: expected an integer 0..256");
        p->threads = (int)json_integer_value(v);
        return GM_OK;
    }
    return fail(err, GM_E_PARSE, "params.%s: unknown parameter", key);
}

/* "/<key>[/<index>]" as a JSON pointer (RFC 6901: '~' is "~0", '/' is "~1"). */
static void pointer(char *where, size_t cap, const char *key, long index)
{
    size_t n = 0;
    if (n + 1 < cap)
        where[n++] = '/';
    for (const char *c = key; *c && n + 2 < cap; c++) {
        if (*c == '~' || *c == '/') {
            where[n++] = '~';
            where[n++] = *c == '~' ? '0' : '1';
        } else {
            where[n++] = *c;
        }
    }
    where[n] = 0;
    if (index >= 0 && n < cap)
        snprintf(where + n, cap - n, "/%ld", index);
}

gm_status api_params_each(const json_t *obj, gm_params *p, api_param_error_fn fn, void *user,
                          gm_error *err)
{
    if (!obj)
        return GM_OK;
    if (!json_is_object(obj)) {
        gm_status st = fail(err, GM_E_PARSE, "params: expected an object, got %s", type_name(obj));
        if (fn)
            fn(user, "", err ? err->msg : "params: expected an object");
        return st;
    }
    const gm_params base = *p;
    gm_status first = GM_OK;
    gm_error e1;
    const char *key;
    json_t *v;
    char where[160];
    /* every member on its own: a wrong type or name, then its range alone */
    json_object_foreach((json_t *)obj, key, v)
    {
        long index;
        gm_params one = base;
        gm_status st = apply(key, v, &one, &index, &e1);
        if (st == GM_OK) {
            apply(key, v, p, &index, &e1);
            st = gm_params_check(&one, &e1);
            index = -1;
        }
        if (st == GM_OK)
            continue;
        if (first == GM_OK) {
            first = st;
            if (err)
                *err = e1;
        }
        if (!fn)
            return first;
        pointer(where, sizeof where, key, index);
        fn(user, where, e1.msg);
    }
    if (first != GM_OK)
        return first;
    /* members fine one by one can still be wrong together (mismatch_ratio's order is one
     * member; today nothing else combines, but the check is the engine's to extend) */
    gm_status st = gm_params_check(p, &e1);
    if (st != GM_OK) {
        if (err)
            *err = e1;
        if (fn)
            fn(user, "", e1.msg);
    }
    return st;
}

typedef struct first_where {
    char *where;
    size_t cap;
    int set;
} first_where;

static void keep_first(void *user, const char *where, const char *msg)
{
    (void)msg;
    first_where *f = user;
    if (!f->set && f->where && f->cap)
        snprintf(f->where, f->cap, "%s", where);
    f->set = 1;
}

gm_status api_params_from_json(const json_t *obj, gm_params *p, char *where, size_t cap,
                               gm_error *err)
{
    if (where && cap)
        where[0] = 0;
    first_where f = {where, cap, 0};
    return api_params_each(obj, p, keep_first, &f, err);
}

json_t *api_params_to_json(const gm_params *p)
{
    json_t *outs = json_array();
    for (unsigned b = 1; b & GM_OUTPUT_ALL; b <<= 1)
        if (p->outputs & b)
            json_array_append_new(outs, json_string(gm_output_name(b)));
    json_t *o = json_pack(
        "{s:s, s:s, s:f, s:f, s:f, s:[f,f], s:s, s:f, s:b, s:s, s:o, s:i, s:s, s:i, s:s, s:s, "
        "s:s, s:b}",
        "smoothness", gm_smoothness_name(p->smoothness), "solver", gm_solver_name(p->solver),
        "omega", p->omega, "sigma", p->sigma, "threshold", p->threshold, "mismatch_ratio",
        p->mismatch_ratio[0], p->mismatch_ratio[1], "geodesics",
        gm_geodesic_method_name(p->geodesics.method), "heat_time", p->geodesics.heat_time,
        "subpixel", p->subpixel, "uv_fill", gm_uv_fill_name(p->uv_fill), "outputs", outs, "threads",
        p->threads, "outliers", p->keep_outliers ? "keep" : "drop", "image_step", p->image_step,
        "folds", p->keep_folds ? "keep" : "drop", "model", gm_model_name(p->model), "uv_solve",
        gm_uv_solve_name(p->uv_solve), "weld", p->weld);
    if (o) {
        json_object_set_new(o, "grid_step", json_integer(p->grid_step));
        json_object_set_new(o, "relief_amplitude", json_real(p->relief_amplitude));
        json_object_set_new(o, "relief_scale", json_real(p->relief_scale));
        json_object_set_new(o, "relief_subdivide", json_integer(p->relief_subdivide));
    }
    return o;
}
