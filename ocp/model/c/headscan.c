/* headscan public API over the generated model (headscan_model.c). Hand-written: the argument
 * checks of the contract (headscan.h), the linear algebra of eq. 26 and the pointwise and
 * valid-interval drivers; every model expression comes from SymPy.
 *
 * Cost: arguments are checked once at entry (NULL pointers, branches, ranges) and outputs by
 * one finiteness test each; the hot loops (the trajectory's steps, the interval march) call
 * unchecked internal versions. */
#include "headscan.h"

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "headscan_clearance.h"
#include "headscan_joints.h"
#include "headscan_ratings.h"
#include "headscan_samples.h"
#include "headscan_model.h"

/* 1 where all n entries are finite: x - x is +0 for a finite x and NaN for NaN and +-inf, and
 * an OR of the bits (sign aside) is branch-free. */
static int all_finite(const double *v, int n) {
    unsigned long long acc = 0, bits;
    int k;
    for (k = 0; k < n; ++k) {
        double z = v[k] - v[k];
        memcpy(&bits, &z, sizeof bits);
        acc |= bits;
    }
    return (acc << 1) == 0;
}

int headscan_dgm(const double *q, const double *p, double *X) {
    if (!q || !p || !X) return HEADSCAN_BAD_ARGUMENT;
    headscan_dgm_eval(q, p, X);
    return !all_finite(X, 4);
}

int headscan_jacobian(const double *q, const double *p, double *J) {
    if (!q || !p || !J) return HEADSCAN_BAD_ARGUMENT;
    headscan_jacobian_eval(q, p, J);
    return !all_finite(J, 20);
}

int headscan_igm(const double *X, double d2, int i, int j, const double *p, double *q) {
    double out[6];
    if ((i != 1 && i != 2) || (j != 1 && j != 2) || !X || !p || !q) return HEADSCAN_BAD_ARGUMENT;
    headscan_igm_eval(X, d2, i == 1 ? 1.0 : -1.0, j == 1 ? 1.0 : -1.0, p, out);
    if (!(fabs(out[5]) <= 1.0)) return 1; /* unreachable, or NaN */
    /* theta3 is atan2(0/0, .) where the wrist centre is on joint 3 and L2 = L3; overflow. */
    if (!all_finite(out, 5)) return 1;
    memcpy(q, out, 5 * sizeof(double));
    return 0;
}

int headscan_static_torques(const double *q, const double *F, const double *p, double *tau) {
    if (!q || !F || !p || !tau) return HEADSCAN_BAD_ARGUMENT;
    headscan_static_torques_eval(q, F, p, tau);
    return !all_finite(tau, 3);
}

int headscan_criterion_gradient(const double *q, const double *F, const double *p, double *g) {
    if (!q || !F || !p || !g) return HEADSCAN_BAD_ARGUMENT;
    headscan_criterion_gradient_eval(q, F, p, g);
    return !all_finite(g, 5);
}

int headscan_inverse_dynamics(const double *q, const double *dq, const double *ddq,
                              const double *F, const double *p, const double *I, double *tau) {
    if (!q || !dq || !ddq || !F || !p || !I || !tau) return HEADSCAN_BAD_ARGUMENT;
    headscan_inverse_dynamics_eval(q, dq, ddq, F, p, I, tau);
    return !all_finite(tau, 5);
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

/* Eq. 26 without the pointer checks: 0 with q_next written, or 1 (singular, not finite) with
 * q_next untouched. */
static int step(const double *q, const double *Xd, const double *F, const double *p, double K,
                double k0, double *q_next) {
    double terms[29], A[16], e[4], v[5], Jv[4], qn[5];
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
    if (cholesky4(A)) return 1; /* also NaN in J */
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
        qn[k] = q[k] + s + v[k];
    }
    /* A NaN or inf anywhere (Xd, F, p, K, k0, an overflow) ends up in qn. */
    if (!(isfinite(qn[0]) && isfinite(qn[1]) && isfinite(qn[2]) && isfinite(qn[3]) &&
          isfinite(qn[4])))
        return 1;
    memcpy(q_next, qn, sizeof qn);
    return 0;
}

