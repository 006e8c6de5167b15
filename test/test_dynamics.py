# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The unified model (formula 12), RK4, and the Plant: derivatives, accuracy, drift, limits."""

import math
import random

from cdr_control.mixing import DriveLimits
from cdr_sim.disturbances import (BodyDrift, Current, DisturbanceProfile, paper_profile,
                                  RandomDisturbance, StepDisturbance)
from cdr_sim.dynamics import (derivatives, ground_parameters, ModelParameters, Plant,
                              rk4_step, UnifiedModel, water_coupling, water_parameters)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

NO_LIMITS = DriveLimits(motor_torque=1e9)


def custom(**kw):
    """Round-number parameter set for hand-worked values."""
    values = {'m1': 2.0, 'm2': 4.0, 'm3': 0.5, 'k1': 2.0, 'k2': -0.5, 'k3': -4.0, 'X_u': 1.0,
              'X_uu': 2.0, 'Y_v': 3.0, 'Y_vv': 4.0, 'N_r': 0.5, 'N_rr': 1.0, 'domain': 'water'}
    values.update(kw)
    return ModelParameters(**values)


# -- derivatives by hand ----------------------------------------------------------------------

def test_ground_derivatives_by_hand():
    p = ground_parameters()
    state = (1.0, 2.0, math.pi / 2, 2.0, 0.1, 0.5)
    d = derivatives(p, state, 6.5, 0.108, (0.5, 0.0, 1.0))
    # x' = u cos psi - v sin psi = -0.1; y' = u sin psi + v cos psi = 2; psi' = r
    # u' = k1 v r + F/m + a_u = 0.05 + 1 + 0.5
    # v' = k2 u r - grip v = -1 - 50 x 0.1
    # r' = k3 u v + T/I + a_r = 0 + 1 + 1
    assert d == pytest.approx((-0.1, 2.0, 0.5, 1.55, -6.0, 2.0), abs=1e-12)


def test_water_form_derivatives_by_hand():
    p = custom()
    state = (0.0, 0.0, 0.0, 1.0, -0.5, 2.0)
    d = derivatives(p, state, 4.0, 1.0, (0.1, 0.2, 0.3), (0.0, 0.0, 0.3, -0.1))
    # x' = u + c_E, y' = v + c_N
    # u' = 2 (-0.5)(2) - (1 + 2 x 1) 1 / 2 + 4/2 + 0.1 = -2 - 1.5 + 2 + 0.1
    # v' = -0.5 (1)(2) - (3 + 4 x 0.5)(-0.5) / 4 + 0.2 = -1 + 0.625 + 0.2
    # r' = -4 (1)(-0.5) - (0.5 + 1 x 2)(2) / 0.5 + 1/0.5 + 0.3 = 2 - 10 + 2 + 0.3
    assert d == pytest.approx((1.3, -0.6, 2.0, -1.4, -0.175, -5.7), abs=1e-12)


def test_water_parameters_numbers():
    p = water_parameters()
    assert p.domain == 'water'
    assert p.m1 == pytest.approx(7.5) and p.m3 == pytest.approx(0.158)
    assert p.m1 > p.m and p.m2 > p.m1 and p.m3 > p.I
    # drag at 1 m/s: X_u + X_uu = 1.0 + 2.75 N, so u' = -3.75 / 7.5 with no thrust
    d = derivatives(p, (0, 0, 0, 1.0, 0, 0), 0.0, 0.0)
    assert d[3] == pytest.approx(-3.75 / 7.5)
    # it fits well inside the water thrust limit, with a modest disturbance on top
    drag = p.X_u + p.X_uu
    assert drag + 0.5 * p.m1 < 0.6 * 15.0


