/* The spline NLP's criterion term from the CasADi-generated OCP stage function (headscan_ocp.c)
 * over all samples, so the optimiser calls C once per NLP point instead of once per sample. Not part of the
 * embeddable library (libheadscan); compiled together with headscan_ocp.c for the optimiser. */
#include <pthread.h>
#include <stddef.h>

#include "headscan_ocp_band.h"

typedef long long int hs_casadi_int; /* CasADi's default casadi_int in headscan_ocp.c */

int headscan_ocp_fixed(const double **arg, double **res, hs_casadi_int *iw, double *w, int mem);
int headscan_ocp_fixed_work(hs_casadi_int *sz_arg, hs_casadi_int *sz_res, hs_casadi_int *sz_iw,
                            hs_casadi_int *sz_w);
const hs_casadi_int *headscan_ocp_fixed_sparsity_out(hs_casadi_int i);
void headscan_ocp_at_samples(int n, const double **arg, double **res);

#define HS_MAX_ARG 8
#define HS_MAX_IW 64
#define HS_MAX_W 1024

typedef int (*hs_work_fn)(hs_casadi_int *, hs_casadi_int *, hs_casadi_int *, hs_casadi_int *);

/* 1 if a generated function's work needs fit the arrays reserved here. */
static int fits(hs_work_fn work) {
    hs_casadi_int sz_arg, sz_res, sz_iw, sz_w;
    work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    return sz_arg <= HS_MAX_ARG && sz_res <= HS_MAX_ARG && sz_iw <= HS_MAX_IW && sz_w <= HS_MAX_W;
}

/* Doubles per sample of headscan_ocp_stage_fixed's pre (the generated _fixed's output). */
int headscan_ocp_nfixed(void) { return (int)headscan_ocp_fixed_sparsity_out(0)[0]; }

/* The stage function's part that needs the sample alone (headscan_ocp_fixed: the nodes that do
 * not depend on d2) at n samples X (n x 4), F (n x 3), p (17), si/sj branch signs, into pre
 * (n x headscan_ocp_nfixed()). Returns 0, -1 if the generated function needs more work memory
 * than reserved here, or its error. */
int headscan_ocp_stage_fixed(int n, const double *X, const double *F, const double *p,
                             double si, double sj, double *pre) {
    hs_casadi_int iw[HS_MAX_IW];
    double w[HS_MAX_W];
    const double *arg[HS_MAX_ARG];
    double *res[HS_MAX_ARG];
    const int size = headscan_ocp_nfixed();
    int k, rc;
    if (!fits(headscan_ocp_fixed_work)) return -1;
    arg[2] = p;
    arg[3] = &si;
    arg[4] = &sj;
    for (k = 0; k < n; ++k) {
        arg[0] = X + 4 * (size_t)k;
        arg[1] = F + 3 * (size_t)k;
        res[0] = pre + (size_t)size * k;
        rc = headscan_ocp_fixed(arg, res, iw, w, 0);
        if (rc) return rc;
    }
    return 0;
}

/* The criterion, its d2 derivative and its second d2 derivative (c, dc, ddc: n each) at n
 * samples: d2 (n), X (n x 4), F (n x 3), p (17), si/sj branch signs and the samples' pre
 * (headscan_ocp_stage_fixed), by the generated _at on several samples at once
 * (headscan_ocp_at_samples, symbolic/lanes.py): the values of headscan_ocp_all bit for bit,
 * without the part pre holds (about a fifth of the time: the table's angle and the task's sines
 * and cosines). Four samples at a time with AVX2, two with SSE2: 0.54 and 0.66 ms at 3 kg's
 * 9372 samples against 1.25 ms one at a time (one thread). */
static void stage_terms(int n, const double *d2, const double *X, const double *F,
                        const double *p, double si, double sj, const double *pre, double *c,
                        double *dc, double *ddc) {
    const double *arg[7];
    double *res[3];
    arg[0] = d2;
    arg[1] = X;
    arg[2] = F;
    arg[3] = p;
    arg[4] = &si;
    arg[5] = &sj;
    arg[6] = pre;
    res[0] = c;
    res[1] = dc;
    res[2] = ddc;
    headscan_ocp_at_samples(n, arg, res);
}

/* The criterion term of the spline NLP (ocp/methods/optimal/spline.py) at its coefficients c
 * (m), in one pass: d2 = B c at the n samples (sample k: coefficients span[k] .. span[k] + 3
 * with the basis values bw[4k .. 4k + 3]), the criterion and its two d2 derivatives there
 * (terms: 3 n doubles of work, left holding them), and
 *   f = sum_k w_k c_k,   grad = B^T (w c'),   hess = the band of B^T diag(w c'') B,
 * hess the lower band by rows (nnz = 4 m entries: M[j][i] at 4 j + 3 - (j - i)), sample k adding
 * bw[4k + a] bw[4k + b] w_k c''_k at M[span[k] + b][span[k] + a] for a <= b,
 * pre: the samples' headscan_ocp_stage_fixed. d2 (n) is written too. Returns 0. */
