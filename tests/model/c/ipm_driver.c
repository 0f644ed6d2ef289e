/* Random-input driver for the sanitizer build of the interior point's loop
 * (ocp/model/c/headscan_ocp_ipm.c, tests/model/test_clib.py): random banded QPs, convex or not,
 * with one- and two-sided rows, solved in full or cut short, every array on the heap at its
 * exact size so that an access beyond one is reported; f evaluated here, or on every other trial
 * by the model phase's band quadratic (headscan_ocp_band_model_eval, the same f). Usage:
 * ipm_driver TRIALS SEED; prints the statuses' counts. */
#include <stdio.h>
#include <stdlib.h>

typedef int (*evaluate_fn)(void *, const double *, double *, double *, double *);
int headscan_ocp_ipm_solve(int n, int kd, int rows, const int *start, const double *vals,
                           int sides, const int *row, const double *sign, const double *bound,
                           const double *opt, evaluate_fn evaluate, void *ctx, double *x,
                           double *Ax, double *s, double *z, double *f, double *g, double *H,
                           double *stats);
int headscan_ocp_ipm_nopt(void);
int headscan_ocp_band_model_size(void);
int headscan_ocp_band_model_init(void *ctx, int n, int kd, const double *x0, const double *g0,
                                 const double *ab, double *d, double *Md);
int headscan_ocp_band_model_eval(void *ctx, const double *x, double *f, double *g, double *H);

static int n_var;
static double *Q, *c;

static double uniform(void) { return (double)rand() / RAND_MAX; }

/* p reallocated to count elements of size bytes (at least one); exits if that fails */
static void *exact(void *p, int count, size_t size) {
    void *q = realloc(p, (size_t)(count > 0 ? count : 1) * size);
    if (!q) exit(3);
    return q;
}

/* f = sum Q_i x_i^2 / 2 + c_i x_i, a diagonal band */
static int evaluate(void *ctx, const double *x, double *f, double *g, double *H) {
    double v = 0.0;
    int i, k;
    (void)ctx;
    for (i = 0; i < n_var; ++i) {
        v += 0.5 * Q[i] * x[i] * x[i] + c[i] * x[i];
        g[i] = Q[i] * x[i] + c[i];
        for (k = 0; k < 4; ++k) H[4 * i + k] = k == 3 ? Q[i] : 0.0;
    }
    *f = v;
    return 0;
}