def test_water_parameters_derivatives_by_hand():
    # The documented numbers: m1 = 7.5, m2 = 6.5 + 1000 pi 0.04^2 / 2 x 0.85 = 8.636,
    # m3 = 0.158; X_u = 1.0, X_uu = 2.75, Y_v = 8.636, Y_vv = 17.0, N_r = 0.158,
    # N_rr = 1000 x 0.04 x 0.85^4 / 64 = 0.3263.
    p = water_parameters()
    m2 = 6.5 + 1000.0 * math.pi * 0.04 ** 2 / 2.0 * 0.85
    assert p.m2 == pytest.approx(m2)
    assert (p.X_u, p.X_uu, p.Y_v, p.Y_vv, p.N_r) == pytest.approx((1.0, 2.75, m2, 17.0, 0.158))
    assert p.N_rr == pytest.approx(1000.0 * 0.04 * 0.85 ** 4 / 64.0)
    u, v, r, thrust, torque = 1.0, 0.2, -0.5, 6.0, 0.4
    d = derivatives(p, (0.0, 0.0, 0.0, u, v, r), thrust, torque)
    k1, k2, k3 = m2 / 7.5, -7.5 / m2, (7.5 - m2) / 0.158
    du = k1 * v * r - (1.0 + 2.75 * 1.0) * 1.0 / 7.5 + 6.0 / 7.5
    dv = k2 * u * r - (m2 + 17.0 * 0.2) * 0.2 / m2
    dr = k3 * u * v - (0.158 + p.N_rr * 0.5) * (-0.5) / 0.158 + 0.4 / 0.158
    assert d[3:] == pytest.approx((du, dv, dr), rel=1e-12)
    assert du == pytest.approx(0.18485, abs=1e-4)       # -0.1151 - 0.5 + 0.8


def test_water_coupling_consistent_with_the_masses():
    p = water_parameters()
    assert p.k1 == pytest.approx(p.m2 / p.m1)
    assert p.k2 == pytest.approx(-p.m1 / p.m2)
    assert p.k3 == pytest.approx((p.m1 - p.m2) / p.m3)
    assert p.coupling_consistent()
    assert p.k3 < 0.0                                  # Munk moment, m22 > m11
    q = water_parameters(m1=8.0, m2=10.0, m3=0.2)
    assert (q.k1, q.k2, q.k3) == pytest.approx(water_coupling(8.0, 10.0, 0.2))
    assert q.coupling_consistent()
    assert not ground_parameters(lateral_grip=0.0).replace(k1=1.5).coupling_consistent()
    # The Coriolis / Munk terms exchange energy between channels, they create none:
    # m1 u (k1 v r) + m2 v (k2 u r) + m3 r (k3 u v) = 0.
    u, v, r = 1.3, -0.4, 0.7
    power = p.m1 * u * p.k1 * v * r + p.m2 * v * p.k2 * u * r + p.m3 * r * p.k3 * u * v
    assert power == pytest.approx(0.0, abs=1e-12)


def test_ground_parameters_match_math_md():
    p = ground_parameters()
    assert (p.m1, p.m2, p.m3, p.k1, p.k2, p.k3) == (6.5, 6.5, 0.108, 1.0, -1.0, 0.0)
    assert p.X_u == p.X_uu == p.Y_v == p.Y_vv == p.N_r == p.N_rr == 0.0
    assert p.lateral_grip == 50.0
    no_damping = water_parameters(damping=False)
    assert no_damping.X_u == no_damping.N_rr == 0.0 and no_damping.m1 == pytest.approx(7.5)


# -- RK4 accuracy against analytic solutions --------------------------------------------------

def test_rk4_pure_surge_linear_damping_exponential():
    # u' = (F - X_u u) / m1: u(t) = (F / X_u)(1 - exp(-t / tau)), tau = m1 / X_u
    p = custom(k1=0.0, k2=0.0, k3=0.0, X_uu=0.0, Y_vv=0.0, N_rr=0.0, m1=4.0, X_u=2.0)
    force, tau = 3.0, 2.0
    plant = Plant(p, limits=NO_LIMITS)
    state = (0.0,) * 6
    for _ in range(5000):
        plant.step(force, 0.0, 0.001)
        state = rk4_step(p, state, force, 0.0, dt=0.001)
    t = 5.0
    u_exact = force / 2.0 * (1.0 - math.exp(-t / tau))
    x_exact = force / 2.0 * (t - tau * (1.0 - math.exp(-t / tau)))
    for s in (plant.state, state):
        assert s[3] == pytest.approx(u_exact, abs=1e-12)
        assert s[0] == pytest.approx(x_exact, abs=1e-11)
        assert s[1] == s[2] == s[4] == s[5] == 0.0
    assert plant.time == 5.0


