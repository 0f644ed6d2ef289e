/* Random-input driver for the sanitizer build of the headscan library (tests/model/test_clib.py).
 *
 * Calls every public function of headscan.h at thousands of random inputs, reachable and not,
 * and checks invariants that need no reference model: finite outputs, the Jacobian and the
 * criterion gradient against central differences, the IGM's return codes and q untouched on
 * failure, DGM(IGM(X)) = X, the pointwise step's contraction, the trajectory driver's counts,
 * the valid intervals' bounds and edges, the inverse dynamics at rest against the statics.
 * Parameters are the scenario's (example_data.h), perturbed. (tests/model/c/contract_driver.c
 * checks the contract at non-finite and out-of-range arguments.)
 * Usage: random_driver [cases [seed]]. Prints a summary; exit 1 on any failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "example_data.h"
#include "headscan.h"

#define TWO_PI 6.28318530717958647692528676655900577

static unsigned long long rng_state = 1;
static long failures = 0;
static long max_reports = 20;

#define CHECK(cond, what)                                                               \
    do {                                                                                \
        if (!(cond)) {                                                                  \
            if (++failures <= max_reports) fprintf(stderr, "FAIL line %d: %s\n", __LINE__, what); \
        }                                                                               \
    } while (0)

/* splitmix64 */
static double uniform(double a, double b) {
    unsigned long long z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return a + (b - a) * ((double)(z >> 11) / 9007199254740992.0);
}

static int all_finite(const double *v, int n) {
    int k;
    for (k = 0; k < n; ++k)
        if (!isfinite(v[k])) return 0;
    return 1;
}

static double max_abs(const double *v, int n) {
    double m = 0.0;
    int k;
    for (k = 0; k < n; ++k) m = fabs(v[k]) > m ? fabs(v[k]) : m;
    return m;
}

static void random_params(double *p) {
    int k;
    for (k = 0; k < HEADSCAN_NPARAM; ++k) p[k] = headscan_example_p[k] * uniform(0.8, 1.2);
    p[16] = uniform(0.0, 5.0);
}

static void random_q(double *q) {
    int k;
    for (k = 0; k < 5; ++k) q[k] = uniform(-3.0, 3.0);
    q[1] = uniform(-0.2, 1.7);
}

static double criterion(const double *q, const double *F, const double *p) {
    double tau[3];
    headscan_static_torques(q, F, p, tau);
    return tau[0] * tau[0] + tau[1] * tau[1] + tau[2] * tau[2];
}

/* X in the physical convention of branch i from the DGM's alpha_arm. */
static void physical(const double *X_arm, int i, double *X) {
    memcpy(X, X_arm, 4 * sizeof(double));
    if (i == 2) X[3] = -X[3];
}

static const double NO_RANGES[6] = {-HUGE_VAL, HUGE_VAL, -HUGE_VAL, HUGE_VAL, -HUGE_VAL,
                                    HUGE_VAL};
static const double RANGES[6] = {-1.6, 1.6, -2.6, 2.6, -2.6, 2.6};

/* The bound vector b of headscan_valid_interval: c4_max, no theta1 range, theta3-5 ranges, no
 * torque ratings. */
static void bound_vector(double c4_max, const double *ranges, double *b) {
    int k;
    b[0] = c4_max;
    b[1] = -TWO_PI;
    b[2] = TWO_PI;
    for (k = 0; k < 6; ++k) b[3 + k] = ranges[k];
    b[9] = b[10] = b[11] = HUGE_VAL;
#if HEADSCAN_NBOUND > 12
    /* The head clearance (symbolic/constraints.py): clearance_min -inf (none), then the head's
     * cap a, b, d, which without a clearance bound change nothing. */
    b[12] = -HUGE_VAL;
    for (k = 13; k < HEADSCAN_NBOUND; ++k) b[k] = 1.0;
#endif
}

/* The pose at d2 exists (|c4| <= 1) with theta3-5 within ranges. */
static int pose_ok(const double *X, double d2, int i, int j, const double *p,
                   const double *ranges) {
    double q[5];
    int k;
    if (headscan_igm(X, d2, i, j, p, q) != 0) return 0;
    for (k = 0; k < 3; ++k)
        if (!(q[2 + k] >= ranges[2 * k] && q[2 + k] <= ranges[2 * k + 1])) return 0;
    return 1;
}

