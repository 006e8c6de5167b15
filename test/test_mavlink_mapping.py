# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Commands out: signs, scaling, saturation, encodings, NaN -> neutral (no sockets)."""

import math

from cdr_control.mavlink.commands import (actuation, decode_manual_control,
                                          manual_control_axes, NEUTRAL, OutputConfig, pwm,
                                          pwm_to_normalised, rc_override_channels)
from cdr_control.mixing import DriveLimits, ground_drive_limits
from cdr_sim.fake_fc import skid_mix
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

CFG = OutputConfig()   # ArduPilot, MANUAL_CONTROL, 25 N, 12.5 N m, per-wheel saturation
finite = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)


def test_positive_thrust_is_forward_throttle():
    act = actuation(12.5, 0.0, CFG)
    assert act.throttle == pytest.approx(0.5)
    assert act.steering == pytest.approx(0.0)
    assert manual_control_axes(act) == (0, 0, 500, 0)


def test_positive_torque_turns_left_which_is_negative_ardupilot_steering():
    # T_r > 0 is counter-clockwise (FLU); ArduPilot's positive steering turns right.
    act = actuation(0.0, 2.5, CFG)
    assert act.steering == pytest.approx(-0.2)
    assert act.right > act.left          # the right wheel pushes harder: a left turn
    x, y, z, r = manual_control_axes(act)
    assert (x, y, z, r) == (0, -200, 0, 0)


def test_full_scale_maps_to_plus_minus_1000():
    assert manual_control_axes(actuation(25.0, 0.0, CFG)) == (0, 0, 1000, 0)
    assert manual_control_axes(actuation(-25.0, 0.0, CFG)) == (0, 0, -1000, 0)
    assert manual_control_axes(actuation(0.0, -12.5, CFG)) == (0, 1000, 0, 0)


def test_px4_throttle_is_0_to_1000_and_steering_on_roll_and_yaw_sticks():
    cfg = OutputConfig(autopilot='px4')
    assert manual_control_axes(actuation(0.0, 0.0, cfg), 'px4') == (0, 0, 500, 0)
    assert manual_control_axes(actuation(25.0, 0.0, cfg), 'px4') == (0, 0, 1000, 0)
    assert manual_control_axes(actuation(-25.0, 0.0, cfg), 'px4') == (0, 0, 0, 0)
    assert manual_control_axes(actuation(0.0, 6.25, cfg), 'px4') == (0, -500, 500, -500)


@pytest.mark.parametrize('thrust, torque', [(math.nan, 0.0), (0.0, math.nan),
                                            (math.inf, 1.0), (1.0, -math.inf), (None, 1.0),
                                            ('x', 1.0)])
def test_non_finite_input_gives_neutral(thrust, torque):
    assert actuation(thrust, torque, CFG) == NEUTRAL
    assert manual_control_axes(NEUTRAL) == (0, 0, 0, 0)


def test_per_wheel_saturation_matches_the_drive_limits():
    # Full thrust plus a turn: the outer wheel clips, as in cdr_control.mixing.
    act = actuation(25.0, 6.25, CFG)
    assert act.saturated
    assert (act.left, act.right) == pytest.approx((0.5, 1.0))
    limits = DriveLimits(motor_torque=1.0, wheel_radius=0.08, axle_length=0.5)
    np.testing.assert_allclose((act.left, act.right), limits.normalised_wheels(25.0, 6.25))
    assert abs(act.throttle) + abs(act.steering) <= 1.0 + 1e-12


def test_axis_saturation_clips_each_axis():
    cfg = OutputConfig(saturation='axis')
    act = actuation(50.0, -50.0, cfg)
    assert act.saturated
    assert (act.throttle, act.steering) == (1.0, 1.0)


def test_reverse_flags_flip_the_wire_signs():
    cfg = OutputConfig(reverse_throttle=True, reverse_steering=True)
    act = actuation(5.0, 2.5, cfg)
    assert act.throttle == pytest.approx(-0.2)
    assert act.steering == pytest.approx(0.2)