int headscan_ocp_spline(int n, int m, const double *c, const int *span, const double *bw,
                        const double *w, int nnz, const double *X, const double *F,
                        const double *p, double si, double sj, const double *pre, double *terms,
                        double *d2, double *f, double *grad, double *hess) {
    const double *dc = terms + n, *ddc = terms + 2 * (size_t)n;
    double sum = 0.0;
    int k, a;
    for (k = 0; k < n; ++k) {
        const double *b = bw + 4 * (size_t)k, *ck = c + span[k];
        d2[k] = b[0] * ck[0] + b[1] * ck[1] + b[2] * ck[2] + b[3] * ck[3];
    }
    stage_terms(n, d2, X, F, p, si, sj, pre, terms, terms + n, terms + 2 * (size_t)n);
    for (a = 0; a < m; ++a) grad[a] = 0.0;
    for (a = 0; a < nnz; ++a) hess[a] = 0.0;
    k = 0;
    while (k < n) {
        /* a run of samples on one span: its 4 gradient and 10 band entries in registers, each
         * entry's terms added in the samples' order as through memory */
        const int s = span[k];
        double *gs = grad + s, *hs = hess + 4 * (size_t)s;
        double g0 = gs[0], g1 = gs[1], g2 = gs[2], g3 = gs[3];
        /* h<a><b>: M[s + b][s + a], a <= b, at 4 s + 3 b + a + 3 */
        double h00 = hs[3], h01 = hs[6], h11 = hs[7], h02 = hs[9], h12 = hs[10], h22 = hs[11];
        double h03 = hs[12], h13 = hs[13], h23 = hs[14], h33 = hs[15];
        for (; k < n && span[k] == s; ++k) {
            const double *b = bw + 4 * (size_t)k;
            const double wd = w[k] * dc[k], wdd = w[k] * ddc[k];
            sum += w[k] * terms[k];
            g0 += b[0] * wd, g1 += b[1] * wd, g2 += b[2] * wd, g3 += b[3] * wd;
            h00 += b[0] * b[0] * wdd;
            h01 += b[0] * b[1] * wdd, h11 += b[1] * b[1] * wdd;
            h02 += b[0] * b[2] * wdd, h12 += b[1] * b[2] * wdd, h22 += b[2] * b[2] * wdd;
            h03 += b[0] * b[3] * wdd, h13 += b[1] * b[3] * wdd, h23 += b[2] * b[3] * wdd;
            h33 += b[3] * b[3] * wdd;
        }
        gs[0] = g0, gs[1] = g1, gs[2] = g2, gs[3] = g3;
        hs[3] = h00, hs[6] = h01, hs[7] = h11, hs[9] = h02, hs[10] = h12, hs[11] = h22;
        hs[12] = h03, hs[13] = h13, hs[14] = h23, hs[15] = h33;
    }
    *f = sum;
    return 0;
}

/* Most chunks headscan_ocp_spline_chunks takes (its threads are on the stack). */
#define HS_MAX_CHUNKS 64

/* One chunk's call of headscan_ocp_spline, for a thread. */
typedef struct {
    int n, m, nnz;
    const double *c, *bw, *w, *X, *F, *p, *pre;
    const int *span;
    double si, sj, *terms, *d2, f, *grad, *hess;
} spline_chunk;

static void *spline_chunk_run(void *arg) {
    spline_chunk *j = arg;
    headscan_ocp_spline(j->n, j->m, j->c, j->span, j->bw, j->w, j->nnz,
                        j->X, j->F, j->p, j->si, j->sj, j->pre, j->terms, j->d2, &j->f, j->grad,
                        j->hess);
    return NULL;
}

/* headscan_ocp_spline over the n samples split into nchunks chunks [edges[i], edges[i + 1])
 * (edges[0] = 0, edges[nchunks] = n, increasing), summed in chunk order: f, grad (m) and hess
 * (nnz) are ((chunk 0 + chunk 1) + chunk 2) ..., so the values are the same bit for bit however
 * many threads run them; ddc (n) gets every sample's c''. With threads > 1 (on or off: the
 * caller's chunks set how many) chunks 1 .. nchunks - 1 each run on a thread of their own,
 * created and joined here (none outlives the call; one that cannot be created runs in the
 * caller's). work: 4 n + (nchunks - 1) (m + nnz) doubles. Returns 0, or -1 for edges out of
 * order or not ending at n, or nchunks outside [1, HS_MAX_CHUNKS]. */
