/*
 * The shared meshes (../shared/data/meshes): each parses and its topology summary equals
 * the table of shared/data/README.md; the tristrips Igea decodes to igea.obj's triangles;
 * truncated prefixes of a few files are refused cleanly. Skips when the data is absent.
 */
#include <geomask/mesh.h>

#include "harness.h"

typedef struct row {
    const char *file;
    int64_t v, f, e, chi, b, genus;
    int64_t by_degree[7]; /* faces with 3, 4, 5, 6 ... corners */
} row;

/* shared/data/README.md, "Meshes" */
static const row table[] = {
    {"face.off", 1180, 2000, 3179, 1, 1, 0, {2000}},
    {"face_libigl.obj", 25905, 51712, 77616, 1, 1, 0, {51712}},
    {"camelhead.off", 11381, 22704, 34084, 1, 1, 0, {22704}},
    {"igea.obj", 134345, 268686, 403029, 2, 0, 0, {268686}},
    {"igea_tristrips.ply", 134345, 268686, 403029, 2, 0, 0, {268686}},
    {"igea_33k.obj", 33000, 65996, 98994, 2, 0, 0, {65996}},
    {"igea_33k_noisy.ply", 33000, 65996, 98994, 2, 0, 0, {65996}},
    {"eight.off", 3498, 7000, 10500, -2, 0, 2, {7000}},
    {"eight_hole.off", 765, 1530, 2298, -3, 1, 2, {1530}},
    {"3holes.off", 3596, 7200, 10800, -4, 0, 3, {7200}},
    {"fertility.off", 4494, 9000, 13500, -6, 0, 4, {9000}},
    {"kitten_genus1.off", 10000, 20000, 30000, 0, 0, 1, {20000}},
    {"spot_triangulated.obj", 2930, 5856, 8784, 2, 0, 0, {5856}},
    {"spot_quadrangulated.obj", 2930, 2928, 5856, 2, 0, 0, {0, 2928}},
    {"spot_control_mesh.obj", 188, 180, 366, 2, 0, 0, {4, 160, 16}},
    {"beast_polygons.obj", 32311, 32364, 64673, 2, 0, 0, {124, 32228, 10, 2}},
    {"horse_quad.obj", 2400, 2398, 4796, 2, 0, 0, {0, 2398}},
    {"quad_patch_disc.off", 1963, 1838, 3800, 1, 1, 0, {0, 1838}},
    {"halftunnel_quad.off", 831, 784, 1616, -1, 3, 0, {0, 784}},
    {"nefertiti_50k.obj", 49971, 99938, 149907, 2, 0, 0, {99938}},
    {"nefertiti_subdiv_200k.obj", 199878, 399752, 599628, 2, 0, 0, {399752}},
};

static gm_mesh *load_shared(const char *file, unsigned char **bytes, size_t *size)
{
    char rel[256];
    snprintf(rel, sizeof rel, "meshes/%s", file);
    const char *path = gmt_shared(rel);
    if (!path)
        return NULL;
    size_t n;
    unsigned char *d = gmt_read_file(path, &n);
    CHECK_MSG(d != NULL, "cannot read %s", path);
    if (!d)
        return NULL;
    gm_mesh *m = NULL;
    gm_error e;
    gm_status st = gm_mesh_parse(d, n, NULL, &m, &e);
    CHECK_MSG(st == GM_OK, "%s: %s: %s", file, gm_status_name(st), e.msg);
    if (bytes) {
        *bytes = d;
        *size = n;
    } else {
        free(d);
    }
    return m;
}

static void test_every_mesh_matches_the_table(void)
{
    if (!gmt_shared("meshes"))
        GMT_SKIP("shared data absent");
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        const row *r = &table[i];
        gm_mesh *m = load_shared(r->file, NULL, NULL);
        CHECK_MSG(m != NULL, "%s missing or unreadable", r->file);
        if (!m)
            continue;
        gm_mesh_summary s;
        gm_error e;
        CHECK_OK(gm_mesh_summarize(m, &s, &e), &e);
        const char *f = r->file;
        CHECK_MSG(s.vertices == r->v, "%s: V %lld", f, (long long)s.vertices);
        CHECK_MSG(s.faces == r->f, "%s: F %lld", f, (long long)s.faces);
        CHECK_MSG(s.edges == r->e, "%s: E %lld", f, (long long)s.edges);
        CHECK_MSG(s.euler == r->chi, "%s: chi %lld", f, (long long)s.euler);
        CHECK_MSG(s.boundary_loops == r->b, "%s: b %lld", f, (long long)s.boundary_loops);
        CHECK_MSG(s.genus == r->genus, "%s: genus %lld", f, (long long)s.genus);
        for (int d = 3; d < 10; d++)
            CHECK_MSG(s.faces_by_degree[d] == r->by_degree[d - 3], "%s: %d-gons %lld", f, d,
                      (long long)s.faces_by_degree[d]);
        CHECK_MSG(s.components == 1, "%s: %lld components", f, (long long)s.components);
        CHECK_MSG(s.non_manifold_edges == 0 && s.non_manifold_vertices == 0,
                  "%s: non-manifold %lld/%lld", f, (long long)s.non_manifold_edges,
                  (long long)s.non_manifold_vertices);
        CHECK_MSG(s.degenerate_faces == 0, "%s: %lld degenerate", f, (long long)s.degenerate_faces);
        CHECK_MSG(s.inconsistent_edges == 0, "%s: %lld inconsistent", f,
                  (long long)s.inconsistent_edges);
        CHECK_MSG(s.unreferenced_vertices == 0, "%s: %lld unreferenced", f,
                  (long long)s.unreferenced_vertices);
        CHECK(s.diagonal > 0 && s.mean_edge_length > 0 && s.mean_edge_length < s.diagonal);
        gm_mesh_free(m);
    }
}