/* d2 valid on branch [1, 1] under b: headscan_valid_interval over a wide stroke returns 0. */
static int valid_at(const double *X, const double *F, double d2, const double *p,
                    const double *b) {
    double lo, hi;
    return headscan_valid_interval(X, F, d2, 1, 1, p, b, -10.0, 10.0, 1.0, 1.0, &lo, &hi) == 0;
}

static void check_model(long cases) {
    long c;
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q[5], F[3], X[4], J[20], tau[3], g[5];
        double qp[5], qm[5], Xp[4], Xm[4], F2[3], F12[3], Z[3] = {0, 0, 0};
        double t1[3], t2[3], t12[3], t0[3];
        int k, r;
        random_params(p);
        random_q(q);
        for (k = 0; k < 3; ++k) {
            F[k] = uniform(-40.0, 40.0);
            F2[k] = uniform(-40.0, 40.0);
            F12[k] = F[k] + F2[k];
        }
        headscan_dgm(q, p, X);
        headscan_jacobian(q, p, J);
        headscan_static_torques(q, F, p, tau);
        headscan_criterion_gradient(q, F, p, g);
        CHECK(all_finite(X, 4) && all_finite(J, 20), "dgm/jacobian not finite");
        CHECK(all_finite(tau, 3) && all_finite(g, 5), "torques/gradient not finite");
        for (k = 0; k < 5; ++k) {
            const double h = 1e-6;
            double cp, cm;
            memcpy(qp, q, sizeof qp);
            memcpy(qm, q, sizeof qm);
            qp[k] += h;
            qm[k] -= h;
            headscan_dgm(qp, p, Xp);
            headscan_dgm(qm, p, Xm);
            for (r = 0; r < 4; ++r)
                CHECK(fabs(J[5 * r + k] - (Xp[r] - Xm[r]) / (2 * h)) <= 1e-7 * (1 + fabs(J[5 * r + k])),
                      "jacobian differs from central differences of dgm");
            cp = criterion(qp, F, p);
            cm = criterion(qm, F, p);
            CHECK(fabs(g[k] - (cp - cm) / (2 * h)) <= 1e-6 * (1 + max_abs(g, 5)),
                  "criterion gradient differs from central differences");
        }
        /* The holding torques are affine in F: gravity plus J^T F. */
        headscan_static_torques(q, F, p, t1);
        headscan_static_torques(q, F2, p, t2);
        headscan_static_torques(q, F12, p, t12);
        headscan_static_torques(q, Z, p, t0);
        for (k = 0; k < 3; ++k) {
            CHECK(t1[k] == tau[k], "static torques not deterministic");
            CHECK(fabs(t12[k] - t1[k] - t2[k] + t0[k]) <= 1e-9 * (1 + max_abs(t12, 3)),
                  "static torques not affine in F");
        }
    }
}