def test_rk4_quadratic_drag_tanh():
    # u' = c - b u^2 (c = F/m1, b = X_uu/m1): u = sqrt(c/b) tanh(sqrt(b c) t)
    p = custom(k1=0.0, k2=0.0, k3=0.0, X_u=0.0, m1=7.5, X_uu=2.75)
    force = 10.0
    c, b = force / 7.5, 2.75 / 7.5
    plant = Plant(p, limits=NO_LIMITS)
    for _ in range(3000):
        plant.step(force, 0.0)
    u_exact = math.sqrt(c / b) * math.tanh(math.sqrt(b * c) * 3.0)
    x_exact = math.log(math.cosh(math.sqrt(b * c) * 3.0)) / b
    assert plant.state[3] == pytest.approx(u_exact, abs=1e-12)
    assert plant.state[0] == pytest.approx(x_exact, abs=1e-11)


def test_rk4_kinematics_on_a_circle():
    # No dynamics coupling: constant u and r, the robot drives a circle of radius u / r.
    p = custom(k1=0.0, k2=0.0, k3=0.0, X_u=0.0, X_uu=0.0, Y_v=0.0, Y_vv=0.0, N_r=0.0,
               N_rr=0.0)
    u, r = 2.0, 0.5
    plant = Plant(p, state=(0.0, 0.0, 0.0, u, 0.0, r))
    for _ in range(10000):
        plant.step(0.0, 0.0)
    t = 10.0
    x, y, psi = plant.state[:3]
    assert x == pytest.approx(u / r * math.sin(r * t), abs=1e-11)
    assert y == pytest.approx(u / r * (1.0 - math.cos(r * t)), abs=1e-11)
    assert psi == pytest.approx(r * t, abs=1e-12)


@pytest.mark.parametrize('params', [ground_parameters(), water_parameters(),
                                    water_parameters(damping=False), custom()],
                         ids=['ground', 'water', 'water-undamped', 'custom'])
def test_plant_step_equals_the_reference_rk4(params):
    rng = random.Random(42)
    for _ in range(100):
        state = tuple(rng.uniform(-2.0, 2.0) for _ in range(6))
        accel = tuple(rng.uniform(-3.0, 3.0) for _ in range(3))
        drift = tuple(rng.uniform(-1.0, 1.0) for _ in range(4))
        thrust, torque = rng.uniform(-20, 20), rng.uniform(-5, 5)
        plant = Plant(params, state=state, limits=NO_LIMITS,
                      disturbance=DisturbanceProfile(*accel),
                      drift=[BodyDrift(drift[1], surge_velocity=drift[0]),
                             Current(drift[2], drift[3], domains=('ground', 'water'))])
        fast = plant.step(thrust, torque, 0.001)
        ref = rk4_step(params, state, thrust, torque, accel, 0.001, drift)
        assert fast == pytest.approx(ref, abs=1e-15, rel=1e-15)
    model = UnifiedModel(params)
    assert model.step(state, 1.0, 0.5, accel, 0.002) == rk4_step(params, state, 1.0, 0.5,
                                                                 accel, 0.002)


def test_rk4_step_rejects_non_finite():
    p = ground_parameters()
    with pytest.raises(ValueError):
        rk4_step(p, (0.0,) * 6, math.nan, 0.0)
    with pytest.raises(ValueError):
        rk4_step(p, (0.0,) * 6, 0.0, 0.0, dt=0.0)
    with pytest.raises(ValueError):
        rk4_step(p, (0.0, 0.0, math.inf, 0.0, 0.0, 0.0), 0.0, 0.0)


# -- physics sanity ---------------------------------------------------------------------------

