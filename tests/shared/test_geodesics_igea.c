/*
 * Geodesic distances on a real scan (SPEC section 2, step 2): igea_33k from the shared
 * data, with four of the constraint vertices of igea_33k-512x512-k26.json. The reference is
 * fast marching on the same polyhedral surface after two rounds of 1:4 midpoint
 * subdivision (16× the triangles): every new vertex is flat, so there the tracked sources
 * unfold exactly. It is not exact: round the original vertices of curved regions fast
 * marching can still cut corners (a few px on a strongly bumped sheet, see
 * test_geodesics_grid), so the bounds compare methods more than they measure error. CGAL's heat
 * method is at 1.44 % mean against exact distances on this mesh (0.92 % with an intrinsic Delaunay
 * triangulation).
 */
#include <geomask/geodesics.h>
#include <geomask/geomask.h>
#include <geomask/mesh.h>

#include "harness.h"
#include "reference.h"

static float *distances(const gm_mesh *m, gm_geodesic_method method, const gm_geosource *src,
                        size_t k)
{
    gm_error err;
    float *d = gmt_mesh_distances(m, method, src, k, &err);
    CHECK_MSG(d != NULL, "distances: %s", err.msg);
    return d;
}

static void test_igea_against_subdivision(void)
{
    const char *path = gmt_shared("meshes/igea_33k.obj");
    if (!path)
        GMT_SKIP("igea_33k.obj not in the shared data");
    size_t size;
    unsigned char *data = gmt_read_file(path, &size);
    gm_mesh *m = NULL;
    gm_error err;
    gm_status st = data ? gm_mesh_parse(data, size, NULL, &m, &err) : GM_E_PARSE;
    free(data);
    if (st == GM_E_UNSUPPORTED)
        GMT_SKIP("mesh parsing is not built");
    CHECK_OK(st, &err);
    if (!m)
        return;
    /* four of the k = 26 constraint vertices, spread over the face */
    const gm_geosource src[4] = {
        {.vertex = 13259}, {.vertex = 32922}, {.vertex = 22002}, {.vertex = 9324}};
    size_t n = gm_mesh_vertex_count(m);
    gm_mesh *fine = gmt_subdivide(m, 2);
    CHECK(fine != NULL);
    size_t nf = gm_mesh_vertex_count(fine);
    float *ref = distances(fine, GM_GEODESICS_FMM, src, 4);
    /* exclude each source's 1-ring, as for the other figures */
    uint8_t *ring = calloc(4 * n, 1);
    const uint32_t *tri = gm_mesh_triangles(m);
    for (size_t t = 0; t < gm_mesh_triangle_count(m); t++)
        for (int k = 0; k < 4; k++)
            for (int c = 0; c < 3; c++)
                if (tri[3 * t + c] == (uint32_t)src[k].vertex)
                    for (int e = 0; e < 3; e++)
                        ring[k * n + tri[3 * t + e]] = 1;
    double bound[2]; /* mean relative error by method */
    bound[GM_GEODESICS_HEAT] = 0.012;
    bound[GM_GEODESICS_FMM] = 0.006;
    for (int method = 0; method < 2; method++) {
        float *d = distances(m, (gm_geodesic_method)method, src, 4);
        double sum = 0.0;
        long cnt = 0;
        for (int k = 0; k < 4; k++)
            for (size_t v = 0; v < n; v++) {
                double r = ref[k * nf + v];
                CHECK(isfinite(d[k * n + v]));
                if (ring[k * n + v] || !(r > 0.0))
                    continue;
                sum += fabs(d[k * n + v] - r) / r;
                cnt++;
            }
        fprintf(stderr, "  igea_33k %s: mean relative error %.3f %% against the subdivision\n",
                gm_geodesic_method_name((gm_geodesic_method)method), 100.0 * sum / (double)cnt);
        CHECK_MSG(sum / (double)cnt <= bound[method], "mean %g", sum / (double)cnt);
        free(d);
    }
    free(ring);
    free(ref);
    gm_mesh_free(fine);
    gm_mesh_free(m);
}

GMT_MAIN(GMT_CASE(test_igea_against_subdivision))
