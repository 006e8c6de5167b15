"""
Reproduce the paper's quantitative claims with this project's code, side by side.

``python -m cdr_sim.reproduce [--out DIR] [--monte-carlo N] [--jobs J] [--no-plots]``
(``scripts/reproduce.sh`` wraps it) writes into DIR (default ``runs/reproduce``):

- ``results.json`` with exactly the keys ``case1``, ``case2``, ``control``, ``paper`` and
  ``settings`` (issue 4: the rows of the paper's Table 2 and Table 3 per guidance law, the
  control-scenario figures per controller, the paper's own values under the same keys, and
  every parameter and seed used). A time that never happens is ``null``.
- ``results.md``: the tables side by side (ours | paper), the claims checked, and the choices
  the paper leaves open.
- PNG figures equivalent to the paper's Figures 6-19.
- with ``--monte-carlo N``: ``montecarlo.json`` and a section of results.md
  (:mod:`cdr_sim.montecarlo`).

Every run is closed loop: the guidance laws of Cases 1 and 2 steer the 3-DOF model through
the ASMIBC speed and yaw loops at 1 kHz (the paper's step), so the planned heading psi_d is
the guidance output while the robot really turns. The metric definitions are those of
:mod:`cdr_sim.metrics`; the readings the paper leaves open are listed in ``CHOICES`` and in
results.md.
"""

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time
from typing import Dict, Mapping, Optional

from cdr_control.guidance import COMMON_DEFAULTS, LAW_DEFAULTS
from cdr_sim import metrics as M
from cdr_sim import scenarios as S
from cdr_sim.closed_loop import run_control, run_mission
import numpy as np

GUIDANCE = ('LOS', 'ELOS', 'ALOS', 'FLOS')
CONTROLLERS = ('ASMIBC', 'ASMIBC_NO_ADAPT', 'IBC', 'SMC', 'PID')
CONTROL_SCENARIOS = ('second_order', 'speed', 'yaw_ground', 'yaw_water')

CASE1_KEYS = ('std_ye_0_15', 'max_ye_0_15', 't_converge_0_15', 'std_ye_15_28', 'max_ye_15_28',
              't_converge_15_28', 't_yaw_0_15', 't_yaw_15_28', 'overshoot_0_15',
              'overshoot_15_28')
CASE2_KEYS = ('std_ye', 'max_ye_0_15', 't_converge_0_15', 't_heading_0_15',
              'mean_t_converge_15_70', 'mean_t_heading_15_70')
CONTROL_KEYS = ('steady_error', 'max_abs_state', 'bound', 'bound_exceeded', 'settling_time',
                'max_abs_input')

#: Tolerances of the metrics (the paper gives 0.01 m for y_e and 0.05 rad for Case 2).
YE_TOLERANCE = 0.01
HEADING_TOLERANCE = 0.05
STEADY_TAIL = 2.0

#: The paper's Table 2 (Case 1) and Table 3 (Case 2), typed in once, SI units, overshoot as a
#: fraction, "NAN" as None. The paper's column order is LOS, ELOS, ALOS, FLOS in Table 2 and
#: FLOS, LOS, ALOS, ELOS in Table 3; here every law is keyed by name.
PAPER = {
    'case1': {
        'LOS': {'std_ye_0_15': 0.1843, 'max_ye_0_15': 0.0, 't_converge_0_15': 4.35,
                'std_ye_15_28': 0.1032, 'max_ye_15_28': 0.5164, 't_converge_15_28': None,
                't_yaw_0_15': 6.3470, 't_yaw_15_28': 7.270, 'overshoot_0_15': 0.5144,
                'overshoot_15_28': 0.0075},
        'ELOS': {'std_ye_0_15': 0.1685, 'max_ye_0_15': 0.018, 't_converge_0_15': 4.00,
                 'std_ye_15_28': 0.0473, 'max_ye_15_28': 0.1588, 't_converge_15_28': 4.4970,
                 't_yaw_0_15': 6.4910, 't_yaw_15_28': 6.1650, 'overshoot_0_15': 1.9666,
                 'overshoot_15_28': 0.0438},
        'ALOS': {'std_ye_0_15': 0.2306, 'max_ye_0_15': 0.2053, 't_converge_0_15': 8.49,
                 'std_ye_15_28': 0.1322, 'max_ye_15_28': 0.1154, 't_converge_15_28': 7.404,
                 't_yaw_0_15': 10.6360, 't_yaw_15_28': 9.2110, 'overshoot_0_15': 0.5537,
                 'overshoot_15_28': 0.0708},
        'FLOS': {'std_ye_0_15': 0.16, 'max_ye_0_15': 0.0, 't_converge_0_15': 3.72,
                 'std_ye_15_28': 0.0264, 'max_ye_15_28': 0.3629, 't_converge_15_28': 2.784,
                 't_yaw_0_15': 5.7662, 't_yaw_15_28': 4.9750, 'overshoot_0_15': 1.1428,
                 'overshoot_15_28': 0.0548},
    },
    'case2': {
        'FLOS': {'std_ye': 0.2780, 'max_ye_0_15': 0.0, 't_converge_0_15': 4.2190,
                 't_heading_0_15': 3.2380, 'mean_t_converge_15_70': 2.3950,
                 'mean_t_heading_15_70': 4.1810},
        'LOS': {'std_ye': 0.3193, 'max_ye_0_15': 0.0, 't_converge_0_15': 5.722,
                't_heading_0_15': 4.4880, 'mean_t_converge_15_70': 2.4200,
                'mean_t_heading_15_70': 4.2340},
        'ALOS': {'std_ye': 0.3329, 'max_ye_0_15': 0.7443, 't_converge_0_15': 11.311,
                 't_heading_0_15': 7.7780, 'mean_t_converge_15_70': 3.2040,
                 'mean_t_heading_15_70': 6.9530},
        'ELOS': {'std_ye': 0.2942, 'max_ye_0_15': 0.3009, 't_converge_0_15': 11.286,
                 't_heading_0_15': 6.8250, 'mean_t_converge_15_70': 5.1020,
                 'mean_t_heading_15_70': 5.7670},
    },
}

#: What the paper's section 5.2 text says about each control scenario (it has no table).
PAPER_CONTROL_TEXT = {
    'second_order': 'Only ASMIBC tracks 1 without static error (converges within 6 s after '
                    'the step); ASMIBC without adaptation about 0.05 static error; SMC about '
                    '1.5 static error; IBC loses the constraint (constant desired value); PID '
                    'converges slowly.',
    'speed': 'All but IBC track 2 m/s on the ground; on water only ASMIBC tracks 1 m/s; '
             'ASMIBC without adaptation about 0.05 m/s static error.',
    'yaw_ground': 'ASMIBC and PID follow the yaw; SMC 0.3 rad and IBC 0.4 rad static error; '
                  'ASMIBC without adaptation about 0.1 rad/s yaw-rate error; ASMIBC and IBC '
                  'keep abs(r) < 2.5 rad/s, SMC and PID exceed it.',
    'yaw_water': 'ASMIBC with and without adaptation follow and stay inside 1.5 rad/s; SMC and '
                 'IBC about 0.2 rad static error; PID converges slowly; IBC cannot constrain '
                 'the yaw rate with the input limit.',
}

