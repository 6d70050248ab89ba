/* The fast planner's loop in C: planner/fast.py FastGBNNPlanner._advance_inner and its escape
 * (_escape_moves, _escape_dag, _bounded_moves, _replay, _close_escape), statement for statement,
 * calling the kernels of kernels.c as the Python loop calls them through ctypes. On the 2 km
 * survey the Python loop made about 1,800 kernel calls, each with 20-35 arguments to convert
 * (11 us for the sweep's), and its own bookkeeping per escape: about 10% of the planner's time.
 *
 * gbnn_run plans from a state with no escape open and no freed cell (fast.py calls it from run()
 * only then) until coverage is done, or, with no escape open, `soft` moves are made (a progress
 * report) or the deadlock records are full; it returns to Python before an escape that might not
 * fit in the path buffers or the log (GROW: Python grows them and calls again; the sweep at a
 * deadlock makes no move, so it finds the same deadlock again). Deadlock records: 8 int64 each
 * (cell x, cell y, step, kind, steps, overlap steps, turns, bounds), kind 0 landscape, 1 geodesic;
 * bounds: how its escape on bounds of the landscape ended (gbnn_escape_certified's status; -1: it
 * had none), which fast.py keeps in bound_statuses. secs (7 doubles) gets the seconds spent in
 * the sweeps, the DAG searches, the escapes on bounds, the landscape replays and the escapes on
 * the landscape added to it, and two counts: the capped escapes' moves decided by bounds, and
 * their windows replayed after the bounds did not decide.
 *
 * One departure from the Python loop, which makes the same moves: an escape past the work budget
 * (capped windows that follow the vehicle) takes each window that starts within bound_shape[6]
 * moves of the DAG's end on bounds of its landscape (kernels.c gbnn_escape_capped) when
 * S->bounds_ok has bit 2, and replays the window only if they do not decide a move (the moves
 * are the window's landscape's: the Python loop replays every window). Its record's bounds stay
 * -1. */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdlib.h>
#include <time.h>

#include "gbnn.h"

/* secs[]: where gbnn_run's time went, for bench/planner_time.py (a clock read per kernel call) */
enum { T_SWEEP = 0, T_DAG = 1, T_BOUNDS = 2, T_REPLAY = 3, T_ESCAPE = 4 };

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

enum { LIMIT = 0, DONE = 1, DEADLOCK = 2, ADJACENT = 3, STUCK = 4, EDGE = 5, FRONTIER = 6,
       UNCERTAIN = 7, WINDOW = 8 };
/* gbnn_run's own statuses (besides DONE and LIMIT) */
enum { RUN_FULL = 10, RUN_GROW = 11, RUN_NO_PATH = 12, RUN_STUCK = 13, RUN_MEMORY = -1 };

/* The planner's settings (fast.py's constants and its per-planner tables), as gbnn_run takes them. */
typedef struct {
    int64_t advance, use_templates, ntmpl, lane_cov, ext_cells, r, nw;
    int64_t bounds_ok;                               /* 1: bounds; 3: and capped windows on bounds */
    int64_t margin, history, cap_margin, cap_history; /* fast.MARGIN, HISTORY, CAP_MARGIN, CAP_HISTORY */
    int64_t bound_margin, bound_history;             /* fast.BOUND_MARGIN, BOUND_HISTORY */
    double bound_slope, bound_gain, budget, beta, E;  /* fast.BOUND_SLOPE, BOUND_GAIN, budget */
} Settings;

/* fast.py _box: the window of cells within m of (x, y), clipped to the map. */
static void box_of(int64_t y, int64_t x, int64_t m, int64_t h, int64_t w, int64_t *b) {
    b[0] = y - m > 0 ? y - m : 0;
    b[1] = y + m + 1 < h ? y + m + 1 : h;
    b[2] = x - m > 0 ? x - m : 0;
    b[3] = x + m + 1 < w ? x + m + 1 : w;
}

typedef struct {
    int32_t *dag;
    int64_t dh, dw, dy0, dx0, depth, *reach;
    int64_t margin, history, inner, bounded, sx, sy, start_step;
    int64_t capped_bounds;     /* a capped escape on bounds of its windows (gbnn_escape_capped) */
    double *x, *ival;          /* the landscape window (NULL: none replayed yet) */
    int64_t ly0, lx0, hh, ww, bounds[4];
} Win;

