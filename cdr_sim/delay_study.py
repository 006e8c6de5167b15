# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The controllers under sampling and transport delay: the study behind ``docs/delay.md``.

The paper tunes and simulates its laws in continuous time (1 kHz, no delay). The robot runs
the nodes at 100 Hz on a Raspberry Pi, gets odometry from the Pixhack at 40 Hz and reaches
the motors through the autopilot's 50 Hz loop: 20-40 ms pass between a measurement and the
command it produced being applied. This module closes the loop on
:class:`cdr_sim.dynamics.Plant` (RK4 at 1 ms, the drive limits, the paper's disturbances of
:mod:`cdr_sim.disturbances`) with

* the controller **sampled** every ``1 / rate`` seconds (it reads the plant's state at that
  instant and is called with ``dt = 1 / rate``, as the nodes do with the odometry stamps), and
* a **transport delay**: the command computed at t_k is applied from t_k + delay until the
  next command arrives (a ring buffer of commands; zero before the first one arrives).

Scenarios (``SCENARIOS``):

* ``yaw_ground``, ``yaw_water``: the paper's section 5.2 yaw tests (``cdr_sim.scenarios``):
  steps of +-1 rad (ground -1 then +1 rad at 15 s, d ~ N(5, 1) rad/s^2, bound 2.5 rad/s,
  12.5 N m; water +1 then -1 rad, d ~ N(-5, 1), bound 1.5 rad/s, true m3 = 0.158 kg m^2 vs
  the assumed 0.108, and the **water drive limit 7.5 N m**). The water plant is the paper's
  view (``water_parameters(damping=False)``: the drag is in d), the harder case.
* ``yaw_steps_ground``, ``yaw_steps_water``: a stress test, ``STEP_SETPOINTS`` every 5 s
  (steps of 0.5 to 3 rad, the large ones in the direction the disturbance pushes).
* ``speed``: the paper's speed test (2 m/s on the ground, 1 m/s on water from 15 s,
  d ~ N(-0.5, 0.1) / N(-3, 0.5) m/s^2, true m1 7.5 kg on water, bound 2.5 m/s), with the rated
  25 N in both domains (the paper's -3 m/s^2 needs 22.5 N at 7.5 kg, more than the paddles'
  15 N: the paper assumes an adequate drive, as ``closed_loop.run_control`` does).
