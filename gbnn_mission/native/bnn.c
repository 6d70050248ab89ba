/* The BNN baseline's network (gbnn_mission/planner/bnn.py, ShuntingNetwork): Yang & Luo's
 * shunting equation (S1-S3) integrated by exponential Euler, in C for speed.
 *
 * Each cell gets the same IEEE operations in the same order as the numpy code in bnn.py (built
 * with -ffp-contract=off and no fast-math: no fused multiply-add, no reassociation; the vector
 * width changes no bit, each lane does the scalar operations), so the activities are the same
 * bits:
 *
 *     s    = sum_k wt[k] * [x_(cell + d_k)]^+       (k in the order of wt, s starting at +0)
 *     pos  = [I]^+    neg = [-I]^+    se = pos + s    lam = (A + se) + neg
 *     xinf = ((B * se) - (D * neg)) / lam
 *     x   <- ((x - xinf) * exp(lam * -h)) + xinf,   then |x| < underflow -> +0
 *
 * (a zero's sign may differ from numpy's in [x]^+, pos and neg, which changes no result: every
 * term of s is >= 0 and s starts at +0, A + se > 0, and B se >= +0.)
 *
 * The exp: numpy's is not the C library's on every machine (with AVX-512 numpy calls Intel's
 * SVML, which differs from glibc's in the last bit for about 4% of the network's arguments), so
 * the caller says which one to use after checking that it gives numpy's bits (bnn.py):
 * GBNN_BNN_EXP_LIBM is the C library's exp, GBNN_BNN_EXP_VEC8 a function of 8 doubles in an
 * AVX-512 register (numpy's own, from its library), called 8 cells at a time. When neither
 * matches, the caller computes the exp itself between gbnn_bnn_prepare and gbnn_bnn_finish.
 *
 * gbnn_bnn_advance recomputes only the cells whose result can change: a cell's new value is a
 * function of its own x and I and its 8 neighbours' x, so a cell that did not change in the last
 * step, none of whose neighbours changed either, gives the same value again, bit for bit. Each
 * row keeps the interval of columns that changed in the last step (lo[r]..hi[r]); a step
 * recomputes, in each row, the hull of its own and its two neighbour rows' intervals widened by
 * one column. On blobs-100 that is about 7% of the cells.
 *
 * Arrays are C-contiguous, of rows * cols cells (row = y) unless said otherwise. pad holds
 * [x]^+ in (rows + 2) * (cols + 2) cells whose border the caller keeps at 0 (no neuron outside
 * the map). The neighbour offsets (dx[k], dy[k]), each -1, 0 or 1, and the weights wt[k] are
 * BNNParams.weights(), in its order.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define GBNN_BNN_EXP_LIBM 0
#define GBNN_BNN_EXP_VEC8 1

/* The loops are also compiled for AVX-512 and AVX2, chosen at load time for the CPU. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define GBNN_BNN_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define GBNN_BNN_CLONES
#endif

/* One row of the step up to the exp: xinf and arg = lam * -h for n cells; n0..n7 point at the
 * row's neighbours k in pad (restrict: no array overlaps another, so the loop vectorises). */
GBNN_BNN_CLONES static void row_kernel(
    int64_t n, const double *restrict n0, const double *restrict n1, const double *restrict n2,
    const double *restrict n3, const double *restrict n4, const double *restrict n5,
    const double *restrict n6, const double *restrict n7, const double *restrict I,
    const double *restrict wt, double A, double B, double D, double mh, double *restrict xinf,
    double *restrict arg) {
    const double w0 = wt[0], w1 = wt[1], w2 = wt[2], w3 = wt[3];
    const double w4 = wt[4], w5 = wt[5], w6 = wt[6], w7 = wt[7];
    for (int64_t c = 0; c < n; c++) {
        double s = 0.0;
        s = s + n0[c] * w0;
        s = s + n1[c] * w1;
        s = s + n2[c] * w2;
        s = s + n3[c] * w3;
        s = s + n4[c] * w4;
        s = s + n5[c] * w5;
        s = s + n6[c] * w6;
        s = s + n7[c] * w7;
        const double v = I[c], mv = -v;
        const double pos = v > 0.0 ? v : 0.0;
        const double neg = mv > 0.0 ? mv : 0.0;
        const double se = pos + s;
        const double lam = (A + se) + neg;
        double xi = B * se;
        xi = xi - D * neg;
        xinf[c] = xi / lam;
        arg[c] = lam * mh;
    }
}

/* The rest of the step for n cells, from e = exp(lam * -h): out = x_inf + (x - x_inf) e,
 * flushed to +0 below underflow (out may be x). */
GBNN_BNN_CLONES static void row_finish(int64_t n, const double *x, const double *restrict xinf,
                                       const double *restrict e, double underflow, double *out) {
    for (int64_t c = 0; c < n; c++) {
        double v = x[c] - xinf[c];
        v = v * e[c];
        v = v + xinf[c];
        out[c] = fabs(v) < underflow ? 0.0 : v;
    }
}

