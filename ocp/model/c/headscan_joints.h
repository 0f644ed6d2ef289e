/* A certificate for the joint-range rows of headscan_path_residuals (symbolic/constraints.py):
 * whether theta3, theta4 and theta5 = alpha_arm - theta3 - theta4 at the IGM pose of d2 are
 * surely inside their ranges, or one of them surely outside, decided from positive multiples of
 * atan2's arguments (the generated headscan_joint_arguments_at, without a division) by an
 * arctangent of a division and six products whose error is bounded, where the rows' two atan2
 * from libm were half of a validity test of the interval march and of the DP's grid. Where
 * neither is certain the caller evaluates the exact rows. Internal to the C sources
 * (headscan.c, headscan_grid.c); no part of the public API.
 *
 * Both verdicts are taken only with JOINT_MARGIN to spare beyond the arctangent's error bound,
 * far above the rounding of the exact rows, so a verdict is the one the exact rows give (and
 * none where s4 is below JOINT_MIN_S4, near the straight and the folded arm, where the rows'
 * own s4 = sqrt(1 - c4^2) magnifies c4's rounding beyond any margin): the searches' results
 * are the same bit for bit (tests/methods/test_grid.py holds them to a build with
 * HEADSCAN_EXACT_JOINTS defined, where the exact rows decide everywhere; tests/model/
 * test_joints.py holds the arctangent to atan2 and the verdicts to the exact rows). */
#ifndef HEADSCAN_JOINTS_H
#define HEADSCAN_JOINTS_H

#include <math.h>

#include "headscan_model.h"

/* [rad] a bound on |joint_atan2(y, x) - atan2(y, x)|: six times the polynomial's largest error
 * on [0, 1] (1.7e-6, at t = 0.877). */
#define JOINT_ATAN_ERROR 1e-5
/* [rad] a verdict is taken only this far beyond the error bound. */
#define JOINT_MARGIN 1e-9
/* No verdict where |s4| is below this (|c4| above 0.9999995): there an error e in c4 moves
 * theta4 by up to e / |s4|, and c4's rounding differs between the two computations. */
#define JOINT_MIN_S4 1e-3

/* Every joint range of the bound vector b opened (theta_min -inf, theta_max +inf): with it
 * path_residuals computes the other rows alone (the joint-range rows are -inf,
 * symbolic/constraints.py skipped_rows), without the joint angles' two atan2. */
static inline void open_joint_ranges(double *b) {
    int k;
    for (k = HEADSCAN_BOUND_THETA3_MIN; k < HEADSCAN_BOUND_TAU3_MAX; k += 2) {
        b[k] = -HUGE_VAL;
        b[k + 1] = HUGE_VAL;
    }
}

/* atan2(y, x) to within JOINT_ATAN_ERROR: the odd polynomial of degree 11 for atan on [0, 1]
 * (Abramowitz and Stegun 4.4.49's form), reflected into the octant and quadrant of (x, y); the
 * branch cut as atan2's, by the sign bit of y (atan2(-0.0, -1) = -pi). NaN where x and y are
 * both zero or either is not finite. */
static inline double joint_atan2(double y, double x) {
    const double ax = fabs(x), ay = fabs(y);
    const double big = ax > ay ? ax : ay, small = ax > ay ? ay : ax;
    double t, t2, a;
    if (!(big > 0.0 && big < HUGE_VAL) || isnan(small)) return NAN;
    t = small / big;
    t2 = t * t;
    a = t * (0.99997726 + t2 * (-0.33262347 + t2 * (0.19354346 + t2 * (-0.11643287 +
             t2 * (0.05265332 + t2 * -0.01172120)))));
    if (ay > ax) a = 1.57079632679489661923 - a;
    if (x < 0.0) a = 3.14159265358979323846 - a;
    return signbit(y) ? -a : a;
}

/* 1 if every joint-range row (b's theta3..5 ranges) is surely <= 0 at the pose of the joint
 * arguments j (headscan_joint_arguments: u3, v3, u4, v4, alpha_arm, with theta3 =
 * atan2(u3, v3) and theta4 = atan2(u4, v4)), -1 if one is surely > 0, 0 if the exact rows
 * must decide (NaN, or |s4| below JOINT_MIN_S4: 0). The rows as path_residuals forms them:
 * theta_min - theta and theta - theta_max. */
static inline int joints_decided(const double *j, const double *b) {
#ifdef HEADSCAN_EXACT_JOINTS
    /* the tests' reference build: no verdict from the bound, the exact rows everywhere */
    (void)j, (void)b;
    return 0;
#else
    const double t3 = joint_atan2(j[0], j[1]), t4 = joint_atan2(j[2], j[3]);
    const double theta[3] = {t3, t4, j[4] - t3 - t4};
    /* theta5 carries both arctangents' errors */
    const double error[3] = {JOINT_ATAN_ERROR + JOINT_MARGIN, JOINT_ATAN_ERROR + JOINT_MARGIN,
                             2.0 * JOINT_ATAN_ERROR + JOINT_MARGIN};
    int k, all = 1;
    /* |s4| >= |u4| / (|u4| + |v4|): no squares to underflow (hypothesis found u4 = 0 passing
     * against v4 = 1e-300) */
    if (!(fabs(j[2]) > JOINT_MIN_S4 * (fabs(j[2]) + fabs(j[3])))) return 0;
    for (k = 0; k < 3; ++k) {
        const double lo = b[HEADSCAN_BOUND_THETA3_MIN + 2 * k] - theta[k];
        const double hi = theta[k] - b[HEADSCAN_BOUND_THETA3_MIN + 2 * k + 1];
        if (lo > error[k] || hi > error[k]) return -1;
        all &= lo <= -error[k] && hi <= -error[k];
    }
    return all;
#endif
}

#endif
