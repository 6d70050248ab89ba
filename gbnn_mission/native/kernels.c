/* The fast GBNN mode's inner loops in C: the sweep, the escape, the shortest-path DAG and the
 * landscape window (gbnn_mission/planner/kernels.py, the numba kernels, documents each function
 * and the conventions; this file is the same code, statement for statement, and
 * gbnn_mission/planner/ckernels.py calls it through ctypes with the same arguments).
 *
 * Arrays are C-contiguous and passed as pointers with their sizes: state[y * w + x] (uint8),
 * log[r * cap + j] (int32, 4 rows), a padded window x[i * (ww + 2r) + j] (float64).
 * Arithmetic follows planner/landscape.py operation for operation: the same summation order,
 * no fused multiply-add (setup.py compiles with -ffp-contract=off), so the activities are the
 * numba kernels' bits. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "gbnn.h"

enum { LIMIT = 0, DONE = 1, DEADLOCK = 2, ADJACENT = 3, STUCK = 4, EDGE = 5, FRONTIER = 6,
       UNCERTAIN = 7, WINDOW = 8 };
enum { RULE = 0, TEMPLATE = 1, LANDSCAPE = 2, GEODESIC = 3, EXTENSION = 4 };
enum { UNC = 0, COV = 1, OBS = 2 };
enum { ERR_MEMORY = -1 };
enum { BOUND_NONE = 0, BOUND_LOWER = 1, BOUND_UPPER = 2 };

static const int64_t DX[8] = {-1, -1, -1, 0, 1, 1, 1, 0};
static const int64_t DY[8] = {-1, 0, 1, 1, 1, 0, -1, -1};
#define TIE_EPS 1e-12
#define UNDERFLOW 1e-300

typedef struct {
    uint8_t *s;
    int64_t h, w;
} Map;

#define AT(m, x, y) ((m)->s[(y) * (m)->w + (x)])

static inline int allowed(const Map *m, int64_t x, int64_t y, int k) {
    int64_t nx = x + DX[k], ny = y + DY[k];
    if (nx < 0 || ny < 0 || nx >= m->w || ny >= m->h || AT(m, nx, ny) == OBS) return 0;
    if (DX[k] != 0 && DY[k] != 0) return AT(m, nx, y) != OBS && AT(m, x, ny) != OBS;
    return 1;
}

/* allowed() for the 8 moves at once: bit k set when move k is (one read of each of the 8
 * neighbours, not up to three per move). */
static inline unsigned move_mask(const Map *m, int64_t x, int64_t y) {
    const int64_t w = m->w;
    const uint8_t *c = m->s + y * w + x;
    const int up = y > 0, dn = y + 1 < m->h, lf = x > 0, rt = x + 1 < w;
    const int n = up && c[-w] != OBS, s = dn && c[w] != OBS, we = lf && c[-1] != OBS,
              e = rt && c[1] != OBS;
    const int nw = up && lf && c[-w - 1] != OBS && n && we, sw = dn && lf && c[w - 1] != OBS && s && we,
              se = dn && rt && c[w + 1] != OBS && s && e, ne = up && rt && c[-w + 1] != OBS && n && e;
    /* DX = {-1, -1, -1, 0, 1, 1, 1, 0}, DY = {-1, 0, 1, 1, 1, 0, -1, -1} */
    return (unsigned)nw | (unsigned)we << 1 | (unsigned)sw << 2 | (unsigned)s << 3 | (unsigned)se << 4 |
           (unsigned)e << 5 | (unsigned)ne << 6 | (unsigned)n << 7;
}

static inline int blocked(const Map *m, int64_t x, int64_t y) {
    return x < 0 || y < 0 || x >= m->w || y >= m->h || AT(m, x, y) == OBS;
}

static int any_uncovered(const Map *m, int64_t x, int64_t y, const uint8_t *sweep_ok) {
    for (int k = 0; k < 8; k++)
        if (sweep_ok[k] && allowed(m, x, y, k) && AT(m, x + DX[k], y + DY[k]) == UNC) return 1;
    return 0;
}

typedef struct {
    int32_t *px, *py;
    uint8_t *kinds, *overlaps;
    int32_t *log;
    int64_t log_cap;
} Out;

static void apply(Map *m, int64_t *regs, int k, int kind, Out *o) {
    int64_t x = regs[0], y = regs[1];
    int64_t nx = x + DX[k], ny = y + DY[k];
    int64_t n = regs[5] + 1;
    uint8_t st = AT(m, nx, ny);
    o->overlaps[n - 1] = st == COV;
    if (st == UNC) {
        regs[7] -= 1;
        int64_t j = regs[6];
        o->log[0 * o->log_cap + j] = (int32_t)n;
        o->log[1 * o->log_cap + j] = (int32_t)(ny * m->w + nx);
        o->log[2 * o->log_cap + j] = 1;
        o->log[3 * o->log_cap + j] = 0;
        regs[6] = j + 1;
    }
    AT(m, nx, ny) = COV;
    regs[0] = nx;
    regs[1] = ny;
    regs[2] = k;
    regs[5] = n;
    if (DX[k] == 0) regs[8] = DY[k];
    o->px[n] = (int32_t)nx;
    o->py[n] = (int32_t)ny;
    o->kinds[n - 1] = (uint8_t)kind;
}

static inline int64_t iabs(int64_t v) { return v < 0 ? -v : v; }

/* base.CoveragePlanner._extension_move: the move k of the "lanes" sweep's extension template,
 * or -1 (kernels._extension). */
static int extension(Map *m, int64_t *regs, int64_t advance, int64_t ext_cells, unsigned mk) {
    int64_t h = m->h;
    int64_t x = regs[0], y = regs[1];
    if (regs[10] != 0) {
        int64_t d = regs[10];
        int k = d > 0 ? 3 : 7;
        if ((mk >> k & 1u)) {
            if (AT(m, x, y + d) == UNC) regs[10] = 0;
            return k;
        }
        regs[10] = 0;
    }
    if (regs[9] != 0) {
        int64_t d = regs[9];
        int k = d > 0 ? 3 : 7;
        if ((mk >> k & 1u) && AT(m, x, y + d) == UNC) return k;
        regs[9] = 0;
        int64_t yy = y - d;
        while (yy >= 0 && yy < h && AT(m, x, yy) == COV) yy -= d;
        if (yy >= 0 && yy < h && AT(m, x, yy) == UNC && iabs(yy - y) <= ext_cells + 1) {
            regs[10] = -d;
            k = -d > 0 ? 3 : 7;
            if ((mk >> k & 1u)) {
                if (AT(m, x, y - d) == UNC) regs[10] = 0;
                return k;
            }
            regs[10] = 0;
        }
    }
    int64_t hd = regs[2];
    if (hd >= 8 || DX[hd] != 0) return -1;
    int64_t hy = DY[hd];
    if (!(blocked(m, x, y + hy) || AT(m, x, y + hy) == COV)) return -1;
    int kr = advance > 0 ? 5 : 1;
    int64_t rx = x + advance;
    if (!((mk >> kr & 1u) && AT(m, rx, y) == UNC)) return -1;
    int64_t n = 0, cy = y + hy;
    while (cy >= 0 && cy < h && AT(m, rx, cy) == UNC && n <= ext_cells) {
        n += 1;
        cy += hy;
    }
    if (!(n > 0 && n <= ext_cells)) return -1;
    regs[9] = hy;
    regs[3] = -1;
    return kr;
}

/* kernels.sweep: template and Eq. 5 moves while an uncovered neighbour exists. tmpl: ntmpl rows
 * of 7; cy: 9 x 8. Returns a status. */
int64_t gbnn_sweep(uint8_t *restrict state, int64_t h, int64_t w, int64_t *restrict regs,
                   int64_t advance, int64_t use_templates, int64_t escape_open,
                   const int64_t *restrict tmpl, int64_t ntmpl, const double *restrict cy,
                   const int64_t *restrict fresh_idx, const double *restrict fresh_act,
                   int64_t nfresh, int32_t *restrict px, int32_t *restrict py,
                   uint8_t *restrict kinds, uint8_t *restrict overlaps, int32_t *restrict log,
                   int64_t log_cap, int64_t n_max, const uint8_t *restrict sweep_ok,
                   int64_t lane_cov, int64_t ext_cells) {
    Map mm = {state, h, w}, *m = &mm;
    Out o = {px, py, kinds, overlaps, log, log_cap};
    /* the moves as bits (bit k: move k): sm those of the sweep, VERT those along the lanes */
    unsigned sm = 0;
    for (int k = 0; k < 8; k++) sm |= (unsigned)(sweep_ok[k] != 0) << k;
    const unsigned VERT = 1u << 3 | 1u << 7;
    for (;;) {
        if (regs[7] == 0) return DONE;
        if (regs[5] >= n_max || regs[6] >= log_cap) return LIMIT;
        int64_t x = regs[0], y = regs[1], hh = regs[2];
        const unsigned mk = move_mask(m, x, y); /* (mk >> k & 1u) == (mk >> k & 1) */
        if (lane_cov && use_templates && !escape_open) {
            int k = extension(m, regs, advance, ext_cells, mk);
            if (k >= 0) {
                apply(m, regs, k, (regs[10] != 0 || (DX[k] == 0 && regs[9] == 0)) ? TEMPLATE : EXTENSION, &o);
                continue;
            }
        }
        /* the allowed moves into uncovered cells, and those of them the sweep makes */
        unsigned unc = 0;
        for (int k = 0; k < 8; k++)
            if ((mk >> k & 1u) && AT(m, x + DX[k], y + DY[k]) == UNC) unc |= 1u << k;
        const unsigned open = unc & sm;
        if (!open) {
            regs[3] = -1;
            return DEADLOCK;
        }
        if (escape_open) return ADJACENT;
        int move = -1, kind = TEMPLATE;
        if (use_templates) {
            int64_t qx = regs[3], qy = regs[4];
            regs[3] = -1;
            if (qx >= 0) {
                for (int k = 0; k < 8; k++) {
                    if (x + DX[k] == qx && y + DY[k] == qy) {
                        if (open >> k & 1u) move = k;
                        break;
                    }
                }
            }
            if (move < 0) {
                for (int64_t t = 0; t < ntmpl; t++) {
                    const int64_t *row = tmpl + 7 * t;
                    if (row[0] != hh) continue;
                    int64_t bx = x + row[1], by = y + row[2];
                    if (!blocked(m, bx, by) && !(lane_cov && row[6] == 1 && AT(m, bx, by) == COV)) continue;
                    int k = (int)row[3];
                    if (!(open >> k & 1u)) continue;
                    move = k;
                    if (row[4] != 99) {
                        regs[3] = x + row[4];
                        regs[4] = y + row[5];
                    }
                    break;
                }
            }
        }
        if (move < 0) { /* Eq. 5 over the allowed uncovered neighbours (rule.choose's tie order) */
            regs[3] = -1;
            kind = RULE;
            /* the lanes sweep: moves along the lanes first, when one is open (to an uncovered
             * cell, whether or not the sweep moves there) */
            const unsigned cand = lane_cov && (unc & VERT) ? open & VERT : open;
            if (cand != 0 && (cand & (cand - 1)) == 0) {
                move = __builtin_ctz(cand); /* one candidate: it is the choice, whatever its score */
            } else {
                double best_s = 0.0;
                int64_t best_r = 0;
                for (int k = 0; k < 8; k++) {
                    if (!(cand >> k & 1u)) continue;
                    int64_t nx = x + DX[k], ny = y + DY[k];
                    double act = 1.0;
                    for (int64_t f = 0; f < nfresh; f++)
                        if (fresh_idx[f] == ny * w + nx) act = fresh_act[f];
                    double s = act + cy[hh * 8 + k];
                    int64_t r = -(DX[k] * advance);
                    if (lane_cov && DX[k] == 0) r = (regs[8] != 0 && DY[k] == regs[8]) ? 1 : 0;
                    if (move < 0 || s > best_s + TIE_EPS) {
                        move = k;
                        best_s = s;
                        best_r = r;
                    } else {
                        double dd = s - best_s;
                        if (dd < 0) dd = -dd;
                        if (dd <= TIE_EPS && (r < best_r || (r == best_r && k < move))) {
                            move = k;
                            best_s = s;
                            best_r = r;
                        }
                    }
                }
            }
        }
        apply(m, regs, move, kind, &o);
    }
}

