# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""WaypointPath: Frenet-Serret errors, path angle, switching rules, loop, end, validation."""

import math
import re

from cdr_control.guidance import MissionError, PathState, WaypointPath
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

PI = math.pi


def test_errors_on_an_eastbound_segment():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0)])
    s = path.update(3.0, 2.0)
    assert isinstance(s, PathState)
    assert s.path_angle == 0.0
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (3.0, 2.0))
    s = path.update(3.0, -1.0)                     # right of the path: y_e < 0
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (3.0, -1.0))
    assert s.start == (0.0, 0.0) and s.end == (10.0, 0.0)
    assert s.segment_index == 0 and not s.switched and not s.done


def test_errors_on_a_northbound_segment():
    path = WaypointPath([(0.0, 0.0), (0.0, 10.0)])
    s = path.update(1.0, 4.0)                      # east of a northbound path = right
    np.testing.assert_allclose(s.path_angle, 0.5 * PI)
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (4.0, -1.0),
                               atol=1e-15)


def test_errors_on_a_3_4_5_segment():
    # (1, 1) -> (4, 5): length 5, cos phi = 0.6, sin phi = 0.8. P = (4, 1): dx = 3, dy = 0,
    # x_e = 3 * 0.6 = 1.8, y_e = -3 * 0.8 = -2.4.
    path = WaypointPath([(1.0, 1.0), (4.0, 5.0)])
    s = path.update(4.0, 1.0)
    np.testing.assert_allclose(s.path_angle, math.atan2(4.0, 3.0))
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (1.8, -2.4))
    np.testing.assert_allclose(path.segment_length, 5.0)


def test_westbound_segment_has_path_angle_minus_pi():
    path = WaypointPath([(0.0, 0.0), (-10.0, 0.0)])
    s = path.update(-3.0, -1.0)                    # south of a westbound path = left
    assert s.path_angle == -PI                     # ssa contract: [-pi, pi)
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (3.0, 1.0))


@pytest.mark.parametrize('dy_end, expected_ye', [
    # P = (-3, -1), segment (0, 0) -> (-10, dy_end), L = sqrt(100 + dy_end^2):
    # y_e = dy cos(phi) - dx sin(phi) = (-1)(-10 / L) - (-3)(dy_end / L) = (10 + 3 dy_end) / L
    (1e-3, (10.0 + 3e-3) / math.sqrt(100.0 + 1e-6)),
    (-1e-3, (10.0 - 3e-3) / math.sqrt(100.0 + 1e-6)),
])
def test_segments_either_side_of_the_pi_wrap(dy_end, expected_ye):
    path = WaypointPath([(0.0, 0.0), (-10.0, dy_end)])
    s = path.update(-3.0, -1.0)
    assert -PI <= s.path_angle < PI
    # phi = pi - 1e-4 (just below +pi) or -pi + 1e-4 (just above -pi).
    np.testing.assert_allclose(abs(s.path_angle), PI - math.atan(1e-4), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.cross_track_error, expected_ye, rtol=1e-12)


def test_switch_on_the_acceptance_radius():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], acceptance_radius=0.01)
    s = path.update(9.98, 0.0)                     # 2 cm short: no switch
    assert s.segment_index == 0 and not s.switched
    s = path.update(9.995, 0.005)                  # 7.1 mm from the corner, x_e < 10
    assert s.switched and s.segment_index == 1
    # New segment (10, 0) -> (10, 10): x_e = dy = 0.005, y_e = -dx = 0.005.
    np.testing.assert_allclose(s.path_angle, 0.5 * PI)
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (0.005, 0.005),
                               atol=1e-12)
    s = path.update(9.995, 0.006)
    assert not s.switched and s.segment_index == 1


@pytest.mark.parametrize('offset', [-0.5, 0.5])
def test_a_robot_half_a_metre_from_the_corner_still_switches(offset):
    # Moving east along y = offset, it never enters the 1 cm circle; it switches on the
    # first sample whose along-track coordinate reaches the segment end, and only once.
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], acceptance_radius=0.01)
    switches = []
    for i in range(12001):
        x = 0.001 * i
        s = path.update(x, offset)
        if s.switched:
            switches.append(x)
    assert len(switches) == 1
    np.testing.assert_allclose(switches[0], 10.0, atol=1e-9)
    assert path.segment_index == 1
    s = path.update(12.0, offset)
    # On (10, 0) -> (10, 10): x_e = offset, y_e = -(12 - 10) = -2.
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (offset, -2.0))


def test_several_switches_in_one_update():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0), (20.0, 0.0), (30.0, 0.0)])
    s = path.update(25.0, 1.0)
    assert s.switched and s.segment_index == 2
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (5.0, 1.0))


def test_done_after_the_last_waypoint_keeps_the_last_line():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0)])
    assert not path.update(9.0, 0.3).done
    s = path.update(10.2, 0.3)
    assert s.done and not s.switched and s.segment_index == 0
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (10.2, 0.3))
    s = path.update(15.0, -1.0)                    # still measured on the last line
    assert s.done and s.segment_index == 0
    np.testing.assert_allclose((s.along_track_error, s.cross_track_error), (15.0, -1.0))
    path.reset()
    assert not path.done and path.segment_index == 0


