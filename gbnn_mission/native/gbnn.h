/* Shared declarations of the compiled kernels (the C files of gbnn_mission/native). */
#ifndef GBNN_H
#define GBNN_H

#include <stddef.h>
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

/* scratch.c: the kernels' temporary buffers (malloc, calloc and free, or blocks kept for reuse
 * between gbnn_scratch_begin and gbnn_scratch_end, which gbnn_run calls). */
void *tmp_alloc(size_t bytes);
void *tmp_calloc(size_t count, size_t size);
void tmp_free(void *p);
void gbnn_scratch_begin(void);
void gbnn_scratch_end(void);

#endif
