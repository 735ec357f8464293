/*
 * The moved pins of bench_table1's interactive rows: one constraint moved to a neighbouring
 * vertex and 1 px over (the move), and a walk of such moves to vertices no job has
 * used, each pixel placed where the constraints put the vertex.
 */
#ifndef GM_BENCH_WALK_H
#define GM_BENCH_WALK_H

#include <stddef.h>

#include <geomask/constraints.h>
#include <geomask/mesh.h>

/* Constraint 0 moved to a neighbouring vertex no constraint uses, its pixel 1 px over in x. */
void bench_move_pin(const gm_mesh *mesh, gm_constraint *con, size_t k);

/* walk[0 .. n] (n + 1 sets of k; n < 64): walk[0] = con, walk[1] bench_move_pin's, then each
 * moved on from the one before (walk.c says how). */
void bench_pin_walk(const gm_mesh *mesh, const gm_constraint *con, size_t k, int n,
                    gm_constraint *walk);

#endif
