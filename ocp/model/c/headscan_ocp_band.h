/* The band kernels of headscan_ocp_band.c that the interior point's loop (headscan_ocp_ipm.c)
 * calls, arguments as documented there; and the timing and counts that the loop and its
 * native evaluates (headscan_ocp_batch.c, headscan_ocp_band.c) share. headscan_ocp_band.c
 * includes it, so the compiler holds the two to each other. Private to the optimiser's
 * library. */
#ifndef HEADSCAN_OCP_BAND_H
#define HEADSCAN_OCP_BAND_H

#include <time.h>

/* Monotonic wall time [s]: the optimiser's timings of its band systems and evaluations. */
static inline double hs_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The first member of every context of an evaluate that headscan_ocp_ipm_solve calls in C
 * (headscan_ocp_spline_nlp_eval, headscan_ocp_band_model_eval): its calls and their seconds,
 * which headscan_ocp_native_count reads. */
typedef struct {
    double calls, seconds;
} hs_counts;

/* One more call, begun at t0 (hs_seconds). */
static inline void hs_counted(hs_counts *c, double t0) {
    c->calls += 1.0;
    c->seconds += hs_seconds() - t0;
}

void headscan_ocp_native_count(const void *ctx, double *out);

void headscan_ocp_ipm_dual_residual(int n, int kd, int rows, const int *start,
                                    const double *vals, int sides, const int *row,
                                    const double *sign, const double *z, const double *g,
                                    double *work, double *rd);
int headscan_ocp_ipm_factor(int n, int kd, int rows, const int *start, const double *vals,
                            int sides, const int *row, const double *zs, const double *H,
                            double delta, double *weight, double *ab);
void headscan_ocp_ipm_direction(int n, int kd, int rows, const int *start, const double *vals,
                                int sides, const int *row, const double *sign,
                                const double *s, const double *z, const double *zs,
                                const double *rp, const double *rd, const double *L,
                                double target, const double *corr, double tau, double *work,
                                double *ts, double *dx, double *Adx, double *ds, double *dz,
                                double *alpha, int correctors, double *spare);

#endif
