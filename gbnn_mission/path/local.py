"""A large geometry cut into a quadtree of boxes, for many small overlays with it.

GEOS clips a large geometry to a small one's bounds in each overlay, a pass over all its vertices
(the sail area and the pass contours along a shoal's many curved edges: thousands, for each of
hundreds of unswept pieces). :class:`Local` cuts it once into boxes of at most
:data:`MAX_VERTICES` vertices; :meth:`Local.around` gives, for each of many boxes, the cut of the
smallest box of the tree that holds it: the same geometry there, for an overlay inside that box.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

#: A box of the tree with more vertices than this is cut in four.
MAX_VERTICES = 256
#: Levels of the tree at most.
MAX_DEPTH = 8


class Local:
    """``geom`` (polygonal or linear) cut into a quadtree of boxes (module doc)."""

    def __init__(self, geom: BaseGeometry) -> None:
        self.geom = geom
        if geom.is_empty:
            self.boxes = np.zeros((1, 4))
            self.parts = np.array([geom], dtype=object)
            self.children = np.full((1, 4), -1, np.int64)
            return
        x0, y0, x1, y1 = geom.bounds
        pad = max(x1 - x0, y1 - y0, 1.0) * 1e-6
        boxes, parts, children = [(x0 - pad, y0 - pad, x1 + pad, y1 + pad)], [geom], [[-1] * 4]
        todo, depth = [0], {0: 0}
        linear = shapely.get_dimensions(geom) == 1
        while todo:
            i = todo.pop()
            if depth[i] >= MAX_DEPTH or shapely.get_num_coordinates(parts[i]) <= MAX_VERTICES:
                continue
            bx0, by0, bx1, by1 = boxes[i]
            mx, my = (bx0 + bx1) / 2, (by0 + by1) / 2
            quad = [(bx0, by0, mx, my), (mx, by0, bx1, my), (bx0, my, mx, by1), (mx, my, bx1, by1)]
            cut = shapely.intersection(parts[i], shapely.box(*np.array(quad).T))
            if linear:   # lines only (a line touching a box's side leaves a point there)
                cut = np.array([_lines(c) for c in cut], dtype=object)
            for q, (b, c) in enumerate(zip(quad, cut)):
                children[i][q] = len(boxes)
                depth[len(boxes)] = depth[i] + 1
                todo.append(len(boxes))
                boxes.append(b)
                parts.append(c)
                children.append([-1] * 4)
        self.boxes = np.array(boxes, float)
        self.parts = np.array(parts, dtype=object)
        self.children = np.array(children, np.int64)

    def copy(self) -> Local:
        """The same tree with geometries of its own (the whole one prepared if it was): for
        another thread."""
        out = Local.__new__(Local)
        out.geom = shapely.from_wkb(shapely.to_wkb(self.geom))
        if shapely.is_prepared(self.geom):
            shapely.prepare(out.geom)
        out.boxes, out.children = self.boxes, self.children
        out.parts = shapely.from_wkb(shapely.to_wkb(self.parts))
        return out

    def around(self, bounds: np.ndarray) -> np.ndarray:
        """For each (minx, miny, maxx, maxy) of ``bounds``, the geometry cut to the smallest box
        of the tree that holds that box (the whole geometry when none does but the root)."""
        b = np.asarray(bounds, float).reshape(-1, 4)
        node = np.zeros(len(b), np.int64)
        active = np.ones(len(b), bool)
        while active.any():
            i = np.flatnonzero(active)
            nb = self.boxes[node[i]]
            mx, my = (nb[:, 0] + nb[:, 2]) / 2, (nb[:, 1] + nb[:, 3]) / 2
            left, right = b[i, 2] <= mx, b[i, 0] >= mx
            low, high = b[i, 3] <= my, b[i, 1] >= my
            fits = (left | right) & (low | high)
            q = right.astype(np.int64) + 2 * high.astype(np.int64)
            child = self.children[node[i], q]
            go = fits & (child >= 0)
            node[i[go]] = child[go]
            active[i[~go]] = False
        return self.parts[node]


def _lines(g) -> BaseGeometry:
    parts = shapely.get_parts(g)
    parts = parts[shapely.get_type_id(parts) == 1]
    return shapely.multilinestrings(parts) if len(parts) else shapely.MultiLineString()
