/* The mesh object made from arrays: validation, repeated corners, triangulation, digest. */
#include <geomask/mesh.h>

#include "harness.h"

static double tri_area2(const double *p, const uint32_t *t, double n[3])
{
    const double *a = p + 3 * t[0], *b = p + 3 * t[1], *c = p + 3 * t[2];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double x[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    return x[0] * n[0] + x[1] * n[1] + x[2] * n[2];
}

static void test_quad_splits_along_shorter_diagonal(void)
{
    /* a rhombus: diagonal 1-3 is the short one */
    double p[] = {0, 0, 0, 2, -0.5, 0, 4, 0, 0, 2, 0.5, 0};
    uint32_t off[] = {0, 4}, idx[] = {0, 1, 2, 3};
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(p, 4, off, idx, 1, &m, &e), &e);
    CHECK_EQ_INT(gm_mesh_triangle_count(m), 2);
    const uint32_t *t = gm_mesh_triangles(m);
    uint32_t expect[] = {0, 1, 3, 1, 2, 3};
    CHECK(memcmp(t, expect, sizeof expect) == 0);
    gm_mesh_free(m);
}

static void test_nonconvex_polygon_ear_clipped_inside(void)
{
    /* an L-shaped hexagon (CCW in the xy-plane): a fan from vertex 0 would leave it */
    double p[] = {0, 0, 0, 2, 0, 0, 2, 1, 0, 1, 1, 0, 1, 2, 0, 0, 2, 0};
    uint32_t off[] = {0, 6}, idx[] = {0, 1, 2, 3, 4, 5};
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(p, 6, off, idx, 1, &m, &e), &e);
    CHECK_EQ_INT(gm_mesh_triangle_count(m), 4);
    double up[3] = {0, 0, 1}, total = 0;
    for (int k = 0; k < 4; k++) {
        double a = tri_area2(p, gm_mesh_triangles(m) + 3 * k, up);
        CHECK(a > 0); /* same orientation as the polygon, none inverted */
        total += a;
    }
    CHECK_NEAR(total, 2 * 3.0, 1e-12); /* the L has area 3 */
    gm_mesh_free(m);
}

static void test_repeated_corners_and_errors(void)
{
    double p[] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0};
    uint32_t off[] = {0, 4}, idx[] = {0, 1, 1, 2};
    gm_mesh *m = NULL;
    gm_error e;
    CHECK_OK(gm_mesh_create(p, 4, off, idx, 1, &m, &e), &e);
    CHECK_EQ_INT(gm_mesh_face_offsets(m)[1], 3);
    CHECK_EQ_INT(gm_mesh_triangle_count(m), 1);
    CHECK(!gm_mesh_vertex_in_face(m, 3));
    CHECK(gm_mesh_vertex_in_face(m, 2));
    gm_mesh_free(m);

    uint32_t idx2[] = {0, 1, 1, 0};
    CHECK_EQ_INT(gm_mesh_create(p, 4, off, idx2, 1, &m, &e), GM_E_PARSE);
    CHECK(m == NULL);
    CHECK_CONTAINS(e.msg, "fewer than 3 distinct");
    uint32_t idx3[] = {0, 1, 7, 2};
    CHECK_EQ_INT(gm_mesh_create(p, 4, off, idx3, 1, &m, &e), GM_E_PARSE);
    CHECK_CONTAINS(e.msg, "out of range");
    double bad[] = {0, 0, 0, 1, NAN, 0, 0, 1, 0, 1, 1, 0};
    CHECK_EQ_INT(gm_mesh_create(bad, 4, off, idx, 1, &m, &e), GM_E_PARSE);
    CHECK_EQ_INT(e.element, 1);
}

static void test_digest_depends_on_content(void)
{
    double p[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    uint32_t off[] = {0, 3}, idx[] = {0, 1, 2};
    gm_mesh *a = NULL, *b = NULL, *c = NULL;
    CHECK_OK(gm_mesh_create(p, 3, off, idx, 1, &a, NULL), NULL);
    CHECK_OK(gm_mesh_create(p, 3, off, idx, 1, &b, NULL), NULL);
    p[0] = 0.5;
    CHECK_OK(gm_mesh_create(p, 3, off, idx, 1, &c, NULL), NULL);
    CHECK(memcmp(gm_mesh_digest(a), gm_mesh_digest(b), 32) == 0);
    CHECK(memcmp(gm_mesh_digest(a), gm_mesh_digest(c), 32) != 0);
    gm_mesh_free(a);
    gm_mesh_free(b);
    gm_mesh_free(c);
}

static gm_status create_body(void *ctx)
{
    (void)ctx;
    double p[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 1.5, 0};
    uint32_t off[] = {0, 5}, idx[] = {0, 1, 2, 4, 3};
    gm_mesh *m = NULL;
    gm_status st = gm_mesh_create(p, 5, off, idx, 1, &m, NULL);
    gm_mesh_free(m);
    return st;
}

static void test_allocation_failures(void)
{
    CHECK(gmt_fault_loop(create_body, NULL, GM_OK) >= 4);
}

static void test_adjacency_is_sorted_unique_and_symmetric(void)
{
    /* a quad and two triangles sharing edges, one vertex repeated across faces */
    double p[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 2, 0, 0, 2, 1, 0, 9, 9, 9};
    uint32_t off[] = {0, 4, 7, 10}, idx[] = {0, 1, 2, 3, 1, 4, 2, 4, 5, 2};
    gm_mesh *m = NULL;
    CHECK_OK(gm_mesh_create(p, 7, off, idx, 3, &m, NULL), NULL);
    uint32_t *ao = NULL, *an = NULL;
    CHECK_OK(gm_mesh_adjacency(m, &ao, &an, NULL), NULL);
    const uint32_t expect_off[] = {0, 2, 5, 9, 11, 14, 16, 16};
    const uint32_t expect_nb[] = {1, 3, 0, 2, 4, 1, 3, 4, 5, 0, 2, 1, 2, 5, 2, 4};
    for (int v = 0; v <= 7; v++)
        CHECK_EQ_INT(ao[v], expect_off[v]);
    for (int q = 0; q < 16; q++)
        CHECK_EQ_INT(an[q], expect_nb[q]);
    for (uint32_t v = 0; v < 7; v++)
        for (uint32_t q = ao[v]; q < ao[v + 1]; q++) {
            CHECK(q == ao[v] || an[q - 1] < an[q]); /* sorted, unique */
            uint32_t u = an[q];
            int back = 0;
            for (uint32_t r = ao[u]; r < ao[u + 1]; r++)
                back |= an[r] == v;
            CHECK(back); /* symmetric */
        }
    CHECK_EQ_INT(ao[7] - ao[6], 0); /* the unreferenced vertex has no neighbours */
    gm_mesh_adjacency_free(ao, an);
    gm_mesh_free(m);
}

GMT_MAIN(GMT_CASE(test_adjacency_is_sorted_unique_and_symmetric),
         GMT_CASE(test_quad_splits_along_shorter_diagonal),
         GMT_CASE(test_nonconvex_polygon_ear_clipped_inside),
         GMT_CASE(test_repeated_corners_and_errors), GMT_CASE(test_digest_depends_on_content),
         GMT_CASE(test_allocation_failures))
