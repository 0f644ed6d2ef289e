/* The banded linear algebra of the optimiser's interior point (ocp/methods/optimal/interior.py):
 * the Newton matrix H + A^T diag(sigma) A of a problem whose Hessian lies in a band of
 * half-width kd and whose rows each touch at most kd + 1 consecutive variables, and its
 * Cholesky solve. Not part of the embeddable library (libheadscan).
 *
 * Storage of a symmetric band matrix (n x n, half-width kd): row j of the lower triangle,
 * ab[(kd + 1) j + kd - (j - i)] = M[j][i] for j - kd <= i <= j (entries with i < 0 unused).
 * This is LAPACK's lower band storage transposed, so one row is contiguous. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "headscan_ocp_band.h"

/* headscan_ocp_band_add_rows for kd = 3, each entry's terms added in the same order (the rows'
 * order, the same zero terms skipped), the ten entries of a window of four band rows held in
 * registers while the rows' starts move forward one column at a time: through memory each row
 * waited on the stores of the row before (they overlap in six entries). */
static int add_rows3(int n, int rows, const int *start, const double *vals, const double *sigma,
                     double *ab) {
    int r = 0;
    while (r < rows) {
        int s = start[r];
        double *m;
        /* e<a><b> = M[s + a][s + b]: band row s + a, position 3 - (a - b) */
        double e00, e10, e11, e20, e21, e22, e30, e31, e32, e33;
        if (s < 0 || s + 3 > n - 1) return -1;
        m = ab + 4 * (size_t)s;
        e00 = m[3];
        e10 = m[6], e11 = m[7];
        e20 = m[9], e21 = m[10], e22 = m[11];
        e30 = m[12], e31 = m[13], e32 = m[14], e33 = m[15];
        for (;;) {
            const double *v = vals + 4 * (size_t)r, sg = sigma[r];
            if (sg != 0.0) {
                double sa = sg * v[0];
                if (sa != 0.0) e00 += sa * v[0];
                sa = sg * v[1];
                if (sa != 0.0) e10 += sa * v[0], e11 += sa * v[1];
                sa = sg * v[2];
                if (sa != 0.0) e20 += sa * v[0], e21 += sa * v[1], e22 += sa * v[2];
                sa = sg * v[3];
                if (sa != 0.0)
                    e30 += sa * v[0], e31 += sa * v[1], e32 += sa * v[2], e33 += sa * v[3];
            }
            if (++r == rows || start[r] == s) {
                if (r == rows) break;
                continue;
            }
            if (start[r] != s + 1 || s + 4 > n - 1) break;
            /* one column on: band row s is done; the entries no later row of the run touches
             * are stored, band row s + 4 is loaded */
            m[3] = e00, m[6] = e10, m[9] = e20, m[12] = e30;
            m += 4;
            ++s;
            e00 = e11;
            e10 = e21, e11 = e22;
            e20 = e31, e21 = e32, e22 = e33;
            e30 = m[12], e31 = m[13], e32 = m[14], e33 = m[15];
        }
        m[3] = e00;
        m[6] = e10, m[7] = e11;
        m[9] = e20, m[10] = e21, m[11] = e22;
        m[12] = e30, m[13] = e31, m[14] = e32, m[15] = e33;
    }
    return 0;
}

/* ab += sum_r sigma[r] a_r a_r^T, where row r of A has the kd + 1 values vals[(kd + 1) r ..]
 * on the columns start[r] .. start[r] + kd (each start in [0, n - kd - 1]). Returns 0, or -1
 * for a start outside that range. */
int headscan_ocp_band_add_rows(int n, int kd, int rows, const int *start, const double *vals,
                               const double *sigma, double *ab) {
    const int w = kd + 1;
    int r, a, b;
    if (kd == 3) return add_rows3(n, rows, start, vals, sigma, ab);
    for (r = 0; r < rows; ++r) {
        const double *v = vals + (size_t)w * r;
        const int s = start[r];
        if (s < 0 || s + kd > n - 1) return -1;
        if (sigma[r] == 0.0) continue;
        for (a = 0; a < w; ++a) {
            const double sa = sigma[r] * v[a];
            if (sa == 0.0) continue;
            for (b = 0; b <= a; ++b)  /* M[s + a][s + b], b <= a: the lower triangle */
                ab[(size_t)w * (s + a) + kd - (a - b)] += sa * v[b];
        }
    }
    return 0;
}

