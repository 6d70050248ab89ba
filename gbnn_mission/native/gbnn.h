/* Shared declarations of the compiled kernels (the C files of gbnn_mission/native). */
#ifndef GBNN_H
#define GBNN_H

#include <stdint.h>

/* Bumped whenever a function's signature changes: the loader refuses a library built from other
 * sources (gbnn_mission/native/__init__.py ABI). */
#define GBNN_ABI 5

long long gbnn_abi(void);

/* The network of the landscape window (kernels.c): weight radius r, nw weights (ox, oy, ow), beta. */
typedef struct {
    int64_t r, nw;
    const int64_t *ox, *oy;
    const double *ow;
    double beta;
} Net;

/* One network update of a window, to be shared among threads (threads.c): the interior rows
 * i0..i1-1 and columns j0..j1-1 of a window of hh x ww cells (row stride ww + 2r). */
typedef struct {
    const double *xp;
    double *out, *outp;
    const double *ival;
    int64_t hh, ww, i0, i1, j0, j1;
    const Net *net;
} StepJob;

/* Windows of at least this many cells are updated by the pool's threads together. */
#define GBNN_PARALLEL_CELLS 6000

/* kernels.c: update the rows of chunk c of `chunks` of the job's window. */
void gbnn_step_chunk(const StepJob *job, int64_t c, int64_t chunks);
/* threads.c: the number of threads that update a window (1: the caller alone). */
int64_t gbnn_pool_size(void);
/* threads.c: one update of the job's window by the caller and the helper threads. */
void gbnn_pool_step(const StepJob *job);
/* threads.c: no more updates for now (the end of a replay or an escape): helpers may sleep. */
void gbnn_pool_sleep(void);

/* kernels.c: the kernels that planner/ckernels.py calls, and driver.c's loop calls too. */
int64_t gbnn_sweep(uint8_t *state, int64_t h, int64_t w, int64_t *regs, int64_t advance,
                   int64_t use_templates, int64_t escape_open, const int64_t *tmpl, int64_t ntmpl,
                   const double *cy, const int64_t *fresh_idx, const double *fresh_act, int64_t nfresh,
                   int32_t *px, int32_t *py, uint8_t *kinds, uint8_t *overlaps, int32_t *log,
                   int64_t log_cap, int64_t n_max, const uint8_t *sweep_ok, int64_t lane_cov,
                   int64_t ext_cells);
int64_t gbnn_replay_escape(const uint8_t *state, int64_t h, int64_t w, const int32_t *log,
                           int64_t log_cap, int64_t nlog, int64_t y0, int64_t y1, int64_t x0,
                           int64_t x1, int64_t t, int64_t history, int64_t r, const int64_t *ox,
                           const int64_t *oy, const double *ow, int64_t nw, double beta, double E,
                           double *x_out, double *ival_out, const int64_t *reach, int64_t depth,
                           int64_t d);
int64_t gbnn_escape(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                    int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, double *x, const double *ival,
                    int64_t hh, int64_t ww, int64_t ly0, int64_t lx0, const int64_t *bounds, int64_t r,
                    const int64_t *ox, const int64_t *oy, const double *ow, int64_t nw, double beta,
                    double E, const double *turn, int32_t *px, int32_t *py, uint8_t *kinds,
                    uint8_t *overlaps, int32_t *log, int64_t log_cap, int64_t n_max,
                    const uint8_t *sweep_ok, int64_t *out2, const int64_t *reach, int64_t depth);
int64_t gbnn_escape_certified(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                              int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, int64_t depth,
                              int64_t r, const int64_t *ox, const int64_t *oy, const double *ow,
                              int64_t nw, double beta, double E, const double *turn, int32_t *px,
                              int32_t *py, uint8_t *kinds, uint8_t *overlaps, int32_t *log,
                              int64_t log_cap, int64_t n_max, const uint8_t *sweep_ok,
                              const double *shape, int64_t *out2, const int64_t *reach);
int64_t gbnn_escape_capped(uint8_t *state, int64_t h, int64_t w, int64_t *regs, const int32_t *dag,
                           int64_t dh, int64_t dw, int64_t dy0, int64_t dx0, int64_t depth, int64_t r,
                           const int64_t *ox, const int64_t *oy, const double *ow, int64_t nw, double beta,
                           double E, const double *turn, int32_t *px, int32_t *py, uint8_t *kinds,
                           uint8_t *overlaps, int32_t *log, int64_t log_cap, int64_t n_max,
                           const uint8_t *sweep_ok, const double *shape, int64_t *out2,
                           const int64_t *reach, const int64_t *seg);
int64_t gbnn_dag_search(const uint8_t *state, int64_t h, int64_t w, int64_t sx, int64_t sy,
                        int32_t *dist, int32_t *queue, uint8_t *mark, int64_t *info);
void gbnn_dag_fill(int64_t w, const int32_t *queue, int64_t n, int32_t *dist, uint8_t *mark,
                   int32_t *dag, int64_t dw, int64_t y0, int64_t x0, int64_t *reach, int64_t depth,
                   int64_t r);
int64_t gbnn_path_turns(const int32_t *px, const int32_t *py, int64_t first, int64_t last);

#endif
