/* Per-sample global minimum of the criterion over d2 on one IGM branch, for a batch of samples:
 * the grid and Brent search of ocp/analysis/optimum.py (branch_minimum_numpy states it
 * in NumPy), in C for the lower bound and the certificate; and the DP guess's stage costs on
 * the same validity. Not part of the library (headscan.h); loaded by ocp/model/cgrid.py.
 *
 * Hand-written: the search. Every model expression comes from SymPy: headscan_model.c is
 * included here, so that the compiler sees the generated functions whole. Built with
 * -fno-math-errno (libm's results are unchanged, only errno is not set), the compiler may then
 * drop what a caller never reads: the reach test of a grid point reads row 0 of the residuals
 * alone, which needs c4 and not the joint angles, so the atan2s of an unreachable pose are never
 * computed (and path_residuals' reach row alone is headscan_path_residuals_reach_at). Samples
 * equal to the previous one (a dwell) are copied, not searched again. */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "headscan_model.c"
#include "headscan_clearance.h"
#include "headscan_joints.h"
#include "headscan_ocp_dp.h"
#include "headscan_ratings.h"
#include "headscan_samples.h"

/* One sample on one branch, with what decides its validity (SampleConstraints.valid), and the
 * parts of the model that need the sample alone, computed once per sample (the generated
 * headscan_*_fixed; symbolic/codegen.py SAMPLE_FIXED): the criterion at a grid point
 * (headscan_pose_criterion_at) then costs three square roots and no atan2 or sincos, the pose
 * two atan2, and a reach test no libm call at all. The compiler did not hoist them itself (libm
 * calls under a condition stay in the loop). */
typedef struct {
    double X[4], F[3], p[HEADSCAN_NPARAM], b[HEADSCAN_NBOUND];
    double si, sj, lo, hi;
    int rows[HEADSCAN_NRESIDUAL]; /* 1 where the row is in a group */
    int path;              /* 1: rows of path_residuals, 0: of pose_residuals at the pose
                            * (the caller flags none of the rows beyond those) */
    int reach_only;        /* no row but the reach row counts: reachable() decides validity */
    const double *ratings; /* NULL: the criterion; else max_i |tau_i| / ratings[i] */
    /* The generated functions' parts that need the sample alone (headscan_*_fixed). */
    double igm[HEADSCAN_IGM_NFIXED], criterion[HEADSCAN_POSE_CRITERION_NFIXED];
    double torques[HEADSCAN_STATIC_TORQUES_NFIXED], residuals[HEADSCAN_PATH_RESIDUALS_NFIXED];
    double centres[HEADSCAN_POSE_CENTRES_NFIXED]; /* the certificate's (clear) */
    /* clear: the head-clearance rows count, decided first by their certificate
     * (headscan_clearance.h); the other rows from b_free, b without the clearance limit, whose
     * path_residuals computes no clearance, and its own fixed part. */
    int clear;
    double b_free[HEADSCAN_NBOUND], residuals_free[HEADSCAN_PATH_RESIDUALS_NFIXED];
    /* joints: the joint-range rows count, decided first by their certificate
     * (headscan_joints.h), after reach and the theta1 range's rows, the sample's own
     * (theta1_ok; with path from b_cheap, b_free with the ranges open: the fixed part of b or
     * b_free, no joint bound enters it): without path from the pose's atan2 arguments (jargs:
     * their fixed part), and no pose is made where the certificate decides; with path, the
     * ratings' and the clearance's rows too, from one pose (headscan_pose_screen, its fixed
     * part screen; headscan_ratings.h), where path_residuals, joint_arguments and pose_centres
     * each made it. */
    int joints, theta1_ok;
    double jargs[HEADSCAN_JOINT_ARGUMENTS_NFIXED], b_cheap[HEADSCAN_NBOUND];
    double screen[HEADSCAN_POSE_SCREEN_NFIXED];
} Sample;

/* Row 0 (reach) of the residuals the sample's validity reads, and nothing else of them. */
static double reach_row(const Sample *s, double d2) {
    double q[6], r[HEADSCAN_NRESIDUAL];
    if (s->path) {
        headscan_path_residuals_reach_at(s->residuals, s->X, s->F, d2, s->si, s->sj, s->p, s->b,
                                         r);
        return r[0];
    }
    headscan_igm_at(s->igm, s->X, d2, s->si, s->sj, s->p, q);
    headscan_pose_residuals_eval(q, q + 5, s->b, r);
    return r[0];
}

