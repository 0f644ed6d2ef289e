/* The OCP's grid work in C: the DP guess's path (ocp/methods/optimal/guess.py; its stage costs
 * are headscan_grid_costs, ocp/model/c/headscan_grid.c) and the valid d2 intervals near a guess
 * (ocp/methods/problem.py). Not part of the embeddable library (libheadscan); compiled into
 * the optimiser's library with headscan_ocp_batch.c. */
#include <math.h>
#include <stddef.h>

#include "headscan.h"
#include "headscan_model.h"
#include "headscan_ocp_dp.h"
#include "headscan_samples.h"

/* The cheapest path through cost (S x G) with |step| <= reach grid points per stage: by the
 * sum of its stage costs, or (bottleneck) by their maximum. Writes path (S) and returns -1, or
 * returns the first stage no path reaches; -2 if S or G is below 1. V and best: 2 G doubles of
 * work; back: S x G ints. Ties go to the step tried first (from -reach up); a NaN cost is no
 * path (the stage step: headscan_ocp_dp.h). */
int headscan_ocp_dp_path(int S, int G, const double *cost, int reach, int bottleneck,
                         double *work, int *back, int *path) {
    double *V = work, *best = work + G;
    int s, g, any = 0;
    if (S < 1 || G < 1) return -2;
    for (g = 0; g < G; ++g) {
        V[g] = cost[g];
        any |= V[g] < INFINITY;
    }
    if (!any) return 0;
    for (s = 1; s < S; ++s) {
        const double *row = cost + (size_t)s * (size_t)G;
        headscan_dp_best(G, reach, V, best, back + (size_t)s * (size_t)G);
        any = 0;
        for (g = 0; g < G; ++g) {
            V[g] = headscan_dp_value(row[g], best[g], bottleneck);
            any |= V[g] < INFINITY;
        }
        if (!any) return s;
    }
    headscan_dp_back(S, G, V, back, path);
    return -1;
}

/* headscan_valid_interval at each of n samples, searched within [lo_in, hi_in] of its own:
 * ok[s] = 1 and lo, hi the valid interval around d2 clipped to that window, else ok[s] = 0.
 * Returns the number of samples without one, or HEADSCAN_BAD_ARGUMENT (see headscan.h). */
int headscan_ocp_windows(int n, const double *X, const double *F, const double *d2, int i,
                         int j, const double *p, const double *b, const double *lo_in,
                         const double *hi_in, double step, double tol, double *lo, double *hi,
                         int *ok) {
    int s, invalid = 0;
    for (s = 0; s < n; ++s) {
        const size_t at = (size_t)s;
        if (headscan_repeats(X, F, at) && headscan_repeats_value(d2, at) &&
            headscan_repeats_value(lo_in, at) && headscan_repeats_value(hi_in, at)) {
            lo[s] = lo[s - 1]; /* a dwell: the same search */
            hi[s] = hi[s - 1];
            ok[s] = ok[s - 1];
        } else {
            const int rc = headscan_valid_interval(X + 4 * at, F + 3 * at, d2[s], i, j, p, b,
                                                   lo_in[s], hi_in[s], step, tol, lo + s,
                                                   hi + s);
            if (rc == HEADSCAN_BAD_ARGUMENT) return rc;
            ok[s] = rc == 0;
        }
        invalid += !ok[s];
    }
    return invalid;
}