static void test_tristrips_decode_to_igea_obj(void)
{
    if (!gmt_shared("meshes/igea_tristrips.ply") || !gmt_shared("meshes/igea.obj"))
        GMT_SKIP("shared data absent");
    gm_mesh *a = load_shared("igea_tristrips.ply", NULL, NULL);
    gm_mesh *b = load_shared("igea.obj", NULL, NULL);
    CHECK(a && b);
    if (a && b) {
        CHECK_EQ_INT(gm_mesh_face_count(a), 268686);
        CHECK_EQ_INT(gm_mesh_face_count(a), gm_mesh_face_count(b));
        CHECK_EQ_INT(gm_mesh_vertex_count(a), gm_mesh_vertex_count(b));
        size_t ni = gm_mesh_face_offsets(a)[gm_mesh_face_count(a)];
        CHECK_EQ_INT(ni, 3 * 268686);
        /* the same triangles, same corner order, same sequence */
        CHECK(ni == gm_mesh_face_offsets(b)[gm_mesh_face_count(b)] &&
              memcmp(gm_mesh_face_indices(a), gm_mesh_face_indices(b), ni * 4) == 0);
        /* igea.obj holds the floats in shortest round-trip text, except nine values of about
         * 1e-18 (on a 0.1-sized head) printed with fewer digits: equal as floats, or as near
         * to zero as makes no difference */
        const double *pa = gm_mesh_positions(a), *pb = gm_mesh_positions(b);
        size_t differ = 0, exact = 0;
        for (size_t k = 0; k < 3 * gm_mesh_vertex_count(a); k++) {
            exact += (float)pa[k] == (float)pb[k];
            differ += (float)pa[k] != (float)pb[k] && fabs(pa[k] - pb[k]) > 1e-15;
        }
        CHECK_EQ_INT(differ, 0);
        CHECK(exact + 16 > 3 * gm_mesh_vertex_count(a));
    }
    gm_mesh_free(a);
    gm_mesh_free(b);
}

/* Prefixes [from, to) of the file, each from an exactly sized copy. A text prefix may parse
 * (a cut inside the last index leaves a shorter valid one); a binary one never. */
static void prefixes(const char *file, size_t from, size_t to, int binary)
{
    unsigned char *d = NULL;
    size_t n = 0;
    gm_mesh *full = load_shared(file, &d, &n);
    CHECK_MSG(full != NULL, "%s did not parse", file);
    gm_mesh_free(full);
    if (!d)
        return;
    if (to > n)
        to = n;
    long parsed = 0;
    gmt_fault_arm(0);
    for (size_t len = from; len < to; len++) {
        unsigned char *cut = malloc(len ? len : 1);
        memcpy(cut, d, len);
        gm_mesh *m = NULL;
        gm_error e;
        gm_status st = gm_mesh_parse(cut, len, NULL, &m, &e);
        if (st == GM_OK)
            parsed++;
        else
            CHECK_MSG((st == GM_E_PARSE || st == GM_E_UNSUPPORTED) && e.msg[0] && !m,
                      "%s cut at %zu: %s", file, len, gm_status_name(st));
        gm_mesh_free(m);
        free(cut);
    }
    CHECK_MSG(gmt_fault_disarm() == 0, "%s: leaks", file);
    if (binary)
        CHECK_MSG(parsed == 0, "%s: %ld truncated prefixes parsed", file, parsed);
    free(d);
}

static void test_truncated_prefixes(void)
{
    if (!gmt_shared("meshes/eight_hole.off"))
        GMT_SKIP("shared data absent");
    prefixes("eight_hole.off", 0, SIZE_MAX, 0);
    prefixes("spot_control_mesh.obj", 0, SIZE_MAX, 0);
    prefixes("igea_33k_noisy.ply", 0, 8192, 1);
    prefixes("igea_33k_noisy.ply", 1254342 - 2048, 1254342, 1); /* inside the last faces */
    prefixes("camelhead.off", 0, 4096, 0);
}

GMT_MAIN(GMT_CASE(test_every_mesh_matches_the_table), GMT_CASE(test_tristrips_decode_to_igea_obj),
         GMT_CASE(test_truncated_prefixes))
