/* A certificate for the head-clearance rows of headscan_path_residuals (symbolic/clearance.py):
 * whether the joint centres O2, O3, O4 at a pose are surely at least, or surely less than, the
 * limit h from the head's surface, decided from bounds that cost a few products and one square
 * root each, where the exact clearance iterates Newton's method (the validity tests of the grid
 * searches and of the interval march evaluate it at every point: 285 of 420 ns there). Where
 * neither bound decides, the caller evaluates the exact rows. Internal to the C sources
 * (headscan.c, headscan_grid.c); no part of the public API.
 *
 * In a joint's meridian plane (u = r >= 0, v = z - d) the surface is the upper half of the
 * ellipse G(u, v) = (u/a)^2 + (v/b)^2 = 1 and the wall u = a, v <= 0; the clearance is the least
 * distance to them, positive inside K (symbolic/clearance.py).
 *   At least H: the wall at least H away (a - u below the centre, the corner (a, 0) above it),
 *   and the arc at least H away: either -v >= H (the arc has v >= 0) or, by the
 *   mean value theorem on the segment to the nearest arc point q (G(q) = 1), where that segment
 *   would be shorter than H, 1 - G(u, v) <= M H with M = 2 sqrt((u + H)^2 / a^4 +
 *   (|v| + H)^2 / b^4) bounding |grad G| within H of the point; so 1 - G >= M H proves it.
 *   Less than H: the distance to a point of the surface is an upper bound: the corner (or the
 *   wall, below the centre), and where the point is inside the ellipse the point where the line
 *   along grad G meets it, if on the upper half.
 * Both decide only with CLEARANCE_MARGIN to spare, far above the exact clearance's error
 * (5e-12 m for any a / b from 1/100 to 100, symbolic/clearance.py) and the rounding here, so a
 * decision is the one the exact rows give: the searches' results are the same bit for bit
 * (tests/methods/test_grid.py holds them to a build with HEADSCAN_EXACT_CLEARANCE defined,
 * where the exact rows decide everywhere). */
#ifndef HEADSCAN_CLEARANCE_H
#define HEADSCAN_CLEARANCE_H

#include <math.h>
#include <string.h>

#include "headscan_model.h"

/* [m] a bound decides only this far from the limit. */
#define CLEARANCE_MARGIN 1e-9

/* b without the clearance limit into b_free: with it path_residuals computes the other rows
 * alone (the clearance rows are -inf, symbolic/constraints.py skipped_rows). */
static inline void bounds_without_clearance(const double *b, double *b_free) {
    memcpy(b_free, b, HEADSCAN_NBOUND * sizeof *b_free);
    b_free[HEADSCAN_BOUND_CLEARANCE_MIN] = -HUGE_VAL;
}

/* 1 if the point (u, v) of the meridian plane is surely at least h from the surface, -1 if
 * surely less, 0 if neither is certain (NaN: 0). */
static inline int clearance_side(double u, double v, double a, double b, double h) {
    /* The reciprocals are the same for the three centres of clearance_decided, where they are
     * computed once; a verdict's margin is far above what multiplying by them rounds. */
    const double ia = 1.0 / a, ib = 1.0 / b, ia2 = ia * ia, ib2 = ib * ib;
    const double G = (u * ia) * (u * ia) + (v * ib) * (v * ib);
    const double H = h + CLEARANCE_MARGIN, L = h - CLEARANCE_MARGIN, au = a - u;
    const int inside = u <= a && (v <= 0.0 || G <= 1.0);
    double wall;
    if (inside && (H <= 0.0 || (v <= 0.0 ? au >= H : au * au + v * v >= H * H))) {
        /* the wall at least H away, and the arc: for H > 0 compared squared, without the
         * square roots (the "surely at least" verdict of most points of the searches) */
        const double du = (u + H) * ia2, dv = (fabs(v) + H) * ib2, e = 1.0 - G;
        if (-v >= H) return 1;
        if (H > 0.0 ? e >= 0.0 && e * e >= 4.0 * (du * du + dv * dv) * (H * H)
                    : e >= 2.0 * sqrt(du * du + dv * dv) * H)
            return 1;
    }
    if (!inside) return (u > a || G > 1.0) && L > 0.0 ? -1 : 0; /* outside: negative; NaN: 0 */
    wall = v <= 0.0 ? au : sqrt(au * au + v * v);
    if (wall < L) return -1;
    if (G <= 1.0) {
        /* G(p + t n) = A t^2 + B t + C along n = grad G / |grad G|; B > 0 >= C: the root t >= 0
         * in the form without cancellation. n is normalised from the gradient divided by its
         * larger component: squared as it is, a gradient below 1e-154 (a point that near the
         * axis and z = d) underflowed, n came out longer than 1 and t, the distance only
         * where |n| = 1, understated it (hypothesis found a = b = 1, the centre, h = 1: "surely
         * nearer" where the clearance is 1) */
        const double gu = u / (a * a), gv = v / (b * b), m = fmax(fabs(gu), fabs(gv));
        if (m > 0.0) {
            const double su = gu / m, sv = gv / m, g = sqrt(su * su + sv * sv);
            const double nu = su / g, nv = sv / g;
            const double A = (nu / a) * (nu / a) + (nv / b) * (nv / b);
            const double B = 2.0 * (u * nu / (a * a) + v * nv / (b * b)), C = G - 1.0;
            const double t = -2.0 * C / (B + sqrt(B * B - 4.0 * A * C));
            if (v + t * nv >= 0.0 && t < L) return -1;
        }
    }
    return 0;
}

/* The joint centres rz ((r, z) of O2, O3, O4, 3 x 2 row-major; the head's cap from the bounds b
 * of headscan_path_residuals): 1 if all three are surely at least h from the surface, -1 if
 * one is surely nearer, 0 if the exact rows must decide. With h = clearance_min, the clearance
 * rows' verdict; with h = clearance_min - w, whether every clearance row is below w. The
 * searches take rz from headscan_pose_centres_at (the IGM's s3, c3, s4, c4, normalised: two
 * square roots), where headscan_igm_at and headscan_joint_centres_eval of its pose cost two
 * atan2 and two sincos; the two differ by rounding, far inside CLEARANCE_MARGIN. */
static inline int clearance_decided(const double *rz, const double *b, double h) {
#ifdef HEADSCAN_EXACT_CLEARANCE
    /* the tests' reference build: no verdict from the bounds, the exact rows everywhere */
    (void)rz, (void)b, (void)h;
    return 0;
#else
    const double a = b[HEADSCAN_BOUND_HEAD_A], bb = b[HEADSCAN_BOUND_HEAD_B];
    const double d = b[HEADSCAN_BOUND_HEAD_D];
    int k, all = 1;
    for (k = 0; k < 3; ++k) {
        const int side = clearance_side(rz[2 * k], rz[2 * k + 1] - d, a, bb, h);
        if (side < 0) return -1;
        all &= side > 0;
    }
    return all;
#endif
}

/* clearance_decided at the pose q (theta1, d2, theta3, theta4, theta5) and the parameters p. */
static inline int clearance_decided_at_pose(const double *q, const double *p, const double *b,
                                            double h) {
    double rz[6];
    headscan_joint_centres_eval(q, p, rz);
    return clearance_decided(rz, b, h);
}

#endif