#: The choices the paper leaves open, as stated in results.md.
CHOICES = [
    ('Closed loop', 'Cases 1 and 2 run the guidance law with the ASMIBC speed and yaw loops on '
                    'the 3-DOF model (RK4, 1 ms), not with an ideal heading: psi_d is the '
                    'planned heading, psi the real one.'),
    ('Case 1 path', 'The line y = x with waypoints every 10 m from (0, 0) to (60, 60); start '
                    '(2, 1), heading 0, u = 2 m/s.'),
    ('Case 1 drift', 'A body-frame lateral velocity v = -0.5 m/s (to the right) from 15 s '
                     '(math.md section 1), which makes the ideal heading 1.0304 rad.'),
    ('Case 2 hexagon', 'Corners (0, 0), (32, 0), (43.31, 11.31), (32, 22.63), (0, 22.63), '
                       '(-11.31, 11.31), back to (0, 0): the paper gives only the segment '
                       'headings. Start (2, 3), heading 0, 2 m/s.'),
    ('FLOS exponent p', '0.5 (not given by the paper); k1 = 0.5 read as the FESO gain k1o '
                        '(math.md section 3).'),
    ('Observer gains', 'FESO l1 = 2, l2 = 5; ELOS k = 1.5; ALOS gamma = 0.3 (paper values).'),
    ('Max y_e 0-15 s', 'Read as the crossing overshoot (the largest y_e on the side opposite '
                       'to the start): the paper reports 0 for LOS with a 0.7 m initial '
                       'offset, which only this reading gives.'),
    ('Convergence time', 'Time until abs(y_e) < 0.01 m for the rest of the window (settle '
                         'time); after the drift this is the only meaningful reading.'),
    ('Yaw time', 'Time until the planned heading psi_d stays within 0.05 rad of the ideal '
                 'heading (Case 1: 0.785, then 1.0304 rad; Case 2: the segment angle). The '
                 'paper states 0.05 rad for Case 2 only.'),
    ('Yaw overshoot', 'Of psi_d, as a fraction of the step (0 -> 0.785 rad from the initial '
                      'heading 0; 0.785 -> 1.0304 rad after the drift).'),
    ('Case 2 15-70 s means', 'Mean over the segments that start after 15 s of the per-segment '
                             'settle time (from the switch); segments that do not settle '
                             'are left out and counted in results.md.'),
    ('Disturbance spectra', "Gaussian, redrawn every 10 ms, the paper's means; spread 0.1 "
                            '(ground surge), 0.5 (water surge) m/s^2 and 1 rad/s^2 (yaw).'),
    ('Control plants', "Single channel (paper section 5.2): u' = F/m1 + d, r' = T/m3 + d with "
                       'the true water m1 = 7.5 kg, m3 = 0.158 kg m^2 and controllers '
                       "assuming 6.5 kg, 0.108 kg m^2; x2' = u + d for the ideal plant; "
                       'drive limits 25 N, 12.5 N m (rated M2006, both domains).'),
    ('Controller gains', 'The defaults of cdr_control.control (listed under settings in '
                         'results.json), the same in every scenario as in the paper.'),
    ('Settling band', '5 % of the last set-point step (second order: of the set point) after '
                      'the last event; steady error: mean |error| over the last 2 s.'),
]


# -- metrics of one run -----------------------------------------------------------------------

def _heading_at(scenario, t: float) -> float:
    value = scenario.ideal_heading[0][1]
    for t0, h in scenario.ideal_heading:
        if t + 1e-9 >= t0:
            value = h
    return value


def case1_metrics(log, scenario: S.MissionScenario) -> Dict[str, Optional[float]]:
    """
    Return the Table 2 row of one Case 1 run (keys ``CASE1_KEYS``).

    Parameters
    ----------
    log : RunLog
        The mission log.
    scenario : MissionScenario
        Case 1 (its ``windows`` and ``ideal_heading``).

    Returns
    -------
    dict
        The ten figures; ``None`` for a time that never happens.

    """
    (a0, a1), (b0, b1) = scenario.windows
    t, ye, psi_d = log.t, log.y_e, log.psi_d
    h0 = _heading_at(scenario, a0)
    h1 = _heading_at(scenario, b0)
    psi0 = scenario.start[2]
    tol = HEADING_TOLERANCE
    return {
        'std_ye_0_15': M.std_in_window(t, ye, a0, a1),
        'max_ye_0_15': M.crossing_overshoot(t, ye, a0, a1),
        't_converge_0_15': M.settle_time(t, ye, YE_TOLERANCE, a0, a1),
        'std_ye_15_28': M.std_in_window(t, ye, b0, b1),
        'max_ye_15_28': M.max_abs_in_window(t, ye, b0, b1),
        't_converge_15_28': M.settle_time(t, ye, YE_TOLERANCE, b0, b1),
        't_yaw_0_15': M.settle_time(t, psi_d - h0, tol, a0, a1, angle=True),
        't_yaw_15_28': M.settle_time(t, psi_d - h1, tol, b0, b1, angle=True),
        'overshoot_0_15': M.overshoot(t, psi_d, h0, psi0, a0, a1, angle=True),
        'overshoot_15_28': M.overshoot(t, psi_d, h1, h0, b0, b1, angle=True),
    }


def case2_metrics(log, scenario: S.MissionScenario) -> Dict[str, Optional[float]]:
    """
    Return the Table 3 row of one Case 2 run (keys ``CASE2_KEYS``) and the segment details.

    The 0-15 s figures are taken on the first segment (up to 15 s or its end, whichever
    comes first); the 15-70 s means over the segments that become active after 15 s.

    Parameters
    ----------
    log : RunLog
        The mission log.
    scenario : MissionScenario
        Case 2.

    Returns
    -------
    dict
        The six figures, plus ``'_segments'`` (per-segment details, not part of results.json).

    """
    (a0, a1), (b0, b1) = scenario.windows
    t, ye, psi_d, phi, seg = log.t, log.y_e, log.psi_d, log.phi, log.segment
    heading_error = M.wrap(psi_d - phi)
    intervals = M.segment_intervals(t, seg)
    first_end = min(a1, intervals[1][1]) if len(intervals) > 1 else a1
    conv = M.segment_settle_times(t, ye, seg, YE_TOLERANCE, t0=b0, t1=b1)
    head = M.segment_settle_times(t, heading_error, seg, HEADING_TOLERANCE, t0=b0, t1=b1)
    return {
        'std_ye': M.std_in_window(t, ye, a0, b1),
        'max_ye_0_15': M.crossing_overshoot(t, ye, a0, first_end),
        't_converge_0_15': M.settle_time(t, ye, YE_TOLERANCE, a0, first_end),
        't_heading_0_15': M.settle_time(t, heading_error, HEADING_TOLERANCE, a0, first_end),
        'mean_t_converge_15_70': M.mean_or_none([c[2] for c in conv]),
        'mean_t_heading_15_70': M.mean_or_none([h[2] for h in head]),
        '_segments': {'first_segment_end': first_end,
                      'converge': [list(c) for c in conv], 'heading': [list(h) for h in head]},
    }


