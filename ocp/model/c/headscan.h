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
 *   I  = inertias of links 3-5 at their CoM in F_i [kg m^2], HEADSCAN_NINERTIA doubles:
 *          0-5 I3xx I3xy I3xz I3yy I3yz I3zz,  6-11 the same for link 4,
 *          12-17 the same for link 5 without the payload (symbolic/parameters.py INERTIA_NAMES)
 *   Matrices are row-major.
 *
 * The contract (README.md, "Contract")
 *   Pointers: every pointer argument must point to the documented number of doubles (ints);
 *     none may be NULL, except the per-sample arrays of the two drivers over many samples
 *     (headscan_pointwise_trajectory, headscan_valid_intervals) when n == 0. A NULL where none is allowed returns HEADSCAN_BAD_ARGUMENT (nothing written).
 *     Outputs must not overlap inputs unless stated (headscan_pointwise_step: q_next may be q).
 *   Values: any double may be passed. p's physical range (L1..L4 > 0, masses >= 0) is not
 *     checked by the one-pose functions; a function reads only the entries of p its result
 *     depends on (c3z, c4z, c5z: only headscan_inverse_dynamics). The drivers over many
 *     samples check every entry of p (finite) at entry.
 *   Status: every function returns an int status and never loops without bound:
 *      0                       success: every output is finite;
 *      1                       no finite answer at these inputs (a NaN or infinite input that
 *                              the result depends on, an overflow, or the case named below);
 *     HEADSCAN_BAD_ARGUMENT    an argument outside its documented range (NULL, a branch not in
 *                              {1, 2}, a non-positive step, NaN bounds, ...);
 *     the two drivers over many samples return counts, documented with them.
 *   Outputs: the evaluations (headscan_dgm, _jacobian, _static_torques, _criterion_gradient,
 *     _inverse_dynamics) always write their output and return 1 if an entry of it is not
 *     finite. The others (headscan_igm, _pointwise_step, _valid_interval) leave their outputs
 *     untouched unless they return 0. Nothing is written for HEADSCAN_BAD_ARGUMENT.
 */
#ifndef HEADSCAN_H
#define HEADSCAN_H

#include <limits.h>

