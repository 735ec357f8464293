/*
 * A scan as a point cloud: igea_33k's vertices without its faces (an OBJ of `v` lines
 * only, parsed like an upload), triangulated from tangent-plane Delaunay stars; the
 * distance fields from four of the k = 26 constraint vertices against the same fields on
 * the mesh, each method against itself: mean relative difference <= 1 % over the points
 * outside each source's 1-ring. Then the whole method on the cloud with the k = 26 file
 * (an orthographic view) and model auto: it takes the camera model as the mesh does (its
 * visibility test runs on the cloud's triangulation, so the far side stays untextured) and
 * textures the same share of the surface.
 */
#include <geomask/geodesics.h>
#include <geomask/geomask.h>
#include <geomask/mesh.h>
#include <geomask/pipeline.h>

#include "api_constraints.h"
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

typedef struct run_figures {
    gm_model model;
    double coverage;
    int64_t matched, without_uv;
} run_figures;

static run_figures run_auto(const gm_mesh *m, const gm_image *img, const gm_constraint *c, size_t k)
{
    run_figures f = {0};
    gm_job j;
    memset(&j, 0, sizeof j);
    j.mesh = m;
    j.image = img;
    j.constraints = c;
    j.k = k;
    gm_params_init(&j.params);
    gm_result *r = NULL;
    gm_error e;
    CHECK_OK(gm_pipeline_run(&j, NULL, &r, &e), &e);
    if (r) {
        const gm_result_info *in = gm_result_info_get(r);
        f.model = in->model;
        f.coverage = in->metrics.coverage;
        f.matched = in->matched;
        f.without_uv = in->without_uv;
    }
    gm_result_free(r);
    return f;
}

/* The OBJ text without its `f` records. */
static char *strip_faces(const unsigned char *data, size_t size, size_t *out_size)
{
    char *o = malloc(size + 1);
    size_t n = 0;
    for (size_t i = 0; i < size;) {
        size_t e = i;
        while (e < size && data[e] != '\n')
            e++;
        if (!(e - i >= 2 && data[i] == 'f' && data[i + 1] == ' ')) {
            memcpy(o + n, data + i, e - i);
            n += e - i;
            o[n++] = '\n';
        }
        i = e + 1;
    }
    *out_size = n;
    return o;
}

static void test_igea_cloud_against_mesh(void)
{
    const char *path = gmt_shared("meshes/igea_33k.obj");
    if (!path)
        GMT_SKIP("igea_33k.obj not in the shared data");
    size_t size, csize;
    unsigned char *data = gmt_read_file(path, &size);
    CHECK(data != NULL);
    if (!data)
        return;
    char *cloud_text = strip_faces(data, size, &csize);
    gm_mesh *m = NULL, *c = NULL;
    gm_error err;
    CHECK_OK(gm_mesh_parse(data, size, NULL, &m, &err), &err);
    CHECK_OK(gm_mesh_parse(cloud_text, csize, NULL, &c, &err), &err);
    free(data);
    free(cloud_text);
    if (!m || !c)
        return;
    CHECK(gm_mesh_is_cloud(c) && !gm_mesh_is_cloud(m));
    size_t n = gm_mesh_vertex_count(m);
    CHECK_EQ_INT(gm_mesh_vertex_count(c), n);
    gm_mesh_summary s;
    CHECK_OK(gm_mesh_summarize(c, &s, &err), &err);
    fprintf(stderr,
            "  igea_33k as a cloud: %lld triangles (mesh %zu), %lld boundary edges, %lld "
            "components, kNN components %lld, built in %.2f s\n",
            (long long)s.triangles, gm_mesh_triangle_count(m), (long long)s.boundary_edges,
            (long long)s.components, (long long)s.points.knn_components, s.points.seconds);
    CHECK(s.components == 1 && s.points.isolated == 0 && s.non_manifold_edges == 0);
    const gm_geosource src[4] = {
        {.vertex = 13259}, {.vertex = 32922}, {.vertex = 22002}, {.vertex = 9324}};
    uint8_t *ring = calloc(4 * n, 1);
    const uint32_t *tri = gm_mesh_triangles(m);
    for (size_t t = 0; t < gm_mesh_triangle_count(m); t++)
        for (int k = 0; k < 4; k++)
            for (int q = 0; q < 3; q++)
                if (tri[3 * t + q] == (uint32_t)src[k].vertex)
                    for (int e = 0; e < 3; e++)
                        ring[k * n + tri[3 * t + e]] = 1;
    for (int method = 0; method < 2; method++) {
        float *dm = distances(m, (gm_geodesic_method)method, src, 4);
        float *dc = distances(c, (gm_geodesic_method)method, src, 4);
        double sum = 0, mx = 0;
        long cnt = 0;
        for (size_t x = 0; x < 4 * n; x++) {
            CHECK(isfinite(dc[x]));
            if (ring[x] || !(dm[x] > 0))
                continue;
            double e = fabs((double)dc[x] - dm[x]) / dm[x];
            sum += e;
            mx = e > mx ? e : mx;
            cnt++;
        }
        fprintf(
            stderr, "  igea_33k cloud vs mesh, %s: mean relative difference %.3f %%, max %.2f %%\n",
            gm_geodesic_method_name((gm_geodesic_method)method), 100 * sum / (double)cnt, 100 * mx);
        CHECK_MSG(sum / (double)cnt <= 0.01, "mean %g", sum / (double)cnt);
        free(dm);
        free(dc);
    }
    free(ring);
    const char *cp = gmt_shared("constraints/igea_33k-512x512-k26.json");
    const char *ip = gmt_shared("images/astronaut.png");
    if (cp && ip) {
        gm_image *img = NULL;
        gm_constraint *cons = NULL;
        size_t k = 0;
        unsigned char *b = gmt_read_file(ip, &size);
        CHECK_OK(gm_image_decode(b, size, NULL, &img, &err), &err);
        free(b);
        b = gmt_read_file(cp, &size);
        CHECK_OK(api_constraints_parse((const char *)b, size, &cons, &k, &err), &err);
        free(b);
        if (img && cons) {
            run_figures fm = run_auto(m, img, cons, k), fc = run_auto(c, img, cons, k);
            fprintf(stderr,
                    "  igea_33k k=26, model auto: mesh %s, coverage %.4f, %lld matched; cloud "
                    "%s, coverage %.4f, %lld matched, %lld points without uv\n",
                    gm_model_name(fm.model), fm.coverage, (long long)fm.matched,
                    gm_model_name(fc.model), fc.coverage, (long long)fc.matched,
                    (long long)fc.without_uv);
            CHECK_EQ_INT(fc.model, GM_MODEL_CAMERA);
            CHECK_EQ_INT(fc.model, fm.model);
            CHECK_NEAR(fc.coverage, fm.coverage, 0.01);
            CHECK(fc.without_uv > (int64_t)n / 3); /* the far side */
        }
        gm_image_free(img);
        free(cons);
    }
    gm_mesh_free(c);
    gm_mesh_free(m);
}

GMT_MAIN(GMT_CASE(test_igea_cloud_against_mesh))