def control_metrics(log, scenario: S.ControlScenario) -> Dict[str, object]:
    """
    Return the figures of one control-scenario run (keys ``CONTROL_KEYS``).

    Parameters
    ----------
    log : RunLog
        The control log.
    scenario : ControlScenario
        The scenario (bounds, events, settling band).

    Returns
    -------
    dict
        ``steady_error``, ``max_abs_state``, ``bound``, ``bound_exceeded``,
        ``settling_time`` (``None`` if it never settles), ``max_abs_input``.

    """
    angle = scenario.channel == 'yaw'
    return {
        'steady_error': M.steady_error(log.t, log.error, STEADY_TAIL, angle=angle),
        'max_abs_state': M.max_abs(log.state),
        'bound': float(min(p.bound for p in scenario.phases)),
        'bound_exceeded': M.bound_exceeded(log.state, log.bound),
        'settling_time': M.settling_time(log.t, log.error, scenario.settle_band_abs,
                                         scenario.last_event_time, angle=angle),
        'max_abs_input': M.max_abs(log.command),
    }


def _json_row(row: Mapping) -> dict:
    out = {}
    for k, v in row.items():
        if k.startswith('_'):
            continue
        out[k] = v if isinstance(v, bool) else M.json_number(v)
    return out


# -- settings ---------------------------------------------------------------------------------

def controller_gains(controller) -> dict:
    """Return the public numeric and boolean attributes of a controller (its gains)."""
    out = {}
    for cls in type(controller).__mro__:
        for name in getattr(cls, '__slots__', ()):
            if name.startswith('_') or name in out:
                continue
            value = getattr(controller, name, None)
            if isinstance(value, (bool, int, float, str)):
                out[name] = value
    return dict(sorted(out.items()))