/* Whether d2 is in the stroke and passes the reach row (where that row counts). */
static int reachable(const Sample *s, double d2) {
    return d2 >= s->lo && d2 <= s->hi && (!s->rows[0] || reach_row(s, d2) <= 0.0); /* NaN: 0 */
}

/* The criterion at the IGM pose of d2 (pose_criterion, which needs no pose), or the largest
 * torque over its rating at that pose q (NULL: made here), valid or not. */
static double pose_cost(const Sample *s, double d2, const double *q) {
    double tau[3], c, out[2], pose[6];
    int k;
    if (!s->ratings) {
        headscan_pose_criterion_at(s->criterion, s->X, s->F, d2, s->si, s->sj, s->p, out);
        return out[0];
    }
    if (!q) {
        headscan_igm_at(s->igm, s->X, d2, s->si, s->sj, s->p, pose);
        q = pose;
    }
    headscan_static_torques_at(s->torques, q, s->F, s->p, tau);
    c = fabs(tau[0] / s->ratings[0]);
    for (k = 1; k < 3; ++k) {
        double v = fabs(tau[k] / s->ratings[k]);
        if (v > c || isnan(v)) c = isnan(c) ? c : v; /* np.max: a NaN wins */
    }
    return c;
}

/* With the clearance rows: 0 or 1 where the other rows and the certificate decide validity
 * (headscan_clearance.h), -1 where the exact clearance must. Not inlined: in the searches
 * without a clearance limit a second inlined copy of path_residuals made valid() 20 % slower. */
#ifdef __GNUC__
__attribute__((noinline))
#endif
static int certified(const Sample *s, double d2) {
    double r[HEADSCAN_NRESIDUAL], rz[6];
    int k;
    headscan_path_residuals_at(s->residuals_free, s->X, s->F, d2, s->si, s->sj, s->p, s->b_free,
                               r);
    for (k = 0; k < HEADSCAN_NRESIDUAL; ++k)
        if (s->rows[k] && !(r[k] <= 0.0)) return 0;
    headscan_pose_centres_at(s->centres, s->X, d2, s->si, s->sj, s->p, rz);
    k = clearance_decided(rz, s->b, s->b[HEADSCAN_BOUND_CLEARANCE_MIN]);
    return k ? k > 0 : -1;
}

/* Whether every row of the groups is <= 0 at d2 by the exact rows (q: as for valid). */
static int rows_hold(const Sample *s, double d2, const double *q) {
    double r[HEADSCAN_NRESIDUAL] = {0};
    int k;
    if (s->path)
        headscan_path_residuals_at(s->residuals, s->X, s->F, d2, s->si, s->sj, s->p, s->b, r);
    else
        headscan_pose_residuals_eval(q, q + 5, s->b, r); /* its rows first; the rest stay 0 */
    for (k = 0; k < HEADSCAN_NRESIDUAL; ++k)
        if (s->rows[k] && !(r[k] <= 0.0)) return 0;
    return 1;
}

/* With joints, at a reachable d2 (reach held): 0 or 1 where the other rows, the joint
 * certificate (headscan_joints.h) and, with the clearance rows, the clearance's decide
 * validity; 2 where all but the clearance rows hold and their certificate cannot decide; -1
 * where the exact rows must. Not inlined, as certified. */
#ifdef __GNUC__
__attribute__((noinline))
#endif
static int joints_certified(const Sample *s, double d2) {
    double j[5], sc[14]; /* sc: pose_screen's 14 rows */
    int k;
    if (!s->theta1_ok) return 0;
    if (s->path) { /* the ratings' and the clearance's rows too, from the same pose */
        headscan_pose_screen_at(s->screen, s->X, s->F, d2, s->si, s->sj, s->p, sc);
        return screen_decided(sc, s->b, s->rows + HEADSCAN_ROWS_TORQUE_RATINGS, s->clear);
    }
    headscan_joint_arguments_at(s->jargs, s->X, d2, s->si, s->sj, s->p, j);
    k = joints_decided(j, s->b); /* the pose rows alone: no clearance row counts */
    return k ? k > 0 : -1;
}

/* Whether every row of the groups is <= 0 at d2 (reachable), q its IGM pose (read by the pose
 * rows alone, without path: NULL will do with it). With joints, their certificate first; with
 * the clearance rows, the other rows and then the certificate; the exact rows only where
 * neither can decide: the same answer, at half the cost where one decides. */
