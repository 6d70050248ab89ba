"""Dividing the cells left to sweep among N vehicles: an order of the cells, cut into N runs.

Two orders, and one partition that is no order (docs/fleet.md, Three ways to divide, compares them):

- **strips** (:func:`lane_order`): lane by lane across the survey (grid x, the lane-perpendicular
  axis, then along the lane). A run of it is a band of whole lanes, with at most one lane shared
  at each cut (split at one point along it): parts are contiguous bands along the lane
  direction, which GBNN's lanes sweep with the fewest turns.
- **tour** (:func:`tour_order`): the order in which one vehicle's GBNN plan first covers the
  cells. A run of it is a stretch of that single-vehicle tour (tour splitting, as Frederickson,
  Hecht and Kim's k-TSP heuristic cuts one tour into k).
- **darp** (:func:`weighted_voronoi`): DARP-like (Kapoutsis et al. 2017, without its
  connectivity term): each cell goes to the seed nearest it along the water (geodesic, 4-connected),
  each seed's distance scaled by a weight; the weights are adjusted until the parts' durations
  agree. Seeds are spread by farthest-point sampling (:func:`spread_seeds`). A part may come out
  in pieces (GBNN then transits between them).

The cut sizes (or weights) are balanced by estimated duration, not by cells (:func:`rebalance`,
:func:`reweight`): a part far from the launch point, or with more turns, gets fewer cells.
"""

from __future__ import annotations

import numpy as np

from gbnn_mission.errors import ParameterError

#: The orders :func:`order_cells` knows.
METHODS = ("strips", "tour", "darp")


def lane_order(todo: np.ndarray) -> np.ndarray:
    """(M, 2) cells (x, y) of mask ``todo`` [y, x], lane by lane: by x, then by y."""
    xs, ys = np.nonzero(todo.T)  # x-major
    return np.column_stack([xs, ys]).astype(np.int64)


def tour_order(path: np.ndarray, todo: np.ndarray) -> np.ndarray:
    """(M, 2) cells of ``todo`` in the order the cell path ``path`` first visits them; cells it
    never visits follow in lane order."""
    p = np.asarray(path, np.int64).reshape(-1, 2)
    h, w = todo.shape
    keys = p[:, 1] * w + p[:, 0]
    _, first = np.unique(keys, return_index=True)
    seen = p[np.sort(first)]
    seen = seen[todo[seen[:, 1], seen[:, 0]]]
    rest = np.zeros_like(todo)
    rest[todo] = True
    rest[seen[:, 1], seen[:, 0]] = False
    return np.vstack([seen, lane_order(rest)]).astype(np.int64)


def split_order(order: np.ndarray, counts, shape) -> list[np.ndarray]:
    """Masks [y, x] of consecutive runs of ``order`` of ``counts`` cells each (their sum must be
    ``len(order)``)."""
    counts = [int(c) for c in counts]
    if sum(counts) != len(order) or min(counts, default=0) < 0:
        raise ParameterError(f"cut sizes {counts} do not add up to the {len(order)} cells to divide")
    out, at = [], 0
    for c in counts:
        m = np.zeros(shape, dtype=bool)
        run = order[at:at + c]
        m[run[:, 1], run[:, 0]] = True
        out.append(m)
        at += c
    return out


def even_counts(total: int, n: int) -> list[int]:
    """``total`` cells in ``n`` runs as even as can be."""
    q, r = divmod(int(total), int(n))
    return [q + (1 if k < r else 0) for k in range(n)]


def rebalance(counts, durations, *, damping: float = 0.7) -> list[int]:
    """New cut sizes from the estimated durations of the parts they gave: each part's seconds
    per cell is taken as fixed, and the sizes that would give every part the same duration are
    approached by ``damping`` of the way (a part's transit does not grow with its cells, so a
    full step overshoots). The sum is kept; every part keeps at least one cell."""
    c = np.asarray(counts, float)
    d = np.asarray(durations, float)
    total = int(c.sum())
    rate = np.where(c > 0, d / np.maximum(c, 1), np.inf)
    if not np.all(np.isfinite(rate)) or np.any(rate <= 0):
        return even_counts(total, len(c))
    target = (1.0 / rate) / (1.0 / rate).sum() * total
    new = (1 - damping) * c + damping * target
    out = np.maximum(np.floor(new).astype(int), 1)
    # hand the rounding remainder to the parts with the largest fractions (or take from the largest)
    diff = total - int(out.sum())
    frac = new - np.floor(new)
    for k in (np.argsort(-frac) if diff > 0 else np.argsort(-out))[:abs(diff)]:
        out[k] += 1 if diff > 0 else -1
    return [int(v) for v in out]


