# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Skid-steer mixing: formula 9 both ways, per-wheel saturation, normalised outputs, limits."""

import math

from cdr_control.mixing import (body_wrench, DriveLimits, ground_drive_limits,
                                M2006_PEAK_TORQUE, M2006_RATED_TORQUE, normalised_wheels,
                                saturate, water_drive_limits, wheel_torques)
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)
moderate = st.floats(allow_nan=False, allow_infinity=False, min_value=-100.0, max_value=100.0)


def test_hand_worked_wheel_torques():
    # r = 0.08, L = 0.5: tau_l = r (F - T/L) / 2 = 0.04 (10 - 4), tau_r = 0.04 (10 + 4).
    tau_l, tau_r = wheel_torques(10.0, 2.0)
    assert tau_l == pytest.approx(0.24, abs=1e-15)
    assert tau_r == pytest.approx(0.56, abs=1e-15)
    # Formula 9 (FLU): F = (tau_l + tau_r) / r, T = (tau_r - tau_l) L / r.
    f, t = body_wrench(0.24, 0.56)
    assert f == pytest.approx(10.0, abs=1e-12)
    assert t == pytest.approx(2.0, abs=1e-12)


def test_positive_torque_turns_left_right_wheel_pushes_harder():
    # REP-103: positive yaw torque is CCW (a left turn), so the right wheel pushes harder.
    tau_l, tau_r = wheel_torques(0.0, 1.0)
    assert tau_r > 0.0 > tau_l
    left, right = normalised_wheels(0.0, 1.0)
    assert right > 0.0 > left


@given(moderate, moderate, st.floats(0.01, 1.0), st.floats(0.05, 2.0))
def test_round_trip_both_ways(thrust, torque, radius, axle):
    tau_l, tau_r = wheel_torques(thrust, torque, radius, axle)
    f, t = body_wrench(tau_l, tau_r, radius, axle)
    assert f == pytest.approx(thrust, abs=1e-9 * (1 + abs(thrust)))
    assert t == pytest.approx(torque, abs=1e-9 * (1 + abs(torque)))
    # and the other way round, from wheel torques
    f2, t2 = body_wrench(thrust * 1e-2, torque * 1e-2, radius, axle)
    tl2, tr2 = wheel_torques(f2, t2, radius, axle)
    assert tl2 == pytest.approx(thrust * 1e-2, abs=1e-9 * (1 + abs(thrust)))
    assert tr2 == pytest.approx(torque * 1e-2, abs=1e-9 * (1 + abs(torque)))


def test_limits_from_the_m2006():
    lim = DriveLimits()
    assert lim.motor_torque == M2006_RATED_TORQUE == 1.0
    assert lim.max_thrust == pytest.approx(25.0)        # 2 x 1 N m / 0.08 m
    assert lim.max_torque == pytest.approx(12.5)        # 2 x 1 N m x 0.5 m / 0.08 m
    assert lim.wheel_force == pytest.approx(12.5)
    water = water_drive_limits()
    assert water.max_thrust == pytest.approx(15.0)
    assert water.max_torque == pytest.approx(7.5)
    assert ground_drive_limits() == lim
    assert M2006_PEAK_TORQUE == pytest.approx(1.8)
    assert DriveLimits(motor_torque=M2006_PEAK_TORQUE).max_thrust == pytest.approx(45.0)


def test_saturate_leaves_feasible_wrenches_alone():
    lim = DriveLimits()
    assert lim.saturate(10.0, 3.0) == (10.0, 3.0)
    assert lim.saturate_flag(10.0, 3.0) == (10.0, 3.0, False)
    assert lim.is_feasible(24.9, 0.0)
    assert lim.saturate(-25.0, 0.0) == (-25.0, 0.0)


def test_saturate_clips_per_wheel():
    lim = DriveLimits()
    # Full thrust leaves no torque authority: the right wheel is already at its limit.
    # Requested wheel forces: left 12.5 - 5 = 7.5, right 12.5 + 5 = 17.5 -> 12.5.
    f, t, clipped = lim.saturate_flag(25.0, 5.0)
    assert clipped
    assert f == pytest.approx(20.0)
    assert t == pytest.approx(2.5)
    # Pure torque beyond the limit: both wheels clip, symmetric.
    assert lim.saturate(0.0, 100.0) == pytest.approx((0.0, 12.5))
    # Thrust beyond the limit with a small torque: both wheels clip, the torque is lost.
    assert lim.saturate(100.0, 1.0) == pytest.approx((25.0, 0.0))
    # One wheel clipped: the other keeps its share.
    f, t = lim.saturate(20.0, 2.0)          # left 10 - 2 = 8, right 10 + 2 = 12: feasible
    assert (f, t) == (20.0, 2.0)
    f, t = lim.saturate(20.0, 4.0)          # left 6, right 14 -> 12.5
    assert f == pytest.approx(18.5)
    assert t == pytest.approx((12.5 - 6.0) * 0.5)