static int valid(const Sample *s, double d2, const double *q) {
    int k = s->joints ? joints_certified(s, d2) : -1;
    if (k == 0 || k == 1) return k;
    if (k < 0 && s->clear && (k = certified(s, d2)) >= 0) return k;
    return rows_hold(s, d2, q);
}

/* valid at d2 and its IGM pose (not made where the joints' certificate decides). */
static int valid_at(const Sample *s, double d2) {
    const int before_pose = s->joints && !s->path; /* the certificate needs no pose there */
    double q[6];
    int k;
    if (before_pose && (k = joints_certified(s, d2)) >= 0) return k;
    headscan_igm_at(s->igm, s->X, d2, s->si, s->sj, s->p, q);
    return before_pose ? rows_hold(s, d2, q) : valid(s, d2, q);
}

/* optimum.cost at a reachable d2: pose_cost where d2 is valid, +inf elsewhere. Neither the rows
 * of path_residuals nor the criterion need the pose (each makes its own), so it is made where
 * the pose rows count alone; with reach alone counting, reachable() has decided. */
static double reachable_cost(const Sample *s, double d2) {
    const int before_pose = s->joints && !s->ratings; /* the criterion needs no pose either */
    double q[6];
    int k;
    if (s->reach_only) return pose_cost(s, d2, NULL);
    if (s->path) return valid(s, d2, NULL) ? pose_cost(s, d2, NULL) : INFINITY;
    if (before_pose && (k = joints_certified(s, d2)) >= 0)
        return k ? pose_cost(s, d2, NULL) : INFINITY;
    headscan_igm_at(s->igm, s->X, d2, s->si, s->sj, s->p, q);
    return (before_pose ? rows_hold(s, d2, q) : valid(s, d2, q)) ? pose_cost(s, d2, q)
                                                                 : INFINITY;
}

/* optimum.cost at one d2: +inf where d2 is not valid. */
static double cost(const Sample *s, double d2) {
    return reachable(s, d2) ? reachable_cost(s, d2) : INFINITY;
}

/* A reachable grid point k and its pose_cost c, its validity not yet known. */
typedef struct {
    double c;
    int k;
} Candidate;

/* np.argmin's order: NaN first, then the smaller cost, then the first index. */
static int candidate_order(const void *pa, const void *pb) {
    const Candidate *a = pa, *b = pb;
    const int na = isnan(a->c), nb = isnan(b->c);
    if (na != nb) return na ? -1 : 1;
    if (!na && a->c != b->c) return a->c < b->c ? -1 : 1;
    return (a->k > b->k) - (a->k < b->k);
}

/* Candidates picked one by one before the rest are sorted: usually the first one picked is
 * valid, and a linear pick is cheaper than sorting all of them (qsort was 14 % of the lower
 * bound's time); where the clearances reject many, the sort keeps it O(n log n). */
#define ARGMIN_PICKS 4

/* Moves the first of cand[0 .. n) in candidate_order to cand[0]. */
static void pick_first(Candidate *cand, int n) {
    int k, best = 0;
    for (k = 1; k < n; ++k)
        if (candidate_order(cand + k, cand + best) < 0) best = k;
    if (best) {
        const Candidate t = cand[0];
        cand[0] = cand[best];
        cand[best] = t;
    }
}

/* np.argmin of the costs on the grid: the first NaN, else the first smallest (index 0 with
 * best +inf where no point is valid). The reach test on every grid point (cheap), the costs of
 * the reachable ones, then the validity of those in np.argmin's order until one holds: the
 * rows beyond reach (the clearances above all) are evaluated where they can decide the
 * minimum, not at every point. cand: scratch of grid Candidates. */
static int argmin(const Sample *s, const double *g, int grid, Candidate *cand, double *best) {
    int k, n = 0;
    for (k = 0; k < grid; ++k) {
        if (!reachable(s, g[k])) continue;
        cand[n].c = pose_cost(s, g[k], NULL);
        cand[n++].k = k;
    }
    for (k = 0; k < n; ++k) {
        if (k < ARGMIN_PICKS)
            pick_first(cand + k, n - k);
        else if (k == ARGMIN_PICKS)
            qsort(cand + k, (size_t)(n - k), sizeof *cand, candidate_order);
        if (s->reach_only || valid_at(s, g[cand[k].k])) {
            *best = cand[k].c;
            return cand[k].k;
        }
    }
    *best = INFINITY;
    return 0;
}

/* Brent's refinement: the golden-section step's share of the bracket, (3 - sqrt(5)) / 2. */
#define BRENT_GOLDEN ((3.0 - sqrt(5.0)) / 2.0)