int headscan_pointwise_step(const double *q, const double *Xd, const double *F, const double *p,
                            double K, double k0, double *q_next) {
    if (!q || !Xd || !F || !p || !q_next) return HEADSCAN_BAD_ARGUMENT;
    return step(q, Xd, F, p, K, k0, q_next);
}

/* Whether the step d (5 finite values, dq2 the sum of their squares) is shorter than tol: as
 * dq2 < tol^2 where neither that sum nor tol^2 under- or overflows (the same bits as ever), else
 * by the norm scaled by the largest |d_k|, so that a tol below 1.5e-154 (tol^2 is 0) or a step
 * above 1.3e154 (dq2 is inf) is still compared as |d| < tol; any finite step is below +inf. */
static int step_below(const double *d, double dq2, double tol) {
    const double t2 = tol * tol;
    double m = 0.0, s = 0.0;
    int k;
    if (dq2 >= DBL_MIN && dq2 <= DBL_MAX && t2 >= DBL_MIN && t2 <= DBL_MAX) return dq2 < t2;
    if (tol == HUGE_VAL) return 1;
    for (k = 0; k < 5; ++k) m = fmax(m, fabs(d[k]));
    if (m == 0.0) return 1; /* tol > 0 */
    for (k = 0; k < 5; ++k) s += (d[k] / m) * (d[k] / m);
    return m * sqrt(s) < tol;
}

int headscan_pointwise_trajectory(int n, const double *X, int i, const double *F, const double *p,
                                  const double *q0, double K, double k0, double tol,
                                  int max_iter, double *Q, int *iterations) {
    double q[5], qn[5], Xd[4];
    int s, it, k, failed = 0;
    if (n < 0 || (i != 1 && i != 2) || !p || !q0 ||
        (n > 0 && (!X || !F || !Q || !iterations)) || !isfinite(K) || !isfinite(k0) ||
        !(tol > 0.0) || max_iter < 1 || max_iter > INT_MAX - 1 ||
        !all_finite(p, HEADSCAN_NPARAM) || !all_finite(q0, 5))
        return HEADSCAN_TRAJECTORY_BAD_ARGUMENT;
    memcpy(q, q0, sizeof q);
    for (s = 0; s < n; ++s) {
        const size_t at = (size_t)s;
        memcpy(Xd, X + 4 * at, sizeof Xd);
        if (i == 2) Xd[3] = -Xd[3];
        for (it = 1; it <= max_iter; ++it) {
            double dq2 = 0.0, d[5];
            if (step(q, Xd, F + 3 * at, p, K, k0, qn)) {
                memcpy(Q + 5 * at, q, sizeof q); /* the last finite iterate */
                iterations[s] = it;
                return -(s + 1);
            }
            for (k = 0; k < 5; ++k) {
                d[k] = qn[k] - q[k];
                dq2 += d[k] * d[k];
                q[k] = qn[k];
            }
            if (step_below(d, dq2, tol)) break;
        }
        if (it > max_iter) ++failed;
        iterations[s] = it;
        memcpy(Q + 5 * at, q, sizeof q);
    }
    return failed;
}

/* One sample of the interval march: the path residuals' part that needs the sample alone
 * (headscan_path_residuals_fixed), computed once for all its d2; with a clearance limit
 * (clear) also the joint centres' (headscan_pose_centres_fixed) and the residuals' without
 * that limit (b_free: there path_residuals computes no clearance), for the certificate of
 * headscan_clearance.h, made where first needed (clearance_parts; d2: the setup's, which
 * those fixed parts take). */
