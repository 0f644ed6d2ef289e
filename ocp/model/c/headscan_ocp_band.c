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
#include <string.h>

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
 * row[i] with zs[i] = z[i] / s[i] (multiplier over slack, computed once per iteration by the
 * caller) adds zs[i] to the row's weight; ab = H + A^T diag(weight) A + delta I, factored in
 * place (headscan_ocp_band_factor). weight (rows) is work memory. Returns 0, -1 for a row's
 * start outside its range, or j + 1 if the matrix is not positive definite. */
int headscan_ocp_ipm_factor(int n, int kd, int rows, const int *start, const double *vals,
                            int sides, const int *row, const double *zs, const double *H,
                            double delta, double *weight, double *ab) {
    const int w = kd + 1;
    int i, rc;
    for (i = 0; i < rows; ++i) weight[i] = 0.0;
    for (i = 0; i < sides; ++i) weight[row[i]] += zs[i];
    for (i = 0; i < n * w; ++i) ab[i] = H[i];
    for (i = 0; i < n; ++i) ab[(size_t)w * i + kd] += delta;
    rc = headscan_ocp_band_add_rows(n, kd, rows, start, vals, weight, ab);
    if (rc) return rc;
    return headscan_ocp_band_factor(n, kd, ab);
}

/* One Newton direction of the barrier KKT conditions for the target mu and Mehrotra's term
 * corr (sides, or NULL for none), from the factor L of headscan_ocp_ipm_factor: with
 * zs = z / s (as for the factor) and q = (target - corr) / s - z - zs rp per side,
 *   L L^T dx = -rd + A^T (per row: sum of sign q),  Adx = A dx,
 *   ds = sign Adx[row] + rp,  dz = (target - corr) / s - z - zs ds.
 * alpha[0], alpha[1]: the largest steps <= 1 with s + a ds >= (1 - tau) s and
 * z + a dz >= (1 - tau) z. work: rows doubles; ts: sides doubles. One division per side
 * (the divisions were most of the time): (target - corr) / s once, kept in ts, and a step's
 * quotient only where it may be the least (the products' test keeps a margin of 1e-12 over
 * their rounding, so the steps are the ones every quotient would give). */
static void direction(int n, int kd, int rows, const int *start, const double *vals, int sides,
                      const int *row, const double *sign, const double *s, const double *z,
                      const double *zs, const double *rp, const double *rd, const double *L,
                      double target, const double *corr, double tau, double *work, double *ts,
                      double *dx, double *Adx, double *ds, double *dz, double *alpha) {
    const int w = kd + 1;
    const double margin = 1.0 + 1e-12;
    int i, a;
    double ap = 1.0, ad = 1.0;
    for (i = 0; i < rows; ++i) work[i] = 0.0;
    for (i = 0; i < sides; ++i) {
        ts[i] = (target - (corr ? corr[i] : 0.0)) / s[i];
        work[row[i]] += sign[i] * (ts[i] - z[i] - zs[i] * rp[i]);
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
        ds[i] = sign[i] * Adx[row[i]] + rp[i];
        dz[i] = ts[i] - z[i] - zs[i] * ds[i];
        /* -tau s / ds < ap needs tau s < -ap ds (ds < 0): no quotient where that fails by more
         * than the products' rounding */
        if (ds[i] < 0.0 && tau * s[i] <= -ap * ds[i] * margin && -tau * s[i] / ds[i] < ap)
            ap = -tau * s[i] / ds[i];
        if (dz[i] < 0.0 && tau * z[i] <= -ad * dz[i] * margin && -tau * z[i] / dz[i] < ad)
            ad = -tau * z[i] / dz[i];
    }
    alpha[0] = ap;
    alpha[1] = ad;
}

/* Gondzio's centrality correctors (as OOQP's GondzioSolver: beta 0.1 and 10, accepted on 1 %
 * longer steps; the enlarged steps of PIPS-IPM's GondzioStochSolver, which took fewer
 * iterations here than OOQP's 1.08 a + 0.08 and than 1.5 a or 2 a): the step lengths enlarged
 * to min(1, GONDZIO_GROW a + GONDZIO_REACH), the products (s + a ds)(z + a dz) at them moved
 * into [GONDZIO_BETA_MIN, GONDZIO_BETA_MAX] x target (a decrease at most GONDZIO_BETA_MAX x
 * target) by the complementarity term of another solve with the same factor; kept while the
 * shorter step grows by the factor GONDZIO_ACCEPT. */
#define GONDZIO_GROW 1.5
#define GONDZIO_REACH 0.3
#define GONDZIO_BETA_MIN 0.1
#define GONDZIO_BETA_MAX 10.0
#define GONDZIO_ACCEPT 1.01

/* The direction of `direction` above, then up to `correctors` of Gondzio's correctors (0:
 * none). spare: n + rows + 3 sides doubles, for a corrected direction and its term. */
void headscan_ocp_ipm_direction(int n, int kd, int rows, const int *start, const double *vals,
                                int sides, const int *row, const double *sign,
                                const double *s, const double *z, const double *zs,
                                const double *rp, const double *rd, const double *L,
                                double target, const double *corr, double tau, double *work,
                                double *ts, double *dx, double *Adx, double *ds, double *dz,
                                double *alpha, int correctors, double *spare) {
    double *cdx = spare, *cAdx = cdx + n, *cds = cAdx + rows, *cdz = cds + sides;
    double *ccorr = cdz + sides, calpha[2];
    const double lo = GONDZIO_BETA_MIN * target, hi = GONDZIO_BETA_MAX * target;
    const double *cur = corr;
    int k, i;
    direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp, rd, L, target, corr,
              tau, work, ts, dx, Adx, ds, dz, alpha);
    /* none where the shorter step cannot grow by GONDZIO_ACCEPT any more (steps are <= 1) */
    for (k = 0; k < correctors && GONDZIO_ACCEPT * fmin(alpha[0], alpha[1]) <= 1.0; ++k) {
        const double ap = fmin(1.0, GONDZIO_GROW * alpha[0] + GONDZIO_REACH);
        const double ad = fmin(1.0, GONDZIO_GROW * alpha[1] + GONDZIO_REACH);
        for (i = 0; i < sides; ++i) {
            const double v = (s[i] + ap * ds[i]) * (z[i] + ad * dz[i]);
            double t = 0.0;
            if (v < lo)
                t = lo - v;
            else if (v > hi)
                t = fmax(hi - v, -hi);
            ccorr[i] = (cur ? cur[i] : 0.0) - t; /* in place once cur is ccorr: same i */
        }
        direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp, rd, L, target,
                  ccorr, tau, work, ts, cdx, cAdx, cds, cdz, calpha);
        if (!(fmin(calpha[0], calpha[1]) >= GONDZIO_ACCEPT * fmin(alpha[0], alpha[1]))) break;
        memcpy(dx, cdx, (size_t)n * sizeof *dx);
        memcpy(Adx, cAdx, (size_t)rows * sizeof *Adx);
        memcpy(ds, cds, (size_t)sides * sizeof *ds);
        memcpy(dz, cdz, (size_t)sides * sizeof *dz);
        alpha[0] = calpha[0];
        alpha[1] = calpha[1];
        cur = ccorr;
    }
}
