/*
 * Geodesic distances on a triangulated surface (SPEC section 2, step 2): a polygon mesh
 * (triangulated internally) or the W × H grid of 3D node positions from a deformation
 * (two triangles per cell). k sources in, k distance fields out (one float per vertex or
 * node per source); points not reachable from a source get +INFINITY, never 0.
 *
 * Methods (parameter `geodesics` of SPEC section 1):
 *   heat  the heat method (Crane, Weischedel & Wardetzky 2013): cotan Laplacian and lumped
 *         mass (on meshes, of the intrinsic Delaunay triangulation), factorizations made
 *         once per surface and reused for every source (two solves per source, three on
 *         surfaces with a boundary, all sources of a call solved together);
 *   fmm   fast marching on the triangulation with a tracked, unfolded virtual source per
 *         vertex (exact on flat and developable surfaces) and unfolding of obtuse
 *         triangles, one front per source, sources spread over the available cores.
 * Measured (bench/bench_geodesics.c, the accuracy tests): fmm is the more accurate on every
 * case (igea_33k 0.3 % mean error against exact polyhedral distances, heat 1.0 %; flat and
 * bent grids exact, heat 0.07 % and up to 3–8 px near borders) and the faster on this
 * machine, with a tenth of the memory; it is the recommended default.
 *
 * A gm_geosurface holds the per-surface state (triangulation, operators, factorizations)
 * and may be kept and reused across jobs: preparing it is the expensive part. After
 * gm_geosurface_prepare, gm_geodesics_compute only reads it, so several threads may compute
 * on one surface at once.
 */
#ifndef GM_GEODESICS_H
#define GM_GEODESICS_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "progress.h"
#include "sink.h"
#include "status.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gm_geodesic_method {
    GM_GEODESICS_FMM = 0, /* the default: measured more accurate and faster (see above) */
    GM_GEODESICS_HEAT = 1
} gm_geodesic_method;

/* "heat" / "fmm". */
const char *gm_geodesic_method_name(gm_geodesic_method m);
/* Parse a name; returns 0 on success, -1 for an unknown name. */
int gm_geodesic_method_parse(const char *name, gm_geodesic_method *out);

/* Parameters; zero-initialised means the defaults (method fmm, enum value 0). They are part
 * of a cached field's key (threads excepted; fmm ignores heat_time). */
typedef struct gm_geodesic_params {
    gm_geodesic_method method;
    double heat_time; /* heat method: t = heat_time · h², h = mean length of the unique
                         edges; 0 = the default of the surface kind: 1 on meshes (the
                         paper's t), 8 on grids (removes the lattice anisotropy). t is
                         raised when the surface is too large for u to stay in the double
                         range (geodesics_heat.c) */
    int threads;      /* worker threads for a call; 0 = online cores */
} gm_geodesic_params;

typedef struct gm_geosurface gm_geosurface;

/* A surface over a mesh's triangulation (the mesh is copied from; it need not outlive). */
gm_status gm_geosurface_from_mesh(const gm_mesh *mesh, const gm_geodesic_params *params,
                                  gm_geosurface **out, gm_error *err);

/* A surface over a width × height grid of node positions (3 doubles per node, node
 * j·width + i; copied; width, height >= 2, finite coordinates), two triangles per cell
 * split by the diagonal from node (i, j) to (i + 1, j + 1). */
gm_status gm_geosurface_from_grid(int64_t width, int64_t height, const double *xyz,
                                  const gm_geodesic_params *params, gm_geosurface **out,
                                  gm_error *err);

void gm_geosurface_free(gm_geosurface *s);

/* Vertices (mesh) or nodes (grid): the length of one distance field. */
size_t gm_geosurface_point_count(const gm_geosurface *s);
/* Bytes held (for caches bounded in bytes). */
size_t gm_geosurface_bytes(const gm_geosurface *s);

/* Do the per-surface precomputation now (factorizations for heat; little for fmm). Called
 * implicitly by the first gm_geodesics_compute otherwise. Reports on `stage`. */
gm_status gm_geosurface_prepare(gm_geosurface *s, gm_stage stage, const gm_progress *progress,
                                gm_error *err);

/* A source: a vertex (mesh surfaces) or a pixel position (grid surfaces; fractional, SPEC
 * section 1 pixel coordinates in [0, W] × [0, H], node (i, j) at (i + 0.5, j + 0.5); the
 * distance is measured from that point of the triangulated surface, a position outside the
 * node rectangle (within half a pixel of the image border) being clamped onto it). */
typedef struct gm_geosource {
    int64_t vertex; /* mesh surfaces */
    double x, y;    /* grid surfaces */
} gm_geosource;

/*
 * Distances from each of `k` sources to every point: out[s · n + p] for source s and point
 * p (n = gm_geosurface_point_count); +INFINITY where a source cannot reach (another
 * component, a vertex in no face). Prepares the surface first when needed (then it is not
 * thread-safe). Reports on `stage` from the calling thread only. GM_E_INVALID_ARG for a
 * source out of range (element = source index), GM_E_CANCELED, GM_E_NOMEM, GM_E_SOLVER.
 */
gm_status gm_geodesics_compute(gm_geosurface *s, const gm_geosource *sources, size_t k, float *out,
                               gm_stage stage, const gm_progress *progress, gm_error *err);

/* ---- serialized distance fields (the service's per-mesh cache) ---- */

/* The header of a serialized field. Files are: this header's fixed-size little-endian
 * encoding, then `count` float32 little-endian values. */
typedef struct gm_geofield_header {
    uint8_t mesh_digest[32];   /* gm_mesh_digest of the mesh */
    gm_geodesic_params params; /* method and parameters (threads ignored) */
    int64_t source_vertex;
    uint64_t count; /* values that follow (the mesh's vertex count) */
} gm_geofield_header;

/* Encoded header size in bytes. */
size_t gm_geofield_header_size(void);

/* Write header + field through a sink. */
gm_status gm_geofield_write(const gm_geofield_header *h, const float *field, const gm_sink *sink,
                            gm_error *err);

/*
 * Decode a serialized field. `expect` gives the digest, params, source and count the
 * caller needs; a file that does not match any of them (or is truncated, or has a bad
 * magic/version) is GM_E_PARSE, so a stale or foreign file is never used. On GM_OK the
 * `count` values are copied to `field`.
 */
gm_status gm_geofield_read(const void *data, size_t size, const gm_geofield_header *expect,
                           float *field, gm_error *err);

/* A stable cache key "<digest hex>-<method>-<params hash>-<vertex>" (NUL-terminated) in
 * key[128], naming a field file. The parameters' hash (16 hex digits) also covers the
 * algorithm version, so a build whose numbers differ makes new keys. */
void gm_geofield_key(const gm_geofield_header *h, char key[128]);

#ifdef __cplusplus
}
#endif

#endif