/* pad row <- [x row]^+ over columns a..b. */
GBNN_BNN_CLONES static void pad_row(const double *restrict x, double *restrict pad, int64_t a,
                                    int64_t b) {
    for (int64_t c = a; c <= b; c++)
        pad[c] = x[c] > 0.0 ? x[c] : 0.0;
}

static void row_prepare(int64_t r, int64_t cols, int64_t a, int64_t n, const double *pad,
                        const double *I, const int64_t *dx, const int64_t *dy, const double *wt,
                        double A, double B, double D, double h, double *xinf, double *arg) {
    const int64_t pw = cols + 2;
    const double *nb[8];
    for (int k = 0; k < 8; k++)
        nb[k] = pad + (r + 1 + dy[k]) * pw + 1 + dx[k] + a;
    row_kernel(n, nb[0], nb[1], nb[2], nb[3], nb[4], nb[5], nb[6], nb[7], I + r * cols + a, wt, A,
               B, D, -h, xinf, arg);
}

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define GBNN_BNN_HAVE_VEC8 1

#pragma GCC push_options
#pragma GCC target("avx512f")
typedef __m512d (*vec8_fn)(__m512d);

/* v[i] <- f(v[i]) for n values, 8 at a time, the last group padded with zeros (each lane is
 * computed on its own: numpy pads its last group the same way). */
