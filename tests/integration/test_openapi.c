/*
 * api/openapi.json is kept true: every route of the routing table is documented with its
 * method and operationId and nothing else is; every problem type of api/problem.c is listed
 * with its status; every $ref resolves; the daemon serves the file byte for byte.
 */
#include <ctype.h>

#include "api_params.h"
#include "api_problem.h"
#include "api_routes.h"
#include "gmd.h"

static json_t *doc;
static unsigned char *text;
static size_t text_len;

static void test_load(void)
{
    text = gmt_read_file(GM_SOURCE_DIR "/api/openapi.json", &text_len);
    CHECK(text != NULL);
    json_error_t e;
    doc = text ? json_loadb((const char *)text, text_len, JSON_REJECT_DUPLICATES, &e) : NULL;
    CHECK_MSG(doc != NULL, "openapi.json: line %d: %s", e.line, e.text);
    const char *v = json_string_value(json_object_get(doc, "openapi"));
    CHECK(v && !strncmp(v, "3.1", 3));
}

static void test_routes_documented(void)
{
    size_t n;
    const api_route *r = api_routes(&n);
    json_t *paths = json_object_get(doc, "paths");
    for (size_t i = 0; i < n; i++) {
        char method[16];
        size_t k = 0;
        for (; r[i].method[k] && k + 1 < sizeof method; k++)
            method[k] = (char)tolower((unsigned char)r[i].method[k]);
        method[k] = 0;
        json_t *op = json_object_get(json_object_get(paths, r[i].pattern), method);
        CHECK_MSG(op != NULL, "%s %s is not in openapi.json", r[i].method, r[i].pattern);
        CHECK_STR_EQ(json_string_value(json_object_get(op, "operationId")), r[i].name);
        /* public routes say so */
        json_t *sec = json_object_get(op, "security");
        if (r[i].flags & API_ROUTE_PUBLIC)
            CHECK_MSG(sec && json_array_size(sec) == 1 &&
                          json_object_size(json_array_get(sec, 0)) == 0,
                      "%s must be documented without security", r[i].pattern);
    }
    /* and nothing is documented that the server does not route */
    const char *p;
    json_t *item;
    size_t ops = 0;
    json_object_foreach(paths, p, item)
    {
        const char *m;
        json_t *op;
        json_object_foreach(item, m, op)
        {
            ops++;
            int found = 0;
            for (size_t i = 0; i < n; i++)
                found |= !strcmp(r[i].pattern, p) && !strcasecmp(r[i].method, m);
            CHECK_MSG(found, "openapi.json documents %s %s, which is not routed", m, p);
        }
    }
    CHECK_EQ_INT(ops, n);
}

static void test_problem_types(void)
{
    json_t *types = json_object_get(doc, "x-problem-types");
    CHECK_EQ_INT(json_object_size(types), API_P_COUNT);
    for (int t = 0; t < API_P_COUNT; t++) {
        char uri[96];
        api_problem_uri((api_ptype)t, uri, sizeof uri);
        json_t *e = json_object_get(types, uri);
        CHECK_MSG(e != NULL, "%s is not listed", uri);
        CHECK_EQ_INT(json_integer_value(json_object_get(e, "status")),
                     api_problem_status((api_ptype)t));
    }
}

/* The Params schema lists exactly the members api/params_json.c renders, with the
 * engine's defaults (gm_params_init). */
static void test_params_schema(void)
{
    gm_params p;
    gm_params_init(&p);
    json_t *def = api_params_to_json(&p);
    json_t *props = json_object_get(
        json_object_get(json_object_get(json_object_get(doc, "components"), "schemas"), "Params"),
        "properties");
    CHECK_EQ_INT(json_object_size(props), json_object_size(def));
    const char *k;
    json_t *v;
    json_object_foreach(def, k, v)
    {
        json_t *sch = json_object_get(props, k);
        CHECK_MSG(sch != NULL, "params.%s is not in the Params schema", k);
        json_t *d = json_object_get(sch, "default");
        CHECK_MSG(d != NULL, "params.%s has no default in the schema", k);
        /* numbers compare by value: 1 and 1.0 are the same default */
        int same = d && (json_is_number(d) && json_is_number(v)
                             ? json_number_value(d) == json_number_value(v)
                             : json_equal(d, v));
        char *a = json_dumps(v, JSON_ENCODE_ANY), *b = d ? json_dumps(d, JSON_ENCODE_ANY) : NULL;
        CHECK_MSG(same, "params.%s: the engine's default is %s, the schema says %s", k, a,
                  b ? b : "nothing");
        free(a);
        free(b);
    }
    json_decref(def);
}

static int refs_ok(json_t *v)
{
    int ok = 1;
    if (json_is_object(v)) {
        const char *k;
        json_t *x;
        json_object_foreach(v, k, x)
        {
            if (!strcmp(k, "$ref") && json_is_string(x)) {
                const char *ref = json_string_value(x);
                char buf[256];
                snprintf(buf, sizeof buf, "%s", ref + (ref[0] == '#' ? 1 : 0));
                json_t *at = doc;
                for (char *save = NULL, *seg = strtok_r(buf, "/", &save); seg && at;
                     seg = strtok_r(NULL, "/", &save))
                    at = json_object_get(at, seg);
                if (!at) {
                    fprintf(stderr, "unresolved $ref %s\n", ref);
                    ok = 0;
                }
            } else {
                ok &= refs_ok(x);
            }
        }
    } else if (json_is_array(v)) {
        size_t i;
        json_t *x;
        json_array_foreach(v, i, x) ok &= refs_ok(x);
    }
    return ok;
}

static void test_refs_resolve(void)
{
    CHECK(refs_ok(doc));
}

static void test_served(void)
{
    gmd d;
    memset(&d, 0, sizeof d);
    gmd_fresh_dir(&d, "openapi");
    CHECK(gmd_start(&d, NULL) == 0);
    gmd_resp r;
    gmd_request(&d, "GET", "/v1/openapi.json", NULL, 0, &r);
    CHECK_EQ_INT(r.status, 200);
    CHECK(r.len == text_len && text && !memcmp(r.body, text, text_len));
    gmd_resp_free(&r);
    CHECK_EQ_INT(gmd_stop(&d), 0);
    json_decref(doc);
    free(text);
}

GMT_MAIN(GMT_CASE(test_load), GMT_CASE(test_routes_documented), GMT_CASE(test_problem_types),
         GMT_CASE(test_params_schema), GMT_CASE(test_refs_resolve), GMT_CASE(test_served))
