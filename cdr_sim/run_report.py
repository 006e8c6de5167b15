# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The report of a sim-in-the-loop run: ``summary.json``, the printed summary table, PNG plots.

``python -m cdr_sim.run_report RUN_DIR`` (re)makes the report of a run folder written by
``cdr_sim.run_mission``: it reads ``run.json`` (scenario, options, limits, outcome) and the
recorded CSV files (``csv/*.csv``) and computes every figure with the project's metric
functions (``cdr_sim.metrics``, the same functions as the paper reproduction):

- mission completed (the guidance reported the mission done) and the mission time;
- the cross-track error y_e (mean, p95, max of ``|y_e|``) overall and per domain, the domain
  being the plant's truth on ``sim/terrain``; y_e is recomputed at the odometry rate by
  replaying the guidance's own waypoint bookkeeping (``cdr_control.guidance.WaypointPath``)
  over the recorded ``odom`` positions;
- speed ``|u|`` and yaw-rate ``|r|`` against the bound of the domain in effect (the mode on
  ``terrain/mode``): fraction of samples above, episodes, the worst margin; the same figures
  again leaving out ``grace`` seconds after each mode switch (the bounds are followed smoothly,
  so the state may be above a new, tighter bound for a moment after entering the water);
- the terrain switches with their delay against the truth, missed and spurious switches, and
  the fraction of the time the mode differed from the truth (times from the mission start;
  without ``sim/terrain``, as over MAVLink, the truth is the scenario's map at the odometry
  positions);
- the fraction of commands at the actuator limit (``cmd/thrust``, ``cmd/torque``).

Plots: ``path.png`` (the path over the terrain map, water shaded), ``cross_track.png``,
``speed_yaw_rate.png`` (with their bounds), ``terrain.png`` (mode vs truth) and
``commands.png``.
"""

import argparse
import csv
import json
import math
import os
import sys

from cdr_sim import metrics
import numpy as np

DOMAINS = ('ground', 'water')
DEFAULT_GRACE = 3.0


# --------------------------------------------------------------------------------------------
# Loading


def read_csv(path):
    """
    Read a recorder CSV file into ``{column: numpy array}``.

    Numeric columns become float arrays (empty cells NaN), the others arrays of str. A missing
    file gives an empty dict.
    """
    if not os.path.isfile(path):
        return {}
    with open(path, newline='', encoding='utf-8') as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            return {}
        rows = list(reader)
    out = {}
    for i, name in enumerate(header):
        col = [r[i] if i < len(r) else '' for r in rows]
        try:
            out[name] = np.array([float(c) if c != '' else math.nan for c in col], dtype=float)
        except ValueError:
            out[name] = np.array(col, dtype=str)
    return out


class RunData:
    """
    The recorded data of one run folder.

    Parameters
    ----------
    run_dir : str
        The folder written by ``cdr_sim.run_mission`` (``run.json``, ``csv/``).

    """

    def __init__(self, run_dir):
        self.run_dir = run_dir
        path = os.path.join(run_dir, 'run.json')
        with open(path, encoding='utf-8') as f:
            self.info = json.load(f)
        csv_dir = os.path.join(run_dir, 'csv')
        self.odom = read_csv(os.path.join(csv_dir, 'odom.csv'))
        self.thrust = read_csv(os.path.join(csv_dir, 'cmd_thrust.csv'))
        self.torque = read_csv(os.path.join(csv_dir, 'cmd_torque.csv'))
        self.mode = read_csv(os.path.join(csv_dir, 'terrain_mode.csv'))
        self.truth = read_csv(os.path.join(csv_dir, 'sim_terrain.csv'))
        self.setpoint_twist = read_csv(os.path.join(csv_dir, 'setpoint_twist.csv'))
        self.scenario = self.info.get('scenario', {})
        self.waypoints = [tuple(map(float, p)) for p in self.scenario.get('waypoints', [])]
        self.water = [[tuple(map(float, v)) for v in poly]
                      for poly in self.scenario.get('water', [])]
        self.t_start = float(self.info.get('t_start') or 0.0)
        t_end = self.info.get('t_end')
        if t_end is None:
            t_end = float(self.odom['t'][-1]) if self.odom.get('t', np.empty(0)).size else 0.0
        self.t_end = float(t_end)
        self.limits = self.info.get('limits', {})
        self.initial_domain = self.scenario.get('initial_domain') or 'ground'

    def in_mission(self, table):
        """Return a boolean mask of ``table``'s rows inside [t_start, t_end]."""
        t = table.get('t', np.empty(0))
        return (t >= self.t_start - 1e-9) & (t <= self.t_end + 1e-9)


def step_lookup(times, values, query, initial):
    """
    Return, for each query time, the last value at or before it (``initial`` before the first).

    Parameters
    ----------
    times : numpy.ndarray
        Sample times (non-decreasing).
    values : numpy.ndarray
        Value per sample.
    query : numpy.ndarray
        Times to look up.
    initial : object
        Value before the first sample.

    """
    query = np.asarray(query, dtype=float)
    if len(times) == 0:
        return np.array([initial] * query.size, dtype=object)
    idx = np.searchsorted(np.asarray(times, dtype=float), query, side='right') - 1
    vals = np.asarray(values, dtype=object)
    out = np.empty(query.size, dtype=object)
    out[idx < 0] = initial
    out[idx >= 0] = vals[idx[idx >= 0]]
    return out


def transitions(times, values, initial=None):
    """Return ``[(t, from, to), ...]`` where the value changes (``initial`` the value before)."""
    out = []
    prev = initial
    for t, v in zip(np.asarray(times, dtype=float).tolist(), list(values)):
        v = str(v)
        if prev is not None and v != prev:
            out.append((t, prev, v))
        prev = v
    return out


# --------------------------------------------------------------------------------------------
# Figures


def cross_track_series(waypoints, x, y, acceptance_radius=0.01):
    """
    Replay the guidance's waypoint bookkeeping over recorded positions.

    Returns ``(y_e, segment_index, done)`` arrays, one entry per position, computed by
    ``cdr_control.guidance.WaypointPath`` (the switching rules the guidance node uses).
    """
    from cdr_control.guidance import WaypointPath
    n = len(x)
    y_e = np.full(n, math.nan)
    seg = np.zeros(n, dtype=int)
    done = np.zeros(n, dtype=bool)
    if len(waypoints) < 2 or n == 0:
        return y_e, seg, done
    path = WaypointPath(list(waypoints), acceptance_radius=acceptance_radius)
    for i in range(n):
        state = path.update(float(x[i]), float(y[i]))
        y_e[i] = state.cross_track_error
        seg[i] = state.segment_index
        done[i] = bool(state.done)
    return y_e, seg, done


def _bound_stats(t, values, bound, switch_times, grace):
    v = np.abs(np.asarray(values, dtype=float))
    b = np.asarray(bound, dtype=float)
    keep = np.ones(v.shape, dtype=bool)
    for ts in switch_times:
        keep &= ~((t >= ts) & (t < ts + grace))

    def block(mask):
        vv, bb = v[mask], b[mask]
        return {
            'violation_fraction': metrics.violation_fraction(vv, bb),
            'violation_episodes': metrics.violation_episodes(vv, bb),
            'violation_samples': int(np.count_nonzero(vv > bb)),
            'exceeded': metrics.bound_exceeded(vv, bb),
            'min_margin': metrics.bound_margin(vv, bb),
            'max': metrics.max_abs(vv),
            'n': int(vv.size),
        }

    out = block(np.ones(v.shape, dtype=bool))
    out['after_grace'] = block(keep)
    return out


def _limit(limits, domain, key, default=None):
    value = limits.get(domain, {}).get(key)
    return float(value) if value is not None else default


def match_switches(truth_switches, mode_switches, lead=5.0):
    """
    Pair each truth change with the mode change that answered it.

    A truth change to domain D at time T is answered by the first mode change to D in
    [T - lead, next truth change). Returns ``(pairs, missed, spurious)``: pairs are dicts with
    the times and the delay (mode time - truth time).
    """
    pairs = []
    used = set()
    missed = 0
    for k, (tt, _, to) in enumerate(truth_switches):
        t_next = truth_switches[k + 1][0] if k + 1 < len(truth_switches) else math.inf
        match = None
        for j, (tm, _, mto) in enumerate(mode_switches):
            if j in used or mto != to:
                continue
            if tt - lead <= tm < t_next:
                match = j
                break
        if match is None:
            missed += 1
            pairs.append({'to': to, 't_truth': tt, 't_mode': None, 'delay': None})
        else:
            used.add(match)
            tm = mode_switches[match][0]
            pairs.append({'to': to, 't_truth': tt, 't_mode': tm, 'delay': tm - tt})
    spurious = len(mode_switches) - len(used)
    return pairs, missed, spurious


def compute_summary(run, grace=DEFAULT_GRACE):
    """Return the summary dict of a :class:`RunData` (the content of ``summary.json``)."""
    info = run.info
    options = info.get('options', {})
    odom = {k: v[run.in_mission(run.odom)] for k, v in run.odom.items()} if run.odom else {}
    t = odom.get('t', np.empty(0))
    n = t.size
    summary = {
        'scenario': run.scenario.get('name'),
        'outcome': info.get('outcome'),
        'message': info.get('message'),
        'mission_completed': info.get('outcome') == 'completed',
        'mission_time': metrics.json_number(
            info['t_done'] - run.t_start if info.get('t_done') is not None else None),
        'sim_time': metrics.json_number(run.t_end - run.t_start),
        'duration_limit': metrics.json_number(info.get('duration')),
        'guidance': options.get('guidance'),
        'speed_law': options.get('speed_law'),
        'yaw_law': options.get('yaw_law'),
        'seed': options.get('seed'),
        'real_time_factor': options.get('real_time_factor'),
        'odom_samples': int(n),
    }
    # Domains: the truth per odom sample (sim/terrain, else the scenario's map), the mode.
    truth_t = run.truth.get('t', np.empty(0))
    truth_v = run.truth.get('data', np.empty(0, dtype=str))
    if truth_t.size:
        truth = step_lookup(truth_t, truth_v, t, run.initial_domain).astype(str)
    else:
        truth = np.array([_map_domain(run.water, x, y)
                          for x, y in zip(odom.get('x', []), odom.get('y', []))], dtype=str)
    mode_t = run.mode.get('t', np.empty(0))
    mode_v = run.mode.get('data', np.empty(0, dtype=str))
    mode = step_lookup(mode_t, mode_v, t, run.initial_domain).astype(str)

    y_e, seg, _ = cross_track_series(run.waypoints, odom.get('x', []), odom.get('y', []),
                                     run.scenario.get('acceptance_radius', 0.01))
    summary['cross_track'] = metrics.cross_track_by_domain(y_e, truth) if n else {
        'all': metrics.abs_stats([])}
    summary['final_segment'] = int(seg[-1]) if n else None

    # Bounds of the domain in effect (the mode the controllers were told).
    mode_switches = transitions(mode_t, mode_v, run.initial_domain)
    switch_times = [s[0] for s in mode_switches]
    speed_bound = np.array([_limit(run.limits, m, 'speed_bound', math.inf) for m in mode])
    yaw_bound = np.array([_limit(run.limits, m, 'yaw_rate_bound', math.inf) for m in mode])
    summary['speed'] = _bound_stats(t, odom.get('u', np.empty(0)), speed_bound,
                                    switch_times, grace)
    summary['yaw_rate'] = _bound_stats(t, odom.get('r', np.empty(0)), yaw_bound,
                                       switch_times, grace)
    summary['bounds'] = {d: {'speed': _limit(run.limits, d, 'speed_bound'),
                             'yaw_rate': _limit(run.limits, d, 'yaw_rate_bound')}
                         for d in DOMAINS}
    summary['grace'] = grace

    # Terrain switches against the truth.
    truth_switches = transitions(truth_t, truth_v, run.initial_domain) if truth_t.size else \
        transitions(t, truth, run.initial_domain)
    in_window = [s for s in mode_switches if run.t_start - 1e-9 <= s[0] <= run.t_end + 1e-9]
    pairs, missed, spurious = match_switches(truth_switches, mode_switches)
    delays = [p['delay'] for p in pairs if p['delay'] is not None]
    summary['terrain'] = {
        'switches': len(in_window),
        'truth_switches': len(truth_switches),
        'pairs': [{'to': p['to'], 't_truth': _rel(p['t_truth'], run.t_start),
                   't_mode': _rel(p['t_mode'], run.t_start), 'delay': p['delay']}
                  for p in pairs],
        'missed': missed,
        'spurious': spurious,
        'delay_mean': metrics.mean_or_none(delays),
        'delay_max': max(delays) if delays else None,
        'mismatch_fraction': float(np.mean(mode != truth)) if n else None,
    }

    # Commands at the actuator limit.
    summary['commands'] = {}
    for name, table, col, key in (('thrust', run.thrust, 'fx', 'max_thrust'),
                                  ('torque', run.torque, 'tz', 'max_torque')):
        mask = run.in_mission(table) if table else np.empty(0, dtype=bool)
        values = table.get(col, np.empty(0))[mask] if table else np.empty(0)
        tc = table.get('t', np.empty(0))[mask] if table else np.empty(0)
        cmode = step_lookup(mode_t, mode_v, tc, run.initial_domain).astype(str)
        limit = np.array([_limit(run.limits, m, key, math.inf) for m in cmode])
        summary['commands'][name] = {
            'saturated_fraction': metrics.saturation_fraction(values, limit, rel_tol=1e-3)
            if values.size else None,
            'max_abs': metrics.max_abs(values),
            'limit': {d: _limit(run.limits, d, key) for d in DOMAINS},
            'n': int(values.size),
        }
    summary['messages'] = info.get('messages', {})
    summary['nodes'] = {k: {'exit': v.get('exit'), 'stopped_by': v.get('stopped_by')}
                        for k, v in info.get('nodes', {}).items()}
    return _clean(summary)


def _rel(t, t0):
    return None if t is None else t - t0


def _map_domain(water, x, y):
    from cdr_control.terrain import Polygon, TerrainMap
    return TerrainMap([Polygon(p) for p in water]).domain_at(x, y) if water else 'ground'


def _clean(obj):
    """Make ``obj`` JSON-safe: numpy scalars to Python, NaN and inf to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return metrics.json_number(obj)
    return obj


# --------------------------------------------------------------------------------------------
# Table


def _f(value, fmt='{:.3f}', unit=''):
    if value is None:
        return '--'
    return fmt.format(value) + unit


def summary_table(summary):
    """Return the printed summary table (plain text)."""
    lines = []
    done = 'yes' if summary.get('mission_completed') else 'NO ({})'.format(summary.get('outcome'))
    lines.append('Mission {} ({} guidance, {} speed, {} yaw; seed {})'.format(
        summary.get('scenario'), summary.get('guidance'), summary.get('speed_law'),
        summary.get('yaw_law'), summary.get('seed')))
    lines.append('  completed            {}'.format(done))
    lines.append('  mission time         {}   (sim time run {}, limit {})'.format(
        _f(summary.get('mission_time'), '{:.1f}', ' s'), _f(summary.get('sim_time'), '{:.1f}',
                                                            ' s'),
        _f(summary.get('duration_limit'), '{:.0f}', ' s')))
    lines.append('  cross-track |y_e|      mean      p95      max   samples')
    for name, st in summary.get('cross_track', {}).items():
        lines.append('    {:<18} {:>8} {:>8} {:>8} {:>9}'.format(
            name, _f(st.get('mean')), _f(st.get('p95')), _f(st.get('max')), st.get('n', 0)))
    lines.append('  bounds                 max   bound g/w   over (all)   over (after {:.0f} s '
                 'grace)'.format(summary.get('grace', DEFAULT_GRACE)))
    rows = (('speed', 'speed |u|', 'm/s'), ('yaw_rate', 'yaw rate |r|', 'rad/s'))
    for key, label, unit in rows:
        st = summary.get(key, {})
        b = summary.get('bounds', {})
        lines.append('    {:<16} {:>7} {:>5}/{:<5} {:>6.2%} ({:>2})   {:>6.2%} ({:>2})  {}'.format(
            label, _f(st.get('max'), '{:.2f}'), _f(b.get('ground', {}).get(key), '{:.1f}'),
            _f(b.get('water', {}).get(key), '{:.1f}'), st.get('violation_fraction') or 0.0,
            st.get('violation_episodes', 0), st.get('after_grace', {}).get(
                'violation_fraction') or 0.0,
            st.get('after_grace', {}).get('violation_episodes', 0), unit))
    ter = summary.get('terrain', {})
    lines.append('  terrain switches     {} (truth {}, missed {}, spurious {}), delay mean {} '
                 'max {}, mode != truth {}'.format(
                     ter.get('switches'), ter.get('truth_switches'), ter.get('missed'),
                     ter.get('spurious'), _f(ter.get('delay_mean'), '{:.2f}', ' s'),
                     _f(ter.get('delay_max'), '{:.2f}', ' s'),
                     _f(ter.get('mismatch_fraction'), '{:.1%}')))
    for p in ter.get('pairs', []):
        lines.append('    -> {:<6} truth at {:>7} s, mode at {:>7} s, delay {}'.format(
            p.get('to'), _f(p.get('t_truth'), '{:.2f}'), _f(p.get('t_mode'), '{:.2f}'),
            _f(p.get('delay'), '{:.2f}', ' s')))
    cmd = summary.get('commands', {})
    lines.append('  commands saturated   thrust {} (max |F_u| {} N), torque {} (max |T_r| {} '
                 'N m)'.format(_f(cmd.get('thrust', {}).get('saturated_fraction'), '{:.1%}'),
                               _f(cmd.get('thrust', {}).get('max_abs'), '{:.2f}'),
                               _f(cmd.get('torque', {}).get('saturated_fraction'), '{:.1%}'),
                               _f(cmd.get('torque', {}).get('max_abs'), '{:.2f}')))
    return '\n'.join(lines)


# --------------------------------------------------------------------------------------------
# Plots


def _shade_water(ax, t, truth, label=True):
    """Shade the time spans where the truth is water."""
    if not len(t):
        return
    water = np.asarray(truth) == 'water'
    edges = np.flatnonzero(np.diff(np.concatenate(([0], water.astype(int), [0]))))
    for k in range(0, len(edges), 2):
        i0, i1 = edges[k], min(edges[k + 1], len(t) - 1)
        ax.axvspan(t[i0], t[i1], color='tab:blue', alpha=0.12, lw=0,
                   label='water (truth)' if label and k == 0 else None)


def make_plots(run, out_dir=None):
    """Draw the run's PNG plots into ``out_dir`` (the run folder); returns the file paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Polygon as PatchPolygon

    out_dir = out_dir or run.run_dir
    files = []
    odom = {k: v[run.in_mission(run.odom)] for k, v in run.odom.items()} if run.odom else {}
    t_abs = odom.get('t', np.empty(0))
    t = t_abs - run.t_start
    truth_t = run.truth.get('t', np.empty(0))
    truth = step_lookup(truth_t, run.truth.get('data', []), t_abs,
                        run.initial_domain).astype(str) if truth_t.size else np.array(
        [_map_domain(run.water, x, y) for x, y in zip(odom.get('x', []), odom.get('y', []))],
        dtype=str)
    mode_t = run.mode.get('t', np.empty(0))
    mode = step_lookup(mode_t, run.mode.get('data', []), t_abs, run.initial_domain).astype(str)
    title = '{} ({})'.format(run.scenario.get('name', 'run'),
                             run.info.get('options', {}).get('guidance', ''))

    # 1. Path over the terrain map.
    pts = np.array(run.waypoints) if run.waypoints else np.empty((0, 2))
    # The view: the route and the robot's path (the water may reach far beyond them).
    xs = [odom.get('x', np.empty(0)), pts[:, 0] if pts.size else np.empty(0)]
    ys = [odom.get('y', np.empty(0)), pts[:, 1] if pts.size else np.empty(0)]
    if not any(a.size for a in xs):
        for poly in run.water:
            xs.append(np.array([p[0] for p in poly]))
            ys.append(np.array([p[1] for p in poly]))
    allx = np.concatenate([a for a in xs if a.size]) if any(a.size for a in xs) else np.zeros(1)
    ally = np.concatenate([a for a in ys if a.size]) if any(a.size for a in ys) else np.zeros(1)
    pad = max(3.0, 0.08 * max(float(np.ptp(allx)), float(np.ptp(ally))))
    xr = float(np.ptp(allx)) + 2 * pad
    yr = float(np.ptp(ally)) + 2 * pad
    fig, ax = plt.subplots(figsize=(10.0, min(9.0, max(3.8, 7.6 * yr / xr + 1.0))))
    ax.set_facecolor('#efe6d2')
    for k, poly in enumerate(run.water):
        ax.add_patch(PatchPolygon(poly, closed=True, facecolor='#a9cfee', edgecolor='#4a90c8',
                                  lw=1.0, label='water' if k == 0 else None))
    if pts.size:
        ax.plot(pts[:, 0], pts[:, 1], '--', color='0.35', lw=1.0, label='route')
        ax.plot(pts[:, 0], pts[:, 1], 'o', color='0.2', ms=5)
        labels = {}
        for i, (px, py) in enumerate(pts):
            labels.setdefault((round(px, 3), round(py, 3)), []).append(str(i))
        for (px, py), names in labels.items():
            ax.annotate('/'.join(names), (px, py), textcoords='offset points', xytext=(4, 4),
                        fontsize=8)
    if t.size:
        ax.plot(odom['x'], odom['y'], color='tab:red', lw=1.6, label='robot (odom)')
        ax.plot(odom['x'][0], odom['y'][0], 's', color='tab:green', ms=7, label='start')
        ax.plot(odom['x'][-1], odom['y'][-1], 'x', color='k', ms=8, mew=2, label='end')
    ax.set_xlim(float(np.min(allx)) - pad, float(np.max(allx)) + pad)
    ax.set_ylim(float(np.min(ally)) - pad, float(np.max(ally)) + pad)
    ax.set_aspect('equal')
    ax.set_xlabel('x east [m]')
    ax.set_ylabel('y north [m]')
    ax.set_title('Path: ' + title)
    handles, _ = ax.get_legend_handles_labels()
    handles.insert(0, Patch(facecolor='#efe6d2', edgecolor='0.6', label='ground'))
    ax.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    files.append(_save(fig, out_dir, 'path.png'))

    # 2. Cross-track error.
    y_e, _, _ = cross_track_series(run.waypoints, odom.get('x', []), odom.get('y', []),
                                   run.scenario.get('acceptance_radius', 0.01))
    fig, ax = plt.subplots(figsize=(9, 3.8))
    _shade_water(ax, t, truth)
    ax.plot(t, y_e, color='tab:red', lw=1.2, label='y_e')
    ax.axhline(0.0, color='0.5', lw=0.8)
    ax.set_xlabel('t [s] (from mission start)')
    ax.set_ylabel('y_e [m]')
    ax.set_title('Cross-track error: ' + title)
    ax.legend(loc='best', fontsize=8)
    ax.grid(alpha=0.3)
    files.append(_save(fig, out_dir, 'cross_track.png'))

    # 3. Speed and yaw rate with their bounds.
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, key, bkey, label in ((a1, 'u', 'speed_bound', 'u [m/s]'),
                                 (a2, 'r', 'yaw_rate_bound', 'r [rad/s]')):
        _shade_water(ax, t, truth)
        if t.size:
            bound = np.array([_limit(run.limits, m, bkey, math.nan) for m in mode])
            ax.plot(t, odom[key], color='tab:red', lw=1.0, label=key)
            ax.plot(t, bound, color='k', lw=1.0, ls='--', label='bound (mode)')
            ax.plot(t, -bound, color='k', lw=1.0, ls='--')
        if key == 'u' and run.setpoint_twist:
            st = run.setpoint_twist
            m = run.in_mission(st)
            ax.plot(st['t'][m] - run.t_start, st['vx'][m], color='tab:green', lw=0.9,
                    label='u_d')
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    a1.set_title('Speed and yaw rate: ' + title)
    a2.set_xlabel('t [s] (from mission start)')
    files.append(_save(fig, out_dir, 'speed_yaw_rate.png'))

    # 4. Terrain mode vs truth.
    fig, ax = plt.subplots(figsize=(9, 2.8))
    if t.size:
        ax.step(t, (truth == 'water').astype(float), where='post', color='tab:blue', lw=2.5,
                alpha=0.5, label='truth (sim/terrain)')
        ax.step(t, (mode == 'water').astype(float), where='post', color='tab:red', lw=1.2,
                label='mode (terrain/mode)')
    ax.set_yticks([0, 1])
    ax.set_yticklabels(['ground', 'water'])
    ax.set_ylim(-0.2, 1.2)
    ax.set_xlabel('t [s] (from mission start)')
    ax.set_title('Terrain mode vs truth: ' + title)
    ax.legend(loc='best', fontsize=8)
    ax.grid(alpha=0.3)
    files.append(_save(fig, out_dir, 'terrain.png'))

    # 5. Commands with their limits.
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, table, col, key, label in ((a1, run.thrust, 'fx', 'max_thrust', 'F_u [N]'),
                                       (a2, run.torque, 'tz', 'max_torque', 'T_r [N m]')):
        if table:
            m = run.in_mission(table)
            tc = table['t'][m]
            ax.plot(tc - run.t_start, table[col][m], color='tab:purple', lw=0.8, label=label)
            cm = step_lookup(mode_t, run.mode.get('data', []), tc, run.initial_domain)
            lim = np.array([_limit(run.limits, d, key, math.nan) for d in cm])
            ax.plot(tc - run.t_start, lim, 'k--', lw=0.9, label='limit')
            ax.plot(tc - run.t_start, -lim, 'k--', lw=0.9)
        _shade_water(ax, t, truth)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    a1.set_title('Commands: ' + title)
    a2.set_xlabel('t [s] (from mission start)')
    files.append(_save(fig, out_dir, 'commands.png'))
    return files


def _save(fig, out_dir, name):
    import matplotlib.pyplot as plt
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------------------------
# Entry points


def write_report(run_dir, plots=True, stream=None, grace=DEFAULT_GRACE):
    """
    Compute ``summary.json``, print the table to ``stream`` and draw the plots.

    Parameters
    ----------
    run_dir : str
        The run folder.
    plots : bool
        Draw the PNG plots.
    stream : file, optional
        Where the table goes (stdout by default; None output with ``stream=False``).
    grace : float
        Seconds after a mode switch left out of the "after grace" bound figures.

    Returns
    -------
    dict
        The summary.

    """
    run = RunData(run_dir)
    summary = compute_summary(run, grace=grace)
    if plots:
        summary['plots'] = [os.path.basename(p) for p in make_plots(run)]
    with open(os.path.join(run_dir, 'summary.json'), 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
        f.write('\n')
    if stream is not False:
        out = stream or sys.stdout
        out.write(summary_table(summary) + '\n')
        out.write('run folder: {}\n'.format(run_dir))
        out.flush()
    return summary


def main(argv=None):
    """Make the report of a run folder again (``python -m cdr_sim.run_report RUN_DIR``)."""
    parser = argparse.ArgumentParser(description='Report of a sim-in-the-loop run folder.')
    parser.add_argument('run_dir')
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--grace', type=float, default=DEFAULT_GRACE,
                        help='seconds after a mode switch left out of the bound figures')
    args = parser.parse_args(argv)
    summary = write_report(args.run_dir, plots=not args.no_plots, grace=args.grace)
    return 0 if summary.get('mission_completed') else 1


if __name__ == '__main__':
    sys.exit(main())
