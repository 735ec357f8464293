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

gm_status api_params_from_json(const json_t *obj, gm_params *p, gm_error *err)
{
    if (!obj)
        return GM_OK;
    if (!json_is_object(obj))
        return fail(err, GM_E_PARSE, "params: expected an object, got %s", type_name(obj));
    const char *key;
    json_t *v;
    gm_status st = GM_OK;
    json_object_foreach((json_t *)obj, key, v)
    {
        if (!strcmp(key, "smoothness") || !strcmp(key, "geodesics") || !strcmp(key, "uv_fill")) {
            if (!json_is_string(v))
                return fail(err, GM_E_PARSE, "params.%s: expected a string, got %s", key,
                            type_name(v));
            const char *s = json_string_value(v);
            int bad;
            if (!strcmp(key, "smoothness"))
                bad = gm_smoothness_parse(s, &p->smoothness);
            else if (!strcmp(key, "geodesics"))
                bad = gm_geodesic_method_parse(s, &p->geodesics.method);
            else
                bad = gm_uv_fill_parse(s, &p->uv_fill);
            if (bad)
                return fail(err, GM_E_PARSE, "params.%s: unknown value \"%s\" (expected %s)", key,
                            s,
                            !strcmp(key, "smoothness")  ? "\"thin_plate\" or \"paper\""
                            : !strcmp(key, "geodesics") ? "\"heat\" or \"fmm\""
                                                        : "\"harmonic\" or \"none\"");
        } else if (!strcmp(key, "omega")) {
            st = number(key, v, &p->omega, err);
        } else if (!strcmp(key, "sigma")) {
            st = number(key, v, &p->sigma, err);
        } else if (!strcmp(key, "threshold")) {
            st = number(key, v, &p->threshold, err);
        } else if (!strcmp(key, "heat_time")) {
            st = number(key, v, &p->geodesics.heat_time, err);
        } else if (!strcmp(key, "mismatch_ratio")) {
            if (!json_is_array(v) || json_array_size(v) != 2 ||
                !json_is_number(json_array_get(v, 0)) || !json_is_number(json_array_get(v, 1)))
                return fail(err, GM_E_PARSE,
                            "params.mismatch_ratio: expected an array of two numbers");
            p->mismatch_ratio[0] = json_number_value(json_array_get(v, 0));
            p->mismatch_ratio[1] = json_number_value(json_array_get(v, 1));
        } else if (!strcmp(key, "folds")) {
            const char *o = json_is_string(v) ? json_string_value(v) : "";
            if (strcmp(o, "drop") && strcmp(o, "keep"))
                return fail(err, GM_E_PARSE, "params.folds: expected \"drop\" or \"keep\"");
            p->keep_folds = !strcmp(o, "keep");
        } else if (!strcmp(key, "outliers")) {
            const char *o = json_is_string(v) ? json_string_value(v) : "";
            if (strcmp(o, "drop") && strcmp(o, "keep"))
                return fail(err, GM_E_PARSE, "params.outliers: expected \"drop\" or \"keep\"");
            p->keep_outliers = !strcmp(o, "keep");
        } else if (!strcmp(key, "subpixel")) {
            if (!json_is_boolean(v))
                return fail(err, GM_E_PARSE, "params.subpixel: expected a boolean, got %s",
                            type_name(v));
            p->subpixel = json_is_true(v);
        } else if (!strcmp(key, "outputs")) {
            if (!json_is_array(v))
                return fail(err, GM_E_PARSE, "params.outputs: expected an array of names");
            unsigned mask = 0;
            size_t i;
            json_t *e;
            json_array_foreach(v, i, e)
            {
                unsigned bit;
                if (!json_is_string(e) || gm_output_parse(json_string_value(e), &bit))
                    return fail(err, GM_E_PARSE,
                                "params.outputs[%zu]: expected one of \"surface.ply\", "
                                "\"initial.ply\", \"textured.obj\", \"textured.ply\", "
                                "\"report.json\"",
                                i);
                mask |= bit;
            }
            p->outputs = mask | GM_OUTPUT_REPORT; /* the report is always written */
        } else if (!strcmp(key, "image_step")) {
            if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > 16)
                return fail(err, GM_E_PARSE,
                            "params.image_step: expected an integer 0 (automatic) .. 16");
            p->image_step = (int)json_integer_value(v);
        } else if (!strcmp(key, "threads")) {
            if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > 256)
                return fail(err, GM_E_PARSE, "params.threads: expected an integer 0..256");
            p->threads = (int)json_integer_value(v);
        } else {
            return fail(err, GM_E_PARSE, "params.%s: unknown parameter", key);
        }
        if (st != GM_OK)
            return st;
    }
    return gm_params_check(p, err);
}

json_t *api_params_to_json(const gm_params *p)
{
    json_t *outs = json_array();
    for (unsigned b = 1; b <= GM_OUTPUT_REPORT; b <<= 1)
        if (p->outputs & b)
            json_array_append_new(outs, json_string(gm_output_name(b)));
    return json_pack(
        "{s:s, s:f, s:f, s:f, s:[f,f], s:s, s:f, s:b, s:s, s:o, s:i, s:s, s:i, s:s}", "smoothness",
        gm_smoothness_name(p->smoothness), "omega", p->omega, "sigma", p->sigma, "threshold",
        p->threshold, "mismatch_ratio", p->mismatch_ratio[0], p->mismatch_ratio[1], "geodesics",
        gm_geodesic_method_name(p->geodesics.method), "heat_time", p->geodesics.heat_time,
        "subpixel", p->subpixel, "uv_fill", gm_uv_fill_name(p->uv_fill), "outputs", outs, "threads",
        p->threads, "outliers", p->keep_outliers ? "keep" : "drop", "image_step", p->image_step,
        "folds", p->keep_folds ? "keep" : "drop");
}