#ifdef __cplusplus
extern "C" {
#endif

/* HEADSCAN_NPARAM (entries of p), HEADSCAN_NBOUND (entries of b) and HEADSCAN_NRESIDUAL come
 * from the generated header, so they always match the derivation. */
#include "headscan_model.h"

#ifndef HEADSCAN_NINERTIA
#define HEADSCAN_NINERTIA 18 /* entries of I: six per link 3, 4, 5 */
#endif

/* Status of an argument outside its documented range (all functions but
 * headscan_pointwise_trajectory, whose negative codes name a sample). */
#define HEADSCAN_BAD_ARGUMENT (-1)
/* headscan_pointwise_trajectory's status for an argument outside its documented range: below
 * every -(k + 1) it returns for a sample k, since n <= INT_MAX. */
#define HEADSCAN_TRAJECTORY_BAD_ARGUMENT INT_MIN
/* headscan_valid_interval marches at most this many steps in each direction: a `step` shorter
 * than the distance to the stroke's end over HEADSCAN_MAX_MARCH is lengthened to it. */
#define HEADSCAN_MAX_MARCH 65536

/* Direct geometric model (eq. 5): X = [x, y, z, alpha_arm] (4) of q (5).
 * Returns 0, 1 if an entry of X is not finite (X written in any case), HEADSCAN_BAD_ARGUMENT if
 * a pointer is NULL. */
int headscan_dgm(const double *q, const double *p, double *X);

/* Jacobian J = dX/dq (eq. 17), 4x5 row-major (20). Status as headscan_dgm. */
int headscan_jacobian(const double *q, const double *p, double *J);

/* Inverse geometric model (eq. 7-10) for the physical task X (4) at the redundant d2 on branch
 * i, j, writing q (5).
 *   i, j    1 or 2, else HEADSCAN_BAD_ARGUMENT
 *   X, d2   any double; unreachable or non-finite values give 1
 * Returns 0 on success; 1 if unreachable (|c4| > 1) or if q would not be finite: a NaN or
 * infinite input, an overflow, or a pose with theta3 undefined (L2 = L3 and the wrist centre on
 * joint 3's axis); HEADSCAN_BAD_ARGUMENT for a bad branch or a NULL pointer. q is left untouched
 * unless the call returns 0. */
int headscan_igm(const double *X, double d2, int i, int j, const double *p, double *q);

/* Static holding torques tau (3) of joints 3-5 with gravity and the contact force F (3)
 * (eq. 23) [N m]. Status as headscan_dgm. */
int headscan_static_torques(const double *q, const double *F, const double *p, double *tau);

/* Gradient g (5) of tau3^2 + tau4^2 + tau5^2 with respect to q; dw/dq of eq. 26 is its
 * negative. Status as headscan_dgm. */
int headscan_criterion_gradient(const double *q, const double *F, const double *p, double *g);

/* Inverse dynamics (recursive Newton-Euler) of the whole chain, for a controller's
 * feed-forward: tau (5) of joints 1-5 [N m; N for the linear axis d2] that produce the joint
 * accelerations ddq (5) at the pose q (5) and joint velocities dq (5) [rad/s, m/s; rad/s^2,
 * m/s^2] against gravity (g0 = 9.81 m/s^2 along -z0) and the contact force F (3, ON the end
 * effector BY the head, in F0, acting at the tip), with the inertias I (HEADSCAN_NINERTIA, see
 * above; link 5 without the payload, which is the point mass M = p[16] at the tip). The table
 * and the carriage (links 1, 2) are massless. With dq = ddq = 0, tau[2..4] equals
 * headscan_static_torques. Status as headscan_dgm. */
int headscan_inverse_dynamics(const double *q, const double *dq, const double *ddq,
                              const double *F, const double *p, const double *I, double *tau);

/* One gradient-projection step of eq. 26 towards Xd (4, in the DGM's coordinates, alpha_arm):
 * q_next = q + J+ K (Xd - DGM(q)) + (I - J+ J) k0 dw/dq, with the gains K, k0 (any doubles).
 * Returns 0; 1 if J J^T is singular (a Cholesky pivot <= 1e-14) or q_next would not be finite
 * (a NaN or infinite input, an overflow); HEADSCAN_BAD_ARGUMENT if a pointer is NULL. q_next
 * (5) may be q; it is left untouched unless the call returns 0. */
int headscan_pointwise_step(const double *q, const double *Xd, const double *F, const double *p,
                            double K, double k0, double *q_next);

/* The report's pointwise method over a trajectory: n samples of the physical task X (n x 4) and
 * force F (n x 3), branch i (for alpha_arm), start pose q0 (5). Each sample iterates eq. 26
 * (headscan_pointwise_step) from the previous sample's result until |dq| < tol or max_iter
 * steps. Writes Q (n x 5) and the steps used per sample in iterations (n; max_iter + 1 where
 * the rule was not met). At most n * max_iter steps: it always returns.
 *   n         0 <= n; X, F, Q, iterations may be NULL if n == 0
 *   i         1 or 2
 *   p, q0     every entry finite (all HEADSCAN_NPARAM entries of p are checked)
 *   K, k0     finite
 *   tol       0 < tol (+inf: one step per sample)
 *   max_iter  1 <= max_iter <= INT_MAX - 1
 * Returns
 *   >= 0        the number of samples that did not converge (0: all did);
 *   -(k + 1)    the step failed at sample k (0 <= k < n): J J^T singular there, or the next
 *               iterate not finite (a NaN or infinite X or F at sample k, or an iteration that
 *               diverged, e.g. K > 2). Rows 0..k-1 are written as usual; row k of Q holds the
 *               last (finite) iterate and iterations[k] the number of the step that failed;
 *               later rows are untouched;
 *   HEADSCAN_TRAJECTORY_BAD_ARGUMENT (INT_MIN)  an argument outside its range; nothing written.
 */
int headscan_pointwise_trajectory(int n, const double *X, int i, const double *F, const double *p,
                                  const double *q0, double K, double k0, double tol,
                                  int max_iter, double *Q, int *iterations);

/* The valid d2 interval around d2 on branch (i, j) for the task X (4) and contact force F (3)
 * of one sample: the widest [lo, hi] in [d2_min, d2_max] containing d2 where every per-sample
 * constraint holds. The constraints are the rows of the generated path residuals
 * (symbolic/constraints.py), bounded by b (HEADSCAN_NBOUND entries, in this order):
 *   c4_max                           reach, |c4| <= c4_max, in [0, 1]; a c4_max above 1 means
 *                                    1 (the IGM exists only for |c4| <= 1)
 *   theta1_min, theta1_max           table angle, modulo 2 pi: finite, theta1_min <= theta1_max
 *                                    (a range 2 pi wide or more: none)
 *   theta3_min, theta3_max, ... theta5_min, theta5_max    [rad], min <= max
 *                                    (-HUGE_VAL / HUGE_VAL: none)
 *   tau3_max, tau4_max, tau5_max     torque ratings [N m], >= 0 (HUGE_VAL: none)
 *   further entries, if the derivation has them (symbolic/constraints.py BOUND_NAMES; the head
 *   clearance: clearance_min [m], -HUGE_VAL: none, then the head's cap a, b, d [m]) are used as
 *   the generated residuals define them
 * NaN is refused in every entry. The stroke d2_min <= d2_max is finite; step > 0 and tol >= 0
 * are finite. Marches outward in steps of `step` [m] (at most HEADSCAN_MAX_MARCH per direction:
 * a shorter step is lengthened to the distance over HEADSCAN_MAX_MARCH) and refines the first
 * invalid step to `tol` [m] or to adjacent doubles (regula falsi on the largest residual row,
 * Illinois, with bisection steps where that stalls or a row is not finite); an invalid gap
 * narrower than the step can be missed. X, F, d2 may hold any doubles (non-finite: not valid).
 * Returns 0 (lo, hi finite, d2_min <= lo <= d2 <= hi <= d2_max, valid at both), 1 if d2 itself
 * is not valid (or not in the stroke), HEADSCAN_BAD_ARGUMENT for an argument outside its range
 * (a branch not in {1, 2}, a NULL pointer, p not all finite, b, stroke, step or tol as above);
 * lo and hi are left untouched unless it returns 0. */
int headscan_valid_interval(const double *X, const double *F, double d2, int i, int j,
                            const double *p, const double *b, double d2_min, double d2_max,
                            double step, double tol, double *lo, double *hi);

/* headscan_valid_interval for n samples: X (n x 4), F (n x 3), d2 (n), lo and hi (n), ok (n: 1
 * where headscan_valid_interval returned 0, else 0 with lo, hi untouched). The arguments are
 * checked once, as headscan_valid_interval's; X, F, d2, lo, hi, ok may be NULL if n == 0.
 * Returns the number of samples with ok = 0 (0: all valid), or HEADSCAN_BAD_ARGUMENT for an
 * argument outside its range (n < 0 included); then ok is all 0 (if n >= 0 and ok is not NULL)
 * and lo, hi are untouched. */
int headscan_valid_intervals(int n, const double *X, const double *F, const double *d2, int i,
                             int j, const double *p, const double *b, double d2_min,
                             double d2_max, double step, double tol, double *lo, double *hi,
                             int *ok);

#ifdef __cplusplus
}
#endif

#endif /* HEADSCAN_H */