/* Factor the band matrix ab in place as L L^T (L in the same storage). Returns 0, or j + 1 if
 * the pivot of row j is not positive: the matrix is not positive definite (ab is then partly
 * overwritten). */
int headscan_ocp_band_factor(int n, int kd, double *ab) {
    const int w = kd + 1;
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double *Lj = ab + (size_t)w * j;
        const int first = j - kd < 0 ? 0 : j - kd;
        double d;
        for (i = first; i < j; ++i) {
            const double *Li = ab + (size_t)w * i;
            double sum = Lj[kd - (j - i)];
            for (k = first; k < i; ++k) sum -= Lj[kd - (j - k)] * Li[kd - (i - k)];
            Lj[kd - (j - i)] = sum / Li[kd];
        }
        d = Lj[kd];
        for (k = first; k < j; ++k) d -= Lj[kd - (j - k)] * Lj[kd - (j - k)];
        if (!(d > 0.0)) return j + 1;
        Lj[kd] = sqrt(d);
    }
    return 0;
}

/* headscan_ocp_band_backsolve for kd = 3 (n >= 3), its operations in the same order, with the
 * last three values of each sweep held in registers: through memory each row waited on the
 * store of the row before. */
static void backsolve3(int n, const double *ab, double *x) {
    double a, b, c;
    int j;
    x[0] = x[0] / ab[3];
    x[1] = (x[1] - ab[6] * x[0]) / ab[7];
    x[2] = (x[2] - ab[9] * x[0] - ab[10] * x[1]) / ab[11];
    a = x[0];
    b = x[1];
    c = x[2];
    for (j = 3; j < n; ++j) {
        const double *Lj = ab + 4 * (size_t)j;
        const double y = (x[j] - Lj[0] * a - Lj[1] * b - Lj[2] * c) / Lj[3];
        x[j] = y;
        a = b;
        b = c;
        c = y;
    }
    /* L^T x = y: row j takes x[j + 1], x[j + 2], x[j + 3] in that order */
    a = x[n - 1] = x[n - 1] / ab[4 * (size_t)(n - 1) + 3];
    b = x[n - 2] = (x[n - 2] - ab[4 * (size_t)(n - 1) + 2] * a) / ab[4 * (size_t)(n - 2) + 3];
    c = x[n - 3] = (x[n - 3] - ab[4 * (size_t)(n - 2) + 2] * b - ab[4 * (size_t)(n - 1) + 1] * a) /
                   ab[4 * (size_t)(n - 3) + 3];
    for (j = n - 4; j >= 0; --j) {
        const double y = (x[j] - ab[4 * (size_t)(j + 1) + 2] * c - ab[4 * (size_t)(j + 2) + 1] * b -
                          ab[4 * (size_t)(j + 3)] * a) / ab[4 * (size_t)j + 3];
        x[j] = y;
        a = b;
        b = c;
        c = y;
    }
}

/* Overwrite rhs (n) with the solution of L L^T x = rhs, L from headscan_ocp_band_factor. */
void headscan_ocp_band_backsolve(int n, int kd, const double *ab, double *rhs) {
    const int w = kd + 1;
    int j, k;
    if (kd == 3 && n >= 3) {
        backsolve3(n, ab, rhs);
        return;
    }
    for (j = 0; j < n; ++j) {  /* L y = rhs */
        const double *Lj = ab + (size_t)w * j;
        const int first = j - kd < 0 ? 0 : j - kd;
        double sum = rhs[j];
        for (k = first; k < j; ++k) sum -= Lj[kd - (j - k)] * rhs[k];
        rhs[j] = sum / Lj[kd];
    }
    for (j = n - 1; j >= 0; --j) {  /* L^T x = y */
        const int last = j + kd > n - 1 ? n - 1 : j + kd;
        double sum = rhs[j];
        for (k = j + 1; k <= last; ++k) sum -= ab[(size_t)w * k + kd - (k - j)] * rhs[k];
        rhs[j] = sum / ab[(size_t)w * j + kd];
    }
}