* ``turn_ground``, ``turn_water`` (``turn``): heading tracking from FLOS on two 90-degree
  turns, and ``cross_domain`` (``cdr_sim.scenarios.cross_domain``: ground, across the shore,
  turns on the lake and back, the paper's disturbances and a cross current), through
  :class:`cdr_control.pipeline.OnboardPipeline` (guidance and both loops sampled, both
  commands delayed) on the full 3-DOF model with the domain's drive limits.

Metrics per law and setting (``cdr_sim.metrics``): max |state| / bound (yaw rate or speed),
max |command| / limit, the fraction of control steps at the limit, the settling time (the
longest over the set-point phases; band 0.05 rad or 0.1 m/s, 2.5 % and 5 % of the
2 rad heading and 2 m/s speed steps, counted from the phase start,
``None`` when not settled before the next phase) and the steady error (mean |error| over the
last 2 s of each phase, the largest). For a mission: max |r| / bound against the effective
(smoothly followed) bound, torque saturation, the completion time (in the settling column)
and the mean |y_e| (in the steady-error column).

Command line::

    python -m cdr_sim.delay_study                        # ASMIBC, every scenario, rate, delay
    python -m cdr_sim.delay_study --gains compare --markdown   # before -> after tables
    python -m cdr_sim.delay_study --gains guard_compare --rates 100 40 --delays 0 40
    python -m cdr_sim.delay_study --laws asmibc ibc smc pid --rates 1000 40 --delays 0 40
    python -m cdr_sim.delay_study --latency --rates 100 --delays 40   # latency = delay - dt
    python -m cdr_sim.delay_study --scenarios turn_water --guidance-params \
        '{"observer_gain": 0.25, "l1": 1.0, "l2": 1.0}'

``--gains paper`` runs the laws as they were before this study (``PAPER_GAINS``: the same
gains, applied as at 1 kHz at every rate); ``--gains no_guard`` the current defaults without
the discrete-time bound guard of ASMIBC (``--gains guard_compare``: without -> with); the
default runs the current defaults
(``cdr_control.control.default_gains``, with the gains capped per control period: see
``cdr_control.control.asmibc`` and ``docs/delay.md``). ``--latency`` tells ASMIBC / IBC the
delay beyond one period.
"""

import argparse
from collections import deque
import json
import math
import sys
import time as _time
from typing import Dict, Iterable, List, Mapping, Optional, Sequence

from cdr_control.control import CONTROL_LAWS, make_speed_controller, make_yaw_controller
from cdr_control.geometry import ssa
from cdr_control.guidance import GUIDANCE_LAWS
from cdr_control.mixing import ground_drive_limits, water_drive_limits
from cdr_sim import metrics
from cdr_sim.closed_loop import make_pipeline, make_plant, RunLog
from cdr_sim.disturbances import DisturbanceProfile, PAPER_MEAN, PAPER_STD, SumDisturbance
from cdr_sim.dynamics import ground_parameters, Plant, water_parameters
from cdr_sim.scenarios import (ChannelDisturbance, ControlPhase, ControlScenario, cross_domain,
                               DomainDisturbance, MissionScenario, speed, yaw_ground, yaw_water)
import numpy as np

__all__ = ['SCENARIOS', 'MISSION_SCENARIOS', 'RATES', 'DELAYS', 'LAWS', 'LATENCY_LAWS',
           'PAPER_GAINS', 'STUDY_COLUMNS', 'STEP_SETPOINTS', 'yaw_steps', 'turn', 'run_channel',
           'run_mission_delayed', 'channel_metrics', 'mission_metrics', 'study',
           'format_table', 'format_comparison', 'main']

#: Control rates [Hz] and transport delays [s] of the default study.
RATES = (1000.0, 100.0, 40.0)
DELAYS = (0.0, 0.01, 0.02, 0.04, 0.06)
#: Laws of the default study.
LAWS = ('asmibc',)
#: The scenarios: single-channel tests of the paper, heading-step stress tests and the FLOS
#: mission.
SCENARIOS = ('yaw_ground', 'yaw_water', 'yaw_steps_ground', 'yaw_steps_water', 'speed',
             'turn_ground', 'turn_water', 'cross_domain')
#: The mission scenarios among them (full onboard step: FLOS and both loops).
MISSION_SCENARIOS = ('turn_ground', 'turn_water', 'cross_domain')
#: Plant step [s] (the paper's 1 ms).
PLANT_DT = 0.001
#: Settling bands: yaw [rad], speed [m/s].
SETTLE_BAND = {'yaw': 0.05, 'speed': 0.1}
#: Steady error: averaged over the last STEADY_TAIL seconds of each phase.
STEADY_TAIL = 2.0

#: The laws as they were before the delay study: the same gains, applied as at 1 kHz at every
#: rate (``period_caps=False``: no per-period caps, r_d saturated at 0.96 of the bound, an
#: uncapped k_soft of 100), no hold of eta_hat (``alpha_hold=None``) and no bound guard
#: (``bound_guard=False``). With these the current code computes exactly what the code
#: before the study did.
_NO_CAPS = {'period_caps': False, 'bound_guard': False}
PAPER_GAINS = {
    'yaw': {
        'asmibc': {'k_psi': 2.0, 'k_r1': 40.0, 'k_r3': 10.0, 'k_hr': 3.0, 'gamma_r': 30.0,
                   'alpha_hold': None, **_NO_CAPS},
        'asmibc_no_adapt': {'k_psi': 2.0, 'k_r1': 40.0, 'k_r3': 10.0, 'k_hr': 3.0,
                            'alpha_hold': None, **_NO_CAPS},
        'ibc': {'k_psi': 2.0, 'k_r1': 40.0, **_NO_CAPS},
        'smc': {'c': 2.0, 'lam': 20.0, 'k_s': 2.0, 'phi': 0.1},
        'pid': {'k_p': 48.0, 'k_i': 64.0, 'k_d': 12.0},
    },
    'speed': {
        'asmibc': {'k_u1': 10.0, 'k_u3': 5.0, 'k_hu': 2.5, 'gamma_u': 30.0, **_NO_CAPS},
        'asmibc_no_adapt': {'k_u1': 10.0, 'k_u3': 5.0, 'k_hu': 2.5, **_NO_CAPS},
        'ibc': {'k_u1': 10.0, **_NO_CAPS},
        'smc': {'lam': 10.0, 'k_s': 1.0, 'phi': 0.05},
        'pid': {'k_p': 10.0, 'k_i': 10.0, 'k_d': 0.0},
    },
}

#: The columns of the study's table (one row per scenario, law, rate and delay).
STUDY_COLUMNS = ('scenario', 'law', 'rate_hz', 'delay_ms', 'state_ratio', 'command_ratio',
                 'saturation', 'settling_time', 'steady_error', 'violation_fraction')

_CHANNEL_COLUMNS = ('t', 'output', 'state', 'setpoint', 'error', 'bound', 'command',
                    'applied', 'limit', 'computed', 'eta_hat', 'disturbance')


#: Heading set points of the stress scenarios [rad], one every STEP_PERIOD seconds from
#: t = 0: a first hold at 0 (eta_hat learns the disturbance), then small, paper-size, large
#: and near-half-turn steps both ways, the large ones in the direction the disturbance
#: pushes (towards the bound).
STEP_SETPOINTS = {'ground': (0.0, 1.0, 0.5, 2.5, -0.5, 2.5, -0.5),
                  'water': (0.0, -1.0, -0.5, -3.0, 0.0, -3.0, 0.0)}
STEP_PERIOD = 5.0


def yaw_steps(domain: str) -> ControlScenario:
    """
    Return a stress test of the yaw loop: ``STEP_SETPOINTS`` on one domain, 35 s.

    Parameters
    ----------
    domain : str
        ``'ground'`` (d ~ N(5, 1) rad/s^2, bound 2.5 rad/s) or ``'water'`` (N(-5, 1),
        1.5 rad/s); as ``yaw_ground`` / ``yaw_water``.

    Returns
    -------
    ControlScenario
        Named ``yaw_steps_<domain>``.

    """
    base = {'ground': yaw_ground, 'water': yaw_water}[domain]()
    first = base.phases[0]
    phases = tuple(ControlPhase(STEP_PERIOD * i, sp, first.bound, domain, first.disturbance)
                   for i, sp in enumerate(STEP_SETPOINTS[domain]))
    return ControlScenario(
        name=f'yaw_steps_{domain}',
        description=(f'Heading steps {STEP_SETPOINTS[domain]} rad every {STEP_PERIOD:g} s on '
                     f'the {domain}, the first one with the disturbance; as {base.name}.'),
        channel='yaw', phases=phases, duration=STEP_PERIOD * len(phases),
        initial_state=(0.0, 0.0), seed=base.seed)


def turn(domain: str) -> MissionScenario:
    """
    Return a FLOS heading-tracking run on one domain: two 90-degree left turns, from rest.

    Parameters
    ----------
    domain : str
        ``'ground'``: 20 m legs at 2 m/s, the paper's ground disturbances (surge -0.5 m/s^2,
        yaw +5 rad/s^2); ``'water'``: 10 m legs at 1 m/s on the lake, yaw -5 rad/s^2 and a
        residual surge -0.5 m/s^2 (the 3-DOF plant models the drag; as ``cross_domain``).

    Returns
    -------
    MissionScenario
        Named ``turn_<domain>``, 40 s, ``at_end='stop'``.

    """
    leg = 20.0 if domain == 'ground' else 10.0
    if domain == 'ground':
        disturbances = {'ground': DomainDisturbance.paper('ground')}
        water = ()
    else:
        disturbances = {'water': DomainDisturbance(
            u=ChannelDisturbance(-0.5, PAPER_STD['water']['u']),
            r=ChannelDisturbance(PAPER_MEAN['water']['r'], PAPER_STD['water']['r']))}
        water = (((-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)),)
    return MissionScenario(
        name=f'turn_{domain}',
        description=(f'FLOS from rest along ({leg:g} m legs) east, north, west on the '
                     f"{domain}: two 90-degree left turns; the paper's disturbances."),
        start=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        waypoints=((0.0, 0.0), (leg, 0.0), (leg, leg), (0.0, leg)),
        duration=40.0, water=water, disturbances=disturbances, at_end='stop')


def _mission(name: str) -> MissionScenario:
    if name.startswith('turn_'):
        return turn(name[len('turn_'):])
    return cross_domain()


def _control_scenario(name: str) -> ControlScenario:
    if name.startswith('yaw_steps_'):
        return yaw_steps(name[len('yaw_steps_'):])
    return {'yaw_ground': yaw_ground, 'yaw_water': yaw_water, 'speed': speed}[name]()


def _steps_per(period: float, dt: float, name: str) -> int:
    n = int(round(period / dt))
    if n < 0 or abs(n * dt - period) > 1e-9:
        raise ValueError(f'{name} ({period} s) must be a whole multiple of the plant step '
                         f'({dt} s)')
    return n


def _profile(scenario: ControlScenario, seed) -> DisturbanceProfile:
    """Return the scenario's disturbance channel, each phase's part windowed to its phase."""
    terms = []
    phases = scenario.phases
    for i, p in enumerate(phases):
        end = phases[i + 1].start_time if i + 1 < len(phases) else math.inf
        terms.append(p.disturbance.build(f'{scenario.name}/{seed}/{i}', p.start_time, end))
    channel = terms[0] if len(terms) == 1 else SumDisturbance(terms)
    if scenario.channel == 'speed':
        return DisturbanceProfile(u=channel)
    return DisturbanceProfile(r=channel)


def run_channel(name: str, law: str = 'asmibc', rate: float = 40.0, delay: float = 0.04, *,
                params: Optional[Mapping] = None, seed: Optional[int] = None,
                plant_dt: float = PLANT_DT, duration: Optional[float] = None) -> RunLog:
    """
    Run a single-channel scenario with a sampled, delayed controller.

    Parameters
    ----------
    name : str
        ``'yaw_ground'``, ``'yaw_water'`` or ``'speed'``.
    law : str
        A law of ``cdr_control.control.CONTROL_LAWS``.
    rate : float
        Control rate [Hz]; 1 / rate must be a whole multiple of ``plant_dt``.
    delay : float
        Transport delay from the measurement to the applied command [s]; a whole multiple of
        ``plant_dt``.
    params : mapping, optional
        Gains (keywords of the factory); default: the module's defaults.
    seed : int, optional
        Seed of the random disturbances (default: the scenario's).
    plant_dt : float
        RK4 step of the plant [s].
    duration : float, optional
        Simulated time [s] (default: the scenario's, 30 s).

    Returns
    -------
    RunLog
        One row per plant step: ``t``, ``output`` (psi or u), ``state`` (r or u),
        ``setpoint``, ``error`` (wrapped for yaw), ``bound``, ``command`` (the last computed
        command), ``applied`` (the delayed command the plant applies), ``limit`` (the
        controller's saturation), ``computed`` (1 on a control step), ``eta_hat`` (the
        controller's disturbance estimate) and ``disturbance`` (the true one). ``meta`` has the
        settings and the controller's per-step wall time.

    """
    scenario = _control_scenario(name)
    seed = scenario.seed if seed is None else seed
    n_ctrl = _steps_per(1.0 / float(rate), plant_dt, 'the control period')
    if n_ctrl < 1:
        raise ValueError(f'rate {rate} Hz is faster than the plant step')
    n_delay = _steps_per(float(delay), plant_dt, 'delay')
    ctrl_dt = n_ctrl * plant_dt
    phases = scenario.phases
    first = phases[0]
    is_speed = scenario.channel == 'speed'
    params = dict(params or {})
    water_set = water_parameters(damping=False)
    if is_speed:
        lims = {'ground': ground_drive_limits(), 'water': ground_drive_limits()}
        state0 = (0.0, 0.0, 0.0, scenario.initial_state[0], 0.0, 0.0)
    else:
        lims = {'ground': ground_drive_limits(), 'water': water_drive_limits()}
        state0 = (0.0, 0.0, scenario.initial_state[0], 0.0, 0.0, scenario.initial_state[1])
    plant = Plant(ground=ground_parameters(), water=water_set, domain=first.domain,
                  disturbance=_profile(scenario, seed), limits=lims, state=state0)
    lim = lims[first.domain]
    if is_speed:
        ctrl = make_speed_controller(law, mass=6.5, speed_bound=first.bound,
                                     max_thrust=lim.max_thrust, **params)
    else:
        ctrl = make_yaw_controller(law, inertia=0.108, yaw_rate_bound=first.bound,
                                   max_torque=lim.max_torque, **params)
    total = scenario.duration if duration is None else float(duration)
    n = int(round(total / plant_dt))
    starts = [p.start_time for p in phases]
    k = 0
    phase = first
    queue = deque()
    applied = 0.0
    cmd = 0.0
    rows = []
    append = rows.append
    update = ctrl.update
    step = plant.step
    cost = 0.0
    calls = 0
    for i in range(n):
        t = i * plant_dt
        while k + 1 < len(phases) and t + 1e-9 >= starts[k + 1]:
            k += 1
            phase = phases[k]
            plant.set_domain(phase.domain)
            new = lims[phase.domain]
            ctrl.max_output = new.max_thrust if is_speed else new.max_torque
            if phase.bound != ctrl.bound_target:
                ctrl.set_bound(phase.bound)
        _, _, psi, u, _, r = plant.state
        sp = phase.setpoint
        computed = i % n_ctrl == 0
        if computed:
            w0 = _time.perf_counter()
            if is_speed:
                cmd = update(u, sp, ctrl_dt)
            else:
                cmd = update(psi, r, sp, 0.0, ctrl_dt)
            cost += _time.perf_counter() - w0
            calls += 1
            queue.append((i + n_delay, cmd))
        while queue and queue[0][0] <= i:
            applied = queue.popleft()[1]
        if is_speed:
            step(applied, 0.0, plant_dt)
            append((t, u, u, sp, u - sp, phase.bound, cmd, applied, ctrl.max_output,
                    computed, ctrl.disturbance_estimate, plant.disturbance()[0]))
        else:
            step(0.0, applied, plant_dt)
            append((t, psi, r, sp, ssa(psi - sp), phase.bound, cmd, applied, ctrl.max_output,
                    computed, ctrl.disturbance_estimate, plant.disturbance()[2]))
    meta = {'scenario': name, 'law': law, 'rate_hz': float(rate), 'delay': float(delay),
            'params': params, 'seed': seed, 'plant_dt': plant_dt, 'duration': total,
            'phase_starts': starts, 'channel': scenario.channel,
            'step_cost_us': 1e6 * cost / max(calls, 1)}
    return RunLog(_CHANNEL_COLUMNS, _rows(rows, len(_CHANNEL_COLUMNS)), meta)


def _rows(rows, width):
    return np.array(rows, dtype=float).reshape(-1, width)


def channel_metrics(log: RunLog) -> Dict[str, Optional[float]]:
    """
    Return the study's figures of a ``run_channel`` log.

    Parameters
    ----------
    log : RunLog
        From ``run_channel``.

    Returns
    -------
    dict
        ``state_ratio`` (max |state| / bound), ``command_ratio`` (max |command| / limit over
        the control steps), ``saturation`` (fraction of the control steps at the limit),
        ``settling_time`` (the longest over the phases, None if a phase does not settle),
        ``steady_error`` (the largest over the phases) and ``violation_fraction`` (samples
        with |state| > bound).

    """
    t = log.t
    state_ratio = float(np.max(np.abs(log.state) / log.bound))
    on = log.computed > 0.5
    cmds = log.command[on]
    limit = log.limit[on]
    command_ratio = float(np.max(np.abs(cmds) / limit))
    saturation = metrics.saturation_fraction(cmds, limit)
    band = SETTLE_BAND['speed' if log.meta['channel'] == 'speed' else 'yaw']
    starts = list(log.meta['phase_starts']) + [float(t[-1]) + log.meta['plant_dt']]
    settle: Optional[float] = 0.0
    steady = 0.0
    for a, b in zip(starts[:-1], starts[1:]):
        end = b - 0.5 * log.meta['plant_dt']
        s = metrics.settling_time(t, log.error, band, event_time=a, t1=end)
        settle = None if (s is None or settle is None) else max(settle, s)
        e = metrics.steady_error(t, log.error, STEADY_TAIL, t1=end)
        steady = max(steady, e if e is not None else math.inf)
    return {'state_ratio': state_ratio, 'command_ratio': command_ratio,
            'saturation': saturation, 'settling_time': settle, 'steady_error': steady,
            'violation_fraction': metrics.violation_fraction(log.state, log.bound)}


def run_mission_delayed(law: str = 'asmibc', rate: float = 40.0, delay: float = 0.04, *,
                        mission: str = 'cross_domain', guidance: str = 'flos',
                        guidance_params: Optional[Mapping] = None,
                        yaw_params: Optional[Mapping] = None,
                        speed_params: Optional[Mapping] = None, seed: Optional[int] = None,
                        plant_dt: float = PLANT_DT, duration: Optional[float] = None) -> RunLog:
    """
    Run a FLOS mission with the onboard step sampled and delayed.

    Parameters
    ----------
    law : str
        The law of both loops.
    rate : float
        Rate of the onboard step [Hz] (guidance and both controllers).
    delay : float
        Transport delay of both commands [s].
    mission : str
        ``'turn_ground'``, ``'turn_water'`` or ``'cross_domain'``.
    guidance : str
        The guidance law.
    guidance_params : mapping, optional
        Its parameters (default: the law's defaults).
    yaw_params : mapping, optional
        Yaw gains (default: the module's defaults).
    speed_params : mapping, optional
        Speed gains.
    seed : int, optional
        Disturbance seed (default: the scenario's).
    plant_dt : float
        RK4 step [s].
    duration : float, optional
        Simulated time [s] (default: the scenario's).

    Returns
    -------
    RunLog
        Columns ``t``, ``r``, ``u``, ``yaw_rate_bound`` (the controller's effective bound),
        ``speed_bound``, ``torque`` / ``thrust`` (computed), their limits, ``y_e``, ``water``,
        ``done``, ``computed``; one row per plant step.

    """
    scenario = _mission(mission)
    n_ctrl = _steps_per(1.0 / float(rate), plant_dt, 'the control period')
    n_delay = _steps_per(float(delay), plant_dt, 'delay')
    ctrl_dt = n_ctrl * plant_dt
    plant = make_plant(scenario, seed)
    pipe = make_pipeline(scenario, guidance, law, law, guidance_params=guidance_params,
                         yaw_params=yaw_params, speed_params=speed_params)
    sc, yc = pipe.speed_controller, pipe.yaw_controller
    if plant.domain != pipe.domain:
        pipe.set_domain(plant.domain)
    total = scenario.duration if duration is None else float(duration)
    n = int(round(total / plant_dt))
    queue = deque()
    thrust = torque = 0.0
    applied = (0.0, 0.0)
    rows = []
    append = rows.append
    done_at = None
    ye = 0.0
    for i in range(n):
        computed = i % n_ctrl == 0
        x, y, psi, u, v, r = plant.odometry()
        if computed:
            if plant.domain != pipe.domain:
                pipe.set_domain(plant.domain)
            thrust, torque = pipe.step(x, y, psi, u, v, r, ctrl_dt)
            ye = pipe.output.cross_track_error
            if pipe.output.done and done_at is None:
                done_at = i * plant_dt
            queue.append((i + n_delay, thrust, torque))
        while queue and queue[0][0] <= i:
            _, f, tq = queue.popleft()
            applied = (f, tq)
        plant.step(applied[0], applied[1], plant_dt)
        append((i * plant_dt, r, u, yc.bound, sc.bound, torque, yc.max_output, thrust,
                sc.max_output, ye, plant.domain == 'water', done_at is not None, computed))
    cols = ('t', 'r', 'u', 'yaw_rate_bound', 'speed_bound', 'torque', 'torque_limit',
            'thrust', 'thrust_limit', 'y_e', 'water', 'done', 'computed')
    meta = {'scenario': scenario.name, 'law': law, 'rate_hz': float(rate),
            'delay': float(delay), 'completed': done_at is not None, 'completed_at': done_at,
            'domain_switches': plant.domain_switches}
    return RunLog(cols, _rows(rows, len(cols)), meta)


def mission_metrics(log: RunLog) -> Dict[str, Optional[float]]:
    """
    Return the study's figures of a ``run_mission_delayed`` log.

    Parameters
    ----------
    log : RunLog
        From ``run_mission_delayed``.

    Returns
    -------
    dict
        The ``channel_metrics`` keys (``settling_time``: the completion time, None if not
        completed; ``steady_error``: mean |y_e| before completion) plus ``thrust_saturation``
        and ``max_cross_track``.

    """
    on = log.computed > 0.5
    active = log.done < 0.5
    tq = log.torque[on]
    return {
        'state_ratio': float(np.max(np.abs(log.r) / log.yaw_rate_bound)),
        'command_ratio': float(np.max(np.abs(tq) / log.torque_limit[on])),
        'saturation': metrics.saturation_fraction(tq, log.torque_limit[on]),
        'settling_time': log.meta['completed_at'],
        'steady_error': float(np.mean(np.abs(log.y_e[active]))),
        'violation_fraction': metrics.violation_fraction(log.r, log.yaw_rate_bound),
        'thrust_saturation': metrics.saturation_fraction(log.thrust[on],
                                                         log.thrust_limit[on]),
        'max_cross_track': float(np.max(np.abs(log.y_e[active]))),
    }


def _gains(set_name: str, loop: str, law: str, latency: Optional[float]) -> Optional[dict]:
    gains = dict(PAPER_GAINS[loop][law]) if set_name == 'paper' else {}
    if set_name == 'no_guard' and law in LATENCY_LAWS:
        gains['bound_guard'] = False
    if latency and law in LATENCY_LAWS:
        gains['latency'] = latency
    return gains or None


#: The laws that take the ``latency`` keyword (the per-period caps; SMC and PID have none).
LATENCY_LAWS = ('asmibc', 'asmibc_no_adapt', 'ibc')


def study(scenarios: Iterable[str] = SCENARIOS, laws: Iterable[str] = LAWS,
          rates: Iterable[float] = RATES, delays: Iterable[float] = DELAYS,
          gains: str = 'default', seed: Optional[int] = None, latency: bool = False,
          guidance: str = 'flos', guidance_params: Optional[Mapping] = None) -> List[dict]:
    """
    Run every combination and return one row (a dict, ``STUDY_COLUMNS``) each.

    Parameters
    ----------
    scenarios : iterable of str
        Names of ``SCENARIOS``.
    laws : iterable of str
        Laws of ``cdr_control.control.CONTROL_LAWS``.
    rates : iterable of float
        Control rates [Hz].
    delays : iterable of float
        Transport delays [s].
    gains : str
        ``'default'`` (``default_gains``), ``'paper'`` (``PAPER_GAINS``, before the study) or
        ``'no_guard'`` (the defaults without the bound guard of ASMIBC).
    seed : int, optional
        Disturbance seed (default: each scenario's).
    latency : bool
        Tell ASMIBC / IBC the delay beyond one period (``latency = max(0, delay - 1/rate)``)
        instead of leaving their default 0.
    guidance : str
        Guidance law of the mission scenarios.
    guidance_params : mapping, optional
        Its parameters (e.g. the FLOS observer gains).

    Returns
    -------
    list of dict
        The rows, in the order scenario, law, rate, delay.

    """
    out = []
    for name in scenarios:
        if name not in SCENARIOS:
            raise ValueError(f'unknown scenario {name!r} (known: {", ".join(SCENARIOS)})')
        for law in laws:
            for rate in rates:
                for delay in delays:
                    extra = max(0.0, float(delay) - 1.0 / float(rate)) if latency else None
                    if name in MISSION_SCENARIOS:
                        log = run_mission_delayed(
                            law, rate, delay, mission=name, seed=seed, guidance=guidance,
                            guidance_params=guidance_params,
                            yaw_params=_gains(gains, 'yaw', law, extra),
                            speed_params=_gains(gains, 'speed', law, extra))
                        m = mission_metrics(log)
                    else:
                        loop = 'speed' if name == 'speed' else 'yaw'
                        log = run_channel(name, law, rate, delay, seed=seed,
                                          params=_gains(gains, loop, law, extra))
                        m = channel_metrics(log)
                    row = {'scenario': name, 'law': law, 'rate_hz': float(rate),
                           'delay_ms': 1e3 * float(delay), 'gains': gains}
                    row.update(m)
                    out.append(row)
    return out


def _fmt(value, digits=3) -> str:
    if value is None:
        return 'none'
    if isinstance(value, float) and math.isinf(value):
        return 'inf'
    return f'{value:.{digits}f}'


def format_table(rows: Sequence[Mapping], markdown: bool = False) -> str:
    """
    Return the rows as a text (or Markdown) table.

    Parameters
    ----------
    rows : sequence of mapping
        From ``study``.
    markdown : bool
        A Markdown table instead of aligned text.

    Returns
    -------
    str
        The table, one line per row, with a header.

    """
    head = ['scenario', 'law', 'gains', 'Hz', 'delay ms', 'max x/bound', 'max cmd/lim',
            'sat', 'settle s', 'steady err', 'viol']
    lines = []
    for r in rows:
        lines.append([r['scenario'], r['law'], r.get('gains', 'default'), f"{r['rate_hz']:g}",
                      f"{r['delay_ms']:g}", _fmt(r['state_ratio']), _fmt(r['command_ratio']),
                      _fmt(r['saturation']), _fmt(r['settling_time'], 2),
                      _fmt(r['steady_error'], 4), _fmt(r['violation_fraction'])])
    return _layout(head, lines, markdown)


def _layout(head: Sequence[str], lines: Sequence[Sequence[str]], markdown: bool) -> str:
    if markdown:
        out = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
        out += ['| ' + ' | '.join(cells) + ' |' for cells in lines]
        return '\n'.join(out)
    widths = [max([len(h)] + [len(c[i]) for c in lines]) for i, h in enumerate(head)]
    fmt = '  '.join('{:>%d}' % w for w in widths)
    return '\n'.join([fmt.format(*head)] + [fmt.format(*c) for c in lines])


def format_comparison(before: Sequence[Mapping], after: Sequence[Mapping],
                      key: str = 'state_ratio', markdown: bool = False) -> str:
    """
    Return one figure before -> after, per scenario and law, rates down, delays across.

    Parameters
    ----------
    before : sequence of mapping
        ``study(..., gains='paper')``.
    after : sequence of mapping
        ``study(...)`` over the same combinations.
    key : str
        The figure (a ``STUDY_COLUMNS`` name), e.g. ``'state_ratio'`` or ``'saturation'``.
    markdown : bool
        A Markdown table.

    Returns
    -------
    str
        The table: ``scenario``, ``law``, ``Hz``, then one ``before -> after`` column per
        delay.

    """
    def index(rows):
        return {(r['scenario'], r['law'], r['rate_hz'], r['delay_ms']): r for r in rows}

    b, a = index(before), index(after)
    delays = sorted({k[3] for k in a})
    groups = []
    for k in a:
        if k[:3] not in groups:
            groups.append(k[:3])
    head = ['scenario', 'law', 'Hz'] + [f'{d:g} ms' for d in delays]
    lines = []
    for scenario, law, rate in groups:
        cells = [scenario, law, f'{rate:g}']
        for d in delays:
            ra, rb = a.get((scenario, law, rate, d)), b.get((scenario, law, rate, d))
            cells.append('' if ra is None else
                         f"{_fmt(rb[key]) if rb else '?'} -> {_fmt(ra[key])}")
        lines.append(cells)
    return _layout(head, lines, markdown)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the study from the command line and print its table.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (0).

    """
    ap = argparse.ArgumentParser(prog='python -m cdr_sim.delay_study',
                                 description=__doc__.split('\n')[1])
    ap.add_argument('--scenarios', nargs='+', default=list(SCENARIOS), choices=SCENARIOS)
    ap.add_argument('--laws', nargs='+', default=list(LAWS), choices=CONTROL_LAWS)
    ap.add_argument('--rates', nargs='+', type=float, default=list(RATES), help='Hz')
    ap.add_argument('--delays', nargs='+', type=float, default=[1e3 * d for d in DELAYS],
                    help='ms')
    ap.add_argument('--gains', choices=('default', 'paper', 'no_guard', 'compare',
                                        'guard_compare'), default='default',
                    help="'paper': the laws as before this study (PAPER_GAINS); 'no_guard': "
                         "the defaults without the bound guard; 'compare': paper -> default, "
                         "'guard_compare': no_guard -> default, one before -> after table "
                         'per figure')
    ap.add_argument('--latency', action='store_true',
                    help='give ASMIBC / IBC latency = delay - 1/rate (default: 0)')
    ap.add_argument('--guidance', default='flos', choices=GUIDANCE_LAWS,
                    help='guidance law of the mission scenarios')
    ap.add_argument('--guidance-params', default=None,
                    help='JSON mapping of its parameters, e.g. \'{"observer_gain": 0.25}\'')
    ap.add_argument('--seed', type=int, default=None)
    ap.add_argument('--markdown', action='store_true')
    ap.add_argument('--json', default=None, help='write the rows to this file')
    args = ap.parse_args(argv)
    gp = json.loads(args.guidance_params) if args.guidance_params else None
    kw = {'seed': args.seed, 'latency': args.latency, 'guidance': args.guidance,
          'guidance_params': gp}
    delays = [d * 1e-3 for d in args.delays]
    if args.gains in ('compare', 'guard_compare'):
        first = 'paper' if args.gains == 'compare' else 'no_guard'
        before = study(args.scenarios, args.laws, args.rates, delays, first, **kw)
        after = study(args.scenarios, args.laws, args.rates, delays, 'default', **kw)
        rows = before + after
        for key, title in (('state_ratio', 'max |state| / bound'),
                           ('saturation', 'fraction of control steps at the actuator limit'),
                           ('settling_time', 'settling time [s]')):
            print(f'{title}, before -> after')
            print(format_comparison(before, after, key, args.markdown))
            print()
    else:
        rows = study(args.scenarios, args.laws, args.rates, delays, args.gains, **kw)
        print(format_table(rows, args.markdown))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