/* branch_minimum_numpy for one sample: the best grid point, then at most `steps` steps of
 * Brent's method (parabolic steps, golden-section ones where a parabola is not trusted) on the
 * cell of its two neighbours, from the grid point, until the bracket is 4 xtol wide [m]. */
static void minimum(const Sample *s, const double *g, int grid, int steps, double xtol,
                    Candidate *cand, double *d2_out, double *cost_out) {
    double best, a, b, x, w, v, fx, fw, fv, d = 0.0, e = 0.0;
    int k = argmin(s, g, grid, cand, &best), n;
    a = g[k - 1 < 0 ? 0 : k - 1];
    b = g[k + 1 > grid - 1 ? grid - 1 : k + 1];
    x = w = v = g[k];
    fx = fw = fv = best;
    for (n = 0; n < steps; ++n) {
        const double xm = 0.5 * (a + b), tol2 = 2.0 * xtol;
        double u, fu, p = 0.0, q = 0.0;
        int parabolic = 0;
        if (fabs(x - xm) <= tol2 - 0.5 * (b - a)) break;
        if (fabs(e) > xtol) {
            const double r = (x - w) * (fx - fv);
            q = (x - v) * (fx - fw);
            p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if (q > 0.0) p = -p;
            q = fabs(q);
            /* NaN (an infinite cost in the fit) fails every test: a golden step */
            parabolic = fabs(p) < fabs(0.5 * q * e) && p > q * (a - x) && p < q * (b - x);
        }
        if (parabolic) {
            e = d;
            d = p / q;
            u = x + d;
            if (u - a < tol2 || b - u < tol2) d = xm >= x ? xtol : -xtol;
        } else {
            e = x >= xm ? a - x : b - x;
            d = BRENT_GOLDEN * e;
        }
        u = fabs(d) >= xtol ? x + d : x + (d >= 0.0 ? xtol : -xtol);
        fu = cost(s, u);
        if (fu <= fx) {
            if (u >= x) a = x; else b = x;
            v = w; fv = fw;
            w = x; fw = fx;
            x = u; fx = fu;
        } else {
            if (u < x) a = u; else b = u;
            if (fu <= fw || w == x) {
                v = w; fv = fw;
                w = u; fw = fu;
            } else if (fu <= fv || v == x || v == w) {
                v = u; fv = fu;
            }
        }
    }
    *d2_out = isfinite(fx) ? x : NAN;
    *cost_out = fx;
}

/* The sample's fixed part from the arguments; 0, or -1 for a bad argument. */
static int sample_setup(Sample *smp, double si, double sj, const double *p, const double *b,
                        const int *rows, int path, double lo, double hi,
                        const double *ratings) {
    int k;
    if (!p || !b || !rows || (si != 1.0 && si != -1.0) || (sj != 1.0 && sj != -1.0)) return -1;
    memcpy(smp->p, p, sizeof smp->p);
    memcpy(smp->b, b, sizeof smp->b);
    for (k = 0; k < HEADSCAN_NRESIDUAL; ++k) smp->rows[k] = rows[k] != 0;
    smp->si = si;
    smp->sj = sj;
    smp->lo = lo;
    smp->hi = hi;
    smp->path = path != 0;
    smp->reach_only = !smp->path;
    for (k = 1; k < HEADSCAN_NRESIDUAL; ++k) smp->reach_only &= !smp->rows[k];
    smp->ratings = ratings;
    smp->clear = 0;
    for (k = HEADSCAN_ROWS_HEAD_CLEARANCE; k < HEADSCAN_NRESIDUAL; ++k)
        smp->clear |= smp->path && smp->rows[k];
    smp->clear &= isfinite(b[HEADSCAN_BOUND_CLEARANCE_MIN]);
    bounds_without_clearance(b, smp->b_free);
    smp->joints = 0;
    for (k = HEADSCAN_ROWS_JOINT_RANGES; k < HEADSCAN_ROWS_TORQUE_RATINGS; ++k)
        smp->joints |= smp->rows[k];
    memcpy(smp->b_cheap, smp->b_free, sizeof smp->b_cheap);
    open_joint_ranges(smp->b_cheap);
    return 0;
}

/* Sample s of X (n x 4) and F (n x 3) into smp, with its fixed parts; 1 if it equals sample
 * s - 1 (a dwell). theta1 is the IGM's at any d2 (its row 0 needs none). */
