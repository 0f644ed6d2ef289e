/* The loop of the optimiser's interior point (ocp/methods/optimal/interior.py, whose _solve
 * states it in NumPy): min f(x) subject to lo <= A x <= hi, each finite side of a row one
 * inequality sign (A x)_row - bound = s >= 0. Every step of an iteration is here (the
 * termination test, the choice of mu, the inertia correction, the directions, the line search
 * on the merit); f, its gradient and Hessian band come from the caller's evaluate. The same
 * iterates as the NumPy statement but for the order of the sums (NumPy adds pairwise, this
 * adds in order): tests/methods/test_interior.py holds the two to each other. Not part of the
 * embeddable library (libheadscan). */
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "headscan_ocp_band.h"

/* f, its gradient g (n) and the lower band H (n x (kd + 1)) at x, given the caller's context
 * ctx; nonzero to stop the solve. */
typedef int (*hs_ipm_evaluate)(void *ctx, const double *x, double *f, double *g, double *H);

/* opt[]: the method's constants and the solve's settings (interior.py sends them; it is their
 * one home). */
enum {
    IPM_S_MAX, IPM_TAU_MIN, IPM_ARMIJO, IPM_BACKTRACKS, IPM_DELTA_FIRST, IPM_DELTA_MIN,
    IPM_DELTA_MAX, IPM_ROUNDOFF, IPM_KAPPA_EPS, IPM_KAPPA_MU, IPM_THETA_MU, IPM_KKT_REDUCTION,
    IPM_KKT_REFS, IPM_KAPPA_SIGMA, IPM_TOL, IPM_CONSTR_TOL, IPM_MU0, IPM_FLOOR, IPM_MAX_ITER,
    IPM_FREE, IPM_CORRECTORS, IPM_DUAL_INF, IPM_COMPL_INF, IPM_NOPT
};
/* What headscan_ocp_ipm_solve returns (interior.py names them). */
enum {
    IPM_CONVERGED, IPM_NOT_FINITE, IPM_UNDERFLOW, IPM_INDEFINITE, IPM_LINE_SEARCH,
    IPM_MAX_ITERATIONS, IPM_STOPPED
};
#define IPM_BAD_ARGUMENT (-1)
#define IPM_NO_MEMORY (-2)
#define IPM_MAX_REFS 16

int headscan_ocp_ipm_nopt(void) { return IPM_NOPT; }

/* Python's max(a, b) and min(a, b), NaN included: the first argument unless the second
 * compares larger (smaller), as the NumPy statement's builtin max and min take them. */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* NumPy's max of m and v: a NaN wins (the statement's np.max and .max()). */
static double np_max(double m, double v) { return v > m || isnan(v) ? (isnan(m) ? m : v) : m; }

static double max_abs(int n, const double *v) {
    double m = 0.0;
    int i;
    for (i = 0; i < n; ++i) m = np_max(m, fabs(v[i]));
    return m;
}

/* What the termination test reads (interior._kkt): the dual residual rd, IPOPT's scale s_d,
 * the scaled dual infeasibility, the primal infeasibility and the largest s z. */
typedef struct {
    double s_d, err_d, err_p, comp_max;
} Kkt;

static Kkt kkt(int n, int kd, int rows, const int *start, const double *vals, int sides,
               const int *row, const double *sign, const double *g, const double *z,
               const double *s, const double *rp, const double *opt, double *work,
               double *rd) {
    Kkt k;
    double zsum = 0.0, cmax = 0.0;
    int i;
    for (i = 0; i < sides; ++i) zsum += z[i];
    k.s_d = py_max(opt[IPM_S_MAX], zsum / (sides > 1 ? sides : 1)) / opt[IPM_S_MAX];
    headscan_ocp_ipm_dual_residual(n, kd, rows, start, vals, sides, row, sign, z, g, work, rd);
    k.err_d = max_abs(n, rd) / k.s_d;
    k.err_p = max_abs(sides, rp);
    for (i = 0; i < sides; ++i) cmax = np_max(cmax, s[i] * z[i]);
    k.comp_max = cmax;
    return k;
}

static double kkt_error(Kkt k) { return py_max(py_max(k.err_d, k.err_p), k.comp_max / k.s_d); }

/* Mantissas multiplied before one log: each is in [0.5, 1), so 32 of them stay above 2^-32. */
#define LOG_CHUNK 32
#define LN2 0.69314718055994530941723212145817657

/* sum log s (inf or NaN where some s is), and whether some s <= 0 (the merit is then
 * infinite): s = m 2^e (frexp), and per LOG_CHUNK sides log(prod m) + ln 2 sum e, one log per
 * chunk instead of one per side (a log cost about as much as the rest of an iteration's pass
 * over the sides). It differs from the sum of the logs by the products' rounding, under 1e-14
 * per chunk. */
