"""path/local.py: a large geometry cut into a quadtree of boxes gives, inside any box, the same
geometry as the whole (what the edge stage's overlays with the sail area and the contours use)."""

import numpy as np
import pytest
import shapely

from gbnn_mission.path.local import Local


def _shoals(seed: int) -> shapely.Polygon:
    """A 400 m square less many small discs: a polygon of thousands of vertices."""
    rng = np.random.default_rng(seed)
    discs = shapely.buffer(shapely.points(rng.uniform(10, 390, (80, 2))), rng.uniform(2, 12, 80), quad_segs=16)
    return shapely.difference(shapely.box(0, 0, 400, 400), shapely.union_all(discs))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("linear", [False, True])
def test_inside_a_box_the_cut_is_the_whole(seed, linear):
    geom = _shoals(seed)
    if linear:
        geom = shapely.union_all(shapely.get_rings(geom))
    local = Local(geom)
    assert len(local.parts) > 1   # it was cut
    rng = np.random.default_rng(seed + 10)
    xy = rng.uniform(-20, 420, (300, 2))
    wh = rng.uniform(0.5, 60, (300, 2))
    boxes = shapely.box(xy[:, 0], xy[:, 1], xy[:, 0] + wh[:, 0], xy[:, 1] + wh[:, 1])
    near = local.around(shapely.bounds(boxes))
    ours, whole = shapely.intersection(near, boxes), shapely.intersection(geom, boxes)
    measure = shapely.length if linear else shapely.area
    assert np.allclose(measure(ours), measure(whole), atol=1e-9)
    # the same lines or areas to a nanometre (an overlay of two lines a bit apart is not empty)
    both = ~shapely.is_empty(whole)
    assert np.array_equal(both, ~shapely.is_empty(ours))
    assert np.all(shapely.hausdorff_distance(ours[both], whole[both]) <= 1e-9)


def test_an_empty_geometry_and_a_box_outside():
    assert Local(shapely.Polygon()).around([[0, 0, 1, 1]])[0].is_empty
    sq = shapely.box(0, 0, 10, 10)
    assert Local(sq).around([[20, 20, 21, 21]])[0].equals(sq)