def test_ground_grip_keeps_side_slip_small_in_a_steady_turn():
    def side_slip(grip):
        plant = Plant(ground_parameters(lateral_grip=grip), state=(0, 0, 0, 2.0, 0, 0.5),
                      limits=NO_LIMITS)
        for _ in range(3000):
            x, y, psi, u, v, r = plant.state
            plant.step(6.5 * (-v * r) + 6.5 * 5.0 * (2.0 - u), 0.0)   # hold u near 2 m/s
        x, y, psi, u, v, r = plant.state
        return math.atan2(abs(v), u), v

    beta, v = side_slip(50.0)
    assert v == pytest.approx(-2.0 * 0.5 / 50.0, rel=0.02)    # v = -u r / grip
    assert math.degrees(beta) < 1.0
    beta_puck, _ = side_slip(0.0)                               # v' = -u r: a puck slides
    assert math.degrees(beta_puck) > 30.0


def test_coasting_hull_slows_down_monotonically():
    p = water_parameters()
    plant = Plant(p, state=(0.0, 0.0, 0.3, 1.5, 0.2, 0.4))
    energies, speeds = [], []
    for _ in range(20000):
        x, y, psi, u, v, r = plant.step(0.0, 0.0)
        energies.append(0.5 * (p.m1 * u * u + p.m2 * v * v + p.m3 * r * r))
        speeds.append(math.hypot(u, v))
    e = np.array(energies)
    assert np.all(np.diff(e) < 0.0)
    assert e[-1] < 1e-3 * e[0]
    assert speeds[-1] < 0.05


def test_pure_surge_coast_in_water_decays_to_rest():
    plant = Plant(water_parameters(), state=(0, 0, 0, 1.0, 0, 0))
    us = [plant.step(0.0, 0.0)[3] for _ in range(10000)]
    assert np.all(np.diff(us) < 0.0) and us[-1] > 0.0
    assert plant.state[0] < 1.0 * 7.5                      # stops within X_u's time constant
    assert plant.state[1] == 0.0 and plant.state[2] == 0.0


def test_water_steady_speed_under_thrust():
    p = water_parameters()
    plant = Plant(p)
    for _ in range(30000):
        plant.step(3.75, 0.0)                              # the drag at 1 m/s
    assert plant.state[3] == pytest.approx(1.0, abs=1e-6)


# -- drift and current ------------------------------------------------------------------------

def test_body_drift_moves_the_robot_sideways_and_odometry_sees_it():
    plant = Plant(ground_parameters(), state=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                  drift=BodyDrift(-0.5, 1.0))
    for _ in range(1000):
        plant.step(0.0, 0.0)
    assert plant.odometry() == (0.0, 0.0, 0.0, 0.0, -0.5, 0.0)   # active from t = 1 s on
    for _ in range(2000):
        plant.step(0.0, 0.0)
    x, y, psi, u, v, r = plant.state
    assert y == pytest.approx(-1.0, abs=1e-12)           # heading east, drifting right = south
    assert x == pytest.approx(0.0, abs=1e-15)
    assert v == 0.0                                        # the drift is kinematic
    odom = plant.odometry()
    assert odom[4] == pytest.approx(-0.5)
    # heading north, a drift to the right moves east
    plant = Plant(ground_parameters(), state=(0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0),
                  drift=BodyDrift(-0.5, 0.0))
    for _ in range(1000):
        plant.step(0.0, 0.0)
    assert plant.state[0] == pytest.approx(0.5, abs=1e-12)
    assert plant.state[1] == pytest.approx(0.0, abs=1e-12)


def test_case_1_drift_gives_the_papers_side_slip():
    # u = 2 m/s, drift -0.5 m/s from 15 s: over-ground side-slip atan(0.5/2) = 0.245 rad.
    plant = Plant(ground_parameters(), state=(0.0, 0.0, 0.0, 2.0, 0.0, 0.0),
                  drift=BodyDrift(-0.5, 15.0), time=14.0)
    for _ in range(2000):
        plant.step(0.0, 0.0)
    x, y, psi, u, v, r = plant.odometry()
    assert math.atan2(-v, u) == pytest.approx(0.245, abs=1e-3)


