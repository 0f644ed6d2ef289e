/* Contract driver of the headscan C library (tests/model/test_c_contract.py), built with
 * -fsanitize=address,undefined.
 *
 * Calls every public function of headscan.h with finite and non-finite arguments (NaN, +-inf,
 * huge, tiny and subnormal values, bad branch numbers, NULL pointers, n = 0 and n < 0, c4_max
 * above 1, tiny steps, INT_MIN / INT_MAX counts) and checks, for every call, the contract of
 * headscan.h written out independently here:
 *   - the status is one the header documents, and HEADSCAN_BAD_ARGUMENT (the trajectory's
 *     HEADSCAN_TRAJECTORY_BAD_ARGUMENT) exactly when an argument is outside its documented range;
 *   - status 0 means every output is finite (and, for the valid intervals, inside the stroke and
 *     reachable by the IGM: |c4| <= min(c4_max, 1) at d2, lo and hi);
 *   - outputs documented as untouched on failure are untouched, nothing is written for a bad
 *     argument, and nothing past the documented sizes is read or written (every array is its
 *     own heap block of exactly that size, so AddressSanitizer sees any overrun);
 *   - every call returns, within a CPU-time budget.
 *
 * Usage (stdin starts with the parameters p, HEADSCAN_NPARAM numbers, and a bound vector b,
 * HEADSCAN_NBOUND numbers, whose entries past the first 12 the random calls keep):
 *   contract_driver random CASES SEED   the regression cases, then CASES seeded random calls
 *   contract_driver regress             the regression cases only (known defects of the past)
 *   contract_driver replay              calls read from stdin after p, one per line:
 *       <function> <nullmask> <n> <ints...> <scalars...> <input arrays...>
 *     with the ints, scalars and array sizes of SPECS below (sizes per sample times max(n, 0));
 *     prints one line per call: RESULT <function> <status> <violations> <outputs...>
 * Violations are printed as "VIOLATION <function>: <what>"; exit 1 if there were any.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "headscan.h"

#define TWO_PI 6.28318530717958647692528676655900577
#define SENTINEL (-1234.5678)
#define ISENTINEL (-777)
#define MAX_ARRAYS 6
#define MAX_OUTPUTS 3
#define CPU_BUDGET_S 5.0

enum {
    DGM, JACOBIAN, IGM, STATIC_TORQUES, CRITERION_GRADIENT, INVERSE_DYNAMICS, POINTWISE_STEP,
    POINTWISE_TRAJECTORY, VALID_INTERVAL, VALID_INTERVALS, NFUN
};

/* Arguments of one function: ints and scalars (besides n), input arrays and outputs, each of
 * size fixed + per_n * max(n, 0). */
typedef struct {
    const char *name;
    int batch; /* takes n */
    int nints, nscal, nin, nout;
    int in_fixed[MAX_ARRAYS], in_per_n[MAX_ARRAYS];
    int out_fixed[MAX_OUTPUTS], out_per_n[MAX_OUTPUTS];
    int out_int[MAX_OUTPUTS]; /* an int array */
} Spec;

#define NP HEADSCAN_NPARAM
#define NB HEADSCAN_NBOUND
#define NI HEADSCAN_NINERTIA

static const Spec SPECS[NFUN] = {
    /* q, p -> X */
    {"headscan_dgm", 0, 0, 0, 2, 1, {5, NP}, {0, 0}, {4}, {0}, {0}},
    /* q, p -> J */
    {"headscan_jacobian", 0, 0, 0, 2, 1, {5, NP}, {0, 0}, {20}, {0}, {0}},
    /* ints i, j; scalar d2; X, p -> q */
    {"headscan_igm", 0, 2, 1, 2, 1, {4, NP}, {0, 0}, {5}, {0}, {0}},
    /* q, F, p -> tau */
    {"headscan_static_torques", 0, 0, 0, 3, 1, {5, 3, NP}, {0, 0, 0}, {3}, {0}, {0}},
    /* q, F, p -> g */
    {"headscan_criterion_gradient", 0, 0, 0, 3, 1, {5, 3, NP}, {0, 0, 0}, {5}, {0}, {0}},
    /* q, dq, ddq, F, p, I -> tau */
    {"headscan_inverse_dynamics", 0, 0, 0, 6, 1, {5, 5, 5, 3, NP, NI}, {0, 0, 0, 0, 0, 0},
     {5}, {0}, {0}},
    /* scalars K, k0; q, Xd, F, p -> q_next */
    {"headscan_pointwise_step", 0, 0, 2, 4, 1, {5, 4, 3, NP}, {0, 0, 0, 0}, {5}, {0}, {0}},
    /* ints i, max_iter; scalars K, k0, tol; X, F, p, q0 -> Q, iterations */
    {"headscan_pointwise_trajectory", 1, 2, 3, 4, 2, {0, 0, NP, 5}, {4, 3, 0, 0}, {0, 0},
     {5, 1}, {0, 1}},
    /* ints i, j; scalars d2, d2_min, d2_max, step, tol; X, F, p, b -> lo, hi */
    {"headscan_valid_interval", 0, 2, 5, 4, 2, {4, 3, NP, NB}, {0, 0, 0, 0}, {1, 1}, {0, 0},
     {0, 0}},
    /* ints i, j; scalars d2_min, d2_max, step, tol; X, F, d2, p, b -> lo, hi, ok */
    {"headscan_valid_intervals", 1, 2, 4, 5, 3, {0, 0, 0, NP, NB}, {4, 3, 1, 0, 0}, {0, 0, 0},
     {1, 1, 1}, {0, 0, 1}},
};

