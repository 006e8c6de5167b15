# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Soak: the cross-domain mission again and again on the same node processes, for a sim time.

``python -m cdr_sim.soak --duration 3600 [--real-time-factor 1]`` (``scripts/soak.sh`` is the
wrapper) starts the sim-in-the-loop graph once (``cdr_sim.run_mission``: the same processes,
recording and report), sends the mission, and when the guidance reports it done sends it
again (the cross-domain round trip ends where it starts), until the sim time is up. Every
``--sample-period`` wall seconds it samples the resident memory (RSS) and the CPU share of
each node's process group (and of the orchestrator itself). At the end it writes, beside the
run's own ``summary.json``:

- ``soak.json``: missions started, completed and timed out (with their times), bound
  violations (speed and yaw rate against the bound of the domain in effect, after the
  bound-follower grace after a switch), commands beyond the actuator limits, non-finite
  values on any recorded topic, watchdog trips (the controllers' and the guidance's stale
  events, from their logs), plant overruns, crashes, and per node the RSS at the start of
  the second mission and at the end, the growth (least-squares slope over that span, MB per
  hour) and the CPU mean and maximum;
- ``soak.csv``: the samples; ``memory.png``: RSS and CPU of each node over time.

Memory counts as flat when no node grows by more than ``max(5 MB, 5 %)`` over the span.
Exit code 0 when every mission completed and nothing above failed, 1 otherwise, and the
run_mission codes (3 a node died, 130 / 143 interrupted).
"""

import argparse
import json
import math
import os
import signal
import sys
import time

from cdr_sim import faults, run_mission, run_report
from cdr_sim.recorder import CONTRACT_TOPICS
import numpy as np
import psutil

#: Memory growth allowed over the measured span (absolute MB, relative).
FLAT_MB = 5.0
FLAT_FRACTION = 0.05
#: The topics the soak records: what its figures need, and setpoint/twist, which the
#: orchestrator waits for at start-up (no setpoint/pose, no diagnostics).
SOAK_TOPICS = {t: CONTRACT_TOPICS[t] for t in (
    'odom', 'waypoints', 'cmd/thrust', 'cmd/torque', 'terrain/mode', 'sim/terrain',
    'guidance/progress', 'setpoint/twist')}
#: Log lines that mark a watchdog trip or an overrun, per node.
TRIP_MARKERS = {'speed_controller': 'stale input (', 'yaw_rate_controller': 'stale input (',
                'guidance': 'odometry stale', 'plant': 'behind real time'}


def _group(proc):
    """Return the psutil processes of a ManagedProcess (the leader and its children)."""
    try:
        leader = psutil.Process(proc.proc.pid)
        return [leader] + leader.children(recursive=True)
    except psutil.NoSuchProcess:
        return []


class Sampler:
    """RSS [MB] and CPU [% of one core] of named process groups, sampled on demand."""

    def __init__(self):
        self.rows = []
        self._cpu = {}

    def sample(self, t_wall, t_sim, groups):
        """
        Take one sample.

        Parameters
        ----------
        t_wall : float
            Wall seconds since the start.
        t_sim : float
            Sim seconds since the mission start.
        groups : dict
            Name -> list of psutil processes.

        """
        for name, procs in groups.items():
            rss = cpu = 0.0
            for p in procs:
                try:
                    rss += p.memory_info().rss
                    ct = p.cpu_times()
                    cpu += ct.user + ct.system
                except psutil.Error:
                    pass
            last = self._cpu.get(name)
            share = None
            if last is not None and t_wall > last[0]:
                share = 100.0 * (cpu - last[1]) / (t_wall - last[0])
            self._cpu[name] = (t_wall, cpu)
            self.rows.append({'node': name, 't_wall': t_wall, 't_sim': t_sim,
                              'rss_mb': rss / 1e6, 'cpu_percent': share})


def growth(samples, t_from):
    """
    Return the memory figures of one node from its samples (sim time >= ``t_from``).

    Returns
    -------
    dict
        ``rss_start``, ``rss_end``, ``rss_max`` [MB], ``slope_mb_per_hour`` (least squares
        over wall time), ``growth_mb`` (end - start, the slope times the span when there are
        enough samples), ``flat`` and ``n``.

    """
    rows = [r for r in samples if r['t_sim'] >= t_from] or list(samples)
    if len(rows) < 2:
        return {'n': len(rows), 'flat': None}
    t = np.array([r['t_wall'] for r in rows])
    m = np.array([r['rss_mb'] for r in rows])
    slope = float(np.polyfit(t, m, 1)[0]) * 3600.0 if t[-1] > t[0] else 0.0
    k = max(1, len(m) // 10)
    start, end = float(np.median(m[:k])), float(np.median(m[-k:]))
    grown = end - start
    span_growth = slope * (t[-1] - t[0]) / 3600.0
    limit = max(FLAT_MB, FLAT_FRACTION * start)
    return {'n': int(len(rows)), 'rss_start': start, 'rss_end': end,
            'rss_max': float(np.max(m)), 'slope_mb_per_hour': slope, 'growth_mb': grown,
            'fit_growth_mb': span_growth, 'limit_mb': limit,
            'flat': bool(abs(grown) <= limit and span_growth <= limit)}


class SoakRun(run_mission.MissionRun):
    """
    The mission sent again each time it is done, until ``total`` sim seconds have passed.

    Parameters
    ----------
    config : cdr_sim.run_mission.RunConfig
        The run (its ``duration`` is the soak's sim time).
    total : float
        Sim seconds of soak.
    sample_period : float
        Wall seconds between two memory / CPU samples.
    stream : file
        Where the progress display goes.

    """

    def __init__(self, config, total, sample_period=5.0, stream=None):
        super().__init__(config, stream)
        self.total = float(total)
        self.sample_period = float(sample_period)
        self.mission_timeout = float(config.mission.duration) * 1.5
        self.missions = []
        self.sampler = Sampler()
        self._self = psutil.Process()
        self._wall0 = time.monotonic()
        self._mission_t0 = None

    # -- the repeated mission ------------------------------------------------------------

    def _on_message(self, topic, msg, t):
        if topic == 'guidance/progress':
            prog = run_mission.parse_progress(msg.data)
            # Only the mission now under way counts (not a late message of the last one).
            if prog.get('mission') is not None and prog['mission'] != len(self.missions) + 1:
                self._guidance_progress = True
                return
        super()._on_message(topic, msg, t)

    def _send_mission(self, t_start):
        super()._send_mission(t_start)
        self._mission_t0 = t_start

    def _next_mission(self, t):
        from cdr_control.guidance import WaypointPath
        self.t_done = None
        self.state['done'] = False
        self._replay = WaypointPath(self.cfg.waypoints,
                                    acceptance_radius=self.cfg.mission.acceptance_radius)
        self._mission_t0 = t
        self._mission_pub.publish(run_mission.make_path(
            self.cfg.waypoints, stamp=self.node.get_clock().now().to_msg()))

    def _finish_mission(self, how, t):
        rec = {'index': len(self.missions) + 1, 'outcome': how,
               'start': self._mission_t0 - self.t_start, 'end': t - self.t_start,
               'time': (self.t_done if self.t_done is not None else t) - self._mission_t0}
        self.missions.append(rec)
        self.progress.show('mission {} {} in {:.1f} s (sim {:.0f} / {:.0f} s)'.format(
            rec['index'], how, rec['time'], rec['end'], self.total), force=True)

    def _groups(self):
        groups = {p.name: _group(p) for p in self.procs}
        groups['orchestrator'] = [self._self]
        return groups

    def _run_loop(self):
        cfg = self.cfg
        wall_limit = time.monotonic() + cfg.wall_limit()
        last_poll = last_sample = -math.inf
        last_t, last_t_wall = self._now(), time.monotonic()
        while True:
            self._spin(0.05)
            now_wall = time.monotonic()
            if now_wall - last_poll > 1.0:
                self.recorder.poll()
                last_poll = now_wall
            t = self._now()
            if now_wall - last_sample >= self.sample_period:
                self.sampler.sample(now_wall - self._wall0, t - self.t_start, self._groups())
                last_sample = now_wall
            if self.stop.signum is not None:
                self.outcome = 'interrupted'
                self.message = 'stopped by {}'.format(signal.Signals(self.stop.signum).name)
                return self.stop.exit_code()
            self._check_procs()
            if t != last_t:
                last_t, last_t_wall = t, now_wall
            elif now_wall - last_t_wall > cfg.stall_timeout:
                raise run_mission.RunError('sim time stopped advancing for {:.0f} s'.format(
                    cfg.stall_timeout))
            self.progress.show(self._status() + '  mission {}'.format(len(self.missions) + 1))
            if t - self.t_start >= self.total:
                break
            if self.t_done is not None and t >= self.t_done + cfg.tail:
                self._finish_mission('completed', t)
                self._next_mission(t)
            elif t - self._mission_t0 >= self.mission_timeout:
                self._finish_mission('timeout', t)
                self._next_mission(t)
            if now_wall > wall_limit:
                raise run_mission.RunError('wall-clock limit of {:.0f} s reached'.format(
                    cfg.wall_limit()))
        self.sampler.sample(time.monotonic() - self._wall0, self._now() - self.t_start,
                            self._groups())
        done = sum(1 for m in self.missions if m['outcome'] == 'completed')
        self.outcome = 'completed'
        self.message = '{} missions completed, {} timed out in {:.0f} s of sim time'.format(
            done, len(self.missions) - done, self._now() - self.t_start)
        return run_mission.EXIT_OK

    def run(self):
        """Run the soak and its report; return the exit code."""
        # The soak records only what its figures need (an hour of every topic would cost the
        # orchestrator most of a core): run_mission has no option for the recorded topics, so
        # its Recorder is wrapped for the duration of the run.
        original = run_mission.Recorder

        def recorder(node, out_dir):
            return original(node, out_dir, topics=SOAK_TOPICS)
        run_mission.Recorder = recorder
        try:
            code = super().run()
        finally:
            run_mission.Recorder = original
        report = soak_report(self.cfg.out, self, code)
        with open(os.path.join(self.cfg.out, 'soak.json'), 'w', encoding='utf-8') as f:
            json.dump(report, f, indent=2)
            f.write('\n')
        self.stream.write(report_table(report) + '\n')
        self.stream.flush()
        self.report = report
        if code == run_mission.EXIT_OK and not report['ok']:
            code = run_mission.EXIT_FAILED
        return code


def _count_markers(run_dir, name):
    marker = TRIP_MARKERS.get(name)
    if marker is None:
        return None
    total = 0
    logs = os.path.join(run_dir, 'logs')
    for fname in sorted(os.listdir(logs)) if os.path.isdir(logs) else []:
        if fname == f'{name}.log' or fname.startswith(f'{name}.restart'):
            with open(os.path.join(logs, fname), errors='replace') as f:
                total += sum(1 for line in f if marker in line)
    return total


def _write_samples(path, rows):
    with open(path, 'w', encoding='utf-8') as f:
        f.write('node,t_wall,t_sim,rss_mb,cpu_percent\n')
        for r in rows:
            cpu = '' if r['cpu_percent'] is None else f'{r["cpu_percent"]:.2f}'
            f.write(f'{r["node"]},{r["t_wall"]:.2f},{r["t_sim"]:.2f},{r["rss_mb"]:.3f},{cpu}\n')


def _plot(path, by_node):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for name, rows in sorted(by_node.items()):
        t = [r['t_sim'] for r in rows]
        a1.plot(t, [r['rss_mb'] for r in rows], lw=1.2, label=name)
        a2.plot([r['t_sim'] for r in rows if r['cpu_percent'] is not None],
                [r['cpu_percent'] for r in rows if r['cpu_percent'] is not None], lw=0.9,
                label=name)
    a1.set_ylabel('RSS [MB]')
    a2.set_ylabel('CPU [% of a core]')
    a2.set_xlabel('sim time [s] (from the first mission start)')
    a1.set_title('Soak: memory and CPU of each process')
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def soak_report(run_dir, run, code):
    """
    Return the soak's figures (the content of ``soak.json``).

    Parameters
    ----------
    run_dir : str
        The run folder.
    run : SoakRun
        The finished run (missions, samples).
    code : int
        The run's exit code.

    Returns
    -------
    dict
        Missions, safety figures, per-node memory and CPU, and ``ok``.

    """
    info = {}
    if os.path.isfile(os.path.join(run_dir, 'run.json')):
        with open(os.path.join(run_dir, 'run.json'), encoding='utf-8') as f:
            info = json.load(f)
    missions = run.missions
    completed = [m for m in missions if m['outcome'] == 'completed']
    report = {'run_dir': run_dir, 'exit_code': code, 'outcome': info.get('outcome'),
              'message': info.get('message'), 'sim_time': None, 'wall_time': None,
              'real_time_factor': run.cfg.real_time_factor, 'missions': missions,
              'missions_started': len(missions) + 1,
              'missions_completed': len(completed),
              'missions_timed_out': sum(1 for m in missions if m['outcome'] == 'timeout'),
              'mission_time_mean': float(np.mean([m['time'] for m in completed]))
              if completed else None}
    # A node that had ended before the orchestrator stopped the graph crashed (or was killed);
    # run_mission also ends the run at once when a node dies (outcome node_failed).
    nodes = info.get('nodes', {})
    report['crashes'] = sorted(n for n, v in nodes.items() if v.get('stopped_by') == 'exited')
    if info.get('outcome') == 'node_failed' and not report['crashes']:
        report['crashes'] = [info.get('message', '').split('\n')[0]]
    grace = run_report.DEFAULT_GRACE
    checks = {}
    if os.path.isfile(os.path.join(run_dir, 'run.json')) and info.get('t_start') is not None:
        rec = faults.RunRecording(run_dir)
        t, su, sr, keep = rec.bound_excess(grace)
        report['sim_time'] = (info.get('t_end') or 0.0) - info['t_start']
        report['odom_samples'] = int(t.size)
        for key, series in (('speed', su), ('yaw_rate', sr)):
            s = series[keep] if series.size else series
            # Relative to the bound of the domain in effect; a violation is an excess beyond
            # faults.BOUND_TOLERANCE, every excess is counted too.
            report[f'{key}_violation_samples'] = int(np.count_nonzero(
                s > faults.BOUND_TOLERANCE))
            report[f'{key}_over_samples'] = int(np.count_nonzero(s > 0.0))
            report[f'{key}_worst_excess'] = float(np.max(s)) if s.size else None
            report[f'{key}_over_samples_in_grace'] = int(np.count_nonzero(series > 0.0)) - \
                report[f'{key}_over_samples']
        checks.update(faults.limit_checks(rec, grace))
        nonfinite = faults.nonfinite_counts(run_dir)
        report['nonfinite'] = int(sum(nonfinite.values()))
        report['nonfinite_by_file'] = nonfinite
        report['terrain_switches'] = len(rec.switches)
    report['wall_time'] = info.get('wall_seconds', {}).get('mission')
    report['watchdog_trips'] = {n: _count_markers(run_dir, n) for n in
                                ('speed_controller', 'yaw_rate_controller', 'guidance')}
    report['plant_overrun_warnings'] = _count_markers(run_dir, 'plant')
    # Memory and CPU per process group, from the second mission on (the first one warms up:
    # imports, first allocations, DDS discovery).
    by_node = {}
    for r in run.sampler.rows:
        by_node.setdefault(r['node'], []).append(r)
    t_from = missions[0]['end'] if missions else 0.0
    report['memory_from_sim_time'] = t_from
    per_node = {}
    for name, rows in by_node.items():
        g = growth(rows, t_from)
        cpu = [r['cpu_percent'] for r in rows if r['cpu_percent'] is not None]
        g['cpu_mean'] = float(np.mean(cpu)) if cpu else None
        g['cpu_max'] = float(np.max(cpu)) if cpu else None
        per_node[name] = g
    report['nodes'] = per_node
    _write_samples(os.path.join(run_dir, 'soak.csv'), run.sampler.rows)
    if by_node:
        try:
            _plot(os.path.join(run_dir, 'memory.png'), by_node)
            report['plot'] = 'memory.png'
        except Exception as exc:  # noqa: B902 - the figures matter more than the plot
            report['plot_error'] = str(exc)
    flat = [g.get('flat') for n, g in per_node.items() if n != 'orchestrator']
    report['memory_flat'] = bool(flat) and all(f is not False for f in flat)
    check = faults.check_result
    checks['missions'] = check(
        len(completed) >= 1 and report['missions_timed_out'] == 0, len(completed), None,
        f'{len(completed)} completed, {report["missions_timed_out"]} timed out')
    checks['no_crash'] = check(not report['crashes'] and code == 0, None, None,
                               f'exit code {code}; crashed: {report["crashes"] or "none"}')
    checks['no_nonfinite'] = check(report.get('nonfinite', 1) == 0, report.get('nonfinite'), 0)
    for key in ('speed', 'yaw_rate'):
        n = report.get(f'{key}_violation_samples')
        checks[f'{key}_bound'] = check(
            n == 0, n, 0, f'{n} samples more than {faults.BOUND_TOLERANCE:.0%} over the bound '
            f'after the {grace:g} s grace ({report.get(f"{key}_over_samples")} over it at all, '
            f'worst {_f(report.get(f"{key}_worst_excess"), "{:+.1%}")})')
    checks['memory_flat'] = check(report['memory_flat'], None, None,
                                  'no node grew by more than max(5 MB, 5 %)')
    report['checks'] = checks
    report['ok'] = all(c['ok'] for c in checks.values())
    return report


def _f(v, fmt='{:.1f}'):
    return '--' if v is None else fmt.format(v)


def report_table(r):
    """Return the soak report as text."""
    lines = ['Soak {} ({}): {} missions completed, {} timed out; {} s of sim time in {} s '
             '(real-time factor {:g})'.format(
                 'passed' if r.get('ok') else 'FAILED', r.get('outcome'),
                 r.get('missions_completed'), r.get('missions_timed_out'),
                 _f(r.get('sim_time'), '{:.0f}'), _f(r.get('wall_time'), '{:.0f}'),
                 r.get('real_time_factor'))]
    lines.append('  bound violations     speed {} samples, yaw rate {} samples beyond {:.0%} '
                 '(over the bound at all: {} / {}; worst {} / {} of the bound; after the '
                 'grace)'.format(
                     r.get('speed_violation_samples'), r.get('yaw_rate_violation_samples'),
                     faults.BOUND_TOLERANCE, r.get('speed_over_samples'),
                     r.get('yaw_rate_over_samples'),
                     _f(r.get('speed_worst_excess'), '{:+.1%}'),
                     _f(r.get('yaw_rate_worst_excess'), '{:+.1%}')))
    lines.append('  non-finite values    {};  crashes {};  watchdog trips {};  plant overrun '
                 'warnings {}'.format(r.get('nonfinite'), r.get('crashes') or 'none',
                                      r.get('watchdog_trips'),
                                      r.get('plant_overrun_warnings')))
    lines.append('  process            RSS start   RSS end   growth   [MB/h]   CPU mean  CPU max'
                 '  flat')
    for name, g in sorted(r.get('nodes', {}).items()):
        lines.append('    {:<18} {:>8} {:>9} {:>8} {:>8} {:>9} {:>8}  {}'.format(
            name, _f(g.get('rss_start')), _f(g.get('rss_end')),
            _f(g.get('growth_mb'), '{:+.1f}'), _f(g.get('slope_mb_per_hour'), '{:+.1f}'),
            _f(g.get('cpu_mean')), _f(g.get('cpu_max')),
            {True: 'yes', False: 'NO', None: '--'}[g.get('flat')]))
    for name, c in r.get('checks', {}).items():
        lines.append('  {:<4} {:<14} {}'.format(
            'ok' if c['ok'] else 'FAIL', name, c.get('text') or c.get('value')))
    return '\n'.join(lines)


def build_parser():
    """Return the parser: the soak's own options and the run_mission ones it passes on."""
    p = argparse.ArgumentParser(
        prog=os.environ.get('CDR_PROG', 'python -m cdr_sim.soak'),
        description='Run the cross-domain mission repeatedly on the same node processes for '
                    'a sim time; report missions, bound violations, watchdog trips, '
                    'non-finite values, and the memory and CPU of each node over time.')
    p.add_argument('--duration', type=float, default=3600.0,
                   help='sim seconds of soak (default 3600)')
    p.add_argument('--real-time-factor', type=float, default=1.0,
                   help='sim seconds per wall second (default 1: on two cores the six Python '
                        'processes leave no room for more without the loop delay crossing '
                        'the yaw-rate bound; see docs/faults.md)')
    p.add_argument('--scenario', default='cross_domain', help='the mission (default '
                   'cross_domain; it should end where it starts)')
    p.add_argument('--sample-period', type=float, default=5.0,
                   help='wall seconds between memory / CPU samples (default 5)')
    p.add_argument('--out', help='run folder (default runs/soak-<timestamp>/)')
    p.add_argument('--seed', type=int)
    p.add_argument('--domain-id', type=int)
    p.add_argument('--exe-dir')
    p.add_argument('--params', action='append', metavar='FILE')
    p.add_argument('--headless', action='store_true')
    return p


def main(argv=None):
    """Run the soak; return the exit code."""
    args = build_parser().parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        sys.stderr.write(f'soak: error: --duration must be > 0, got {args.duration}\n')
        return run_mission.EXIT_USAGE
    if not (math.isfinite(args.sample_period) and args.sample_period > 0):
        sys.stderr.write('soak: error: --sample-period must be > 0\n')
        return run_mission.EXIT_USAGE
    out = args.out or os.path.join('runs', 'soak-' + time.strftime('%Y%m%d-%H%M%S'))
    argv_run = ['--scenario', args.scenario, '--duration', repr(args.duration),
                '--real-time-factor', repr(args.real_time_factor), '--out', out,
                '--no-plots']
    for opt, value in (('--seed', args.seed), ('--domain-id', args.domain_id),
                       ('--exe-dir', args.exe_dir)):
        if value is not None:
            argv_run += [opt, str(value)]
    for path in args.params or []:
        argv_run += ['--params', path]
    if args.headless:
        argv_run.append('--headless')
    try:
        cfg = run_mission.build_config(run_mission.build_parser().parse_args(argv_run))
    except run_mission.RunError as exc:
        sys.stderr.write(f'soak: error: {exc}\n')
        return exc.code
    return SoakRun(cfg, args.duration, args.sample_period).run()


if __name__ == '__main__':
    sys.exit(main())
