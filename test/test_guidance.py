# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Guidance laws: hand-worked values, drift rejection on kinematics, switching, end modes."""

import dataclasses
import math

from cdr_control.geometry import ssa
from cdr_control.guidance import (ALOSGuidance, ELOSGuidance, FESO, FLOSGuidance,
                                  GUIDANCE_LAWS, GuidanceOutput, LAW_DEFAULTS, LOSGuidance,
                                  make_guidance, MissionError)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

PI = math.pi
SQ2 = math.sqrt(2.0)
DIAG = [(0.0, 0.0), (40.0, 40.0)]
FLOAT_FIELDS = ('desired_yaw', 'desired_yaw_rate', 'desired_speed', 'cross_track_error',
                'along_track_error', 'path_angle', 'sideslip_estimate',
                'disturbance_estimate', 'cross_track_estimate')


def simulate(guidance, start, duration, dt=0.001, u=2.0, drift=-0.5, drift_from=0.0,
             lag=0.1):
    """
    Close the loop on the kinematics of math.md formula (1), psi following psi_d.

    Body-frame velocity (u, v) is constant (v = ``drift`` from ``drift_from`` on);
    psi follows psi_d through a first-order lag of time constant ``lag`` (0: exactly).
    Returns the list of GuidanceOutput and the final pose.
    """
    x, y, psi = start
    outputs = []
    for k in range(int(round(duration / dt))):
        v = drift if k * dt >= drift_from else 0.0
        out = guidance.update(x, y, psi, u, v, dt)
        outputs.append(out)
        if lag:
            psi += dt * ssa(out.desired_yaw - psi) / lag
        else:
            psi = out.desired_yaw
        x += dt * (u * math.cos(psi) - v * math.sin(psi))
        y += dt * (u * math.sin(psi) + v * math.cos(psi))
    return outputs, (x, y, psi)


# ----------------------------------------------------------------------- hand-worked values
# Path (0, 0) -> (40, 40): phi = pi/4. Robot at (2, 1), psi = 0, u = 2, v = -0.5:
# y_e = -2 sin(pi/4) + 1 cos(pi/4) = -sqrt(2)/2 = -0.70711, x_e = 3/sqrt(2).
Y_E = -SQ2 / 2.0


def test_output_type_and_fields():
    out = make_guidance('los', DIAG).update(2.0, 1.0, 0.0, 2.0, 0.0, 0.01)
    assert isinstance(out, GuidanceOutput)
    assert not hasattr(out, '__dict__')          # slots
    assert [f.name for f in dataclasses.fields(out)] == list(FLOAT_FIELDS) + [
        'segment_index', 'switched', 'done', 'lookahead_point']
    np.testing.assert_allclose((out.cross_track_error, out.along_track_error),
                               (Y_E, 3.0 / SQ2))
    # Look-ahead point: the projection (1.5, 1.5) plus Delta = 2 m along the path.
    np.testing.assert_allclose(out.lookahead_point, (1.5 + SQ2, 1.5 + SQ2))
    assert out.desired_speed == 2.0 and out.segment_index == 0
    assert not out.switched and not out.done


@pytest.mark.parametrize('point, expected', [
    # psi_d = pi/4 - atan(y_e / 2): y_e = -0.70711 -> 0.785398 + 0.339837
    ((2.0, 1.0), 1.1252350728515703),
    # (10, 12): y_e = 2 / sqrt(2) = 1.41421 -> 0.785398 - atan(0.70711) = 0.785398 - 0.615480
    ((10.0, 12.0), 0.16991845282),
    # on the path: psi_d = phi
    ((7.0, 7.0), PI / 4.0),
])
def test_los_against_the_formula(point, expected):
    out = make_guidance('los', DIAG).update(point[0], point[1], 0.3, 2.0, 0.0, 0.01)
    np.testing.assert_allclose(out.desired_yaw, expected, atol=1e-10)
    np.testing.assert_allclose(
        out.desired_yaw, PI / 4.0 - math.atan(out.cross_track_error / 2.0), atol=1e-14)
    assert out.sideslip_estimate == 0.0 and out.disturbance_estimate == 0.0
    assert out.cross_track_estimate == out.cross_track_error