/* y += A^T x for the rows of A (as headscan_ocp_band_add_rows'): each y[j] gets its terms in
 * the order of the rows, as a plain loop over the rows would add them. For kd = 3 the four
 * entries a row touches are held in registers while the rows' starts move forward one column
 * at a time (every group of the spline's rows): the plain loop's store and reload of y between
 * two overlapping rows made a chain of dependent additions through memory. */
static void add_transposed(int kd, int rows, const int *start, const double *vals,
                           const double *x, double *y) {
    const int w = kd + 1;
    int i, a;
    if (kd != 3) {
        for (i = 0; i < rows; ++i) {
            const double *v = vals + (size_t)w * i;
            for (a = 0; a < w; ++a) y[start[i] + a] += v[a] * x[i];
        }
        return;
    }
    i = 0;
    while (i < rows) {
        /* a run of rows whose start grows by 0 or 1 from row to row */
        int s = start[i];
        double y0 = y[s], y1 = y[s + 1], y2 = y[s + 2], y3 = y[s + 3];
        for (;;) {
            const double *v = vals + 4 * (size_t)i;
            y0 += v[0] * x[i];
            y1 += v[1] * x[i];
            y2 += v[2] * x[i];
            y3 += v[3] * x[i];
            if (++i == rows) break;
            if (start[i] == s) continue;
            if (start[i] != s + 1) break;
            y[s] = y0;
            y0 = y1;
            y1 = y2;
            y2 = y3;
            y3 = y[s + 4];
            ++s;
        }
        y[s] = y0;
        y[s + 1] = y1;
        y[s + 2] = y2;
        y[s + 3] = y3;
    }
}

/* The dual residual of the barrier KKT conditions, rd = g - A^T y with y per row the sum of
 * sign z over its sides (in the sides' order), as NumPy's g - A^T bincount(row, sign z) adds
 * it: every sum from 0 in the same order. work: rows doubles. */
void headscan_ocp_ipm_dual_residual(int n, int kd, int rows, const int *start,
                                    const double *vals, int sides, const int *row,
                                    const double *sign, const double *z, const double *g,
                                    double *work, double *rd) {
    int i;
    for (i = 0; i < rows; ++i) work[i] = 0.0;
    for (i = 0; i < sides; ++i) work[row[i]] += sign[i] * z[i];
    for (i = 0; i < n; ++i) rd[i] = 0.0;
    add_transposed(kd, rows, start, vals, work, rd);
    for (i = 0; i < n; ++i) rd[i] = g[i] - rd[i];
}

/* The interior point's Newton matrix (ocp/methods/optimal/interior.py): the side i of row
 * row[i] with zs[i] = z[i] / s[i] (multiplier over slack, computed once per iteration by the
 * caller) adds zs[i] to the row's weight; ab = H + A^T diag(weight) A + delta I, factored in
 * place (headscan_ocp_band_factor). weight (rows) is work memory. Returns 0, -1 for a row's
 * start outside its range, or j + 1 if the matrix is not positive definite. */
int headscan_ocp_ipm_factor(int n, int kd, int rows, const int *start, const double *vals,
                            int sides, const int *row, const double *zs, const double *H,
                            double delta, double *weight, double *ab) {
    const int w = kd + 1;
    int i, rc;
    for (i = 0; i < rows; ++i) weight[i] = 0.0;
    for (i = 0; i < sides; ++i) weight[row[i]] += zs[i];
    for (i = 0; i < n * w; ++i) ab[i] = H[i];
    for (i = 0; i < n; ++i) ab[(size_t)w * i + kd] += delta;
    rc = headscan_ocp_band_add_rows(n, kd, rows, start, vals, weight, ab);
    if (rc) return rc;
    return headscan_ocp_band_factor(n, kd, ab);
}

/* The AVX2 loops are the scalar ones bit for bit only with no fused multiply-add in either:
 * target("avx2") does not enable FMA, and the library is built with -ffp-contract=off
 * (ocp/model/clib.py), which a build with -mfma or -march=native must keep. */
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define HS_SIDES_AVX2 1
#endif

/* 0 makes direction take its scalar loops alone (the tests' reference for the AVX2 ones). */
static int lanes_on = 1;

/* Whether direction's side loops run four sides at a time: AVX2 at run time, and not turned
 * off by headscan_ocp_ipm_lanes. */
static int lanes(void) {
#ifdef HS_SIDES_AVX2
    return lanes_on && __builtin_cpu_supports("avx2");
#else
    return 0;
#endif
}