static void win_free(Win *v) {
    free(v->dag); free(v->reach); free(v->x); free(v->ival);
    v->dag = NULL; v->reach = NULL; v->x = NULL; v->ival = NULL;
}

/* fast.py _replay: the landscape on the window around (px_, py_) that v asks for, with `extra`
 * moves more of history; only the cells the escape can read (gbnn_replay_escape). */
static int64_t win_replay(Win *v, int64_t px_, int64_t py_, int64_t extra, uint8_t *state, int64_t h,
                          int64_t w, const int64_t *regs, const int32_t *log, int64_t log_cap,
                          const int64_t *ox, const int64_t *oy, const double *ow, const Settings *S) {
    int64_t b[4];
    box_of(py_, px_, v->margin, h, w, b);
    int64_t x0 = regs[0], y0 = regs[1];
    int64_t d = v->dag[(y0 - v->dy0) * v->dw + x0 - v->dx0];
    int64_t hh = b[1] - b[0], ww = b[3] - b[2], r = S->r;
    free(v->x);
    free(v->ival);
    v->x = malloc(sizeof(double) * (hh + 2 * r) * (ww + 2 * r));
    v->ival = malloc(sizeof(double) * (hh * ww > 0 ? hh * ww : 1));
    if (!v->x || !v->ival) return RUN_MEMORY;
    int64_t e = gbnn_replay_escape(state, h, w, log, log_cap, regs[6], b[0], b[1], b[2], b[3], regs[5],
                                   v->history + extra, r, ox, oy, ow, S->nw, S->beta, S->E, v->x, v->ival,
                                   v->reach, v->depth, d);
    if (e < 0) return RUN_MEMORY;
    int64_t k = v->inner; /* capped windows: replay again before the vehicle nears an inner edge */
    v->bounds[0] = b[0] == 0 ? 0 : k;
    v->bounds[1] = b[1] == h ? hh : hh - k;
    v->bounds[2] = b[2] == 0 ? 0 : k;
    v->bounds[3] = b[3] == w ? ww : ww - k;
    v->ly0 = b[0];
    v->lx0 = b[2];
    v->hh = hh;
    v->ww = ww;
    return 0;
}