def test_loop_adds_the_closing_segment_and_never_ends():
    square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    path = WaypointPath(square, loop=True)
    assert path.n_segments == 4
    seen = []
    for _ in range(2):
        for corner in [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0), (0.0, 0.0)]:
            s = path.update(*corner)
            assert s.switched and not s.done
            seen.append(s.segment_index)
    assert seen == [1, 2, 3, 0, 1, 2, 3, 0]
    # The closing segment (index 3) runs (0, 10) -> (0, 0): phi = -pi/2.
    path.reset()
    for corner in [(10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]:
        path.update(*corner)
    s = path.update(0.0, 5.0)
    assert s.segment_index == 3 and s.end == (0.0, 0.0)
    np.testing.assert_allclose(s.path_angle, -0.5 * PI)


def test_loop_with_an_explicitly_closed_polygon_has_no_zero_segment():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 0.0)], loop=True)
    assert path.n_segments == 3


def test_numpy_array_mission_is_accepted():
    path = WaypointPath(np.array([[0.0, 0.0], [10.0, 0.0]]))
    assert path.points == ((0.0, 0.0), (10.0, 0.0))
    assert all(type(c) is float for p in path.points for c in p)


@pytest.mark.parametrize('points, radius, loop, words', [
    ([(0.0, 0.0)], 0.01, False, 'at least two distinct'),
    ([], 0.01, False, 'at least two distinct'),
    ([(1.0, 1.0), (1.0, 1.0)], 0.01, False, 'at least two distinct'),
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 0.01, False, 'repeated consecutive'),
    ([(0.0, 0.0), (math.nan, 1.0)], 0.01, False, 'non-finite'),
    ([(0.0, 0.0), (1.0, math.inf)], 0.01, False, 'non-finite'),
    ([(0.0, 0.0), (1.0, 2e9)], 0.01, False, 'beyond +-1e+09 m'),
    ([(0.0, 0.0), (1.0, 2.0, 3.0)], 0.01, False, 'exactly 2'),
    ([(0.0, 0.0), ('a', 1.0)], 0.01, False, 'non-numeric'),
    ([(0.0, 0.0), 5.0], 0.01, False, 'not an (x, y) pair'),
    ('abc', 0.01, False, 'not a string'),
    ([(0.0, 0.0), (0.4, 0.0), (5.0, 0.0)], 0.5, False, 'shortest segment'),
    ([(0.0, 0.0), (0.4, 0.0), (5.0, 0.0)], 0.4, False, 'shortest segment'),   # R == L
    ([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 0.005)], 0.01, True, '3 -> 0'),
    ([(0.0, 0.0), (10.0, 0.0)], 0.0, False, 'positive'),
    ([(0.0, 0.0), (10.0, 0.0)], -1.0, False, 'positive'),
    ([(0.0, 0.0), (10.0, 0.0)], math.nan, False, 'positive'),
    ([(0.0, 0.0), (10.0, 0.0)], math.inf, False, 'positive'),
])
def test_invalid_missions_are_refused_with_a_clear_message(points, radius, loop, words):
    with pytest.raises(MissionError, match=re.escape(words)):
        WaypointPath(points, acceptance_radius=radius, loop=loop)


def test_mission_error_is_a_value_error():
    assert issubclass(MissionError, ValueError)
    # The same mission without the loop's 5 mm closing segment is fine.
    WaypointPath([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 0.005)], loop=False)


def test_non_finite_position_is_refused_and_changes_nothing():
    path = WaypointPath([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)])
    path.update(5.0, 1.0)
    for bad in [(math.nan, 0.0), (0.0, math.inf)]:
        with pytest.raises(ValueError):
            path.update(*bad)
    assert path.segment_index == 0
    np.testing.assert_allclose(path.cross_track_error, 1.0)


polyline = st.lists(st.tuples(st.integers(-50, 50), st.integers(-50, 50)),
                    min_size=2, max_size=6).filter(
    lambda pts: all(pts[i] != pts[i + 1] for i in range(len(pts) - 1)))


@settings(max_examples=150, deadline=None)
@given(polyline, st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200)),
                          min_size=1, max_size=20), st.booleans())
def test_errors_reconstruct_the_position_and_no_switch_is_left_pending(pts, positions, loop):
    points = [(float(a), float(b)) for a, b in pts]
    path = WaypointPath(points, acceptance_radius=0.01, loop=loop)
    for x, y in positions:
        s = path.update(x, y)
        (x0, y0), (x1, y1) = s.start, s.end
        length = math.hypot(x1 - x0, y1 - y0)
        c, sn = (x1 - x0) / length, (y1 - y0) / length
        # P = start + x_e t + y_e n, with n the left normal (-sin, cos).
        np.testing.assert_allclose(
            (x0 + s.along_track_error * c - s.cross_track_error * sn,
             y0 + s.along_track_error * sn + s.cross_track_error * c), (x, y), atol=1e-9)
        assert -PI <= s.path_angle < PI
        if not s.done and not loop:
            # The state is settled: neither rule still holds on the active segment.
            assert s.along_track_error < length
            assert math.hypot(x - x1, y - y1) >= 0.01
        if loop:
            assert not s.done