/* ---- the landscape window (Eq. 1-2) ------------------------------------------------------ */

static inline double g_of(double v, double beta) {
    double a = beta * v;
    a = a < UNDERFLOW ? 0.0 : a;
    a = v >= 1.0 ? 1.0 : a;
    return v < 0.0 ? -1.0 : a;
}

static inline double pos(double v) { return 0.0 > v ? 0.0 : v; } /* Python's max(v, 0.0) */


/* The update loop is compiled for AVX-512, AVX2 and plain x86-64, picked at load time by the CPU
 * (as numba compiles for the host): elementwise, the same operations in the same order, so the
 * same bits on each. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define GBNN_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define GBNN_CLONES
#endif

/* kernels.window_step on rows i0..i1-1 of a window of hh x ww cells padded by r (row stride
 * ww + 2r). Reads the positive parts xp, writes the activities out and their positive parts outp;
 * with out NULL, the positive parts alone (pos_of: the same bits as pos(g_of), one store a cell
 * fewer), for the updates whose signed activities nobody reads. Each cell's update reads only
 * xp, so rows can be updated in any order, by any thread. */
static inline double pos_of(double v, double beta) { /* pos(g_of(v, beta)), for beta > 0 */
    double a = beta * v;         /* v < 0: a < 0 < UNDERFLOW, so 0, as pos(-1) */
    a = a < UNDERFLOW ? 0.0 : a;
    return v >= 1.0 ? 1.0 : a;
}

GBNN_CLONES
static void window_rows(const double *restrict xp, double *restrict out, double *restrict outp,
                        const double *restrict ival, int64_t i0, int64_t i1, int64_t j0,
                        int64_t j1, int64_t ww, const Net *n) {
    const int64_t r = n->r, W = ww + 2 * r;
    const double beta = n->beta;
    if (r == 1 && n->nw == 8) {
        const double *ow = n->ow;
        const double w0 = ow[0], w1 = ow[1], w2 = ow[2], w3 = ow[3], w4 = ow[4], w5 = ow[5],
                     w6 = ow[6], w7 = ow[7];
        for (int64_t i = i0; i < i1; i++) {
            const double *a = xp + i * W, *b = xp + (i + 1) * W, *c = xp + (i + 2) * W;
            double *op = outp + (i + 1) * W;
            const double *iv = ival + i * ww;
            if (out == NULL) {
                for (int64_t j = j0; j < j1; j++) {
                    double s = 0.0;
                    s += w0 * a[j];
                    s += w1 * a[j + 1];
                    s += w2 * a[j + 2];
                    s += w3 * b[j];
                    s += w4 * b[j + 2];
                    s += w5 * c[j];
                    s += w6 * c[j + 1];
                    s += w7 * c[j + 2];
                    op[j + 1] = pos_of(s + iv[j], beta);
                }
                continue;
            }
            double *o = out + (i + 1) * W;
            for (int64_t j = j0; j < j1; j++) {
                double s = 0.0;
                s += w0 * a[j];
                s += w1 * a[j + 1];
                s += w2 * a[j + 2];
                s += w3 * b[j];
                s += w4 * b[j + 2];
                s += w5 * c[j];
                s += w6 * c[j + 1];
                s += w7 * c[j + 2];
                double g = g_of(s + iv[j], beta);
                o[j + 1] = g;
                op[j + 1] = pos(g);
            }
        }
        return;
    }
    for (int64_t i = i0; i < i1; i++) {
        for (int64_t j = j0; j < j1; j++) {
            double s = 0.0;
            for (int64_t k = 0; k < n->nw; k++) s += n->ow[k] * xp[(i + r + n->oy[k]) * W + j + r + n->ox[k]];
            double g = g_of(s + ival[i * ww + j], beta);
            if (out != NULL) out[(i + r) * W + j + r] = g;
            outp[(i + r) * W + j + r] = pos(g);
        }
    }
}

/* Which cells an update can change. A covered cell (input 0) whose neighbours' positive parts
 * are all 0 stays exactly 0 (g(0) = 0); an obstacle (input -E) stays -1 once it is -1, and an
 * uncovered cell (input E) 1 once it is 1, whatever its neighbours, when the weights sum to less
 * than E (Eq. 1-2: s + I stays on its side of 0 and 1). So an update need only compute the cells
 * within r of the cells that are not at such a fixed value or that feed their neighbours (x > 0):
 * the Active box, which grows by r per update and by the cells whose input changes. Skipped cells
 * would have been given the value they hold, so the activities are the same bits. */
typedef struct {
    int64_t i0, i1, j0, j1; /* padded coordinates, half-open; empty when i0 >= i1 */
    int on;                 /* 0: every update is of the whole window */
} Active;

static void active_add(Active *a, int64_t pi, int64_t pj) {
    if (a->i0 >= a->i1) {
        a->i0 = pi; a->i1 = pi + 1; a->j0 = pj; a->j1 = pj + 1;
        return;
    }
    a->i0 = pi < a->i0 ? pi : a->i0;
    a->i1 = pi + 1 > a->i1 ? pi + 1 : a->i1;
    a->j0 = pj < a->j0 ? pj : a->j0;
    a->j1 = pj + 1 > a->j1 ? pj + 1 : a->j1;
}

/* The Active box of the padded activities x (hh x ww inside, padded by r) and inputs ival. */
/* Whether padded cell (pi, pj) is active: it feeds its neighbours (x > 0), or it is inside and
 * not at the fixed value of its input (a pad cell keeps its value). */
static inline int cell_active(const double *x, const double *ival, int64_t pi, int64_t pj,
                              int64_t hh, int64_t ww, int64_t r) {
    double v = x[pi * (ww + 2 * r) + pj];
    if (v > 0.0) return 1;
    if (pi < r || pi >= hh + r || pj < r || pj >= ww + r) return 0;
    double iv = ival[(pi - r) * ww + pj - r];
    return !(iv > 0 ? v == 1.0 : (iv < 0 ? v == -1.0 : v == 0.0));
}

/* cell_active of an interior cell of activity v and input iv, without branches */
static inline unsigned run_active(double v, double iv) {
    const double fixed = iv > 0 ? 1.0 : (iv < 0 ? -1.0 : 0.0);
    return (unsigned)(v > 0.0) | (unsigned)(v != fixed);
}

static Active active_start(const double *x, const double *ival, int64_t hh, int64_t ww, const Net *n,
                           double E) {
    double wsum = 0.0;
    for (int64_t k = 0; k < n->nw; k++) wsum += n->ow[k] > 0 ? n->ow[k] : -n->ow[k];
    Active a = {0, 0, 0, 0, E - wsum >= 1.0}; /* (s + I stays below 0 for E, above 1 for -E) */
    if (!a.on) return a;
    const int64_t r = n->r, W = ww + 2 * r, H = hh + 2 * r;
    for (int64_t pi = 0; pi < H; pi++) { /* each row's first and last active cell */
        int64_t first = -1, last = -1;
        if (pi >= r && pi < hh + r) { /* the interior, 8 cells at a time (cell_active, unrolled) */
            const double *xr = x + pi * W + r, *iv = ival + (pi - r) * ww;
            for (int64_t pj = 0; pj < r && first < 0; pj++)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) first = pj;
            int64_t j = 0;
            for (; first < 0 && j + 8 <= ww; j += 8) {
                unsigned any = 0;
                for (int k = 0; k < 8; k++) any |= run_active(xr[j + k], iv[j + k]);
                if (!any) continue;
                for (int k = 0; k < 8; k++)
                    if (run_active(xr[j + k], iv[j + k])) { first = r + j + k; break; }
            }
            for (int64_t pj = r + j; pj < W && first < 0; pj++)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) first = pj;
        } else {
            for (int64_t pj = 0; pj < W && first < 0; pj++)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) first = pj;
        }
        if (first < 0) continue;
        if (pi >= r && pi < hh + r) { /* from the right: the pad, then 8 cells at a time */
            const double *xr = x + pi * W + r, *iv = ival + (pi - r) * ww;
            for (int64_t pj = W - 1; pj >= ww + r && pj >= first && last < 0; pj--)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) last = pj;
            int64_t j = ww; /* interior columns j - 8 .. j - 1 next */
            for (; last < 0 && j - 8 >= 0 && r + j - 8 >= first; j -= 8) {
                unsigned any = 0;
                for (int k = 1; k <= 8; k++) any |= run_active(xr[j - k], iv[j - k]);
                if (!any) continue;
                for (int k = 1; k <= 8; k++)
                    if (run_active(xr[j - k], iv[j - k])) { last = r + j - k; break; }
            }
            for (int64_t pj = r + j - 1; pj >= first && last < 0; pj--)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) last = pj;
        } else {
            for (int64_t pj = W - 1; pj >= first && last < 0; pj--)
                if (cell_active(x, ival, pi, pj, hh, ww, r)) last = pj;
        }
        active_add(&a, pi, first);
        active_add(&a, pi, last);
    }
    return a;
}