@pytest.mark.parametrize('y, expected', [
    # Westbound path: phi = -pi. South of it (y = -1) is left: y_e = +1,
    # psi_d = -pi - atan(0.5) = -3.6052, wrapped to pi - 0.463648 = 2.677945.
    (-1.0, PI - math.atan(0.5)),
    (1.0, -PI + math.atan(0.5)),
])
def test_los_wraps_psi_d_near_pi(y, expected):
    out = make_guidance('los', [(0.0, 0.0), (-50.0, 0.0)]).update(-5.0, y, PI, 2.0, 0.0, 0.01)
    assert out.path_angle == -PI
    np.testing.assert_allclose(out.desired_yaw, expected, atol=1e-12)
    assert -PI <= out.desired_yaw < PI


def test_alos_first_steps_by_hand():
    g = make_guidance('alos', DIAG)
    o1 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    np.testing.assert_allclose(o1.desired_yaw, 1.1252350728515703, atol=1e-12)   # = LOS
    assert o1.sideslip_estimate == 0.0
    o2 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    # beta_hat = dt gamma U Delta y_e / sqrt(Delta^2 + y_e^2)
    #          = 0.01 * 0.3 * sqrt(4.25) * 2 * (-0.70711) / sqrt(4.5) = -0.0041231
    np.testing.assert_allclose(o2.sideslip_estimate, -0.004123105625617661, rtol=1e-12)
    np.testing.assert_allclose(o2.desired_yaw, 1.1252350728515703 + 0.004123105625617661,
                               atol=1e-12)


def test_elos_first_steps_by_hand():
    g = make_guidance('elos', DIAG)
    o1 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    # p(0) = 0: g_hat = k y_e = -1.06066 (the large initial error); U cos(psi - phi) =
    # sqrt(4.25) cos(-pi/4) = 1.45774; beta_hat = -0.72761;
    # psi_d = pi/4 - atan(-0.35355 - 0.72761) = 0.785398 + 0.824376.
    np.testing.assert_allclose(o1.disturbance_estimate, 1.5 * Y_E, rtol=1e-12)
    np.testing.assert_allclose(math.tan(o1.sideslip_estimate),
                               1.5 * Y_E / (math.sqrt(4.25) * math.cos(-PI / 4)), rtol=1e-12)
    np.testing.assert_allclose(o1.desired_yaw, 1.609774180322245, atol=1e-12)
    # p(dt) = -dt k (k y_e + U sin(-pi/4)) = 0.037776; g_hat = p + k y_e = -1.022884
    o2 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    np.testing.assert_allclose(o2.disturbance_estimate, -1.022884199597454, rtol=1e-12)


def test_flos_first_steps_by_hand():
    g = make_guidance('flos', DIAG)
    o1 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    # g_hat(0) = 0, y_e_hat(0) = y_e: psi_d = pi/4 - atan((y_e - 0.5 sqrt|y_e|) / 2)
    #   = 0.785398 + atan(0.563778) = 1.298758
    np.testing.assert_allclose(o1.desired_yaw, 1.2987575348105576, atol=1e-12)
    assert o1.sideslip_estimate == 0.0 and o1.disturbance_estimate == 0.0
    assert o1.cross_track_estimate == o1.cross_track_error
    o2 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    # y~ = 0, so y_e_hat += dt u sin(-pi/4) = -0.0141421 and g_hat stays 0.
    np.testing.assert_allclose(o2.cross_track_estimate, Y_E - 0.02 * SQ2 / 2.0, rtol=1e-12)
    assert o2.disturbance_estimate == 0.0
    o3 = g.update(2.0, 1.0, 0.0, 2.0, -0.5, 0.01)
    # y~ = -0.0141421: f2 = y~ - k1o^2/2 - 1.5 k1o sqrt|y~| = -0.228333,
    # g_hat = -dt l2 f2 = 0.0114166
    yt = -0.02 * SQ2 / 2.0
    f2 = yt - 0.125 - 0.75 * math.sqrt(-yt)
    np.testing.assert_allclose(o3.disturbance_estimate, -0.01 * 5.0 * f2, rtol=1e-12)
    np.testing.assert_allclose(o3.disturbance_estimate, 0.011416633462446741, rtol=1e-9)


