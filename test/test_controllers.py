# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The controllers of ``cdr_control.control`` against hand-worked values and in closed loop.

The plants are written here, single channel, as in the paper's section 5.2:
x1' = x2, x2' = g u + d (second order and yaw) and u' = F / m1 + d (speed), with a seeded
Gaussian disturbance redrawn every 10 ms and a 1 ms step. The input is held over the step, so
the exact update x1 += dt x2 + dt^2 a / 2, x2 += dt a is what RK4 gives.
"""

import math
import random

from cdr_control.control import (CONTROL_LAWS, default_gains, make_second_order_controller,
                                 make_speed_controller, make_yaw_controller)
from cdr_control.control.barrier import iblf_l1, iblf_value
from cdr_control.geometry import ssa
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

DT = 0.001
CONTRACT_KEYS = {'tracking_error', 'disturbance_estimate', 'sliding_gain', 'bound',
                 'bound_margin', 'saturated', 'bound_violated', 'command'}


class Gaussian:
    """A seeded N(mean, std^2) disturbance, redrawn every ``period`` seconds."""

    def __init__(self, mean, std, seed, period=0.01):
        self.mean, self.std, self.period = mean, std, period
        self.rng = random.Random(seed)
        self.k = -1
        self.value = mean

    def __call__(self, t):
        k = int(t / self.period + 1e-9)
        while self.k < k:
            self.k += 1
            self.value = self.rng.gauss(self.mean, self.std)
        return self.value


def step2(x1, x2, accel, dt=DT):
    """Advance x1' = x2, x2' = accel (held over the step)."""
    return x1 + dt * x2 + 0.5 * dt * dt * accel, x2 + dt * accel


def mean(values):
    return sum(values) / len(values)


# -- hand-worked values ----------------------------------------------------------------------

def _l1_log(z, alpha, k):
    """l1 in the paper's log form, written independently of the code's log1p forms."""
    x = z + alpha
    return k / (2.0 * z) * math.log((k + x) * (k - alpha) / ((k - x) * (k + alpha)))


def test_second_order_asmibc_hand_worked():
    c = make_second_order_controller('asmibc', input_gain=2.0, state_bound=2.0, max_input=100.0,
                                     k0=1.0, k1=10.0, k3=5.0, k_h=2.0, gamma=25.0)
    # z1 = -0.8, alpha1 = 0.9, alpha1' = -0.35, z2 = -0.4, K = 16/15, xi = 0.2, k2 = 2.5.
    x1, x2, yd, ydd, yddd = 0.2, 0.5, 1.0, 0.1, 0.05
    l1 = _l1_log(-0.4, 0.9, 2.0)
    assert l1 == pytest.approx(1.1464373, abs=1e-7)
    K = 4.0 / 3.75
    want = 0.5 * (-10.0 * -0.4 - (-0.8) / K + l1 * -0.35 / K) - 0.5 * 2.5 * -1.0
    assert want == pytest.approx(3.4369126, abs=1e-7)
    assert c.update(x1, x2, yd, ydd, DT, yddd) == pytest.approx(want, rel=1e-12)
    d = c.diagnostics()
    assert d['virtual_control'] == pytest.approx(0.9)
    assert d['rate_error'] == pytest.approx(-0.4)
    assert d['sliding_gain'] == pytest.approx(2.5)
    assert d['barrier_gain'] == pytest.approx(K)
    # eta_hat' = gamma z2 K, explicit Euler.
    assert d['disturbance_estimate'] == pytest.approx(25.0 * -0.4 * K * DT, rel=1e-12)
    # The next step uses that eta_hat: u1 gains -eta_hat / g.
    eta = d['disturbance_estimate']
    assert c.update(x1, x2, yd, ydd, DT, yddd) == pytest.approx(want - eta / 2.0, rel=1e-12)


def test_second_order_asmibc_saturated_virtual_control_and_known_term():
    c = make_second_order_controller('asmibc', input_gain=1.0, state_bound=2.0, max_input=100.0,
                                     k0=1.0, k1=10.0, k3=5.0, k_h=3.0, adaptive=False)
    # z1 = -3: alpha1 = 3 > 0.96 * 2, so alpha1 = 1.92 and alpha1' = 0 (no l1 term).
    x2, f = -0.3, 0.7
    z2 = x2 - 1.92
    K = 4.0 / (4.0 - 0.09)
    k2 = 5.0 * abs(z2) / (1.0 - abs(z2) / 3.0)
    want = -10.0 * z2 - f - (-3.0) / K + k2
    assert c.update(-2.0, x2, 1.0, 0.0, DT, 0.4, nominal_accel=f) == pytest.approx(want)
    assert c.diagnostics()['virtual_control'] == pytest.approx(1.92)
    assert c.diagnostics()['disturbance_estimate'] == 0.0
    # |xi| is clipped at 0.98: a z2 beyond k_h gives k2 = k3 |z2| / 0.02.
    c2 = make_second_order_controller('asmibc', state_bound=2.0, max_input=1e9, k_h=0.5,
                                      adaptive=False)
    c2.update(0.0, 1.5, 0.0, 0.0, DT)
    assert c2.diagnostics()['sliding_gain'] == pytest.approx(5.0 * 1.5 / 0.02)


def test_yaw_asmibc_hand_worked_with_wrap():
    c = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=12.5,
                            k_psi=2.0, k_r1=40.0, k_r3=10.0, k_hr=3.0, gamma_r=30.0)
    psi, r, psi_d, psi_d_dot = 3.0, 0.2, -3.0, 0.1
    e = 6.0 - 2.0 * math.pi          # the short way round: -0.283 rad
    r_d = -2.0 * e + 0.1
    r_d_dot = -2.0 * (r - 0.1)
    e_r = r - r_d
    K = 6.25 / (6.25 - 0.04)
    k2 = 10.0 * abs(e_r) / (1.0 - abs(e_r) / 3.0)
    want = 0.108 * (-40.0 * e_r - e / K + _l1_log(e_r, r_d, 2.5) * r_d_dot / K
                    - k2 * math.copysign(1.0, e_r))
    got = c.update(psi, r, psi_d, psi_d_dot, DT)
    assert got == pytest.approx(want, rel=1e-12)
    assert got > 0.0
    d = c.diagnostics()
    assert d['tracking_error'] == pytest.approx(e)
    assert d['virtual_control'] == pytest.approx(r_d)
    assert d['disturbance_estimate'] == pytest.approx(30.0 * e_r * K * DT)
    # Keyword call with the contract's names, and any branch of the angles.
    c.reset()
    assert c.update(yaw=3.0 - 4.0 * math.pi, yaw_rate=r, desired_yaw=psi_d + 2.0 * math.pi,
                    desired_yaw_rate=psi_d_dot, dt=DT) == pytest.approx(want, rel=1e-9)


def test_speed_asmibc_and_ibc_hand_worked():
    c = make_speed_controller('asmibc', mass=6.5, speed_bound=2.5, max_thrust=1e3,
                              k_u1=10.0, k_u3=5.0, k_hu=2.5, gamma_u=30.0)
    u, ud, ud_dot = 1.2, 1.5, 0.4
    e = -0.3
    K = 6.25 / (6.25 - 1.44)
    lu = _l1_log(e, ud, 2.5)
    k2 = 5.0 * 0.3 / (1.0 - 0.3 / 2.5)
    want = 6.5 * (-10.0 * e + k2 + lu * ud_dot / K)
    assert c.update(u, ud, DT, desired_accel=ud_dot) == pytest.approx(want, rel=1e-12)
    assert c.diagnostics()['disturbance_estimate'] == pytest.approx(30.0 * e * K * DT)
    assert c.diagnostics()['sliding_gain'] == pytest.approx(k2)
    # Constant u_d: no l1 term. eta_hat enters as -m eta_hat.
    eta = c.diagnostics()['disturbance_estimate']
    assert c.update(u, ud, DT) == pytest.approx(6.5 * (-10.0 * e + k2 - eta), rel=1e-12)
    # u_d above 0.96 u_bar is saturated (Lemma 2 needs |u_d| < u_bar).
    c.reset()
    c.update(2.0, 3.0, DT)
    assert c.diagnostics()['desired_speed'] == pytest.approx(2.4)
    assert c.diagnostics()['tracking_error'] == pytest.approx(-1.0)
    assert c.diagnostics()['barrier_error'] == pytest.approx(-0.4)
    ibc = make_speed_controller('ibc', mass=6.5, speed_bound=2.5, max_thrust=1e3, k_u1=10.0)
    assert ibc.update(u, ud, DT) == pytest.approx(6.5 * -10.0 * e)
    assert ibc.update(u, ud, DT, desired_accel=ud_dot) == pytest.approx(
        6.5 * (-10.0 * e + lu * ud_dot / K))
    assert ibc.diagnostics()['disturbance_estimate'] == 0.0


def test_second_order_ibc_hand_worked():
    c = make_second_order_controller('ibc', input_gain=2.0, state_bound=2.0, max_input=100.0,
                                     k0=1.0, k1=10.0)
    l1 = _l1_log(-0.4, 0.9, 2.0)
    K = 4.0 / 3.75
    want = 0.5 * (-10.0 * -0.4 - (-0.8) / K + l1 * -0.35 / K)
    for _ in range(3):      # no internal state
        assert c.update(0.2, 0.5, 1.0, 0.1, DT, 0.05) == pytest.approx(want, rel=1e-12)


def test_smc_hand_worked():
    c = make_second_order_controller('smc', input_gain=2.0, state_bound=2.0, max_input=100.0,
                                     c=1.5, lam=4.0, k_s=2.0, phi=0.1)
    # s = (x2 - y_d') + c z1 = (0.5 - 0.1) + 1.5 * (-0.8) = -0.8: sat(s / phi) = -1.
    want = 0.5 * (0.05 - 1.5 * 0.4 - 4.0 * -0.8 + 2.0)
    assert c.update(0.2, 0.5, 1.0, 0.1, DT, 0.05) == pytest.approx(want)
    # Inside the boundary layer: s = 0.02, sat = 0.2.
    want = 0.5 * (0.0 - 1.5 * 0.02 - 4.0 * 0.02 - 2.0 * 0.2)
    assert c.update(1.0, 0.12, 1.0, 0.1, DT) == pytest.approx(want)
    sp = make_speed_controller('smc', mass=6.5, max_thrust=1e3, lam=10.0, k_s=1.0, phi=0.05)
    assert sp.update(1.9, 2.0, DT, desired_accel=0.2) == pytest.approx(
        6.5 * (0.2 + 10.0 * 0.1 + 1.0))


def test_pid_hand_worked():
    c = make_second_order_controller('pid', input_gain=2.0, state_bound=2.0, max_input=100.0,
                                     k_p=3.0, k_i=1.0, k_d=2.0)
    assert c.update(0.2, 0.5, 1.0, 0.1, DT) == pytest.approx(0.5 * (2.4 - 0.8))
    # The integral of z1 = -0.8 over one step now acts.
    assert c.update(0.2, 0.5, 1.0, 0.1, DT) == pytest.approx(0.5 * (2.4 + 0.8 * DT - 0.8))
    assert c.diagnostics()['integral'] == pytest.approx(-1.6 * DT)
    assert c.diagnostics()['disturbance_estimate'] == pytest.approx(-1.6 * DT)
    sp = make_speed_controller('pid', mass=6.5, max_thrust=1e3, k_p=10.0, k_i=10.0)
    assert sp.update(1.9, 2.0, DT) == pytest.approx(6.5)
    assert sp.update(1.9, 2.0, DT) == pytest.approx(6.5 * (1.0 + 10.0 * 0.1 * DT))


# -- gains per control period (docs/delay.md) ------------------------------------------------

def test_yaw_gains_are_capped_per_control_period():
    # At 40 Hz: (k_r1 + k_r3) dt = 50 * 0.025 = 1.25 > 0.15, so both are scaled by 0.12
    # (4.8 and 1.2); gamma K dt^2 = 30 * 1.0064 * 6.25e-4 > 0.015, so the adaptation rate
    # gamma K is 0.015 / dt^2 = 24; r_d is saturated at 1 - min(10 dt, 0.2) = 0.8 of the bound.
    dt = 0.025
    c = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3)
    psi, r, psi_d, psi_d_dot = 0.0, 0.2, 0.2, 0.1
    e = -0.2
    r_d = -2.0 * e + 0.1
    e_r = r - r_d
    r_d_dot = -2.0 * (r - 0.1)
    K = 6.25 / (6.25 - 0.04)
    k2 = 1.2 * abs(e_r) / (1.0 - abs(e_r) / 3.0)
    want = 0.108 * (-4.8 * e_r - e / K + _l1_log(e_r, r_d, 2.5) * r_d_dot / K
                    - k2 * math.copysign(1.0, e_r))
    assert c.update(psi, r, psi_d, psi_d_dot, dt) == pytest.approx(want, rel=1e-12)
    assert c.disturbance_estimate == pytest.approx(24.0 * e_r * dt, rel=1e-12)
    # The same law without the caps: the paper's gains at any rate.
    raw = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3,
                              period_caps=False)
    k2 = 10.0 * abs(e_r) / (1.0 - abs(e_r) / 3.0)
    want_raw = 0.108 * (-40.0 * e_r - e / K + _l1_log(e_r, r_d, 2.5) * r_d_dot / K
                        - k2 * math.copysign(1.0, e_r))
    assert raw.update(psi, r, psi_d, psi_d_dot, dt) == pytest.approx(want_raw, rel=1e-12)
    assert raw.disturbance_estimate == pytest.approx(30.0 * K * e_r * dt, rel=1e-12)
    # latency adds to dt in the caps (dt 10 ms + 15 ms = the 40 Hz caps); eta integrates dt.
    lat = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3,
                              latency=0.015)
    assert lat.update(psi, r, psi_d, psi_d_dot, 0.01) == pytest.approx(want, rel=1e-12)
    assert lat.disturbance_estimate == pytest.approx(24.0 * e_r * 0.01, rel=1e-12)
    # At 1 kHz nothing is capped: 50 * 0.001 < 0.15 (the paper's scenarios are unchanged).
    fast = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3)
    slow = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3,
                               period_caps=False)
    args = (psi, r, psi_d, psi_d_dot, DT)
    for _ in range(5):
        assert fast.update(*args) == slow.update(*args)
    assert fast.disturbance_estimate == slow.disturbance_estimate


@pytest.mark.parametrize('dt, fraction', [(0.001, 0.96), (0.01, 0.9), (0.025, 0.8),
                                          (0.1, 0.8)])
def test_virtual_control_margin_grows_with_the_control_period(dt, fraction):
    c = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=1e3)
    c.update(0.0, 0.0, 2.0, 0.0, dt)                  # r_d = -2 * -2 = 4 rad/s, saturated
    d = c.diagnostics()
    assert d['virtual_control'] == pytest.approx(fraction * 2.5)
    assert d['virtual_control_saturated'] is True
    # An explicit margin larger than the period's wins.
    wide = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=1e3, alpha_margin=0.3)
    wide.update(0.0, 0.0, 2.0, 0.0, dt)
    assert wide.diagnostics()['virtual_control'] == pytest.approx(0.7 * 2.5)


def test_speed_gains_are_capped_per_control_period():
    # (k_u1 + k_u3) dt = 15 * 0.025 > 0.15: scaled by 0.4 to 4 and 2.
    dt = 0.025
    c = make_speed_controller('asmibc', mass=6.5, speed_bound=2.5, max_thrust=1e3)
    e = -0.3
    K = 6.25 / (6.25 - 1.44)
    k2 = 2.0 * 0.3 / (1.0 - 0.3 / 2.5)
    assert c.update(1.2, 1.5, dt) == pytest.approx(6.5 * (-4.0 * e + k2), rel=1e-12)
    # gamma K dt^2 = 30 * 1.3 * 6.25e-4 = 0.024 > 0.015: the rate is 24.
    assert c.disturbance_estimate == pytest.approx(24.0 * e * dt, rel=1e-12)
    assert 30.0 * K * dt * dt > 0.015
    raw = make_speed_controller('asmibc', mass=6.5, speed_bound=2.5, max_thrust=1e3,
                                period_caps=False)
    k2 = 5.0 * 0.3 / (1.0 - 0.3 / 2.5)
    assert raw.update(1.2, 1.5, dt) == pytest.approx(6.5 * (-10.0 * e + k2), rel=1e-12)
    assert raw.disturbance_estimate == pytest.approx(30.0 * K * e * dt, rel=1e-12)


def test_soft_push_is_capped_per_control_period():
    # r = 2.6 > 2.5: the push -k_soft (r - 0.9 r_bar) with k_soft at most 0.5 / dt = 20.
    dt = 0.025
    for caps, k_soft in ((True, 20.0), (False, 100.0)):
        c = make_yaw_controller('ibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=1e3,
                                k_r1=0.01, period_caps=caps)
        got = c.update(0.0, 2.6, 0.0, 0.0, dt)
        assert c.diagnostics()['bound_violated']
        assert got == pytest.approx(-0.108 * k_soft * (2.6 - 2.25), rel=1e-12)


def test_eta_hat_is_held_while_a_saturated_r_d_is_being_reached():
    # 40 Hz, r_d saturated at +2 rad/s and r = 0 short of it: eta_hat is held for
    # alpha_hold = 1.5 s (the rise of a large step), then adapts (a wrong estimate that keeps
    # r short of r_d is corrected).
    dt = 0.025
    c = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=1e3)
    assert c.alpha_hold == 1.5
    etas = []
    for _ in range(70):
        c.update(0.0, 0.0, 2.0, 0.0, dt)
        etas.append(c.disturbance_estimate)
    assert all(v == 0.0 for v in etas[:60]) and etas[60] < 0.0
    # Beyond the saturated r_d (towards the bound) it adapts at once.
    c.reset()
    c.update(0.0, 2.1, 2.0, 0.0, dt)
    assert c.disturbance_estimate > 0.0
    # An unsaturated r_d resets the hold time.
    c.reset()
    for _ in range(50):
        c.update(0.0, 0.0, 2.0, 0.0, dt)
    c.update(0.0, 0.0, 0.0, 0.0, dt)
    for _ in range(50):
        c.update(0.0, 0.0, 2.0, 0.0, dt)
        assert c.disturbance_estimate == 0.0
    # At 1 kHz the rate gains are not capped and nothing is held (the paper's law).
    fast = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=1e3)
    fast.update(0.0, 0.0, 2.0, 0.0, DT)
    assert fast.disturbance_estimate < 0.0


def test_new_keywords_are_validated():
    for name, bad in (('alpha_margin', [0.0, 1.0, 1.5, -0.1, math.nan]),
                      ('alpha_hold', [0.0, -1.0, math.inf]),
                      ('latency', [-0.01, math.nan, math.inf])):
        for v in bad:
            with pytest.raises(ValueError, match=name):
                make_yaw_controller('asmibc', **{name: v})
    c = make_yaw_controller('ibc', alpha_margin=0.5, latency=0.0)
    assert c.alpha_margin == pytest.approx(0.5) and c.latency == 0.0
    assert make_speed_controller('asmibc', latency=0.02).latency == 0.02
    with pytest.raises(ValueError, match='unknown gain'):
        make_speed_controller('asmibc', alpha_margin=0.1)


@pytest.mark.parametrize('loop, authority', [('speed', 25.0 / 6.5), ('yaw', 12.5 / 0.108),
                                             ('second_order', 20.0)])
def test_disturbance_estimate_can_be_set_as_a_prior(loop, authority):
    make = {'speed': make_speed_controller, 'yaw': make_yaw_controller,
            'second_order': make_second_order_controller}[loop]
    c = make('asmibc')
    assert c.set_disturbance_estimate(-3.0) is True
    assert c.disturbance_estimate == -3.0
    assert c.set_disturbance_estimate(1e9) is True          # clipped to eta_max
    assert c.disturbance_estimate == pytest.approx(authority)
    with pytest.raises(ValueError, match='value'):
        c.set_disturbance_estimate(math.nan)
    assert c.disturbance_estimate == pytest.approx(authority)
    # The next step starts from it: u1 carries -eta_hat / g.
    fresh = make('asmibc', eta_max=100.0)
    primed = make('asmibc', eta_max=100.0)
    primed.set_disturbance_estimate(2.0)
    args = (1.0, 1.2, DT) if loop == 'speed' else (0.1, 0.2, 0.3, 0.0, DT)
    gain = 6.5 if loop == 'speed' else (0.108 if loop == 'yaw' else 1.0)
    assert primed.update(*args) == pytest.approx(fresh.update(*args) - 2.0 * gain)
    for law in ('asmibc_no_adapt', 'ibc', 'smc', 'pid'):
        other = make(law)
        assert other.set_disturbance_estimate(2.0) is False
        assert other.disturbance_estimate == 0.0


def test_output_is_saturated_and_flagged():
    c = make_yaw_controller('asmibc', max_torque=0.5)
    assert c.update(0.0, 0.0, 2.0, 0.0, DT) == 0.5
    assert c.diagnostics()['saturated'] is True
    assert c.diagnostics()['command'] == 0.5
    assert make_speed_controller('pid', max_thrust=3.0).update(0.0, 2.0, DT) == 3.0


# -- Lyapunov decrease -----------------------------------------------------------------------

def test_asmibc_lyapunov_function_decreases_along_a_trajectory():
    # math.md 5.2: V2 = z1^2/2 + V(z2, alpha1) + (eta_hat - eta)^2 / (2 gamma) and
    # V2' = -k0 z1^2 - k1 K z2^2 - K k2 |z2| <= 0 for a constant eta.
    k0, k1, k3, kh, gamma, g, bound, eta = 1.0, 4.0, 2.0, 3.0, 25.0, 1.5, 2.0, 1.2
    c = make_second_order_controller('asmibc', input_gain=g, state_bound=bound,
                                     max_input=1e6, k0=k0, k1=k1, k3=k3, k_h=kh, gamma=gamma)
    x1, x2 = 0.8, -0.5
    v2, v2_dot_model = [], []
    for i in range(6000):
        t = i * DT
        yd, ydd, yddd = 0.6 * math.sin(1.3 * t), 0.78 * math.cos(1.3 * t), \
            -1.014 * math.sin(1.3 * t)
        eta_hat = c.disturbance_estimate
        u = c.update(x1, x2, yd, ydd, DT, yddd)
        d = c.diagnostics()
        assert not d['saturated'] and abs(d['virtual_control']) < 0.96 * bound
        z1, z2, alpha, K = d['tracking_error'], d['rate_error'], d['virtual_control'], \
            d['barrier_gain']
        v2.append(0.5 * z1 * z1 + iblf_value(z2, alpha, bound)
                  + (eta_hat - eta) ** 2 / (2.0 * gamma))
        v2_dot_model.append(-k0 * z1 * z1 - k1 * K * z2 * z2 - K * d['sliding_gain'] * abs(z2))
        x1, x2 = step2(x1, x2, g * u + eta)
        assert abs(x2) < bound
    v2 = np.array(v2)
    fd = np.diff(v2) / DT
    # The forward difference sits half a step later: compare with the midpoint of the model.
    model = np.array(v2_dot_model)
    model = 0.5 * (model[1:] + model[:-1])
    assert v2[0] > 0.4
    assert np.all(fd <= 1e-6)
    # O(dt) left: the command is held over the step and eta_hat is integrated with Euler
    # (the literal "+2 alpha1'" reading of the paper would be off by ~0.8).
    np.testing.assert_allclose(fd, model, rtol=0.0, atol=3e-3)
    assert v2[-1] < 1e-4 * v2[0]


# -- closed loop on the paper's section 5.2 scenarios ----------------------------------------

def run_second_order_scenario(law):
    c = make_second_order_controller(law, input_gain=1.0, state_bound=2.0, max_input=20.0)
    x1 = x2 = 0.0
    xs, etas, cmds = [], [], []
    for i in range(40000):
        t = i * DT
        u = c.update(x1, x2, 1.0, 0.0, DT)
        cmds.append(u)
        x1, x2 = step2(x1, x2, u + (3.0 if t >= 20.0 else 0.0))
        xs.append((x1, x2))
        etas.append(c.disturbance_estimate)
    return np.array(xs), np.array(etas), np.array(cmds)


def test_asmibc_second_order_scenario():
    xs, etas, cmds = run_second_order_scenario('asmibc')
    assert np.abs(xs[:, 1]).max() < 2.0
    assert np.all(np.isfinite(cmds)) and np.abs(cmds).max() <= 20.0
    # Converged before the step and within 6 s after it (paper, Figure 11).
    np.testing.assert_allclose(xs[15000:20000, 0], 1.0, atol=2e-3)
    np.testing.assert_allclose(xs[26000:, 0], 1.0, atol=1e-2)
    np.testing.assert_allclose(etas[19000:20000], 0.0, atol=1e-3)
    np.testing.assert_allclose(etas[35000:], 3.0, atol=1e-3)


def run_speed_scenario(law, seed=1):
    c = make_speed_controller(law, mass=6.5, speed_bound=2.5, max_thrust=25.0)
    ground, water = Gaussian(-0.5, 0.1, seed), Gaussian(-3.0, 0.5, seed + 100)
    u = 0.0
    us, etas, cmds = [], [], []
    for i in range(30000):
        t = i * DT
        on_water = t >= 15.0
        m1, d, ud = (7.5, water(t), 1.0) if on_water else (6.5, ground(t), 2.0)
        f = c.update(u, ud, DT)
        cmds.append(f)
        u += DT * (f / m1 + d)
        us.append(u)
        etas.append(c.disturbance_estimate)
    return np.array(us), np.array(etas), np.array(cmds)


@pytest.mark.parametrize('seed', [1, 2])
def test_asmibc_speed_scenario(seed):
    us, etas, cmds = run_speed_scenario('asmibc', seed)
    assert np.abs(us).max() < 2.5
    assert np.all(np.isfinite(cmds)) and np.abs(cmds).max() <= 25.0
    assert abs(mean(us[12000:15000]) - 2.0) < 0.01
    assert abs(mean(us[27000:]) - 1.0) < 0.01
    # eta_hat -> the disturbance the 6.5 kg model sees: d on the ground, d * 7.5 / 6.5 on water.
    assert mean(etas[10000:15000]) == pytest.approx(-0.5, abs=0.05)
    assert mean(etas[25000:]) == pytest.approx(-3.0 * 7.5 / 6.5, abs=0.1)


def run_yaw_scenario(law, water, seed=2, **gains):
    bound = 1.5 if water else 2.5
    inertia = 0.158 if water else 0.108          # the controller assumes 0.108
    c = make_yaw_controller(law, inertia=0.108, yaw_rate_bound=bound, max_torque=12.5, **gains)
    dist = Gaussian(-5.0 if water else 5.0, 1.0, seed)
    first, second = (1.0, -1.0) if water else (-1.0, 1.0)
    psi = r = 0.0
    rows, etas, cmds = [], [], []
    for i in range(30000):
        t = i * DT
        psi_d = first if t < 15.0 else second
        torque = c.update(psi, r, psi_d, 0.0, DT)
        cmds.append(torque)
        psi, r = step2(psi, r, torque / inertia + dist(t))
        rows.append((psi, r, psi_d))
        etas.append(c.disturbance_estimate)
    return np.array(rows), np.array(etas), np.array(cmds)


@pytest.mark.parametrize('water', [False, True], ids=['ground', 'water'])
@pytest.mark.parametrize('seed', [2, 3])
def test_asmibc_yaw_scenarios(water, seed):
    rows, etas, cmds = run_yaw_scenario('asmibc', water, seed)
    bound = 1.5 if water else 2.5
    assert np.abs(rows[:, 1]).max() < bound
    assert np.all(np.isfinite(cmds)) and np.abs(cmds).max() <= 12.5
    err = np.abs(rows[:, 0] - rows[:, 2])
    assert err[12000:15000].max() < 0.01 and err[27000:].max() < 0.01
    # Water: the 0.108 kg m^2 model sees d * 0.158 / 0.108.
    want = -5.0 * 0.158 / 0.108 if water else 5.0
    assert mean(etas[10000:15000]) == pytest.approx(want, abs=0.25)
    assert mean(etas[25000:]) == pytest.approx(want, abs=0.25)


# -- anti-windup -----------------------------------------------------------------------------

def test_no_windup_through_a_long_saturation():
    # 2 N cannot hold 2 m/s against 0.5 m/s^2 of drag: F stays at +2 N for 20 s. eta_hat
    # must not run down (that would deepen the saturation) and must stay bounded.
    for law in ('asmibc', 'pid'):
        c = make_speed_controller(law, mass=6.5, speed_bound=2.5, max_thrust=2.0)
        u, peak = 0.0, 0.0
        for i in range(40000):
            if i == 20000:
                c.max_output = 25.0            # the actuator recovers
            f = c.update(u, 2.0, DT)
            if i < 20000:
                assert f == 2.0 and c.diagnostics()['saturated']
                assert c.diagnostics()['disturbance_estimate'] == 0.0
            u += DT * (f / 6.5 - 0.5)
            if i >= 20000:
                peak = max(peak, u)
        assert peak < 2.3, law
        assert abs(u - 2.0) < 0.01, law


def test_yaw_no_windup_through_a_long_saturation():
    # A damped yaw plant r' = T/I + d - 5 r with d = -5 rad/s^2 and only 0.2 N m of torque
    # (1.85 rad/s^2): T sits at +0.2 N m for 3 s with r inside the bound (about -0.63).
    c = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=0.2)
    psi = r = 0.0
    worst = 0.0
    for i in range(10000):
        if i == 3000:
            c.max_output = 12.5
        torque = c.update(psi, r, 1.0, 0.0, DT)
        if i < 3000:
            assert torque == 0.2 and not c.diagnostics()['bound_violated']
            assert c.disturbance_estimate == 0.0
        else:
            worst = max(worst, abs(r))
        psi, r = step2(psi, r, torque / 0.108 - 5.0 - 5.0 * r)
    assert worst < 2.5
    assert abs(ssa(psi - 1.0)) < 0.01


def test_adaptation_is_frozen_while_the_bound_is_violated():
    for r, frozen in ((2.6, True), (2.4, False)):
        c = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=1e3)
        c.update(0.0, r, 0.0, 0.0, DT)
        assert not c.diagnostics()['saturated']
        assert c.diagnostics()['bound_violated'] is frozen
        assert (c.disturbance_estimate == 0.0) is frozen


def test_pid_integral_is_bounded_by_the_actuator_authority():
    c = make_second_order_controller('pid', input_gain=2.0, max_input=20.0, k_p=0.01,
                                     k_i=1.0, k_d=0.01)
    c.update(0.0, 0.0, 1.0, 0.0, 1e6)        # one huge step, unsaturated direction
    assert abs(c.diagnostics()['disturbance_estimate']) == pytest.approx(2.0 * 20.0)
    s = make_speed_controller('pid', mass=6.5, max_thrust=25.0, k_p=0.01, k_i=2.0)
    s.update(2.0, 1.0, 1e6)
    assert abs(s.diagnostics()['disturbance_estimate']) == pytest.approx(25.0 / 6.5)


def test_eta_hat_is_clipped_to_eta_max():
    c = make_yaw_controller('asmibc', eta_max=2.0)
    psi = r = 0.0
    seen = []
    for i in range(20000):
        torque = c.update(psi, r, 0.5, 0.0, DT)
        psi, r = step2(psi, r, torque / 0.108 + 5.0)
        seen.append(c.disturbance_estimate)
    assert max(abs(v) for v in seen) <= 2.0
    assert seen[-1] == pytest.approx(2.0)
    assert abs(r) < 2.5


def test_default_eta_max_is_the_actuator_authority():
    c = make_yaw_controller('asmibc', inertia=0.108, max_torque=1.0)
    for _ in range(200000):
        c.update(0.0, -2.4, 0.0, 0.0, 0.01)      # a persistent error, unsaturated direction
    assert abs(c.disturbance_estimate) <= 1.0 / 0.108 + 1e-9


# -- soft-constraint fallback and run-time bounds --------------------------------------------

@pytest.mark.parametrize('law', ['asmibc', 'asmibc_no_adapt', 'ibc'])
def test_state_beyond_the_bound_is_pushed_back(law):
    # Yaw rate started at 1.2x the bound, against the ground disturbance.
    c = make_yaw_controller(law, yaw_rate_bound=2.5, max_torque=12.5)
    dist = Gaussian(5.0, 1.0, 4)
    psi, r = 0.0, 3.0
    first = c.update(psi, r, 0.0, 0.0, DT)
    assert math.isfinite(first) and -12.5 <= first < 0.0
    d = c.diagnostics()
    assert d['bound_violated'] and d['bound_margin'] < 0.0
    eta0 = c.disturbance_estimate
    inside_at = None
    for i in range(3000):
        torque = c.update(psi, r, 0.0, 0.0, DT)
        assert math.isfinite(torque) and abs(torque) <= 12.5
        if c.diagnostics()['bound_violated']:
            assert c.disturbance_estimate == eta0          # adaptation frozen
        psi, r = step2(psi, r, torque / 0.108 + dist(i * DT))
        if inside_at is None and abs(r) < 2.5:
            inside_at = i
        if inside_at is not None:
            assert abs(r) < 2.5
    assert inside_at is not None and inside_at * DT < 0.05


def test_speed_and_second_order_beyond_the_bound():
    c = make_speed_controller('asmibc', speed_bound=2.5, max_thrust=25.0)
    u = 3.0
    for i in range(2000):
        f = c.update(u, 2.0, DT)
        assert math.isfinite(f) and abs(f) <= 25.0
        if i == 0:
            assert f == -25.0 and c.diagnostics()['bound_violated']
        u += DT * (f / 6.5 - 0.5)
    assert abs(u - 2.0) < 0.05
    so = make_second_order_controller('asmibc', state_bound=2.0, max_input=20.0)
    x1, x2 = 0.0, -2.4
    for i in range(3000):
        v = so.update(x1, x2, 1.0, 0.0, DT)
        assert math.isfinite(v) and abs(v) <= 20.0
        x1, x2 = step2(x1, x2, v)
        if i > 200:
            assert abs(x2) < 2.0
    # Without the fallback the clipped law is still finite and bounded.
    raw = make_second_order_controller('ibc', state_bound=2.0, soft_constraint=False)
    assert abs(raw.update(0.0, 50.0, 1.0, 0.0, DT)) <= 20.0


def test_bound_tightened_while_above_the_new_bound():
    # A domain switch: 2.5 -> 1.5 rad/s while spinning at about 2.4 rad/s.
    c = make_yaw_controller('asmibc', yaw_rate_bound=2.5, max_torque=12.5)
    dist = Gaussian(5.0, 1.0, 5)
    psi = r = 0.0
    bounds = []
    for i in range(6000):
        t = i * DT
        if i == 3000:
            assert r > 2.3
            c.set_bound(1.5)
            assert c.bound_target == 1.5 and c.bound == 2.5     # not instantly
        torque = c.update(psi, r, 2.4 * t, 2.4, DT)
        d = c.diagnostics()
        assert math.isfinite(torque) and abs(torque) <= 12.5
        assert not d['bound_violated']
        assert d['bound'] >= abs(r)
        bounds.append(d['bound'])
        psi, r = step2(psi, r, torque / 0.108 + dist(t))
        if i > 4500:
            assert abs(r) < 1.5
    b = np.array(bounds)
    assert np.all(np.diff(b) <= 1e-12)                           # monotone
    assert np.all(np.diff(b) >= -2.0 * DT - 1e-12)               # rate limited
    assert b[-1] == 1.5


def test_bound_follower_reaches_the_target_with_a_law_that_cannot_pull_in():
    # IBC has a static error against a 5 rad/s^2 disturbance, so the state sits above the
    # saturated r_d; the bound still creeps down and the fallback keeps the state bounded.
    c = make_yaw_controller('ibc', yaw_rate_bound=2.5, max_torque=12.5)
    psi = r = 0.0
    for i in range(12000):
        t = i * DT
        if i == 3000:
            c.set_bound(1.5)
        torque = c.update(psi, r, 2.4 * t, 2.4, DT)
        assert math.isfinite(torque)
        psi, r = step2(psi, r, torque / 0.108 + 5.0)
    assert c.bound == 1.5
    assert abs(r) < 1.5 * 1.02


def test_loosening_is_rate_limited_and_immediate_is_immediate():
    c = make_speed_controller('asmibc', speed_bound=1.0)
    c.set_bound(2.0)
    c.update(0.5, 0.5, 0.1)
    assert c.bound == pytest.approx(1.2)
    c.set_bound(1.5, immediate=True)
    assert c.bound == 1.5
    c.set_bound(0.5)
    c.reset()
    assert c.bound == 0.5
    for bad in (0.0, -1.0, math.nan, math.inf, 'x'):
        with pytest.raises(ValueError, match='speed_bound'):
            c.set_bound(bad)


# -- interface, validation, reset ------------------------------------------------------------

FACTORIES = {
    'speed': lambda law, **kw: make_speed_controller(law, **kw),
    'yaw': lambda law, **kw: make_yaw_controller(law, **kw),
    'second_order': lambda law, **kw: make_second_order_controller(law, **kw),
}


def _call(loop, c, a, b, dt, extra=0.0):
    if loop == 'speed':
        return c.update(a, b, dt, extra)
    return c.update(a, b, 0.3, extra, dt)


@pytest.mark.parametrize('loop', list(FACTORIES))
@pytest.mark.parametrize('law', CONTROL_LAWS)
def test_diagnostics_keys_and_reset(loop, law):
    c = FACTORIES[loop](law)
    assert c.law == law
    for _ in range(50):
        _call(loop, c, 0.2, 0.5, DT, 0.1)
    d = c.diagnostics()
    assert CONTRACT_KEYS <= set(d)
    for key, value in d.items():
        assert isinstance(value, (float, bool)), key
    assert d['bound_margin'] == pytest.approx(d['bound'] - abs(0.2 if loop == 'speed' else 0.5))
    first = FACTORIES[loop](law)
    want = _call(loop, first, 0.2, 0.5, DT, 0.1)
    c.reset()
    assert c.diagnostics()['disturbance_estimate'] == 0.0
    assert _call(loop, c, 0.2, 0.5, DT, 0.1) == want


@pytest.mark.parametrize('loop', list(FACTORIES))
@pytest.mark.parametrize('law', ['asmibc', 'ibc', 'smc', 'pid'])
def test_gains_are_validated_with_their_names(loop, law):
    for name, value in default_gains(loop, law).items():
        allows_zero = name in ('k_i', 'k_d')
        bad = [-1.0, math.nan, math.inf, True, 'x'] + ([] if allows_zero else [0.0])
        for v in bad:
            with pytest.raises(ValueError, match=name):
                FACTORIES[loop](law, **{name: v})
        FACTORIES[loop](law, **{name: value * 2.0})
    with pytest.raises(ValueError, match='unknown gain'):
        FACTORIES[loop](law, k9=1.0)
    with pytest.raises(ValueError, match='law'):
        FACTORIES[loop]('lqr')


def test_aliases_other_laws_gains_and_no_adapt():
    yc = make_yaw_controller('asmibc', k_psi=3.0, k_r1=20.0)
    assert (yc.k0, yc.k1) == (3.0, 20.0)
    with pytest.raises(ValueError, match='twice'):
        make_yaw_controller('asmibc', k_psi=3.0, k0=3.0)
    # A config holding every law's gains drives any law.
    pid = make_yaw_controller('pid', k_psi=3.0, k_r1=20.0, k_p=5.0)
    assert pid.k_p == 5.0
    sc = make_speed_controller('asmibc', k_u1=7.0, gamma_u=20.0)
    assert (sc.k1, sc.gamma) == (7.0, 20.0)
    na = make_speed_controller('asmibc_no_adapt')
    assert na.adaptive is False and na.law == 'asmibc_no_adapt'
    assert make_speed_controller('asmibc', adaptive=False).law == 'asmibc_no_adapt'
    with pytest.raises(ValueError, match='adaptive'):
        make_speed_controller('asmibc_no_adapt', adaptive=True)
    for bad in ({'inertia': 0.0}, {'yaw_rate_bound': -1.0}, {'max_torque': math.nan}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            make_yaw_controller('asmibc', **bad)


@pytest.mark.parametrize('loop', list(FACTORIES))
@pytest.mark.parametrize('law', CONTROL_LAWS)
def test_non_finite_input_is_refused(loop, law):
    c = FACTORIES[loop](law)
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError):
            _call(loop, c, bad, 0.5, DT)
        with pytest.raises(ValueError):
            _call(loop, c, 0.2, bad, DT)
        with pytest.raises(ValueError, match='dt'):
            _call(loop, c, 0.2, 0.5, bad)
    with pytest.raises(ValueError, match='dt'):
        _call(loop, c, 0.2, 0.5, -DT)
    # The state is untouched by a refused call.
    assert math.isfinite(_call(loop, c, 0.2, 0.5, DT))


# -- property tests: finite output everywhere ------------------------------------------------

_BOUND = {'speed': 2.5, 'yaw': 2.5, 'second_order': 2.0}
_LIMIT = {'speed': 25.0, 'yaw': 12.5, 'second_order': 20.0}


def _special(bound):
    return st.sampled_from([0.0, bound, -bound, bound * (1 - 1e-12), -bound * (1 + 1e-12),
                            bound * 1.2, -bound * 1e3, 1e-300, -1e300, 1e300, 1e100])


_value = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
_dt = st.one_of(st.sampled_from([0.0, 1e-12, 1e-6, 1e-3, 0.1, 10.0, 1e3, 1e6]),
                st.floats(min_value=0.0, max_value=1e6))


def _steps(bound):
    v = st.one_of(_value, _special(bound), st.floats(-3 * bound, 3 * bound))
    return st.lists(st.tuples(v, v, v, v, v, _dt), min_size=1, max_size=12)


@pytest.mark.parametrize('loop', list(FACTORIES))
@pytest.mark.parametrize('law', CONTROL_LAWS)
def test_property_finite_output_for_finite_input(loop, law):
    bound, limit = _BOUND[loop], _LIMIT[loop]

    @settings(max_examples=60, deadline=None)
    @given(steps=_steps(bound), new_bound=st.floats(min_value=0.01, max_value=10.0))
    def check(steps, new_bound):
        c = FACTORIES[loop](law)
        for k, (a, b, yd, ydd, yddd, dt) in enumerate(steps):
            if k == len(steps) // 2:
                c.set_bound(new_bound)
            if loop == 'speed':
                out = c.update(a, b, dt, ydd, yddd)
            else:
                out = c.update(a, b, yd, ydd, dt, yddd, yddd)
            assert math.isfinite(out) and abs(out) <= limit
            for key, val in c.diagnostics().items():
                if isinstance(val, float):
                    assert math.isfinite(val), key
            assert c.bound > 0.0

    check()


@settings(max_examples=200, deadline=None)
@given(psi=_value, r=st.floats(-10.0, 10.0), psi_d=_value)
def test_property_yaw_error_is_wrapped(psi, r, psi_d):
    c = make_yaw_controller('pid', k_i=0.0)
    c.update(psi, r, psi_d, 0.0, DT)
    e = c.diagnostics()['tracking_error']
    assert -math.pi <= e <= math.pi
    if abs(psi) < 1e6 and abs(psi_d) < 1e6:
        assert e == pytest.approx(ssa(psi - psi_d), abs=1e-6) or abs(abs(e) - math.pi) < 1e-6


def test_l1_inline_matches_barrier_module():
    # The per-step code uses a one-log1p form of l1; check it against barrier.iblf_l1 through
    # the IBC command (u = (1/g)[-k1 z2 - z1/K + l1 alpha1'/K]).
    rng = random.Random(12)
    for _ in range(200):
        bound = rng.uniform(0.5, 3.0)
        c = make_second_order_controller('ibc', input_gain=1.0, state_bound=bound,
                                         max_input=1e9, k0=1.0, k1=2.0)
        x2 = rng.uniform(-0.95, 0.95) * bound
        z1 = rng.uniform(-0.5, 0.5) * bound
        ydd = rng.uniform(-0.3, 0.3) * bound
        yddd = rng.uniform(-1.0, 1.0)
        alpha = -z1 + ydd
        alpha_dot = -(x2 - ydd) + yddd
        z2 = x2 - alpha
        inv_k = (bound * bound - x2 * x2) / (bound * bound)
        want = -2.0 * z2 - z1 * inv_k + iblf_l1(z2, alpha, bound) * alpha_dot * inv_k
        got = c.update(z1, x2, 0.0, ydd, DT, yddd)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('law', CONTROL_LAWS)
def test_yaw_update_is_the_second_order_law_under_the_yaw_names(law):
    # The yaw update is the second-order law's own code with the contract's argument names
    # (no wrapper call per step): same outputs as ``step`` on a twin, keywords accepted,
    # the second-order names refused.
    a = make_yaw_controller(law)
    b = make_yaw_controller(law)
    names = ('yaw', 'yaw_rate', 'desired_yaw', 'desired_yaw_rate', 'dt', 'desired_yaw_accel',
             'nominal_accel')
    assert type(a).update.__code__.co_varnames[1:8] == names
    rng = np.random.default_rng(5)
    for _ in range(300):
        args = [float(v) for v in rng.normal(0.0, 1.5, 7)]
        args[4] = 0.01
        kw = dict(zip(names, args))
        assert a.update(**kw) == b.step(*args)
        assert a.diagnostics() == b.diagnostics()
    with pytest.raises(TypeError):
        a.update(x1=0.0, x2=0.0, y_d=0.0, y_d_dot=0.0, dt=0.01)
    with pytest.raises(ValueError, match='x2'):
        a.update(0.0, math.nan, 0.0, 0.0, 0.01)