typedef struct {
    int fn, n;
    unsigned nullmask; /* bit k: input k is NULL; bit nin + k: output k is NULL */
    int ints[2];
    double scal[5];
    double *in[MAX_ARRAYS];
    void *out[MAX_OUTPUTS];
} Call;

static long violations = 0;
static int verbose = 1;
static double P0[NP], B0[NB];

/* --- arrays ------------------------------------------------------------------------------ */

static int count(int fixed, int per_n, int n) { return fixed + per_n * (n > 0 ? n : 0); }

static int in_size(const Call *c, int k) {
    const Spec *s = &SPECS[c->fn];
    return count(s->in_fixed[k], s->in_per_n[k], c->n);
}

static int out_size(const Call *c, int k) {
    const Spec *s = &SPECS[c->fn];
    return count(s->out_fixed[k], s->out_per_n[k], c->n);
}

/* Heap blocks of exactly the documented size (malloc(0) for none), so ASan sees overruns. */
static void allocate(Call *c) {
    const Spec *s = &SPECS[c->fn];
    int k, e;
    for (k = 0; k < s->nin; ++k) c->in[k] = malloc((size_t)in_size(c, k) * sizeof(double));
    for (k = 0; k < s->nout; ++k) {
        int m = out_size(c, k);
        if (s->out_int[k]) {
            int *o = malloc((size_t)m * sizeof(int));
            for (e = 0; e < m; ++e) o[e] = ISENTINEL;
            c->out[k] = o;
        } else {
            double *o = malloc((size_t)m * sizeof(double));
            for (e = 0; e < m; ++e) o[e] = SENTINEL;
            c->out[k] = o;
        }
    }
}

static void release(Call *c) {
    const Spec *s = &SPECS[c->fn];
    int k;
    for (k = 0; k < s->nin; ++k) free(c->in[k]);
    for (k = 0; k < s->nout; ++k) free(c->out[k]);
}

static int is_null(const Call *c, int bit) { return (c->nullmask >> bit) & 1u; }

static const double *IN(const Call *c, int k) { return is_null(c, k) ? NULL : c->in[k]; }

static void *OUT(const Call *c, int k) {
    return is_null(c, SPECS[c->fn].nin + k) ? NULL : c->out[k];
}

static double *dout(const Call *c, int k) { return (double *)c->out[k]; }
static int *iout(const Call *c, int k) { return (int *)c->out[k]; }

/* --- the call ---------------------------------------------------------------------------- */

static int invoke(const Call *c) {
    const int *I = c->ints;
    const double *S = c->scal;
    switch (c->fn) {
    case DGM: return headscan_dgm(IN(c, 0), IN(c, 1), OUT(c, 0));
    case JACOBIAN: return headscan_jacobian(IN(c, 0), IN(c, 1), OUT(c, 0));
    case IGM: return headscan_igm(IN(c, 0), S[0], I[0], I[1], IN(c, 1), OUT(c, 0));
    case STATIC_TORQUES: return headscan_static_torques(IN(c, 0), IN(c, 1), IN(c, 2), OUT(c, 0));
    case CRITERION_GRADIENT:
        return headscan_criterion_gradient(IN(c, 0), IN(c, 1), IN(c, 2), OUT(c, 0));
    case INVERSE_DYNAMICS:
        return headscan_inverse_dynamics(IN(c, 0), IN(c, 1), IN(c, 2), IN(c, 3), IN(c, 4),
                                         IN(c, 5), OUT(c, 0));
    case POINTWISE_STEP:
        return headscan_pointwise_step(IN(c, 0), IN(c, 1), IN(c, 2), IN(c, 3), S[0], S[1],
                                       OUT(c, 0));
    case POINTWISE_TRAJECTORY:
        return headscan_pointwise_trajectory(c->n, IN(c, 0), I[0], IN(c, 1), IN(c, 2), IN(c, 3),
                                             S[0], S[1], S[2], I[1], OUT(c, 0), OUT(c, 1));
    case VALID_INTERVAL:
        return headscan_valid_interval(IN(c, 0), IN(c, 1), S[0], I[0], I[1], IN(c, 2), IN(c, 3),
                                       S[1], S[2], S[3], S[4], OUT(c, 0), OUT(c, 1));
    default:
        return headscan_valid_intervals(c->n, IN(c, 0), IN(c, 1), IN(c, 2), I[0], I[1],
                                        IN(c, 3), IN(c, 4), S[0], S[1], S[2], S[3], OUT(c, 0),
                                        OUT(c, 1), OUT(c, 2));
    }
}