/* A build with -DGBNN_COUNT counts the cells each kind of window update computes (gbnn_cnt:
 * 0 the landscape's replays, 1 the bounds', 2 the escape's updates of the landscape, 3 of the
 * bounds; 4 the cells the DAG search visits), the measure the bounds' sizes were tuned on. */
#ifdef GBNN_COUNT
double gbnn_cnt[8];
int gbnn_cat = 0;
#define COUNT(n) (gbnn_cnt[gbnn_cat] += (double)(n))
#define CAT(c) (gbnn_cat = (c))
#else
#define COUNT(n)
#define CAT(c)
#endif

/* kernels.window_step: one update of the window (of the cells the Active box can change, when
 * it is on), shared with the helper threads (threads.c) when it is big enough to pay for them. */
static void window_step(const double *xp, double *out, double *outp, const double *ival,
                        int64_t hh, int64_t ww, const Net *n, Active *a, const int64_t *clip) {
    int64_t i0 = 0, i1 = hh, j0 = 0, j1 = ww, r = n->r;
    if (clip != NULL) {
        i0 = clip[0] > 0 ? clip[0] : 0;
        i1 = clip[1] < hh ? clip[1] : hh;
        j0 = clip[2] > 0 ? clip[2] : 0;
        j1 = clip[3] < ww ? clip[3] : ww;
        if (i0 >= i1 || j0 >= j1) return; /* no cell to update */
    }
    if (a != NULL && a->on) {
        if (a->i0 >= a->i1) return; /* nothing can change */
        /* interior rows/columns within r of the box (padded -> interior: minus r) */
        int64_t b0 = a->i0 - 2 * r, b1 = a->i1, c0 = a->j0 - 2 * r, c1 = a->j1;
        i0 = b0 > i0 ? b0 : i0;
        i1 = b1 < i1 ? b1 : i1;
        j0 = c0 > j0 ? c0 : j0;
        j1 = c1 < j1 ? c1 : j1;
        if (i0 >= i1 || j0 >= j1) return;
        active_add(a, i0 + r, j0 + r);
        active_add(a, i1 - 1 + r, j1 - 1 + r);
    }
    /* rows of a whole number of vectors (8 cells), widened inside the window: a cell the Active
     * box leaves out is given the fixed value it holds, one the clip leaves out is never read,
     * and the vector loop is cheaper than its scalar tail */
    int64_t width = j1 - j0, want = (width + 7) & ~(int64_t)7;
    if (want > width) {
        j1 = j0 + want < ww ? j0 + want : ww;
        j0 = j1 - want > 0 ? j1 - want : 0;
    }
    COUNT((i1 - i0) * (j1 - j0));
    if ((i1 - i0) * (j1 - j0) >= GBNN_PARALLEL_CELLS && gbnn_pool_size() > 1) {
        StepJob job = {xp, out, outp, ival, hh, ww, i0, i1, j0, j1, n};
        gbnn_pool_step(&job);
        return;
    }
    window_rows(xp, out, outp, ival, i0, i1, j0, j1, ww, n);
}

/* The helper threads' entry: rows of chunk c of CHUNKS (threads.c). */
void gbnn_step_chunk(const StepJob *job, int64_t c, int64_t chunks) {
    int64_t rows = job->i1 - job->i0;
    int64_t i0 = job->i0 + rows * c / chunks, i1 = job->i0 + rows * (c + 1) / chunks;
    if (i1 > i0) window_rows(job->xp, job->out, job->outp, job->ival, i0, i1, job->j0, job->j1, job->ww, job->net);
}

/* The cells whose activities the rest of an escape can read (its reach), from its DAG: the
 * vehicle moves down the DAG a layer a move and, on layer d, weighs the cells of layer d + 1; an
 * update reaches r cells (Chebyshev; r the neighbourhood's radius), so an activity reaches a
 * cell k r cells away k updates later, and no sooner. So the update made just before the vehicle
 * weighs layer d + 1 need only be right within r (L - d - 1) of the cells of each layer L > d,
 * and the update k before it within k r more. For each layer L the
 * reach keeps the extremes of y - rL, y + rL, x - rL, x + rL over the DAG cells of layers L and
 * deeper (gbnn_dag_fill writes them, 4 (depth + 1) numbers); the box of the cells that matter is
 * then four look-ups (reach_clip). A cell the box
 * leaves out at an update is left out of every later one (the boxes only shrink), so it is never
 * read: updating the rest gives the same moves. The box lies inside the cone of 2 (depth - d) + 2
 * around the vehicle that the escapes used before (each DAG cell of layer L lies within L - d of
 * the vehicle, for r = 1). */
typedef struct {
    int64_t depth, r; /* r: the landscape's neighbourhood radius, the cells an update reaches */
    const int64_t *e; /* e[4 L + 0..3]: min(y - rL), max(y + rL), min(x - rL), max(x + rL) over layers >= L */
} Reach;

/* The box (interior window coordinates of the window at (ly0, lx0), half-open) of the cells the
 * update k updates before the vehicle, on layer d, weighs layer d + 1 must get right. */
static void reach_clip(const Reach *R, int64_t d, int64_t k, int64_t ly0, int64_t lx0, int64_t *clip) {
    if (d + 1 > R->depth) { /* nothing is read any more */
        clip[0] = clip[1] = clip[2] = clip[3] = 0;
        return;
    }
    const int64_t *e = R->e + 4 * (d + 1), a = R->r * (d + 1 - k);
    clip[0] = e[0] + a - ly0;
    clip[1] = e[1] - a - ly0 + 1;
    clip[2] = e[2] + a - lx0;
    clip[3] = e[3] - a - lx0 + 1;
}

/* An upper bound of a capped window's landscape (gbnn_escape_capped) rather than of the faithful
 * one. The capped window B (map rows y0..y1-1, columns x0..x1-1) was replayed from t0 with every
 * covered cell at exactly 0, and pads fixed at 1 (uncovered) or 0. Call a cell of B old when it
 * was covered or an obstacle at t0 and its input has not changed since, and let D be the number
 * of updates an activity takes from the nearest other cell of B, or uncovered cell of its pad, to
 * it (ceil(Chebyshev / r); dist, over B padded by r, is D, or DIST_FAR with no such cell). An
 * update gives a covered cell g(s) = beta s < q M (M its neighbours' largest positive part, q =
 * beta sum W (1 + 1e-9) when sum W < 1, so s < 1) and an obstacle's positive part is 0; so at
 * t0 + j an old cell is exactly 0 when D > j, and at most q^D when D <= j (induction on j; every
 * activity is at most 1). The upper bound starts the old covered cells at that (qpow[D] = q^D
 * rounded up), and holds its pads that are old at their largest value until now. */
#define DIST_FAR (1 << 29)
typedef struct {
    int64_t y0, y1, x0, x1, t0;
    const int32_t *dist;  /* (y1 - y0 + 2r) x (x1 - x0 + 2r) */
    const double *qpow;   /* qpow[k], k <= nq */
    int64_t nq;
} Capped;

/* The bound of an old cell of the capped window at map (y, x) at time tt, or -1 when the cell is
 * not old (or outside the window). */
static inline double capped_at(const Capped *c, int64_t y, int64_t x, int64_t tt, int64_t r) {
    if (y < c->y0 || y >= c->y1 || x < c->x0 || x >= c->x1) return -1.0;
    int64_t d = c->dist[(y - c->y0 + r) * (c->x1 - c->x0 + 2 * r) + x - c->x0 + r];
    if (d <= 0) return -1.0;
    if (d > tt - c->t0) return 0.0;
    return d <= c->nq ? c->qpow[d] : c->qpow[c->nq];
}

/* kernels.replay: the landscape x(t) on rows y0..y1-1, columns x0..x1-1, replayed over the last
 * `history` moves. Writes the padded activities into x_out ((y1-y0+2r) x (x1-x0+2r)) and the
 * window's input as it is now into ival_out ((y1-y0) x (x1-x0)). Returns 0, or ERR_MEMORY. */