def _git_commit() -> Optional[str]:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        out = subprocess.run(['git', '-C', root, 'rev-parse', 'HEAD'], capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def collect_settings(runs: Mapping, scenarios: Mapping) -> dict:
    """
    Return every parameter and seed used (the ``settings`` key of results.json).

    Parameters
    ----------
    runs : mapping
        ``{'controllers': {...}}`` gains gathered from the controller objects.
    scenarios : mapping
        The scenarios run, by name.

    Returns
    -------
    dict
        JSON-able settings.

    """
    from cdr_control.mixing import ground_drive_limits, water_drive_limits
    from cdr_control.pipeline import default_domain_settings
    from cdr_sim import dynamics
    return {
        'scenarios': {name: sc.to_mapping() for name, sc in scenarios.items()},
        'guidance': {'common': dict(COMMON_DEFAULTS),
                     'laws': {k.upper(): dict(v) for k, v in LAW_DEFAULTS.items()}},
        'controllers': runs.get('controllers', {}),
        'mission_controllers': runs.get('mission_controllers', {}),
        'pipeline_domain_settings': {d: s.to_mapping()
                                     for d, s in default_domain_settings().items()},
        'plant': {'ground': dynamics.ground_parameters().to_mapping(),
                  'water': dynamics.water_parameters().to_mapping(),
                  'water_control_scenarios': dynamics.water_parameters(
                      damping=False).to_mapping()},
        'drive_limits': {'ground': ground_drive_limits().to_mapping(),
                         'water': water_drive_limits().to_mapping(),
                         'control_scenarios': ground_drive_limits().to_mapping()},
        'timing': {'plant_dt': 0.001, 'control_period': 0.001},
        'metrics': {'ye_tolerance': YE_TOLERANCE, 'heading_tolerance': HEADING_TOLERANCE,
                    'steady_tail': STEADY_TAIL,
                    'definitions': dict(CHOICES)},
        'seeds': {name: sc.seed for name, sc in scenarios.items()},
        'software': {'python': platform.python_version(), 'numpy': np.__version__,
                     'platform': platform.platform(), 'git_commit': _git_commit()},
    }


# -- the reproduction -------------------------------------------------------------------------

def run_all(case_durations: Optional[Mapping[str, float]] = None,
            control_duration_scale: float = 1.0, laws=GUIDANCE, controllers=CONTROLLERS,
            control_scenarios=CONTROL_SCENARIOS, verbose: bool = False) -> dict:
    """
    Run Cases 1 and 2 for every guidance law and every control scenario for every controller.

    Parameters
    ----------
    case_durations : mapping, optional
        Override the duration of 'case1' / 'case2' (tests use shorter runs).
    control_duration_scale : float
        Scale the control scenarios in time (phase starts, steps and duration) (tests).
    laws : sequence of str
        Guidance laws to run (upper case names).
    controllers : sequence of str
        Controllers to run (upper case names).
    control_scenarios : sequence of str
        Control scenarios to run.
    verbose : bool
        Print one line per run.

    Returns
    -------
    dict
        ``{'results': {...results.json without paper/settings...}, 'logs': {...},
        'scenarios': {...}, 'segments': {...}, 'controllers': {...}, 'wall': seconds}``.

    """
    wall0 = time.perf_counter()
    scen = {'case1': S.case1(), 'case2': S.case2()}
    for name, duration in (case_durations or {}).items():
        scen[name] = scen[name].with_changes(duration=float(duration))
    results = {'case1': {}, 'case2': {}, 'control': {}}
    logs = {'case1': {}, 'case2': {}, 'control': {}}
    segments = {}
    mission_gains = {}
    for case in ('case1', 'case2'):
        sc = scen[case]
        for law in laws:
            log = run_mission(sc, guidance=law.lower())
            logs[case][law] = log
            if case == 'case1':
                row = case1_metrics(log, sc)
            else:
                row = case2_metrics(log, sc)
                segments[law] = row['_segments']
            results[case][law] = _json_row(row)
            if verbose:
                print(f'  {case} {law:5s} {log.meta["wall_time"]:.2f} s wall', flush=True)
    from cdr_sim.closed_loop import make_pipeline
    pipe = make_pipeline(scen['case1'])
    mission_gains = {'speed': controller_gains(pipe.speed_controller),
                     'yaw': controller_gains(pipe.yaw_controller)}
    control_gains = {}
    for name in control_scenarios:
        sc = S.get_scenario(name)
        if control_duration_scale != 1.0:
            sc = _scale_control(sc, control_duration_scale)
        scen[name] = sc
        results['control'][name] = {}
        logs['control'][name] = {}
        for law in controllers:
            log = run_control(sc, law.lower())
            logs['control'][name][law] = log
            results['control'][name][law] = _json_row(control_metrics(log, sc))
            if verbose:
                print(f'  {name} {law:15s} {log.meta["wall_time"]:.2f} s wall', flush=True)
        control_gains[name] = {law: _control_gains(sc, law) for law in controllers}
    return {'results': results, 'logs': logs, 'scenarios': scen, 'segments': segments,
            'controllers': {'control_scenarios': control_gains},
            'mission_controllers': mission_gains, 'wall': time.perf_counter() - wall0}


def _control_gains(scenario: S.ControlScenario, law: str) -> dict:
    from cdr_control.control import make_second_order_controller, make_speed_controller, \
        make_yaw_controller
    bound = scenario.phases[0].bound
    if scenario.channel == 'speed':
        c = make_speed_controller(law.lower(), speed_bound=bound)
    elif scenario.channel == 'yaw':
        c = make_yaw_controller(law.lower(), yaw_rate_bound=bound)
    else:
        c = make_second_order_controller(law.lower(), input_gain=scenario.input_gain,
                                         state_bound=bound)
    return controller_gains(c)


def _scale_control(sc: S.ControlScenario, scale: float) -> S.ControlScenario:
    phases = []
    for p in sc.phases:
        d = p.disturbance
        steps = tuple((t * scale, v) for t, v in d.steps)
        phases.append(S.ControlPhase(p.start_time * scale, p.setpoint, p.bound, p.domain,
                                     S.ChannelDisturbance(d.mean, d.std, d.period, steps)))
    return sc.with_changes(phases=tuple(phases), duration=sc.duration * scale)


def build_results(run: Mapping) -> dict:
    """Return the results.json content (exactly the contract's keys) of a ``run_all`` run."""
    settings = collect_settings({'controllers': run['controllers'],
                                 'mission_controllers': run['mission_controllers']},
                                run['scenarios'])
    settings['case2_segments'] = run['segments']
    return {'case1': run['results']['case1'], 'case2': run['results']['case2'],
            'control': run['results']['control'], 'paper': PAPER, 'settings': settings}


def check_claims(results: Mapping, logs: Optional[Mapping] = None) -> list:
    """
    Check the paper's key claims against our results.

    Parameters
    ----------
    results : mapping
        The results.json content.
    logs : mapping, optional
        The run logs (for the steady LOS offset); without them the claims that need a log
        are skipped.

    Returns
    -------
    list of dict
        ``{'claim', 'ours', 'holds'}`` per claim.

    """
    out = []
    c1 = results.get('case1', {})
    c2 = results.get('case2', {})

    def add(claim, ours, holds):
        out.append({'claim': claim, 'ours': ours, 'holds': bool(holds)})

    if logs and 'LOS' in logs.get('case1', {}):
        log = logs['case1']['LOS']
        end = float(log.t[-1])
        offset = M.mean_abs_in_window(log.t, log.y_e, end - 3.0, end)
        add('LOS keeps a cross-track offset near 0.5 m after the drift (paper: 0.5164 m)',
            f'{offset:.3f} m (mean abs(y_e) over the last 3 s)', abs(offset - 0.5) < 0.1)
    for law in ('ELOS', 'ALOS', 'FLOS'):
        if law in c1:
            t = c1[law]['t_converge_15_28']
            add(f'{law} removes the cross-track error after the drift (abs(y_e) < 0.01 m)',
                'never' if t is None else f'after {t:.2f} s', t is not None)
    if all(k in c1 for k in GUIDANCE):
        fastest = min(GUIDANCE, key=lambda k: _inf(c1[k]['t_converge_0_15']))
        add('FLOS converges fastest in Case 1, 0-15 s (paper: 3.72 s)', fastest,
            fastest == 'FLOS')
        fastest = min(('ELOS', 'ALOS', 'FLOS'), key=lambda k: _inf(c1[k]['t_converge_15_28']))
        add('FLOS converges fastest after the drift (paper: 2.784 s)', fastest,
            fastest == 'FLOS')
        best = min(GUIDANCE, key=lambda k: _inf(c1[k]['std_ye_15_28']))
        add('FLOS has the smallest y_e spread after the drift (paper: 0.0264 m)', best,
            best == 'FLOS')
        worst = max(GUIDANCE, key=lambda k: _inf(c1[k]['t_yaw_0_15'], -1.0))
        add('ALOS is the slowest to plan the heading in Case 1 (paper)', worst, worst == 'ALOS')
    if all(k in c2 for k in GUIDANCE):
        best = min(GUIDANCE, key=lambda k: _inf(c2[k]['std_ye']))
        add('FLOS has the smallest y_e spread in Case 2 (paper: 0.278 m)', best, best == 'FLOS')
        fastest = min(GUIDANCE, key=lambda k: _inf(c2[k]['t_converge_0_15']))
        add('FLOS converges fastest in Case 2, 0-15 s (paper: 4.219 s)', fastest,
            fastest == 'FLOS')
    ctrl = results.get('control', {})
    exceeded = [f'{s}/ASMIBC' for s, rows in ctrl.items()
                if 'ASMIBC' in rows and rows['ASMIBC']['bound_exceeded']]
    if ctrl:
        add('ASMIBC never exceeds a bound in any control scenario',
            'exceeded in ' + ', '.join(exceeded) if exceeded else 'never exceeded',
            not exceeded)
        exceeded = [f'{s}/ASMIBC_NO_ADAPT' for s, rows in ctrl.items()
                    if 'ASMIBC_NO_ADAPT' in rows and rows['ASMIBC_NO_ADAPT']['bound_exceeded']]
        add('ASMIBC without adaptation stays inside the bounds too',
            'exceeded in ' + ', '.join(exceeded) if exceeded else 'never exceeded',
            not exceeded)
        for s, rows in ctrl.items():
            if 'ASMIBC' in rows and 'IBC' in rows:
                a = rows['ASMIBC']['steady_error']
                b = rows['IBC']['steady_error']
                add(f'{s}: ASMIBC has a smaller steady error than IBC',
                    f'{a:.4f} vs {b:.4f}', a < b)
        yg = ctrl.get('yaw_ground', {})
        if 'SMC' in yg and 'PID' in yg:
            over = [k for k in ('SMC', 'PID') if yg[k]['bound_exceeded']]
            add('yaw_ground: SMC and PID exceed the 2.5 rad/s bound (paper)',
                ', '.join(over) or 'neither', len(over) == 2)
        if 'IBC' in yg:
            add('yaw_ground: IBC keeps the yaw rate inside 2.5 rad/s (paper)',
                f'max abs(r) {yg["IBC"]["max_abs_state"]:.4f} rad/s',
                not yg['IBC']['bound_exceeded'])
        yw = ctrl.get('yaw_water', {})
        if 'IBC' in yw:
            add('yaw_water: IBC cannot keep the yaw rate inside 1.5 rad/s (paper)',
                f'max abs(r) {yw["IBC"]["max_abs_state"]:.4f} rad/s',
                yw['IBC']['bound_exceeded'])
    return out


def _inf(value, default=math.inf) -> float:
    return default if value is None else value


# -- output -----------------------------------------------------------------------------------

def _fmt(value, key: str = '') -> str:
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if key.startswith('overshoot'):
        return f'{100.0 * value:.1f} %'
    if abs(value) >= 100:
        return f'{value:.1f}'
    return f'{value:.4f}' if abs(value) < 1 else f'{value:.3f}'


_CASE1_LABELS = {
    'std_ye_0_15': '0-15 s, std y_e (m)', 'max_ye_0_15': '0-15 s, max y_e (m) [crossing]',
    't_converge_0_15': '0-15 s, time to abs(y_e) < 0.01 m (s)',
    'std_ye_15_28': '15-28 s, std y_e (m)', 'max_ye_15_28': '15-28 s, max abs(y_e) (m)',
    't_converge_15_28': '15-28 s, time to abs(y_e) < 0.01 m (s)',
    't_yaw_0_15': '0-15 s, time to the ideal yaw 0.785 rad (s)',
    't_yaw_15_28': '15-28 s, time to the ideal yaw 1.031 rad (s)',
    'overshoot_0_15': '0-15 s, yaw overshoot (0.785 rad)',
    'overshoot_15_28': '15-28 s, yaw overshoot (1.031 rad)',
}
_CASE2_LABELS = {
    'std_ye': 'std y_e (m)', 'max_ye_0_15': '0-15 s, max y_e (m) [crossing]',
    't_converge_0_15': '0-15 s, y_e convergence time (s)',
    't_heading_0_15': '0-15 s, heading planning time (s)',
    'mean_t_converge_15_70': '15-70 s, mean y_e convergence time (s)',
    'mean_t_heading_15_70': '15-70 s, mean heading planning time (s)',
}


def _side_by_side(ours: Mapping, paper: Mapping, keys, labels, laws) -> str:
    head = '| metric | ' + ' | '.join(f'{law} ours | {law} paper' for law in laws) + ' |'
    sep = '|---|' + '---:|' * (2 * len(laws))
    lines = [head, sep]
    for k in keys:
        cells = []
        for law in laws:
            cells.append(_fmt(ours.get(law, {}).get(k), k))
            cells.append(_fmt(paper.get(law, {}).get(k), k) if k in paper.get(law, {})
                         else 'n/a')
        lines.append(f'| {labels[k]} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _control_table(rows: Mapping) -> str:
    lines = ['| controller | steady error | max abs state | bound | exceeded | settling (s) | '
             'max abs input |', '|---|---:|---:|---:|:---:|---:|---:|']
    for law, r in rows.items():
        lines.append(f'| {law} | {_fmt(r["steady_error"])} | {_fmt(r["max_abs_state"])} | '
                     f'{_fmt(r["bound"])} | {_fmt(r["bound_exceeded"])} | '
                     f'{_fmt(r["settling_time"])} | {_fmt(r["max_abs_input"])} |')
    return '\n'.join(lines)


_UNITS = {'second_order': ('x1 error', 'x2', 'u'), 'speed': ('m/s', 'm/s', 'N'),
          'yaw_ground': ('rad', 'rad/s', 'N m'), 'yaw_water': ('rad', 'rad/s', 'N m')}


def write_markdown(path: str, results: Mapping, claims: list, figures: Mapping,
                   segments: Mapping, wall: float, mc_section: str = '',
                   extra: Optional[Mapping] = None) -> None:
    """
    Write results.md: the tables side by side, the claims, the choices, the reading.

    Parameters
    ----------
    path : str
        Output file.
    results : mapping
        The results.json content.
    claims : list
        ``check_claims`` output.
    figures : mapping
        Figure file names by key (may be empty).
    segments : mapping
        Case 2 per-segment details per law.
    wall : float
        Wall time of the runs [s].
    mc_section : str
        Markdown of the Monte Carlo study (optional).
    extra : mapping, optional
        ``extra_figures`` output for the reading.

    """
    c1, c2, paper = results['case1'], results['case2'], results['paper']
    laws1 = [law for law in GUIDANCE if law in c1]
    laws2 = [law for law in ('FLOS', 'LOS', 'ALOS', 'ELOS') if law in c2]
    sw = results['settings']['software']
    out = [
        '# Reproduction of Wang et al., Appl. Sci. 2022, 12, 5935 (FLOS and ASMIBC)',
        '',
        f'Generated by `python -m cdr_sim.reproduce` on {datetime.date.today().isoformat()} '
        f'(commit `{(sw.get("git_commit") or "unknown")[:10]}`, Python {sw["python"]}, '
        f'{wall:.1f} s of runs). Every number below comes from `results.json` beside this '
        "file; the paper's own values are under its `paper` key.",
        '',
        'All runs are closed loop: the guidance law steers the unified 3-DOF model '
        '(RK4 at 1 ms) through the ASMIBC speed and yaw loops, so psi_d is the heading the law '
        'plans while the robot turns with its real dynamics. The paper does not say whether '
        'its guidance study closed the loop; where our figures differ, this is the first '
        'reason to suspect.',
        '',
        '## Claims checked',
        '',
        '| claim | ours | holds |',
        '|---|---|:---:|',
    ]
    for c in claims:
        out.append(f'| {c["claim"]} | {c["ours"]} | {"yes" if c["holds"] else "**no**"} |')
    out += ['', '## Case 1: straight line, lateral drift from 15 s (paper Table 2)', '',
            _side_by_side(c1, paper['case1'], CASE1_KEYS, _CASE1_LABELS, laws1), '',
            '"-": never within the window (the paper\'s NAN); "n/a": no paper value.', '']
    for key in ('fig06', 'fig07', 'fig08'):
        if key in figures:
            out.append(f'![{key}]({figures[key]})')
    out += ['', '## Case 2: hexagon (paper Table 3)', '',
            _side_by_side(c2, paper['case2'], CASE2_KEYS, _CASE2_LABELS, laws2), '']
    if segments:
        out.append('Segments after 15 s (switch time -> y_e settle time, heading settle '
                   'time; "-" = did not settle before the next switch):')
        out.append('')
        for law, seg in segments.items():
            parts = []
            for conv, head in zip(seg['converge'], seg['heading']):
                parts.append(f'{conv[1]:.1f} s -> {_fmt(conv[2])} / {_fmt(head[2])}')
            out.append(f'- {law}: ' + '; '.join(parts))
        out.append('')
    for key in ('fig09', 'fig10'):
        if key in figures:
            out.append(f'![{key}]({figures[key]})')
    out += ['', '## Control scenarios (paper section 5.2, Figures 11-19)', '',
            'The paper gives no table for these; its text is quoted per scenario. '
            'Steady error: mean |error| of the controlled output over the last 2 s; max abs '
            'state: of the bounded state (x2, u or r); settling: after the last event, band '
            '5 % of the last step.', '']
    for name, rows in results['control'].items():
        units = _UNITS.get(name, ('', '', ''))
        out += [f'### {name}', '',
                f'Units: error {units[0]}, state {units[1]}, input {units[2]}. '
                f'Paper: {PAPER_CONTROL_TEXT.get(name, "")}', '', _control_table(rows), '']
    for key in ('fig11', 'fig12', 'fig13', 'fig14', 'fig15', 'fig16', 'fig17', 'fig18',
                'fig19'):
        if key in figures:
            out.append(f'![{key}]({figures[key]})')
    out += ['', '## Choices the paper leaves open', '', '| item | choice |', '|---|---|']
    for item, text in CHOICES:
        out.append(f'| {item} | {text} |')
    out += _gains_section(results['settings'])
    out += ['', '## Reading', '', reading(results, claims, extra), '']
    if mc_section:
        out += [mc_section, '']
    with open(path, 'w', encoding='utf-8') as f:
        f.write('\n'.join(out))


def _rank(rows: Mapping, key: str, laws) -> list:
    return sorted((law for law in laws if law in rows), key=lambda k: _inf(rows[k][key]))


def extra_figures(logs: Mapping, scenarios: Mapping) -> dict:
    """
    Return figures for the reading that are not results.json keys (from the logs).

    The overshoot of the real heading psi (beside the planned psi_d of Table 2) and the yaw
    limit cycle of FLOS at p = 0.5 (peak-to-peak psi_d and r in 8-14 s, where the robot is
    on the line) against a run with p = 0.7.

    Parameters
    ----------
    logs : mapping
        The run logs of ``run_all``.
    scenarios : mapping
        The scenarios of ``run_all``.

    Returns
    -------
    dict
        ``psi_overshoot`` per law and window, ``limit_cycle`` per exponent.

    """
    out = {'psi_overshoot': {}, 'limit_cycle': {}}
    sc = scenarios.get('case1')
    c1 = logs.get('case1', {})
    if not sc or not c1:
        return out
    (a0, a1), (b0, b1) = sc.windows
    h0 = _heading_at(sc, a0)
    h1 = _heading_at(sc, b0)
    for law, log in c1.items():
        out['psi_overshoot'][law] = {
            '0_15': M.overshoot(log.t, log.psi, h0, sc.start[2], a0, a1, angle=True),
            '15_28': M.overshoot(log.t, log.psi, h1, h0, b0, b1, angle=True)}

    def cycle(log):
        _, pd = M.window(log.t, log.psi_d, 8.0, 14.0)
        _, r = M.window(log.t, log.r, 8.0, 14.0)
        if not pd.size:
            return None
        return {'psi_d_p2p': float(np.ptp(pd)), 'r_p2p': float(np.ptp(r))}
    if 'FLOS' in c1 and sc.duration >= 14.0:
        out['limit_cycle']['0.5'] = cycle(c1['FLOS'])
        log = run_mission(sc.with_changes(duration=14.0), 'flos',
                          guidance_params={'exponent': 0.7})
        out['limit_cycle']['0.7'] = cycle(log)
    return out


def _gains_text(gains: Mapping) -> str:
    skip = {'law'}
    return ', '.join(f'{k} {v:g}' if isinstance(v, float) else f'{k} {v}'
                     for k, v in gains.items() if k not in skip)


def _gains_section(settings: Mapping) -> list:
    """Return the controller gains used (the paper gives none) as markdown lines."""
    lines = ['', '## Controller gains used (the paper gives none)', '',
             'The defaults of `cdr_control.control` (`default_gains`), the same in every '
             'scenario. Cases 1 and 2 (and the Monte Carlo study) run the ASMIBC loops:', '']
    mission = settings.get('mission_controllers', {})
    for loop in ('speed', 'yaw'):
        if loop in mission:
            lines.append(f'- {loop} ASMIBC: {_gains_text(mission[loop])}')
    control = settings.get('controllers', {}).get('control_scenarios', {})
    if control:
        lines += ['', 'Control scenarios (per loop; yaw_ground and yaw_water share the yaw '
                  'gains):', '']
        seen = set()
        for name, laws in control.items():
            loop = 'yaw' if name.startswith('yaw') else name
            if loop in seen:
                continue
            seen.add(loop)
            for law, gains in laws.items():
                lines.append(f'- {loop} {law}: {_gains_text(gains)}')
    return lines


def reading(results: Mapping, claims: list, extra: Optional[Mapping] = None) -> str:
    """
    Return the reading of the comparison, written from the numbers (markdown).

    Parameters
    ----------
    results : mapping
        The results.json content.
    claims : list
        ``check_claims`` output.
    extra : mapping, optional
        ``extra_figures`` output.

    Returns
    -------
    str
        Markdown bullet points.

    """
    c1, c2, paper = results['case1'], results['case2'], results['paper']
    p1, p2 = paper['case1'], paper['case2']
    extra = extra or {}
    lines = []
    held = [c for c in claims if c['holds']]
    failed = [c['claim'] for c in claims if not c['holds']]
    lines.append(f'- {len(held)} of {len(claims)} checked claims hold with our code'
                 + (f'; not: {"; ".join(failed)}.' if failed else '.'))
    laws = [law for law in GUIDANCE if law in c1]
    if 'LOS' in c1:
        lines.append(
            f'- Drift: LOS keeps an offset (max abs(y_e) {_fmt(c1["LOS"]["max_ye_15_28"])} m '
            f'after 15 s, paper {p1["LOS"]["max_ye_15_28"]} m). The offset is geometric: in '
            'steady state psi = phi - beta and LOS has psi_d = phi - atan(y_e / Delta), so '
            'y_e = -Delta tan(beta) = -2 x 0.5 / 2 = -0.5 m, whatever the loop; ours and the '
            "paper's agree.")
    if laws:
        ours = _rank(c1, 't_converge_0_15', laws)
        theirs = _rank(p1, 't_converge_0_15', laws)
        lines.append(
            f'- Case 1, 0-15 s convergence: ours ranks {" < ".join(ours)}, the paper '
            f'{" < ".join(theirs)}' + (' (the same order)' if ours == theirs else '')
            + '. Our absolute times differ by '
            + ', '.join(f'{law} {_delta(c1[law]["t_converge_0_15"], p1[law]["t_converge_0_15"])}'
                        for law in laws)
            + ': the robot starts with heading 0 and turns through the bounded yaw loop '
            '(2.5 rad/s), and the paper does not say whether its guidance study did.')
        obs = [law for law in ('ELOS', 'ALOS', 'FLOS') if law in c1]
        ours = _rank(c1, 't_converge_15_28', obs)
        theirs = _rank(p1, 't_converge_15_28', obs)
        lines.append(
            f'- After the drift: ours ranks {" < ".join(ours)}, the paper '
            f'{" < ".join(theirs)}. FLOS max abs(y_e) is '
            f'{_fmt(c1.get("FLOS", {}).get("max_ye_15_28"))} m in ours; the paper\'s Table 2 '
            'gives 0.3629 m while its text says "about 0.12 m" for FLOS and "about 0.4 m" for '
            'ALOS (0.1154 in the table): the ALOS and FLOS entries of that row look swapped in '
            'the paper. We compare with the table as printed.')
        faster = [law for law in laws if c1[law]['t_yaw_0_15'] is not None
                  and p1[law]['t_yaw_0_15'] is not None
                  and c1[law]['t_yaw_0_15'] < p1[law]['t_yaw_0_15']]
        lines.append(
            f"- Yaw times: ours are shorter than the paper's for {len(faster)} of {len(laws)} "
            'laws. We time the planned heading psi_d into a 0.05 rad band; with Delta = 2 m '
            'LOS enters it at abs(y_e) of about 0.1 m, before y_e converges, while the paper '
            'reports yaw times after its y_e times: its band (not stated for Case 1) must be '
            'tighter, or it timed the real heading. The order between the laws is the '
            'comparable part: ours ranks '
            + ' < '.join(_rank(c1, 't_yaw_0_15', laws)) + ', the paper '
            + ' < '.join(_rank(p1, 't_yaw_0_15', laws)) + '.')
        big_o = max(laws, key=lambda k: _inf(c1[k]['overshoot_0_15'], -1.0))
        big_p = max(laws, key=lambda k: _inf(p1[k]['overshoot_0_15'], -1.0))
        po = extra.get('psi_overshoot', {})
        text = (f'- Overshoot of psi_d at the start: largest for {big_o} in ours, {big_p} in '
                "the paper. It is set by the initial 0.71 m offset and the observers' initial "
                'estimates (ELOS starts with g_hat = k y_e(0), the "large initial observation '
                'error" the paper describes).')
        f15 = c1.get('FLOS', {}).get('overshoot_15_28')
        if f15 is not None:
            text += (f' After the drift our FLOS psi_d overshoots {_fmt(f15, "overshoot")} '
                     f'(paper {_fmt(p1["FLOS"]["overshoot_15_28"], "overshoot")}): the FESO '
                     '(l1 = 2, l2 = 5) sees the drift within a few tenths of a second and '
                     'plans a short heading spike, which keeps the y_e peak small '
                     f'({_fmt(c1["FLOS"]["max_ye_15_28"])} m).')
        if po:
            parts = []
            for law in laws:
                if law in po and po[law]['15_28'] is not None \
                        and c1[law]['overshoot_15_28'] is not None:
                    more = po[law]['15_28'] > c1[law]['overshoot_15_28']
                    parts.append(f'{law} {_fmt(po[law]["0_15"], "overshoot")} / '
                                 f'{_fmt(po[law]["15_28"], "overshoot")} '
                                 f'({"more" if more else "less"} than planned after the drift)')
            text += (' The real heading psi, which lags the plan through the yaw loop, '
                     'overshoots (0-15 s / 15-28 s): ' + '; '.join(parts) + '.')
        lines.append(text)
    lc = extra.get('limit_cycle', {})
    if lc.get('0.5') and lc.get('0.7'):
        lines.append(
            f'- FLOS at p = 0.5 (our choice; the paper gives no p) shows a small yaw limit '
            f'cycle on the line: psi_d {lc["0.5"]["psi_d_p2p"]:.4f} rad and r '
            f'{lc["0.5"]["r_p2p"]:.3f} rad/s peak to peak (8-14 s); with p = 0.7 it is '
            f'{lc["0.7"]["psi_d_p2p"]:.4f} rad and {lc["0.7"]["r_p2p"]:.3f} rad/s. The '
            'k_y abs(y_e)^p term has an infinite slope at y_e = 0 for p < 1, which the '
            'discrete loop turns into chatter; it stays far below the 0.01 m y_e tolerance.')
    laws2 = [law for law in GUIDANCE if law in c2]
    if laws2:
        ours = _rank(c2, 't_converge_0_15', laws2)
        theirs = _rank(p2, 't_converge_0_15', laws2)
        lines.append(
            f'- Case 2, 0-15 s convergence: ours ranks {" < ".join(ours)}, the paper '
            f'{" < ".join(theirs)}. The standard deviation of y_e over 70 s (ours '
            + ', '.join(f'{law} {_fmt(c2[law]["std_ye"])}' for law in laws2)
            + ' m) mixes the initial 3 m offset with the corner transients, so it depends on '
            "the hexagon's size, which the paper does not give (our sides: 32 m and 16 m); the "
            'per-segment convergence after a switch depends on the turn angle (45 or 90 '
            'degrees), not on the size.')
    ctrl = results.get('control', {})
    if ctrl:
        for name, rows in ctrl.items():
            over = [law for law, r in rows.items() if r['bound_exceeded']]
            inside = [law for law, r in rows.items() if not r['bound_exceeded']]
            detail = ', '.join(f'{law} {rows[law]["max_abs_state"]:.4f}' for law in over)
            lines.append(
                f'- {name}: inside the bound {rows[next(iter(rows))]["bound"]:g}: '
                f'{", ".join(inside) or "none"}; exceeded: '
                + (f'{detail} (max abs state)' if over else 'none')
                + '; steady error ' + ', '.join(f'{law} {_fmt(r["steady_error"])}'
                                                for law, r in rows.items()) + '.')
        lines.append(
            '- The controller gains are ours (the paper gives none) and the same in every '
            'scenario, as in the paper. IBC with a constant set point degenerates to a '
            'proportional law without a disturbance estimate and keeps a static error, as the '
            'paper says. SMC and PID have no notion of the bound, so whether they exceed it '
            'depends on their gains; the static errors the paper quotes (SMC about 1.5 on the '
            'second-order plant, 0.3 rad on the ground) come from its own gains and cannot be '
            'compared one to one.')
    return '\n'.join(lines)


def _delta(ours, theirs) -> str:
    if ours is None or theirs is None:
        return 'n/a'
    return f'{ours - theirs:+.2f} s'


def reproduce(out_dir: str = os.path.join('runs', 'reproduce'), plots: bool = True,
              monte_carlo: int = 0, jobs: Optional[int] = None,
              case_durations: Optional[Mapping[str, float]] = None,
              control_duration_scale: float = 1.0, mc_duration: Optional[float] = None,
              mc_study: Optional[str] = None, verbose: bool = True) -> dict:
    """
    Run the reproduction and write results.json, results.md and the figures into out_dir.

    Parameters
    ----------
    out_dir : str
        Output folder (created).
    plots : bool
        Write the PNG figures.
    monte_carlo : int
        Runs per guidance law of the Monte Carlo study (0: none).
    jobs : int, optional
        Worker processes for the Monte Carlo study (default: the CPU count).
    case_durations : mapping, optional
        Shorter Case 1 / Case 2 durations (tests).
    control_duration_scale : float
        Time scale of the control scenarios (tests).
    mc_duration : float, optional
        Mission duration of the Monte Carlo runs (default: the study's).
    mc_study : str, optional
        A montecarlo.json of an earlier study to report instead of running one.
    verbose : bool
        Print progress and the summary.

    Returns
    -------
    dict
        The results.json content (plus ``'_claims'`` and ``'_paths'``, not written).

    """
    os.makedirs(out_dir, exist_ok=True)
    if verbose:
        print(f'cdr_sim.reproduce: writing into {out_dir}', flush=True)
    run = run_all(case_durations, control_duration_scale, verbose=verbose)
    results = build_results(run)
    claims = check_claims(results, run['logs'])
    extra = extra_figures(run['logs'], run['scenarios'])
    figures = {}
    if plots:
        from cdr_sim import plots as P
        figures = P.paper_figures(run['logs'], run['scenarios'], out_dir)
    mc_section = ''
    if monte_carlo or mc_study:
        from cdr_sim import montecarlo
        if mc_study:
            with open(mc_study, encoding='utf-8') as f:
                mc = json.load(f)
        else:
            kwargs = {} if mc_duration is None else {'duration': mc_duration}
            mc = montecarlo.run_study(monte_carlo, jobs=jobs, verbose=verbose, **kwargs)
        path = os.path.join(out_dir, 'montecarlo.json')
        if not mc_study or os.path.abspath(mc_study) != os.path.abspath(path):
            montecarlo.write_json(path, mc)
        mc_section = montecarlo.markdown(mc)
        if plots:
            from cdr_sim import plots as P
            name = P.montecarlo_figure(mc, out_dir)
            if name:
                mc_section += f'\n\n![monte carlo]({name})'
        results['settings']['monte_carlo'] = mc['settings']
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump(results, f, indent=2, allow_nan=False)
    write_markdown(os.path.join(out_dir, 'results.md'), results, claims, figures,
                   run['segments'], run['wall'], mc_section, extra)
    if verbose:
        print(f'cdr_sim.reproduce: {len(claims)} claims checked, '
              f'{sum(c["holds"] for c in claims)} hold:', flush=True)
        for c in claims:
            print(f'  [{"ok" if c["holds"] else "NO"}] {c["claim"]}: {c["ours"]}')
        print(f'cdr_sim.reproduce: results.json, results.md and {len(figures)} figures in '
              f'{out_dir} ({run["wall"]:.1f} s of runs)', flush=True)
    results['_claims'] = claims
    results['_paths'] = {'out_dir': out_dir, 'figures': figures}
    return results


#: The figures copied to docs/results by ``publish`` (representative: drift rejection, the
#: yaw-rate bound, the Monte Carlo spread).
PUBLISHED_FIGURES = ('fig08_case1_ye.png', 'fig16_yaw_ground_rate.png', 'montecarlo.png')


def publish(out_dir: str, docs_dir: str, figures=PUBLISHED_FIGURES) -> list:
    """
    Copy results.md, results.json and a few figures of a reproduction into ``docs_dir``.

    Image links in results.md to figures that are not copied become a plain note, so the
    copy has no broken links.

    Parameters
    ----------
    out_dir : str
        The reproduction's output folder.
    docs_dir : str
        Where to copy (created).
    figures : sequence of str
        File names of the figures to copy (missing ones are skipped).

    Returns
    -------
    list of str
        The files written.

    """
    import re
    import shutil
    os.makedirs(docs_dir, exist_ok=True)
    written = []
    copied = set()
    for name in figures:
        src = os.path.join(out_dir, name)
        if os.path.isfile(src):
            shutil.copyfile(src, os.path.join(docs_dir, name))
            copied.add(name)
            written.append(name)
    shutil.copyfile(os.path.join(out_dir, 'results.json'),
                    os.path.join(docs_dir, 'results.json'))
    written.append('results.json')
    with open(os.path.join(out_dir, 'results.md'), encoding='utf-8') as f:
        text = f.read()

    def link(match):
        name = match.group(2)
        if name in copied:
            return match.group(0)
        return f'(figure `{name}`: written by `scripts/reproduce.sh`)'
    text = re.sub(r'!\[([^\]]*)\]\(([^)]+)\)', link, text)
    with open(os.path.join(docs_dir, 'results.md'), 'w', encoding='utf-8') as f:
        f.write(text)
    written.append('results.md')
    return written


def main(argv=None) -> int:
    """Command line entry point (``python -m cdr_sim.reproduce``)."""
    parser = argparse.ArgumentParser(
        prog='python -m cdr_sim.reproduce',
        description='Reproduce the tables and figures of Wang et al. 2022 (FLOS, ASMIBC) with '
                    "this project's code; write results.json, results.md and PNG figures.")
    parser.add_argument('--out', default=os.path.join('runs', 'reproduce'),
                        help='output folder (default: runs/reproduce)')
    parser.add_argument('--monte-carlo', type=int, default=0, metavar='N',
                        help='also run N seeded Monte Carlo missions per guidance law')
    parser.add_argument('--jobs', type=int, default=None, metavar='J',
                        help='worker processes for the Monte Carlo study (default: all cores)')
    parser.add_argument('--mc-duration', type=float, default=None, metavar='S',
                        help='mission duration of each Monte Carlo run [s]')
    parser.add_argument('--monte-carlo-from', default=None, metavar='FILE',
                        help='report the Monte Carlo study saved in FILE (a montecarlo.json) '
                             'instead of running one')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--publish', default=None, metavar='DIR',
                        help='also copy results.md, results.json and a few figures to DIR '
                             '(docs/results in the repository)')
    parser.add_argument('--quiet', action='store_true', help='print only errors')
    args = parser.parse_args(argv)
    if args.monte_carlo < 0:
        parser.error('--monte-carlo must be >= 0')
    if args.jobs is not None and args.jobs < 1:
        parser.error('--jobs must be >= 1')
    try:
        reproduce(args.out, plots=not args.no_plots, monte_carlo=args.monte_carlo,
                  jobs=args.jobs, mc_duration=args.mc_duration,
                  mc_study=args.monte_carlo_from, verbose=not args.quiet)
        if args.publish:
            written = publish(args.out, args.publish)
            if not args.quiet:
                print(f'cdr_sim.reproduce: copied {", ".join(written)} to {args.publish}')
    except KeyboardInterrupt:
        print('cdr_sim.reproduce: interrupted', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