def test_current_moves_a_stopped_hull_with_the_current():
    plant = Plant(water_parameters(), state=(0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0),
                  drift=Current(0.3, -0.2))
    for _ in range(5000):
        plant.step(0.0, 0.0)
    x, y, psi, u, v, r = plant.state
    assert x == pytest.approx(1.5, abs=1e-12) and y == pytest.approx(-1.0, abs=1e-12)
    assert (u, v, r) == (0.0, 0.0, 0.0)                   # no relative flow: no drag, no force
    odom = plant.odometry()
    # over-ground velocity in the body frame (heading north): forward = north, left = west
    assert odom[3] == pytest.approx(-0.2) and odom[4] == pytest.approx(-0.3)
    assert plant.velocity_over_ground() == pytest.approx((0.3, -0.2))
    # on the ground a current does nothing (by default)
    ground = Plant(ground_parameters(), drift=Current(0.3, -0.2))
    for _ in range(100):
        ground.step(0.0, 0.0)
    assert ground.state == (0.0,) * 6


def test_damping_acts_on_the_velocity_relative_to_the_water():
    # A hull holding 1 m/s through the water in a following current moves at 1.5 m/s
    # over ground with the same thrust as in still water.
    p = water_parameters()
    plant = Plant(p, state=(0, 0, 0, 1.0, 0, 0), drift=Current(0.5, 0.0))
    for _ in range(5000):
        plant.step(3.75, 0.0)
    assert plant.state[3] == pytest.approx(1.0, abs=1e-9)
    assert plant.odometry()[3] == pytest.approx(1.5, abs=1e-9)
    assert plant.state[0] == pytest.approx(7.5, abs=1e-6)


# -- domains, limits, inputs ------------------------------------------------------------------

def test_domain_switch_by_terrain_keeps_velocities_continuous():
    plant = Plant(ground_parameters(), state=(0.0, 0.0, 0.0, 2.0, 0.0, 0.0),
                  terrain=lambda x, y: 'water' if x >= 1.0 else 'ground')
    prev = plant.state
    switched_at = None
    for _ in range(2000):
        state = plant.step(0.0, 0.0)
        if plant.domain == 'water' and switched_at is None:
            switched_at = prev
            # one step after the switch: u changed by O(dt) only
            assert abs(state[3] - prev[3]) < 0.01
        prev = state
    assert switched_at is not None and switched_at[0] >= 1.0
    assert plant.domain == 'water' and plant.domain_switches == 1
    assert plant.params.domain == 'water'
    assert plant.limits.max_thrust == pytest.approx(15.0)
    assert plant.state[3] < 2.0                             # water drag slows it


def test_set_domain_and_limits_per_domain():
    plant = Plant(ground_parameters())
    plant.step(100.0, 0.0)
    assert plant.clipped and plant.clip_count == 1
    assert plant.applied_thrust == pytest.approx(25.0)
    plant.set_domain('water')
    plant.step(100.0, 0.0)
    assert plant.applied_thrust == pytest.approx(15.0)
    plant.step(5.0, 1.0)
    assert not plant.clipped and plant.clip_count == 2
    assert (plant.applied_thrust, plant.applied_torque) == (5.0, 1.0)
    with pytest.raises(ValueError):
        plant.set_domain('air')
    with pytest.raises(ValueError):
        Plant(terrain=lambda x, y: 'air').step(0.0, 0.0)


def test_full_thrust_leaves_no_torque_authority_in_the_plant():
    plant = Plant(ground_parameters())
    plant.step(25.0, 5.0)
    assert plant.clipped
    assert plant.applied_thrust == pytest.approx(20.0)
    assert plant.applied_torque == pytest.approx(2.5)


@pytest.mark.parametrize('thrust, torque', [(math.nan, 0.0), (0.0, math.inf),
                                            (-math.inf, math.nan), (math.inf, -math.inf)])
def test_non_finite_input_is_zero_and_counted(thrust, torque):
    plant = Plant(water_parameters(), state=(1.0, 2.0, 0.3, 1.0, 0.1, 0.2))
    ref = Plant(water_parameters(), state=(1.0, 2.0, 0.3, 1.0, 0.1, 0.2))
    state = plant.step(thrust, torque)
    assert all(math.isfinite(s) for s in state)
    assert plant.nonfinite_count == 1
    t_ok = 0.0 if not math.isfinite(thrust) else thrust
    q_ok = 0.0 if not math.isfinite(torque) else torque
    assert state == ref.step(t_ok, q_ok)