# ----------------------------------------------------------------------- FESO alone
@pytest.mark.parametrize('dt', [0.001, 0.01])
def test_feso_converges_to_a_constant_g(dt):
    # y' = b(t) + g with b = sin(t) known, g = 0.3 unknown: y = 1 - cos(t) + g t.
    g_true = 0.3
    obs = FESO(0.5, 2.0, 5.0)
    obs.reset(y_hat=0.0, g_hat=0.0)
    t = 0.0
    errors = []
    while t < 20.0:
        obs.step(1.0 - math.cos(t) + g_true * t, math.sin(t), dt)
        t += dt
        errors.append(abs(obs.g_hat - g_true))
    assert errors[0] > 0.25
    # within 1 % after 5 s, and staying there (holding b over a step costs about dt / 2)
    settled = errors[int(5.0 / dt):]
    assert max(settled) < 0.01 + 0.5 * dt


def test_feso_sub_steps_keep_a_large_dt_bounded():
    # dt = 0.5 s is above Euler's stability limit of the linear part (2 * 1 / 5 = 0.4 s for
    # l1 = 2, l2 = 5). Sub-stepped, the estimate stays bounded; one plain Euler step of
    # 0.5 s per sample diverges.
    def run(max_step):
        obs = FESO()
        obs.max_step = max_step
        worst = 0.0
        for k in range(80):
            obs.step(1.0 * 0.5 * k, 0.7, 0.5)        # y = (0.7 + 0.3) t
            worst = max(worst, abs(obs.g_hat - 0.3))
        return worst

    assert run(FESO().max_step) < 1.2
    assert run(10.0) > 1e3


def test_feso_with_no_disturbance_stays_at_zero():
    obs = FESO()
    obs.reset(y_hat=1.0, g_hat=0.0)
    for k in range(5000):
        obs.step(1.0, 0.0, 0.001)
    assert obs.g_hat == 0.0 and obs.y_hat == 1.0


# ----------------------------------------------------------------------- drift rejection
BETA = math.atan2(-0.5, 2.0)          # -0.244979 rad: the Case 1 side-slip
LAWS_AND_VARIANTS = [('flos', {}), ('los', {}), ('alos', {}), ('elos', {}),
                     ('elos', {'use_psid': True})]


@pytest.mark.parametrize('lag', [0.1, 0.0])
@pytest.mark.parametrize('law, params', LAWS_AND_VARIANTS)
def test_constant_drift_los_offset_and_compensation(law, params, lag):
    g = make_guidance(law, [(0.0, 0.0), (400.0, 400.0)], **params)
    outs, _ = simulate(g, (2.0, 1.0, 0.0), duration=50.0, dt=0.002, drift_from=10.0, lag=lag)
    final = outs[-1]
    before = outs[int(9.9 / 0.002)]
    assert abs(before.cross_track_error) < 0.02            # converged before the drift
    if law == 'los':
        # Course = phi needs atan(y_e / Delta) = beta: y_e = Delta tan(beta) = Delta v / u
        # = 2 * (-0.5) / 2 = -0.5 m, and psi_d = phi - beta.
        np.testing.assert_allclose(final.cross_track_error, 2.0 * -0.5 / 2.0, atol=1e-3)
        assert final.sideslip_estimate == 0.0
    else:
        assert abs(final.cross_track_error) < 5e-3
        np.testing.assert_allclose(final.sideslip_estimate, BETA, atol=2e-3)
        if law == 'flos':
            # g = v cos(psi - phi) = -0.5 cos(beta)
            np.testing.assert_allclose(final.disturbance_estimate, -0.5 * math.cos(BETA),
                                       atol=2e-3)
        if law == 'elos':
            # g_hat = U sin(beta) with U = sqrt(4.25)
            np.testing.assert_allclose(final.disturbance_estimate,
                                       math.sqrt(4.25) * math.sin(BETA), atol=2e-3)
    np.testing.assert_allclose(final.desired_yaw, PI / 4.0 - BETA, atol=3e-3)


