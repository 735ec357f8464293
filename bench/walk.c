/* The moved-pin walk of bench_table1 (walk.h). */
#include "walk.h"

#include <math.h>
#include <string.h>

/* Constraint 0 moved to a neighbouring vertex and 1 px over in x: a vertex no constraint
 * uses and, when `avoid` is given, none of its n_avoid (the walk's earlier positions, so
 * that each move needs a distance field no earlier job computed, as a person dragging a pin
 * to new places would). */
static void move_pin_avoiding(const gm_mesh *mesh, gm_constraint *con, size_t k,
                              const int64_t *avoid, size_t n_avoid)
{
    const uint32_t *fo = gm_mesh_face_offsets(mesh), *fi = gm_mesh_face_indices(mesh);
    for (size_t f = 0; f < gm_mesh_face_count(mesh); f++)
        for (uint32_t c = fo[f]; c < fo[f + 1]; c++) {
            if (fi[c] != (uint32_t)con[0].vertex)
                continue;
            int64_t nb = fi[c + 1 < fo[f + 1] ? c + 1 : fo[f]];
            int used = 0;
            for (size_t q = 0; q < k; q++)
                used |= con[q].vertex == nb;
            for (size_t q = 0; q < n_avoid; q++)
                used |= avoid[q] == nb;
            if (!used) {
                con[0].vertex = nb;
                con[0].x += 1.0;
                return;
            }
        }
}

void bench_move_pin(const gm_mesh *mesh, gm_constraint *con, size_t k)
{
    move_pin_avoiding(mesh, con, k, NULL, 0);
}

/* The affine map from positions to pixels that fits the constraints best (least squares,
 * per image axis: u = a·p + b), out[0..3] for x and out[4..7] for y; 0 when singular. */
static int fit_affine(const gm_mesh *mesh, const gm_constraint *con, size_t k, double out[8])
{
    const double *pos = gm_mesh_positions(mesh);
    for (int axis = 0; axis < 2; axis++) {
        double m[4][5] = {{0}};
        for (size_t c = 0; c < k; c++) {
            const double *p = pos + 3 * (size_t)con[c].vertex;
            double r[4] = {p[0], p[1], p[2], 1.0}, t = axis ? con[c].y : con[c].x;
            for (int i = 0; i < 4; i++) {
                for (int j = 0; j < 4; j++)
                    m[i][j] += r[i] * r[j];
                m[i][4] += r[i] * t;
            }
        }
        for (int i = 0; i < 4; i++) { /* Gauss-Jordan, partial pivoting */
            int piv = i;
            for (int j = i + 1; j < 4; j++)
                if (fabs(m[j][i]) > fabs(m[piv][i]))
                    piv = j;
            if (!(fabs(m[piv][i]) > 1e-300))
                return 0;
            for (int c = 0; c < 5; c++) {
                double t = m[i][c];
                m[i][c] = m[piv][c];
                m[piv][c] = t;
            }
            for (int j = 0; j < 4; j++)
                if (j != i) {
                    double f = m[j][i] / m[i][i];
                    for (int c = i; c < 5; c++)
                        m[j][c] -= f * m[i][c];
                }
        }
        for (int i = 0; i < 4; i++)
            out[4 * axis + i] = m[i][4] / m[i][i];
    }
    return 1;
}

/* The moved-pin walk: walk[0] the first job's constraints, walk[1] bench_move_pin's (the issue's
 * move: a neighbouring vertex, 1 px over), then walk[i] constraint 0 moved on from
 * walk[i-1] to a vertex the walk has not visited, its pixel where the first job's
 * constraints put that vertex (their best affine map) and 1 px over in x, as a person would
 * place it: a pixel that drifted a pixel per move would leave the camera after a few (a
 * walk of six measured the geodesic model, 2.9 s). Without such a map, bench_move_pin's move. */
void bench_pin_walk(const gm_mesh *mesh, const gm_constraint *con, size_t k, int n,
                    gm_constraint *walk)
{
    int64_t seen[64];
    double a[8];
    int fitted = fit_affine(mesh, con, k, a);
    const double *pos = gm_mesh_positions(mesh);
    memcpy(walk, con, k * sizeof *walk);
    seen[0] = con[0].vertex;
    for (int i = 1; i <= n && i < 64; i++) {
        gm_constraint *w = walk + (size_t)i * k;
        memcpy(w, w - k, k * sizeof *w);
        move_pin_avoiding(mesh, w, k, seen, (size_t)i);
        seen[i] = w[0].vertex;
        if (fitted && i > 1) { /* walk[1] is bench_move_pin's, the in-process row's first move */
            const double *p = pos + 3 * (size_t)w[0].vertex;
            w[0].x = a[0] * p[0] + a[1] * p[1] + a[2] * p[2] + a[3] + 1.0;
            w[0].y = a[4] * p[0] + a[5] * p[1] + a[6] * p[2] + a[7];
        }
    }
}