/* Turns the AVX2 side loops of direction off (0) or on (1, the default) in this process;
 * returns the setting before, or -1 (and changes nothing) where they cannot run here. For the
 * tests, which hold both to the same bits; not for a process whose threads are in a solve. */
int headscan_ocp_ipm_lanes(int on) {
#ifdef HS_SIDES_AVX2
    const int before = lanes_on;
    if (!__builtin_cpu_supports("avx2")) return -1;
    lanes_on = on != 0;
    return before;
#else
    (void)on;
    return -1;
#endif
}

/* ts = (target - corr) / s and q = sign ((ts - z) - zs rp) for sides [k, sides), one side at
 * a time: direction's first side loop (q into dz, which direction overwrites later). */
static void sides_rhs(int k, int sides, double target, const double *corr, const double *s,
                      const double *z, const double *zs, const double *rp, const double *sign,
                      double *ts, double *q) {
    int i;
    for (i = k; i < sides; ++i) {
        ts[i] = (target - (corr ? corr[i] : 0.0)) / s[i];
        q[i] = sign[i] * (ts[i] - z[i] - zs[i] * rp[i]);
    }
}

/* ds, dz of sides [k, sides) and the least of ap and the primal quotients -tau s / ds where
 * ds < 0 (likewise ad and the dual ones), one side at a time: direction's last side loop.
 * A quotient is divided only where tau s <= -ap ds: rounding is monotone, so every quotient
 * below ap passes that test (fl(P / D) < ap gives P < ap D, so P <= fl(ap D)), for any signs,
 * and the step is the least quotient whatever order the sides come in. */
static void sides_step(int k, int sides, const int *row, const double *sign, const double *s,
                       const double *z, const double *zs, const double *rp, const double *ts,
                       const double *Adx, double tau, double *ds, double *dz, double *ap,
                       double *ad) {
    int i;
    for (i = k; i < sides; ++i) {
        ds[i] = sign[i] * Adx[row[i]] + rp[i];
        dz[i] = ts[i] - z[i] - zs[i] * ds[i];
        if (ds[i] < 0.0 && tau * s[i] <= -*ap * ds[i] && -tau * s[i] / ds[i] < *ap)
            *ap = -tau * s[i] / ds[i];
        if (dz[i] < 0.0 && tau * z[i] <= -*ad * dz[i] && -tau * z[i] / dz[i] < *ad)
            *ad = -tau * z[i] / dz[i];
    }
}

#ifdef HS_SIDES_AVX2
/* sides_rhs four sides at a time: the same operations in the same order on each, so the same
 * bits. Returns the sides done (a multiple of four). */
__attribute__((target("avx2"))) static int sides_rhs4(int sides, double target,
                                                      const double *corr, const double *s,
                                                      const double *z, const double *zs,
                                                      const double *rp, const double *sign,
                                                      double *ts, double *q) {
    const __m256d t = _mm256_set1_pd(target);
    int i;
    for (i = 0; i + 4 <= sides; i += 4) {
        /* target - 0.0 is target, bit for bit (-0.0 and NaN included) */
        const __m256d num = corr ? _mm256_sub_pd(t, _mm256_loadu_pd(corr + i)) : t;
        const __m256d tsv = _mm256_div_pd(num, _mm256_loadu_pd(s + i));
        const __m256d r = _mm256_sub_pd(_mm256_sub_pd(tsv, _mm256_loadu_pd(z + i)),
                                        _mm256_mul_pd(_mm256_loadu_pd(zs + i),
                                                      _mm256_loadu_pd(rp + i)));
        _mm256_storeu_pd(ts + i, tsv);
        _mm256_storeu_pd(q + i, _mm256_mul_pd(_mm256_loadu_pd(sign + i), r));
    }
    return i;
}

/* The least of m and the lanes of v. */
__attribute__((target("avx2"))) static double least(__m256d v, double m) {
    double lane[4];
    int j;
    _mm256_storeu_pd(lane, v);
    for (j = 0; j < 4; ++j)
        if (lane[j] < m) m = lane[j];
    return m;
}

/* The lanes' running least quotients vmin after four sides: where neg (dv < 0) and
 * tau v <= -vmin dv, the quotient -tau v / dv where it is below (min keeps vmin where it is
 * NaN). v: the sides' slacks or multipliers. */
