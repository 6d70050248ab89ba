/* Line of sight on the grid and string pulling of cell paths (gbnn_mission/path/transit.py, the
 * numba version, documents both; the same statements here, called through ctypes). passable is
 * [y * w + x] (bool as uint8). */
#include <math.h>
#include <stdint.h>

#define EPS 1e-9

/* transit.in_sight: the leg between the centres of (ax, ay) and (bx, by) touches only passable
 * cells (closed squares). */
int64_t gbnn_in_sight(const uint8_t *passable, int64_t h, int64_t w, int64_t ax, int64_t ay,
                      int64_t bx, int64_t by) {
    double x0 = ax + 0.5, y0 = ay + 0.5, x1 = bx + 0.5, y1 = by + 0.5;
    if (x0 > x1) {
        double t = x0; x0 = x1; x1 = t;
        t = y0; y0 = y1; y1 = t;
    }
    int64_t i_lo = x0 == x1 ? (int64_t)floor(x0 + EPS) : (int64_t)ceil(x0 - EPS) - 1;
    int64_t i_hi = (int64_t)floor(x1 + EPS);
    for (int64_t i = i_lo; i <= i_hi; i++) {
        double ya, yb;
        if (x0 == x1) {
            ya = y0;
            yb = y1;
            if (i < floor(x0 - EPS) || i > floor(x0 + EPS)) continue;
        } else {
            double s0 = (double)i > x0 ? (double)i : x0;
            double s1 = (double)(i + 1) < x1 ? (double)(i + 1) : x1;
            if (s0 > s1 + EPS) continue;
            ya = y0 + (s0 - x0) * (y1 - y0) / (x1 - x0);
            yb = y0 + (s1 - x0) * (y1 - y0) / (x1 - x0);
        }
        double lo = ya < yb ? ya : yb, hi = ya > yb ? ya : yb;
        int64_t j_hi = (int64_t)floor(hi + EPS) + 1;
        for (int64_t j = (int64_t)ceil(lo - EPS) - 1; j < j_hi; j++)
            if (i < 0 || j < 0 || i >= w || j >= h || !passable[j * w + i]) return 0;
    }
    return 1;
}

/* transit.pull: indices of the taut path's vertices into keep (room for n); returns how many. */
int64_t gbnn_pull(const uint8_t *passable, int64_t h, int64_t w, const int64_t *xs,
                  const int64_t *ys, int64_t n, int64_t *keep) {
    keep[0] = 0;
    int64_t m = 1, a = 0;
    while (a < n - 1) {
        int64_t b = a + 1;
        while (b + 1 < n && gbnn_in_sight(passable, h, w, xs[a], ys[a], xs[b + 1], ys[b + 1])) b += 1;
        keep[m++] = b;
        a = b;
    }
    return m;
}
