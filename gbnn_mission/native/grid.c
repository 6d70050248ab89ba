/* Reachability on the grid (gbnn_mission/grid/moves.py reachable_mask): the 4-connected component
 * of a passable start cell, which is the set reachable by the planner's moves (a diagonal needs
 * both cells beside it passable). passable and seen are [y * w + x] (bool as uint8). */
#include <stdint.h>
#include <stdlib.h>

/* Marks the component of (sx, sy) in seen (all 0 on entry); returns its size, or -1 when out of
 * memory. The start must be passable and on the map (the caller checks). */
int64_t gbnn_flood4(const uint8_t *passable, int64_t h, int64_t w, int64_t sx, int64_t sy,
                    uint8_t *seen) {
    int64_t n = h * w;
    int32_t *stack = malloc(sizeof(int32_t) * (n > 0 ? n : 1));
    if (!stack) return -1;
    int64_t top = 0, count = 1, s = sy * w + sx;
    seen[s] = 1;
    stack[top++] = (int32_t)s;
    while (top > 0) {
        int64_t i = stack[--top], x = i % w;
        int64_t nb[4] = {i - 1, i + 1, i - w, i + w};
        int ok[4] = {x > 0, x < w - 1, i >= w, i < n - w};
        for (int k = 0; k < 4; k++) {
            int64_t j = nb[k];
            if (ok[k] && passable[j] && !seen[j]) {
                seen[j] = 1;
                stack[top++] = (int32_t)j;
                count++;
            }
        }
    }
    free(stack);
    return count;
}