static int64_t replay(const uint8_t *state, int64_t h, int64_t w, const int32_t *log, int64_t log_cap,
                      int64_t nlog, int64_t y0, int64_t y1, int64_t x0, int64_t x1, int64_t t,
                      int64_t history, int64_t r, const int64_t *ox, const int64_t *oy, const double *ow,
                      int64_t nw, double beta, double E, double *x_out, double *ival_out, int64_t bound,
                      const Reach *reach, int64_t d_at, const Capped *cap) {
    CAT(bound == BOUND_NONE ? 0 : 1);
    const int32_t *lt = log, *lc = log + log_cap, *lo_ = log + 2 * log_cap, *ln = log + 3 * log_cap;
    const int64_t hh = y1 - y0, ww = x1 - x0, W = ww + 2 * r, H = hh + 2 * r;
    const Net net = {r, nw, ox, oy, ow, beta};
    int64_t t0 = t - history > -1 ? t - history : -1;
    int64_t lo = 0, hi = nlog;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (lt[mid] <= t0) lo = mid + 1;
        else hi = mid;
    }
    int64_t ne = 0;
    for (int64_t j = lo; j < nlog; j++) {
        int64_t c = lc[j], fy = c / w, fx = c % w;
        if (fy >= y0 && fy < y1 && fx >= x0 && fx < x1) ne++;
    }
    uint8_t *touched = NULL; /* bounds: the pad cells whose code changed since t0 */
    if (bound != BOUND_NONE) {
        touched = calloc(H * W, 1);
        if (!touched) return ERR_MEMORY;
        for (int64_t j = lo; j < nlog; j++) {
            int64_t c = lc[j], fy = c / w, fx = c % w;
            if (fy >= y0 - r && fy < y1 + r && fx >= x0 - r && fx < x1 + r)
                touched[(fy - y0 + r) * W + fx - x0 + r] = 1;
        }
    }
    int64_t *ev = malloc(sizeof(int64_t) * 3 * (ne > 0 ? ne : 1)); /* t, flat window index, new code */
    int8_t *ev_o = malloc(ne > 0 ? ne : 1);
    int8_t *codes = malloc(hh * ww > 0 ? hh * ww : 1);
    double *y = malloc(sizeof(double) * H * W);
    double *xp = malloc(sizeof(double) * H * W);
    double *yp = malloc(sizeof(double) * H * W);
    if (!ev || !ev_o || !codes || !y || !xp || !yp) {
        free(ev); free(ev_o); free(codes); free(y); free(xp); free(yp); free(touched);
        return ERR_MEMORY;
    }
    int64_t e = 0;
    for (int64_t j = lo; j < nlog; j++) {
        int64_t c = lc[j], fy = c / w, fx = c % w;
        if (fy >= y0 && fy < y1 && fx >= x0 && fx < x1) {
            ev[3 * e] = lt[j];
            ev[3 * e + 1] = (fy - y0) * ww + (fx - x0);
            ev[3 * e + 2] = ln[j];
            ev_o[e] = (int8_t)lo_[j];
            e++;
        }
    }
    for (int64_t i = 0; i < hh; i++)
        for (int64_t j = 0; j < ww; j++) {
            uint8_t s = state[(y0 + i) * w + x0 + j];
            codes[i * ww + j] = s == UNC ? 1 : (s == OBS ? -1 : 0);
        }
    for (e = ne - 1; e >= 0; e--) codes[ev[3 * e + 1]] = ev_o[e];
    double *x = x_out;
    memset(x, 0, sizeof(double) * H * W);
    int64_t ilo = y0 - r > 0 ? y0 - r : 0, ihi = y1 + r < h ? y1 + r : h;
    int64_t jlo = x0 - r > 0 ? x0 - r : 0, jhi = x1 + r < w ? x1 + r : w;
    for (int64_t i = ilo; i < ihi; i++)
        for (int64_t j = jlo; j < jhi; j++) {
            int64_t q = (i - y0 + r) * W + j - x0 + r;
            uint8_t s = state[i * w + j];
            if (bound == BOUND_NONE) x[q] = s == UNC ? 1.0 : 0.0;
            else if (bound == BOUND_LOWER) x[q] = s == UNC && !touched[q] && t0 >= 0 ? 1.0 : 0.0;
            else x[q] = s == OBS && !touched[q] ? 0.0 : 1.0;
            if (cap != NULL && bound == BOUND_UPPER && (i < y0 || i >= y1 || j < x0 || j >= x1)) {
                if (i < cap->y0 || i >= cap->y1 || j < cap->x0 || j >= cap->x1) {
                    x[q] = s == UNC ? 1.0 : 0.0; /* the capped window's own pad: fixed */
                } else {
                    double u = capped_at(cap, i, j, t, r); /* old: its largest value since t0 */
                    if (u >= 0.0) x[q] = s == OBS ? 0.0 : u;
                }
            }
        }
    double *ival = ival_out;
    /* a covered cell's activity lies in [0, beta sum W]: the upper bound starts it at that
     * ceiling, with room for the rounding of the sum (a few units in the last place) */
    double ceiling = 0.0;
    for (int64_t k = 0; k < nw; k++) ceiling += ow[k];
    /* (when sum W >= 1 a covered cell's s can reach 1, where g(s) is 1, above beta sum W) */
    ceiling = ceiling * (1.0 + 1e-9) < 1.0 ? beta * ceiling * (1.0 + 1e-9) : 1.0;
    ceiling = ceiling < 1.0 ? ceiling : 1.0;
    for (int64_t i = 0; i < hh; i++)
        for (int64_t j = 0; j < ww; j++) {
            int8_t c = codes[i * ww + j];
            double start = bound == BOUND_UPPER && c == 0 ? ceiling : (double)c;
            if (cap != NULL && bound == BOUND_UPPER && c == 0) {
                double u = capped_at(cap, y0 + i, x0 + j, t0, r);
                if (u >= 0.0) start = u;
            }
            x[(i + r) * W + j + r] = t0 >= 0 ? start : 0.0;
            ival[i * ww + j] = c > 0 ? E : (c < 0 ? -E : 0.0);
        }
    /* kernels.simulate from t0 to t */
    memcpy(y, x, sizeof(double) * H * W);
    for (int64_t q = 0; q < H * W; q++) xp[q] = pos(x[q]);
    memcpy(yp, xp, sizeof(double) * H * W);
    e = 0;
    while (e < ne && ev[3 * e] <= t0) e++;
    double *cur = x, *nxt = y, *curp = xp, *nxtp = yp;
    Active act = active_start(x, ival, hh, ww, &net, E);
    for (int64_t tt = t0 + 1; tt <= t; tt++) {
        while (e < ne && ev[3 * e] == tt) {
            int64_t c = ev[3 * e + 2], q = ev[3 * e + 1];
            codes[q] = (int8_t)c;
            ival[q] = c != 0 ? E * (double)c : 0.0;
            active_add(&act, q / ww + r, q % ww + r);
            e++;
        }
        /* the signed activities only at the last update (x_out); before, the positive parts
         * alone, which are all an update reads (a cell the last update skips holds its fixed
         * value in both buffers, or lies outside the cone and is never read) */
        double *out = tt == t ? nxt : NULL;
        if (reach != NULL) { /* only the cells an escape from layer d_at of its DAG reads */
            int64_t clip[4];
            reach_clip(reach, d_at, t - tt, y0, x0, clip);
            window_step(curp, out, nxtp, ival, hh, ww, &net, &act, clip);
        } else {
            window_step(curp, out, nxtp, ival, hh, ww, &net, &act, NULL);
        }
        double *s = cur; cur = nxt; nxt = s;
        s = curp; curp = nxtp; nxtp = s;
    }
    if (cur != x_out) memcpy(x_out, cur, sizeof(double) * H * W);
    for (e = 0; e < ne; e++)
        if (ev[3 * e] > t) {
            int64_t c = ev[3 * e + 2];
            ival[ev[3 * e + 1]] = c > 0 ? E : (c < 0 ? -E : 0.0);
        }
    free(ev); free(ev_o); free(codes); free(y); free(xp); free(yp); free(touched);
    gbnn_pool_sleep();
    return 0;
}

int64_t gbnn_replay(const uint8_t *state, int64_t h, int64_t w, const int32_t *log, int64_t log_cap,
                    int64_t nlog, int64_t y0, int64_t y1, int64_t x0, int64_t x1, int64_t t,
                    int64_t history, int64_t r, const int64_t *ox, const int64_t *oy, const double *ow,
                    int64_t nw, double beta, double E, double *x_out, double *ival_out) {
    return replay(state, h, w, log, log_cap, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, nw,
                  beta, E, x_out, ival_out, BOUND_NONE, NULL, 0, NULL);
}

/* gbnn_replay for an escape from a cell of layer d of its DAG (of that depth, whose reach
 * gbnn_dag_fill wrote): only the cells it can read are updated; the others are left as they
 * are, and are never read. */
int64_t gbnn_replay_escape(const uint8_t *state, int64_t h, int64_t w, const int32_t *log,
                           int64_t log_cap, int64_t nlog, int64_t y0, int64_t y1, int64_t x0,
                           int64_t x1, int64_t t, int64_t history, int64_t r, const int64_t *ox,
                           const int64_t *oy, const double *ow, int64_t nw, double beta, double E,
                           double *x_out, double *ival_out, const int64_t *reach, int64_t depth,
                           int64_t d) {
    const Reach R = {depth, r, reach};
    return replay(state, h, w, log, log_cap, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, nw,
                  beta, E, x_out, ival_out, BOUND_NONE, &R, d, NULL);
}

/* A bound of the faithful landscape x(t) on the window: the replay of gbnn_replay started from,
 * and padded with, values at or below (bound 1) or at or above (bound 2) the faithful ones.
 * Eq. 1-2 in floating point is monotone (positive weights; g, [.]^+, and rounding are
 * non-decreasing), so the replayed window stays at or below (above) the faithful activities at
 * every update. Start, at t0 = t - history: an uncovered cell is 1 and an obstacle -1 exactly
 * (the update at t0 saturated them), a covered one in [0, beta sum W]; t0 = -1 is the faithful
 * start (all 0); a covered cell's lower bound starts at 0, its upper one at the ceiling beta sum W.
 * Pads: the lower bound holds an uncovered cell whose code has not changed since t0 at
 * 1 (0 at t0 = -1), every other at 0; the upper bound an obstacle that has not changed at 0,
 * every other at 1. Off the map there is no neuron (0). */
int64_t gbnn_replay_bound(const uint8_t *state, int64_t h, int64_t w, const int32_t *log,
                          int64_t log_cap, int64_t nlog, int64_t y0, int64_t y1, int64_t x0,
                          int64_t x1, int64_t t, int64_t history, int64_t r, const int64_t *ox,
                          const int64_t *oy, const double *ow, int64_t nw, double beta, double E,
                          double *x_out, double *ival_out, int64_t bound) {
    if (bound != BOUND_LOWER && bound != BOUND_UPPER) return ERR_MEMORY - 1;
    return replay(state, h, w, log, log_cap, nlog, y0, y1, x0, x1, t, history, r, ox, oy, ow, nw,
                  beta, E, x_out, ival_out, bound, NULL, 0, NULL);
}

/* kernels.escape: deadlock escape moves over the DAG, one window update after each move. x (the
 * padded window, hh x ww inside) is updated in place to the final activities' positive parts
 * (all the next call reads; the numba kernel keeps the signed ones); out2 receives
 * (moves made, geodesic moves made). Returns a status, or ERR_MEMORY. */
int64_t gbnn_escape(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                    int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, double *x, const double *ival,
                    int64_t hh, int64_t ww, int64_t ly0, int64_t lx0, const int64_t *bounds, int64_t r,
                    const int64_t *ox, const int64_t *oy, const double *ow, int64_t nw, double beta,
                    double E, const double *turn, int32_t *px, int32_t *py, uint8_t *kinds, uint8_t *overlaps,
                    int32_t *log, int64_t log_cap, int64_t n_max, const uint8_t *sweep_ok,
                    int64_t *out2, const int64_t *reach, int64_t depth) {
    CAT(2);
    Map mm = {state, h, w}, *m = &mm;
    Out o = {px, py, kinds, overlaps, log, log_cap};
    const Net net = {r, nw, ox, oy, ow, beta};
    const int64_t W = ww + 2 * r, HW = (hh + 2 * r) * W;
    /* the escape reads and updates the positive parts alone: the cells it weighs are never
     * obstacles, and their activities, at or above 0, are their positive parts */
    double *xp = malloc(sizeof(double) * HW), *y2p = malloc(sizeof(double) * HW);
    if (!xp || !y2p) {
        free(xp); free(y2p);
        return ERR_MEMORY;
    }
    for (int64_t q = 0; q < HW; q++) xp[q] = pos(x[q]);
    memcpy(y2p, xp, sizeof(double) * HW);
    double *curp = xp, *nxtp = y2p;
    const Reach R = {depth, r, reach};
    Active act = active_start(x, ival, hh, ww, &net, E);
    int64_t moves = 0, geo = 0, status;
    for (;;) {
        int64_t cx = regs[0], cy_ = regs[1];
        if (any_uncovered(m, cx, cy_, sweep_ok)) { status = ADJACENT; break; }
        if (regs[5] >= n_max) { status = LIMIT; break; }
        int64_t d = dag[(cy_ - dy0) * dw + cx - dx0] + 1;
        int best = -1;
        double bx = 0.0, bt = 0.0;
        int edge = 0;
        for (int k = 0; k < 8; k++) {
            if (!allowed(m, cx, cy_, k)) continue;
            int64_t i = cy_ + DY[k] - dy0, j = cx + DX[k] - dx0;
            if (i < 0 || j < 0 || i >= dh || j >= dw || dag[i * dw + j] != d) continue;
            i = cy_ + DY[k] - ly0;
            j = cx + DX[k] - lx0;
            if (i < bounds[0] || i >= bounds[1] || j < bounds[2] || j >= bounds[3]) { edge = 1; break; }
            double a = curp[(i + r) * W + j + r], t = turn[regs[2] * 8 + k];
            if (best < 0 || a > bx || (a == bx && t > bt)) {
                best = k;
                bx = a;
                bt = t;
            }
        }
        if (edge) { status = EDGE; break; }
        if (best < 0) { status = STUCK; break; }
        int kind = LANDSCAPE;
        if (bx <= 0.0) {
            kind = GEODESIC;
            geo += 1;
        }
        int fresh = AT(m, cx + DX[best], cy_ + DY[best]) == UNC;
        apply(m, regs, best, kind, &o);
        moves += 1;
        int64_t clip[4];
        reach_clip(&R, dag[(regs[1] - dy0) * dw + regs[0] - dx0], 0, ly0, lx0, clip);
        window_step(curp, NULL, nxtp, ival, hh, ww, &net, &act, clip);
        double *s = curp; curp = nxtp; nxtp = s;
        if (fresh) { status = FRONTIER; break; }
    }
    if (moves > 0) memcpy(x, curp, sizeof(double) * HW); /* (an obstacle's -1 is then 0) */
    free(xp); free(y2p);
    gbnn_pool_sleep();
    out2[0] = moves;
    out2[1] = geo;
    return status;
}