static void vec8_apply(void *fn, double *v, int64_t n) {
    vec8_fn f = (vec8_fn)fn;
    int64_t i = 0;
    for (; i + 8 <= n; i += 8)
        _mm512_storeu_pd(v + i, f(_mm512_loadu_pd(v + i)));
    if (i < n) {
        double tmp[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        memcpy(tmp, v + i, (size_t)(n - i) * sizeof(double));
        _mm512_storeu_pd(tmp, f(_mm512_loadu_pd(tmp)));
        memcpy(v + i, tmp, (size_t)(n - i) * sizeof(double));
    }
}
#pragma GCC pop_options

/* numpy's AVX-512 exp is built for Skylake-X's AVX-512 subsets. */
static int vec8_usable(void) {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")
           && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl")
           && __builtin_cpu_supports("avx512cd");
}
#else
#define GBNN_BNN_HAVE_VEC8 0
static void vec8_apply(void *fn, double *v, int64_t n) { (void)fn, (void)v, (void)n; }
static int vec8_usable(void) { return 0; }
#endif

/* 1 if GBNN_BNN_EXP_VEC8 can run on this machine (x86-64 with Skylake-X's AVX-512), else 0. */
long long gbnn_bnn_vec8_usable(void) { return GBNN_BNN_HAVE_VEC8 && vec8_usable(); }

static int exp_ok(long long kind, void *fn) {
    return kind == GBNN_BNN_EXP_LIBM
           || (kind == GBNN_BNN_EXP_VEC8 && fn != NULL && gbnn_bnn_vec8_usable());
}

static void exp_apply(long long kind, void *fn, double *v, int64_t n) {
    if (kind == GBNN_BNN_EXP_VEC8) {
        vec8_apply(fn, v, n);
    } else {
        for (int64_t i = 0; i < n; i++)
            v[i] = exp(v[i]);
    }
}

/* out[i] = exp(in[i]) with the exp ``kind`` (bnn.py compares it with numpy's). Returns 0, or -1
 * when that exp cannot run here. */
long long gbnn_bnn_exp(int64_t n, const double *in, double *out, long long kind, void *fn) {
    if (!exp_ok(kind, fn))
        return -1;
    memmove(out, in, (size_t)n * sizeof(double));
    exp_apply(kind, fn, out, n);
    return 0;
}

static int same_bits(double a, double b) {
    uint64_t u, v;
    memcpy(&u, &a, sizeof u);
    memcpy(&v, &b, sizeof v);
    return u == v;
}

/* The first and last of n cells where a and b differ, bit for bit: *f <= *l, or *f > *l when
 * they are the same. */
static void differ(int64_t n, const double *a, const double *b, int64_t *f, int64_t *l) {
    int64_t i = 0, j = n - 1;
    while (i < n && same_bits(a[i], b[i]))
        i++;
    while (j > i && same_bits(a[j], b[j]))
        j--;
    *f = i;
    *l = i < n ? j : -1;
}

static void widen(int64_t *lo, int64_t *hi, int64_t f, int64_t l) {
    if (f <= l) {
        *lo = f < *lo ? f : *lo;
        *hi = l > *hi ? l : *hi;
    }
}

/* ``steps`` steps of length h from xin with the exp ``kind``, into out, recomputing only what
 * can change (file comment). The state between calls, which the caller allocates and keeps:
 * x (rows * cols): x after the last call, the one the steps update; Iprev (rows * cols): I of
 * the last call; pad; lo, hi (rows each): the columns of each row that changed in the last step.
 * The caller sets ``reset`` on the first call and whenever h, A, B, D or wt differ from the last
 * call's (then every cell is recomputed); where xin or I differ from the last call's is found
 * here. work: 3 * cols doubles, need: 2 * rows. Returns 0; -1 when that exp cannot run here, -2
 * when an offset is not -1, 0 or 1 (nothing written). */
long long gbnn_bnn_advance(int64_t rows, int64_t cols, const double *xin, double *x, double *out,
                           const double *I, double *Iprev, double *pad, int64_t *lo, int64_t *hi,
                           int64_t *need, double *work, const int64_t *dx, const int64_t *dy,
                           const double *wt, double A, double B, double D, double h,
                           double underflow, int64_t steps, long long reset, long long kind,
                           void *fn) {
    if (!exp_ok(kind, fn))
        return -1;
    for (int k = 0; k < 8; k++)
        if (dx[k] < -1 || dx[k] > 1 || dy[k] < -1 || dy[k] > 1)
            return -2;
    if (rows <= 0 || cols <= 0)
        return 0;  /* no cell */
    const int64_t pw = cols + 2;
    const size_t row_bytes = (size_t)cols * sizeof(double);
    double *xinf = work, *e = work + cols, *xn = work + 2 * cols;
    int64_t f, l;
    for (int64_t r = 0; r < rows; r++) {  /* what changed since the last call */
        const int64_t o = r * cols;
        double *xr = x + o, *pr = pad + (r + 1) * pw + 1;
        if (reset) {
            memcpy(xr, xin + o, row_bytes);
            memcpy(Iprev + o, I + o, row_bytes);
            lo[r] = 0, hi[r] = cols - 1;
            pad_row(xr, pr, 0, cols - 1);
            continue;
        }
        if (memcmp(xr, xin + o, row_bytes) != 0) {  /* x changed by the caller */
            differ(cols, xin + o, xr, &f, &l);
            memcpy(xr + f, xin + o + f, (size_t)(l - f + 1) * sizeof(double));
            widen(lo + r, hi + r, f, l);
            pad_row(xr, pr, f, l);
        }
        if (memcmp(Iprev + o, I + o, row_bytes) != 0) {
            differ(cols, I + o, Iprev + o, &f, &l);
            memcpy(Iprev + o + f, I + o + f, (size_t)(l - f + 1) * sizeof(double));
            widen(lo + r, hi + r, f, l);
        }
    }
    for (int64_t t = 0; t < steps; t++) {
        for (int64_t r = 0; r < rows; r++) {  /* the cells to recompute, from the last step's */
            int64_t a = cols, b = -1;
            for (int64_t q = r - 1; q <= r + 1; q++) {
                if (q >= 0 && q < rows && lo[q] <= hi[q]) {
                    a = lo[q] - 1 < a ? lo[q] - 1 : a;
                    b = hi[q] + 1 > b ? hi[q] + 1 : b;
                }
            }
            need[2 * r] = a < 0 ? 0 : a;
            need[2 * r + 1] = b > cols - 1 ? cols - 1 : b;
        }
        for (int64_t r = 0; r < rows; r++) {
            const int64_t a = need[2 * r], n = need[2 * r + 1] - a + 1;
            double *xr = x + r * cols;
            lo[r] = cols, hi[r] = -1;
            if (n > 0) {
                row_prepare(r, cols, a, n, pad, I, dx, dy, wt, A, B, D, h, xinf, e);
                exp_apply(kind, fn, e, n);
                row_finish(n, xr + a, xinf, e, underflow, xn);
                if (memcmp(xn, xr + a, (size_t)n * sizeof(double)) != 0) {
                    differ(n, xn, xr + a, &f, &l);
                    memcpy(xr + a + f, xn + f, (size_t)(l - f + 1) * sizeof(double));
                    lo[r] = a + f, hi[r] = a + l;
                }
            }
            /* row r - 1 has been read for the last time in this step: its [x]^+ may change */
            if (r > 0 && lo[r - 1] <= hi[r - 1])
                pad_row(xr - cols, pad + r * pw + 1, lo[r - 1], hi[r - 1]);
        }
        if (lo[rows - 1] <= hi[rows - 1])
            pad_row(x + (rows - 1) * cols, pad + rows * pw + 1, lo[rows - 1], hi[rows - 1]);
    }
    memcpy(out, x, (size_t)(rows * cols) * sizeof(double));
    return 0;
}

/* The first half of one step of every cell, for a caller that computes the exp itself: pad from
 * x, then xinf and arg = lam * -h; then arg <- exp(arg) and gbnn_bnn_finish. */
void gbnn_bnn_prepare(int64_t rows, int64_t cols, const double *x, const double *I, double *pad,
                      const int64_t *dx, const int64_t *dy, const double *wt, double A, double B,
                      double D, double h, double *xinf, double *arg) {
    for (int64_t r = 0; r < rows; r++)
        pad_row(x + r * cols, pad + (r + 1) * (cols + 2) + 1, 0, cols - 1);
    for (int64_t r = 0; r < rows; r++)
        row_prepare(r, cols, 0, cols, pad, I, dx, dy, wt, A, B, D, h, xinf + r * cols,
                    arg + r * cols);
}

/* The second half: x <- x_inf + (x - x_inf) e for n cells, flushed to +0 below underflow. */
void gbnn_bnn_finish(int64_t n, double *x, const double *xinf, const double *e,
                     double underflow) {
    row_finish(n, x, xinf, e, underflow, x);
}