typedef struct {
    const double *X, *F, *p, *b;
    double si, sj, d2;
    int clear, clear_parts;
    double pre[HEADSCAN_PATH_RESIDUALS_NFIXED], pre_free[HEADSCAN_PATH_RESIDUALS_NFIXED];
    double centres[HEADSCAN_POSE_CENTRES_NFIXED], b_free[HEADSCAN_NBOUND];
    /* joints: a joint range is given, its rows decided first by their certificate
     * (headscan_joints.h), after reach (headscan_path_residuals_reach_at) and the theta1
     * range's rows, which need the sample alone (theta1_ok, from b_cheap: b without the
     * clearance limit and with the ranges open; pre's fixed part, no joint bound enters it):
     * with pose_rows (no rating nor clearance limit) from the pose's atan2 arguments (jargs:
     * their fixed part); without, the ratings' and the clearance's rows too, from one pose
     * (headscan_pose_screen, its fixed part screen; headscan_ratings.h), where path_residuals,
     * joint_arguments and pose_centres each made it */
    int joints, pose_rows, theta1_ok;
    double jargs[HEADSCAN_JOINT_ARGUMENTS_NFIXED], b_cheap[HEADSCAN_NBOUND];
    double screen[HEADSCAN_POSE_SCREEN_NFIXED];
} Sample;

static void sample_setup(Sample *m, const double *X, const double *F, double d2, double si,
                         double sj, const double *p, const double *b) {
    int k;
    m->X = X, m->F = F, m->p = p, m->b = b, m->si = si, m->sj = sj, m->d2 = d2;
    m->clear_parts = 0;
    headscan_path_residuals_fixed(X, F, d2, si, sj, p, b, m->pre);
    m->clear = isfinite(b[HEADSCAN_BOUND_CLEARANCE_MIN]);
    bounds_without_clearance(b, m->b_free);
    m->joints = 0;
    for (k = HEADSCAN_BOUND_THETA3_MIN; k < HEADSCAN_BOUND_TAU3_MAX; ++k)
        m->joints |= isfinite(b[k]);
    m->pose_rows = !m->clear;
    for (k = HEADSCAN_BOUND_TAU3_MAX; k < HEADSCAN_BOUND_CLEARANCE_MIN; ++k)
        m->pose_rows &= b[k] == HUGE_VAL;
    if (m->joints) {
        double r[HEADSCAN_NRESIDUAL];
        memcpy(m->b_cheap, m->b_free, sizeof m->b_cheap);
        open_joint_ranges(m->b_cheap);
        /* the sample's own rows: any d2 will do */
        headscan_path_residuals_at(m->pre, X, F, d2, si, sj, p, m->b_cheap, r);
        m->theta1_ok = r[1] <= 0.0 && r[2] <= 0.0;
        if (m->pose_rows) /* the one the certificate's pose reads */
            headscan_joint_arguments_fixed(X, d2, si, sj, p, m->jargs);
        else
            headscan_pose_screen_fixed(X, F, d2, si, sj, p, m->screen);
    }
}

/* The clearance certificate's fixed parts (pre_free, centres), made at the first test that
 * reads them: where the screen decides a sample's every test (most samples with the clearance
 * and ratings), none does. */
static void clearance_parts(Sample *m) {
    if (m->clear_parts) return;
    headscan_path_residuals_fixed(m->X, m->F, m->d2, m->si, m->sj, m->p, m->b_free, m->pre_free);
    headscan_pose_centres_fixed(m->X, m->d2, m->si, m->sj, m->p, m->centres);
    m->clear_parts = 1;
}

/* 1 where rows r[0 .. end) are all <= 0; *worst: the largest finite one (NaN if none is). */
static int rows_valid(const double *r, int end, double *worst) {
    double w = NAN;
    int k, valid = 1;
    for (k = 0; k < end; ++k) {
        if (!(r[k] <= 0.0)) valid = 0;
        if (isfinite(r[k]) && !(r[k] <= w)) w = r[k]; /* NaN w: the first finite row */
    }
    *worst = w;
    return valid;
}

/* 1 where every per-sample constraint row (headscan_path_residuals_eval) is <= 0. *worst: the
 * largest finite row (NaN if none is), what the edge search interpolates. With cert (a
 * clearance limit), the other rows first (the clearance rows are -inf there): where the
 * certificate shows every clearance row below their largest, the answer and *worst are
 * theirs. */
