/*
 * Constraint documents from JSON (api_constraints.h). Every message names the entry and
 * the field, as a user editing the file by hand would look for them: "constraints[3].pixel:
 * expected an array of two numbers, got a string".
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "api_constraints.h"

/* Reals up to 2^53 hold every integer exactly, so an integral real there is an integer. */
#define MAX_EXACT_INTEGER 9007199254740992.0

static gm_status fail(gm_error *err, gm_status st, long line, long element, const char *fmt, ...)
    __attribute__((format(printf, 5, 6)));

static gm_status fail(gm_error *err, gm_status st, long line, long element, const char *fmt, ...)
{
    if (!err)
        return st;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    err->line = line;
    err->element = element;
    return st;
}

/* "a string", "an array of 3", "12.5", "null": what was found instead, for messages. */
static const char *describe(const json_t *v, char buf[64])
{
    switch (json_typeof(v)) {
    case JSON_OBJECT:
        return "an object";
    case JSON_ARRAY:
        snprintf(buf, 64, "an array of %zu", json_array_size(v));
        return buf;
    case JSON_STRING:
        return "a string";
    case JSON_INTEGER:
        snprintf(buf, 64, "%" JSON_INTEGER_FORMAT, json_integer_value(v));
        return buf;
    case JSON_REAL:
        /* the shortest form that reads back, as the user wrote it */
        for (int digits = 1; digits <= 17; digits++) {
            snprintf(buf, 64, "%.*g", digits, json_real_value(v));
            if (strtod(buf, NULL) == json_real_value(v))
                break;
        }
        return buf;
    case JSON_TRUE:
        return "true";
    case JSON_FALSE:
        return "false";
    default:
        return "null";
    }
}

static gm_status parse_vertex(const json_t *v, size_t i, int64_t *out, gm_error *err)
{
    char buf[64];
    if (json_is_integer(v) && json_integer_value(v) >= 0) {
        *out = (int64_t)json_integer_value(v);
        return GM_OK;
    }
    /* 1207.0 is what many tools write for an integer held in a float */
    if (json_is_real(v)) {
        double d = json_real_value(v);
        if (d >= 0.0 && d <= MAX_EXACT_INTEGER && d == floor(d)) {
            *out = (int64_t)d;
            return GM_OK;
        }
    }
    return fail(err, GM_E_PARSE, 0, (long)i,
                "constraints[%zu].vertex: expected a non-negative integer, got %s", i,
                describe(v, buf));
}

static gm_status parse_pixel(const json_t *v, size_t i, double *x, double *y, gm_error *err)
{
    char buf[64];
    if (!json_is_array(v) || json_array_size(v) != 2)
        return fail(err, GM_E_PARSE, 0, (long)i,
                    "constraints[%zu].pixel: expected an array of two numbers, got %s", i,
                    describe(v, buf));
    for (size_t c = 0; c < 2; c++) {
        const json_t *e = json_array_get(v, c);
        if (!json_is_number(e))
            return fail(err, GM_E_PARSE, 0, (long)i,
                        "constraints[%zu].pixel: expected an array of two numbers, element %zu "
                        "is %s",
                        i, c, describe(e, buf));
    }
    *x = json_number_value(json_array_get(v, 0));
    *y = json_number_value(json_array_get(v, 1));
    return GM_OK;
}