__attribute__((target("avx2"))) static __m256d least_step(__m256d vmin, __m256d neg,
                                                         const double *v, __m256d dv,
                                                         double tau) {
    const __m256d vv = _mm256_loadu_pd(v);
    const __m256d may = _mm256_and_pd(neg, _mm256_cmp_pd(
        _mm256_mul_pd(_mm256_set1_pd(tau), vv),
        _mm256_mul_pd(_mm256_xor_pd(vmin, _mm256_set1_pd(-0.0)), dv), _CMP_LE_OQ));
    if (!_mm256_movemask_pd(may)) return vmin;
    return _mm256_min_pd(
        _mm256_blendv_pd(_mm256_set1_pd(HUGE_VAL),
                         _mm256_div_pd(_mm256_mul_pd(_mm256_set1_pd(-tau), vv), dv), may),
        vmin);
}

/* sides_step four sides at a time, the same values. The steps: each lane keeps a running
 * least quotient by sides_step's tests (the product test against the lane's own least so far,
 * which passes every quotient below it), and the step is the least of the lanes': the least
 * quotient, as sides_step's (min keeps its second operand where the quotient is NaN, as the
 * scalar test skips it); the four quotients are divided where any lane may need one. Returns
 * the sides done. */
__attribute__((target("avx2"))) static int sides_step4(int sides, const int *row,
                                                       const double *sign, const double *s,
                                                       const double *z, const double *zs,
                                                       const double *rp, const double *ts,
                                                       const double *Adx, double tau,
                                                       double *ds, double *dz, double *ap,
                                                       double *ad) {
    const __m256d zero = _mm256_setzero_pd();
    __m256d vp = _mm256_set1_pd(*ap), vd = _mm256_set1_pd(*ad);
    int i;
    for (i = 0; i + 4 <= sides; i += 4) {
        const __m128i r = _mm_loadu_si128((const __m128i *)(row + i));
        const __m256d adx = _mm256_i32gather_pd(Adx, r, 8);
        const __m256d dsv = _mm256_add_pd(_mm256_mul_pd(_mm256_loadu_pd(sign + i), adx),
                                          _mm256_loadu_pd(rp + i));
        const __m256d dzv = _mm256_sub_pd(
            _mm256_sub_pd(_mm256_loadu_pd(ts + i), _mm256_loadu_pd(z + i)),
            _mm256_mul_pd(_mm256_loadu_pd(zs + i), dsv));
        const __m256d np = _mm256_cmp_pd(dsv, zero, _CMP_LT_OQ);
        const __m256d nd = _mm256_cmp_pd(dzv, zero, _CMP_LT_OQ);
        _mm256_storeu_pd(ds + i, dsv);
        _mm256_storeu_pd(dz + i, dzv);
        if (_mm256_movemask_pd(np)) vp = least_step(vp, np, s + i, dsv, tau);
        if (_mm256_movemask_pd(nd)) vd = least_step(vd, nd, z + i, dzv, tau);
    }
    *ap = least(vp, *ap);
    *ad = least(vd, *ad);
    return i;
}
#endif

/* One Newton direction of the barrier KKT conditions for the target mu and Mehrotra's term
 * corr (sides, or NULL for none), from the factor L of headscan_ocp_ipm_factor: with
 * zs = z / s (as for the factor) and q = (target - corr) / s - z - zs rp per side,
 *   L L^T dx = -rd + A^T (per row: sum of sign q),  Adx = A dx,
 *   ds = sign Adx[row] + rp,  dz = (target - corr) / s - z - zs ds.
 * alpha[0], alpha[1]: the largest steps <= 1 with s + a ds >= (1 - tau) s and
 * z + a dz >= (1 - tau) z. work: rows doubles; ts: sides doubles. One division per side
 * (the divisions were most of the time): (target - corr) / s once, kept in ts, and a step's
 * quotient only where it may be the least (sides_step's product test). The side loops run
 * four sides at a time where AVX2 is (sides_rhs4, sides_step4), the same bits; a step of -0
 * (only where an s or z is -0, which the interior point never has) is returned as +0 by both,
 * whichever side gave it. */
