/* headscan public API over the generated model (headscan_model.c). Hand-written: the linear
 * algebra of eq. 26 and the pointwise driver; every model expression comes from SymPy. */
#include "headscan.h"

#include <math.h>
#include <string.h>

#include "headscan_model.h"

void headscan_dgm(const double *q, const double *p, double *X) { headscan_dgm_eval(q, p, X); }

void headscan_jacobian(const double *q, const double *p, double *J) {
    headscan_jacobian_eval(q, p, J);
}

int headscan_igm(const double *X, double d2, int i, int j, const double *p, double *q) {
    double out[6];
    if ((i != 1 && i != 2) || (j != 1 && j != 2)) return -1;
    headscan_igm_eval(X, d2, i == 1 ? 1.0 : -1.0, j == 1 ? 1.0 : -1.0, p, out);
    if (!(fabs(out[5]) <= 1.0)) return 1; /* also rejects NaN input */
    memcpy(q, out, 5 * sizeof(double));
    return 0;
}

void headscan_static_torques(const double *q, const double *F, const double *p, double *tau) {
    headscan_static_torques_eval(q, F, p, tau);
}

void headscan_criterion_gradient(const double *q, const double *F, const double *p, double *g) {
    headscan_criterion_gradient_eval(q, F, p, g);
}

/* Cholesky factor of the 4x4 SPD matrix A in place (lower triangle); 1 if not positive. */
static int cholesky4(double A[16]) {
    int r, c, k;
    for (c = 0; c < 4; ++c) {
        double d = A[5 * c];
        for (k = 0; k < c; ++k) d -= A[4 * c + k] * A[4 * c + k];
        if (!(d > 1e-14)) return 1;
        d = sqrt(d);
        A[5 * c] = d;
        for (r = c + 1; r < 4; ++r) {
            double s = A[4 * r + c];
            for (k = 0; k < c; ++k) s -= A[4 * r + k] * A[4 * c + k];
            A[4 * r + c] = s / d;
        }
    }
    return 0;
}

/* Solve L L^T x = b in place with the factor from cholesky4. */
static void cholesky4_solve(const double L[16], double b[4]) {
    int r, k;
    for (r = 0; r < 4; ++r) {
        for (k = 0; k < r; ++k) b[r] -= L[4 * r + k] * b[k];
        b[r] /= L[5 * r];
    }
    for (r = 3; r >= 0; --r) {
        for (k = r + 1; k < 4; ++k) b[r] -= L[4 * k + r] * b[k];
        b[r] /= L[5 * r];
    }
}

int headscan_pointwise_step(const double *q, const double *Xd, const double *F, const double *p,
                            double K, double k0, double *q_next) {
    double terms[29], A[16], e[4], v[5], Jv[4];
    const double *X = terms, *J = terms + 4, *g = terms + 24;
    int r, c, k;
    /* X, J and the gradient share their sines and cosines: one generated pass for all three. */
    headscan_pointwise_terms_eval(q, F, p, terms);
    for (r = 0; r < 4; ++r)
        for (c = 0; c < 4; ++c) {
            double s = 0.0;
            for (k = 0; k < 5; ++k) s += J[5 * r + k] * J[5 * c + k];
            A[4 * r + c] = s;
        }
    if (cholesky4(A)) return 1;
    /* Null-space term: the projection (I - J+ J) of v = k0 dw/dq = -k0 grad. */
    for (k = 0; k < 5; ++k) v[k] = -k0 * g[k];
    for (r = 0; r < 4; ++r) {
        double s = 0.0;
        for (k = 0; k < 5; ++k) s += J[5 * r + k] * v[k];
        Jv[r] = s;
        e[r] = K * (Xd[r] - X[r]);
    }
    /* J+ = J^T (J J^T)^-1, applied to K dX - J v in one solve. */
    for (r = 0; r < 4; ++r) e[r] -= Jv[r];
    cholesky4_solve(A, e);
    for (k = 0; k < 5; ++k) {
        double s = 0.0;
        for (r = 0; r < 4; ++r) s += J[5 * r + k] * e[r];
        q_next[k] = q[k] + s + v[k];
    }
    return 0;
}