def test_compensating_laws_beat_los_and_flos_peaks_lowest():
    peaks = {}
    for law in ('flos', 'alos', 'elos', 'los'):
        g = make_guidance(law, [(0.0, 0.0), (400.0, 400.0)])
        outs, _ = simulate(g, (2.0, 1.0, 0.0), duration=30.0, dt=0.002, drift_from=15.0)
        peaks[law] = max(abs(o.cross_track_error) for o in outs[int(15.0 / 0.002):])
    # The paper's Case 1 ordering: FLOS < ELOS < ALOS < LOS (0.12, 0.18, 0.4, 0.5 m there).
    assert peaks['flos'] < peaks['elos'] < peaks['alos'] < peaks['los']
    np.testing.assert_allclose(peaks['los'], 0.5, atol=0.01)


def test_flos_without_drift_keeps_the_observer_near_zero():
    g = make_guidance('flos', [(0.0, 0.0), (400.0, 400.0)])
    outs, _ = simulate(g, (2.0, 1.0, 0.0), duration=20.0, dt=0.002, drift=0.0)
    assert max(abs(o.disturbance_estimate) for o in outs) < 0.05
    assert abs(outs[-1].cross_track_error) < 1e-3


def test_flos_holds_beta_at_low_along_path_speed_and_clips_it():
    g = make_guidance('flos', [(0.0, 0.0), (400.0, 400.0)])
    outs, (x, y, psi) = simulate(g, (0.0, 0.0, PI / 4.0), duration=20.0, dt=0.002)
    held = outs[-1].sideslip_estimate
    np.testing.assert_allclose(held, BETA, atol=2e-3)
    # |u cos(psi - phi)| < 0.2 m/s: slow surge, then heading across the path.
    for u, heading in [(0.15, psi), (-0.1, psi), (2.0, PI / 4.0 + PI / 2.0 - 0.05)]:
        for _ in range(200):
            out = g.update(x, y, heading, u, -0.5, 0.002)
            assert out.sideslip_estimate == held
    # A side-slip beyond pi/3 (v = -5, u = 1: beta = -1.373 rad) is clipped at -pi/3.
    g = make_guidance('flos', [(0.0, 0.0), (400.0, 400.0)])
    outs, _ = simulate(g, (0.0, 0.0, PI / 4.0), duration=10.0, dt=0.002, u=1.0, drift=-5.0)
    assert min(o.sideslip_estimate for o in outs) == pytest.approx(-PI / 3.0, abs=1e-12)


# ----------------------------------------------------------------------- rate filter
@pytest.mark.parametrize('dt', [0.001, 0.05])
def test_rate_filter_gives_the_exact_slope_of_a_ramp(dt):
    # LOS on the x axis with y = -Delta tan(w t): psi_d = atan(tan(w t)) = w t exactly.
    w = 0.5
    g = make_guidance('los', [(0.0, 0.0), (1000.0, 0.0)])
    rates = []
    t = 0.0
    while t < 2.0:
        out = g.update(10.0 + t, -2.0 * math.tan(w * t), 0.0, 2.0, 0.0, dt)
        np.testing.assert_allclose(out.desired_yaw, w * t, atol=1e-12)
        rates.append(out.desired_yaw_rate)
        t += dt
    assert rates[0] == 0.0                        # the filter starts at rest
    np.testing.assert_allclose(rates[-1], w, rtol=1e-9)


