# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The discrete-time bound guard of ASMIBC (``cdr_control.control.base.guard_command``).

The guard clamps a command, only when needed, so that the state predicted one control
period ahead with the controller's own model (x' = d + g u, d measured over the last
period) stays within its level below the bound. These tests check it by hand on two steps,
in the missions it was built for (FLOS at the nodes' 100 Hz, 1 ms plant: without it the
water yaw rate rides over its bound), behind the 40 Hz / 40 ms MAVLink loop, that it is
inactive (bit-identical outputs) in the paper's 1 kHz scenarios, that its output is
finite for any finite input sequence, and that the updates' inline fast path gives exactly
what ``guard_command`` gives.
"""

import copy
import math

from cdr_control.control import base
from cdr_control.control import (make_second_order_controller, make_speed_controller,
                                 make_yaw_controller)
from cdr_control.control.base import GUARD_NOISE_TIME, GUARD_RATE, GUARD_SIGMAS
from cdr_sim import scenarios
from cdr_sim.closed_loop import run_control, run_mission
from cdr_sim.delay_study import mission_metrics, run_mission_delayed
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

OFF = {'bound_guard': False}


def _second_order(**kw):
    return make_second_order_controller('asmibc', input_gain=1.0, state_bound=2.0,
                                        max_input=50.0, **kw)


def test_guard_clamps_the_command_to_the_predicted_level_by_hand():
    dt = 0.01
    c = _second_order()
    # First step: no history, d = f + eta_hat = 0; the state is far from the bound.
    u1 = c.update(0.0, 1.7, 5.0, 0.0, dt)
    assert c.diagnostics()['bound_guard_active'] is False
    p1 = 1.7 + dt * (0.0 + u1)
    # Second step: the state jumped by 0.2 in 10 ms, far more than u1 explains.
    ref = _second_order(bound_guard=False)
    ref.update(0.0, 1.7, 5.0, 0.0, dt)
    law = ref.update(0.018, 1.9, 5.0, 0.0, dt)
    u2 = c.update(0.018, 1.9, 5.0, 0.0, dt)
    d = (1.9 - 1.7) / dt - u1
    ms = (dt / GUARD_NOISE_TIME) * (1.9 - p1) ** 2
    level = min((1.0 - GUARD_RATE * dt) * 2.0, 2.0 - GUARD_SIGMAS * math.sqrt(ms))
    want = (level - 1.9 - dt * d) / dt
    assert law > want  # the unguarded law would leave the level
    np.testing.assert_allclose(u2, want, rtol=1e-12)
    diag = c.diagnostics()
    assert diag['bound_guard_active'] is True
    assert diag['bound_guard_count'] == 1.0
    np.testing.assert_allclose(diag['bound_guard_prediction'], level, rtol=1e-12)
    # reset clears the history: the next step is a first step again
    c.reset()
    assert c.diagnostics()['bound_guard_count'] == 0.0
    assert c.update(0.0, 1.7, 5.0, 0.0, dt) == u1


def test_guard_never_pushes_beyond_the_actuator_and_adapts_inward_only():
    dt = 0.01
    c = _second_order()
    c.update(0.0, 1.0, 5.0, 0.0, dt)
    # The state races towards the bound (a large unmodelled push): the guard asks for the
    # whole negative authority and eta_hat may only move the law's command inward.
    eta0 = c.disturbance_estimate
    u = c.update(0.01, 1.9, 5.0, 0.0, dt)
    assert u == -50.0
    d = c.diagnostics()
    assert d['bound_guard_active'] and d['saturated']
    assert c.disturbance_estimate >= eta0


def test_guard_defaults():
    assert make_yaw_controller('asmibc').bound_guard is True
    assert make_speed_controller('asmibc').bound_guard is True
    assert make_yaw_controller('asmibc_no_adapt').bound_guard is False
    assert make_yaw_controller('ibc').bound_guard is False
    assert make_speed_controller('ibc', bound_guard=True).bound_guard is True
    assert make_yaw_controller('asmibc', bound_guard=False).bound_guard is False
    for c in (make_yaw_controller('asmibc'), make_speed_controller('asmibc')):
        keys = c.diagnostics()
        assert keys['bound_guard_active'] is False and keys['bound_guard_count'] == 0.0


def _worst(log):
    return (float(np.max(np.abs(log.r) / log.yaw_rate_bound)),
            float(np.max(np.abs(log.u) / log.speed_bound)))


@pytest.mark.parametrize('name, seed, duration', [('water_current', 3, 20.0),
                                                  ('cross_domain', 1, 20.0)])
def test_guard_keeps_the_100_hz_mission_inside_its_bounds(name, seed, duration):
    sc = getattr(scenarios, name)()
    kw = {'guidance': 'flos', 'control_period': 0.01, 'seed': seed, 'duration': duration}
    before = run_mission(sc, yaw_params=OFF, speed_params=OFF, **kw)
    after = run_mission(sc, **kw)
    r0, _ = _worst(before)
    r1, u1 = _worst(after)
    assert r0 > 1.02  # the sampled loop without the guard rides over the water bound
    assert r1 < 1.0 and u1 < 1.0


def test_guard_brings_the_40_hz_40_ms_mission_close_to_its_bound():
    kw = {'mission': 'cross_domain'}
    before = mission_metrics(run_mission_delayed('asmibc', 40.0, 0.04, yaw_params=OFF,
                                                 speed_params=OFF, **kw))
    after = mission_metrics(run_mission_delayed('asmibc', 40.0, 0.04, **kw))
    assert before['state_ratio'] > 1.5
    assert after['state_ratio'] < 1.1
    assert after['saturation'] == 0.0


def _delayed_yaw_loop(bound_guard, n_delay, seconds=8.0):
    """Yaw ASMIBC at 100 Hz on r' = T / I + d (1 ms steps), commands n_delay periods late."""
    c = make_yaw_controller('asmibc', bound_guard=bound_guard)
    rng = np.random.default_rng(4)
    psi = r = 0.0
    queue = [0.0] * n_delay
    peak = sat = 0.0
    for k in range(int(seconds * 100)):
        target = 2.0 if (k // 200) % 2 == 0 else -2.0
        queue.append(c.update(psi, r, target, 0.0, 0.01))
        torque = queue.pop(0)
        sat += abs(torque) >= c.max_output
        d = rng.normal(5.0, 1.0)
        for _ in range(10):
            psi += 0.001 * r
            r += 0.001 * (torque / 0.108 + d)
            peak = max(peak, abs(r) / c.bound)
    return peak, sat / (seconds * 100), c.diagnostics()


def test_guard_keeps_a_loop_behind_two_periods_of_delay_inside_its_bound():
    # 20 ms at 100 Hz, not told to the controller: the guard still holds the bound that the
    # law alone crosses; without a delay both are inside, and the guard is hardly needed.
    peak, sat, _ = _delayed_yaw_loop(True, 2)
    peak0, _, _ = _delayed_yaw_loop(False, 2)
    assert peak < 1.0 < peak0 and sat == 0.0
    peak1, sat1, diag1 = _delayed_yaw_loop(True, 0)
    assert peak1 < 1.0 and sat1 == 0.0 and diag1['bound_guard_stood_down'] == 0.0


def test_guard_stands_down_behind_a_delay_it_does_not_know(monkeypatch):
    # 40 ms (four periods) between the measurement and the applied torque, not told to the
    # controller: the guard's one-period model no longer predicts the loop and its
    # corrections arrive late. It stands down instead of locking the torque into a
    # saturated oscillation (what it does when it may not stand down).
    peak, sat, diag = _delayed_yaw_loop(True, 4)
    assert diag['bound_guard_stood_down'] > 0.0
    monkeypatch.setattr(base, 'GUARD_STAND_DOWN', math.inf)
    peak_on, sat_on, diag_on = _delayed_yaw_loop(True, 4)
    assert diag_on['bound_guard_stood_down'] == 0.0
    assert sat < 0.5 * sat_on and peak <= peak_on


@pytest.mark.parametrize('name', ['second_order', 'speed', 'yaw_ground', 'yaw_water'])
@pytest.mark.parametrize('seed', [None, 2])
def test_guard_is_inactive_in_the_paper_control_scenarios_at_1_khz(name, seed):
    sc = getattr(scenarios, name)()
    on = run_control(sc, 'asmibc', seed=seed)
    off = run_control(sc, 'asmibc', dict(OFF), seed=seed)
    np.testing.assert_array_equal(on.data, off.data)


def test_guard_is_inactive_in_the_paper_mission_at_1_khz():
    sc = scenarios.case1()
    on = run_mission(sc, guidance='flos', duration=30.0)
    off = run_mission(sc, guidance='flos', duration=30.0, yaw_params=OFF, speed_params=OFF)
    np.testing.assert_array_equal(on.data, off.data)


_big = st.floats(min_value=-1e100, max_value=1e100, allow_nan=False)
_state = st.one_of(st.floats(-5.0, 5.0), _big)
_dt = st.one_of(st.sampled_from([0.0, 1e-300, 0.001, 0.01, 0.025, 0.3, 1e6]),
                st.floats(0.0, 0.1))


@settings(max_examples=150, deadline=None)
@given(steps=st.lists(st.tuples(_state, _state, _dt, _big), min_size=1, max_size=30),
       loop=st.sampled_from(['yaw', 'speed']), latency=st.sampled_from([0.0, 0.015, 1.0]))
def test_property_guarded_output_is_finite_and_limited(steps, loop, latency):
    if loop == 'yaw':
        c = make_yaw_controller('asmibc', latency=latency)
    else:
        c = make_speed_controller('asmibc', latency=latency)
    for a, b, dt, f in steps:
        if loop == 'yaw':
            out = c.update(a, b, 0.5, 0.0, dt, nominal_accel=f)
        else:
            out = c.update(b, a, dt, nominal_accel=f)
        assert math.isfinite(out) and abs(out) <= c.max_output
        for key, val in c.diagnostics().items():
            if isinstance(val, float):
                assert math.isfinite(val), key


_GUARD_SLOTS = ('_g_x', '_g_u', '_g_ok', '_g_p1', '_g_on', '_g_count', '_g_pred', '_g_ms',
                '_g_down')


def _reference_guarded_step(c, args, x, gain):
    """Return the command and guard state that ``guard_command`` gives after c's law."""
    law = copy.copy(c)
    law.bound_guard = False
    u_law = law.update(*args)
    ref = copy.copy(c)
    ref._bound = law._bound
    dt = args[-3]
    f = GUARD_RATE * (dt + c.latency)
    u, _ = base.guard_command(ref, x, u_law, dt, c.latency, gain,
                              1.0 - (f if f < base.GUARD_MAX else base.GUARD_MAX),
                              args[-1] + c._eta)
    return u, ref


@pytest.mark.parametrize('kind', ['speed', 'yaw'])
@pytest.mark.parametrize('dt, latency', [(0.001, 0.0), (0.01, 0.0), (0.025, 0.03)])
def test_inline_fast_path_equals_guard_command(kind, dt, latency):
    # The updates run the guard's common case inline (a prediction within GUARD_LOWEST of
    # the bound) and call guard_command for the rest: both must give exactly what
    # guard_command gives on the law's own command, with the same guard state after it.
    rng = np.random.default_rng(11 + int(1000 * dt))
    if kind == 'speed':
        c = make_speed_controller('asmibc', latency=latency)
    else:
        c = make_yaw_controller('asmibc', latency=latency)
    taken = {'fast': 0, 'clamped': 0, 'stood_down': 0, 'general': 0}
    x = 0.0
    push = 0.0
    for i in range(3000):
        if i % 400 == 399:
            c.set_bound(float(rng.choice([1.5, 2.5])))
        if i % 150 == 0:
            # A new set-point and a disturbance (pushing towards the bound or not).
            target = float(rng.uniform(-1.2, 1.2))
            push = float(rng.uniform(-10.0, 10.0))
        step = float(rng.choice([dt] * 20 + [0.0, 0.3, 2.0 * dt]))
        b = c.bound
        if rng.random() < 0.002:
            x = float(rng.uniform(-1.05, 1.05)) * b
        if kind == 'speed':
            args = (x, target * b, step, 0.0, 0.0)
            gain = 1.0 / c.mass
        else:
            args = (0.0, x, 0.0, target * b, step, 0.0, 0.0)
            gain = c.input_gain
        lowest = base.GUARD_LOWEST * c.bound
        had_history = c._g_ok and 0.0 < step <= base.GUARD_MAX_STEP
        want, ref = _reference_guarded_step(c, args, x, gain)
        count, down = c._g_count, c._g_down
        got = c.update(*args)
        assert got == want
        # The channel: 0.95 of the modelled input gain, the push and a noise.
        x += step * (0.95 * gain * got + push + float(rng.normal(0.0, 1.0)))
        for name in _GUARD_SLOTS:
            assert getattr(c, name) == getattr(ref, name), name
        if had_history and abs(c._g_pred) <= lowest and c._g_count == count:
            taken['fast'] += 1
        else:
            taken['general'] += 1
        taken['clamped'] += c._g_count - count
        taken['stood_down'] += c._g_down - down
    assert min(taken.values()) > 0, taken
