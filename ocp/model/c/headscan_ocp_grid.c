/* The OCP's grid work in C: the DP guess's stage costs and path (ocp/methods/optimal/guess.py)
 * and the valid d2 intervals near a guess (ocp/methods/problem.py). Not part of the embeddable
 * library (libheadscan); compiled into the optimiser's library with headscan_ocp_batch.c. */
#include <math.h>
#include <stddef.h>

#include "headscan.h"
#include "headscan_model.h"

/* 1 where every row of r (n) is <= 0 (NaN fails). */
static int rows_hold(const double *r, int n) {
    int k, ok = 1;
    for (k = 0; k < n; ++k) ok &= r[k] <= 0.0;
    return ok;
}

/* The stage cost of one grid point: the criterion (eq. 24), or with ratings (kind 1) the
 * largest |tau_i| / rating_i (eq. 23); +inf where d2 is not valid. pose_only: no row beyond
 * the pose rows can bind under b, so the pose rows at the IGM pose decide; else the whole rows
 * decide where the pose rows hold. */
static double point_cost(const double *X, const double *F, double d2, double si, double sj,
                         const double *p, const double *b, int pose_only, int kind,
                         const double *ratings) {
    double q[6], r[HEADSCAN_NRESIDUAL], out[3];
    int k;
    headscan_igm_eval(X, d2, si, sj, p, q);
    /* The pose rows first: most invalid points fail them, before the torques and clearances. */
    headscan_pose_residuals_eval(q, q + 5, b, r);
    if (!rows_hold(r, HEADSCAN_NPOSE_RESIDUAL)) return INFINITY;
    if (!pose_only) {
        headscan_path_residuals_eval(X, F, d2, si, sj, p, b, r);
        if (!rows_hold(r, HEADSCAN_NRESIDUAL)) return INFINITY;
    }
    if (kind == 0) {
        headscan_criterion_eval(q, F, p, out);
        return out[0];
    }
    headscan_static_torques_eval(q, F, p, out);
    for (k = 0; k < 3; ++k) out[k] = fabs(out[k]) / ratings[k];
    return fmax(out[0], fmax(out[1], out[2]));
}

/* cost (S x G, row-major) of the DP stages: stage s has task X + 4 s and force F + 3 s, grid
 * (G) the d2 values, b the bound vector. Stops at the first stage with no valid grid point and
 * returns its index (the rows after it are not written); -1 if every stage has one. */
int headscan_ocp_stage_costs(int S, int G, const double *X, const double *F, const double *grid,
                             const double *p, const double *b, double si, double sj,
                             int pose_only, int kind, const double *ratings, double *cost) {
    int s, g;
    for (s = 0; s < S; ++s) {
        double *row = cost + (size_t)s * (size_t)G;
        int any = 0;
        for (g = 0; g < G; ++g) {
            row[g] = point_cost(X + 4 * (size_t)s, F + 3 * (size_t)s, grid[g], si, sj, p, b,
                                pose_only, kind, ratings);
            any |= row[g] < INFINITY;
        }
        if (!any) return s;
    }
    return -1;
}

/* The cheapest path through cost (S x G) with |step| <= reach grid points per stage: by the
 * sum of its stage costs, or (bottleneck) by their maximum. Writes path (S) and returns -1, or
 * returns the first stage no path reaches; -2 if S or G is below 1. V and best: 2 G doubles of
 * work; back: S x G ints. Ties go to the step tried first (from -reach up); a NaN cost is no
 * path. */
int headscan_ocp_dp_path(int S, int G, const double *cost, int reach, int bottleneck,
                         double *work, int *back, int *path) {
    double *V = work, *best = work + G;
    int s, g, d, any = 0, end = -1;
    if (S < 1 || G < 1) return -2;
    for (g = 0; g < G; ++g) {
        V[g] = cost[g];
        any |= V[g] < INFINITY;
    }
    if (!any) return 0;
    for (s = 1; s < S; ++s) {
        const double *row = cost + (size_t)s * (size_t)G;
        int *arg = back + (size_t)s * (size_t)G;
        any = 0;
        for (g = 0; g < G; ++g) {
            best[g] = INFINITY;
            arg[g] = 0;
            for (d = -reach; d <= reach; ++d) {
                const int src = g - d;
                if (src >= 0 && src < G && V[src] < best[g]) {
                    best[g] = V[src];
                    arg[g] = src;
                }
            }
        }
        for (g = 0; g < G; ++g) {
            V[g] = bottleneck ? fmax(row[g], best[g]) : row[g] + best[g];
            any |= V[g] < INFINITY;
        }
        if (!any) return s;
    }
    for (g = 0; g < G; ++g)
        if (V[g] < INFINITY && (end < 0 || V[g] < V[end])) end = g;
    path[S - 1] = end;
    for (s = S - 1; s > 0; --s) path[s - 1] = back[(size_t)s * (size_t)G + (size_t)path[s]];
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
        const int rc = headscan_valid_interval(X + 4 * at, F + 3 * at, d2[s], i, j, p, b,
                                               lo_in[s], hi_in[s], step, tol, lo + s, hi + s);
        if (rc == HEADSCAN_BAD_ARGUMENT) return rc;
        ok[s] = rc == 0;
        invalid += !ok[s];
    }
    return invalid;
}
