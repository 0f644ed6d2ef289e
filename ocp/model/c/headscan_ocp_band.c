/* The banded linear algebra of the optimiser's interior point (ocp/methods/optimal/interior.py):
 * the Newton matrix H + A^T diag(sigma) A of a problem whose Hessian lies in a band of
 * half-width kd and whose rows each touch at most kd + 1 consecutive variables, and its
 * Cholesky solve. Not part of the embeddable library (libheadscan).
 *
 * Storage of a symmetric band matrix (n x n, half-width kd): row j of the lower triangle,
 * ab[(kd + 1) j + kd - (j - i)] = M[j][i] for j - kd <= i <= j (entries with i < 0 unused).
 * This is LAPACK's lower band storage transposed, so one row is contiguous. */
#include <math.h>
#include <stddef.h>

/* ab += sum_r sigma[r] a_r a_r^T, where row r of A has the kd + 1 values vals[(kd + 1) r ..]
 * on the columns start[r] .. start[r] + kd (each start in [0, n - kd - 1]). Returns 0, or -1
 * for a start outside that range. */
int headscan_ocp_band_add_rows(int n, int kd, int rows, const int *start, const double *vals,
                               const double *sigma, double *ab) {
    const int w = kd + 1;
    int r, a, b;
    for (r = 0; r < rows; ++r) {
        const double *v = vals + (size_t)w * r;
        const int s = start[r];
        if (s < 0 || s + kd > n - 1) return -1;
        if (sigma[r] == 0.0) continue;
        for (a = 0; a < w; ++a) {
            const double sa = sigma[r] * v[a];
            if (sa == 0.0) continue;
            for (b = 0; b <= a; ++b)  /* M[s + a][s + b], b <= a: the lower triangle */
                ab[(size_t)w * (s + a) + kd - (a - b)] += sa * v[b];
        }
    }
    return 0;
}

/* Factor the band matrix ab in place as L L^T (L in the same storage). Returns 0, or j + 1 if
 * the pivot of row j is not positive: the matrix is not positive definite (ab is then partly
 * overwritten). */
int headscan_ocp_band_factor(int n, int kd, double *ab) {
    const int w = kd + 1;
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double *Lj = ab + (size_t)w * j;
        const int first = j - kd < 0 ? 0 : j - kd;
        double d;
        for (i = first; i < j; ++i) {
            const double *Li = ab + (size_t)w * i;
            double sum = Lj[kd - (j - i)];
            for (k = first; k < i; ++k) sum -= Lj[kd - (j - k)] * Li[kd - (i - k)];
            Lj[kd - (j - i)] = sum / Li[kd];
        }
        d = Lj[kd];
        for (k = first; k < j; ++k) d -= Lj[kd - (j - k)] * Lj[kd - (j - k)];
        if (!(d > 0.0)) return j + 1;
        Lj[kd] = sqrt(d);
    }
    return 0;
}

/* Overwrite rhs (n) with the solution of L L^T x = rhs, L from headscan_ocp_band_factor. */
void headscan_ocp_band_backsolve(int n, int kd, const double *ab, double *rhs) {
    const int w = kd + 1;
    int j, k;
    for (j = 0; j < n; ++j) {  /* L y = rhs */
        const double *Lj = ab + (size_t)w * j;
        const int first = j - kd < 0 ? 0 : j - kd;
        double sum = rhs[j];
        for (k = first; k < j; ++k) sum -= Lj[kd - (j - k)] * rhs[k];
        rhs[j] = sum / Lj[kd];
    }
    for (j = n - 1; j >= 0; --j) {  /* L^T x = y */
        const int last = j + kd > n - 1 ? n - 1 : j + kd;
        double sum = rhs[j];
        for (k = j + 1; k <= last; ++k) sum -= ab[(size_t)w * k + kd - (k - j)] * rhs[k];
        rhs[j] = sum / ab[(size_t)w * j + kd];
    }
}