int headscan_ocp_spline_chunks(int n, int nchunks, const int *edges, int threads, int m,
                               const double *c, const int *span, const double *bw,
                               const double *w, int nnz,
                               const double *X, const double *F, const double *p, double si,
                               double sj, const double *pre, double *work, double *f,
                               double *grad, double *hess, double *ddc) {
    spline_chunk job[HS_MAX_CHUNKS];
    pthread_t thread[HS_MAX_CHUNKS];
    int started[HS_MAX_CHUNKS];
    const size_t size = (size_t)headscan_ocp_nfixed();
    int i, k, a;
    double *terms, *d2, *parts;
    if (nchunks < 1 || nchunks > HS_MAX_CHUNKS || m < 0 || nnz < 0) return -1;
    if (edges[0] != 0 || edges[nchunks] != n) return -1;
    for (i = 0; i < nchunks; ++i)
        if (edges[i + 1] < edges[i]) return -1;
    terms = work;
    d2 = work + 3 * (size_t)n;
    parts = work + 4 * (size_t)n;
    for (i = 0; i < nchunks; ++i) {
        const size_t s = (size_t)edges[i];
        spline_chunk *j = job + i;
        j->n = edges[i + 1] - edges[i];
        j->m = m;
        j->nnz = nnz;
        j->c = c;
        j->span = span + s;
        j->bw = bw + 4 * s;
        j->w = w + s;
        j->X = X + 4 * s;
        j->F = F + 3 * s;
        j->p = p;
        j->si = si;
        j->sj = sj;
        j->pre = pre + size * s;
        j->terms = terms + 3 * s;
        j->d2 = d2 + s;
        j->grad = i ? parts + (size_t)(i - 1) * ((size_t)m + (size_t)nnz) : grad;
        j->hess = i ? j->grad + m : hess;
        started[i] = i > 0 && threads > 1 &&
                     pthread_create(thread + i, NULL, spline_chunk_run, j) == 0;
    }
    for (i = 0; i < nchunks; ++i)
        if (!started[i]) spline_chunk_run(job + i);
    for (i = 1; i < nchunks; ++i)
        if (started[i]) pthread_join(thread[i], NULL);
    *f = job[0].f;
    for (i = 1; i < nchunks; ++i) {
        *f += job[i].f;
        for (a = 0; a < m; ++a) grad[a] += job[i].grad[a];
        for (a = 0; a < nnz; ++a) hess[a] += job[i].hess[a];
    }
    for (i = 0; i < nchunks; ++i)
        for (k = 0; k < job[i].n; ++k) ddc[edges[i] + k] = job[i].terms[2 * (size_t)job[i].n + k];
    return 0;
}

/* The spline NLP's objective whole (ocp/methods/optimal/spline.py, SplineEvaluator), for the
 * interior point's loop to call without Python (headscan_ocp_ipm_solve's evaluate and its
 * context): the criterion term of headscan_ocp_spline_chunks plus the smoothness term
 *   rho integral of d2ddot^2 = rho acc^T T acc,  acc = second differences of c / h^2,
 * (T the mass matrix of d2ddot linear between the knots: tdiag on its diagonal, h / 6 beside
 * it), its gradient and the constant band of its Hessian (g_band, 2 rho G), all times sigma
 * (the interior point's scale of f). Every term in the order of SplineEvaluator's NumPy
 * statement (tests/methods/test_spline.py), but the smoothness value's sum, which is added in
 * order here. Made by headscan_ocp_spline_nlp_init in memory of headscan_ocp_spline_nlp_size
 * bytes that the caller owns, like every array it points to. */
typedef struct {
    hs_counts counts; /* first: headscan_ocp_native_count */
    int n, m, nnz, nchunks, threads;
    const int *edges, *span;
    const double *bw, *w, *X, *F, *p, *pre, *tdiag, *g_band;
    double si, sj, h2, h6, rho, sigma;
    double *work; /* 4 n + (nchunks - 1) (m + nnz): headscan_ocp_spline_chunks' */
    double *acc;  /* 2 (m - 2): acc (then the gradient's 2 rho T acc / h^2) and T acc */
    double *ddc;  /* n: the samples' c'' at the last point */
} hs_spline_nlp;

int headscan_ocp_spline_nlp_size(void) { return (int)sizeof(hs_spline_nlp); }

/* Fill ctx (headscan_ocp_spline_nlp_size bytes): the arguments of headscan_ocp_spline_chunks
 * but c and its outputs; the smoothness's h^2, h / 6, rho, tdiag (m - 2) and g_band (4 m);
 * acc (2 (m - 2)) and ddc (n) scratch; sigma 1, no calls counted. Returns 0, or -1 for m < 3
 * or nnz other than 4 m. */