def test_rate_is_clipped_to_the_bound_which_can_change_at_run_time():
    # Ramps psi_d = w t as in the test above.
    g = make_guidance('los', [(0.0, 0.0), (1000.0, 0.0)], yaw_rate_bound=2.5)
    for k in range(250):                           # w = 5 rad/s > 2.5: clipped
        last = g.update(10.0 + 0.001 * k, -2.0 * math.tan(5.0 * 0.001 * k), 0.0, 2.0, 0.0,
                        0.001)
    assert last.desired_yaw_rate == 2.5
    g = make_guidance('los', [(0.0, 0.0), (1000.0, 0.0)], yaw_rate_bound=2.5)
    for k in range(1000):                          # w = 1 rad/s: passes, until the bound drops
        if k == 500:
            g.yaw_rate_bound = 0.3
        last = g.update(10.0 + 0.001 * k, -2.0 * math.tan(0.001 * k), 0.0, 2.0, 0.0, 0.001)
        if 400 < k < 500:
            np.testing.assert_allclose(last.desired_yaw_rate, 1.0, rtol=1e-7)
        if k >= 500:
            assert last.desired_yaw_rate == 0.3


@pytest.mark.parametrize('law', GUIDANCE_LAWS)
def test_switch_gives_no_yaw_rate_spike_and_keeps_beta(law):
    g = make_guidance(law, [(0.0, 0.0), (20.0, 0.0), (20.0, 20.0)])
    outs, _ = simulate(g, (0.0, 0.0, 0.0), duration=16.0, dt=0.001, drift_from=0.0)
    idx = [i for i, o in enumerate(outs) if o.switched]
    assert len(idx) == 1
    k = idx[0]
    before, at = outs[k - 1], outs[k]
    assert at.segment_index == 1 and before.segment_index == 0
    # psi_d itself jumps by about the corner angle ...
    assert abs(ssa(at.desired_yaw - before.desired_yaw)) > 0.5
    # ... but its rate does not (an unshifted filter would give jump / tau = 25+ rad/s).
    assert abs(at.desired_yaw_rate - before.desired_yaw_rate) < 0.05
    # the side-slip estimate is carried through the switch
    np.testing.assert_allclose(at.sideslip_estimate, before.sideslip_estimate, atol=1e-3)
    if law == 'flos':
        assert at.cross_track_estimate == at.cross_track_error      # y_e_hat := y_e(new)
    # and the run ends on the new segment, converged.
    assert abs(outs[-1].cross_track_error) < (0.6 if law == 'los' else 0.02)


@pytest.mark.parametrize('law', GUIDANCE_LAWS)
def test_new_mission_is_a_switch_without_rate_spike(law):
    g = make_guidance(law, [(0.0, 0.0), (400.0, 400.0)])
    outs, (x, y, psi) = simulate(g, (0.0, 0.0, 0.0), duration=20.0, dt=0.002)
    prev = outs[-1]
    g.set_waypoints([(x, y), (x, y + 100.0)])
    out = g.update(x, y, psi, 2.0, -0.5, 0.002)
    assert out.switched and out.segment_index == 0
    assert abs(out.desired_yaw_rate - prev.desired_yaw_rate) < 0.05
    np.testing.assert_allclose(out.sideslip_estimate, prev.sideslip_estimate, atol=1e-3)
    with pytest.raises(MissionError):
        g.set_waypoints([(0.0, 0.0), (0.0, 0.0)])
    assert g.waypoints == ((x, y), (x, y + 100.0))      # unchanged on error


# ----------------------------------------------------------------------- end of mission
def test_at_end_hold_keeps_following_the_last_line():
    g = make_guidance('flos', [(0.0, 0.0), (10.0, 0.0)], at_end='hold')
    outs, (x, y, _) = simulate(g, (0.0, 0.3, 0.0), duration=10.0, dt=0.002, drift=0.0)
    done = [o for o in outs if o.done]
    assert done and all(o.done for o in outs[outs.index(done[0]):])
    assert all(o.desired_speed == 2.0 for o in outs)
    assert outs[-1].segment_index == 0 and outs[-1].along_track_error > 15.0
    assert abs(outs[-1].cross_track_error) < 1e-3 and abs(y) < 1e-3