/* kernels.escape on bounds of the landscape instead of the landscape: lo and hi (padded windows
 * of hh x ww cells at (ly0, lx0), from gbnn_replay_bound) hold activities at or below and at or
 * above the faithful ones; copies of their positive parts are updated after each move as the
 * landscape would be (the update is monotone, so they stay bounds). A move is made only when the bounds decide it: the
 * faithful choice (the highest activity; on equal activities the higher turn term, then the
 * first move) is the candidate whose lower bound is above every other's upper bound, or whose
 * activity is known exactly (lo == hi) and equal to the others' exact activities and wins the
 * tie; and its kind (landscape, or geodesic when the activity is 0 or less) is decided too.
 * Otherwise the status is UNCERTAIN and no move is made: the caller replays the landscape
 * (planner/fast.py). A candidate outside `bounds` (rows bounds[0]..bounds[1]-1, columns
 * bounds[2]..bounds[3]-1 of the window) stops it with EDGE, for bounds around the vehicle. out2 as
 * gbnn_escape's. */
static int64_t escape_bounded(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                            int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, const Reach *R, const double *lo, const double *hi,
                            const double *ival, int64_t hh, int64_t ww, int64_t ly0, int64_t lx0,
                            const int64_t *bounds, int64_t r, const int64_t *ox, const int64_t *oy, const double *ow,
                            int64_t nw, double beta, double E, const double *turn, int32_t *px,
                            int32_t *py, uint8_t *kinds, uint8_t *overlaps, int32_t *log,
                            int64_t log_cap, int64_t n_max, const uint8_t *sweep_ok, int64_t *out2,
                            const int64_t *win) {
    CAT(3);
    Map mm = {state, h, w}, *m = &mm;
    Out o = {px, py, kinds, overlaps, log, log_cap};
    const Net net = {r, nw, ox, oy, ow, beta};
    const int64_t W = ww + 2 * r, HW = (hh + 2 * r) * W;
    out2[0] = out2[1] = 0;
    /* positive parts alone, as in gbnn_escape: the candidates are never obstacles */
    double *buf = malloc(sizeof(double) * HW * 4);
    if (!buf) return ERR_MEMORY;
    double *lop = buf, *lo2p = buf + HW, *hip = buf + 2 * HW, *hi2p = buf + 3 * HW;
    for (int64_t q = 0; q < HW; q++) {
        lop[q] = pos(lo[q]);
        hip[q] = pos(hi[q]);
    }
    memcpy(lo2p, lop, sizeof(double) * HW);
    memcpy(hi2p, hip, sizeof(double) * HW);
    double *lcp = lop, *lnp = lo2p, *hcp = hip, *hnp = hi2p;
    Active alo = active_start(lo, ival, hh, ww, &net, E), ahi = active_start(hi, ival, hh, ww, &net, E);
    int64_t moves = 0, geo = 0, status;
    for (;;) {
        int64_t cx = regs[0], cy_ = regs[1];
        if (any_uncovered(m, cx, cy_, sweep_ok)) { status = ADJACENT; break; }
        if (regs[5] >= n_max) { status = LIMIT; break; }
        int64_t d = dag[(cy_ - dy0) * dw + cx - dx0] + 1;
        int nc = 0, ks[8];
        double clo[8], chi[8], ct[8];
        int edge = 0;
        if (win != NULL) { /* a candidate near the capped window's edge: gbnn_escape stops there */
            for (int k = 0; k < 8 && !edge; k++) {
                if (!allowed(m, cx, cy_, k)) continue;
                int64_t i = cy_ + DY[k], j = cx + DX[k];
                if (i - dy0 < 0 || j - dx0 < 0 || i - dy0 >= dh || j - dx0 >= dw || dag[(i - dy0) * dw + j - dx0] != d) continue;
                if (i < win[0] || i >= win[1] || j < win[2] || j >= win[3]) edge = 1;
            }
            if (edge) { status = WINDOW; break; }
        }
        for (int k = 0; k < 8; k++) {
            if (!allowed(m, cx, cy_, k)) continue;
            int64_t i = cy_ + DY[k] - dy0, j = cx + DX[k] - dx0;
            if (i < 0 || j < 0 || i >= dh || j >= dw || dag[i * dw + j] != d) continue;
            i = cy_ + DY[k] - ly0;
            j = cx + DX[k] - lx0;
            if (i < bounds[0] || i >= bounds[1] || j < bounds[2] || j >= bounds[3]) { edge = 1; break; }
            int64_t q = (i + r) * W + j + r;
            ks[nc] = k;
            clo[nc] = lcp[q];
            chi[nc] = hcp[q];
            ct[nc] = turn[regs[2] * 8 + k];
            nc++;
        }
        if (edge) { status = EDGE; break; }
        if (nc == 0) { status = STUCK; break; }
        /* the faithful choice on the bounds, if they decide it: b beats c for certain when its
         * lower bound is above c's upper bound, or both are exact and equal and b wins the tie
         * (higher turn term, else the first: b < c) */
        int best = -1;
        for (int b = 0; b < nc && best < 0; b++) {
            int ok = 1;
            for (int c = 0; c < nc && ok; c++) {
                if (c == b) continue;
                if (clo[b] > chi[c]) continue;
                int exact = clo[b] == chi[b] && clo[c] == chi[c] && clo[b] == clo[c];
                if (exact && (ct[b] > ct[c] || (ct[b] == ct[c] && b < c))) continue;
                ok = 0;
            }
            if (ok) best = b;
        }
        /* its kind: geodesic when its activity is 0 or less, landscape when above */
        if (best < 0 || (clo[best] <= 0.0 && chi[best] > 0.0)) { status = UNCERTAIN; break; }
        int kind = LANDSCAPE;
        if (chi[best] <= 0.0) {
            kind = GEODESIC;
            geo += 1;
        }
        int k = ks[best];
        int fresh = AT(m, cx + DX[k], cy_ + DY[k]) == UNC;
        apply(m, regs, k, kind, &o);
        moves += 1;
        int64_t clip[4];
        reach_clip(R, dag[(regs[1] - dy0) * dw + regs[0] - dx0], 0, ly0, lx0, clip);
        window_step(lcp, NULL, lnp, ival, hh, ww, &net, &alo, clip);
        window_step(hcp, NULL, hnp, ival, hh, ww, &net, &ahi, clip);
        double *s = lcp; lcp = lnp; lnp = s;
        s = hcp; hcp = hnp; hnp = s;
        if (fresh) { status = FRONTIER; break; }
    }
    free(buf);
    gbnn_pool_sleep();
    out2[0] = moves;
    out2[1] = geo;
    return status;
}

/* The escape on bounds of the landscape, from the vehicle's cell on: bounds replayed around it
 * (margin: the DAG's depth left + margin; history: slope * depth left + history), the moves they
 * decide (escape_bounded), and new bounds around the vehicle when it nears their edge (`edge`
 * cells), or, up to `tries` times, with margin and history `retry` times longer when they do not
 * decide the next move. Returns escape_bounded's status (UNCERTAIN once the tries are spent, and
 * the caller replays the landscape); out2: moves made, geodesic moves made. */
int64_t gbnn_escape_certified(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                              int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, int64_t depth,
                              int64_t r, const int64_t *ox, const int64_t *oy,
                              const double *ow, int64_t nw, double beta, double E, const double *turn,
                              int32_t *px, int32_t *py, uint8_t *kinds, uint8_t *overlaps, int32_t *log,
                              int64_t log_cap, int64_t n_max, const uint8_t *sweep_ok,
                              const double *shape, int64_t *out2, const int64_t *reach) {
    const double margin = shape[0], slope = shape[1], hist0 = shape[2], retry = shape[4];
    const int64_t edge = (int64_t)shape[3], tries = (int64_t)shape[5];
    int64_t moves = 0, geo = 0, status = STUCK, tried = 0;
    double f = 1.0;
    const Reach R = {depth, r, reach};
    for (;;) {
        int64_t cx = regs[0], cy_ = regs[1];
        int64_t dnow = dag[(cy_ - dy0) * dw + cx - dx0], left = depth - dnow;
        int64_t mg = left + (int64_t)(margin * f);
        int64_t y0 = cy_ - mg > 0 ? cy_ - mg : 0, y1 = cy_ + mg + 1 < h ? cy_ + mg + 1 : h;
        int64_t x0 = cx - mg > 0 ? cx - mg : 0, x1 = cx + mg + 1 < w ? cx + mg + 1 : w;
        int64_t hh = y1 - y0, ww = x1 - x0, HW = (hh + 2 * r) * (ww + 2 * r);
        int64_t hist = (int64_t)(slope * f * (double)left + hist0 * f);
        double *lo = malloc(sizeof(double) * HW), *hi = malloc(sizeof(double) * HW),
               *ival = malloc(sizeof(double) * hh * ww);
        if (!lo || !hi || !ival) {
            free(lo); free(hi); free(ival);
            return ERR_MEMORY;
        }
        int64_t t = regs[5], nlog = regs[6];
        int64_t e1 = replay(state, h, w, log, log_cap, nlog, y0, y1, x0, x1, t, hist, r, ox, oy, ow, nw,
                            beta, E, lo, ival, BOUND_LOWER, &R, dnow, NULL);
        int64_t e2 = e1 < 0 ? e1 : replay(state, h, w, log, log_cap, nlog, y0, y1, x0, x1, t, hist, r,
                                          ox, oy, ow, nw, beta, E, hi, ival, BOUND_UPPER, &R, dnow, NULL);
        if (e1 < 0 || e2 < 0) {
            free(lo); free(hi); free(ival);
            return ERR_MEMORY;
        }
        const int64_t bounds[4] = {y0 == 0 ? 0 : edge, y1 == h ? hh : hh - edge,
                                   x0 == 0 ? 0 : edge, x1 == w ? ww : ww - edge};
        int64_t o2[2];
        status = escape_bounded(state, h, w, regs, dag, dh, dw, dy0, dx0, &R, lo, hi, ival, hh, ww, y0, x0,
                                bounds, r, ox, oy, ow, nw, beta, E, turn, px, py, kinds, overlaps, log,
                                log_cap, n_max, sweep_ok, o2, NULL);
        free(lo); free(hi); free(ival);
        if (status < 0) return status;
        moves += o2[0];
        geo += o2[1];
        if (status == EDGE && o2[0] > 0) continue;
        if (status == UNCERTAIN || status == EDGE) {
            if (tried >= tries) { status = UNCERTAIN; break; }
            tried++;
            f *= retry;
            continue;
        }
        break;
    }
    out2[0] = moves;
    out2[1] = geo;
    return status;
}