static int sample_at(Sample *smp, const double *X, const double *F, int s) {
    const size_t at = (size_t)s;
    double q[6];
    if (headscan_repeats(X, F, at)) return 1;
    memcpy(smp->X, X + 4 * at, sizeof smp->X);
    memcpy(smp->F, F + 3 * at, sizeof smp->F);
    headscan_igm_fixed(smp->X, smp->lo, smp->si, smp->sj, smp->p, smp->igm);
    if (smp->ratings) { /* pose_cost reads the one it needs */
        headscan_igm_at(smp->igm, smp->X, smp->lo, smp->si, smp->sj, smp->p, q);
        headscan_static_torques_fixed(q, smp->F, smp->p, smp->torques);
    } else
        headscan_pose_criterion_fixed(smp->X, smp->F, smp->lo, smp->si, smp->sj, smp->p,
                                      smp->criterion);
    if (smp->path)
        headscan_path_residuals_fixed(smp->X, smp->F, smp->lo, smp->si, smp->sj, smp->p, smp->b,
                                      smp->residuals);
    if (smp->clear) {
        headscan_path_residuals_fixed(smp->X, smp->F, smp->lo, smp->si, smp->sj, smp->p,
                                      smp->b_free, smp->residuals_free);
        headscan_pose_centres_fixed(smp->X, smp->lo, smp->si, smp->sj, smp->p, smp->centres);
    }
    if (smp->joints) {
        double r[HEADSCAN_NRESIDUAL];
        if (!smp->path) { /* the theta1 rows, at any d2 (the IGM's theta1 needs none) */
            headscan_joint_arguments_fixed(smp->X, smp->lo, smp->si, smp->sj, smp->p,
                                           smp->jargs);
            headscan_igm_at(smp->igm, smp->X, smp->lo, smp->si, smp->sj, smp->p, q);
            headscan_pose_residuals_eval(q, q + 5, smp->b, r);
        } else { /* the same rows of path_residuals (its fixed part's) */
            headscan_path_residuals_at(smp->clear ? smp->residuals_free : smp->residuals,
                                       smp->X, smp->F, smp->lo, smp->si, smp->sj, smp->p,
                                       smp->b_cheap, r);
            headscan_pose_screen_fixed(smp->X, smp->F, smp->lo, smp->si, smp->sj, smp->p,
                                       smp->screen);
        }
        smp->theta1_ok = (!smp->rows[1] || r[1] <= 0.0) && (!smp->rows[2] || r[2] <= 0.0);
    }
    return 0;
}

/* For samples s < n (X n x 4, F n x 3, row-major) on branch (si, sj) = (+-1, +-1): d2[s] and
 * cost[s] of the minimum over the grid g (grid points, ascending) refined by at most `steps`
 * steps of Brent's method to a bracket 4 xtol wide [m]; cost +inf and d2 NaN where no d2 is
 * valid. rows: HEADSCAN_NRESIDUAL flags of the rows that count; path: 1 to read path_residuals
 * (needed where a group has rows beyond the pose rows), 0 for pose_residuals; ratings: NULL for
 * the criterion. Returns 0, or -1 for a bad argument or no memory for the grid's scratch
 * (nothing written). */
int headscan_grid_minimum(int n, const double *X, const double *F, double si, double sj,
                          const double *p, const double *b, const int *rows, int path,
                          double lo, double hi, int grid, const double *g, int steps,
                          double xtol, const double *ratings, double *d2, double *cost_out) {
    Sample smp;
    Candidate *cand;
    int s;
    if (n < 0 || grid < 1 || steps < 0 || !(xtol > 0.0) ||
        (n > 0 && (!X || !F || !d2 || !cost_out)) || !g ||
        sample_setup(&smp, si, sj, p, b, rows, path, lo, hi, ratings))
        return -1;
    cand = malloc((size_t)grid * sizeof *cand);
    if (!cand) return -1;
    for (s = 0; s < n; ++s) {
        if (sample_at(&smp, X, F, s)) {
            d2[s] = d2[s - 1];
            cost_out[s] = cost_out[s - 1];
            continue;
        }
        minimum(&smp, g, grid, steps, xtol, cand, d2 + s, cost_out + s);
    }
    free(cand);
    return 0;
}

/* The DP guess's stage costs (ocp/methods/optimal/guess.py): cost (n x grid, row-major) of
 * sample s at every grid point, +inf where d2 is not valid; arguments as for
 * headscan_grid_minimum. Stops at the first sample with no valid grid point and returns its
 * index (the rows after it are not written); -1 if every sample has one; -2 for a bad
 * argument (nothing written). */
