/* The mesh summary as JSON (api/api_mesh.h): fields, degree keys, warnings. */
#include <jansson.h>

#include <geomask/hash.h>
#include <geomask/mesh.h>

#include "api_mesh.h"
#include "harness.h"

static json_int_t int_of(const json_t *o, const char *key)
{
    const json_t *v = json_object_get(o, key);
    CHECK_MSG(json_is_integer(v), "%s is not an integer", key);
    return json_integer_value(v);
}

static void test_cube_json(void)
{
    size_t n;
    unsigned char *d = gmt_read_file(gmt_data("meshes/cube.off"), &n);
    CHECK(d != NULL);
    gm_mesh *m = NULL;
    gm_error e;
    if (d)
        CHECK_OK(gm_mesh_parse(d, n, NULL, &m, &e), &e);
    if (!m) {
        free(d);
        return;
    }
    gm_mesh_summary s;
    CHECK_OK(gm_mesh_summarize(m, &s, &e), &e);
    json_t *j = api_mesh_summary_json(m, &s);
    CHECK(j != NULL);
    if (j) {
        CHECK_STR_EQ(json_string_value(json_object_get(j, "format")), "off");
        CHECK_EQ_INT(int_of(j, "vertices"), 8);
        CHECK_EQ_INT(int_of(j, "faces"), 6);
        CHECK_EQ_INT(int_of(j, "triangles"), 12);
        CHECK_EQ_INT(int_of(j, "edges"), 12);
        CHECK_EQ_INT(int_of(j, "euler_characteristic"), 2);
        CHECK_EQ_INT(int_of(j, "genus"), 0);
        CHECK_EQ_INT(int_of(j, "boundary_loops"), 0);
        CHECK_EQ_INT(int_of(j, "components"), 1);
        const json_t *deg = json_object_get(j, "faces_by_degree");
        CHECK(json_object_size(deg) == 1 && int_of(deg, "4") == 6);
        const json_t *max = json_object_get(json_object_get(j, "bbox"), "max");
        CHECK(json_array_size(max) == 3 && json_real_value(json_array_get(max, 2)) == 1.0);
        CHECK_NEAR(json_real_value(json_object_get(j, "diagonal")), sqrt(3.0), 1e-15);
        CHECK_NEAR(json_real_value(json_object_get(j, "mean_edge_length")), 1.0, 1e-15);
        char hex[65];
        uint8_t dg[32];
        gm_sha256(d, n, dg);
        gm_sha256_hex(dg, hex);
        CHECK_STR_EQ(json_string_value(json_object_get(j, "sha256")), hex);
        CHECK(json_array_size(json_object_get(j, "warnings")) == 0);
        static const char *keys[] = {"boundary_edges",        "non_manifold_edges",
                                     "non_manifold_vertices", "inconsistent_edges",
                                     "unreferenced_vertices", "degenerate_faces"};
        for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++)
            CHECK_EQ_INT(int_of(j, keys[k]), 0);
    }
    json_decref(j);
    gm_mesh_free(m);
    free(d);
}

static int has_warning(const json_t *j, const char *needle)
{
    const json_t *w = json_object_get(j, "warnings");
    for (size_t i = 0; i < json_array_size(w); i++)
        if (strstr(json_string_value(json_array_get(w, i)), needle))
            return 1;
    return 0;
}

static void test_warnings_and_large_degrees(void)
{
    /* a 20-gon, a book of three triangles far away, two stray vertices, one collinear face,
     * two triangles running the same way over one edge */
    enum { N = 20 };
    double p[3 * (N + 11)];
    uint32_t idx[N + 3 * 6], off[8];
    for (int k = 0; k < N; k++) {
        p[3 * k] = cos(2 * 3.14159265358979 * k / N);
        p[3 * k + 1] = sin(2 * 3.14159265358979 * k / N), p[3 * k + 2] = 0;
        idx[k] = (uint32_t)k;
    }
    double extra[] = {10, 0, 0, 10, 0, 1, 11, 0, 0, 9, 0, 0, 10, 1, 0, /* book */
                      20, 0, 0, 21, 0, 0, 22, 0, 0,                    /* collinear */
                      30, 5, 0, 40, 0, 0, 50, 0, 3};                   /* apexes, a stray */
    memcpy(p + 3 * N, extra, sizeof extra);
    uint32_t faces[] = {20, 21, 22, 21, 20, 23, 20, 21, 24, 25, 26, 27, 20, 22, 30, 22, 30, 28};
    memcpy(idx + N, faces, sizeof faces);
    for (int f = 0; f <= 7; f++)
        off[f] = f == 0 ? 0 : (uint32_t)(N + 3 * (f - 1));
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(p, N + 11, off, idx, 7, &m, &e), &e);
    if (!m)
        return;
    gm_mesh_summary s;
    CHECK_OK(gm_mesh_summarize(m, &s, &e), &e);
    json_t *j = api_mesh_summary_json(m, &s);
    CHECK(j != NULL);
    if (j) {
        const json_t *deg = json_object_get(j, "faces_by_degree");
        CHECK_EQ_INT(int_of(deg, "20"), 1); /* past the summary's 16 bins, still exact */
        CHECK_EQ_INT(int_of(deg, "3"), 6);
        CHECK_EQ_INT(json_object_size(deg), 2);
        CHECK(has_warning(j, "1 unreferenced vertex"));
        CHECK(has_warning(j, "1 degenerate face"));
        CHECK(has_warning(j, "non-manifold edge"));
        CHECK(has_warning(j, "non-manifold vertices"));
        CHECK(has_warning(j, "3 connected components"));
        CHECK(has_warning(j, "inconsistently oriented edge"));
        CHECK_EQ_INT(int_of(j, "components"), 3);
        char *text = json_dumps(j, JSON_COMPACT);
        CHECK(text && strstr(text, "\"faces_by_degree\":{\"3\":6,\"20\":1}"));
        free(text);
    }
    json_decref(j);
    /* without the mesh: format and sha256 left out, large degrees binned */
    j = api_mesh_summary_json(NULL, &s);
    CHECK(j && !json_object_get(j, "sha256") && !json_object_get(j, "format"));
    CHECK(j && int_of(json_object_get(j, "faces_by_degree"), "16+") == 1);
    json_decref(j);
    gm_mesh_free(m);
}

GMT_MAIN(GMT_CASE(test_cube_json), GMT_CASE(test_warnings_and_large_degrees))
