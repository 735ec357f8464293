/*
 * Small dense linear algebra for the engine's fits (cameras, scales, rotations): n is at
 * most a few dozen, so plain O(n³) methods in doubles are the right tool.
 */
#ifndef GM_DENSE_H
#define GM_DENSE_H

#include <stddef.h>

/* Solve A x = b in place (A row-major n × n, destroyed; b becomes x) by Gaussian
 * elimination with partial pivoting. Returns 0, or -1 when a pivot is below
 * tol · max|A| (singular to working precision). */
int gmi_dense_solve(double *a, double *b, size_t n, double tol);

/* Eigen-decomposition of a symmetric n × n matrix (row-major, destroyed) by cyclic Jacobi
 * rotations: eigenvalues ascending in w, the matching unit eigenvectors as the columns of
 * v (row-major n × n). */
void gmi_dense_sym_eigen(double *a, size_t n, double *w, double *v);

/* The 2 × 2 rotation closest to [a b; c d] (the polar factor's rotation, det +1):
 * [co −si; si co]. */
void gmi_rotation2(double a, double b, double c, double d, double *co, double *si);

/* The median of v (n > 0; v is reordered), the mean of the two middle values when n is
 * even. */
double gmi_median(double *v, size_t n);

/* The q-th percentile (0..100, linear between order statistics as numpy does) of v (n > 0;
 * v is reordered: two order statistics by selection, O(n), not a sort). */
double gmi_percentile(double *v, size_t n, double q);

#endif