static gm_status parse_entry(const json_t *e, size_t i, gm_constraint *c, gm_error *err)
{
    char buf[64];
    if (!json_is_object(e))
        return fail(err, GM_E_PARSE, 0, (long)i,
                    "constraints[%zu]: expected an object {\"vertex\": ..., \"pixel\": [x, y]}, "
                    "got %s",
                    i, describe(e, buf));
    const char *key;
    const json_t *value;
    json_object_foreach((json_t *)e, key, value)
    {
        if (strcmp(key, "vertex") != 0 && strcmp(key, "pixel") != 0)
            return fail(err, GM_E_PARSE, 0, (long)i,
                        "constraints[%zu]: unknown member \"%.60s\" (an entry has \"vertex\" "
                        "and \"pixel\")",
                        i, key);
    }
    const json_t *vertex = json_object_get(e, "vertex"), *pixel = json_object_get(e, "pixel");
    if (!vertex || !pixel)
        return fail(err, GM_E_PARSE, 0, (long)i, "constraints[%zu]: missing member \"%s\"", i,
                    vertex ? "pixel" : "vertex");
    gm_status st = parse_vertex(vertex, i, &c->vertex, err);
    if (st != GM_OK)
        return st;
    return parse_pixel(pixel, i, &c->x, &c->y, err);
}

/* The document's shape around the array: an object with exactly "constraints". */
static gm_status find_array(const json_t *root, const json_t **array, gm_error *err)
{
    char buf[64];
    if (!json_is_object(root))
        return fail(err, GM_E_PARSE, 0, -1,
                    "expected a JSON object {\"constraints\": [...]}, got %s", describe(root, buf));
    const char *key;
    const json_t *value;
    json_object_foreach((json_t *)root, key, value)
    {
        if (strcmp(key, "constraints") != 0)
            return fail(err, GM_E_PARSE, 0, -1,
                        "unknown member \"%.60s\" (a constraint document has only "
                        "\"constraints\")",
                        key);
    }
    const json_t *a = json_object_get(root, "constraints");
    if (!a)
        return fail(err, GM_E_PARSE, 0, -1, "missing member \"constraints\"");
    if (!json_is_array(a))
        return fail(err, GM_E_PARSE, 0, -1,
                    "constraints: expected an array of {\"vertex\", \"pixel\"} objects, got %s",
                    describe(a, buf));
    if (json_array_size(a) == 0)
        return fail(err, GM_E_PARSE, 0, -1, "constraints: the array is empty");
    if (json_array_size(a) > API_CONSTRAINTS_MAX)
        return fail(err, GM_E_LIMIT, 0, -1, "constraints: %zu entries, over the limit of %d",
                    json_array_size(a), API_CONSTRAINTS_MAX);
    *array = a;
    return GM_OK;
}

gm_status api_constraints_parse(const char *text, size_t len, gm_constraint **out, size_t *k,
                                gm_error *err)
{
    *out = NULL;
    *k = 0;
    gm_error_clear(err);
    if (!text && len)
        return fail(err, GM_E_INVALID_ARG, 0, -1, "constraint text is NULL");
    json_error_t jerr;
    json_t *root = json_loadb(text ? text : "", len, JSON_REJECT_DUPLICATES, &jerr);
    if (!root) {
        if (json_error_code(&jerr) == json_error_out_of_memory)
            return fail(err, GM_E_NOMEM, 0, -1, "out of memory (parsing constraints JSON)");
        if (jerr.line > 0)
            return fail(err, GM_E_PARSE, jerr.line, -1, "line %d column %d: JSON syntax error: %s",
                        jerr.line, jerr.column, jerr.text);
        return fail(err, GM_E_PARSE, 0, -1, "JSON syntax error: %s", jerr.text);
    }
    const json_t *array = NULL;
    gm_status st = find_array(root, &array, err);
    gm_constraint *c = NULL;
    size_t n = st == GM_OK ? json_array_size(array) : 0;
    if (st == GM_OK) {
        c = malloc(n * sizeof *c); /* n <= API_CONSTRAINTS_MAX: no overflow */
        if (!c)
            st = fail(err, GM_E_NOMEM, 0, -1, "out of memory (%zu constraints)", n);
    }
    for (size_t i = 0; st == GM_OK && i < n; i++)
        st = parse_entry(json_array_get(array, i), i, &c[i], err);
    json_decref(root);
    if (st != GM_OK) {
        free(c);
        return st;
    }
    *out = c;
    *k = n;
    return GM_OK;
}