/* --- the contract, restated -------------------------------------------------------------- */

static int finite_all(const double *v, int m) {
    int k;
    for (k = 0; k < m; ++k)
        if (!isfinite(v[k])) return 0;
    return 1;
}

static int branch_ok(int i) { return i == 1 || i == 2; }

/* A NULL pointer that the header does not allow: any, except the per-sample arrays (those
 * with a per-n size) when n == 0. */
static int bad_null(const Call *c) {
    const Spec *s = &SPECS[c->fn];
    int k;
    for (k = 0; k < s->nin; ++k)
        if (is_null(c, k) && !(s->in_per_n[k] && c->n == 0)) return 1;
    for (k = 0; k < s->nout; ++k)
        if (is_null(c, s->nin + k) && !(s->out_per_n[k] && c->n == 0)) return 1;
    return 0;
}

/* b, the stroke, step and tol of headscan_valid_interval(s) outside their documented ranges. */
static int bad_interval_arguments(const double *p, const double *b, const double *S) {
    int k;
    double d2_min = S[0], d2_max = S[1], step = S[2], tol = S[3];
    if (!(isfinite(d2_min) && isfinite(d2_max) && d2_min <= d2_max)) return 1;
    if (!(isfinite(step) && step > 0 && isfinite(tol) && tol >= 0)) return 1;
    if (!finite_all(p, NP)) return 1;
    for (k = 0; k < NB; ++k)
        if (isnan(b[k])) return 1;
    if (!(b[0] >= 0)) return 1;
    if (!isfinite(b[1]) || !isfinite(b[2]) || !(b[1] <= b[2])) return 1;
    for (k = 3; k < 9; k += 2)
        if (!(b[k] <= b[k + 1])) return 1;
    for (k = 9; k < 12; ++k)
        if (!(b[k] >= 0)) return 1;
    return 0;
}

static int expected_bad(const Call *c) {
    const int *I = c->ints;
    const double *S = c->scal;
    if (SPECS[c->fn].batch && c->n < 0) return 1;
    if (bad_null(c)) return 1;
    switch (c->fn) {
    case IGM: return !branch_ok(I[0]) || !branch_ok(I[1]);
    case POINTWISE_TRAJECTORY:
        return !branch_ok(I[0]) || !isfinite(S[0]) || !isfinite(S[1]) || !(S[2] > 0) ||
               I[1] < 1 || I[1] > INT_MAX - 1 || !finite_all(c->in[2], NP) ||
               !finite_all(c->in[3], 5);
    case VALID_INTERVAL:
        return !branch_ok(I[0]) || !branch_ok(I[1]) ||
               bad_interval_arguments(c->in[2], c->in[3], S + 1);
    case VALID_INTERVALS:
        return !branch_ok(I[0]) || !branch_ok(I[1]) ||
               bad_interval_arguments(c->in[3], c->in[4], S);
    default: return 0;
    }
}

static int untouched_d(const double *v, int m) {
    int k;
    for (k = 0; k < m; ++k)
        if (!(v[k] == SENTINEL)) return 0;
    return 1;
}

static int untouched_i(const int *v, int m) {
    int k;
    for (k = 0; k < m; ++k)
        if (v[k] != ISENTINEL) return 0;
    return 1;
}

static int fails = 0;

static void fail(const Call *c, const char *what, double value) {
    ++fails;
    ++violations;
    if (verbose && violations <= 40)
        printf("VIOLATION %s: %s (%.17g)\n", SPECS[c->fn].name, what, value);
}

/* The IGM reaches d2 for the task X within the reach bound c4_max (clamped to 1). */
static int reached(const double *X, double d2, int i, int j, const double *p, double c4_max) {
    double out[6];
    headscan_igm_eval(X, d2, i == 1 ? 1.0 : -1.0, j == 1 ? 1.0 : -1.0, p, out);
    return fabs(out[5]) <= fmin(c4_max, 1.0) + 1e-9;
}

static void check_interval(const Call *c, const double *X, double d2, double lo, double hi,
                           const double *p, const double *b, const double *S) {
    if (!(isfinite(lo) && isfinite(hi))) fail(c, "valid interval not finite", lo);
    if (!(S[0] <= lo && lo <= d2 && d2 <= hi && hi <= S[1]))
        fail(c, "valid interval does not bracket d2 in the stroke", d2);
    if (!reached(X, d2, c->ints[0], c->ints[1], p, b[0]) ||
        !reached(X, lo, c->ints[0], c->ints[1], p, b[0]) ||
        !reached(X, hi, c->ints[0], c->ints[1], p, b[0]))
        fail(c, "valid interval holds d2 that the IGM does not reach (|c4| > min(c4_max, 1))",
             b[0]);
}

