/* The band kernels of headscan_ocp_band.c that the interior point's loop (headscan_ocp_ipm.c)
 * calls; arguments as documented there. headscan_ocp_band.c includes it, so the compiler holds
 * the two to each other. Private to the optimiser's library. */
#ifndef HEADSCAN_OCP_BAND_H
#define HEADSCAN_OCP_BAND_H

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