int headscan_grid_costs(int n, const double *X, const double *F, double si, double sj,
                        const double *p, const double *b, const int *rows, int path,
                        double lo, double hi, int grid, const double *g,
                        const double *ratings, double *cost_out) {
    Sample smp;
    int s, k;
    if (n < 0 || grid < 1 || (n > 0 && (!X || !F || !cost_out)) || !g ||
        sample_setup(&smp, si, sj, p, b, rows, path, lo, hi, ratings))
        return -2;
    for (s = 0; s < n; ++s) {
        double *row = cost_out + (size_t)s * (size_t)grid;
        int any = 0;
        if (sample_at(&smp, X, F, s)) {
            memcpy(row, row - grid, (size_t)grid * sizeof *row);
            continue; /* the previous row had a valid point */
        }
        for (k = 0; k < grid; ++k) {
            row[k] = cost(&smp, g[k]);
            any |= row[k] < INFINITY;
        }
        if (!any) return s;
    }
    return -1;
}

/* The cost at grid point k of the sample in smp, evaluated once: have[k] says known[k] is it. */
static double known_cost(const Sample *smp, const double *g, int k, char *have, double *known) {
    if (!have[k]) {
        known[k] = cost(smp, g[k]);
        have[k] = 1;
    }
    return known[k];
}

/* The DP guess's path (ocp/methods/optimal/guess.py) through the stage costs of
 * headscan_grid_costs (arguments as there), |step| <= reach grid points a stage, by the sum of
 * the costs or (bottleneck) their maximum: each stage's costs evaluated only at the points a
 * path of the stages before reaches, the rest of the grid left +inf in cost_out (n x grid).
 * The same path as headscan_ocp_dp_path on the whole matrix (the same stage step,
 * headscan_ocp_dp.h): a point no path reaches has no path through it whatever its cost.
 * back: n x grid ints. Returns -1 with path written; or the first stage s no path reaches,
 * its row then evaluated whole, with *valid whether it has a valid point (every stage before
 * has one, so where it has none s is headscan_grid_costs' first stage without one); -2 for a
 * bad argument or no memory (nothing written). A dwell's repeated sample reuses the costs
 * already evaluated for it. */
int headscan_grid_path(int n, const double *X, const double *F, double si, double sj,
                       const double *p, const double *b, const int *rows, int path, double lo,
                       double hi, int grid, const double *g, const double *ratings, int reach,
                       int bottleneck, double *cost_out, int *back, int *path_out, int *valid) {
    Sample smp;
    double *V, *best, *known;
    char *have; /* have[k]: known[k] is the cost of this sample at g[k] */
    int s, k, any;
    if (n < 1 || grid < 1 || !X || !F || !cost_out || !back || !path_out || !valid || !g ||
        sample_setup(&smp, si, sj, p, b, rows, path, lo, hi, ratings))
        return -2;
    V = malloc(3 * (size_t)grid * sizeof *V);
    have = malloc((size_t)grid);
    if (!V || !have) {
        free(V);
        free(have);
        return -2;
    }
    best = V + grid;
    known = best + grid;
    for (s = 0; s < n; ++s) {
        double *row = cost_out + (size_t)s * (size_t)grid;
        if (!sample_at(&smp, X, F, s)) memset(have, 0, (size_t)grid);
        if (s > 0) headscan_dp_best(grid, reach, V, best, back + (size_t)s * (size_t)grid);
        any = 0;
        for (k = 0; k < grid; ++k) {
            if (s > 0 && !(best[k] < INFINITY)) {
                row[k] = V[k] = INFINITY; /* no path reaches g[k] */
                continue;
            }
            row[k] = known_cost(&smp, g, k, have, known);
            V[k] = s > 0 ? headscan_dp_value(row[k], best[k], bottleneck) : row[k];
            any |= V[k] < INFINITY;
        }
        if (!any) break;
    }
    if (s == n) {
        headscan_dp_back(n, grid, V, back, path_out);
    } else { /* stuck at s: its row whole, for whether it has a valid point */
        double *row = cost_out + (size_t)s * (size_t)grid;
        *valid = 0;
        for (k = 0; k < grid; ++k) {
            row[k] = known_cost(&smp, g, k, have, known);
            *valid |= row[k] < INFINITY;
        }
    }
    free(V);
    free(have);
    return s == n ? -1 : s;
}

