/*
 * Constraints: the validation rules of geomask/constraints.h, each with its message; the
 * JSON reader of api/ and its messages; and the corpus tests/data/bad/constraints_*.json,
 * every file of which must have an expectation below.
 */
#include <dirent.h>
#include <stdint.h>

#include <geomask/constraints.h>
#include <geomask/mesh.h>

#include "api_constraints.h"
#include "harness.h"

/* An n × n grid of quads in the plane plus one vertex on no face (index n²). */
static gm_mesh *grid_mesh(int n)
{
    size_t nv = (size_t)(n * n + 1), nf = (size_t)((n - 1) * (n - 1));
    double *pos = calloc(3 * nv, sizeof *pos);
    uint32_t *off = calloc(nf + 1, sizeof *off), *idx = calloc(4 * nf, sizeof *idx);
    for (int y = 0; y < n; y++)
        for (int x = 0; x < n; x++) {
            pos[3 * (y * n + x)] = x;
            pos[3 * (y * n + x) + 1] = y;
        }
    pos[3 * (nv - 1)] = -5.0;
    size_t f = 0;
    for (int y = 0; y + 1 < n; y++)
        for (int x = 0; x + 1 < n; x++, f++) {
            uint32_t v = (uint32_t)(y * n + x);
            idx[4 * f] = v;
            idx[4 * f + 1] = v + 1;
            idx[4 * f + 2] = v + 1 + (uint32_t)n;
            idx[4 * f + 3] = v + (uint32_t)n;
            off[f + 1] = (uint32_t)(4 * (f + 1));
        }
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(pos, nv, off, idx, nf, &m, &e), &e);
    free(pos);
    free(off);
    free(idx);
    return m;
}

#define N_OK 5
static const gm_constraint ok_set[N_OK] = {
    {0, 10.0, 20.0}, {12, 311.5, 140.0}, {60, 0.0, 512.0}, {120, 512.0, 0.0}, {33, 256.25, 99.75},
};

static gm_status validate(const gm_constraint *c, size_t k, gm_error *e)
{
    gm_mesh *m = grid_mesh(11);
    gm_status st = gm_constraints_validate(c, k, m, 512, 512, e);
    gm_mesh_free(m);
    return st;
}

static void test_valid_set_and_borders(void)
{
    gm_error e;
    CHECK_OK(validate(ok_set, N_OK, &e), &e);
    CHECK_EQ_INT(e.element, -1);
    CHECK_OK(validate(ok_set, 3, &e), &e);
}