@given(st.floats(), st.floats(), st.sampled_from(['ground', 'water']),
       st.tuples(*[st.floats(-5.0, 5.0)] * 6))
@settings(max_examples=300, deadline=None)
def test_any_input_gives_a_finite_state(thrust, torque, domain, state):
    plant = Plant(state=state, domain=domain,
                  disturbance=paper_profile(domain, seed=1))
    for _ in range(20):
        s = plant.step(thrust, torque)
        assert all(math.isfinite(v) for v in s)
        assert all(type(v) is float for v in s)


def test_numpy_inputs_give_plain_floats():
    plant = Plant()
    state = plant.step(np.float64(3.0), np.float32(0.5))
    assert all(type(v) is float for v in state)
    assert all(type(v) is float for v in plant.odometry())


@pytest.mark.parametrize('dt', [0.0, -0.001, math.nan, math.inf, True])
def test_bad_dt_raises(dt):
    with pytest.raises(ValueError):
        Plant().step(0.0, 0.0, dt)


def test_divergence_raises_and_keeps_the_state():
    # dt far too large for the water sway damping at a huge sway velocity
    plant = Plant(water_parameters(), state=(0.0, 0.0, 0.0, 0.0, 1e6, 0.0))
    with pytest.raises(FloatingPointError, match='non-finite'):
        for _ in range(100):
            last_good = plant.state
            plant.step(0.0, 0.0, 1.0)
    assert plant.state == last_good
    assert all(math.isfinite(v) for v in plant.state)