/* For each sample s (d2: n x m, row-major, m values per sample), first[s] = the first k with
 * d2[s][k] valid (SampleConstraints.valid: in the stroke and every row of the groups <= 0; NaN
 * is not), or -1 where none is; the DP guess's repair (ocp/methods/optimal/guess.py). Returns
 * 0, or -1 for a bad argument (nothing written). */
int headscan_grid_first_valid(int n, const double *X, const double *F, double si, double sj,
                              const double *p, const double *b, const int *rows, int path,
                              double lo, double hi, int m, const double *d2, int *first) {
    Sample smp;
    int s, k;
    if (n < 0 || m < 0 || (n > 0 && (!X || !F || !first || (m > 0 && !d2))) ||
        sample_setup(&smp, si, sj, p, b, rows, path, lo, hi, NULL))
        return -1;
    for (s = 0; s < n; ++s) {
        const double *x = d2 + (size_t)s * (size_t)m;
        first[s] = -1;
        if (m == 0) continue;
        sample_at(&smp, X, F, s); /* a dwell keeps the previous sample's fixed parts */
        for (k = 0; k < m && first[s] < 0; ++k)
            if (reachable(&smp, x[k]) && valid_at(&smp, x[k])) first[s] = k;
    }
    return 0;
}

/* path_residuals of samples s < n at d2[s] into out (n x HEADSCAN_NRESIDUAL, row-major): what
 * the statement's check on every sample reads (ocp/methods/problem.py, Problem.check) where
 * rows beyond the pose's count. Returns 0, or -1 for a bad argument (nothing written). */
int headscan_grid_path_residuals(int n, const double *X, const double *F, double si, double sj,
                                 const double *p, const double *b, const double *d2,
                                 double *out) {
    int s;
    if (n < 0 || (n > 0 && (!X || !F || !d2 || !out)) || !p || !b ||
        (si != 1.0 && si != -1.0) || (sj != 1.0 && sj != -1.0))
        return -1;
    for (s = 0; s < n; ++s) {
        const size_t at = (size_t)s;
        headscan_path_residuals_eval(X + 4 * at, F + 3 * at, d2[s], si, sj, p, b,
                                     out + at * HEADSCAN_NRESIDUAL);
    }
    return 0;
}

/* The rows the statement's check at tolerance tol reads (Problem.check): path_residuals of
 * samples s < n at d2[s], row k of sample s at out[k * ldo + s]. With a clearance limit in b,
 * where the certificate (headscan_clearance.h) shows every clearance row of a sample at most
 * tol - CLEARANCE_MARGIN at its pose, those rows are -inf and the exact clearance is not
 * computed: they cannot fail the check, and a group that fails has its worst rows exact. The
 * other rows are path_residuals' bits (its clearance block alone reads the limit). Q: the
 * poses (theta1, d2, theta3, theta4, theta5; row k of sample s at Q[k * ldq + s]) the
 * certificate reads, or NULL for the IGM's here; a pose off by rounding changes no verdict
 * (the certificate's margin). A sample that repeats the previous one in X, F and d2 (a dwell)
 * copies its rows. Returns 0, or -1 for a bad argument (nothing written). */
int headscan_grid_check_residuals(int n, const double *X, const double *F, double si, double sj,
                                  const double *p, const double *b, const double *d2,
                                  const double *Q, int ldq, double tol, double *out, int ldo) {
    double b_free[HEADSCAN_NBOUND], r[HEADSCAN_NRESIDUAL], q[6];
    const int clear = b && isfinite(b[HEADSCAN_BOUND_CLEARANCE_MIN]);
    int s, k;
    if (n < 0 || (n > 0 && (!X || !F || !d2 || !out)) || !p || !b ||
        (si != 1.0 && si != -1.0) || (sj != 1.0 && sj != -1.0) || !(tol >= 0.0) || ldo < n ||
        (Q && ldq < n))
        return -1;
    bounds_without_clearance(b, b_free);
    for (s = 0; s < n; ++s) {
        const size_t at = (size_t)s;
        if (headscan_repeats(X, F, at) && headscan_repeats_value(d2, at)) {
            for (k = 0; k < HEADSCAN_NRESIDUAL; ++k)
                out[(size_t)k * (size_t)ldo + at] = out[(size_t)k * (size_t)ldo + at - 1];
            continue;
        }
        if (clear) {
            if (Q)
                for (k = 0; k < 5; ++k) q[k] = Q[(size_t)k * (size_t)ldq + at];
            else
                headscan_igm_eval(X + 4 * at, d2[s], si, sj, p, q);
        }
        if (clear && clearance_decided_at_pose(q, p, b, b[HEADSCAN_BOUND_CLEARANCE_MIN] - tol) > 0)
            headscan_path_residuals_eval(X + 4 * at, F + 3 * at, d2[s], si, sj, p, b_free, r);
        else
            headscan_path_residuals_eval(X + 4 * at, F + 3 * at, d2[s], si, sj, p, b, r);
        for (k = 0; k < HEADSCAN_NRESIDUAL; ++k) out[(size_t)k * (size_t)ldo + at] = r[k];
    }
    return 0;
}