/* The escape on bounds of a capped window's landscape (past the work budget: planner/fast.py
 * CAP_MARGIN, CAP_HISTORY), from the vehicle's cell on. The moves are those of gbnn_escape on
 * the window seg[0..3] (map rows y0..y1-1, columns x0..x1-1), replayed from seg[4] (at least -1),
 * which stops when a candidate lies within seg[5] cells of the window's edge (but the map's):
 * bounds of that landscape decide them without replaying it. They are replayed as
 * gbnn_escape_certified's (shape), on boxes clipped to the window, from no earlier than its start:
 * the lower bound as there, the upper one from the Capped start (replay). Both hold for the same
 * reasons as for the faithful landscape: the update is monotone, and their starts and pads are at
 * or below, at or above the window's own. Returns WINDOW when a candidate nears the window's
 * edge (gbnn_escape returns EDGE there, and the caller takes the window around the vehicle),
 * UNCERTAIN when the bounds do not decide (the caller replays the window's landscape, as
 * gbnn_escape would have it now), or escape_bounded's status; out2: moves made, geodesic moves. */
int64_t gbnn_escape_capped(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                           int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, int64_t depth, int64_t r,
                           const int64_t *ox, const int64_t *oy, const double *ow, int64_t nw, double beta,
                           double E, const double *turn, int32_t *px, int32_t *py, uint8_t *kinds,
                           uint8_t *overlaps, int32_t *log, int64_t log_cap, int64_t n_max,
                           const uint8_t *sweep_ok, const double *shape, int64_t *out2,
                           const int64_t *reach, const int64_t *seg) {
    const int64_t sy0 = seg[0], sy1 = seg[1], sx0 = seg[2], sx1 = seg[3], st0 = seg[4], kin = seg[5];
    const int64_t win[4] = {sy0 == 0 ? 0 : sy0 + kin, sy1 == h ? h : sy1 - kin,
                            sx0 == 0 ? 0 : sx0 + kin, sx1 == w ? w : sx1 - kin};
    const double margin = shape[0], slope = shape[1], hist0 = shape[2], retry = shape[4];
    const int64_t edge = (int64_t)shape[3], tries = (int64_t)shape[5];
    out2[0] = out2[1] = 0;
    /* D over the window padded by r: the sources are the window's cells that were not covered
     * or an obstacle at st0 or changed since, and the uncovered cells of its pad */
    const int64_t SH = sy1 - sy0 + 2 * r, SW = sx1 - sx0 + 2 * r, nq = SH + SW;
    int32_t *dist = malloc(sizeof(int32_t) * SH * SW);
    uint8_t *touched = calloc(SH * SW, 1);
    double *qpow = malloc(sizeof(double) * (nq + 1));
    if (!dist || !touched || !qpow) {
        free(dist); free(touched); free(qpow);
        return ERR_MEMORY;
    }
    const int32_t *lt = log, *lc = log + log_cap;
    int64_t nlog = regs[6], lo = 0, hi = nlog;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (lt[mid] <= st0) lo = mid + 1;
        else hi = mid;
    }
    for (int64_t j = lo; j < nlog; j++) {
        int64_t c = lc[j], fy = c / w - sy0 + r, fx = c % w - sx0 + r;
        if (fy >= 0 && fy < SH && fx >= 0 && fx < SW) touched[fy * SW + fx] = 1;
    }
    const int32_t FAR = DIST_FAR;
    for (int64_t pi = 0; pi < SH; pi++)
        for (int64_t pj = 0; pj < SW; pj++) {
            int64_t y = sy0 - r + pi, x = sx0 - r + pj;
            int src = 0;
            if (y >= 0 && y < h && x >= 0 && x < w) {
                uint8_t st = state[y * w + x];
                if (y >= sy0 && y < sy1 && x >= sx0 && x < sx1)
                    src = touched[pi * SW + pj] || st == UNC;
                else
                    src = st == UNC;
            }
            dist[pi * SW + pj] = src ? 0 : FAR;
        }
    for (int64_t pi = 0; pi < SH; pi++) /* Chebyshev distances: two passes */
        for (int64_t pj = 0; pj < SW; pj++) {
            int32_t *d = dist + pi * SW + pj, b = *d;
            if (b == 0) continue;
            if (pj > 0 && d[-1] + 1 < b) b = d[-1] + 1;
            if (pi > 0) {
                const int32_t *u = d - SW;
                if (u[0] + 1 < b) b = u[0] + 1;
                if (pj > 0 && u[-1] + 1 < b) b = u[-1] + 1;
                if (pj + 1 < SW && u[1] + 1 < b) b = u[1] + 1;
            }
            *d = b;
        }
    for (int64_t pi = SH - 1; pi >= 0; pi--)
        for (int64_t pj = SW - 1; pj >= 0; pj--) {
            int32_t *d = dist + pi * SW + pj, b = *d;
            if (b == 0) continue;
            if (pj + 1 < SW && d[1] + 1 < b) b = d[1] + 1;
            if (pi + 1 < SH) {
                const int32_t *u = d + SW;
                if (u[0] + 1 < b) b = u[0] + 1;
                if (pj > 0 && u[-1] + 1 < b) b = u[-1] + 1;
                if (pj + 1 < SW && u[1] + 1 < b) b = u[1] + 1;
            }
            *d = b;
        }
    for (int64_t q = 0; q < SH * SW; q++) /* in updates: an update reaches r cells */
        if (dist[q] > 0 && dist[q] < FAR) dist[q] = (int32_t)((dist[q] + r - 1) / r);
    double wsum = 0.0;
    for (int64_t k = 0; k < nw; k++) wsum += ow[k];
    /* q = beta sum W, rounded up with room for the rounding of the sums (as the ceiling) when
     * sum W < 1 (then s < 1 and g(s) = beta s); otherwise only the exact zeros are used */
    const double qq = wsum * (1.0 + 1e-9) < 1.0 ? beta * wsum * (1.0 + 1e-9) : 1.0;
    qpow[0] = 1.0;
    for (int64_t k = 1; k <= nq; k++) qpow[k] = qq < 1.0 ? qpow[k - 1] * qq : 1.0;
    free(touched);
    const Capped C = {sy0, sy1, sx0, sx1, st0, dist, qpow, nq};
    const Reach R = {depth, r, reach};
    int64_t moves = 0, geo = 0, status = STUCK, tried = 0;
    double f = 1.0;
    for (;;) {
        int64_t cx = regs[0], cy_ = regs[1];
        int64_t dnow = dag[(cy_ - dy0) * dw + cx - dx0], left = depth - dnow;
        int64_t mg = left + (int64_t)(margin * f);
        int64_t y0 = cy_ - mg > sy0 ? cy_ - mg : sy0, y1 = cy_ + mg + 1 < sy1 ? cy_ + mg + 1 : sy1;
        int64_t x0 = cx - mg > sx0 ? cx - mg : sx0, x1 = cx + mg + 1 < sx1 ? cx + mg + 1 : sx1;
        int64_t hh = y1 - y0, ww = x1 - x0, HW = (hh + 2 * r) * (ww + 2 * r);
        int64_t t = regs[5];
        int64_t hist = (int64_t)(slope * f * (double)left + hist0 * f);
        if (hist > t - st0) hist = t - st0; /* from no earlier than the window's start */
        double *lb = malloc(sizeof(double) * HW), *ub = malloc(sizeof(double) * HW),
               *ival = malloc(sizeof(double) * hh * ww);
        if (!lb || !ub || !ival) {
            free(lb); free(ub); free(ival);
            status = ERR_MEMORY;
            break;
        }
        int64_t nl = regs[6];
        int64_t e1 = replay(state, h, w, log, log_cap, nl, y0, y1, x0, x1, t, hist, r, ox, oy, ow, nw,
                            beta, E, lb, ival, BOUND_LOWER, &R, dnow, NULL);
        int64_t e2 = e1 < 0 ? e1 : replay(state, h, w, log, log_cap, nl, y0, y1, x0, x1, t, hist, r,
                                          ox, oy, ow, nw, beta, E, ub, ival, BOUND_UPPER, &R, dnow, &C);
        if (e1 < 0 || e2 < 0) {
            free(lb); free(ub); free(ival);
            status = ERR_MEMORY;
            break;
        }
        /* the box's edge: none where it is the window's (its pad is the window's own) */
        const int64_t bounds[4] = {y0 == sy0 ? 0 : edge, y1 == sy1 ? hh : hh - edge,
                                   x0 == sx0 ? 0 : edge, x1 == sx1 ? ww : ww - edge};
        int64_t o2[2];
        status = escape_bounded(state, h, w, regs, dag, dh, dw, dy0, dx0, &R, lb, ub, ival, hh, ww, y0, x0,
                                bounds, r, ox, oy, ow, nw, beta, E, turn, px, py, kinds, overlaps, log,
                                log_cap, n_max, sweep_ok, o2, win);
        free(lb); free(ub); free(ival);
        if (status < 0) break;
        moves += o2[0];
        geo += o2[1];
        if (status == EDGE && o2[0] > 0) continue;
        if (status == UNCERTAIN || status == EDGE) {
            if (tried >= tries) { status = UNCERTAIN; break; }
            tried++;
            f *= retry;
            continue;
        }
        break;
    }
    free(dist); free(qpow);
    out2[0] = moves;
    out2[1] = geo;
    return status;
}

