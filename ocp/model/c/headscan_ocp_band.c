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

/* The interior point's Newton matrix (ocp/methods/optimal/interior.py): the side i of row
 * row[i] (sign[i] = +1 for a lower bound, -1 for an upper one) with slack s[i] and multiplier
 * z[i] adds z[i] / s[i] to the row's weight; ab = H + A^T diag(weight) A + delta I, factored
 * in place (headscan_ocp_band_factor). weight (rows) is work memory. Returns 0, -1 for a
 * row's start outside its range, or j + 1 if the matrix is not positive definite. */
int headscan_ocp_ipm_factor(int n, int kd, int rows, const int *start, const double *vals,
                            int sides, const int *row, const double *s, const double *z,
                            const double *H, double delta, double *weight, double *ab) {
    const int w = kd + 1;
    int i, rc;
    for (i = 0; i < rows; ++i) weight[i] = 0.0;
    for (i = 0; i < sides; ++i) weight[row[i]] += z[i] / s[i];
    for (i = 0; i < n * w; ++i) ab[i] = H[i];
    for (i = 0; i < n; ++i) ab[(size_t)w * i + kd] += delta;
    rc = headscan_ocp_band_add_rows(n, kd, rows, start, vals, weight, ab);
    if (rc) return rc;
    return headscan_ocp_band_factor(n, kd, ab);
}

/* One Newton direction of the barrier KKT conditions for the target mu and Mehrotra's term
 * corr (sides, or NULL for none), from the factor L of headscan_ocp_ipm_factor: with
 * q = (target - corr) / s - z - (z / s) rp per side,
 *   L L^T dx = -rd + A^T (per row: sum of sign q),  Adx = A dx,
 *   ds = sign Adx[row] + rp,  dz = (target - corr) / s - z - (z / s) ds.
 * alpha[0], alpha[1]: the largest steps <= 1 with s + a ds >= (1 - tau) s and
 * z + a dz >= (1 - tau) z. work: rows doubles. */
void headscan_ocp_ipm_direction(int n, int kd, int rows, const int *start, const double *vals,
                                int sides, const int *row, const double *sign,
                                const double *s, const double *z, const double *rp,
                                const double *rd, const double *L, double target,
                                const double *corr, double tau, double *work, double *dx,
                                double *Adx, double *ds, double *dz, double *alpha) {
    const int w = kd + 1;
    int i, a;
    double ap = 1.0, ad = 1.0;
    for (i = 0; i < rows; ++i) work[i] = 0.0;
    for (i = 0; i < sides; ++i) {
        const double t = target - (corr ? corr[i] : 0.0);
        work[row[i]] += sign[i] * (t / s[i] - z[i] - z[i] / s[i] * rp[i]);
    }
    for (i = 0; i < n; ++i) dx[i] = -rd[i];
    for (i = 0; i < rows; ++i) {
        const double *v = vals + (size_t)w * i;
        for (a = 0; a < w; ++a) dx[start[i] + a] += v[a] * work[i];
    }
    headscan_ocp_band_backsolve(n, kd, L, dx);
    for (i = 0; i < rows; ++i) {
        const double *v = vals + (size_t)w * i, *xs = dx + start[i];
        double sum = 0.0;
        for (a = 0; a < w; ++a) sum += v[a] * xs[a];
        Adx[i] = sum;
    }
    for (i = 0; i < sides; ++i) {
        const double t = target - (corr ? corr[i] : 0.0);
        ds[i] = sign[i] * Adx[row[i]] + rp[i];
        dz[i] = t / s[i] - z[i] - z[i] / s[i] * ds[i];
        if (ds[i] < 0.0 && -tau * s[i] / ds[i] < ap) ap = -tau * s[i] / ds[i];
        if (dz[i] < 0.0 && -tau * z[i] / dz[i] < ad) ad = -tau * z[i] / dz[i];
    }
    alpha[0] = ap;
    alpha[1] = ad;
}