static void test_each_rule_names_its_entry(void)
{
    gm_constraint c[8];
    gm_error e;
    memcpy(c, ok_set, sizeof ok_set);

    CHECK_EQ_INT(validate(c, 2, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "at least 3 constraints are needed, got 2");
    CHECK_EQ_INT(validate(c, 0, &e), GM_E_INVALID_ARG);

    c[4].vertex = 99999;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[4]: vertex 99999 out of range (mesh has 122 vertices)");
    CHECK_EQ_INT(e.element, 4);
    c[4].vertex = -1;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "vertex -1 out of range");
    c[4].vertex = 122;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "vertex 122 out of range");
    c[4].vertex = 121; /* the grid's loose vertex */
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[4]: vertex 121 belongs to no face");
    c[4] = ok_set[4];

    c[3].x = 600.0;
    c[3].y = 12.5;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[3]: pixel (600.0, 12.5) outside the 512 x 512 image");
    CHECK_EQ_INT(e.element, 3);
    c[3].x = -0.001;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "pixel (-0.001, 12.5) outside");
    c[3].x = 0.1;
    c[3].y = 512.0000001;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "pixel (0.1, 512.0000001) outside");
    c[3].y = NAN;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "constraints[3]: pixel");
    CHECK_CONTAINS(e.msg, "is not finite");
    c[3].y = INFINITY;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "is not finite");
    c[3] = ok_set[3];

    /* the first problem in input order is the one reported */
    c[1].vertex = 500;
    c[3].x = 900;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(e.element, 1);
    memcpy(c, ok_set, sizeof ok_set);

    c[3].vertex = c[1].vertex;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[1] and constraints[3] use the same vertex 12");
    CHECK_EQ_INT(e.element, 3);
    c[3] = ok_set[3];
    c[4].x = c[0].x;
    c[4].y = c[0].y;
    CHECK_EQ_INT(validate(c, N_OK, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[0] and constraints[4] use the same pixel (10.0, 20.0)");
    CHECK_EQ_INT(e.element, 4);
}

static void test_duplicates_report_the_earliest_pair(void)
{
    /* vertices v1 v2 v3 v2 v1 v2: pairs (1, 3), (0, 4), (1, 5): (1, 3) comes first */
    gm_constraint c[6];
    int64_t v[6] = {40, 41, 42, 41, 40, 41};
    for (int i = 0; i < 6; i++)
        c[i] = (gm_constraint){v[i], 10.0 + 30.0 * i, 20.0 + (i * i) % 7 * 11.0};
    gm_error e;
    CHECK_EQ_INT(validate(c, 6, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[1] and constraints[3] use the same vertex 41");

    /* a large set takes the allocating path; same answer */
    enum { K = 100 };
    gm_constraint big[K];
    for (int i = 0; i < K; i++)
        big[i] = (gm_constraint){i, 5.0 * (i % 10) + 1.0, 5.0 * (i / 10) + 1.0};
    CHECK_OK(validate(big, K, &e), &e);
    big[90].vertex = 70;
    big[95].vertex = 20;
    CHECK_EQ_INT(validate(big, K, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[70] and constraints[90] use the same vertex 70");
    big[90].vertex = 90;
    big[95].vertex = 95;
    big[99].x = big[98].x;
    big[99].y = big[98].y;
    CHECK_EQ_INT(validate(big, K, &e), GM_E_INVALID_ARG);
    CHECK_STR_EQ(e.msg, "constraints[98] and constraints[99] use the same pixel (41.0, 46.0)");
}

static void test_collinear_and_nearly_collinear(void)
{
    gm_constraint c[4] = {{0, 10, 10}, {1, 20, 20}, {2, 35.5, 35.5}, {3, 100, 100}};
    gm_error e;
    CHECK_EQ_INT(validate(c, 4, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "the constraint pixels are collinear");
    CHECK_EQ_INT(e.element, -1);

    /* (0,0) (100,0) (50,eps): singular value ratio ≈ 1.15 eps / 100 */
    gm_constraint t[3] = {{0, 0.0, 0.0}, {1, 100.0, 0.0}, {2, 50.0, 1e-5}};
    CHECK_EQ_INT(validate(t, 3, &e), GM_E_INVALID_ARG);
    CHECK_CONTAINS(e.msg, "collinear");
    t[2].y = 1e-3;
    CHECK_OK(validate(t, 3, &e), &e);

    /* far from the origin the same shape is judged the same */
    gm_mesh *m = grid_mesh(11);
    gm_constraint far[3] = {{0, 1e6, 1e6}, {1, 1e6 + 100.0, 1e6}, {2, 1e6 + 50.0, 1e6 + 1e-3}};
    CHECK_OK(gm_constraints_validate(far, 3, m, 2000000, 2000000, &e), &e);
    far[2].y = 1e6 + 1e-5;
    CHECK_EQ_INT(gm_constraints_validate(far, 3, m, 2000000, 2000000, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(gm_constraints_validate(ok_set, 3, NULL, 512, 512, &e), GM_E_INVALID_ARG);
    CHECK_EQ_INT(gm_constraints_validate(ok_set, 3, m, 0, 512, &e), GM_E_INVALID_ARG);
    gm_mesh_free(m);
}

static gm_mesh *fault_mesh;

static gm_status validate_big_body(void *ctx)
{
    return gm_constraints_validate(ctx, 100, fault_mesh, 512, 512, NULL);
}

static void test_validation_allocation(void)
{
    /* the usual small set allocates nothing; a large one fails cleanly */
    fault_mesh = grid_mesh(11);
    gm_constraint big[100];
    for (int i = 0; i < 100; i++)
        big[i] = (gm_constraint){i, 5.0 * (i % 10) + 1.0, 5.0 * (i / 10) + 1.0};
    gmt_fault_arm(1);
    gm_status small = gm_constraints_validate(ok_set, N_OK, fault_mesh, 512, 512, NULL);
    CHECK_EQ_INT(gmt_fault_disarm(), 0);
    CHECK_EQ_INT(small, GM_OK);
    CHECK_EQ_INT(gmt_fault_loop(validate_big_body, big, GM_OK), 1);
    gm_mesh_free(fault_mesh);
}

/* ---- JSON ---- */

static gm_status parse(const char *text, gm_constraint **c, size_t *k, gm_error *e)
{
    return api_constraints_parse(text, strlen(text), c, k, e);
}

static void test_json_valid(void)
{
    const char *text = "{\"constraints\": [{\"vertex\": 1207, \"pixel\": [311.5, 140.0]},\n"
                       " {\"pixel\": [0, 1e2], \"vertex\": 3.0},\n"
                       " {\"vertex\": 0, \"pixel\": [-2.25, 7]}]}";
    gm_constraint *c = NULL;
    size_t k = 0;
    gm_error e;
    CHECK_OK(parse(text, &c, &k, &e), &e);
    CHECK_EQ_INT(k, 3);
    if (c && k == 3) {
        CHECK_EQ_INT(c[0].vertex, 1207);
        CHECK(c[0].x == 311.5 && c[0].y == 140.0);
        CHECK_EQ_INT(c[1].vertex, 3);
        CHECK(c[1].x == 0.0 && c[1].y == 100.0);
        CHECK(c[2].x == -2.25 && c[2].y == 7.0); /* range checks are validation's */
    }
    free(c);
    /* not NUL-terminated: only len bytes are read */
    char buf[64];
    const char *t2 = "{\"constraints\":[{\"vertex\":1,\"pixel\":[1,2]}]}";
    size_t n = strlen(t2);
    memcpy(buf, t2, n);
    memset(buf + n, 'x', sizeof buf - n);
    CHECK_OK(api_constraints_parse(buf, n, &c, &k, &e), &e);
    CHECK_EQ_INT(k, 1);
    free(c);
}

static void test_json_errors(void)
{
    static const struct {
        const char *text;
        const char *message;
        long element, line;
    } cases[] = {
        {"{\"constraints\": [\n  {\"vertex\": 1,\n   \"pixel\": [1, 2]]}",
         "line 3 column 19: "
         "JSON syntax error: ",
         -1, 3},
        {"", "JSON syntax error", -1, 1},
        {"[1, 2]", "expected a JSON object {\"constraints\": [...]}, got an array of 2", -1, 0},
        {"{}", "missing member \"constraints\"", -1, 0},
        {"{\"constraints\": [], \"x\": 1}", "unknown member \"x\"", -1, 0},
        {"{\"constraints\": 3}", "constraints: expected an array of", -1, 0},
        {"{\"constraints\": []}", "constraints: the array is empty", -1, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": [1, 2]}, 5]}",
         "constraints[1]: expected an object", 1, 0},
        {"{\"constraints\": [{\"vertex\": 12.5, \"pixel\": [1, 2]}]}",
         "constraints[0].vertex: expected a non-negative integer, got 12.5", 0, 0},
        {"{\"constraints\": [{\"vertex\": -3, \"pixel\": [1, 2]}]}",
         "constraints[0].vertex: expected a non-negative integer, got -3", 0, 0},
        {"{\"constraints\": [{\"vertex\": true, \"pixel\": [1, 2]}]}", "got true", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1e300, \"pixel\": [1, 2]}]}", "got 1e+300", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": [1, 2, 3]}]}",
         "constraints[0].pixel: expected an array of two numbers, got an array of 3", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": {\"x\": 1}}]}",
         "constraints[0].pixel: expected an array of two numbers, got an object", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": [1, \"2\"]}]}",
         "constraints[0].pixel: expected an array of two numbers, element 1 is a string", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": [1, 2]}, {\"vertex\": 2}]}",
         "constraints[1]: missing member \"pixel\"", 1, 0},
        {"{\"constraints\": [{\"pixel\": [1, 2]}]}", "constraints[0]: missing member \"vertex\"", 0,
         0},
        {"{\"constraints\": [{\"vertex\": 1, \"pixel\": [1, 2], \"weight\": 2}]}",
         "constraints[0]: unknown member \"weight\"", 0, 0},
        {"{\"constraints\": [{\"vertex\": 1, \"vertex\": 2, \"pixel\": [1, 2]}]}",
         "duplicate object key", -1, 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        gm_constraint *c = (gm_constraint *)&c; /* must come back NULL */
        size_t k = 99;
        gm_error e;
        gm_status st = parse(cases[i].text, &c, &k, &e);
        CHECK_MSG(st == GM_E_PARSE, "case %zu: %s", i, gm_status_name(st));
        CHECK_CONTAINS(e.msg, cases[i].message);
        CHECK_MSG(e.element == cases[i].element, "case %zu: element %ld", i, e.element);
        CHECK_MSG(e.line == cases[i].line, "case %zu: line %ld", i, e.line);
        CHECK(c == NULL && k == 0);
    }
    gm_constraint *c;
    size_t k;
    gm_error e;
    CHECK_EQ_INT(api_constraints_parse(NULL, 0, &c, &k, &e), GM_E_PARSE);
}

static void test_json_entry_limit(void)
{
    size_t n = API_CONSTRAINTS_MAX + 1, cap = 64 + n * 40;
    char *text = malloc(cap), *p = text;
    p += sprintf(p, "{\"constraints\": [");
    for (size_t i = 0; i < n; i++)
        p += sprintf(p, "%s{\"vertex\": %zu, \"pixel\": [1, 2]}", i ? "," : "", i);
    sprintf(p, "]}");
    gm_constraint *c;
    size_t k;
    gm_error e;
    CHECK_EQ_INT(parse(text, &c, &k, &e), GM_E_LIMIT);
    CHECK_CONTAINS(e.msg, "10001 entries, over the limit of 10000");
    free(text);
}

/* ---- the corpus ---- */

static const struct {
    const char *file;
    gm_status status; /* GM_E_PARSE: parsing fails; GM_E_INVALID_ARG: validation fails */
    const char *message;
    long element;
} corpus[] = {
    {"syntax", GM_E_PARSE, "line 4 column 1: JSON syntax error: ", -1},
    {"truncated", GM_E_PARSE, "line 1 column 46: JSON syntax error: ", -1},
    {"not_json", GM_E_PARSE, "line 1 column 6: JSON syntax error: '[' or '{' expected", -1},
    {"duplicate_key", GM_E_PARSE, "duplicate object key", -1},
    {"top_array", GM_E_PARSE, "expected a JSON object", -1},
    {"missing", GM_E_PARSE, "unknown member \"constrains\"", -1},
    {"extra_member", GM_E_PARSE, "unknown member \"params\"", -1},
    {"not_array", GM_E_PARSE,
     "constraints: expected an array of {\"vertex\", \"pixel\"} "
     "objects, got an object",
     -1},
    {"empty", GM_E_PARSE, "constraints: the array is empty", -1},
    {"entry_not_object", GM_E_PARSE, "constraints[1]: expected an object", 1},
    {"unknown_field", GM_E_PARSE, "constraints[2]: unknown member \"pxl\"", 2},
    {"missing_pixel", GM_E_PARSE, "constraints[0]: missing member \"pixel\"", 0},
    {"vertex_fraction", GM_E_PARSE,
     "constraints[0].vertex: expected a non-negative integer, got 12.5", 0},
    {"vertex_negative", GM_E_PARSE,
     "constraints[1].vertex: expected a non-negative integer, got -4", 1},
    {"vertex_string", GM_E_PARSE,
     "constraints[0].vertex: expected a non-negative integer, got a string", 0},
    {"pixel_short", GM_E_PARSE, "constraints[3].pixel: expected an array of two numbers", 3},
    {"pixel_string", GM_E_PARSE,
     "constraints[0].pixel: expected an array of two numbers, got a string", 0},
    {"pixel_null", GM_E_PARSE,
     "constraints[0].pixel: expected an array of two numbers, "
     "element 1 is null",
     0},
    {"too_few", GM_E_INVALID_ARG, "at least 3 constraints are needed, got 2", -1},
    {"vertex_range", GM_E_INVALID_ARG,
     "constraints[4]: vertex 99999 out of range (mesh has 122 vertices)", 4},
    {"vertex_no_face", GM_E_INVALID_ARG, "constraints[1]: vertex 121 belongs to no face", 1},
    {"pixel_outside", GM_E_INVALID_ARG,
     "constraints[3]: pixel (600.0, 12.5) outside the 512 x 512 image", 3},
    {"dup_vertex", GM_E_INVALID_ARG, "constraints[2] and constraints[7] use the same vertex 120",
     7},
    {"dup_pixel", GM_E_INVALID_ARG,
     "constraints[1] and constraints[3] use the same pixel (311.5, 140.0)", 3},
    {"collinear", GM_E_INVALID_ARG, "the constraint pixels are collinear", -1},
};

static void test_bad_corpus(void)
{
    gm_mesh *m = grid_mesh(11);
    size_t n_corpus = sizeof corpus / sizeof corpus[0];
    for (size_t i = 0; i < n_corpus; i++) {
        char rel[128];
        snprintf(rel, sizeof rel, "bad/constraints_%s.json", corpus[i].file);
        size_t size;
        unsigned char *text = gmt_read_file(gmt_data(rel), &size);
        CHECK_MSG(text != NULL, "%s missing", rel);
        if (!text)
            continue;
        gm_constraint *c = NULL;
        size_t k = 0;
        gm_error e;
        gm_status st = api_constraints_parse((const char *)text, size, &c, &k, &e);
        if (st == GM_OK)
            st = gm_constraints_validate(c, k, m, 512, 512, &e);
        CHECK_MSG(st == corpus[i].status, "%s: %s: %s", rel, gm_status_name(st), e.msg);
        CHECK_CONTAINS(e.msg, corpus[i].message);
        CHECK_MSG(e.element == corpus[i].element, "%s: element %ld", rel, e.element);
        free(c);
        free(text);
    }
    /* every corpus file has an expectation */
    DIR *d = opendir(gmt_data("bad"));
    CHECK(d != NULL);
    struct dirent *ent;
    int files = 0;
    while (d && (ent = readdir(d))) {
        const char *name = ent->d_name;
        if (strncmp(name, "constraints_", 12) != 0)
            continue;
        files++;
        int known = 0;
        for (size_t i = 0; i < n_corpus; i++) {
            size_t len = strlen(corpus[i].file);
            known |= !strncmp(name + 12, corpus[i].file, len) && !strcmp(name + 12 + len, ".json");
        }
        CHECK_MSG(known, "tests/data/bad/%s has no expectation", name);
    }
    if (d)
        closedir(d);
    CHECK_EQ_INT(files, n_corpus);
    gm_mesh_free(m);
}

GMT_MAIN(GMT_CASE(test_valid_set_and_borders), GMT_CASE(test_each_rule_names_its_entry),
         GMT_CASE(test_duplicates_report_the_earliest_pair),
         GMT_CASE(test_collinear_and_nearly_collinear), GMT_CASE(test_validation_allocation),
         GMT_CASE(test_json_valid), GMT_CASE(test_json_errors), GMT_CASE(test_json_entry_limit),
         GMT_CASE(test_bad_corpus))