int64_t gbnn_run(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const Settings *S,
                 const int64_t *tmpl, const double *cy, const double *turn, const int64_t *ox,
                 const int64_t *oy, const double *ow, const double *bound_shape, int32_t *px, int32_t *py,
                 uint8_t *kinds, uint8_t *overlaps, int64_t cap, int32_t *log, int64_t log_cap,
                 int64_t soft, const uint8_t *sweep_ok, int32_t *dist, int32_t *queue, uint8_t *mark,
                 int64_t *dead, int64_t dead_cap, int64_t *ndead, int64_t *where, double *secs) {
    int64_t nd = 0, status = LIMIT;
    *ndead = 0;
    for (;;) {
        if (regs[7] <= 0) { status = DONE; break; }
        if (regs[5] >= soft || regs[5] + 2 > cap) { status = LIMIT; break; }
        int64_t n_max = soft < cap - 2 ? soft : cap - 2;
        double t0 = now_s();
        int64_t st = gbnn_sweep(state, h, w, regs, S->advance, S->use_templates, 0, tmpl, S->ntmpl, cy,
                                NULL, NULL, 0, px, py, kinds, overlaps, log, log_cap, n_max, sweep_ok,
                                S->lane_cov, S->ext_cells);
        double t1 = now_s();
        secs[T_SWEEP] += t1 - t0;
        if (st == DONE) { status = DONE; break; }
        if (st != DEADLOCK) { status = st == LIMIT && regs[6] >= log_cap ? RUN_GROW : st; break; }
        if (nd >= dead_cap) { status = RUN_FULL; break; }
        /* the escape (fast.py _escape_moves), from its DAG (_escape_dag) */
        int64_t cx = regs[0], cyy = regs[1], n0 = regs[5];
        int64_t info[5] = {0};
        int64_t cells = gbnn_dag_search(state, h, w, cx, cyy, dist, queue, mark, info);
        if (cells == 0) { where[0] = cx; where[1] = cyy; status = RUN_NO_PATH; break; }
        Win v = {0};
        v.dy0 = info[0];
        v.dx0 = info[2];
        v.dh = info[1] - info[0] + 1;
        v.dw = info[3] - info[2] + 1;
        v.depth = info[4];
        v.dag = malloc(sizeof(int32_t) * v.dh * v.dw);
        v.reach = malloc(sizeof(int64_t) * 4 * (v.depth + 1));
        if (!v.dag || !v.reach) { win_free(&v); status = RUN_MEMORY; break; }
        for (int64_t q = 0; q < v.dh * v.dw; q++) v.dag[q] = -1;
        gbnn_dag_fill(w, queue, cells, dist, mark, v.dag, v.dw, v.dy0, v.dx0, v.reach, v.depth, S->r);
        t0 = now_s();
        secs[T_DAG] += t0 - t1;
        if (n0 + v.depth + 2 > cap || regs[6] + 8 > log_cap) {
            /* the escape's moves (at most its depth) might not fit: Python grows the buffers and
             * calls again, and the sweep finds this deadlock again */
            win_free(&v);
            status = RUN_GROW;
            break;
        }
        v.margin = v.depth + S->margin;
        v.history = 5 * v.depth / 2 + S->history;
        v.sx = cx;
        v.sy = cyy;
        v.start_step = n0;
        int64_t lb[4];
        box_of(cyy, cx, v.margin, h, w, lb);
        double area = (double)((lb[1] - lb[0]) * (lb[3] - lb[2]));
        int64_t steps = v.history < n0 + 1 ? v.history : n0 + 1;
        if (area * (double)(steps + v.depth) > S->budget) {
            v.margin = S->cap_margin;
            v.history = S->cap_history;
            v.inner = S->cap_margin / 3;
            v.capped_bounds = (S->bounds_ok & 2) != 0;
        } else if (S->bounds_ok) {
            int64_t bb[4];
            box_of(cyy, cx, v.depth + S->bound_margin, h, w, bb);
            int64_t bhist = (int64_t)(S->bound_slope * (double)v.depth) + S->bound_history;
            double barea = (double)((bb[1] - bb[0]) * (bb[3] - bb[2]));
            int64_t bh = bhist < n0 + 1 ? bhist : n0 + 1;
            if (2 * barea * (double)(bh + v.depth) * S->bound_gain < area * (double)(steps + v.depth))
                v.bounded = 1;
        }
        int64_t esteps = 0, eover = 0, geodesic = 0, est = LIMIT, bst = -1;
        int64_t seg[6], seg_x = 0, seg_y = 0, seg_t = 0, seg_open = 0, seg_try = 0; /* the capped window */
        for (;;) {
            int64_t o2[2] = {0, 0};
            /* a capped window taken near the frontier: on bounds of its landscape first */
            if (v.capped_bounds && v.x == NULL && !seg_open)
                seg_try = v.depth - v.dag[(regs[1] - v.dy0) * v.dw + regs[0] - v.dx0] <= (int64_t)bound_shape[6];
            if (v.capped_bounds && v.x == NULL && seg_try) {
                if (!seg_open) { /* the window gbnn_escape would replay here (win_replay) */
                    box_of(regs[1], regs[0], v.margin, h, w, seg);
                    seg[4] = regs[5] - v.history > -1 ? regs[5] - v.history : -1;
                    seg[5] = v.inner;
                    seg_x = regs[0];
                    seg_y = regs[1];
                    seg_t = regs[5];
                    seg_open = 1;
                }
                est = gbnn_escape_capped(state, h, w, regs, v.dag, v.dh, v.dw, v.dy0, v.dx0, v.depth, S->r, ox,
                                         oy, ow, S->nw, S->beta, S->E, turn, px, py, kinds, overlaps, log,
                                         log_cap, cap - 2, sweep_ok, bound_shape, o2, v.reach, seg);
                t1 = now_s();
                secs[T_BOUNDS] += t1 - t0;
                t0 = t1;
                if (est < 0) break;
                esteps += o2[0];
                eover += o2[0] - (est == FRONTIER);
                geodesic |= o2[1] > 0;
                secs[5] += (double)o2[0];
                if (est == WINDOW) { seg_open = 0; continue; }
                if (est != UNCERTAIN) break;
                /* the bounds do not decide: the window's landscape, as gbnn_escape has it now */
                secs[6] += 1.0;
                int64_t e = win_replay(&v, seg_x, seg_y, regs[5] - seg_t, state, h, w, regs, log, log_cap,
                                       ox, oy, ow, S);
                t1 = now_s();
                secs[T_REPLAY] += t1 - t0;
                t0 = t1;
                if (e < 0) { est = e; break; }
            }
            if (v.bounded) { /* _bounded_moves */
                est = gbnn_escape_certified(state, h, w, regs, v.dag, v.dh, v.dw, v.dy0, v.dx0, v.depth, S->r,
                                            ox, oy, ow, S->nw, S->beta, S->E, turn, px, py, kinds, overlaps,
                                            log, log_cap, cap - 2, sweep_ok, bound_shape, o2, v.reach);
                t1 = now_s();
                secs[T_BOUNDS] += t1 - t0;
                t0 = t1;
                if (est < 0) break;
                bst = est;
                esteps += o2[0];
                eover += o2[0] - (est == FRONTIER);
                geodesic |= o2[1] > 0;
                if (est != UNCERTAIN) break;
                v.bounded = 0;
                int64_t e = win_replay(&v, v.sx, v.sy, regs[5] - v.start_step, state, h, w, regs, log, log_cap,
                                       ox, oy, ow, S);
                t1 = now_s();
                secs[T_REPLAY] += t1 - t0;
                t0 = t1;
                if (e < 0) { est = e; break; }
                continue;
            }
            if (v.x == NULL) {
                int64_t e = win_replay(&v, regs[0], regs[1], 0, state, h, w, regs, log, log_cap, ox, oy, ow, S);
                t1 = now_s();
                secs[T_REPLAY] += t1 - t0;
                t0 = t1;
                if (e < 0) { est = e; break; }
            }
            est = gbnn_escape(state, h, w, regs, v.dag, v.dh, v.dw, v.dy0, v.dx0, v.x, v.ival, v.hh, v.ww,
                              v.ly0, v.lx0, v.bounds, S->r, ox, oy, ow, S->nw, S->beta, S->E, turn, px, py,
                              kinds, overlaps, log, log_cap, cap - 2, sweep_ok, o2, v.reach, v.depth);
            t1 = now_s();
            secs[T_ESCAPE] += t1 - t0;
            t0 = t1;
            if (est < 0) break;
            esteps += o2[0];
            eover += o2[0] - (est == FRONTIER);
            geodesic |= o2[1] > 0;
            if (est != EDGE) break;
            free(v.x); /* the vehicle nears the window's edge: replay one around it */
            v.x = NULL;
            seg_open = 0;
        }
        win_free(&v);
        if (est < 0) { status = RUN_MEMORY; break; }
        if (est == STUCK) { where[0] = cx; where[1] = cyy; where[2] = regs[0]; where[3] = regs[1]; status = RUN_STUCK; break; }
        if (est != FRONTIER && est != ADJACENT) {
            /* (LIMIT: the buffers were checked above, so never) */
            where[0] = cx; where[1] = cyy; where[2] = regs[0]; where[3] = regs[1];
            status = RUN_STUCK;
            break;
        }
        /* _close_escape (an ADJACENT escape is closed by the next sweep in fast.py, before it
         * moves: the same record) */
        int64_t n = regs[5], si = n0;
        int64_t *rec = dead + 8 * nd++;
        rec[0] = cx;
        rec[1] = cyy;
        rec[2] = n0;
        rec[3] = geodesic;
        rec[4] = esteps;
        rec[5] = eover;
        rec[6] = n - si >= 1 ? gbnn_path_turns(px, py, si - 1 > 0 ? si - 1 : 0, n) : 0;
        rec[7] = bst;
    }
    *ndead = nd;
    return status;
}