def test_at_end_stop_holds_the_course_with_zero_speed_and_rate():
    g = make_guidance('flos', [(0.0, 0.0), (10.0, 0.0)], at_end='stop')
    outs, (x, y, psi) = simulate(g, (0.0, 0.5, 0.0), duration=8.0, dt=0.002, drift=-0.5)
    first = next(i for i, o in enumerate(outs) if o.done)
    frozen = outs[first]
    assert frozen.desired_speed == 0.0 and frozen.desired_yaw_rate == 0.0
    assert outs[first - 1].desired_speed == 2.0 and not outs[first - 1].done
    for o in outs[first:]:
        assert o.done and o.desired_speed == 0.0 and o.desired_yaw_rate == 0.0
        assert o.desired_yaw == frozen.desired_yaw
        assert o.sideslip_estimate == frozen.sideslip_estimate
    # even when the robot is pushed far off and turned around
    o = g.update(x + 3.0, y - 4.0, psi + 2.0, 0.0, 0.0, 0.01)
    assert o.desired_yaw == frozen.desired_yaw and o.done
    g.reset()
    o = g.update(0.0, 0.5, 0.0, 2.0, 0.0, 0.01)
    assert not o.done and o.desired_speed == 2.0


def test_at_end_loop_goes_round_and_is_never_done():
    square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    g = make_guidance('elos', square, at_end='loop')
    outs, _ = simulate(g, (0.0, 0.0, 0.0), duration=50.0, dt=0.002, drift=0.0)
    seq = [o.segment_index for o in outs if o.switched]
    assert seq[:5] == [1, 2, 3, 0, 1]
    assert not any(o.done for o in outs)


def test_at_end_must_be_valid():
    with pytest.raises(ValueError, match='at_end'):
        make_guidance('los', DIAG, at_end='park')


# ----------------------------------------------------------------------- factory, parameters
def test_factory_and_law_names():
    assert GUIDANCE_LAWS == ('flos', 'los', 'alos', 'elos')
    classes = {'flos': FLOSGuidance, 'los': LOSGuidance, 'alos': ALOSGuidance,
               'elos': ELOSGuidance}
    for law in GUIDANCE_LAWS:
        g = make_guidance(law, DIAG, **LAW_DEFAULTS[law])
        assert type(g) is classes[law] and g.name == law
    assert type(make_guidance(' FLOS ', DIAG)) is FLOSGuidance
    with pytest.raises(ValueError, match='unknown guidance law'):
        make_guidance('pid', DIAG)
    with pytest.raises(ValueError, match='unknown parameter.*gamma'):
        make_guidance('los', DIAG, gamma=0.3)


SETTABLE = [
    ('los', 'lookahead'), ('los', 'yaw_rate_bound'), ('los', 'rate_filter_tau'),
    ('alos', 'gamma'), ('elos', 'observer_gain'), ('flos', 'observer_gain'),
    ('flos', 'convergence_gain'), ('flos', 'l1'), ('flos', 'l2'),
]


@pytest.mark.parametrize('law, name', SETTABLE)
@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf, True, 'x'])
def test_gains_are_validated_at_run_time_and_construction(law, name, bad):
    g = make_guidance(law, DIAG)
    before = getattr(g, name)
    with pytest.raises(ValueError, match=name):
        setattr(g, name, bad)
    assert getattr(g, name) == before
    with pytest.raises(ValueError, match=name):
        make_guidance(law, DIAG, **{name: bad})
    setattr(g, name, 3.0)
    assert getattr(g, name) == 3.0


@pytest.mark.parametrize('bad', [0.0, 1.0, 1.5, -0.2, math.nan])
def test_exponent_must_be_in_the_open_unit_interval(bad):
    g = make_guidance('flos', DIAG)
    with pytest.raises(ValueError, match=r'exponent.*\(0, 1\)'):
        g.exponent = bad
    g.exponent = 0.7
    assert g.exponent == 0.7


