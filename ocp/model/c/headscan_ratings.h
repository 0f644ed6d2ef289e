/* A certificate for the torque-rating rows of headscan_path_residuals (symbolic/constraints.py):
 * whether |tau_i| <= tau_i_max surely holds at a pose, or surely fails, from torques of the
 * generated headscan_pose_screen (one pose for the ratings', joints' and clearance's
 * certificates), which differ from path_residuals' own by rounding alone (the same holding
 * torques at the same normalised s3, c3, s4, c4). Where it cannot decide, the caller evaluates
 * the exact rows. Internal to the C sources (headscan_grid.c, headscan.c); no part of the
 * public API. */
#ifndef HEADSCAN_RATINGS_H
#define HEADSCAN_RATINGS_H

#include <math.h>

#include "headscan_clearance.h"
#include "headscan_joints.h"
#include "headscan_model.h"

/* [N m] a verdict is taken only this far from a rating: far above the two torques' rounding
 * (about 1e-15 of the torque). */
#define RATING_MARGIN 1e-9

/* 1 if every rating row (b's tau3..5_max; counts[k]: whether rating k's row counts) surely
 * holds for the torques tau, -1 if one surely fails, 0 if neither is certain (NaN: 0). */
static inline int ratings_decided(const double *tau, const double *b, const int *counts) {
#ifdef HEADSCAN_EXACT_RATINGS
    /* the tests' reference build: no verdict from the screen, the exact rows everywhere */
    (void)tau, (void)b, (void)counts;
    return 0;
#else
    int k, all = 1;
    for (k = 0; k < 3; ++k) {
        const double r = fabs(tau[k]) - b[HEADSCAN_BOUND_TAU3_MAX + k];
        if (!counts[k]) continue;
        if (r > RATING_MARGIN) return -1;
        all &= r <= -RATING_MARGIN;
    }
    return all;
#endif
}

/* The searches' verdict from the rows sc of headscan_pose_screen at a d2 where the reach and
 * theta1 rows hold: 0 or 1 where the ratings' (counts as for ratings_decided), the joints' and,
 * with clear, the clearance's certificates decide validity; 2 where all but the clearance rows
 * surely hold and its certificate cannot decide; -1 where the exact rows must. */
static inline int screen_decided(const double *sc, const double *b, const int *counts,
                                 int clear) {
    int k = ratings_decided(sc, b, counts);
    if (k <= 0) return k < 0 ? 0 : -1;
    k = joints_decided(sc + 3, b);
    if (k <= 0) return k < 0 ? 0 : -1;
    if (!clear) return 1;
    k = clearance_decided(sc + 8, b, b[HEADSCAN_BOUND_CLEARANCE_MIN]);
    return k ? k > 0 : 2;
}

#endif