/* ---- the shortest-path DAG --------------------------------------------------------------- */

/* The deep searches' A* (gbnn_dag_search). The DAG is the set of cells on shortest paths from
 * the vehicle to the nearest uncovered cells, D moves away: every one of them has g + h <= D for
 * any h at most the distance to the uncovered cells, so a search that visits the cells in order
 * of g + h, while it is at most D, finds the same D, the same distances on every such cell and
 * the same DAG as the breadth-first search, from fewer cells when h is close. h here: the
 * Chebyshev distance to the blocks of HB x HB cells holding an uncovered cell (a lower bound of
 * the moves to one, and it changes by at most 1 a move, so g + h never decreases along a search
 * that takes the least g + h first and a cell it takes has its least g). */
#define HB_SHIFT 4
#define HB (1 << HB_SHIFT)
/* The breadth-first search turns to A* past this depth: its blocks cost a pass over the map
 * (0.15-0.3 ms), and a cell it visits about twice a breadth-first one. On the 2 km survey it
 * visits 0.9 M cells where breadth first visits 2.5 M (40: 0.7 M, 100: 1.2 M). */
#define ASTAR_DEPTH 64

typedef struct {
    int32_t *a;
    int64_t n, cap;
} Vec;

static int vec_push(Vec *v, int32_t x) {
    if (v->n == v->cap) {
        int64_t cap = v->cap ? 2 * v->cap : 256;
        int32_t *a = realloc(v->a, sizeof(int32_t) * cap);
        if (!a) return ERR_MEMORY;
        v->a = a;
        v->cap = cap;
    }
    v->a[v->n++] = x;
    return 0;
}

/* The blocks: bd[b] the Chebyshev distance in blocks to the nearest block with an uncovered cell
 * (0: it has one; DIST_FAR: none has), and which of the blocks at that distance have one: bits
 * 0-3 the sides (rows +k, -k, columns +k, -k, the other coordinate strictly within), 4-7 the
 * corners (+k +k, +k -k, -k +k, -k -k). */
typedef struct {
    int64_t nbh, nbw;
    int32_t *bd;
    uint8_t *fl;
} Blocks;

static int64_t blocks_make(const uint8_t *state, int64_t h, int64_t w, Blocks *B) {
    const int64_t nbh = (h + HB - 1) >> HB_SHIFT, nbw = (w + HB - 1) >> HB_SHIFT, nb = nbh * nbw;
    B->nbh = nbh;
    B->nbw = nbw;
    B->bd = malloc(sizeof(int32_t) * nb);
    B->fl = calloc(nb, 1);
    uint8_t *occ = calloc(nb, 1);
    int32_t *rowp = malloc(sizeof(int32_t) * nbh * (nbw + 1)), *colp = malloc(sizeof(int32_t) * nbw * (nbh + 1));
    if (!B->bd || !B->fl || !occ || !rowp || !colp) {
        free(occ); free(rowp); free(colp);
        return ERR_MEMORY;
    }
    for (int64_t y = 0; y < h; y++) { /* a block's 16 bytes at a time (vectorised) */
        const uint8_t *row = state + y * w;
        uint8_t *o = occ + (y >> HB_SHIFT) * nbw;
        int64_t jb = 0;
        for (; (jb + 1) * HB <= w; jb++) {
            const uint8_t *p = row + jb * HB;
            unsigned z = 0;
            for (int k = 0; k < HB; k++) z |= p[k] == UNC;
            o[jb] |= (uint8_t)z;
        }
        for (int64_t x = jb * HB; x < w; x++)
            if (row[x] == UNC) o[x >> HB_SHIFT] = 1;
    }
    const int32_t FAR = DIST_FAR;
    int32_t *bd = B->bd;
    for (int64_t q = 0; q < nb; q++) bd[q] = occ[q] ? 0 : FAR;
    for (int64_t i = 0; i < nbh; i++) /* Chebyshev distances: two passes */
        for (int64_t j = 0; j < nbw; j++) {
            int32_t *d = bd + i * nbw + j, b = *d;
            if (b == 0) continue;
            if (j > 0 && d[-1] + 1 < b) b = d[-1] + 1;
            if (i > 0) {
                const int32_t *u = d - nbw;
                if (u[0] + 1 < b) b = u[0] + 1;
                if (j > 0 && u[-1] + 1 < b) b = u[-1] + 1;
                if (j + 1 < nbw && u[1] + 1 < b) b = u[1] + 1;
            }
            *d = b;
        }
    for (int64_t i = nbh - 1; i >= 0; i--)
        for (int64_t j = nbw - 1; j >= 0; j--) {
            int32_t *d = bd + i * nbw + j, b = *d;
            if (b == 0) continue;
            if (j + 1 < nbw && d[1] + 1 < b) b = d[1] + 1;
            if (i + 1 < nbh) {
                const int32_t *u = d + nbw;
                if (u[0] + 1 < b) b = u[0] + 1;
                if (j > 0 && u[-1] + 1 < b) b = u[-1] + 1;
                if (j + 1 < nbw && u[1] + 1 < b) b = u[1] + 1;
            }
            *d = b;
        }
    for (int64_t i = 0; i < nbh; i++) { /* prefix counts along the block rows and columns */
        rowp[i * (nbw + 1)] = 0;
        for (int64_t j = 0; j < nbw; j++) rowp[i * (nbw + 1) + j + 1] = rowp[i * (nbw + 1) + j] + occ[i * nbw + j];
    }
    for (int64_t j = 0; j < nbw; j++) {
        colp[j * (nbh + 1)] = 0;
        for (int64_t i = 0; i < nbh; i++) colp[j * (nbh + 1) + i + 1] = colp[j * (nbh + 1) + i] + occ[i * nbw + j];
    }
    for (int64_t i = 0; i < nbh; i++)
        for (int64_t j = 0; j < nbw; j++) {
            int64_t k = bd[i * nbw + j];
            if (k == 0 || k >= FAR) continue;
            unsigned f = 0;
            int64_t lo = j - k + 1 > 0 ? j - k + 1 : 0, hi = j + k - 1 < nbw - 1 ? j + k - 1 : nbw - 1;
            if (lo <= hi) { /* rows i + k and i - k, columns strictly within */
                if (i + k < nbh && rowp[(i + k) * (nbw + 1) + hi + 1] - rowp[(i + k) * (nbw + 1) + lo] > 0) f |= 1u;
                if (i - k >= 0 && rowp[(i - k) * (nbw + 1) + hi + 1] - rowp[(i - k) * (nbw + 1) + lo] > 0) f |= 2u;
            }
            lo = i - k + 1 > 0 ? i - k + 1 : 0;
            hi = i + k - 1 < nbh - 1 ? i + k - 1 : nbh - 1;
            if (lo <= hi) { /* columns j + k and j - k, rows strictly within */
                if (j + k < nbw && colp[(j + k) * (nbh + 1) + hi + 1] - colp[(j + k) * (nbh + 1) + lo] > 0) f |= 4u;
                if (j - k >= 0 && colp[(j - k) * (nbh + 1) + hi + 1] - colp[(j - k) * (nbh + 1) + lo] > 0) f |= 8u;
            }
            if (i + k < nbh && j + k < nbw && occ[(i + k) * nbw + j + k]) f |= 16u;
            if (i + k < nbh && j - k >= 0 && occ[(i + k) * nbw + j - k]) f |= 32u;
            if (i - k >= 0 && j + k < nbw && occ[(i - k) * nbw + j + k]) f |= 64u;
            if (i - k >= 0 && j - k >= 0 && occ[(i - k) * nbw + j - k]) f |= 128u;
            B->fl[i * nbw + j] = (uint8_t)f;
        }
    free(occ); free(rowp); free(colp);
    return 0;
}

/* h: the Chebyshev distance from cell (x, y) to the blocks with an uncovered cell. Those at the
 * nearest block distance k >= 1 are the nearest: a block k away is (k - 1) HB + 1 to k HB cells
 * away, one k + 1 away more than k HB. A side block's distance is across its rows (or columns),
 * the other coordinate being at most (k - 1) HB apart; a corner's the larger of the two. */
static inline int64_t blocks_h(const Blocks *B, int64_t y, int64_t x) {
    const int64_t b = (y >> HB_SHIFT) * B->nbw + (x >> HB_SHIFT), k = B->bd[b];
    if (k == 0) return 0;
    const int64_t oi = y & (HB - 1), oj = x & (HB - 1), kb = k << HB_SHIFT;
    const int64_t s = kb - oi, n = kb - HB + oi + 1, e = kb - oj, ww = kb - HB + oj + 1;
    const unsigned f = B->fl[b];
    int64_t best = INT64_MAX;
    if (f & 1u) best = s < best ? s : best;
    if (f & 2u) best = n < best ? n : best;
    if (f & 4u) best = e < best ? e : best;
    if (f & 8u) best = ww < best ? ww : best;
    if (f & 16u) { int64_t v = s > e ? s : e; best = v < best ? v : best; }
    if (f & 32u) { int64_t v = s > ww ? s : ww; best = v < best ? v : best; }
    if (f & 64u) { int64_t v = n > e ? n : e; best = v < best ? v : best; }
    if (f & 128u) { int64_t v = n > ww ? n : ww; best = v < best ? v : best; }
    return best;
}

/* gbnn_dag_search's A*, from its breadth-first search's state: the cells queue[0..head) taken, at
 * their distances, and queue[head..tail) the layer at `depth` (none uncovered). Visits in order of
 * g + h (buckets of equal g + h), appending each new cell to queue; marks the DAG cells (mark = 1)
 * when an uncovered cell is found (at distance *D; -1 when none is reachable). *tail_: the new
 * tail (every cell visited, each once, also on ERR_MEMORY). Returns 0, or ERR_MEMORY. */