static void direction(int n, int kd, int rows, const int *start, const double *vals, int sides,
                      const int *row, const double *sign, const double *s, const double *z,
                      const double *zs, const double *rp, const double *rd, const double *L,
                      double target, const double *corr, double tau, double *work, double *ts,
                      double *dx, double *Adx, double *ds, double *dz, double *alpha) {
    const int w = kd + 1;
    int i, a;
    double ap = 1.0, ad = 1.0;
    const int four = lanes();
    for (i = 0; i < rows; ++i) work[i] = 0.0;
    i = 0;
#ifdef HS_SIDES_AVX2
    if (four) i = sides_rhs4(sides, target, corr, s, z, zs, rp, sign, ts, dz);
#endif
    sides_rhs(i, sides, target, corr, s, z, zs, rp, sign, ts, dz);
    /* the rows' sums in the sides' order, from 0 */
    for (i = 0; i < sides; ++i) work[row[i]] += dz[i];
    for (i = 0; i < n; ++i) dx[i] = -rd[i];
    add_transposed(kd, rows, start, vals, work, dx);
    headscan_ocp_band_backsolve(n, kd, L, dx);
    for (i = 0; i < rows; ++i) {
        const double *v = vals + (size_t)w * i, *xs = dx + start[i];
        double sum = 0.0;
        for (a = 0; a < w; ++a) sum += v[a] * xs[a];
        Adx[i] = sum;
    }
    i = 0;
#ifdef HS_SIDES_AVX2
    if (four) i = sides_step4(sides, row, sign, s, z, zs, rp, ts, Adx, tau, ds, dz, &ap, &ad);
#endif
    sides_step(i, sides, row, sign, s, z, zs, rp, ts, Adx, tau, ds, dz, &ap, &ad);
    alpha[0] = ap + 0.0; /* -0 as +0: the sides' order would decide between them */
    alpha[1] = ad + 0.0;
}

/* Gondzio's centrality correctors (as OOQP's GondzioSolver: beta 0.1 and 10, accepted on 1 %
 * longer steps; the enlarged steps of PIPS-IPM's GondzioStochSolver, which took fewer
 * iterations here than OOQP's 1.08 a + 0.08 and than 1.5 a or 2 a): the step lengths enlarged
 * to min(1, GONDZIO_GROW a + GONDZIO_REACH), the products (s + a ds)(z + a dz) at them moved
 * into [GONDZIO_BETA_MIN, GONDZIO_BETA_MAX] x target (a decrease at most GONDZIO_BETA_MAX x
 * target) by the complementarity term of another solve with the same factor; kept while the
 * shorter step grows by the factor GONDZIO_ACCEPT. */
#define GONDZIO_GROW 1.5
#define GONDZIO_REACH 0.3
#define GONDZIO_BETA_MIN 0.1
#define GONDZIO_BETA_MAX 10.0
#define GONDZIO_ACCEPT 1.01

/* The direction of `direction` above, then up to `correctors` of Gondzio's correctors (0:
 * none). spare: n + rows + 3 sides doubles, for a corrected direction and its term. */
void headscan_ocp_ipm_direction(int n, int kd, int rows, const int *start, const double *vals,
                                int sides, const int *row, const double *sign,
                                const double *s, const double *z, const double *zs,
                                const double *rp, const double *rd, const double *L,
                                double target, const double *corr, double tau, double *work,
                                double *ts, double *dx, double *Adx, double *ds, double *dz,
                                double *alpha, int correctors, double *spare) {
    double *cdx = spare, *cAdx = cdx + n, *cds = cAdx + rows, *cdz = cds + sides;
    double *ccorr = cdz + sides, calpha[2];
    const double lo = GONDZIO_BETA_MIN * target, hi = GONDZIO_BETA_MAX * target;
    const double *cur = corr;
    int k, i;
    direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp, rd, L, target, corr,
              tau, work, ts, dx, Adx, ds, dz, alpha);
    /* none where the shorter step cannot grow by GONDZIO_ACCEPT any more (steps are <= 1) */
    for (k = 0; k < correctors && GONDZIO_ACCEPT * fmin(alpha[0], alpha[1]) <= 1.0; ++k) {
        const double ap = fmin(1.0, GONDZIO_GROW * alpha[0] + GONDZIO_REACH);
        const double ad = fmin(1.0, GONDZIO_GROW * alpha[1] + GONDZIO_REACH);
        for (i = 0; i < sides; ++i) {
            const double v = (s[i] + ap * ds[i]) * (z[i] + ad * dz[i]);
            double t = 0.0;
            if (v < lo)
                t = lo - v;
            else if (v > hi)
                t = fmax(hi - v, -hi);
            ccorr[i] = (cur ? cur[i] : 0.0) - t; /* in place once cur is ccorr: same i */
        }
        direction(n, kd, rows, start, vals, sides, row, sign, s, z, zs, rp, rd, L, target,
                  ccorr, tau, work, ts, cdx, cAdx, cds, cdz, calpha);
        if (!(fmin(calpha[0], calpha[1]) >= GONDZIO_ACCEPT * fmin(alpha[0], alpha[1]))) break;
        memcpy(dx, cdx, (size_t)n * sizeof *dx);
        memcpy(Adx, cAdx, (size_t)rows * sizeof *Adx);
        memcpy(ds, cds, (size_t)sides * sizeof *ds);
        memcpy(dz, cdz, (size_t)sides * sizeof *dz);
        alpha[0] = calpha[0];
        alpha[1] = calpha[1];
        cur = ccorr;
    }
}

