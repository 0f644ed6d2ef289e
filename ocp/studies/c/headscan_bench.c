/* Benchmark of the headscan C library (driven by symbolic/cbench.py).
 *
 * Reads from stdin, whitespace-separated:
 *     n                           number of poses
 *     p[HEADSCAN_NPARAM]          model parameters
 *     K k0                        gains of the pointwise step
 *     n x (q[5] Xd[4] F[3])       poses, targets of the step (alpha_arm), contact forces
 * Usage: headscan_bench RUNS MIN_RUN_MS. For each function, the calls over all n poses are
 * repeated until one run lasts at least MIN_RUN_MS (calibrated once), RUNS times; prints
 *     <name> ns_per_call <median> runs <ns> <ns> ...
 * for headscan_dgm, headscan_jacobian, headscan_static_torques, headscan_pointwise_step and
 * "all_four" (the four calls in one loop, per pose), then "sink <value>". Every result feeds a
 * volatile sink, and the library is a separate translation unit, so no call can be removed.
 */
#define _POSIX_C_SOURCE 199309L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "headscan.h"

#define MAX_POSES 100000
#define MAX_RUNS 101

static int n;
static double P[HEADSCAN_NPARAM], K, k0;
static double *Q, *XD, *F;
static volatile double sink;

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

/* One sweep over the poses of function `which`; returns nothing, feeds the sink. */
static void sweep(int which) {
    double out[20], q_next[5], acc = 0.0;
    int k;
    switch (which) {
    case 0:
        for (k = 0; k < n; ++k) {
            headscan_dgm(Q + 5 * k, P, out);
            acc += out[0];
        }
        break;
    case 1:
        for (k = 0; k < n; ++k) {
            headscan_jacobian(Q + 5 * k, P, out);
            acc += out[7];
        }
        break;
    case 2:
        for (k = 0; k < n; ++k) {
            headscan_static_torques(Q + 5 * k, F + 3 * k, P, out);
            acc += out[1];
        }
        break;
    case 3:
        for (k = 0; k < n; ++k) {
            acc += headscan_pointwise_step(Q + 5 * k, XD + 4 * k, F + 3 * k, P, K, k0, q_next);
            acc += q_next[1];
        }
        break;
    default:
        for (k = 0; k < n; ++k) {
            headscan_dgm(Q + 5 * k, P, out);
            acc += out[0];
            headscan_jacobian(Q + 5 * k, P, out);
            acc += out[7];
            headscan_static_torques(Q + 5 * k, F + 3 * k, P, out);
            acc += out[1];
            acc += headscan_pointwise_step(Q + 5 * k, XD + 4 * k, F + 3 * k, P, K, k0, q_next);
            acc += q_next[1];
        }
    }
    sink += acc;
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int read_doubles(double *v, int count) {
    int k;
    for (k = 0; k < count; ++k)
        if (scanf("%lf", v + k) != 1) return 1;
    return 0;
}

int main(int argc, char **argv) {
    static const char *names[5] = {"headscan_dgm", "headscan_jacobian",
                                   "headscan_static_torques", "headscan_pointwise_step",
                                   "all_four"};
    double min_run_ns, runs_ns[MAX_RUNS], sorted[MAX_RUNS], gains[2];
    int runs, which, r, k;
    if (argc != 3) {
        fprintf(stderr, "usage: headscan_bench RUNS MIN_RUN_MS < poses\n");
        return 2;
    }
    runs = atoi(argv[1]);
    min_run_ns = 1e6 * atof(argv[2]);
    if (runs < 1 || runs > MAX_RUNS || !(min_run_ns > 0)) {
        fprintf(stderr, "headscan_bench: RUNS in 1..%d and MIN_RUN_MS > 0\n", MAX_RUNS);
        return 2;
    }
    if (scanf("%d", &n) != 1 || n < 1 || n > MAX_POSES || read_doubles(P, HEADSCAN_NPARAM) ||
        read_doubles(gains, 2)) {
        fprintf(stderr, "headscan_bench: bad input header\n");
        return 2;
    }
    K = gains[0];
    k0 = gains[1];
    Q = malloc(sizeof(double) * 5 * (size_t)n);
    XD = malloc(sizeof(double) * 4 * (size_t)n);
    F = malloc(sizeof(double) * 3 * (size_t)n);
    if (!Q || !XD || !F) {
        fprintf(stderr, "headscan_bench: out of memory\n");
        return 2;
    }
    for (k = 0; k < n; ++k)
        if (read_doubles(Q + 5 * k, 5) || read_doubles(XD + 4 * k, 4) ||
            read_doubles(F + 3 * k, 3)) {
            fprintf(stderr, "headscan_bench: bad pose %d\n", k);
            return 2;
        }
    for (which = 0; which < 5; ++which) {
        double t0, one;
        long sweeps, s;
        sweep(which); /* warm up caches and branch predictors */
        t0 = now_ns();
        sweep(which);
        one = now_ns() - t0;
        sweeps = (long)(min_run_ns / (one > 1.0 ? one : 1.0)) + 1;
        for (r = 0; r < runs; ++r) {
            t0 = now_ns();
            for (s = 0; s < sweeps; ++s) sweep(which);
            runs_ns[r] = (now_ns() - t0) / ((double)sweeps * n);
        }
        memcpy(sorted, runs_ns, sizeof(double) * (size_t)runs);
        qsort(sorted, (size_t)runs, sizeof(double), compare);
        printf("%s ns_per_call %.6g runs", names[which],
               runs % 2 ? sorted[runs / 2] : 0.5 * (sorted[runs / 2 - 1] + sorted[runs / 2]));
        for (r = 0; r < runs; ++r) printf(" %.6g", runs_ns[r]);
        printf(" calls_per_run %ld\n", sweeps * n);
    }
    printf("sink %.17g\n", sink);
    free(Q);
    free(XD);
    free(F);
    return 0;
}