int headscan_ocp_spline_nlp_init(void *ctx, int n, int m, int nchunks, const int *edges,
                                 int threads, const int *span, const double *bw,
                                 const double *w, int nnz,
                                 const double *X, const double *F, const double *p, double si,
                                 double sj, const double *pre, double *work, double h2,
                                 double h6, double rho, const double *tdiag,
                                 const double *g_band, double *acc, double *ddc) {
    hs_spline_nlp *e = ctx;
    if (m < 3 || nnz != 4 * m) return -1;
    e->n = n, e->m = m, e->nnz = nnz, e->nchunks = nchunks, e->threads = threads;
    e->edges = edges, e->span = span;
    e->bw = bw, e->w = w, e->X = X, e->F = F, e->p = p, e->pre = pre;
    e->tdiag = tdiag, e->g_band = g_band;
    e->si = si, e->sj = sj, e->h2 = h2, e->h6 = h6, e->rho = rho, e->sigma = 1.0;
    e->work = work, e->acc = acc, e->ddc = ddc;
    e->counts.calls = 0.0, e->counts.seconds = 0.0;
    return 0;
}

/* Set the chunks (edges, nchunks + 1 of them), the threads, their work array and sigma. */
void headscan_ocp_spline_nlp_set(void *ctx, int nchunks, const int *edges, int threads,
                                 double *work, double sigma) {
    hs_spline_nlp *e = ctx;
    e->nchunks = nchunks, e->edges = edges, e->threads = threads, e->work = work;
    e->sigma = sigma;
}

/* f, its gradient g (m) and the lower band H (m x 4) at the coefficients c (m); the samples'
 * c'' into the context's ddc, one more call and its seconds counted. Returns 0, or
 * headscan_ocp_spline_chunks' error. */
int headscan_ocp_spline_nlp_eval(void *ctx, const double *c, double *f, double *g,
                                 double *H) {
    hs_spline_nlp *e = ctx;
    const int m = e->m, k = m - 2;
    double *acc = e->acc, *Ta = e->acc + k;
    double crit, sv = 0.0, t0 = hs_seconds();
    int i, rc;
    rc = headscan_ocp_spline_chunks(e->n, e->nchunks, e->edges, e->threads, m, c, e->span,
                                    e->bw, e->w, e->nnz, e->X, e->F, e->p, e->si,
                                    e->sj, e->pre, e->work, &crit, g, H, e->ddc);
    if (rc) return rc;
    for (i = 0; i < k; ++i) acc[i] = (c[i] - 2 * c[i + 1] + c[i + 2]) / e->h2;
    for (i = 0; i < k; ++i) {
        double t = e->tdiag[i] * acc[i];
        if (i + 1 < k) t += e->h6 * acc[i + 1];
        if (i > 0) t += e->h6 * acc[i - 1];
        Ta[i] = t;
    }
    for (i = 0; i < k; ++i) sv += e->rho * acc[i] * Ta[i];
    /* gk = 2 rho Ta / h^2 (over acc, read no more) adds to the gradient at i, -2 gk at i + 1
     * and gk at i + 2 */
    for (i = 0; i < k; ++i) acc[i] = 2 * e->rho * Ta[i] / e->h2;
    for (i = 0; i < m; ++i) {
        double sg = 0.0;
        if (i < k) sg += acc[i];
        if (i >= 1 && i <= k) sg -= 2 * acc[i - 1];
        if (i >= 2) sg += acc[i - 2];
        g[i] = e->sigma * (g[i] + sg);
    }
    for (i = 0; i < e->nnz; ++i) H[i] = e->sigma * (H[i] + e->g_band[i]);
    *f = e->sigma * (crit + sv);
    hs_counted(&e->counts, t0);
    return 0;
}

/* out (nbins, zeroed here) += vals[i n + k] v[k] at pos[i n + k] for i = 0 .. 9 and, within each
 * i, k = 0 .. n - 1 in turn: np.bincount's sum of the (10, n) terms flattened by rows, bit for
 * bit (ocp/methods/optimal/spline.py, HessianMap.band; pos and vals its (10, n) arrays).
 * Returns 0, or -1 for a position outside [0, nbins). */
int headscan_ocp_band_scatter(int n, const int *pos, const double *vals, const double *v,
                              int nbins, double *out) {
    int i, k;
    for (k = 0; k < nbins; ++k) out[k] = 0.0;
    for (i = 0; i < 10; ++i) {
        const int *p = pos + (size_t)i * (size_t)n;
        const double *w = vals + (size_t)i * (size_t)n;
        k = 0;
        while (k < n) {
            /* a run of terms into one bin (the samples of one span) added in a register, in
             * the same order: through memory each waited on the store of the one before */
            const int at = p[k];
            double sum;
            if (at < 0 || at >= nbins) return -1;
            sum = out[at];
            for (; k < n && p[k] == at; ++k) sum += w[k] * v[k];
            out[at] = sum;
        }
    }
    return 0;
}