static double log_sum(int sides, const double *s, int *nonpositive) {
    double logs = 0.0, prod = 1.0, odd = 0.0;
    long exps = 0;
    int i;
    *nonpositive = 0;
    for (i = 0; i < sides; ++i) {
        int e;
        if (s[i] <= 0.0) {
            *nonpositive = 1;
            continue;
        }
        if (!isfinite(s[i])) {
            odd += s[i]; /* inf or NaN: log's value there, and no mantissa */
            continue;
        }
        prod *= frexp(s[i], &e);
        exps += e;
        if ((i + 1) % LOG_CHUNK == 0) {
            logs += log(prod);
            prod = 1.0;
        }
    }
    return logs + log(prod) + (double)exps * LN2 + odd;
}

/* The l1 exact-penalty barrier merit f - mu sum log s + nu r1 (interior._merit), from
 * logs = log_sum(s): the current point's is kept from the step that reached it, so that one
 * pass of logs per trial point is spent, not two per iteration. */
static double merit(double f, double logs, int nonpositive, double r1, double mu, double nu) {
    return nonpositive ? INFINITY : f - mu * logs + nu * r1;
}

static int all_finite(int n, const double *v) {
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* interior._solve from x (n), its A x (rows), the sides' slacks s and multipliers z, and
 * evaluate's f, g (n), H (n x (kd + 1)) at x; all of them overwritten with the last iterate.
 * Rows: start (rows), vals (rows x (kd + 1)); sides: row, sign, bound (sides); opt: IPM_NOPT
 * values; evaluate is called with ctx. stats (2): iterations and the seconds spent on the band
 * systems. Returns IPM_CONVERGED
 * or the status that stopped it, IPM_BAD_ARGUMENT for a row outside the band, IPM_NO_MEMORY. */
int headscan_ocp_ipm_solve(int n, int kd, int rows, const int *start, const double *vals,
                           int sides, const int *row, const double *sign, const double *bound,
                           const double *opt, hs_ipm_evaluate evaluate, void *ctx, double *x,
                           double *Ax,
                           double *s, double *z, double *f, double *g, double *H,
                           double *stats) {
    const int w = kd + 1;
    const int max_iter_ok = opt[IPM_MAX_ITER] >= 0.0 && opt[IPM_MAX_ITER] < INT_MAX;
    const int max_iter = max_iter_ok ? (int)opt[IPM_MAX_ITER] : 0;
    const int nrefs = (int)opt[IPM_KKT_REFS], correctors = (int)opt[IPM_CORRECTORS];
    const double floor_mu = opt[IPM_FLOOR], tol = opt[IPM_TOL];
    const size_t N = (size_t)n, R = (size_t)rows, S = (size_t)sides, B = N * (size_t)w;
    /* n: rd dx_a dx xt gt rdt; rows: weight work Adx_a Adx; sides: rp zs ds_a dz_a corr ds dz
     * ts st zt; band: L Ht; spare: n + rows + 3 sides */
    double *mem;
    double *rd, *dx_a, *dx, *xt, *gt, *rdt, *weight, *work, *Adx_a, *Adx, *rp, *zs, *ds_a, *dz_a;
    double *corr, *ds, *dz, *ts, *st, *zt, *L, *Ht, *spare, *alpha;
    double refs[IPM_MAX_REFS], delta_last = 0.0, nu = 1.0, mu_bar = opt[IPM_MU0];
    double t_fact = 0.0, ft = 0.0, logs, logs_t = 0.0;
    int free_mode = opt[IPM_FREE] != 0.0, n_refs = 0, status = IPM_MAX_ITERATIONS, it;
    int bad = 0, bad_t = 0;
    size_t i;
    if (!max_iter_ok || nrefs < 1 || nrefs > IPM_MAX_REFS) return IPM_BAD_ARGUMENT;
    mem = malloc(sizeof(double) * (6 * N + 4 * R + 10 * S + 2 * B + N + R + 3 * S + 2));
    if (!mem) return IPM_NO_MEMORY;
    rd = mem, dx_a = rd + N, dx = dx_a + N, xt = dx + N, gt = xt + N, rdt = gt + N;
    weight = rdt + N, work = weight + R, Adx_a = work + R, Adx = Adx_a + R;
    rp = Adx + R, zs = rp + S, ds_a = zs + S, dz_a = ds_a + S, corr = dz_a + S, ds = corr + S;
    dz = ds + S, ts = dz + S, st = ts + S, zt = st + S, L = zt + S, Ht = L + B, spare = Ht + B;
    alpha = spare + N + R + 3 * S;
    logs = log_sum(sides, s, &bad);
    for (it = 0; it <= max_iter; ++it) {
        Kkt k;
        double mu = 0.0, r1 = 0.0, t0, targets[2], kkt0;
        const double *corrs[2];
        int kinds = 0, kind, accepted = 0, rc;
        double delta = 0.0, ap = 1.0, ad = 1.0, target = 0.0;
        for (i = 0; i < S; ++i) rp[i] = sign[i] * Ax[row[i]] - bound[i] - s[i];
        k = kkt(n, kd, rows, start, vals, sides, row, sign, g, z, s, rp, opt, work, rd);
        if (!(isfinite(*f) && all_finite(n, rd) && all_finite((int)B, H))) {
            status = IPM_NOT_FINITE;
            break;
        }
        /* IPOPT's test: on the scaled problem, and the unscaled dual infeasibility and
         * complementarity within dual_inf_tol and compl_inf_tol (opt: times the scale of f) */
        if (k.err_d <= tol && k.comp_max <= tol * k.s_d && k.err_p <= opt[IPM_CONSTR_TOL] &&
            k.err_d * k.s_d <= opt[IPM_DUAL_INF] && k.comp_max <= opt[IPM_COMPL_INF]) {
            status = IPM_CONVERGED;
            break;
        }
        if (it == max_iter) break;
        for (i = 0; i < S; ++i) mu += s[i] * z[i];
        mu = sides ? mu / sides : 0.0;
        kkt0 = kkt_error(k);
        if (free_mode) {
            /* IPOPT's test of progress in its free mode: the KKT error below all but
             * KKT_REDUCTION of one of the last KKT_REFS, else its monotone mode from here */
            int j, progress = n_refs < nrefs;
            for (j = 0; j < n_refs && !progress; ++j)
                progress = kkt0 <= opt[IPM_KKT_REDUCTION] * refs[j];
            if (!progress) {
                free_mode = 0;
                mu_bar = py_max(floor_mu, mu);
            }
            if (n_refs == nrefs) {
                memmove(refs, refs + 1, sizeof(double) * (size_t)(nrefs - 1));
                refs[nrefs - 1] = kkt0;
            } else {
                refs[n_refs++] = kkt0;
            }
        }
        t0 = hs_seconds();
        for (i = 0; i < S; ++i) {
            zs[i] = z[i] / s[i];
            if (!isfinite(zs[i])) status = IPM_UNDERFLOW;
        }
        if (status == IPM_UNDERFLOW) break;
        for (;;) { /* IPOPT's inertia correction: the first delta of its sequence that works */
            rc = headscan_ocp_ipm_factor(n, kd, rows, start, vals, sides, row, zs, H, delta,
                                         weight, L);
            if (rc <= 0) break;
            if (delta == 0.0)
                delta = delta_last == 0.0 ? opt[IPM_DELTA_FIRST]
                                          : py_max(opt[IPM_DELTA_MIN], delta_last / 3);
            else
                delta *= delta_last == 0.0 ? 100 : 8;
            if (delta > opt[IPM_DELTA_MAX]) break;
        }
        if (rc) {
            t_fact += hs_seconds() - t0;
            status = rc < 0 ? IPM_BAD_ARGUMENT : IPM_INDEFINITE;
            break;
        }
        if (delta != 0.0) delta_last = delta;
        if (free_mode) {
            double mu_aff = 0.0;
            headscan_ocp_ipm_direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp,
                                       rd, L, 0.0, NULL, 1.0, work, ts, dx_a, Adx_a, ds_a, dz_a,
                                       alpha, 0, spare);
            for (i = 0; i < S; ++i) {
                mu_aff += (s[i] + alpha[0] * ds_a[i]) * (z[i] + alpha[1] * dz_a[i]);
                corr[i] = ds_a[i] * dz_a[i];
            }
            mu_aff = sides ? mu_aff / sides : 0.0;
            targets[kinds] = py_max(floor_mu, mu > 0 ? mu * pow(mu_aff / mu, 3) : 0.0);
            corrs[kinds++] = corr;
            mu_bar = py_max(floor_mu, mu); /* the monotone rule's start if this is rejected */
        } else {
            /* IPOPT's monotone rule: a smaller mu once the barrier problem is solved to
             * kappa_eps mu */
            for (;;) {
                double cdev = 0.0;
                if (!(mu_bar > floor_mu)) break;
                for (i = 0; i < S; ++i) cdev = np_max(cdev, fabs(s[i] * z[i] - mu_bar));
                if (!(py_max(py_max(k.err_d, k.err_p), cdev / k.s_d)
                      <= opt[IPM_KAPPA_EPS] * mu_bar))
                    break;
                mu_bar = py_max(floor_mu, py_min(opt[IPM_KAPPA_MU] * mu_bar,
                                                 pow(mu_bar, opt[IPM_THETA_MU])));
            }
        }
        targets[kinds] = mu_bar;
        corrs[kinds++] = NULL;
        t_fact += hs_seconds() - t0;
        for (i = 0; i < S; ++i) r1 += fabs(rp[i]);
        for (kind = 0; kind < kinds && !accepted; ++kind) {
            const int corrected = corrs[kind] != NULL;
            const double tau = py_max(opt[IPM_TAU_MIN], 1.0 - targets[kind]);
            const int tries = corrected ? 1 : (int)opt[IPM_BACKTRACKS];
            double phi0, slope = 0.0, zmax = 0.0, dsum = 0.0;
            int t;
            target = targets[kind];
            t0 = hs_seconds();
            headscan_ocp_ipm_direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp,
                                       rd, L, target, corrs[kind], tau, work, ts, dx, Adx, ds,
                                       dz, alpha, corrected ? correctors : 0, spare);
            t_fact += hs_seconds() - t0;
            ap = alpha[0], ad = alpha[1];
            for (i = 0; i < S; ++i) {
                zmax = np_max(zmax, fabs(z[i] + dz[i]));
                dsum += ds[i] / s[i];
            }
            nu = py_max(nu, 1.1 * zmax);
            phi0 = merit(*f, logs, bad, r1, target, nu);
            for (i = 0; i < N; ++i) slope += g[i] * dx[i];
            slope = slope - target * dsum - nu * r1;
            for (t = 0; t < tries; ++t) {
                for (i = 0; i < N; ++i) xt[i] = x[i] + ap * dx[i];
                if (evaluate(ctx, xt, &ft, gt, Ht)) {
                    stats[0] = it;
                    stats[1] = t_fact;
                    free(mem);
                    return IPM_STOPPED;
                }
                for (i = 0; i < S; ++i) st[i] = s[i] + ap * ds[i];
                if (!isfinite(ft)) {
                    ap /= 2;
                    continue;
                }
                /* IPOPT's comparison: equal within the round-off of the merit itself */
                logs_t = log_sum(sides, st, &bad_t);
                if (merit(ft, logs_t, bad_t, (1 - ap) * r1, target, nu)
                    <= phi0 + opt[IPM_ARMIJO] * ap * py_min(slope, 0.0)
                           + opt[IPM_ROUNDOFF] * fabs(phi0)) {
                    accepted = 1;
                    break;
                }
                /* Mehrotra's step may also pass on the KKT error (IPOPT's "kkt-error"
                 * globalisation of its free mu mode) */
                if (corrected) {
                    Kkt kt;
                    for (i = 0; i < S; ++i) {
                        zt[i] = z[i] + ad * dz[i];
                        ts[i] = (1 - ap) * rp[i];
                    }
                    kt = kkt(n, kd, rows, start, vals, sides, row, sign, gt, zt, st, ts, opt,
                             work, rdt);
                    if (kkt_error(kt) <= opt[IPM_KKT_REDUCTION] * kkt0) {
                        accepted = 1;
                        break;
                    }
                }
                ap /= 2;
            }
            /* the merit rejected Mehrotra's step: IPOPT's monotone rule from here on */
            if (!accepted && corrected) free_mode = 0;
        }
        if (!accepted) {
            status = IPM_LINE_SEARCH;
            break;
        }
        memcpy(x, xt, sizeof(double) * N);
        memcpy(g, gt, sizeof(double) * N);
        memcpy(H, Ht, sizeof(double) * B);
        memcpy(s, st, sizeof(double) * S);
        logs = logs_t, bad = bad_t;
        *f = ft;
        for (i = 0; i < R; ++i) Ax[i] = Ax[i] + ap * Adx[i];
        for (i = 0; i < S; ++i) {
            z[i] = z[i] + ad * dz[i];
            /* IPOPT's safeguard: z within a factor kappa_sigma of target / s */
            if (!free_mode) {
                const double lo = target / (opt[IPM_KAPPA_SIGMA] * s[i]);
                const double hi = opt[IPM_KAPPA_SIGMA] * target / s[i];
                const double v = z[i] < lo ? lo : z[i]; /* np.clip: a NaN stays */
                z[i] = v > hi ? hi : v;
            }
        }
    }
    stats[0] = it > max_iter ? max_iter : it;
    stats[1] = t_fact;
    free(mem);
    return status;
}