def test_desired_speed_accepts_zero_and_refuses_negative_or_non_finite():
    g = make_guidance('flos', DIAG)
    g.desired_speed = 0.0
    assert g.update(2.0, 1.0, 0.0, 0.0, 0.0, 0.01).desired_speed == 0.0
    g.desired_speed = 1.0
    assert g.update(2.0, 1.0, 0.0, 1.0, 0.0, 0.01).desired_speed == 1.0
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='desired_speed'):
            g.desired_speed = bad


def test_use_psid_must_be_a_bool():
    with pytest.raises(ValueError, match='use_psid'):
        make_guidance('elos', DIAG, use_psid=1)


def test_observer_step_shrinks_for_large_gains():
    g = make_guidance('flos', DIAG)
    assert g.max_observer_step == 0.01
    g.l1 = 400.0            # real roots, fast one ~ 400: Euler limit 2/400 = 5 ms
    assert g.max_observer_step < 0.0026
    g2 = make_guidance('elos', DIAG, observer_gain=500.0)
    np.testing.assert_allclose(g2.max_observer_step, 1.0 / 500.0)


# ----------------------------------------------------------------------- input checks
@pytest.mark.parametrize('law', GUIDANCE_LAWS)
@pytest.mark.parametrize('index, bad', [(0, math.nan), (1, math.inf), (2, math.nan),
                                        (3, -math.inf), (4, math.nan), (5, 0.0),
                                        (5, -0.01), (5, math.nan), (5, math.inf)])
def test_bad_input_is_refused_and_changes_nothing(law, index, bad):
    g = make_guidance(law, DIAG)
    twin = make_guidance(law, DIAG)
    good = [2.0, 1.0, 0.0, 2.0, -0.5, 0.01]
    g.update(*good)
    twin.update(*good)
    args = list(good)
    args[index] = bad
    with pytest.raises(ValueError):
        g.update(*args)
    assert g.update(*good) == twin.update(*good)


@pytest.mark.parametrize('index, bad, words', [
    (0, 2e9, 'x must be within'), (1, -2e9, 'y must be within'),
    (3, 2e3, 'u, v must be within'), (4, -2e3, 'u, v must be within'),
    (5, 2e4, 'dt must be <='), (5, 0.0, 'dt must be > 0'), (2, math.inf, 'psi must be finite'),
])
def test_input_outside_the_domain_is_refused_with_its_name(index, bad, words):
    args = [2.0, 1.0, 0.0, 2.0, -0.5, 0.01]
    args[index] = bad
    with pytest.raises(ValueError, match=words):
        make_guidance('flos', DIAG).update(*args)


@pytest.mark.parametrize('name', ['lookahead', 'gamma', 'yaw_rate_bound'])
def test_parameters_above_the_limit_are_refused(name):
    law = 'alos'
    with pytest.raises(ValueError, match=f'{name} must be positive, finite and <= 1e'):
        make_guidance(law, DIAG, **{name: 2e6})
    with pytest.raises(ValueError, match='desired_speed'):
        make_guidance(law, DIAG, desired_speed=2e3)


def test_numpy_inputs_give_plain_float_outputs():
    g = make_guidance('flos', DIAG)
    args = [np.float32(2.0), np.float64(1.0), np.float32(0.1), np.float32(2.0),
            np.float64(-0.5), np.float32(0.01)]
    for _ in range(3):
        out = g.update(*args)
    for name in FLOAT_FIELDS:
        assert type(getattr(out, name)) is float, name
    assert all(type(c) is float for c in out.lookahead_point)


def test_reset_gives_the_same_run_as_a_fresh_instance():
    g = make_guidance('flos', DIAG)
    first, _ = simulate(g, (2.0, 1.0, 0.0), duration=3.0, dt=0.01)
    g.reset()
    again, _ = simulate(g, (2.0, 1.0, 0.0), duration=3.0, dt=0.01)
    assert first == again