static void check_igm(long cases, long *reached, long *recovered) {
    long c;
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q[5], X_arm[4], X[4], out[5], Xb[4];
        const double sentinel = 7.25;
        int i, j, k, rc, found = 0;
        random_params(p);
        random_q(q);
        headscan_dgm(q, p, X_arm);
        for (i = 1; i <= 2; ++i)
            for (j = 1; j <= 2; ++j) {
                physical(X_arm, i, X);
                for (k = 0; k < 5; ++k) out[k] = sentinel;
                rc = headscan_igm(X, q[1], i, j, p, out);
                CHECK(rc == 0 || rc == 1, "igm return code not 0 or 1");
                if (rc != 0) {
                    for (k = 0; k < 5; ++k) CHECK(out[k] == sentinel, "igm wrote q on failure");
                    continue;
                }
                ++*reached;
                headscan_dgm(out, p, Xb);
                CHECK(out[1] == q[1], "igm changed d2");
                for (k = 0; k < 4; ++k)
                    CHECK(fabs(Xb[k] - X_arm[k]) <= 1e-9, "dgm(igm(X)) != X");
                {
                    int same = 1;
                    for (k = 0; k < 5; ++k) {
                        double d = remainder(out[k] - q[k], k == 1 ? HUGE_VAL : TWO_PI);
                        if (fabs(d) > 1e-6) same = 0;
                    }
                    found |= same;
                }
            }
        *recovered += found;

        /* Random tasks in a box around the head, some far out of reach, and NaN. */
        X[0] = uniform(-2.0, 2.0);
        X[1] = uniform(-2.0, 2.0);
        X[2] = uniform(0.5, 2.5);
        X[3] = uniform(-3.2, 3.2);
        if (c % 10 == 0) X[0] = 10.0;
        if (c % 97 == 0) X[2] = NAN;
        for (i = 0; i <= 3; ++i)
            for (j = 0; j <= 3; ++j) {
                int good = (i == 1 || i == 2) && (j == 1 || j == 2);
                double d2 = uniform(-0.5, 2.0);
                for (k = 0; k < 5; ++k) out[k] = sentinel;
                rc = headscan_igm(X, d2, i, j, p, out);
                if (!good) CHECK(rc == -1, "igm accepted a bad branch");
                else CHECK(rc == 0 || rc == 1, "igm return code not 0 or 1");
                if (c % 10 == 0 && good) CHECK(rc == 1, "igm reached a point 10 m away");
                if (c % 97 == 0 && good) CHECK(rc == 1, "igm accepted NaN");
                if (rc != 0) {
                    for (k = 0; k < 5; ++k) CHECK(out[k] == sentinel, "igm wrote q on failure");
                    continue;
                }
                headscan_dgm(out, p, Xb);
                CHECK(fabs(Xb[0] - X[0]) <= 1e-9 && fabs(Xb[1] - X[1]) <= 1e-9 &&
                          fabs(Xb[2] - X[2]) <= 1e-9 &&
                          fabs(Xb[3] - (i == 1 ? X[3] : -X[3])) <= 1e-9,
                      "dgm(igm(X)) != X for a random X");
            }
    }
}

static void check_step(long cases, long *singular) {
    long c;
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q[5], Xd[4], F[3], qn[5], X0[4], X1[4], e0 = 0, e1 = 0;
        double J[20], dq[5];
        const double sentinel = -3.5;
        int k, r, rc;
        random_params(p);
        random_q(q);
        q[3] = (c % 2 ? 1.0 : -1.0) * uniform(0.3, 2.5);
        for (k = 0; k < 3; ++k) F[k] = uniform(-30.0, 30.0);
        headscan_dgm(q, p, X0);
        for (k = 0; k < 4; ++k) Xd[k] = X0[k] + uniform(-1e-6, 1e-6);
        for (k = 0; k < 5; ++k) qn[k] = sentinel;
        rc = headscan_pointwise_step(q, Xd, F, p, 1.0, 0.0, qn);
        CHECK(rc == 0 || rc == 1, "pointwise_step return code not 0 or 1");
        if (rc != 0) {
            ++*singular;
            for (k = 0; k < 5; ++k) CHECK(qn[k] == sentinel, "step wrote q_next when singular");
            continue;
        }
        CHECK(all_finite(qn, 5), "step not finite");
        headscan_dgm(qn, p, X1);
        for (k = 0; k < 4; ++k) {
            e0 = fmax(e0, fabs(Xd[k] - X0[k]));
            e1 = fmax(e1, fabs(Xd[k] - X1[k]));
        }
        /* Eq. 26 with K = 1, k0 = 0 is a Newton step on the task: the error shrinks
         * quadratically. */
        CHECK(e1 <= 0.05 * e0 + 1e-12, "pointwise step did not reduce the task error");
        /* K = 0: the criterion term alone moves q in the null space of J. */
        rc = headscan_pointwise_step(q, Xd, F, p, 0.0, 1e-3, qn);
        CHECK(rc == 0, "null-space step failed");
        headscan_jacobian(q, p, J);
        for (k = 0; k < 5; ++k) dq[k] = qn[k] - q[k];
        for (r = 0; r < 4; ++r) {
            double s = 0.0;
            for (k = 0; k < 5; ++k) s += J[5 * r + k] * dq[k];
            CHECK(fabs(s) <= 1e-9 * (1 + max_abs(dq, 5)), "null-space step moves the task");
        }
        /* K = 0 and k0 = 0: nothing moves. */
        rc = headscan_pointwise_step(q, Xd, F, p, 0.0, 0.0, qn);
        for (k = 0; k < 5; ++k) CHECK(rc == 0 && qn[k] == q[k], "a zero step moved q");
    }
    {
        double p[HEADSCAN_NPARAM], q[5] = {0, 0.5, NAN, 0.3, 0}, Xd[4] = {0, 0, 0, 0};
        double F[3] = {0, 0, 0}, qn[5] = {1, 2, 3, 4, 5};
        random_params(p);
        CHECK(headscan_pointwise_step(q, Xd, F, p, 1.0, 1e-3, qn) == 1, "NaN q not singular");
        CHECK(qn[0] == 1 && qn[4] == 5, "step wrote q_next for NaN q");
    }
}

