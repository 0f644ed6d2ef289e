/* headscan: closed-form model of the NDT manipulator for a VVER-1000 reactor head.
 *
 * Plain C99, libm only, no allocation, no global state: every function is thread-safe.
 *
 * Conventions
 *   q  = [theta1, d2, theta3, theta4, theta5]   joint coordinates [rad, m, rad, rad, rad]
 *   X  = [x, y, z, alpha]                       probe tip in F0 [m] and probe-axis angle [rad]
 *        headscan_dgm returns alpha_arm = theta3 + theta4 + theta5 (report eq. 5), the angle in
 *        the arm's plane. headscan_igm takes the physical task: alpha measured from z0 towards
 *        the tip's outward radial direction; on branch i = 1 alpha_arm = alpha, on i = 2 the
 *        table is turned by pi and alpha_arm = -alpha.
 *   F  = contact force ON the end effector BY the head, in F0 [N] (F = -f_reac v, eq. 16).
 *   p  = model parameters, HEADSCAN_NPARAM doubles in this order:
 *          0 L1   1 L2   2 L3   3 L4                    link lengths [m]
 *          4 m3   5 c3x  6 c3y  7 c3z                   link 3 mass [kg], CoM in F3 [m]
 *          8 m4   9 c4x 10 c4y 11 c4z                   link 4
 *         12 m5  13 c5x 14 c5y 15 c5z                   link 5 without payload
 *         16 M                                          payload, point mass at the tip [kg]
 *   Matrices are row-major.
 */
#ifndef HEADSCAN_H
#define HEADSCAN_H

#ifdef __cplusplus
extern "C" {
#endif

/* HEADSCAN_NPARAM (entries of p), HEADSCAN_NBOUND (entries of b) and HEADSCAN_NRESIDUAL come
 * from the generated header, so they always match the derivation. */
#include "headscan_model.h"

/* Direct geometric model (eq. 5): X = [x, y, z, alpha_arm]. */
void headscan_dgm(const double *q, const double *p, double *X);

/* Jacobian J = dX/dq (eq. 17), 4x5 row-major. */
void headscan_jacobian(const double *q, const double *p, double *J);

/* Inverse geometric model (eq. 7-10) for the physical task X at the redundant d2, branch
 * i, j in {1, 2}. Returns 0 on success; 1 if unreachable (|c4| > 1); -1 for a bad branch.
 * q is left untouched unless the call succeeds. */
int headscan_igm(const double *X, double d2, int i, int j, const double *p, double *q);

/* Static holding torques of joints 3-5 with gravity and the contact force F (eq. 23) [N m]. */
void headscan_static_torques(const double *q, const double *F, const double *p, double *tau);

/* Gradient of tau3^2 + tau4^2 + tau5^2 with respect to q (5); dw/dq of eq. 26 is its negative. */
void headscan_criterion_gradient(const double *q, const double *F, const double *p, double *g);

/* One gradient-projection step of eq. 26 towards Xd (in the DGM's coordinates, alpha_arm):
 * q_next = q + J+ K (Xd - DGM(q)) + (I - J+ J) k0 dw/dq. Returns 0, or 1 if J J^T is singular. */
int headscan_pointwise_step(const double *q, const double *Xd, const double *F, const double *p,
                            double K, double k0, double *q_next);

/* The report's pointwise method over a trajectory: n samples of the physical task X (n x 4) and
 * force F (n x 3), branch i (for alpha_arm), start pose q0. Each sample iterates eq. 26 from the
 * previous sample's result until |dq| < tol or max_iter steps. Writes Q (n x 5) and the steps
 * used per sample (max_iter + 1 where the rule was not met). Returns the number of samples that
 * did not converge (0: all did), or -(k + 1) if J J^T became singular at sample k. */
int headscan_pointwise_trajectory(int n, const double *X, int i, const double *F, const double *p,
                                  const double *q0, double K, double k0, double tol,
                                  int max_iter, double *Q, int *iterations);

/* The valid d2 interval around d2 on branch (i, j) for the task X (4) and contact force F (3)
 * of one sample: the widest [lo, hi] in [d2_min, d2_max] containing d2 where every per-sample
 * constraint holds. The constraints are the rows of the generated path residuals
 * (symbolic/constraints.py), bounded by b (HEADSCAN_NBOUND entries, in this order):
 *   c4_max                           reach, |c4| <= c4_max
 *   theta1_min, theta1_max           table angle, modulo 2 pi (a range 2 pi wide or more: none)
 *   theta3_min, theta3_max, ... theta5_min, theta5_max    [rad] (-HUGE_VAL / HUGE_VAL: none)
 *   tau3_max, tau4_max, tau5_max     torque ratings [N m] (HUGE_VAL: none)
 * Marches outward in steps of `step` [m] and bisects the first invalid step to `tol` [m]; an
 * invalid gap narrower than `step` can be missed. Returns 0, 1 if d2 itself is not valid, or -1
 * for bad arguments (a branch not in {1, 2}, step <= 0, tol < 0, d2_min > d2_max, or NaN among
 * them); lo and hi are left untouched unless it returns 0. */
int headscan_valid_interval(const double *X, const double *F, double d2, int i, int j,
                            const double *p, const double *b, double d2_min, double d2_max,
                            double step, double tol, double *lo, double *hi);

/* headscan_valid_interval for n samples: X (n x 4), F (n x 3), d2 (n), lo and hi (n), ok (n: 1
 * where headscan_valid_interval returned 0, else 0 with lo, hi untouched). */
void headscan_valid_intervals(int n, const double *X, const double *F, const double *d2, int i,
                              int j, const double *p, const double *b, double d2_min,
                              double d2_max, double step, double tol, double *lo, double *hi,
                              int *ok);

#ifdef __cplusplus
}
#endif

#endif /* HEADSCAN_H */