static int pose_valid(Sample *m, double d2, double *worst, int cert) {
    double r[HEADSCAN_NRESIDUAL], rz[6];
    if (cert) {
        const double h = m->b[HEADSCAN_BOUND_CLEARANCE_MIN];
        int valid;
        clearance_parts(m);
        headscan_path_residuals_at(m->pre_free, m->X, m->F, d2, m->si, m->sj, m->p, m->b_free, r);
        valid = rows_valid(r, HEADSCAN_NRESIDUAL, worst);
        headscan_pose_centres_at(m->centres, m->X, d2, m->si, m->sj, m->p, rz);
        if (clearance_decided(rz, m->b, h - *worst) > 0) return valid;
    }
    headscan_path_residuals_at(m->pre, m->X, m->F, d2, m->si, m->sj, m->p, m->b, r);
    return rows_valid(r, HEADSCAN_NRESIDUAL, worst);
}

/* With joints: 0 or 1 where the other rows, the joints' certificate (headscan_joints.h) and,
 * with a clearance limit, the clearance's decide validity; 2 where all but the clearance rows
 * hold and their certificate cannot decide; -1 where the exact rows must. Not inlined: a
 * copy in valid_at made the march 7 % slower on the constrained case (in-process A/B). */
#ifdef __GNUC__
__attribute__((noinline))
#endif
static int joints_certified(const Sample *m, double d2) {
    static const int rated[3] = {1, 1, 1}; /* an unrated joint's bound is +inf */
    double r[HEADSCAN_NRESIDUAL], j[5], sc[14]; /* sc: pose_screen's 14 rows */
    int k;
    headscan_path_residuals_reach_at(m->pre, m->X, m->F, d2, m->si, m->sj, m->p, m->b, r);
    if (!(m->theta1_ok && r[0] <= 0.0)) return 0;
    if (!m->pose_rows) {
        headscan_pose_screen_at(m->screen, m->X, m->F, d2, m->si, m->sj, m->p, sc);
        return screen_decided(sc, m->b, rated, m->clear);
    }
    headscan_joint_arguments_at(m->jargs, m->X, d2, m->si, m->sj, m->p, j);
    k = joints_decided(j, m->b); /* pose_rows: no clearance limit */
    return k ? k > 0 : -1;
}

/* pose_valid's answer; *worst and *known = 1 where the exact rows were evaluated (*known = 0
 * where, with a clearance limit, the other rows and the clearance's certificate decided; or
 * the joints' certificate, *worst NaN). */
static int valid_at(Sample *m, double d2, double *worst, int *known) {
    double r[HEADSCAN_NRESIDUAL], rz[6];
    int k;
    *known = 0;
    if (m->joints && (k = joints_certified(m, d2)) >= 0) {
        *worst = NAN;
        if (k < 2) return k;
        *known = 1; /* the other rows hold: the exact ones, for the clearance's */
        return pose_valid(m, d2, worst, 0);
    }
    if (m->clear) {
        clearance_parts(m);
        headscan_path_residuals_at(m->pre_free, m->X, m->F, d2, m->si, m->sj, m->p, m->b_free, r);
        if (!rows_valid(r, HEADSCAN_NRESIDUAL, worst)) return 0;
        headscan_pose_centres_at(m->centres, m->X, d2, m->si, m->sj, m->p, rz);
        k = clearance_decided(rz, m->b, m->b[HEADSCAN_BOUND_CLEARANCE_MIN]);
        if (k) return k > 0;
    }
    *known = 1;
    return pose_valid(m, d2, worst, 0);
}

/* From a valid d2 (f_d2 its largest row, valid_at's: exact where known_d2, else the largest of
 * the rows but the clearance's, or NaN) towards `limit`: the last valid point before the first
 * invalid step. At most HEADSCAN_MAX_MARCH + 1 steps (the points d2 + k step, k = 1, 2, ...),
 * then the edge inside the first invalid step, to tol or to adjacent doubles: regula falsi
 * (Illinois) on the largest row, which the rows' smoothness in d2 makes converge in a few
 * evaluations where bisection took 24 from a 0.02 m step to 1e-9 m; a trial point is kept at
 * least tol / 2 inside the bracket, and bisection takes a step wherever the largest row is not
 * finite or the bracket did not halve over the last two steps. */