#define NMAX 24

static void check_trajectory(long cases, long *converged, long *not_converged) {
    long c;
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q0[5], dq[5], q[5], Xa[4];
        double X[4 * NMAX], F[3 * NMAX], Q[5 * (NMAX + 1)], Xb[4];
        int its[NMAX + 1], n = 1 + (int)uniform(0.0, NMAX), i = c % 2 ? 1 : 2;
        int max_iter = (c % 3 == 0) ? 3 : 300, s, k, rc, counted = 0;
        random_params(p);
        random_q(q0);
        q0[3] = (c % 4 < 2 ? 1.0 : -1.0) * uniform(0.4, 2.4);
        for (k = 0; k < 5; ++k) dq[k] = uniform(-0.02, 0.02);
        for (s = 0; s < n; ++s) {
            for (k = 0; k < 5; ++k) q[k] = q0[k] + s * dq[k];
            headscan_dgm(q, p, Xa);
            physical(Xa, i, X + 4 * s);
            for (k = 0; k < 3; ++k) F[3 * s + k] = uniform(-25.0, 25.0);
        }
        Q[5 * n] = 99.0;
        its[n] = 99;
        rc = headscan_pointwise_trajectory(n, X, i, F, p, q0, 1.0, 1e-3, 1e-9, max_iter, Q, its);
        CHECK(Q[5 * n] == 99.0 && its[n] == 99, "trajectory wrote past n samples");
        CHECK(rc >= -n && rc <= n, "trajectory return code out of range");
        if (rc < 0) continue;
        for (s = 0; s < n; ++s) {
            CHECK(its[s] >= 1 && its[s] <= max_iter + 1, "iterations out of range");
            CHECK(all_finite(Q + 5 * s, 5), "trajectory Q not finite");
            if (its[s] == max_iter + 1) {
                ++counted;
                ++*not_converged;
                continue;
            }
            ++*converged;
            headscan_dgm(Q + 5 * s, p, Xb);
            for (k = 0; k < 4; ++k) {
                double want = (k == 3 && i == 2) ? -X[4 * s + 3] : X[4 * s + k];
                CHECK(fabs(Xb[k] - want) <= 1e-7, "converged sample misses its task");
            }
        }
        CHECK(counted == rc, "return value != samples at max_iter + 1");
    }
    {
        double p[HEADSCAN_NPARAM], q0[5] = {0, 0.5, 0, 1, 0};
        random_params(p);
        CHECK(headscan_pointwise_trajectory(0, NULL, 1, NULL, p, q0, 1, 1e-3, 1e-9, 10, NULL,
                                            NULL) == 0, "empty trajectory not 0");
    }
}

#define BATCH 16