static int64_t dag_astar(const uint8_t *state, int64_t h, int64_t w, int32_t *dist, int32_t *queue,
                         uint8_t *mark, int64_t head, int64_t *tail_, int64_t depth, int64_t *D) {
    int64_t tail = *tail_;
    Map mm = {(uint8_t *)state, h, w}, *m = &mm;
    Blocks B = {0, 0, NULL, NULL};
    Vec *bk = NULL, st = {NULL, 0, 0};
    int64_t nbk = 0, status = ERR_MEMORY, found = -1, pending = 0;
    *D = -1;
    if (blocks_make(state, h, w, &B) < 0) goto done;
#define PUSH(c_, g_, f_) do { /* an entry: the cell and its distance then */ \
        int64_t f__ = (f_); \
        if (f__ >= nbk) { \
            int64_t nn = f__ + 64 > 2 * nbk ? f__ + 64 : 2 * nbk; \
            Vec *b2 = realloc(bk, sizeof(Vec) * nn); \
            if (!b2) goto done; \
            memset(b2 + nbk, 0, sizeof(Vec) * (nn - nbk)); \
            bk = b2; nbk = nn; \
        } \
        if (vec_push(&bk[f__], (int32_t)(c_)) < 0 || vec_push(&bk[f__], (int32_t)(g_)) < 0) goto done; \
        pending++; \
    } while (0)
    int64_t fmin = INT64_MAX;
    for (int64_t q = head; q < tail; q++) {
        int64_t c = queue[q], y = c / w, x = c - y * w, hc = blocks_h(&B, y, x);
        if (hc >= DIST_FAR) continue; /* no uncovered cell at all: nothing to find */
        PUSH(c, depth, depth + hc);
        fmin = depth + hc < fmin ? depth + hc : fmin;
    }
    for (int64_t f = fmin; pending > 0 && f < nbk; f++) {
        if (found >= 0 && f > found) break;
        Vec *v = &bk[f];
        while (v->n > 0) {
            v->n -= 2;
            int64_t c = v->a[v->n], g = v->a[v->n + 1];
            pending--;
            if (dist[c] != g) continue; /* an older entry: c was reached sooner since */
            int64_t y = (int32_t)c / (int32_t)w, x = c - y * w;
            if (state[c] == UNC) {
                if (found < 0) found = g;
                continue;
            }
            if (found >= 0 && g >= found) continue;
            unsigned mk = move_mask(m, x, y);
            for (int k = 0; k < 8; k++) {
                if (!(mk >> k & 1u)) continue;
                int64_t n = c + DY[k] * w + DX[k], nd = g + 1;
                if (dist[n] != -1 && dist[n] <= nd) continue;
                if (dist[n] == -1) queue[tail++] = (int32_t)n;
                dist[n] = (int32_t)nd;
                int64_t ny = y + DY[k], nx = x + DX[k];
                PUSH(n, nd, nd + blocks_h(&B, ny, nx));
            }
        }
    }
#undef PUSH
    if (found >= 0) { /* the DAG: back from the uncovered cells at D, as gbnn_dag_search marks it */
        for (int64_t q = 0; q < tail; q++) {
            int64_t c = queue[q];
            if (state[c] == UNC && dist[c] == found) {
                mark[c] = 1;
                if (vec_push(&st, (int32_t)c) < 0) goto done;
            }
        }
        while (st.n > 0) {
            int64_t c = st.a[--st.n];
            int64_t y = (int32_t)c / (int32_t)w, x = c - y * w, dc = dist[c];
            unsigned mk = move_mask(m, x, y);
            for (int k = 0; k < 8; k++) {
                if (mk >> k & 1u) {
                    int64_t n = c + DY[k] * w + DX[k];
                    if (dist[n] == dc - 1 && !mark[n]) {
                        mark[n] = 1;
                        if (vec_push(&st, (int32_t)n) < 0) goto done;
                    }
                }
            }
        }
    }
    *D = found;
    status = 0;
done:
    *tail_ = tail;
    for (int64_t i = 0; i < nbk; i++) free(bk[i].a);
    free(bk); free(st.a); free(B.bd); free(B.fl);
    return status;
}

/* kernels.shortest_path_dag, first half of kernels.escape_dag: the breadth-first search from
 * (sx, sy) (A* past ASTAR_DEPTH: the same cells at the same depths) and the marking of the DAG
 * cells. dist (all -1), queue and mark (all 0) are flat
 * scratch of the map's size. On return queue[0..n) holds the n DAG cells (flat indices, in
 * queue order) with their depths still in dist; every other cell's dist is -1 again and its
 * mark 0 (gbnn_dag_fill restores the rest). info receives ymin, ymax, xmin, xmax, depth.
 * Returns n (0: no uncovered cell is reachable). */
static int64_t dag_search(const uint8_t *state, int64_t h, int64_t w, int64_t sx, int64_t sy,
                          int32_t *dist, int32_t *queue, uint8_t *mark, int64_t *info, int use_astar);

int64_t gbnn_dag_search(const uint8_t *state, int64_t h, int64_t w, int64_t sx, int64_t sy,
                        int32_t *dist, int32_t *queue, uint8_t *mark, int64_t *info) {
    return dag_search(state, h, w, sx, sy, dist, queue, mark, info, 1);
}

static int64_t dag_search(const uint8_t *state, int64_t h, int64_t w, int64_t sx, int64_t sy,
                          int32_t *dist, int32_t *queue, uint8_t *mark, int64_t *info, int use_astar) {
    Map mm = {(uint8_t *)state, h, w}, *m = &mm;
    int64_t s = sy * w + sx;
    dist[s] = 0;
    queue[0] = (int32_t)s;
    int64_t head = 0, tail = 1, depth = 0;
    int found = 0, astar = 0;
    while (head < tail && !found) {
        if (use_astar && depth >= ASTAR_DEPTH) { /* deep: on by A* (dag_astar), which marks the DAG */
            int64_t D;
            if (dag_astar(state, h, w, dist, queue, mark, head, &tail, depth, &D) < 0) {
                for (int64_t q = 0; q < tail; q++) { /* out of memory: again, breadth first */
                    dist[queue[q]] = -1;
                    mark[queue[q]] = 0;
                }
                return dag_search(state, h, w, sx, sy, dist, queue, mark, info, 0);
            }
            found = D >= 0;
            astar = 1;
            break;
        }
        int64_t layer_end = tail;
        while (head < layer_end) {
            int64_t c = queue[head++];
            int64_t y = (int32_t)c / (int32_t)w, x = c - y * w; /* 32-bit division: maps < 2^31 cells */
            unsigned mk = move_mask(m, x, y);
            for (int k = 0; k < 8; k++) {
                if (!(mk >> k & 1u)) continue;
                int64_t n = c + DY[k] * w + DX[k];
                if (dist[n] != -1) continue;
                dist[n] = (int32_t)(depth + 1);
                queue[tail++] = (int32_t)n;
                if (state[n] == UNC) found = 1;
            }
        }
        depth += 1;
    }
#ifdef GBNN_COUNT
    gbnn_cnt[4] += (double)tail;
#endif
    if (found && !astar) {
        for (int64_t q = head; q < tail; q++) {
            int64_t c = queue[q];
            if (state[c] == UNC) mark[c] = 1;
        }
        for (int64_t q = tail - 1; q >= 0; q--) {
            int64_t c = queue[q];
            if (mark[c] == 0) continue;
            int64_t y = (int32_t)c / (int32_t)w, x = c - y * w, dc = dist[c];
            unsigned mk = move_mask(m, x, y);
            for (int k = 0; k < 8; k++) {
                if (mk >> k & 1u) {
                    int64_t n = c + DY[k] * w + DX[k];
                    if (dist[n] == dc - 1) mark[n] = 1;
                }
            }
        }
    }
    int64_t cnt = 0, ymin = 0, ymax = 0, xmin = 0, xmax = 0, dmax = 0;
    for (int64_t q = 0; q < tail; q++) {
        int64_t c = queue[q];
        if (mark[c]) {
            int64_t y = (int32_t)c / (int32_t)w, x = c - y * w, d = dist[c];
            if (cnt == 0) {
                ymin = ymax = y;
                xmin = xmax = x;
                dmax = d;
            } else {
                ymin = y < ymin ? y : ymin;
                ymax = y > ymax ? y : ymax;
                xmin = x < xmin ? x : xmin;
                xmax = x > xmax ? x : xmax;
                dmax = d > dmax ? d : dmax;
            }
            queue[cnt++] = (int32_t)c; /* cnt <= q: a cell not yet read is never overwritten */
        } else {
            dist[c] = -1;
        }
    }
    info[0] = ymin;
    info[1] = ymax;
    info[2] = xmin;
    info[3] = xmax;
    info[4] = dmax;
    return cnt;
}

/* Second half of kernels.escape_dag: dag[(y - y0) * dw + x - x0] = depth of each of the n DAG
 * cells left in queue by gbnn_dag_search (dag is all -1 on entry); resets their dist and mark.
 * Writes the DAG's reach (Reach) for a landscape of radius r into reach[0 .. 4 (depth + 1)). */
void gbnn_dag_fill(int64_t w, const int32_t *queue, int64_t n, int32_t *dist, uint8_t *mark,
                   int32_t *dag, int64_t dw, int64_t y0, int64_t x0, int64_t *reach, int64_t depth,
                   int64_t r) {
    for (int64_t L = 0; L <= depth; L++) {
        reach[4 * L] = reach[4 * L + 2] = INT64_MAX / 4;
        reach[4 * L + 1] = reach[4 * L + 3] = -(INT64_MAX / 4);
    }
    for (int64_t q = 0; q < n; q++) {
        int64_t c = queue[q], y = c / w, x = c % w, L = dist[c], rL = r * L, *e = reach + 4 * L;
        dag[(y - y0) * dw + x - x0] = (int32_t)L;
        e[0] = y - rL < e[0] ? y - rL : e[0];
        e[1] = y + rL > e[1] ? y + rL : e[1];
        e[2] = x - rL < e[2] ? x - rL : e[2];
        e[3] = x + rL > e[3] ? x + rL : e[3];
        dist[c] = -1;
        mark[c] = 0;
    }
    for (int64_t L = depth - 1; L >= 0; L--) { /* over the layers L and deeper */
        int64_t *e = reach + 4 * L, *f = e + 4;
        e[0] = f[0] < e[0] ? f[0] : e[0];
        e[1] = f[1] > e[1] ? f[1] : e[1];
        e[2] = f[2] < e[2] ? f[2] : e[2];
        e[3] = f[3] > e[3] ? f[3] : e[3];
    }
}

/* kernels.path_turns: changes of heading along the cells i = first..last, stays skipped. */
int64_t gbnn_path_turns(const int32_t *px, const int32_t *py, int64_t first, int64_t last) {
    if (last - first + 1 < 3) return 0;
    int64_t turns = 0, pdx = 0, pdy = 0;
    int have = 0;
    for (int64_t i = first + 1; i <= last; i++) {
        int64_t dx = (int64_t)px[i] - px[i - 1], dy = (int64_t)py[i] - py[i - 1];
        if (dx == 0 && dy == 0) continue;
        if (have && (dx != pdx || dy != pdy)) turns += 1;
        pdx = dx;
        pdy = dy;
        have = 1;
    }
    return turns;
}
