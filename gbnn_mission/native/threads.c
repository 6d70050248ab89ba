/* Helper threads for the landscape window's update (kernels.c window_step): a big window's rows
 * are cut into CHUNKS chunks per update, which the calling thread and the helpers claim one at a
 * time. Each cell is computed once, by whichever thread claims its rows, with the same arithmetic:
 * the activities are the same bits with any number of threads.
 *
 * A claim is a compare-and-swap on one ticket (update number * 1024 + next chunk), so a helper
 * can never work on an update that is over. The caller claims chunks too and waits only for
 * chunks a helper has started: when the machine is busy and a helper is not running, the caller
 * does the whole update alone. Helpers spin while updates come (a window's updates follow each
 * other within microseconds) and sleep on a condition variable after SPIN idle rounds. */
#define _GNU_SOURCE
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdint.h>

#include "gbnn.h"

#define CHUNKS 16
#define MAX_HELPERS 7
#define SPIN 20000

static struct {
    int64_t threads;                 /* wanted: the caller + helpers */
    int64_t started;                 /* helpers running */
    pthread_t tid[MAX_HELPERS];
    pthread_mutex_t mu;
    pthread_cond_t cv;
    atomic_llong ticket;             /* update number * 1024 + next unclaimed chunk */
    atomic_llong done;               /* chunks finished in the current update */
    atomic_int awake;                /* helpers should spin (an update may come soon) */
    const StepJob *job;              /* the current update (written before the ticket) */
} pool = {1, 0, {0}, PTHREAD_MUTEX_INITIALIZER, PTHREAD_COND_INITIALIZER, CHUNKS, 0, 0, 0};
/* (the ticket starts as update 0 with every chunk claimed: there is nothing to claim yet) */

static inline void relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

/* Claim the next chunk of the current update: its index, or -1 when none is left. */
static int64_t claim(long long *ticket_seen) {
    long long t = atomic_load_explicit(&pool.ticket, memory_order_acquire);
    while ((t & 1023) < CHUNKS) {
        if (atomic_compare_exchange_weak_explicit(&pool.ticket, &t, t + 1, memory_order_acq_rel,
                                                  memory_order_acquire)) {
            *ticket_seen = t;
            return t & 1023;
        }
    }
    *ticket_seen = t;
    return -1;
}

static void *helper(void *arg) {
    (void)arg;
    int64_t idle = 0;
    for (;;) {
        long long t;
        int64_t c = claim(&t);
        if (c >= 0) {
            gbnn_step_chunk(pool.job, c, CHUNKS);
            atomic_fetch_add_explicit(&pool.done, 1, memory_order_release);
            idle = 0;
            continue;
        }
        if (++idle < SPIN && atomic_load_explicit(&pool.awake, memory_order_relaxed)) {
            relax();
            continue;
        }
        pthread_mutex_lock(&pool.mu);
        while (!atomic_load(&pool.awake)) pthread_cond_wait(&pool.cv, &pool.mu);
        pthread_mutex_unlock(&pool.mu);
        idle = 0;
    }
    return NULL;
}

/* After fork the child has no helpers (only the forking thread survives): start them again. */
static void after_fork_in_child(void) {
    pool.started = 0;
    pthread_mutex_init(&pool.mu, NULL);
    pthread_cond_init(&pool.cv, NULL);
    atomic_store(&pool.awake, 0);
}

static pthread_once_t fork_once = PTHREAD_ONCE_INIT;
static void register_fork(void) { pthread_atfork(NULL, NULL, after_fork_in_child); }

/* Set how many threads update a big window (1..MAX_HELPERS + 1; values out of range are
 * clamped); returns the number set. Helpers are started at the first update that uses them. */
int64_t gbnn_set_threads(int64_t n) {
    pool.threads = n < 1 ? 1 : (n > MAX_HELPERS + 1 ? MAX_HELPERS + 1 : n);
    return pool.threads;
}

int64_t gbnn_pool_size(void) { return pool.threads; }

static void ensure_helpers(void) {
    pthread_once(&fork_once, register_fork);
    while (pool.started < pool.threads - 1) {
        if (pthread_create(&pool.tid[pool.started], NULL, helper, NULL) != 0) {
            pool.threads = pool.started + 1; /* no more threads: go on with those there are */
            return;
        }
        pthread_detach(pool.tid[pool.started]);
        pool.started++;
    }
}

/* Wake the helpers: updates are coming. gbnn_pool_sleep lets them sleep again. */
static void wake(void) {
    if (!atomic_load(&pool.awake)) {
        pthread_mutex_lock(&pool.mu);
        atomic_store(&pool.awake, 1);
        pthread_cond_broadcast(&pool.cv);
        pthread_mutex_unlock(&pool.mu);
    }
}

/* Called at the end of a replay or an escape: helpers go to sleep after their spin. */
void gbnn_pool_sleep(void) { atomic_store(&pool.awake, 0); }

void gbnn_pool_step(const StepJob *job) {
    ensure_helpers();
    wake();
    long long t = atomic_load(&pool.ticket);
    long long next = ((t >> 10) + 1) << 10;
    pool.job = job;
    atomic_store_explicit(&pool.done, 0, memory_order_relaxed);
    atomic_store_explicit(&pool.ticket, next, memory_order_release); /* publishes job and done */
    int64_t mine = 0;
    for (;;) {
        long long seen;
        int64_t c = claim(&seen);
        if (c < 0) break;
        gbnn_step_chunk(job, c, CHUNKS);
        mine++;
    }
    while (atomic_load_explicit(&pool.done, memory_order_acquire) + mine < CHUNKS) relax();
}
