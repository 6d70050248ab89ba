from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gbnn_mission.errors import InputError
from gbnn_mission.replan.obstacles import check_id, parse_layer, sonar_points


def scan(distances, frame=mavlink.MAV_FRAME_GLOBAL, inc=5, offset=0.0):
    d = list(distances) + [65535] * (72 - len(distances))
    return SimpleNamespace(distances=d, increment=inc, increment_f=0.0, angle_offset=offset,
                           min_distance=20, max_distance=3000, frame=frame)


def test_sonar_rays_are_clockwise_from_north():
    far = 3001
    pts = sonar_points(100.0, 200.0, 0.0, scan([1000] + [far] * 17 + [500]))  # 0 deg and 90 deg
    assert pts[0] == pytest.approx((100.0, 210.0))
    assert pts[1] == pytest.approx((105.0, 200.0))  # 18 * 5 = 90 deg: east
    assert len(pts) == 2  # "nothing in range" and "unknown" give no contact


def test_body_frame_is_relative_to_the_heading():
    pts = sonar_points(0.0, 0.0, 90.0, scan([1000], frame=mavlink.MAV_FRAME_BODY_FRD))
    assert pts[0] == pytest.approx((10.0, 0.0), abs=1e-9)
    assert not sonar_points(0, 0, 0, scan([10]))  # below min_distance


def test_layer_ids_and_clearance():
    text = ('{"type":"FeatureCollection","features":[{"type":"Feature","id":"boat","properties":{"buffer_m":4},'
            '"geometry":{"type":"Point","coordinates":[8.5,47.3]}},{"type":"Feature","properties":{},'
            '"geometry":{"type":"Point","coordinates":[8.51,47.3]}}]}')
    a, b = parse_layer(text, source="api", default_clearance=2.5)
    assert (a.id, a.clearance_m) == ("boat", 4.0) and b.clearance_m == 2.5 and len(b.id) == 12
    with pytest.raises(InputError, match="obstacle id"):
        check_id("a/b")
    with pytest.raises(InputError, match="obstacle id"):
        check_id("x" * 65)