def test_time_is_exact_and_reset_replays_disturbances():
    prof = DisturbanceProfile(u=RandomDisturbance(-0.5, 0.3), r=RandomDisturbance(5.0, 1.0))
    plant = Plant(ground_parameters(), state=(2.0, 1.0, 0.0, 0.0, 0.0, 0.0), disturbance=prof,
                  seed=1)
    run1 = [plant.step(10.0, -0.5) for _ in range(28000)]
    assert plant.time == 28.0
    plant.reset((2.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    run2 = [plant.step(10.0, -0.5) for _ in range(28000)]
    assert run1 == run2
    other = Plant(ground_parameters(), state=(2.0, 1.0, 0.0, 0.0, 0.0, 0.0),
                  disturbance=DisturbanceProfile(u=RandomDisturbance(-0.5, 0.3),
                                                 r=RandomDisturbance(5.0, 1.0)), seed=2)
    run3 = [other.step(10.0, -0.5) for _ in range(28000)]
    assert run3 != run1


def test_disturbance_is_applied_per_domain_and_held_per_step():
    prof = {'ground': DisturbanceProfile(u=-0.5), 'water': DisturbanceProfile(u=-3.0)}
    plant = Plant(ground_parameters(), disturbance=prof)
    plant.step(0.0, 0.0)
    assert plant.state[3] == pytest.approx(-0.5e-3)
    plant.set_domain('water')
    assert plant.disturbance() == (-3.0, 0.0, 0.0)
    step = Plant(ground_parameters(), disturbance=DisturbanceProfile(u=StepDisturbance(0.01, 1.0)))
    us = [step.step(0.0, 0.0)[3] for _ in range(20)]
    assert us[9] == 0.0 and us[10] == pytest.approx(1e-3)   # the step lands on t = 10 ms


def test_plant_constructor_validation():
    with pytest.raises(ValueError):
        Plant(state=(0.0, 0.0, math.nan, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        Plant(state=(0.0, 0.0))
    with pytest.raises(ValueError):
        Plant(disturbance=3.0)
    with pytest.raises(ValueError):
        Plant(limits={'air': DriveLimits()})
    with pytest.raises(ValueError):
        Plant(terrain='water')
    with pytest.raises(ValueError):
        Plant(water_parameters(), water=water_parameters(damping=False))
    plant = Plant(water_parameters())
    assert plant.domain == 'water'
    assert plant.parameters('ground') == ground_parameters()


# -- parameters from a params file ------------------------------------------------------------

def test_mapping_round_trip_and_overrides():
    for p in (ground_parameters(), water_parameters()):
        assert ModelParameters.from_mapping(p.to_mapping()) == p
    q = ModelParameters.from_mapping({'X_uu': 3.0}, base=water_parameters())
    assert q.X_uu == 3.0 and q.m1 == pytest.approx(7.5)
    r = ModelParameters.from_mapping({'m1': 6.5, 'm2': 6.5, 'm3': 0.108})
    assert r.k1 == 1.0 and r.domain == 'ground'
    assert ModelParameters.from_mapping({'m1': np.float64(7.0), 'm2': 8, 'm3': 0.2}).m2 == 8.0


@pytest.mark.parametrize('key, value, rule', [
    ('m1', 0.0, '> 0'), ('m3', -0.1, '> 0'), ('I', 0.0, '> 0'),
    ('X_uu', -1.0, '>= 0'), ('lateral_grip', -5.0, '>= 0'), ('N_r', -0.1, '>= 0'),
    ('k1', math.nan, 'finite'), ('Y_v', math.inf, 'finite'), ('m2', 'heavy', 'number'),
    ('m1', True, 'number'), ('m1', None, 'number'), ('domain', 'air', 'ground'),
    ('drag', 1.0, 'unknown'),
])
def test_from_mapping_rejects_bad_values(key, value, rule):
    with pytest.raises(ValueError, match=rule) as info:
        ModelParameters.from_mapping({key: value}, base=water_parameters())
    assert key in str(info.value)


def test_from_mapping_requires_masses_without_base():
    with pytest.raises(ValueError, match='m1'):
        ModelParameters.from_mapping({'m2': 1.0, 'm3': 1.0})
    with pytest.raises(ValueError):
        ModelParameters.from_mapping([('m1', 1.0)])


def test_drift_and_disturbance_caches_update_independently():
    prof = DisturbanceProfile(u=RandomDisturbance(0.0, 1.0, seed=3))
    plant = Plant(ground_parameters(), disturbance=prof, drift=BodyDrift(-0.5, 0.0155))
    seen = []
    for k in range(40):
        assert plant.drift_velocity()[1] == (-0.5 if k >= 16 else 0.0)
        seen.append(plant.disturbance()[0])
        assert seen[-1] == prof.u.value(k * 1e-3)
        plant.step(0.0, 0.0)
    assert len(set(seen)) == 4                              # redrawn every 10 ms
    plant.set_domain('water')                               # caches re-evaluated
    assert plant.drift_velocity()[1] == -0.5


def test_ground_stages_equal_the_general_undamped_stages_bit_for_bit():
    # The ground set (k1 = 1, k2 = -1, k3 = 0, no damping) runs its own copy of the RK4
    # stages without the products with 1, -1 and 0; it must give exactly what the general
    # undamped copy gives.
    from cdr_sim import dynamics
    params = ground_parameters()
    assert dynamics._stage_kind(params) == dynamics._STAGES_UNIT_COUPLING
    assert dynamics._stage_kind(water_parameters(damping=False)) == dynamics._STAGES_UNDAMPED
    assert dynamics._stage_kind(water_parameters()) == dynamics._STAGES_DAMPED
    rng = random.Random(5)
    for _ in range(200):
        state = tuple(rng.uniform(-3.0, 3.0) for _ in range(6))
        accel = tuple(rng.uniform(-3.0, 3.0) for _ in range(3))
        thrust, torque = rng.uniform(-30, 30), rng.uniform(-8, 8)
        dt = rng.choice((0.001, 0.01))
        lateral = rng.uniform(-1.0, 1.0)
        plants = [Plant(params, state=state, disturbance=DisturbanceProfile(*accel),
                        drift=[BodyDrift(lateral)]) for _ in range(2)]
        general = plants[1]
        general._coefs = {d: c[:-1] + (dynamics._STAGES_UNDAMPED,)
                          for d, c in general._coefs.items()}
        general.set_domain('water')
        general.set_domain('ground')
        for _ in range(5):
            assert plants[0].step(thrust, torque, dt) == general.step(thrust, torque, dt)