/* The checks after a call; returns the number of violations it found. */
static int check(const Call *c, int status, double cpu_s) {
    const Spec *s = &SPECS[c->fn];
    int bad = expected_bad(c), k, e;
    int bad_code = c->fn == POINTWISE_TRAJECTORY ? HEADSCAN_TRAJECTORY_BAD_ARGUMENT
                                                 : HEADSCAN_BAD_ARGUMENT;
    fails = 0;
    if (cpu_s > CPU_BUDGET_S) fail(c, "call took more CPU seconds than the budget", cpu_s);
    if (bad && status != bad_code) fail(c, "argument out of range not refused", status);
    if (!bad && status == bad_code) fail(c, "argument in range refused", status);
    if (status == bad_code) {
        /* Nothing written, but valid_intervals' ok, which is all 0. */
        for (k = 0; k < s->nout; ++k) {
            if (is_null(c, s->nin + k)) continue;
            if (c->fn == VALID_INTERVALS && k == 2) {
                for (e = 0; e < out_size(c, k); ++e)
                    if (iout(c, k)[e] != 0) fail(c, "ok not 0 after a bad argument", e);
            } else if (s->out_int[k] ? !untouched_i(iout(c, k), out_size(c, k))
                                     : !untouched_d(dout(c, k), out_size(c, k))) {
                fail(c, "output written for a bad argument", k);
            }
        }
        return fails;
    }
    switch (c->fn) {
    case DGM:
    case JACOBIAN:
    case STATIC_TORQUES:
    case CRITERION_GRADIENT:
    case INVERSE_DYNAMICS:
        if (status != 0 && status != 1) fail(c, "status not 0, 1 or bad argument", status);
        if (status == 0 && !finite_all(dout(c, 0), out_size(c, 0)))
            fail(c, "status 0 with an output not finite", 0);
        if (status == 1 && finite_all(dout(c, 0), out_size(c, 0)))
            fail(c, "status 1 with every output finite", 1);
        break;
    case IGM:
    case POINTWISE_STEP:
        if (status != 0 && status != 1) fail(c, "status not 0, 1 or bad argument", status);
        if (status == 0 && !finite_all(dout(c, 0), 5)) fail(c, "status 0 with q not finite", 0);
        if (status != 0 && !untouched_d(dout(c, 0), 5)) fail(c, "output written on failure", 1);
        break;
    case POINTWISE_TRAJECTORY: {
        int n = c->n, max_iter = c->ints[1], last = n, counted = 0;
        const double *Q = dout(c, 0);
        const int *its = iout(c, 1);
        if (status < -n || status > n) fail(c, "status outside [-n, n]", status);
        if (status < 0) last = -status - 1;
        for (k = 0; k < n; ++k) {
            if (k <= last && k < n && (k < last || status < 0)) {
                int hi = k == last ? max_iter : max_iter + 1;
                if (!finite_all(Q + 5 * k, 5)) fail(c, "a written row of Q not finite", k);
                if (its[k] < 1 || its[k] > hi) fail(c, "iterations out of range", its[k]);
                if (k < last && its[k] == max_iter + 1) ++counted;
            } else if (!untouched_d(Q + 5 * k, 5) || its[k] != ISENTINEL) {
                fail(c, "a row after the failed sample written", k);
            }
        }
        if (status >= 0 && counted != status)
            fail(c, "status != samples at max_iter + 1", counted);
        break;
    }
    case VALID_INTERVAL:
        if (status != 0 && status != 1) fail(c, "status not 0, 1 or bad argument", status);
        if (status == 0)
            check_interval(c, c->in[0], c->scal[0], dout(c, 0)[0], dout(c, 1)[0], c->in[2],
                           c->in[3], c->scal + 1);
        else if (!untouched_d(dout(c, 0), 1) || !untouched_d(dout(c, 1), 1))
            fail(c, "lo, hi written on failure", status);
        break;
    default: { /* VALID_INTERVALS */
        int invalid = 0;
        for (k = 0; k < c->n; ++k) {
            int ok = iout(c, 2)[k];
            double lo = dout(c, 0)[k], hi = dout(c, 1)[k];
            if (ok != 0 && ok != 1) fail(c, "ok not 0 or 1", ok);
            if (ok == 1)
                check_interval(c, c->in[0] + 4 * k, c->in[2][k], lo, hi, c->in[3], c->in[4],
                               c->scal);
            else if (!(lo == SENTINEL && hi == SENTINEL))
                fail(c, "lo, hi written for a sample that is not valid", k);
            invalid += ok != 1;
        }
        if (status != invalid) fail(c, "status != samples not valid", status);
        break;
    }
    }
    return fails;
}

/* Run, time and check one call; print its RESULT line in replay mode. */
static long calls[NFUN], ok_calls[NFUN], failed_calls[NFUN], refused_calls[NFUN];