@given(finite, finite, st.sampled_from([DriveLimits(), water_drive_limits()]))
@settings(max_examples=300)
def test_saturate_is_finite_and_inside_the_diamond(thrust, torque, lim):
    f, t = lim.saturate(thrust, torque)
    assert math.isfinite(f) and math.isfinite(t)
    w = lim.wheel_force
    left = 0.5 * f - 0.5 * t / lim.axle_length
    right = 0.5 * f + 0.5 * t / lim.axle_length
    assert abs(left) <= w * (1 + 1e-12) and abs(right) <= w * (1 + 1e-12)
    assert abs(f) <= lim.max_thrust * (1 + 1e-12)
    assert abs(t) <= lim.max_torque * (1 + 1e-12)
    if lim.is_feasible(thrust, torque):
        assert (f, t) == (thrust, torque)
    assert lim.saturate(f, t) == pytest.approx((f, t))       # idempotent


@given(finite, finite, st.sampled_from([DriveLimits(), water_drive_limits()]))
@settings(max_examples=300)
def test_normalised_wheels_in_range_and_invertible(thrust, torque, lim):
    left, right = lim.normalised_wheels(thrust, torque)
    assert -1.0 <= left <= 1.0 and -1.0 <= right <= 1.0
    f, t = lim.wrench_from_normalised(left, right)
    fs, ts = lim.saturate(thrust, torque)
    assert f == pytest.approx(fs, rel=1e-9, abs=1e-9)
    assert t == pytest.approx(ts, rel=1e-9, abs=1e-9)


def test_normalised_wheels_values():
    lim = DriveLimits()
    assert lim.normalised_wheels(25.0, 0.0) == pytest.approx((1.0, 1.0))
    assert lim.normalised_wheels(0.0, 12.5) == pytest.approx((-1.0, 1.0))
    assert lim.normalised_wheels(12.5, 0.0) == pytest.approx((0.5, 0.5))
    assert normalised_wheels(-50.0, 0.0) == pytest.approx((-1.0, -1.0))
    # On water the same motor torque gives less thrust: 15 N is full throttle.
    assert water_drive_limits().normalised_wheels(15.0, 0.0) == pytest.approx((1.0, 1.0))
    tl, tr = water_drive_limits().wheel_torques(15.0, 0.0)
    assert tl == pytest.approx(1.0) and tr == pytest.approx(1.0)
    assert saturate(30.0, 0.0) == pytest.approx((25.0, 0.0))


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_input_raises(bad):
    lim = DriveLimits()
    with pytest.raises(ValueError):
        wheel_torques(bad, 0.0)
    with pytest.raises(ValueError):
        wheel_torques(0.0, bad)
    with pytest.raises(ValueError):
        body_wrench(bad, 0.0)
    with pytest.raises(ValueError):
        lim.saturate(bad, 1.0)
    with pytest.raises(ValueError):
        lim.saturate(1.0, bad)
    with pytest.raises(ValueError):
        lim.normalised_wheels(bad, 0.0)
    with pytest.raises(ValueError):
        lim.wrench_from_normalised(bad, 0.0)
    with pytest.raises(ValueError):
        normalised_wheels(0.0, bad)


@pytest.mark.parametrize('kwargs', [
    {'motor_torque': 0.0}, {'motor_torque': -1.0}, {'wheel_radius': 0.0},
    {'axle_length': -0.5}, {'efficiency': 0.0}, {'efficiency': 1.2},
    {'motor_torque': math.nan}, {'wheel_radius': math.inf}, {'motor_torque': True},
    {'motor_torque': 'one'},
])
def test_drive_limits_validation(kwargs):
    with pytest.raises(ValueError):
        DriveLimits(**kwargs)


def test_bad_geometry_raises():
    with pytest.raises(ValueError):
        wheel_torques(1.0, 1.0, wheel_radius=0.0)
    with pytest.raises(ValueError):
        body_wrench(1.0, 1.0, axle_length=-1.0)


def test_mapping_round_trip():
    lim = water_drive_limits()
    assert DriveLimits.from_mapping(lim.to_mapping()) == lim
    assert DriveLimits.from_mapping({'efficiency': 0.6}) == lim
    assert DriveLimits.from_mapping({'motor_torque': 1.8}, base=lim).max_thrust == \
        pytest.approx(27.0)
    with pytest.raises(ValueError, match='unknown'):
        DriveLimits.from_mapping({'max_rpm': 500})
    with pytest.raises(ValueError, match='efficiency'):
        DriveLimits.from_mapping({'efficiency': 2.0})