static double march(Sample *m, double d2, double f_d2, int known_d2, double limit,
                    double step, double tol) {
    double dir = limit > d2 ? 1.0 : -1.0, good = d2, bad = limit, fg = f_d2, fb = NAN;
    double shortest = fabs(limit - d2) / HEADSCAN_MAX_MARCH; /* inf for a huge stroke: fine */
    double width, w1 = INFINITY, w2 = INFINITY;
    long k;
    int steps, kept = 0, known_g = known_d2, known_b, cert = 0;
    if (step < shortest) step = shortest;
    for (k = 1;; ++k) {
        double next = d2 + dir * ((double)k * step), f;
        int known;
        if (k > HEADSCAN_MAX_MARCH || dir * (next - limit) >= 0.0) {
            if (valid_at(m, limit, &fb, &known_b)) return limit;
            bad = limit;
            break;
        }
        if (next == good) continue; /* step below the resolution of doubles at d2 */
        if (!valid_at(m, next, &f, &known)) {
            bad = next;
            fb = f;
            known_b = known;
            break;
        }
        good = next;
        fg = f;
        known_g = known;
    }
    /* the bracket's ends by their exact rows, for the regula falsi; on an edge of another
     * group than the clearance the certificate keeps deciding (pose_valid's cert) */
    if (!known_g) pose_valid(m, good, &fg, 0);
    if (!known_b) {
        double r[HEADSCAN_NRESIDUAL], other;
        headscan_path_residuals_at(m->pre, m->X, m->F, bad, m->si, m->sj, m->p, m->b, r);
        rows_valid(r, HEADSCAN_NRESIDUAL, &fb);
        rows_valid(r, HEADSCAN_ROWS_HEAD_CLEARANCE, &other);
        cert = m->clear && other == fb; /* pose_valid's certificate needs the clearance limit */
    }
    /* At least every third step halves |bad - good| (a bisection where the two before did
     * not), until the two are adjacent; 6600 bounds the steps from DBL_MAX to the smallest
     * subnormal. */
    for (steps = 0; steps < 6600 && (width = fabs(bad - good)) > tol; ++steps) {
        double mid = 0.5 * good + 0.5 * bad, x = mid, f; /* no overflow near DBL_MAX */
        if (mid == good || mid == bad) break; /* adjacent doubles: tol below the resolution */
        if (isfinite(fg) && isfinite(fb) && fg <= 0.0 && fb > 0.0 && !(width > 0.5 * w2)) {
            /* the secant's root, at least tol / 2 (or a quarter of the bracket) inside it */
            const double margin = fmin(0.5 * tol, 0.25 * width) / width;
            const double frac = fmin(fmax(fg / (fg - fb), margin), 1.0 - margin);
            x = good + frac * (bad - good);
            if (x == good || x == bad) x = mid;
        }
        w2 = w1;
        w1 = width;
        if (pose_valid(m, x, &f, cert)) {
            good = x;
            fg = f;
            if (kept == 1) fb *= 0.5; /* Illinois: an end kept twice in a row weighs half */
            kept = 1;
        } else {
            bad = x;
            fb = f;
            if (kept == -1) fg *= 0.5;
            kept = -1;
        }
    }
    return good;
}

/* The checks of headscan_valid_interval's arguments shared by the batch (pointers aside);
 * writes the bound vector to use, c4_max clamped to 1. 0 if good, else HEADSCAN_BAD_ARGUMENT. */