# ----------------------------------------------------------------------- properties
finite = st.floats(allow_nan=False, allow_infinity=False)
# The whole input domain of update(): positions to +-1e9 m (huge y_e), any finite psi,
# speeds to +-1e3 m/s (0 and reversing included), dt from 1e-12 s to 1e4 s.
step = st.tuples(
    st.one_of(st.floats(-1e9, 1e9), st.floats(-50.0, 50.0)),     # x
    st.one_of(st.floats(-1e9, 1e9), st.floats(-50.0, 50.0)),     # y
    st.one_of(st.floats(-1e4, 1e4), finite),                      # psi, far from phi
    st.one_of(st.just(0.0), st.floats(-5.0, 5.0), st.floats(-1e3, 1e3)),     # u
    st.one_of(st.just(0.0), st.floats(-5.0, 5.0), st.floats(-1e3, 1e3)),     # v
    st.one_of(st.floats(1e-12, 1e-3), st.floats(1e-3, 1.0), st.floats(1.0, 1e4)),  # dt
)
gain = st.floats(1e-3, 1e6)


@pytest.mark.parametrize('law', GUIDANCE_LAWS + ('elos*',))
@settings(max_examples=200, deadline=None)
@given(steps=st.lists(step, min_size=1, max_size=25),
       lookahead=st.floats(0.05, 50.0), bound=st.floats(0.01, 10.0),
       at_end=st.sampled_from(['hold', 'stop', 'loop']), data=st.data())
def test_no_law_returns_a_non_finite_value(law, steps, lookahead, bound, at_end, data):
    params = {'use_psid': True} if law == 'elos*' else {}
    if data.draw(st.booleans(), label='random gains'):
        names = [n for n in LAW_DEFAULTS[law.rstrip('*')] if n != 'use_psid']
        params.update({n: data.draw(gain, label=n) for n in names})
        if 'exponent' in params:
            params['exponent'] = data.draw(st.floats(0.01, 0.99), label='exponent')
    g = make_guidance(law.rstrip('*'), [(0.0, 0.0), (30.0, 5.0), (-20.0, 40.0)],
                      lookahead=lookahead, yaw_rate_bound=bound, at_end=at_end, **params)
    for args in steps:
        out = g.update(*args)
        for name in FLOAT_FIELDS:
            assert math.isfinite(getattr(out, name)), (name, out)
        assert all(math.isfinite(c) for c in out.lookahead_point)
        assert -PI <= out.desired_yaw < PI
        assert abs(out.desired_yaw_rate) <= bound
        assert abs(out.sideslip_estimate) <= PI / 3.0 + 1e-12


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(finite, finite, st.floats(1e-9, 100.0)), min_size=1, max_size=50))
def test_feso_stays_finite(steps):
    obs = FESO()
    for y, b, dt in steps:
        y = max(-1e9, min(1e9, y))
        b = max(-1e3, min(1e3, b))
        obs.step(y, b, dt)
        assert math.isfinite(obs.y_hat) and math.isfinite(obs.g_hat)


def test_flos_observer_step_equals_the_feso_alone():
    # FLOS inlines one FESO Euler step (dt <= max_step) and calls FESO.step above it: the
    # observer state after every update must be what FESO.step gives from the same state.
    g = FLOSGuidance(DIAG)
    ref = FESO(g.observer_gain, g.l1, g.l2)
    x, y, psi = 2.0, 1.0, 0.2
    for k in range(400):
        dt = 0.001 if k % 7 else 0.05
        u, v = 2.0 - 0.001 * k, -0.5 + 0.002 * k
        before = (g.observer.y_hat, g.observer.g_hat)
        out = g.update(x, y, psi, u, v, dt)
        if k:
            ref.reset(*before)
            ref.step(out.cross_track_error, u * math.sin(psi - out.path_angle), dt)
            assert (g.observer.y_hat, g.observer.g_hat) == (ref.y_hat, ref.g_hat)
        psi += 0.3 * (out.desired_yaw - psi)
        x += (u * math.cos(psi) - v * math.sin(psi)) * dt
        y += (u * math.sin(psi) + v * math.cos(psi)) * dt
