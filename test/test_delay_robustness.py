# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The default ASMIBC loops sampled at 40 Hz behind 40 ms of transport delay (docs/delay.md).

The robot's case: odometry at 40 Hz from the flight controller, 20-40 ms until a command is
applied. ``cdr_sim.delay_study`` closes the loop on ``cdr_sim.dynamics.Plant`` (RK4 at
1 ms, the paper's disturbances, the water model mismatch m3 = 0.158 vs I = 0.108 kg m^2,
7.5 N m on water) with the controller sampled every 25 ms and its commands held back 40 ms.
"""

from cdr_sim.delay_study import channel_metrics, run_channel
import numpy as np
import pytest

RATE = 40.0
DELAY = 0.04


@pytest.fixture(scope='module')
def runs():
    """One run per scenario at 40 Hz / 40 ms with the default gains (about 0.5 s each)."""
    return {name: run_channel(name, 'asmibc', RATE, DELAY)
            for name in ('yaw_ground', 'yaw_water', 'speed', 'yaw_steps_water')}


@pytest.mark.parametrize('name, settle_max', [('yaw_ground', 3.0), ('yaw_water', 4.5),
                                              ('yaw_steps_water', 4.5)])
def test_yaw_rate_stays_inside_its_bound_and_settles(runs, name, settle_max):
    log = runs[name]
    m = channel_metrics(log)
    # |r| < bound at every 1 ms sample, with room to spare, and no violation at all
    assert np.all(np.abs(log.state) < log.bound)
    assert m['state_ratio'] < 0.97
    assert m['violation_fraction'] == 0.0
    # the torque stays off its limit (7.5 N m on water, 12.5 on the ground)
    assert m['command_ratio'] < 0.5 and m['saturation'] == 0.0
    # every heading step settles into 0.05 rad, and stays within about a degree on average
    assert m['settling_time'] is not None and m['settling_time'] < settle_max
    assert m['steady_error'] < 0.05
    # the set point is reached at the end of each step
    on = log.computed > 0.5
    for start in log.meta['phase_starts']:
        last = on & (log.t > start + 4.0) & (log.t < start + 4.5)
        if last.any():
            np.testing.assert_allclose(log.error[last], 0.0, atol=0.05)


def test_speed_stays_inside_its_bound_and_settles(runs):
    log = runs['speed']
    m = channel_metrics(log)
    assert np.all(np.abs(log.state) < log.bound)
    assert m['state_ratio'] < 0.9
    assert m['settling_time'] is not None and m['settling_time'] < 2.5
    assert m['steady_error'] < 0.02
    # saturated only while accelerating from rest and braking to 1 m/s (about 5 % of 30 s)
    assert m['saturation'] < 0.06
    tail = log.t > 25.0
    np.testing.assert_allclose(np.mean(log.state[tail]), 1.0, atol=0.01)


def test_the_paper_law_without_the_period_caps_leaves_the_bound():
    # The same run with the gains applied as at 1 kHz (k_r1 40, k_r3 10, gamma_r 30, r_d at
    # 0.96 of the bound, k_soft 100, no hold of eta_hat): the delayed loop oscillates
    # through the bound.
    log = run_channel('yaw_water', 'asmibc', RATE, DELAY,
                      params={'period_caps': False, 'alpha_hold': None}, duration=15.0)
    m = channel_metrics(log)
    assert m['state_ratio'] > 1.5
    assert m['violation_fraction'] > 0.01
