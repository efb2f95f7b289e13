/*
 * linalg.h -- small dense linear algebra for the C model FMUs (row-major, n <= LA_MAX_N).
 */
#ifndef SMSI_LINALG_H
#define SMSI_LINALG_H

#define LA_MAX_N 24

/* LU factorisation with partial pivoting, in place: P a = L U (unit lower L).  piv[i] is the row
   swapped with row i at step i.  Returns 0, or -1 if a pivot is zero or not finite (singular). */
int la_lu_factor(int n, double *a, int *piv);

/* solve (P^T L U) X = B in place for the n x nrhs row-major right-hand side b */
void la_lu_solve(int n, const double *lu, const int *piv, double *b, int nrhs);

/* solve A X = B; a (n x n) is overwritten by its LU factors, b (n x nrhs) by X.  Returns 0 or -1. */
int la_solve(int n, double *a, double *b, int nrhs);

/* c = a b for n x n matrices; c may not alias a or b */
void la_matmul(int n, const double *a, const double *b, double *c);

/* 1-norm (maximum absolute column sum) */
double la_norm1(int n, const double *a);

/* Matrix exponential e = expm(a), n x n: scaling and squaring with the degree-13 Pade approximant
   (Higham 2005, as in scipy.linalg.expm), the Pade denominator solved by LU with partial pivoting.
   Returns 0, or -1 if n is out of range, a is not finite or the Pade denominator is singular. */
int la_expm(int n, const double *a, double *e);

#endif /* SMSI_LINALG_H */