int main(int argc, char **argv) {
    const int trials = argc > 1 ? atoi(argv[1]) : 100, nopt = headscan_ocp_ipm_nopt();
    int counts[8] = {0}, t, i, k;
    srand(argc > 2 ? (unsigned)atoi(argv[2]) : 1u);
    for (t = 0; t < trials; ++t) {
        const int n = 4 + rand() % 30, rows = rand() % 40;
        int sides = 0; /* each row one side, the other or both */
        int *start = malloc(sizeof(int) * (rows + 1)), *row = malloc(sizeof(int) * (2 * rows + 1));
        double *vals = malloc(sizeof(double) * (4 * rows + 1));
        double *sign = malloc(sizeof(double) * (2 * rows + 1));
        double *bound = malloc(sizeof(double) * (2 * rows + 1));
        double *s = malloc(sizeof(double) * (2 * rows + 1)), *z = malloc(sizeof(double) * (2 * rows + 1));
        double *x = malloc(sizeof(double) * n), *Ax = malloc(sizeof(double) * (rows + 1));
        double *g = malloc(sizeof(double) * n), *H = malloc(sizeof(double) * 4 * n);
        double *opt = malloc(sizeof(double) * nopt), f, stats[2];
        /* IPOPT's constants (interior.py's), tol 1e-10, mu0 1e-3, either strategy, f
         * unscaled (IPOPT's dual_inf_tol and compl_inf_tol as they are) */
        const double base[] = {100, 0.99, 1e-8, 30, 1e-4, 1e-20, 1e40, 2.2e-15, 10, 0.2, 1.5,
                               0.9999, 4, 1e10, 1e-10, 1e-9, 1e-3, 9e-12, 500, 1, 3, 1, 1e-4};
        int rc;
        n_var = n;
        Q = malloc(sizeof(double) * n), c = malloc(sizeof(double) * n);
        for (i = 0; i < nopt; ++i) opt[i] = i < (int)(sizeof base / sizeof *base) ? base[i] : 0;
        opt[18] = t % 2 ? 500 : 1 + rand() % 3; /* max_iter */
        opt[19] = t % 4 < 2;                     /* Mehrotra's free mode, else monotone */
        for (i = 0; i < n; ++i) {
            Q[i] = (t % 3 == 0 ? -0.1 : 0.5) + uniform();
            c[i] = uniform() - 0.5;
            x[i] = 3.0 * (uniform() - 0.5);
        }
        for (k = 0; k < rows; ++k) {
            double a = 0.0;
            start[k] = rand() % (n - 3);
            for (i = 0; i < 4; ++i) {
                vals[4 * k + i] = uniform() - 0.5;
                a += vals[4 * k + i] * x[start[k] + i];
            }
            Ax[k] = a;
            if (rand() % 3) { /* a lower side */
                row[sides] = k, sign[sides] = 1.0, bound[sides] = -1.0 - uniform();
                ++sides;
            }
            if (rand() % 3) { /* an upper side */
                row[sides] = k, sign[sides] = -1.0, bound[sides] = -(1.0 + uniform());
                ++sides;
            }
        }
        /* every array at its exact size now (at least one element), ASan's redzone after it */
        start = exact(start, rows, sizeof *start), vals = exact(vals, 4 * rows, sizeof *vals);
        Ax = exact(Ax, rows, sizeof *Ax), row = exact(row, sides, sizeof *row);
        sign = exact(sign, sides, sizeof *sign), bound = exact(bound, sides, sizeof *bound);
        s = exact(s, sides, sizeof *s), z = exact(z, sides, sizeof *z);
        for (i = 0; i < sides; ++i) {
            const double v = sign[i] * Ax[row[i]] - bound[i];
            s[i] = v > 0.01 ? v : 0.01;
            z[i] = 1.0;
        }
        if (t % 5 < 2) { /* the band model: x0 = 0, g0 = c, the band diag(Q) */
            void *model = malloc((size_t)headscan_ocp_band_model_size());
            double *x0 = calloc((size_t)n, sizeof(double)), *ab = calloc(4 * (size_t)n,
                                                                         sizeof(double));
            double *d = malloc(sizeof(double) * n), *Md = malloc(sizeof(double) * n);
            for (i = 0; i < n; ++i) ab[4 * i + 3] = Q[i];
            if (headscan_ocp_band_model_init(model, n, 3, x0, c, ab, d, Md)) exit(4);
            headscan_ocp_band_model_eval(model, x, &f, g, H);
            rc = headscan_ocp_ipm_solve(n, 3, rows, start, vals, sides, row, sign, bound, opt,
                                        headscan_ocp_band_model_eval, model, x, Ax, s, z, &f, g,
                                        H, stats);
            free(model), free(x0), free(ab), free(d), free(Md);
        } else {
            evaluate(NULL, x, &f, g, H);
            rc = headscan_ocp_ipm_solve(n, 3, rows, start, vals, sides, row, sign, bound, opt,
                                        evaluate, NULL, x, Ax, s, z, &f, g, H, stats);
        }
        counts[rc >= 0 && rc < 7 ? rc : 7]++;
        free(start), free(row), free(vals), free(sign), free(bound), free(s), free(z);
        free(x), free(Ax), free(g), free(H), free(opt), free(Q), free(c);
    }
    printf("statuses");
    for (i = 0; i < 8; ++i) printf(" %d", counts[i]);
    printf("\nrefused %d\n", counts[7]);
    return 0;
}
