"""
Figures of the reproduction: the paper's Figures 6-19 drawn from our runs (matplotlib, Agg).

``paper_figures(logs, scenarios, out_dir)`` writes one PNG per paper figure and returns their
file names by key (``fig06`` ... ``fig19``). Every figure has axis labels with units, a legend
and, for the control scenarios, the bounds drawn as dashed lines. No display is needed: the
Agg backend is selected before pyplot is imported.
"""

import math
import os
from typing import Dict, Mapping, Optional

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

__all__ = ['paper_figures', 'montecarlo_figure', 'LAW_COLORS']

LAW_COLORS = {
    'LOS': 'tab:red', 'ELOS': 'tab:green', 'ALOS': 'tab:orange', 'FLOS': 'tab:blue',
    'ASMIBC': 'tab:red', 'ASMIBC_NO_ADAPT': 'tab:blue', 'IBC': 'tab:pink', 'SMC': 'tab:green',
    'PID': 'tab:purple',
}
_DPI = 110
_MAX_POINTS = 4000


def _thin(*arrays):
    """Return every k-th sample so a line has at most ~_MAX_POINTS points."""
    n = len(arrays[0])
    k = max(1, n // _MAX_POINTS)
    return [np.asarray(a)[::k] for a in arrays]


def _break_wraps(t, angle):
    """Return (t, angle) with NaN inserted where a wrapped angle jumps by more than pi."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(angle, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(a)) > math.pi)
    if not jumps.size:
        return t, a
    return np.insert(t, jumps + 1, np.nan), np.insert(a, jumps + 1, np.nan)


def _save(fig, out_dir: str, name: str) -> str:
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, name), dpi=_DPI)
    plt.close(fig)
    return name


def _vline(ax, t: Optional[float], label: Optional[str] = None) -> None:
    if t is not None:
        ax.axvline(t, color='0.5', lw=0.8, ls=':', label=label)


def _case_paths(logs: Mapping, scenario, title: str, drift_time: Optional[float]):
    fig, ax = plt.subplots(figsize=(7.0, 6.0))
    wp = np.array(scenario.waypoints)
    ax.plot(wp[:, 0], wp[:, 1], 'k--', lw=1.0, label='desired path')
    ax.plot(wp[:, 0], wp[:, 1], 'ks', ms=4, label='waypoints')
    for law, log in logs.items():
        x, y = _thin(log.x, log.y)
        ax.plot(x, y, color=LAW_COLORS.get(law), lw=1.3, label=law)
        if drift_time is not None:
            i = int(np.searchsorted(log.t, drift_time))
            if i < len(log):
                ax.plot(log.x[i], log.y[i], 'o', color=LAW_COLORS.get(law), ms=4)
    ax.plot(scenario.start[0], scenario.start[1], 'k^', ms=7, label='start')
    ax.set_xlabel('x (east) [m]')
    ax.set_ylabel('y (north) [m]')
    ax.set_title(title)
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return fig


def _case1_figures(logs: Mapping, scenario, out_dir: str) -> Dict[str, str]:
    out = {}
    drift = scenario.drifts[0].start_time if scenario.drifts else None
    fig = _case_paths(logs, scenario, 'Case 1: path tracking, lateral drift from '
                      f'{drift:g} s (dots: drift onset)' if drift is not None else 'Case 1',
                      drift)
    out['fig06'] = _save(fig, out_dir, 'fig06_case1_paths.png')

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    for law, log in logs.items():
        t, psi_d, psi = _thin(log.t, log.psi_d, log.psi)
        ax1.plot(t, psi_d, color=LAW_COLORS.get(law), lw=1.2, label=f'{law} psi_d')
        ax1.plot(t, psi, color=LAW_COLORS.get(law), lw=0.8, ls='--', alpha=0.7)
        t, beta = _thin(log.t, log.beta_hat)
        ax2.plot(t, beta, color=LAW_COLORS.get(law), lw=1.2, label=f'{law} beta_hat')
    ref = logs[next(iter(logs))]
    true_beta = np.arctan2(ref.v, np.maximum(ref.u, 1e-3))
    t, tb = _thin(ref.t, true_beta)
    ax2.plot(t, tb, 'k:', lw=1.0, label='atan(v/u) over ground (true)')
    for t0, h in scenario.ideal_heading:
        ax1.axhline(h, color='k', lw=0.7, ls=':')
        ax1.annotate(f'{h:.3f} rad', (t0 + 0.3, h), fontsize=8, va='bottom')
    _vline(ax1, drift)
    _vline(ax2, drift)
    ax1.set_ylabel('heading [rad]')
    ax1.set_title('Case 1: planned heading psi_d (solid) and actual psi (dashed)')
    ax1.legend(loc='best', fontsize=7, ncol=2)
    ax1.grid(True, alpha=0.3)
    ax2.set_ylabel('side-slip estimate [rad]')
    ax2.set_xlabel('time [s]')
    ax2.set_title('Side-slip angle estimate (LOS has none)')
    ax2.legend(loc='best', fontsize=7, ncol=2)
    ax2.grid(True, alpha=0.3)
    out['fig07'] = _save(fig, out_dir, 'fig07_case1_heading_sideslip.png')

    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    for law, log in logs.items():
        t, ye = _thin(log.t, log.y_e)
        ax.plot(t, ye, color=LAW_COLORS.get(law), lw=1.2, label=law)
    ax.axhline(0.0, color='k', lw=0.6)
    _vline(ax, drift, 'drift starts')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('cross-track error y_e [m]')
    ax.set_title('Case 1: cross-track error (LOS keeps an offset under drift)')
    ax.legend(loc='best', fontsize=8)
    ax.grid(True, alpha=0.3)
    out['fig08'] = _save(fig, out_dir, 'fig08_case1_ye.png')
    return out


def _case2_figures(logs: Mapping, scenario, out_dir: str) -> Dict[str, str]:
    out = {}
    fig = _case_paths(logs, scenario, 'Case 2: hexagon tracking', None)
    out['fig09'] = _save(fig, out_dir, 'fig09_case2_paths.png')
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    for law, log in logs.items():
        t, psi_d, ye = _thin(log.t, log.psi_d, log.y_e)
        ax1.plot(*_break_wraps(t, psi_d), color=LAW_COLORS.get(law), lw=1.1, label=law)
        ax2.plot(t, ye, color=LAW_COLORS.get(law), lw=1.1, label=law)
    ref = logs[next(iter(logs))]
    t, phi = _thin(ref.t, ref.phi)
    ax1.plot(*_break_wraps(t, phi), 'k:', lw=1.0, label='segment angle')
    ax1.set_ylabel('planned heading psi_d [rad]')
    ax1.set_title('Case 2: planned heading (wrapped to [-pi, pi))')
    ax1.legend(loc='best', fontsize=8, ncol=3)
    ax1.grid(True, alpha=0.3)
    ax2.axhline(0.0, color='k', lw=0.6)
    ax2.set_ylabel('cross-track error y_e [m]')
    ax2.set_xlabel('time [s]')
    ax2.set_title('Case 2: cross-track error')
    ax2.legend(loc='best', fontsize=8)
    ax2.grid(True, alpha=0.3)
    out['fig10'] = _save(fig, out_dir, 'fig10_case2_heading_ye.png')
    return out


def _bounds(ax, log, label: bool = True) -> None:
    t, b = _thin(log.t, log.bound)
    ax.plot(t, b, 'k--', lw=0.9, label='bound' if label else None)
    ax.plot(t, -b, 'k--', lw=0.9)


def _control_lines(ax, logs: Mapping, column: str, laws, lw: float = 1.2) -> None:
    for law in laws:
        if law in logs:
            t, v = _thin(logs[law].t, logs[law][column])
            ax.plot(t, v, color=LAW_COLORS.get(law), lw=lw, label=law)


def _setpoint(ax, log, label: str = 'desired') -> None:
    t, sp = _thin(log.t, log.setpoint)
    ax.plot(t, sp, 'k:', lw=1.2, label=label)


def _control_figures(logs: Mapping, out_dir: str) -> Dict[str, str]:
    out = {}
    proposed = ('ASMIBC', 'ASMIBC_NO_ADAPT')
    others = ('IBC', 'SMC', 'PID')
    every = proposed + others
    so = logs.get('second_order')
    if so:
        ref = so[next(iter(so))]
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
        _control_lines(ax1, so, 'output', every)
        _setpoint(ax1, ref)
        _vline(ax1, 20.0, 'step disturbance 3')
        ax1.set_ylabel('x1')
        ax1.set_title('Ideal second-order plant: x1 (desired 1, step disturbance at 20 s)')
        ax1.legend(loc='best', fontsize=8, ncol=2)
        ax1.grid(True, alpha=0.3)
        _control_lines(ax2, so, 'state', every)
        _bounds(ax2, ref)
        ax2.set_ylabel('x2 (bounded state)')
        ax2.set_xlabel('time [s]')
        ax2.legend(loc='best', fontsize=8, ncol=3)
        ax2.grid(True, alpha=0.3)
        out['fig11'] = _save(fig, out_dir, 'fig11_second_order.png')

        fig, axes = plt.subplots(1, 2, figsize=(10.0, 3.8))
        for ax, law, title in zip(axes, proposed, ('(a) ASMIBC', '(b) ASMIBC without '
                                                   'adaptive compensation')):
            if law in so:
                t, k2 = _thin(so[law].t, so[law].sliding_gain)
                ax.plot(t, k2, color=LAW_COLORS[law], lw=1.2, label=f'{law} k2')
            ax.set_title(f'{title}: adaptive sliding gain')
            ax.set_xlabel('time [s]')
            ax.set_ylabel('k2')
            ax.legend(loc='best', fontsize=8)
            ax.grid(True, alpha=0.3)
        out['fig12'] = _save(fig, out_dir, 'fig12_sliding_gain.png')

        fig, ax = plt.subplots(figsize=(8.0, 3.8))
        if 'ASMIBC' in so:
            t, eta, d = _thin(so['ASMIBC'].t, so['ASMIBC'].eta_hat, so['ASMIBC'].disturbance)
            ax.plot(t, eta, color=LAW_COLORS['ASMIBC'], lw=1.2, label='ASMIBC eta_hat')
            ax.plot(t, d, 'k:', lw=1.2, label='true disturbance')
        ax.set_xlabel('time [s]')
        ax.set_ylabel('disturbance [x2 units / s]')
        ax.set_title('ASMIBC adaptive compensation output (second-order plant)')
        ax.legend(loc='best', fontsize=8)
        ax.grid(True, alpha=0.3)
        out['fig13'] = _save(fig, out_dir, 'fig13_adaptive_compensation.png')

    sp = logs.get('speed')
    if sp:
        ref = sp[next(iter(sp))]
        fig, ax = plt.subplots(figsize=(8.0, 4.2))
        _control_lines(ax, sp, 'state', every)
        _setpoint(ax, ref)
        t, b = _thin(ref.t, ref.bound)
        ax.plot(t, b, 'k--', lw=0.9, label='speed bound')
        _vline(ax, 15.0, 'ground -> water')
        ax.set_xlabel('time [s]')
        ax.set_ylabel('surge speed u [m/s]')
        ax.set_title('Speed control: 2 m/s on the ground, 1 m/s on water from 15 s')
        ax.legend(loc='best', fontsize=8, ncol=2)
        ax.grid(True, alpha=0.3)
        out['fig14'] = _save(fig, out_dir, 'fig14_speed.png')

    for name, fa, fr, fx, where in (('yaw_ground', 'fig15', 'fig16', 'fig17', 'ground'),
                                    ('yaw_water', 'fig18', 'fig19', None, 'water')):
        yl = logs.get(name)
        if not yl:
            continue
        ref = yl[next(iter(yl))]
        fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0), sharey=True)
        for ax, laws, title in zip(axes, (proposed, others),
                                   ('(a) proposed', '(b) other controllers')):
            _control_lines(ax, yl, 'output', laws)
            _setpoint(ax, ref)
            ax.set_title(f'Yaw on the {where} {title}')
            ax.set_xlabel('time [s]')
            ax.legend(loc='best', fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel('yaw psi [rad]')
        out[fa] = _save(fig, out_dir, f'{fa}_{name}_angle.png')

        fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.0), sharey=True)
        for ax, laws, title in zip(axes, (proposed, others),
                                   ('(a) proposed', '(b) other controllers')):
            _control_lines(ax, yl, 'state', laws)
            _bounds(ax, ref)
            ax.set_title(f'Yaw rate on the {where} {title}')
            ax.set_xlabel('time [s]')
            ax.legend(loc='best', fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel('yaw rate r [rad/s]')
        out[fr] = _save(fig, out_dir, f'{fr}_{name}_rate.png')

        if fx and 'ASMIBC' in yl:
            fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.0, 3.8))
            log = yl['ASMIBC']
            t, eta, d, k2 = _thin(log.t, log.eta_hat, log.disturbance, log.sliding_gain)
            ax1.plot(t, eta, color=LAW_COLORS['ASMIBC'], lw=1.0, label='eta_hat')
            ax1.plot(t, d, 'k', lw=0.4, alpha=0.4, label='true disturbance')
            ax1.set_title('(a) adaptive compensation output')
            ax1.set_ylabel('[rad/s^2]')
            ax2.plot(t, k2, color=LAW_COLORS['ASMIBC'], lw=1.0, label='k2 (ASMIBC)')
            if 'ASMIBC_NO_ADAPT' in yl:
                t2, k2b = _thin(yl['ASMIBC_NO_ADAPT'].t, yl['ASMIBC_NO_ADAPT'].sliding_gain)
                ax2.plot(t2, k2b, color=LAW_COLORS['ASMIBC_NO_ADAPT'], lw=1.0,
                         label='k2 (without adaptation)')
            ax2.set_title('(b) adaptive sliding gain')
            ax2.set_ylabel('k2 [1/s]')
            for ax in (ax1, ax2):
                ax.set_xlabel('time [s]')
                ax.legend(loc='best', fontsize=8)
                ax.grid(True, alpha=0.3)
            out[fx] = _save(fig, out_dir, f'{fx}_{name}_adaptive.png')
    return out


def paper_figures(logs: Mapping, scenarios: Mapping, out_dir: str) -> Dict[str, str]:
    """
    Write the PNG equivalents of the paper's Figures 6-19.

    Parameters
    ----------
    logs : mapping
        ``{'case1': {law: RunLog}, 'case2': {...}, 'control': {scenario: {law: RunLog}}}``.
    scenarios : mapping
        The scenarios by name ('case1', 'case2', ...).
    out_dir : str
        Folder to write into.

    Returns
    -------
    dict
        File names (relative to ``out_dir``) by key ``fig06`` ... ``fig19``.

    """
    os.makedirs(out_dir, exist_ok=True)
    out = {}
    if logs.get('case1'):
        out.update(_case1_figures(logs['case1'], scenarios['case1'], out_dir))
    if logs.get('case2'):
        out.update(_case2_figures(logs['case2'], scenarios['case2'], out_dir))
    if logs.get('control'):
        out.update(_control_figures(logs['control'], out_dir))
    return out


def montecarlo_figure(study: Mapping, out_dir: str) -> Optional[str]:
    """
    Write a box plot of the Monte Carlo per-run figures per guidance law.

    Parameters
    ----------
    study : mapping
        The output of ``cdr_sim.montecarlo.run_study``.
    out_dir : str
        Folder to write into.

    Returns
    -------
    str or None
        The file name, or None when the study has no runs.

    """
    runs = study.get('runs') or {}
    if not runs:
        return None
    panels = (('ye_p95', 'p95 |y_e| [m]'), ('ye_final', 'final |y_e| (mean, last 3 s) [m]'),
              ('max_yaw_rate_ratio', 'max |r| / bound'))
    fig, axes = plt.subplots(1, len(panels), figsize=(12.0, 4.0))
    laws = list(runs)
    for ax, (key, label) in zip(axes, panels):
        data = [[v for v in (r.get(key) for r in runs[law]) if v is not None and
                 math.isfinite(v)] for law in laws]
        ax.boxplot(data, tick_labels=laws, showfliers=True)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if key == 'max_yaw_rate_ratio':
            ax.axhline(1.0, color='k', ls='--', lw=0.8)
    fig.suptitle(f'Monte Carlo: {study["settings"]["runs_per_law"]} runs per law')
    return _save(fig, out_dir, 'montecarlo.png')