/* The IGM (headscan_igm_eval) of samples s < n at d2[s] on the branch (si, sj): X row k of
 * sample s at X[k * ldx + s] (4 rows), Q row k (theta1, d2, theta3, theta4, theta5) at
 * Q[k * ldq + s] and c4[s]: ocp.model.poses.poses' layout, its values bit for bit (the same
 * generated expressions; tests/methods/test_grid.py). Returns 0, or -1 for a bad argument
 * (nothing written). */
int headscan_grid_poses(int n, const double *X, int ldx, const double *d2, double si,
                        double sj, const double *p, double *Q, int ldq, double *c4) {
    double x[4], q[6];
    int s, k;
    if (n < 0 || (n > 0 && (!X || !d2 || !Q || !c4)) || !p || ldx < n || ldq < n ||
        (si != 1.0 && si != -1.0) || (sj != 1.0 && sj != -1.0))
        return -1;
    for (s = 0; s < n; ++s) {
        for (k = 0; k < 4; ++k) x[k] = X[(size_t)k * (size_t)ldx + (size_t)s];
        headscan_igm_eval(x, d2[s], si, sj, p, q);
        for (k = 0; k < 5; ++k) Q[(size_t)k * (size_t)ldq + (size_t)s] = q[k];
        c4[s] = q[5];
    }
    return 0;
}

/* headscan_static_torques_eval at poses Q (row k of sample s at Q[k * ldq + s], 5 rows) and
 * forces F (row k at F[k * ldf + s], 3 rows): tau3..5 at tau[k * ldt + s], as
 * ocp.model.poses.torques lays them out. Returns 0, or -1 for a bad argument. */
int headscan_grid_torques(int n, const double *Q, int ldq, const double *F, int ldf,
                          const double *p, double *tau, int ldt) {
    double q[5], f[3], t[3];
    int s, k;
    if (n < 0 || (n > 0 && (!Q || !F || !tau)) || !p || ldq < n || ldf < n || ldt < n)
        return -1;
    for (s = 0; s < n; ++s) {
        for (k = 0; k < 5; ++k) q[k] = Q[(size_t)k * (size_t)ldq + (size_t)s];
        for (k = 0; k < 3; ++k) f[k] = F[(size_t)k * (size_t)ldf + (size_t)s];
        headscan_static_torques_eval(q, f, p, t);
        for (k = 0; k < 3; ++k) tau[(size_t)k * (size_t)ldt + (size_t)s] = t[k];
    }
    return 0;
}

/* The criterion at m values of d2 per sample, reachable or not (the report's perturbation,
 * eq. 28): for samples s < n (X n x 4, F n x 3, row-major) on the branch (si, sj), d2 (n x m,
 * row-major), cost[s * m + k] the criterion at the IGM pose of d2[s * m + k] and c4 likewise
 * (headscan_pose_criterion_eval's, its part that needs the sample alone computed once per
 * sample). Returns 0, or -1 for a bad argument (nothing written). */
int headscan_grid_draws(int n, int m, const double *X, const double *F, double si, double sj,
                        const double *p, const double *d2, double *cost, double *c4) {
    double pre[HEADSCAN_POSE_CRITERION_NFIXED], out[2];
    int s, k;
    if (n < 0 || m < 0 || (n > 0 && m > 0 && (!X || !F || !d2 || !cost || !c4)) || !p ||
        (si != 1.0 && si != -1.0) || (sj != 1.0 && sj != -1.0))
        return -1;
    for (s = 0; s < n && m > 0; ++s) {
        const size_t at = (size_t)s, row = at * (size_t)m;
        headscan_pose_criterion_fixed(X + 4 * at, F + 3 * at, d2[row], si, sj, p, pre);
        for (k = 0; k < m; ++k) {
            headscan_pose_criterion_at(pre, X + 4 * at, F + 3 * at, d2[row + k], si, sj, p, out);
            cost[row + k] = out[0];
            c4[row + k] = out[1];
        }
    }
    return 0;
}
