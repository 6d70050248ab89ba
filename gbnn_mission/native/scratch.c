/* Temporary buffers of the kernels (tmp_alloc / tmp_free), kept for reuse while a gbnn_run call
 * (driver.c) plans: its escapes allocate and free their windows, DAGs and replay buffers thousands
 * of times, and malloc gives a freed block back to the system whenever the top of the heap is
 * free, so that the next escape's buffers were faulted in page by page again (measured on the
 * 2 km survey: 6,300 page faults a plan, against 1,600 when numpy's arrays held the heap between
 * the calls of the Python loop). Between gbnn_scratch_begin and gbnn_scratch_end a freed block is
 * kept (up to KEEP blocks per thread) and handed out again for a request it can hold; outside, the
 * two are malloc and free. Per thread, since the kernels run without the GIL. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "gbnn.h"

#define KEEP 16

typedef struct {
    size_t size;     /* bytes after the header */
    size_t pad;      /* (the block stays 16-byte aligned) */
} Header;

static _Thread_local struct {
    int on;
    int n;
    Header *kept[KEEP];
} cache;

void *tmp_alloc(size_t bytes) {
    if (cache.on) { /* the smallest kept block that holds it */
        int best = -1;
        for (int i = 0; i < cache.n; i++)
            if (cache.kept[i]->size >= bytes && (best < 0 || cache.kept[i]->size < cache.kept[best]->size))
                best = i;
        if (best >= 0) {
            Header *h = cache.kept[best];
            cache.kept[best] = cache.kept[--cache.n];
            return h + 1;
        }
    }
    /* a new block has room to spare while blocks are kept: the next window is often a little
     * bigger than the last */
    size_t size = cache.on ? bytes + bytes / 2 : bytes;
    Header *h = malloc(sizeof(Header) + (size > 0 ? size : 1));
    if (!h) return NULL;
    h->size = size;
    return h + 1;
}

void *tmp_calloc(size_t count, size_t size) {
    size_t bytes = count * size;
    void *p = tmp_alloc(bytes);
    if (p) memset(p, 0, bytes);
    return p;
}

void tmp_free(void *p) {
    if (!p) return;
    Header *h = (Header *)p - 1;
    if (cache.on && cache.n < KEEP) {
        cache.kept[cache.n++] = h;
        return;
    }
    if (cache.on) { /* full: keep the bigger of it and the smallest kept block */
        int small = 0;
        for (int i = 1; i < cache.n; i++)
            if (cache.kept[i]->size < cache.kept[small]->size) small = i;
        if (cache.kept[small]->size < h->size) {
            Header *out = cache.kept[small];
            cache.kept[small] = h;
            h = out;
        }
    }
    free(h);
}

void gbnn_scratch_begin(void) { cache.on = 1; }

void gbnn_scratch_end(void) {
    cache.on = 0;
    while (cache.n > 0) free(cache.kept[--cache.n]);
}