@settings(max_examples=300, deadline=None)
@given(finite, finite)
def test_outputs_are_finite_and_bounded(thrust, torque):
    for cfg in (CFG, OutputConfig(saturation='axis'), OutputConfig(autopilot='px4')):
        act = actuation(thrust, torque, cfg)
        for v in (act.throttle, act.steering, act.left, act.right):
            assert math.isfinite(v) and -1.0 <= v <= 1.0
        for axis in manual_control_axes(act, cfg.autopilot):
            assert isinstance(axis, int) and -1000 <= axis <= 1000


@settings(max_examples=300, deadline=None)
@given(st.floats(-25.0, 25.0), st.floats(-12.5, 12.5))
def test_ardupilot_mixer_reproduces_the_requested_wrench(thrust, torque):
    # Bridge -> MANUAL_CONTROL -> ArduPilot skid mixer -> wheels -> wrench (ground drive).
    act = actuation(thrust, torque, CFG)
    x, y, z, r = manual_control_axes(act)
    throttle, steering = decode_manual_control(x, y, z, r)
    left, right = skid_mix(throttle, steering)
    got = ground_drive_limits().wrench_from_normalised(left, right)
    want = ground_drive_limits().saturate(thrust, torque)
    # One count in 1000 of each axis is the resolution of MANUAL_CONTROL.
    np.testing.assert_allclose(got, want, atol=25.0 * 2e-3 + 12.5 * 2e-3)


def test_pwm_mapping_and_inverse():
    assert pwm(0.0, 1100, 1500, 1900) == 1500
    assert pwm(1.0, 1100, 1500, 1900) == 1900
    assert pwm(-1.0, 1100, 1500, 1900) == 1100
    assert pwm(0.5, 1000, 1500, 2000) == 1750
    assert pwm(-0.25, 1000, 1600, 2000) == 1450     # asymmetric trim: below trim scales 600
    assert pwm(7.0, 1100, 1500, 1900) == 1900
    assert pwm(math.nan, 1100, 1500, 1900) == 1500
    for v in np.linspace(-1.0, 1.0, 41):
        assert pwm_to_normalised(pwm(float(v), 1100, 1500, 1900), 1100, 1500, 1900) == \
            pytest.approx(float(v), abs=1.5e-3)


def test_rc_override_drives_only_the_mapped_channels():
    cfg = OutputConfig(output_mode='rc_override')
    chans = rc_override_channels(actuation(12.5, -2.5, cfg), cfg)
    assert len(chans) == 18
    assert chans[2] == 1700            # throttle channel 3: +0.5
    assert chans[0] == 1580            # steering channel 1: +0.2 (right), T_r < 0 turns right
    assert all(c == 65535 for i, c in enumerate(chans[:8]) if i not in (0, 2))
    assert all(c == 0 for c in chans[8:])


def test_rc_override_skid_mixing_sends_left_and_right():
    cfg = OutputConfig(output_mode='rc_override', mixing='skid', left_channel=5,
                       right_channel=12)
    chans = rc_override_channels(actuation(0.0, 6.25, cfg), cfg)   # a left turn on the spot
    assert chans[4] == 1300            # left wheel backwards at -0.5
    assert chans[11] == 1700           # right wheel forwards at +0.5
    assert chans[0] == 65535 and chans[2] == 65535


@pytest.mark.parametrize('changes, text', [
    ({'mixing': 'skid'}, "needs output_mode 'rc_override'"),
    ({'output_mode': 'rc_override', 'throttle_channel': 1}, 'must differ'),
    ({'pwm_trim': 1000}, 'PWM range'),
    ({'max_thrust': 0.0}, 'max_thrust must be > 0'),
    ({'autopilot': 'inav'}, 'autopilot must be one of'),
    ({'output_mode': 'rc_override', 'steering_channel': 19}, 'steering_channel'),
])
def test_invalid_output_configs_are_refused(changes, text):
    with pytest.raises(ValueError, match=text):
        OutputConfig(**changes)


def test_decode_manual_control_is_the_autopilots_reading():
    assert decode_manual_control(0, -200, 400, 0) == pytest.approx((0.4, -0.2))
    assert decode_manual_control(0, 1000, 750, 0, 'px4') == pytest.approx((0.5, 1.0))
    assert decode_manual_control(0, 32767, 32767, 0) == (0.0, 0.0)