static int run(const Call *c, int print) {
    const Spec *s = &SPECS[c->fn];
    clock_t t0 = clock();
    int status = invoke(c), nviol, k, e;
    double cpu = (double)(clock() - t0) / CLOCKS_PER_SEC;
    nviol = check(c, status, cpu);
    ++calls[c->fn];
    if (status == (c->fn == POINTWISE_TRAJECTORY ? HEADSCAN_TRAJECTORY_BAD_ARGUMENT
                                                 : HEADSCAN_BAD_ARGUMENT))
        ++refused_calls[c->fn];
    else if (status == 0)
        ++ok_calls[c->fn];
    else
        ++failed_calls[c->fn];
    if (print) {
        printf("RESULT %s %d %d", s->name, status, nviol);
        for (k = 0; k < s->nout; ++k)
            for (e = 0; e < out_size(c, k); ++e) {
                if (s->out_int[k])
                    printf(" %d", iout(c, k)[e]);
                else
                    printf(" %.17g", dout(c, k)[e]);
            }
        printf("\n");
    }
    return nviol;
}

/* --- random arguments -------------------------------------------------------------------- */

static unsigned long long rng_state = 1;

static unsigned long long next_u64(void) { /* splitmix64 */
    unsigned long long z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double uniform(double a, double b) {
    return a + (b - a) * ((double)(next_u64() >> 11) / 9007199254740992.0);
}

static int chance(double p) { return uniform(0.0, 1.0) < p; }

static int pick(int m) { return (int)(next_u64() % (unsigned long long)m); }

static double special(void) {
    static double pool[16];
    static int ready = 0;
    if (!ready) {
        double v[16];
        v[0] = NAN;
        v[1] = HUGE_VAL;
        v[2] = -HUGE_VAL;
        v[3] = 1e300;
        v[4] = -1e300;
        v[5] = DBL_MAX;
        v[6] = -DBL_MAX;
        v[7] = 1e-300;
        v[8] = -1e-300;
        v[9] = DBL_MIN;
        v[10] = nextafter(0.0, 1.0);
        v[11] = 0.0;
        v[12] = -0.0;
        v[13] = 1e20;
        v[14] = -1e20;
        v[15] = -NAN;
        memcpy(pool, v, sizeof pool);
        ready = 1;
    }
    return pool[pick(16)];
}

/* A typical value in [a, b], or (with probability p_special) a special one. */
static double value(double a, double b, double p_special) {
    return chance(p_special) ? special() : uniform(a, b);
}

static int bad_int(void) {
    static const int pool[6] = {0, 3, -1, INT_MIN, INT_MAX, -2};
    return pool[pick(6)];
}

static int branch(void) { return chance(0.94) ? 1 + pick(2) : bad_int(); }

/* Overwrite some entries of an array with special values. */
static void corrupt(double *v, int m, double p_some, double p_all) {
    int k;
    if (m == 0) return;
    if (chance(p_all)) {
        for (k = 0; k < m; ++k) v[k] = special();
    } else if (chance(p_some)) {
        int times = 1 + pick(2);
        while (times--) v[pick(m)] = special();
    }
}

static void fill(double *v, int m, double a, double b) {
    int k;
    for (k = 0; k < m; ++k) v[k] = uniform(a, b);
}

static void fill_params(double *p) {
    int k;
    for (k = 0; k < NP; ++k) p[k] = P0[k] * uniform(0.8, 1.2);
    p[16] = uniform(0.0, 5.0);
    if (chance(0.05)) p[2] = p[1]; /* L2 = L3 */
    corrupt(p, NP, 0.08, 0.01);
}

static void fill_q(double *q) {
    fill(q, 5, -3.0, 3.0);
    q[1] = uniform(-0.2, 1.7);
}

static void fill_task(double *X) {
    X[0] = uniform(-1.5, 1.5);
    X[1] = uniform(-1.5, 1.5);
    X[2] = uniform(0.5, 2.5);
    X[3] = uniform(-3.2, 3.2);
}

static void fill_bounds(double *b) {
    int k;
    memcpy(b, B0, sizeof B0);
    b[0] = chance(0.3) ? uniform(1.0, 2.0) : uniform(0.85, 1.0); /* c4_max above 1, too */
    b[1] = -TWO_PI;
    b[2] = TWO_PI;
    if (chance(0.3)) {
        b[1] = uniform(-4.0, 0.0);
        b[2] = b[1] + uniform(0.5, 7.0);
    }
    for (k = 3; k < 9; k += 2) {
        b[k] = chance(0.75) ? -HUGE_VAL : uniform(-3.0, 0.0);
        b[k + 1] = chance(0.75) ? HUGE_VAL : uniform(0.0, 3.0);
    }
    for (k = 9; k < 12; ++k) b[k] = chance(0.75) ? HUGE_VAL : uniform(0.0, 60.0);
    if (chance(0.03)) b[pick(NB)] *= -1.0; /* out of order or negative */
    corrupt(b, NB, 0.06, 0.005);
}

/* The task of the DGM at q on branch i (physical alpha), so that the IGM and the iteration
 * have an answer. */
static void task_of(const double *q, int i, const double *p, double *X) {
    double Xa[4];
    headscan_dgm_eval(q, p, Xa);
    memcpy(X, Xa, sizeof Xa);
    if (i == 2) X[3] = -X[3];
}

static void random_call(Call *c) {
    const Spec *s;
    int k;
    double *v;
    memset(c, 0, sizeof *c);
    c->fn = pick(NFUN);
    s = &SPECS[c->fn];
    c->n = 0;
    if (s->batch) {
        c->n = chance(0.1) ? 0 : 1 + pick(6);
        if (chance(0.04)) c->n = chance(0.5) ? -1 : INT_MIN;
    }
    c->nullmask = 0;
    if (chance(0.04)) c->nullmask = 1u << pick(s->nin + s->nout);
    allocate(c);
    /* Typical arguments first, then corruption. */
    for (k = 0; k < s->nin; ++k) {
        v = c->in[k];
        fill(v, in_size(c, k), -2.0, 2.0);
    }
    switch (c->fn) {
    case DGM:
    case JACOBIAN:
        fill_q(c->in[0]);
        fill_params(c->in[1]);
        corrupt(c->in[0], 5, 0.15, 0.02);
        break;
    case IGM: {
        double q[5];
        c->ints[0] = branch();
        c->ints[1] = branch();
        fill_params(c->in[1]);
        fill_q(q);
        if (chance(0.5) && branch_ok(c->ints[0]) && finite_all(c->in[1], NP)) {
            task_of(q, c->ints[0], c->in[1], c->in[0]);
            c->scal[0] = q[1];
        } else {
            fill_task(c->in[0]);
            c->scal[0] = uniform(-0.5, 2.0);
        }
        if (chance(0.05)) { /* the wrist centre on joint 3, with L2 = L3 (exactly: alpha = 0) */
            double *p = c->in[1], *X = c->in[0];
            p[2] = p[1];
            X[1] = X[3] = 0.0;
            X[2] = p[0] + p[3];
            c->scal[0] = fabs(X[0]);
            c->ints[0] = 1;
        }
        corrupt(c->in[0], 4, 0.15, 0.02);
        if (chance(0.1)) c->scal[0] = special();
        break;
    }
    case STATIC_TORQUES:
    case CRITERION_GRADIENT:
        fill_q(c->in[0]);
        fill(c->in[1], 3, -40.0, 40.0);
        fill_params(c->in[2]);
        corrupt(c->in[0], 5, 0.1, 0.02);
        corrupt(c->in[1], 3, 0.1, 0.02);
        break;
    case INVERSE_DYNAMICS:
        fill_q(c->in[0]);
        fill(c->in[1], 5, -2.0, 2.0);
        fill(c->in[2], 5, -5.0, 5.0);
        if (chance(0.2)) memset(c->in[1], 0, 5 * sizeof(double));
        if (chance(0.2)) memset(c->in[2], 0, 5 * sizeof(double));
        fill(c->in[3], 3, -40.0, 40.0);
        fill_params(c->in[4]);
        fill(c->in[5], NI, -0.02, 0.05);
        for (k = 0; k < 6; ++k) corrupt(c->in[k], in_size(c, k), 0.06, 0.01);
        break;
    case POINTWISE_STEP: {
        double X[4];
        fill_q(c->in[0]);
        fill_params(c->in[3]);
        headscan_dgm_eval(c->in[0], c->in[3], X);
        for (k = 0; k < 4; ++k) c->in[1][k] = X[k] + uniform(-0.01, 0.01);
        fill(c->in[2], 3, -30.0, 30.0);
        c->scal[0] = value(0.0, 3.0, 0.1);
        c->scal[1] = value(0.0, 1e-2, 0.1);
        for (k = 0; k < 3; ++k) corrupt(c->in[k], in_size(c, k), 0.1, 0.02);
        break;
    }
    case POINTWISE_TRAJECTORY: {
        int n = c->n > 0 ? c->n : 0, i = branch(), smooth = chance(0.6);
        double q0[5], dq[5], q[5];
        c->ints[0] = i;
        c->ints[1] = chance(0.9) ? 1 + pick(chance(0.5) ? 4 : 60) : bad_int();
        c->scal[0] = chance(0.8) ? uniform(0.2, 1.5) : value(0.0, 60.0, 0.3);
        c->scal[1] = value(0.0, 2e-3, 0.05);
        c->scal[2] = chance(0.9) ? uniform(1e-12, 1e-6) : value(-1.0, 1.0, 0.5);
        fill_params(c->in[2]);
        fill_q(q0);
        q0[3] = (chance(0.5) ? 1.0 : -1.0) * uniform(0.4, 2.4);
        fill(dq, 5, -0.02, 0.02);
        for (k = 0; k < n; ++k) {
            int e;
            for (e = 0; e < 5; ++e) q[e] = q0[e] + k * dq[e];
            if (smooth && finite_all(c->in[2], NP))
                task_of(q, branch_ok(i) ? i : 1, c->in[2], c->in[0] + 4 * k);
            else
                fill_task(c->in[0] + 4 * k);
            fill(c->in[1] + 3 * k, 3, -25.0, 25.0);
        }
        memcpy(c->in[3], q0, sizeof q0);
        if (chance(0.05)) { /* INT_MAX - 1 steps allowed: K = k0 = 0 converges at once */
            c->ints[1] = INT_MAX - 1;
            c->scal[0] = c->scal[1] = 0.0;
            c->scal[2] = 1e-9;
        }
        corrupt(c->in[0], in_size(c, 0), 0.1, 0.01);
        corrupt(c->in[1], in_size(c, 1), 0.05, 0.01);
        corrupt(c->in[3], 5, 0.05, 0.01);
        break;
    }
    case VALID_INTERVAL:
    case VALID_INTERVALS: {
        int single = c->fn == VALID_INTERVAL, n = single ? 1 : (c->n > 0 ? c->n : 0);
        double *X = c->in[0], *F = c->in[1], *p = c->in[single ? 2 : 3];
        double *b = c->in[single ? 3 : 4], *S = c->scal + (single ? 1 : 0), q[5];
        c->ints[0] = branch();
        c->ints[1] = branch();
        fill_params(p);
        fill_bounds(b);
        S[0] = 0.0;
        S[1] = 1.5;
        if (chance(0.2)) {
            S[0] = uniform(-2.0, 1.0);
            S[1] = S[0] + uniform(0.0, 2.0);
        }
        if (chance(0.05)) S[pick(2)] = special();
        if (chance(0.02)) {
            S[0] = -DBL_MAX;
            S[1] = DBL_MAX;
        }
        S[2] = chance(0.9) ? uniform(0.002, 0.05) : value(0.0, 0.1, 0.5);
        if (chance(0.01)) S[2] = chance(0.5) ? 1e-300 : nextafter(0.0, 1.0); /* tiny step */
        S[3] = chance(0.9) ? uniform(0.0, 1e-6) : value(-1.0, 1.0, 0.5);
        for (k = 0; k < n; ++k) {
            double *d2 = single ? &c->scal[0] : &c->in[2][k];
            fill_q(q);
            q[3] = uniform(-2.4, 2.4);
            if (finite_all(p, NP))
                task_of(q, branch_ok(c->ints[0]) ? c->ints[0] : 1, p, X + 4 * k);
            else
                fill_task(X + 4 * k);
            *d2 = chance(0.7) ? q[1] : uniform(-0.2, 1.7);
            fill(F + 3 * k, 3, -30.0, 30.0);
        }
        corrupt(X, 4 * n, 0.1, 0.01);
        corrupt(F, 3 * n, 0.05, 0.01);
        if (single && chance(0.05)) c->scal[0] = special();
        if (!single) corrupt(c->in[2], n, 0.05, 0.01);
        break;
    }
    default: break;
    }
}

/* --- the regression cases: defects that the contract excludes ------------------------------ */

static void set_params(double *p) { memcpy(p, P0, sizeof P0); }

static void start(Call *c, int fn, int n) {
    memset(c, 0, sizeof *c);
    c->fn = fn;
    c->n = n;
    allocate(c);
}

static void regress(void) {
    Call c;
    double q[5] = {0.3, 0.6, -0.4, 1.1, 0.2};
    int k, bad_branches[4] = {0, 3, -1, INT_MIN};
    /* headscan_pointwise_step at NaN / inf inputs: status 1, not 0 with a NaN q_next. */
    for (k = 0; k < 4; ++k) {
        double X[4];
        start(&c, POINTWISE_STEP, 0);
        memcpy(c.in[0], q, sizeof q);
        set_params(c.in[3]);
        headscan_dgm_eval(q, c.in[3], X);
        memcpy(c.in[1], X, sizeof X);
        c.in[2][0] = c.in[2][1] = c.in[2][2] = 1.0;
        c.scal[0] = 1.0;
        c.scal[1] = 1e-3;
        if (k == 0) c.in[1][0] = NAN;
        if (k == 1) c.in[2][2] = HUGE_VAL;
        if (k == 2) c.scal[0] = NAN;
        if (k == 3) c.scal[1] = HUGE_VAL;
        run(&c, 0);
        release(&c);
    }
    /* headscan_pointwise_trajectory on branches 0, 3, -1, INT_MIN: refused, not run as i = 1. */
    for (k = 0; k < 4; ++k) {
        int s;
        start(&c, POINTWISE_TRAJECTORY, 3);
        set_params(c.in[2]);
        memcpy(c.in[3], q, sizeof q);
        for (s = 0; s < 3; ++s) {
            headscan_dgm_eval(q, c.in[2], c.in[0] + 4 * s);
            c.in[1][3 * s] = c.in[1][3 * s + 1] = c.in[1][3 * s + 2] = 0.0;
        }
        c.ints[0] = bad_branches[k];
        c.ints[1] = 50;
        c.scal[0] = 1.0;
        c.scal[1] = 1e-3;
        c.scal[2] = 1e-9;
        run(&c, 0);
        release(&c);
    }
    /* headscan_valid_interval with c4_max > 1: no d2 beyond the IGM's reach; and a tiny step
     * (and the smallest subnormal) must return. */
    for (k = 0; k < 3; ++k) {
        double qq[5] = {0.2, 0.5, -0.3, 1.2, 0.1};
        int e;
        start(&c, VALID_INTERVAL, 0);
        set_params(c.in[2]);
        headscan_dgm_eval(qq, c.in[2], c.in[0]);
        c.in[1][0] = c.in[1][1] = c.in[1][2] = 0.0;
        memcpy(c.in[3], B0, sizeof B0);
        c.in[3][0] = k == 0 ? 1.5 : 1.0;
        c.in[3][1] = -TWO_PI;
        c.in[3][2] = TWO_PI;
        for (e = 3; e < 9; e += 2) {
            c.in[3][e] = -HUGE_VAL;
            c.in[3][e + 1] = HUGE_VAL;
        }
        c.in[3][9] = c.in[3][10] = c.in[3][11] = HUGE_VAL;
        c.ints[0] = c.ints[1] = 1;
        c.scal[0] = qq[1];
        c.scal[1] = -1.0;
        c.scal[2] = 3.0;
        c.scal[3] = k == 0 ? 0.01 : (k == 1 ? 1e-300 : nextafter(0.0, 1.0));
        c.scal[4] = 1e-9;
        run(&c, 0);
        release(&c);
    }
    /* headscan_igm with L2 = L3 and the wrist centre on joint 3: theta3 is undefined. */
    {
        double r;
        start(&c, IGM, 0);
        set_params(c.in[1]);
        c.in[1][2] = c.in[1][1];
        /* (alpha = 0, y = 0: the wrist centre exactly on joint 3 in floating point) */
        c.in[0][0] = 0.5;
        c.in[0][1] = 0.0;
        c.in[0][3] = 0.0;
        r = c.in[0][0];
        c.in[0][2] = c.in[1][0] + c.in[1][3];
        c.scal[0] = r;
        c.ints[0] = c.ints[1] = 1;
        run(&c, 0);
        release(&c);
    }
}

/* --- replay ------------------------------------------------------------------------------ */

static int find(const char *name) {
    int k;
    for (k = 0; k < NFUN; ++k)
        if (strcmp(SPECS[k].name, name) == 0) return k;
    return -1;
}

static int read_call(Call *c) {
    char name[64];
    unsigned mask;
    int n, k, e;
    const Spec *s;
    if (scanf("%63s", name) != 1) return 0;
    memset(c, 0, sizeof *c);
    c->fn = find(name);
    if (c->fn < 0 || scanf("%u %d", &mask, &n) != 2) {
        fprintf(stderr, "contract_driver: bad replay line at %s\n", name);
        exit(2);
    }
    s = &SPECS[c->fn];
    c->n = s->batch ? n : 0;
    c->nullmask = mask;
    if (s->batch && c->n > 64) {
        fprintf(stderr, "contract_driver: n = %d too large for replay\n", c->n);
        exit(2);
    }
    for (k = 0; k < s->nints; ++k)
        if (scanf("%d", &c->ints[k]) != 1) exit(2);
    for (k = 0; k < s->nscal; ++k)
        if (scanf("%lf", &c->scal[k]) != 1) exit(2);
    allocate(c);
    for (k = 0; k < s->nin; ++k)
        for (e = 0; e < in_size(c, k); ++e)
            if (scanf("%lf", &c->in[k][e]) != 1) exit(2);
    return 1;
}

int main(int argc, char **argv) {
    const char *mode = argc > 1 ? argv[1] : "random";
    long cases = argc > 2 ? atol(argv[2]) : 20000, k;
    int f;
    Call c;
    for (f = 0; f < NP; ++f)
        if (scanf("%lf", &P0[f]) != 1) {
            fprintf(stderr, "contract_driver: stdin must start with %d parameters\n", NP);
            return 2;
        }
    for (f = 0; f < NB; ++f)
        if (scanf("%lf", &B0[f]) != 1) {
            fprintf(stderr, "contract_driver: then %d bounds\n", NB);
            return 2;
        }
    rng_state = argc > 3 ? strtoull(argv[3], NULL, 10) : 1;
    if (strcmp(mode, "replay") == 0) {
        while (read_call(&c)) {
            run(&c, 1);
            release(&c);
        }
        return violations ? 1 : 0;
    }
    regress();
    if (strcmp(mode, "random") == 0)
        for (k = 0; k < cases; ++k) {
            random_call(&c);
            run(&c, 0);
            release(&c);
        }
    for (f = 0; f < NFUN; ++f)
        printf("%s calls %ld ok %ld failed %ld refused %ld\n", SPECS[f].name, calls[f],
               ok_calls[f], failed_calls[f], refused_calls[f]);
    printf("violations %ld\n", violations);
    return violations ? 1 : 0;
}