static void check_intervals(long cases, long *valid_count) {
    long c;
    double bX[4 * BATCH], bF[3 * BATCH], bd2[BATCH], blo[BATCH], bhi[BATCH], slo[BATCH];
    double shi[BATCH], none[HEADSCAN_NBOUND];
    int bok[BATCH], sok[BATCH], nb = 0;
    double bp[HEADSCAN_NPARAM];
    memcpy(bp, headscan_example_p, sizeof bp);
    bound_vector(1.0, NO_RANGES, none);
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q[5], Xa[4], X[4], F[3], b[HEADSCAN_NBOUND], lo = -77, hi = -77;
        const double *ranges = c % 2 ? RANGES : NO_RANGES;
        double c4_max = c % 3 ? 1.0 : uniform(0.9, 1.0), d2, d2_min = 0.0, d2_max = 1.5;
        int i = 1 + (int)(c % 4 / 2), j = 1 + (int)(c % 2), rc, k;
        memcpy(p, headscan_example_p, sizeof p);
        random_q(q);
        q[3] = uniform(-2.4, 2.4);
        headscan_dgm(q, p, Xa);
        physical(Xa, i, X);
        d2 = c % 5 ? q[1] : uniform(-0.2, 1.7);
        for (k = 0; k < 3; ++k) F[k] = uniform(-30.0, 30.0);
        bound_vector(c4_max, ranges, b);
        rc = headscan_valid_interval(X, F, d2, i, j, p, b, d2_min, d2_max, 0.01, 1e-9, &lo, &hi);
        CHECK(rc == 0 || rc == 1, "valid_interval return code not 0 or 1");
        if (rc != 0) {
            CHECK(lo == -77 && hi == -77, "valid_interval wrote lo/hi for an invalid d2");
        } else {
            ++*valid_count;
            CHECK(d2_min <= lo && lo <= d2 && d2 <= hi && hi <= d2_max,
                  "valid interval does not bracket d2 within the stroke");
            if (c4_max == 1.0) {
                CHECK(pose_ok(X, lo, i, j, p, ranges) && pose_ok(X, hi, i, j, p, ranges),
                      "valid interval edge is not valid");
                CHECK(lo == d2_min || !pose_ok(X, lo - 2e-9, i, j, p, ranges),
                      "valid interval lower edge is not an edge");
                CHECK(hi == d2_max || !pose_ok(X, hi + 2e-9, i, j, p, ranges),
                      "valid interval upper edge is not an edge");
                for (k = 0; k <= 10; ++k) /* spot checks inside; gaps below `step` excepted */
                    if (!pose_ok(X, lo + (hi - lo) * k / 10.0, i, j, p, ranges)) break;
                CHECK(k > 10 || hi - lo > 0.01, "invalid pose inside a short valid interval");
            }
        }
        /* The batch call gives the same as single calls (same branch within a batch). */
        if (i == 1 && j == 1) {
            memcpy(bX + 4 * nb, X, sizeof X);
            memcpy(bF + 3 * nb, F, sizeof F);
            bd2[nb] = d2;
            sok[nb] = !headscan_valid_interval(X, F, d2, 1, 1, bp, none, d2_min, d2_max, 0.01,
                                               1e-9, slo + nb, shi + nb);
            ++nb;
        }
        if (nb == BATCH) {
            int invalid = 0;
            for (k = 0; k < BATCH; ++k) blo[k] = bhi[k] = -55.0;
            rc = headscan_valid_intervals(BATCH, bX, bF, bd2, 1, 1, bp, none, d2_min, d2_max,
                                          0.01, 1e-9, blo, bhi, bok);
            for (k = 0; k < BATCH; ++k) {
                CHECK(bok[k] == sok[k], "batch ok differs from the single call");
                if (bok[k]) CHECK(blo[k] == slo[k] && bhi[k] == shi[k], "batch lo/hi differ");
                else CHECK(blo[k] == -55.0 && bhi[k] == -55.0, "batch wrote an invalid sample");
                invalid += !bok[k];
            }
            CHECK(rc == invalid, "batch return value != samples not valid");
            nb = 0;
        }
    }
    {
        /* Bad arguments: -1, nothing written, and no endless loop. */
        double X[4], F[3] = {0, 0, 0}, lo = -1, hi = -1;
        const double d2 = headscan_example_d2;
        int ok = 7;
        memcpy(X, headscan_example_X, sizeof X);
        CHECK(headscan_valid_interval(X, F, d2, 3, 1, bp, none, 0, 1.5, 0.01, 1e-9, &lo, &hi) ==
                  -1, "bad branch accepted");
        CHECK(headscan_valid_interval(X, F, d2, 1, 1, bp, none, 0, 1.5, 0.0, 1e-9, &lo, &hi) ==
                  -1, "step 0 accepted");
        CHECK(headscan_valid_interval(X, F, d2, 1, 1, bp, none, 0, 1.5, NAN, 1e-9, &lo, &hi) ==
                  -1, "NaN step accepted");
        CHECK(headscan_valid_interval(X, F, d2, 1, 1, bp, none, 0, 1.5, -0.01, 1e-9, &lo, &hi) ==
                  -1, "negative step accepted");
        CHECK(headscan_valid_interval(X, F, d2, 1, 1, bp, none, 1.5, 0, 0.01, 1e-9, &lo, &hi) ==
                  -1, "empty stroke accepted");
        CHECK(lo == -1 && hi == -1, "bad arguments wrote lo/hi");
        /* tol below the resolution of doubles terminates at adjacent doubles. */
        CHECK(headscan_valid_interval(X, F, d2, 1, 1, bp, none, 0, 1.5, 0.01, 0.0, &lo, &hi) == 0,
              "tol 0 failed");
        /* (valid_at: the path residuals themselves; the IGM's c4 differs in the last bit) */
        CHECK(valid_at(X, F, lo, bp, none) && valid_at(X, F, hi, bp, none) &&
                  !valid_at(X, F, nextafter(lo, -1.0), bp, none) &&
                  !valid_at(X, F, nextafter(hi, 2.0), bp, none),
              "tol 0 does not give the edges to the last bit");
        CHECK(headscan_valid_intervals(1, X, F, &d2, 1, 1, bp, none, 0, 1.5, -1.0, 1e-9, &lo, &hi,
                                       &ok) == -1 && ok == 0,
              "batch accepted a negative step");
    }
}