def geodesic_distance(free: np.ndarray, seed) -> np.ndarray:
    """Steps (4-connected, over ``free`` [y, x]) from cell ``seed`` (x, y) to every cell; inf
    where it cannot be reached. A wavefront over the whole array per step (numpy)."""
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    x, y = int(seed[0]), int(seed[1])
    if not free[y, x]:
        return dist
    front = np.zeros((h, w), dtype=bool)
    front[y, x] = True
    seen = front.copy()
    d = 0
    while front.any():
        dist[front] = d
        grow = np.zeros_like(front)
        grow[1:, :] |= front[:-1, :]
        grow[:-1, :] |= front[1:, :]
        grow[:, 1:] |= front[:, :-1]
        grow[:, :-1] |= front[:, 1:]
        front = grow & free & ~seen
        seen |= front
        d += 1
    return dist


def spread_seeds(free: np.ndarray, todo: np.ndarray, n: int, start) -> list[tuple[int, int]]:
    """``n`` cells of ``todo`` spread over it: the farthest from ``start`` first, then each the
    farthest (along the water) from the seeds so far."""
    near = geodesic_distance(free, start)
    seeds = []
    for _ in range(n):
        score = np.where(todo & np.isfinite(near), near, -1.0)
        y, x = np.unravel_index(int(np.argmax(score)), score.shape)
        seeds.append((int(x), int(y)))
        here = geodesic_distance(free, seeds[-1])
        near = np.minimum(near, here) if len(seeds) > 1 else here  # from the seeds, not the start
    return seeds


def weighted_voronoi(dists, weights, todo: np.ndarray) -> list[np.ndarray]:
    """Masks of the cells of ``todo`` nearest each seed, distances ``dists[k]`` scaled by
    ``weights[k]`` (ties to the lower index)."""
    scaled = np.stack([np.where(np.isfinite(d), d * w, np.inf) for d, w in zip(dists, weights)])
    owner = np.argmin(scaled, axis=0)
    return [todo & (owner == k) for k in range(len(dists))]


def reweight(weights, durations, *, power: float = 0.5) -> list[float]:
    """DARP's update, on durations: a part that takes longer than the mean gets a larger
    weight (its seed looks farther away, it loses cells at its edges); normalised to mean 1."""
    w = np.asarray(weights, float) * (np.asarray(durations, float) / np.mean(durations)) ** power
    return [float(v) for v in w / w.mean()]


__all__ = ["METHODS", "lane_order", "tour_order", "split_order", "even_counts", "rebalance",
           "geodesic_distance", "spread_seeds", "weighted_voronoi", "reweight"]


def give_freed(owner: np.ndarray, freed: np.ndarray, indices, cells) -> np.ndarray | None:
    """``owner`` [y, x] (each cell's vehicle index, -1 for none) with the cells of ``freed``
    given to the vehicle of ``indices`` whose share is nearest. With no share of any of them,
    each vehicle's own cell of ``cells`` ((x, y) or None, as ``indices``) is its share first.
    Returns a new array, or None when no vehicle has a share or a cell on the grid."""
    from scipy.ndimage import distance_transform_edt
    out = owner.copy()
    mask = np.isin(out, list(indices))
    if not mask.any():
        for k, c in zip(indices, cells):
            if c is not None and 0 <= c[0] < mask.shape[1] and 0 <= c[1] < mask.shape[0]:
                out[c[1], c[0]] = k
                mask[c[1], c[0]] = True
    if not mask.any():
        return None
    _, (iy, ix) = distance_transform_edt(~mask, return_indices=True)
    ys, xs = np.nonzero(freed)
    out[ys, xs] = out[iy[ys, xs], ix[ys, xs]]
    return out
