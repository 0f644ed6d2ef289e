/* The DP guess's stage step (ocp/methods/optimal/guess.py), shared by the path through a whole
 * cost matrix (headscan_ocp_dp_path, headscan_ocp_grid.c) and the one that evaluates each
 * stage's costs only where a path reaches (headscan_grid_path, headscan_grid.c), so that the
 * two find the same path. Internal to the optimiser's C sources; no part of the library. */
#ifndef HEADSCAN_OCP_DP_H
#define HEADSCAN_OCP_DP_H

#include <math.h>
#include <stddef.h>

/* For each grid point g of G, the least V[src] with |g - src| <= reach into best[g] (+inf
 * where none is below it) and that src into arg[g]: ties go to the step tried first (the
 * steps d = g - src from -reach up), a NaN V is no path. reach < 0 is no step. */
static inline void headscan_dp_best(int G, int reach, const double *V, double *best, int *arg) {
    int g, src;
    if (reach < 0) reach = -1; /* the ranges below stay empty, without overflow */
    for (g = 0; g < G; ++g) {
        /* the steps d = -reach, ..., reach in turn: src = g - d downwards, in the grid */
        const int top = g < G - reach ? g + reach : G - 1, bottom = g > reach ? g - reach : 0;
        double b = INFINITY;
        int a = 0;
        for (src = top; src >= bottom; --src)
            if (V[src] < b) {
                b = V[src];
                a = src;
            }
        best[g] = b; /* held in registers: stores through best and arg could alias V */
        arg[g] = a;
    }
}

/* A path's value at a point of cost `cost` reached at `best`: by the sum of its stage costs,
 * or (bottleneck) by their maximum. */
static inline double headscan_dp_value(double cost, double best, int bottleneck) {
    return bottleneck ? fmax(cost, best) : cost + best;
}

/* The path (S stages) that ends at the last stage's least V (the first of equals; V has a
 * finite point), back through back (S x G, row s the predecessors at stage s). */
static inline void headscan_dp_back(int S, int G, const double *V, const int *back, int *path) {
    int g, s, end = -1;
    for (g = 0; g < G; ++g)
        if (V[g] < INFINITY && (end < 0 || V[g] < V[end])) end = g;
    path[S - 1] = end;
    for (s = S - 1; s > 0; --s) path[s - 1] = back[(size_t)s * (size_t)G + (size_t)path[s]];
}

#endif