int headscan_pointwise_trajectory(int n, const double *X, int i, const double *F, const double *p,
                                  const double *q0, double K, double k0, double tol,
                                  int max_iter, double *Q, int *iterations) {
    double q[5], qn[5], Xd[4];
    int s, it, k, failed = 0;
    memcpy(q, q0, sizeof q);
    for (s = 0; s < n; ++s) {
        memcpy(Xd, X + 4 * s, sizeof Xd);
        if (i == 2) Xd[3] = -Xd[3];
        for (it = 1; it <= max_iter; ++it) {
            double dq2 = 0.0;
            if (headscan_pointwise_step(q, Xd, F + 3 * s, p, K, k0, qn)) return -(s + 1);
            for (k = 0; k < 5; ++k) {
                double d = qn[k] - q[k];
                dq2 += d * d;
                q[k] = qn[k];
            }
            if (dq2 < tol * tol) break;
        }
        if (it > max_iter) ++failed;
        iterations[s] = it;
        memcpy(Q + 5 * s, q, sizeof q);
    }
    return failed;
}

/* 1 where every per-sample constraint row (headscan_path_residuals_eval) is <= 0. */
static int pose_valid(const double *X, const double *F, double d2, double si, double sj,
                      const double *p, const double *b) {
    double r[HEADSCAN_NRESIDUAL];
    int k;
    headscan_path_residuals_eval(X, F, d2, si, sj, p, b, r);
    for (k = 0; k < HEADSCAN_NRESIDUAL; ++k)
        if (!(r[k] <= 0.0)) return 0;
    return 1;
}

/* From a valid d2 towards `limit`: the last valid point before the first invalid step. */
static double march(const double *X, const double *F, double d2, double limit, double si,
                    double sj, const double *p, const double *b, double step, double tol) {
    double dir = limit > d2 ? 1.0 : -1.0, good = d2, bad;
    for (;;) {
        double next = good + dir * step;
        if (next == good) next = nextafter(good, limit); /* step below the resolution at d2 */
        if (dir * (next - limit) >= 0.0) {
            if (pose_valid(X, F, limit, si, sj, p, b)) return limit;
            bad = limit;
            break;
        }
        if (!pose_valid(X, F, next, si, sj, p, b)) {
            bad = next;
            break;
        }
        good = next;
    }
    while (fabs(bad - good) > tol) {
        double mid = 0.5 * (good + bad);
        if (mid == good || mid == bad) break; /* adjacent doubles: tol below the resolution */
        if (pose_valid(X, F, mid, si, sj, p, b))
            good = mid;
        else
            bad = mid;
    }
    return good;
}

int headscan_valid_interval(const double *X, const double *F, double d2, int i, int j,
                            const double *p, const double *b, double d2_min, double d2_max,
                            double step, double tol, double *lo, double *hi) {
    double si = i == 1 ? 1.0 : -1.0, sj = j == 1 ? 1.0 : -1.0;
    if ((i != 1 && i != 2) || (j != 1 && j != 2) || !(step > 0.0) || !(tol >= 0.0) ||
        !(d2_min <= d2_max))
        return -1;
    if (d2 < d2_min || d2 > d2_max || !pose_valid(X, F, d2, si, sj, p, b)) return 1;
    *lo = march(X, F, d2, d2_min, si, sj, p, b, step, tol);
    *hi = march(X, F, d2, d2_max, si, sj, p, b, step, tol);
    return 0;
}

void headscan_valid_intervals(int n, const double *X, const double *F, const double *d2, int i,
                              int j, const double *p, const double *b, double d2_min,
                              double d2_max, double step, double tol, double *lo, double *hi,
                              int *ok) {
    int s;
    for (s = 0; s < n; ++s)
        ok[s] = !headscan_valid_interval(X + 4 * s, F + 3 * s, d2[s], i, j, p, b, d2_min,
                                         d2_max, step, tol, lo + s, hi + s);
}
