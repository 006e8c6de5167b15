# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Closed loop in one process: guidance + controllers on the 3-DOF plant, no ROS.

The issue-3 claims on the dynamic model: LOS keeps a steady cross-track offset under the
Case 1 drift while FLOS, ALOS and ELOS remove it; ASMIBC holds speed and yaw rate inside
their bounds in closed loop with the paper's disturbances.
"""

import math

from cdr_control.control import make_speed_controller, make_yaw_controller
from cdr_control.guidance import make_guidance
from cdr_control.pipeline import default_domain_settings, DomainSettings, OnboardPipeline
from cdr_sim import metrics
from cdr_sim import scenarios as S
from cdr_sim.closed_loop import make_plant, MISSION_COLUMNS, run_control, run_mission, RunLog
from cdr_sim.dynamics import water_parameters
import numpy as np
import pytest


@pytest.fixture(scope='module')
def case1_logs():
    """Case 1 (28 s at 1 kHz, RK4 plant, ASMIBC loops) for every guidance law."""
    scenario = S.case1()
    return {law: run_mission(scenario, guidance=law) for law in ('los', 'elos', 'alos', 'flos')}


def _final_offset(log, tail=3.0):
    end = float(log.t[-1])
    return metrics.mean_abs_in_window(log.t, log.y_e, end - tail, end)


def test_readme_example_runs_case1_in_a_few_lines():
    from cdr_sim.closed_loop import run_mission
    from cdr_sim.scenarios import case1
    log = run_mission(case1(), guidance='flos')
    assert len(log) == 28000
    assert log.t[-1] == pytest.approx(27.999)
    assert abs(log.y_e[-1]) < 0.01
    assert log.meta['guidance'] == 'flos' and log.meta['control_period'] == 0.001


def test_los_keeps_the_drift_offset_and_the_observer_laws_remove_it(case1_logs):
    # LOS: steady offset Delta tan(beta) = 2 * 0.5 / 2 = 0.5 m, to the right (y_e < 0)
    los = case1_logs['los']
    np.testing.assert_allclose(_final_offset(los), 0.5, atol=0.03)
    assert np.all(los.y_e[los.t > 25.0] < -0.45)
    assert metrics.settle_time(los.t, los.y_e, 0.01, 15.0, 28.0) is None
    for law in ('elos', 'alos', 'flos'):
        log = case1_logs[law]
        assert _final_offset(log) < 0.005, law
        t = metrics.settle_time(log.t, log.y_e, 0.01, 15.0, 28.0)
        assert t is not None and t < 10.0, (law, t)
        # the drift did push the robot off the line first
        assert metrics.max_abs_in_window(log.t, log.y_e, 15.0, 28.0) > 0.03, law


def test_observer_laws_estimate_the_side_slip(case1_logs):
    # the true side-slip after 15 s: atan2(v_og, u_og) with v_og = -0.5 and u_og = 2
    beta = math.atan2(-0.5, 2.0)
    for law in ('elos', 'alos', 'flos'):
        log = case1_logs[law]
        late = log.t > 25.0
        np.testing.assert_allclose(np.mean(log.beta_hat[late]), beta, atol=0.02, err_msg=law)
        # the planned heading is the compensated one, pi/4 + 0.245 = 1.0304 rad
        np.testing.assert_allclose(np.mean(log.psi_d[late]), S.CASE1_DRIFT_HEADING, atol=0.02,
                                   err_msg=law)
    assert np.all(case1_logs['los'].beta_hat == 0.0)


def test_case1_stays_inside_the_bounds(case1_logs):
    for law, log in case1_logs.items():
        assert not metrics.bound_exceeded(log.u, 2.5), law
        assert not metrics.bound_exceeded(log.r, 2.5), law
        assert np.all(np.isfinite(log.data)), law
        assert np.all(np.abs(log.thrust) <= 25.0 + 1e-9)
        assert np.all(np.abs(log.torque) <= 12.5 + 1e-9)


def test_asmibc_holds_the_bounds_on_the_full_model_with_the_paper_disturbances():
    # Case 1 with the paper's ground disturbances (surge -0.5, yaw +5 rad/s^2, random)
    scenario = S.case1().with_changes(
        disturbances={'ground': S.DomainDisturbance.paper('ground')})
    log = run_mission(scenario, guidance='flos')
    assert metrics.max_abs(log.u) < 2.5
    assert metrics.max_abs(log.r) < 2.5
    assert _final_offset(log) < 0.01
    # the surge speed is held at 2 m/s despite the -0.5 m/s^2 drag
    np.testing.assert_allclose(np.mean(log.u_rel[log.t > 5.0]), 2.0, atol=0.02)


@pytest.mark.parametrize('name', ['second_order', 'speed', 'yaw_ground', 'yaw_water'])
def test_asmibc_control_scenarios_stay_inside_their_bounds(name):
    scenario = S.get_scenario(name)
    log = run_control(scenario, 'asmibc')
    bound = min(p.bound for p in scenario.phases)
    assert metrics.max_abs(log.state) < bound, name
    assert not metrics.bound_exceeded(log.state, log.bound)
    # it tracks: small steady error at the end
    angle = scenario.channel == 'yaw'
    assert metrics.steady_error(log.t, log.error, 2.0, angle=angle) < 0.02
    for column in log.columns:
        if column != 'virtual_control' or scenario.channel != 'speed':
            assert np.all(np.isfinite(log[column])), column
    assert np.all(np.abs(log.command) <= log.meta['max_output'] + 1e-9)


@pytest.mark.parametrize('name, mean', [('yaw_ground', 5.0), ('yaw_water', -5.0),
                                        ('speed', -3.0)])
def test_asmibc_disturbance_estimate_converges(name, mean):
    # eta_hat estimates the disturbance as the controller's nominal model sees it: with the
    # true mass m_true and the nominal m_nom, steady state needs F = -m_true d, and the law
    # gives F = -m_nom eta_hat, so eta_hat = (m_true / m_nom) d (the ratio is 1 on the
    # ground, 0.158 / 0.108 in yaw and 7.5 / 6.5 in surge on water)
    scenario = S.get_scenario(name)
    log = run_control(scenario, 'asmibc')
    late = log.t > 25.0
    np.testing.assert_allclose(np.mean(log.disturbance[late]), mean, atol=0.2)
    water = water_parameters(damping=False)
    ratio = {'yaw_ground': 1.0, 'yaw_water': water.m3 / 0.108, 'speed': water.m1 / 6.5}[name]
    np.testing.assert_allclose(np.mean(log.eta_hat[late]), ratio * mean,
                               atol=0.05 * abs(ratio * mean))
    no_adapt = run_control(scenario, 'asmibc_no_adapt')
    assert np.all(no_adapt.eta_hat == 0.0)


def test_speed_scenario_switches_domain_and_set_point():
    scenario = S.speed()
    log = run_control(scenario, 'asmibc')
    before = (log.t > 10.0) & (log.t < 15.0)
    after = log.t > 25.0
    np.testing.assert_allclose(np.mean(log.state[before]), 2.0, atol=0.02)
    np.testing.assert_allclose(np.mean(log.state[after]), 1.0, atol=0.02)
    np.testing.assert_allclose(np.mean(log.disturbance[after]), -3.0, atol=0.15)


def test_pipeline_is_the_three_pieces_in_sequence():
    # the onboard step gives exactly what the guidance law and the two controllers give when
    # called one after the other (as the nodes do): no second copy of any law
    wp = [(0.0, 0.0), (20.0, 20.0), (40.0, 0.0)]
    pipe = OnboardPipeline.build(wp, 'flos', 'asmibc', 'asmibc')
    g = make_guidance('flos', wp, desired_speed=2.0, yaw_rate_bound=2.5)
    sc = make_speed_controller('asmibc', mass=6.5, speed_bound=2.5, max_thrust=25.0)
    yc = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=12.5)
    plant = make_plant(S.case1())
    for _ in range(3000):
        x, y, psi, u, v, r = plant.odometry()
        thrust, torque = pipe.step(x, y, psi, u, v, r, 0.001)
        out = g.update(x, y, psi, u, v, 0.001)
        f = sc.update(u, out.desired_speed, 0.001)
        t = yc.update(psi, r, out.desired_yaw, out.desired_yaw_rate, 0.001)
        assert (thrust, torque) == (f, t)
        assert pipe.output == out
        assert type(thrust) is float and type(torque) is float
        plant.step(thrust, torque, 0.001)
    assert pipe.steps == 3000


def test_pipeline_domain_switch_applies_the_water_settings():
    pipe = OnboardPipeline.build([(0.0, 0.0), (50.0, 0.0)])
    water = default_domain_settings()['water']
    assert pipe.guidance.desired_speed == 2.0
    pipe.set_domain('water')
    assert pipe.domain == 'water'
    assert pipe.guidance.desired_speed == water.desired_speed == 1.0
    assert pipe.guidance.yaw_rate_bound == 1.5
    assert pipe.yaw_controller.bound_target == 1.5
    assert pipe.speed_controller.max_output == water.max_thrust
    # the effective bound follows smoothly, not at once
    assert pipe.yaw_controller.bound == 2.5
    for _ in range(1000):
        pipe.step(1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.001)
    assert pipe.yaw_controller.bound == pytest.approx(1.5)
    with pytest.raises(ValueError):
        pipe.set_domain('air')
    with pytest.raises(ValueError):
        DomainSettings(2.5, 2.5, 2.5, 25.0, 12.5)      # desired speed at the bound
    with pytest.raises(ValueError):
        pipe.step(float('nan'), 0.0, 0.0, 1.0, 0.0, 0.0, 0.001)


def test_cross_domain_mission_switches_domains_and_keeps_each_domains_bounds():
    # at the paper's 1 kHz (at the nodes' 100 Hz the barrier is sampled too coarsely to be
    # strict: the 90-degree corner on water then peaks at 1.0002 times the bound)
    scenario = S.cross_domain()
    log = run_mission(scenario, 'flos', log_period=0.01)
    water = log.water > 0.5
    assert water.any() and (~water).any()
    assert log.meta['domain_switches'] >= 2
    assert log.meta['completed']
    # the desired speed follows the domain (2 m/s ground, 1 m/s water) ...
    assert np.all(log.u_d[water & (log.done < 0.5)] == 1.0)
    assert np.all(log.u_d[~water & (log.done < 0.5)] == 2.0)
    # ... and the yaw rate stays inside each domain's (smoothly followed) bound
    assert not metrics.bound_exceeded(log.r, log.yaw_rate_bound)
    assert not metrics.bound_exceeded(log.u, log.speed_bound)
    # the current (0.3 m/s across the long legs) is compensated: on the straight parts of
    # the water legs y_e is near zero (the corners leave transients of about 1.5 m)
    flying = log.done < 0.5
    stats = metrics.cross_track_by_domain(log.y_e[flying], log.domain_names()[flying])
    assert set(stats) == {'all', 'ground', 'water'}
    assert np.median(np.abs(log.y_e[flying & water])) < 0.02
    assert stats['water']['max'] < 2.5
    los = run_mission(scenario, 'los', log_period=0.01)
    flying = (los.done < 0.5) & (los.water > 0.5)
    assert np.median(np.abs(los.y_e[flying])) > 0.3      # LOS cannot remove the offset


def test_runs_are_reproducible_per_seed():
    scenario = S.case1().with_changes(
        duration=5.0, disturbances={'ground': S.DomainDisturbance.paper('ground')})
    a = run_mission(scenario, 'elos', control_period=0.01)
    b = run_mission(scenario, 'elos', control_period=0.01)
    c = run_mission(scenario, 'elos', control_period=0.01, seed=7)
    np.testing.assert_array_equal(a.data, b.data)
    assert not np.array_equal(a.data, c.data)
    assert c.meta['seed'] == 7


def test_control_period_and_logging_options():
    scenario = S.case1().with_changes(duration=2.0)
    log = run_mission(scenario, 'los', control_period=0.01, log_period=0.05)
    assert len(log) == 40
    np.testing.assert_allclose(np.diff(log.t), 0.05)
    assert log.meta['control_period'] == 0.01 and log.meta['log_period'] == 0.05
    with pytest.raises(ValueError, match='multiple'):
        run_mission(scenario, 'los', control_period=0.0015)
    done = run_mission(S.case1().with_changes(
        waypoints=((0.0, 0.0), (6.0, 6.0)), duration=20.0), 'los', stop_when_done=True,
        control_period=0.01)
    assert done.meta['completed'] and done.t[-1] < 19.0


def test_run_log_access():
    data = np.arange(2 * len(MISSION_COLUMNS), dtype=float).reshape(2, -1)
    log = RunLog(MISSION_COLUMNS, data, {'a': 1})
    np.testing.assert_array_equal(log.x, data[:, 1])
    np.testing.assert_array_equal(log['y_e'], log.y_e)
    assert len(log) == 2 and set(log.as_dict()) == set(MISSION_COLUMNS)
    with pytest.raises(AttributeError):
        log.nothing
    with pytest.raises(ValueError):
        RunLog(('a', 'b'), np.zeros((3, 3)), {})


def test_pipeline_defaults_match_the_config_files(repo_root):
    # the batch tools and the nodes use the same domain values
    import os

    import yaml
    from cdr_control.pipeline import domain_settings_from_params
    defaults = default_domain_settings()
    for domain in ('ground', 'water'):
        with open(os.path.join(repo_root, 'config', f'{domain}.yaml'), encoding='utf-8') as f:
            params = yaml.safe_load(f)
        assert domain_settings_from_params(params) == defaults[domain], domain
    with pytest.raises(ValueError, match='guidance'):
        domain_settings_from_params({})


def _reference_mission_log(scenario, law, control_period, duration):
    """Return the log of ``run_mission`` written out plainly (pipe.step, plant.step)."""
    from cdr_sim.closed_loop import make_pipeline
    plant = make_plant(scenario)
    pipe = make_pipeline(scenario, law)
    dt = scenario.dt
    n_sub = int(round(control_period / dt))
    rows = []
    for i in range(int(round(duration / control_period))):
        domain = plant.domain          # the domain of the step (the plant may switch in it)
        if domain != pipe.domain:
            pipe.set_domain(domain)
        x, y, psi, u, v, r = plant.odometry()
        thrust, torque = pipe.step(x, y, psi, u, v, r, control_period)
        g = pipe.output
        for _ in range(n_sub):
            plant.step(thrust, torque, dt)
        s = plant.state
        rows.append([i * control_period, x, y, psi, u, v, r, g.desired_yaw,
                     g.desired_yaw_rate, g.desired_speed, g.cross_track_error,
                     g.along_track_error, g.path_angle, g.sideslip_estimate,
                     g.disturbance_estimate, g.cross_track_estimate, g.segment_index, g.done,
                     thrust, torque, plant.applied_thrust, plant.applied_torque, plant.clipped,
                     domain == 'water', pipe.speed_controller.bound,
                     pipe.yaw_controller.bound, s[3], s[4]])
    return np.array(rows, dtype=float), pipe


@pytest.mark.parametrize('name, law, period, duration', [
    ('case1', 'flos', 0.001, 0.7), ('cross_domain', 'elos', 0.01, 16.0),
    ('water_current', 'alos', 0.002, 1.0)])
def test_mission_log_equals_a_plain_loop_bit_for_bit(name, law, period, duration):
    # run_mission spells out the pipeline step and packs its rows into a preallocated log;
    # every logged value must be what the plain loop gives.
    scenario = getattr(S, name)()
    log = run_mission(scenario, law, control_period=period, duration=duration)
    ref, pipe = _reference_mission_log(scenario, law, period, duration)
    assert log.data.shape == ref.shape == (int(round(duration / period)), len(MISSION_COLUMNS))
    np.testing.assert_array_equal(log.data, ref)
    if name == 'cross_domain':
        assert set(log.water) == {0.0, 1.0}


def test_run_mission_keeps_the_pipeline_state_and_a_subclass_step():
    scenario = S.case1()
    pipe = make_pipeline_for(scenario)
    log = run_mission(scenario, pipeline=pipe, duration=0.3)
    assert pipe.steps == len(log) == 300
    assert pipe.output.desired_yaw == log.psi_d[-1]
    assert (pipe.thrust, pipe.torque) == (log.thrust[-1], log.torque[-1])

    class Counting(OnboardPipeline):
        __slots__ = ('calls',)

        def step(self, *args):
            self.calls += 1
            return super().step(*args)
    sub = Counting.build(scenario.waypoints, 'flos', lookahead=scenario.lookahead,
                         acceptance_radius=scenario.acceptance_radius)
    sub.calls = 0
    plain = run_mission(scenario, pipeline=make_pipeline_for(scenario), duration=0.3)
    counted = run_mission(scenario, pipeline=sub, duration=0.3)
    assert sub.calls == 300
    np.testing.assert_array_equal(counted.data, plain.data)


def make_pipeline_for(scenario):
    """Return the pipeline run_mission builds for a scenario (FLOS, ASMIBC)."""
    from cdr_sim.closed_loop import make_pipeline
    return make_pipeline(scenario, 'flos')