/* The interior point's model phase (ocp/methods/optimal/interior.py, model_phase): the
 * quadratic q(x) = g0 (x - x0) + (x - x0) M (x - x0) / 2 of the symmetric band matrix M (its
 * lower band ab by rows, n x (kd + 1)), for headscan_ocp_ipm_solve's loop to call without
 * Python. In memory of headscan_ocp_band_model_size bytes that the caller owns, like every
 * array it points to. */
typedef struct {
    hs_counts counts; /* first: headscan_ocp_native_count */
    int n, kd;
    const double *x0, *g0, *ab;
    double *d, *Md; /* n each: scratch */
} hs_band_model;

int headscan_ocp_band_model_size(void) { return (int)sizeof(hs_band_model); }

/* The calls and their seconds (out: 2) of a native evaluate's context (hs_counts first). */
void headscan_ocp_native_count(const void *ctx, double *out) {
    const hs_counts *c = ctx;
    out[0] = c->calls;
    out[1] = c->seconds;
}

/* Fill ctx (headscan_ocp_band_model_size bytes); d and Md: n doubles of scratch each. Returns
 * 0, or -1 for n < 1 or kd < 0. */
int headscan_ocp_band_model_init(void *ctx, int n, int kd, const double *x0, const double *g0,
                                 const double *ab, double *d, double *Md) {
    hs_band_model *q = ctx;
    if (n < 1 || kd < 0) return -1;
    q->n = n, q->kd = kd, q->x0 = x0, q->g0 = g0, q->ab = ab, q->d = d, q->Md = Md;
    q->counts.calls = 0.0, q->counts.seconds = 0.0;
    return 0;
}

/* q(x), its gradient g0 + M (x - x0) (n) and M's band (n x (kd + 1)) into f, g and H: M d's
 * terms in interior.band_times' order (per entry the diagonal, then for each band column the
 * term below the diagonal before the one above), and the sums in order. Returns 0. */
int headscan_ocp_band_model_eval(void *ctx, const double *x, double *f, double *g, double *H) {
    hs_band_model *q = ctx;
    const int n = q->n, kd = q->kd, w = kd + 1;
    const double *ab = q->ab;
    double *d = q->d, *Md = q->Md, lin = 0.0, quad = 0.0, t0 = hs_seconds();
    int i, k;
    for (i = 0; i < n; ++i) d[i] = x[i] - q->x0[i];
    for (i = 0; i < n; ++i) {
        double y = ab[(size_t)w * i + kd] * d[i];
        for (k = 0; k < kd; ++k) {
            const int off = kd - k;
            if (off >= n) continue;
            if (i >= off) y += ab[(size_t)w * i + k] * d[i - off];
            if (i < n - off) y += ab[(size_t)w * (i + off) + k] * d[i + off];
        }
        Md[i] = y;
    }
    for (i = 0; i < n; ++i) lin += q->g0[i] * d[i];
    for (i = 0; i < n; ++i) quad += 0.5 * d[i] * Md[i];
    for (i = 0; i < n; ++i) g[i] = q->g0[i] + Md[i];
    memcpy(H, ab, sizeof(double) * (size_t)n * (size_t)w);
    *f = lin + quad;
    hs_counted(&q->counts, t0);
    return 0;
}
