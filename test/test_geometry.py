# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Tests of cdr_control.geometry: ssa, unwrap, quaternions, ENU/NED and FLU/FRD."""

import math

from cdr_control import geometry as geo
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

PI = math.pi
angles = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@pytest.mark.parametrize('angle, expected', [
    (0.0, 0.0),
    (PI, -PI),                 # Fossen's contract: ssa(pi) = -pi
    (-PI, -PI),
    (3.0 * PI, -PI),
    (-3.0 * PI, -PI),
    (2.0 * PI, 0.0),
    (0.5 * PI, 0.5 * PI),
    (-1.5 * PI, 0.5 * PI),
    (1.5 * PI, -0.5 * PI),
    (7.0, 7.0 - 2.0 * PI),
    (-7.0, -7.0 + 2.0 * PI),
])
def test_ssa_hand_values(angle, expected):
    np.testing.assert_allclose(geo.ssa(angle), expected, rtol=0, atol=1e-12)


def test_ssa_just_below_minus_pi_and_just_below_pi():
    below = math.nextafter(-PI, -math.inf)
    out = geo.ssa(below)
    assert -PI <= out < PI
    # The same angle modulo 2 pi (to float resolution).
    np.testing.assert_allclose(math.cos(out), math.cos(below), atol=1e-15)
    np.testing.assert_allclose(math.sin(out), math.sin(below), atol=1e-15)
    just_below_pi = math.nextafter(PI, 0.0)
    assert geo.ssa(just_below_pi) == just_below_pi


def test_ssa_passes_non_finite_through():
    assert math.isnan(geo.ssa(math.nan))
    assert geo.ssa(math.inf) == math.inf


@settings(max_examples=300, deadline=None)
@given(angles)
def test_ssa_range_and_same_angle(angle):
    out = geo.ssa(angle)
    assert -PI <= out < PI
    assert geo.ssa(out) == out          # idempotent: an in-range angle is returned exactly
    np.testing.assert_allclose([math.cos(out), math.sin(out)],
                               [math.cos(angle), math.sin(angle)], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(angles, angles)
def test_unwrap_is_within_pi_of_previous(previous, angle):
    out = geo.unwrap(previous, angle)
    assert -PI - 1e-9 <= out - previous < PI + 1e-9
    np.testing.assert_allclose([math.cos(out), math.sin(out)],
                               [math.cos(angle), math.sin(angle)], atol=1e-8)


def test_unwrap_hand_values():
    np.testing.assert_allclose(geo.unwrap(3.0, -3.0), 2.0 * PI - 3.0, atol=1e-12)
    np.testing.assert_allclose(geo.unwrap(10.0 * PI, 0.1), 10.0 * PI + 0.1, atol=1e-9)


@pytest.mark.parametrize('yaw', [0.0, 0.3, -2.0, PI - 1e-6, -PI])
def test_yaw_quaternion_round_trip(yaw):
    q = geo.yaw_to_quaternion(yaw)
    np.testing.assert_allclose(sum(c * c for c in q), 1.0, atol=1e-15)
    np.testing.assert_allclose(geo.ssa(geo.quaternion_to_yaw(*q) - yaw), 0.0, atol=1e-12)
    # Any non-zero scale gives the same yaw.
    np.testing.assert_allclose(
        geo.ssa(geo.quaternion_to_yaw(*(3.7 * c for c in q)) - yaw), 0.0, atol=1e-12)


def test_yaw_quaternion_hand_value():
    # 90 deg about z: (0, 0, sin 45, cos 45).
    np.testing.assert_allclose(geo.yaw_to_quaternion(0.5 * PI),
                               (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), atol=1e-15)


@pytest.mark.parametrize('q', [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0),
                               (0.0, 0.0, math.inf, 1.0)])
def test_invalid_quaternions_are_refused(q):
    with pytest.raises(ValueError):
        geo.quaternion_to_yaw(*q)
    with pytest.raises(ValueError):
        geo.quaternion_to_rpy(*q)


def _rotation(roll, pitch, yaw):
    """Return Rz(yaw) Ry(pitch) Rx(roll) with numpy, independently of the module."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _quat_matrix(x, y, z, w):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@settings(max_examples=100, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_rpy_quaternion_match_the_zyx_rotation(roll, pitch, yaw):
    q = geo.rpy_to_quaternion(roll, pitch, yaw)
    np.testing.assert_allclose(_quat_matrix(*q), _rotation(roll, pitch, yaw), atol=1e-12)
    r2, p2, y2 = geo.quaternion_to_rpy(*q)
    np.testing.assert_allclose(_rotation(r2, p2, y2), _rotation(roll, pitch, yaw), atol=1e-9)


def test_frame_conversions_hand_values():
    assert geo.enu_to_ned(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)
    assert geo.ned_to_enu(2.0, 1.0, -3.0) == (1.0, 2.0, 3.0)
    assert geo.flu_to_frd(1.0, 2.0, 3.0) == (1.0, -2.0, -3.0)
    assert geo.frd_to_flu(1.0, -2.0, -3.0) == (1.0, 2.0, 3.0)
    # East (yaw 0) is heading 90 deg; north (yaw 90 deg) is heading 0; west is heading -90.
    np.testing.assert_allclose(geo.yaw_enu_to_ned(0.0), 0.5 * PI)
    np.testing.assert_allclose(geo.yaw_enu_to_ned(0.5 * PI), 0.0)
    np.testing.assert_allclose(geo.yaw_enu_to_ned(PI), -0.5 * PI)
    np.testing.assert_allclose(geo.yaw_ned_to_enu(0.5 * PI), 0.0)
    np.testing.assert_allclose(geo.yaw_ned_to_enu(-0.5 * PI), -PI)   # west, wrapped


@settings(max_examples=100, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_ned_frd_attitude_to_enu_flu_matches_the_frame_change(roll, pitch, yaw):
    # R_enu_flu = T_enu_ned R_ned_frd T_frd_flu, with the axis swaps as plain matrices.
    t_enu_ned = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    t_frd_flu = np.diag([1, -1, -1])
    expected = t_enu_ned @ _rotation(roll, pitch, yaw) @ t_frd_flu
    got = _rotation(*geo.rpy_ned_frd_to_enu_flu(roll, pitch, yaw))
    np.testing.assert_allclose(got, expected, atol=1e-12)