static int interval_arguments(int i, int j, const double *p, const double *b, double d2_min,
                              double d2_max, double step, double tol, double *bounds) {
    int k;
    if ((i != 1 && i != 2) || (j != 1 && j != 2) || !p || !b) return HEADSCAN_BAD_ARGUMENT;
    if (!(isfinite(d2_min) && isfinite(d2_max) && d2_min <= d2_max)) return HEADSCAN_BAD_ARGUMENT;
    if (!(isfinite(step) && step > 0.0 && isfinite(tol) && tol >= 0.0))
        return HEADSCAN_BAD_ARGUMENT;
    if (!all_finite(p, HEADSCAN_NPARAM)) return HEADSCAN_BAD_ARGUMENT;
    for (k = 0; k < HEADSCAN_NBOUND; ++k)
        if (isnan(b[k])) return HEADSCAN_BAD_ARGUMENT;
    /* b: c4_max; theta1, 3, 4, 5 ranges (min, max); tau3-5 ratings (symbolic/constraints.py). */
    if (!(b[0] >= 0.0)) return HEADSCAN_BAD_ARGUMENT;
    if (!(isfinite(b[1]) && isfinite(b[2]))) return HEADSCAN_BAD_ARGUMENT;
    for (k = 1; k < 9; k += 2)
        if (!(b[k] <= b[k + 1])) return HEADSCAN_BAD_ARGUMENT;
    for (k = 9; k < 12; ++k)
        if (!(b[k] >= 0.0)) return HEADSCAN_BAD_ARGUMENT;
    memcpy(bounds, b, HEADSCAN_NBOUND * sizeof(double));
    if (bounds[0] > 1.0) bounds[0] = 1.0; /* the IGM has no pose beyond |c4| = 1 */
    return 0;
}

/* One sample, with the arguments checked: 0 with lo, hi written, or 1. */
static int interval(const double *X, const double *F, double d2, double si, double sj,
                    const double *p, const double *b, double d2_min, double d2_max, double step,
                    double tol, double *lo, double *hi) {
    Sample m;
    double worst;
    int known;
    sample_setup(&m, X, F, d2, si, sj, p, b);
    /* NaN d2 fails valid_at: every residual row is NaN. At the start too the clearance's
     * certificate decides where it can (the exact rows there had been a third of the
     * constrained search's time); march evaluates them where its bracket needs them. */
    if (d2 < d2_min || d2 > d2_max || !valid_at(&m, d2, &worst, &known)) return 1;
    *lo = march(&m, d2, worst, known, d2_min, step, tol);
    *hi = march(&m, d2, worst, known, d2_max, step, tol);
    return 0;
}

int headscan_valid_interval(const double *X, const double *F, double d2, int i, int j,
                            const double *p, const double *b, double d2_min, double d2_max,
                            double step, double tol, double *lo, double *hi) {
    double bounds[HEADSCAN_NBOUND];
    if (!X || !F || !lo || !hi ||
        interval_arguments(i, j, p, b, d2_min, d2_max, step, tol, bounds))
        return HEADSCAN_BAD_ARGUMENT;
    return interval(X, F, d2, i == 1 ? 1.0 : -1.0, j == 1 ? 1.0 : -1.0, p, bounds, d2_min,
                    d2_max, step, tol, lo, hi);
}

int headscan_valid_intervals(int n, const double *X, const double *F, const double *d2, int i,
                             int j, const double *p, const double *b, double d2_min,
                             double d2_max, double step, double tol, double *lo, double *hi,
                             int *ok) {
    double bounds[HEADSCAN_NBOUND], si = i == 1 ? 1.0 : -1.0, sj = j == 1 ? 1.0 : -1.0;
    int s, invalid = 0;
    if (n < 0) return HEADSCAN_BAD_ARGUMENT;
    if ((n > 0 && (!X || !F || !d2 || !lo || !hi || !ok)) ||
        interval_arguments(i, j, p, b, d2_min, d2_max, step, tol, bounds)) {
        if (ok)
            for (s = 0; s < n; ++s) ok[s] = 0;
        return HEADSCAN_BAD_ARGUMENT;
    }
    for (s = 0; s < n; ++s) {
        const size_t at = (size_t)s;
        if (headscan_repeats(X, F, at) && headscan_repeats_value(d2, at)) {
            ok[s] = ok[s - 1]; /* a dwell: the same search, whose lo and hi exist if it held */
            if (ok[s]) lo[s] = lo[s - 1], hi[s] = hi[s - 1];
        } else {
            ok[s] = !interval(X + 4 * at, F + 3 * at, d2[s], si, sj, p, bounds, d2_min, d2_max,
                              step, tol, lo + s, hi + s);
        }
        invalid += !ok[s];
    }
    return invalid;
}