/* The inverse dynamics at rest is the statics (eq. 21-23) on joints 3-5. */
static void check_dynamics(long cases) {
    long c;
    for (c = 0; c < cases; ++c) {
        double p[HEADSCAN_NPARAM], q[5], F[3], I[HEADSCAN_NINERTIA], zero[5] = {0, 0, 0, 0, 0};
        double dq[5], ddq[5], tau[5], tau_s[3];
        int k;
        random_params(p);
        random_q(q);
        for (k = 0; k < 3; ++k) F[k] = uniform(-30.0, 30.0);
        for (k = 0; k < HEADSCAN_NINERTIA; ++k) I[k] = uniform(-0.01, 0.01);
        for (k = 0; k < 5; ++k) {
            dq[k] = uniform(-1.0, 1.0);
            ddq[k] = uniform(-1.0, 1.0);
        }
        CHECK(headscan_inverse_dynamics(q, zero, zero, F, p, I, tau) == 0,
              "inverse dynamics at rest failed");
        CHECK(headscan_static_torques(q, F, p, tau_s) == 0, "static torques failed");
        for (k = 0; k < 3; ++k)
            CHECK(fabs(tau[2 + k] - tau_s[k]) <= 1e-9 * (1 + max_abs(tau_s, 3)),
                  "inverse dynamics at rest differs from the statics");
        CHECK(headscan_inverse_dynamics(q, dq, ddq, F, p, I, tau) == 0 && all_finite(tau, 5),
              "inverse dynamics not finite");
    }
}

int main(int argc, char **argv) {
    long cases = argc > 1 ? atol(argv[1]) : 3000;
    long reached = 0, recovered = 0, singular = 0, conv = 0, notconv = 0, valid = 0;
    rng_state = argc > 2 ? strtoull(argv[2], NULL, 10) : 1;
    if (getenv("RANDOM_DRIVER_ALL_FAILURES")) max_reports = 1L << 40;
    check_model(cases);
    check_igm(cases, &reached, &recovered);
    check_step(cases, &singular);
    check_trajectory(cases / 10, &conv, &notconv);
    check_intervals(cases, &valid);
    check_dynamics(cases / 10);
    CHECK(reached > cases, "too few reachable IGM cases");
    CHECK(recovered > cases / 2, "the IGM recovered too few random poses");
    CHECK(conv > 0 && notconv > 0, "trajectory cases not mixed");
    CHECK(valid > cases / 4, "too few valid intervals");
    printf("random_driver: %ld cases; igm reached %ld, recovered q %ld; singular steps %ld; "
           "trajectory samples converged %ld, not %ld; valid intervals %ld; failures %ld\n",
           cases, reached, recovered, singular, conv, notconv, valid, failures);
    return failures ? 1 : 0;
}
