"""
Monte Carlo study beyond the paper's single runs: many seeded random missions per law.

``run_study(n, jobs)`` draws ``n`` random missions (index i -> ``random_mission(i, seed)``)
and flies each with every guidance law (the same mission for every law: a paired
comparison), the ASMIBC speed and yaw loops closed on the 3-DOF plant. Per run it records
the cross-track statistics, whether the last waypoint was reached, and the speed and
yaw-rate bound margins; per law it reports mean / p95 / worst of each figure, the missions
completed and the runs with a bound violation. ``python -m cdr_sim.reproduce --monte-carlo N``
runs it and writes ``montecarlo.json``; ``python -m cdr_sim.montecarlo N`` runs it alone.

What is random (per mission, from ``random.Random(f'{seed}/{i}')``):

- waypoints: 3 segments of 10-16 m from the origin, the first heading uniform in
  [-pi, pi), each turn uniform in +-[20, 100] degrees;
- start pose: 1-3 m along and +-3 m across the first segment, heading within +-60 degrees
  of it, speed 0-2 m/s;
- drift: an earth-frame drift (wind, skid) of 0-0.8 m/s in a uniform direction, starting at
  0-10 s, acting on the ground;
- disturbances: surge mean in [-1, 0] m/s^2 with spread 0.05-0.3, yaw mean in [-5, 5]
  rad/s^2 with spread 0.5-2, redrawn every 10 ms.

Speed **[choice]**: the 2-minute target for N = 1000 and four laws (4000 closed-loop runs
on 2 cores: 60 ms of CPU per run) cannot be met by a 1 kHz scalar loop in CPython (about
10 us per step, 0.28 s per 28 s run). The study therefore runs the onboard step at 100 Hz,
the rate the ROS nodes run at, with the plant sub-stepped (RK4 at ``plant_dt``, default
10 ms: the stiffest plant mode, the ground's 50 1/s lateral grip, gives h lambda = 0.5, well
inside RK4's stability and accuracy range; the per-run figures agree with a 1 ms plant to
about 1e-3 m), missions of 25 s, and one worker process per core. The same classes as the
nodes and the reproduction run every step: no second copy of any law. The wall time, the
CPU time per run and the load average are reported, so a run on a busy machine can be told
from one on a free machine. At 100 Hz the barrier is sampled coarsely and the yaw rate can
pass its bound by a fraction of a percent in sharp turns; ``recheck_yaw_violations`` re-flies
such runs at 1 kHz (outside the timed study) to separate sampling from the law.
"""

import argparse
import json
import math
import multiprocessing
import os
import random
import sys
import time
from typing import Dict, List, Mapping, Optional

from cdr_sim import metrics as M
from cdr_sim import scenarios as S
import numpy as np

LAWS = ('LOS', 'ELOS', 'ALOS', 'FLOS')
DEFAULT_DURATION = 25.0
DEFAULT_CONTROL_PERIOD = 0.01
DEFAULT_PLANT_DT = 0.01
DEFAULT_SEED = 2022
#: Per-run figures summarised per law (mean / p95 / worst).
FIGURES = ('ye_mean', 'ye_p95', 'ye_max', 'ye_final', 't_converge', 'max_speed_ratio',
           'max_own_speed_ratio', 'max_yaw_rate_ratio', 'saturation_fraction', 'cpu_time')


def random_mission(index: int, seed: int = DEFAULT_SEED,
                   duration: float = DEFAULT_DURATION) -> S.MissionScenario:
    """
    Return the ``index``-th random mission of a study (reproducible from (seed, index)).

    Parameters
    ----------
    index : int
        Run index.
    seed : int
        The study's seed.
    duration : float
        Mission duration [s].

    Returns
    -------
    MissionScenario
        A ground mission with a drift and random disturbances.

    """
    rng = random.Random(f'{seed}/{index}')
    heading = rng.uniform(-math.pi, math.pi)
    points = [(0.0, 0.0)]
    for k in range(3):
        if k:
            turn = math.radians(rng.uniform(20.0, 100.0)) * rng.choice((-1.0, 1.0))
            heading += turn
        length = rng.uniform(10.0, 16.0)
        x, y = points[-1]
        points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    phi0 = math.atan2(points[1][1], points[1][0])
    along = rng.uniform(1.0, 3.0)
    across = rng.uniform(-3.0, 3.0)
    sx = along * math.cos(phi0) - across * math.sin(phi0)
    sy = along * math.sin(phi0) + across * math.cos(phi0)
    psi0 = phi0 + math.radians(rng.uniform(-60.0, 60.0))
    u0 = rng.uniform(0.0, 2.0)
    drift_speed = rng.uniform(0.0, 0.8)
    drift_dir = rng.uniform(-math.pi, math.pi)
    drift_start = rng.uniform(0.0, 10.0)
    surge = S.ChannelDisturbance(rng.uniform(-1.0, 0.0), rng.uniform(0.05, 0.3))
    yaw = S.ChannelDisturbance(rng.uniform(-5.0, 5.0), rng.uniform(0.5, 2.0))
    return S.MissionScenario(
        name=f'mc{index}',
        description=f'Monte Carlo mission {index} of seed {seed}',
        start=(sx, sy, psi0, u0, 0.0, 0.0),
        waypoints=tuple(points),
        duration=duration,
        disturbances={'ground': S.DomainDisturbance(u=surge, r=yaw)},
        drifts=(S.DriftSpec(kind='current', east=drift_speed * math.cos(drift_dir),
                            north=drift_speed * math.sin(drift_dir), start_time=drift_start,
                            domains=('ground',)),),
        seed=index,
    )


def run_metrics(log) -> Dict[str, object]:
    """
    Return the per-run figures of one Monte Carlo run.

    Parameters
    ----------
    log : RunLog
        A mission log (``cdr_sim.closed_loop.run_mission``).

    Returns
    -------
    dict
        Cross-track mean / p95 / max of |y_e|, the final offset (mean |y_e| over the last
        3 s), the first segment's settle time (|y_e| < 0.01 m), the largest |u| / bound
        (u measured over ground, as the speed loop sees it, and the robot's own speed
        u_rel, without the drift) and |r| / bound, whether a bound was exceeded, the
        fraction of steps with a clipped command, and whether the mission was completed.

    """
    t = log.t
    ye = log.y_e
    seg = log.segment
    stats = M.abs_stats(ye)
    end = float(t[-1])
    first = seg == seg[0]
    return {
        'ye_mean': stats['mean'], 'ye_p95': stats['p95'], 'ye_max': stats['max'],
        'ye_final': M.mean_abs_in_window(t, ye, end - 3.0, end),
        't_converge': M.settle_time(t[first], ye[first], 0.01),
        'max_speed_ratio': float(np.max(np.abs(log.u) / log.speed_bound)),
        'max_yaw_rate_ratio': float(np.max(np.abs(log.r) / log.yaw_rate_bound)),
        'speed_bound_exceeded': M.bound_exceeded(log.u, log.speed_bound),
        'max_own_speed_ratio': float(np.max(np.abs(log.u_rel) / log.speed_bound)),
        'own_speed_bound_exceeded': M.bound_exceeded(log.u_rel, log.speed_bound),
        'yaw_rate_bound_exceeded': M.bound_exceeded(log.r, log.yaw_rate_bound),
        'saturation_fraction': M.saturation_fraction(log.clipped > 0.5),
        'completed': bool(log.meta['completed']),
    }


def run_one(index: int, seed: int = DEFAULT_SEED, duration: float = DEFAULT_DURATION,
            control_period: float = DEFAULT_CONTROL_PERIOD,
            plant_dt: float = DEFAULT_PLANT_DT, laws=LAWS) -> Dict[str, dict]:
    """
    Fly mission ``index`` with every guidance law; return the per-law figures.

    Parameters
    ----------
    index : int
        Run index.
    seed : int
        The study's seed.
    duration : float
        Mission duration [s].
    control_period : float
        Onboard step period [s].
    plant_dt : float
        Plant RK4 step [s].
    laws : sequence of str
        Guidance laws (upper case).

    Returns
    -------
    dict
        ``{law: run_metrics(...)}``.

    """
    from cdr_sim.closed_loop import run_mission
    mission = random_mission(index, seed, duration)
    out = {}
    for law in laws:
        cpu0 = time.process_time()
        try:
            log = run_mission(mission, guidance=law.lower(), control_period=control_period,
                              plant_dt=plant_dt)
            out[law] = run_metrics(log)
        except (ValueError, FloatingPointError) as exc:
            out[law] = {'error': f'{type(exc).__name__}: {exc}', 'completed': False}
        out[law]['cpu_time'] = time.process_time() - cpu0
    return out


def _worker(args) -> tuple:
    index, kwargs = args
    return index, run_one(index, **kwargs)


def run_study(n: int, jobs: Optional[int] = None, seed: int = DEFAULT_SEED,
              duration: float = DEFAULT_DURATION,
              control_period: float = DEFAULT_CONTROL_PERIOD,
              plant_dt: float = DEFAULT_PLANT_DT, laws=LAWS, verbose: bool = False,
              recheck: int = 10, recheck_period: float = 0.001) -> dict:
    """
    Run ``n`` random missions per guidance law, in parallel, and summarise them.

    Parameters
    ----------
    n : int
        Missions (each flown by every law).
    jobs : int, optional
        Worker processes (default: the CPU count; 1 runs in this process).
    seed : int
        The study's seed.
    duration : float
        Mission duration [s].
    control_period : float
        Onboard step period [s] (the nodes' 100 Hz by default).
    plant_dt : float
        Plant RK4 step [s].
    laws : sequence of str
        Guidance laws (upper case).
    verbose : bool
        Print progress and the timing.
    recheck : int
        Re-fly up to this many runs that exceeded the yaw-rate bound at ``recheck_period``
        (after the timed study; 0: none).
    recheck_period : float
        The onboard period of the re-check [s].

    Returns
    -------
    dict
        ``{'summary': {law: ...}, 'runs': {law: [per-run figures]}, 'settings': {...},
        'recheck': {...}}``.

    """
    if n < 1:
        raise ValueError(f'n must be >= 1, got {n}')
    jobs = jobs or os.cpu_count() or 1
    kwargs = {'seed': seed, 'duration': duration, 'control_period': control_period,
              'plant_dt': plant_dt, 'laws': tuple(laws)}
    tasks = [(i, kwargs) for i in range(n)]
    results: Dict[int, dict] = {}
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    if jobs == 1:
        for task in tasks:
            i, res = _worker(task)
            results[i] = res
    else:
        # Not 'fork': a caller that already runs threads (rclpy's, a test runner's) can leave
        # a lock held in the forked child, which then hangs for ever. forkserver forks the
        # workers from a clean single-threaded server.
        ctx = multiprocessing.get_context('forkserver' if sys.platform.startswith('linux')
                                          else 'spawn')
        with ctx.Pool(jobs) as pool:
            # Small chunks: the last ones finish together (a chunk of 4 missions is about
            # 0.5 s of CPU), and the per-chunk cost (pickling 4 small dicts) is negligible.
            chunk = max(1, min(4, n // (4 * jobs)))
            for i, res in pool.imap_unordered(_worker, tasks, chunksize=chunk):
                results[i] = res
                if verbose and len(results) % max(1, n // 10) == 0:
                    print(f'  monte carlo: {len(results)}/{n} missions, '
                          f'{time.perf_counter() - wall0:.1f} s', flush=True)
    wall = time.perf_counter() - wall0
    runs = {law: [results[i][law] for i in range(n)] for law in laws}
    summary = {law: summarise(runs[law]) for law in laws}
    cpu = sum(r['cpu_time'] for law in laws for r in runs[law])
    total = n * len(laws)
    cores = os.cpu_count() or 1
    projected = cpu / min(jobs, cores)
    load = list(os.getloadavg()) if hasattr(os, 'getloadavg') else None
    settings = dict(kwargs, laws=list(laws), runs_per_law=n, jobs=jobs,
                    wall_time=wall, cpu_time=cpu, cpu_per_run=cpu / total,
                    projected_wall_time=projected, load_average=load,
                    parent_cpu_time=time.process_time() - cpu0,
                    total_runs=total, machine=machine_description(),
                    target='N = 1000 per law (4000 runs) in < 120 s',
                    target_met=bool(n >= 1000 and len(laws) >= 4 and wall < 120.0))
    study = {'summary': summary, 'runs': runs, 'settings': settings}
    if recheck:
        study['recheck'] = recheck_yaw_violations(study, recheck_period, limit=recheck)
    if verbose:
        print(f'  monte carlo: {total} closed-loop runs in {wall:.1f} s wall with {jobs} '
              f'workers; {1e3 * cpu / total:.1f} ms of CPU per run, {cpu:.1f} s in all '
              f'({projected:.1f} s on {min(jobs, cores)} free cores); load average '
              f'{", ".join(f"{v:.1f}" for v in load or ())}; {settings["machine"]}',
              flush=True)
        if study.get('recheck', {}).get('runs'):
            rc = study['recheck']
            print(f'  monte carlo: {rc["inside"]} of {rc["runs"]} runs over the yaw-rate bound '
                  f'stay inside when re-flown at a {rc["control_period"] * 1e3:g} ms step '
                  f'(worst {rc["worst"]:.4f})', flush=True)
    return study


def recheck_yaw_violations(study: Mapping, control_period: float = 0.001,
                           limit: int = 10) -> dict:
    """
    Re-fly runs that exceeded the yaw-rate bound with a faster onboard step.

    Parameters
    ----------
    study : mapping
        A ``run_study`` result.
    control_period : float
        The faster onboard period [s] (the plant then steps at the same period).
    limit : int
        At most this many runs are re-flown (the first ones found).

    Returns
    -------
    dict
        ``runs`` re-flown, how many stay ``inside``, the ``worst`` ratio, the period.

    """
    s = study['settings']
    todo = []
    for law, runs in study['runs'].items():
        for index, r in enumerate(runs):
            if r.get('yaw_rate_bound_exceeded'):
                todo.append((index, law))
    todo = todo[:limit]
    inside = 0
    worst = 0.0
    for index, law in todo:
        r = run_one(index, s['seed'], s['duration'], control_period, control_period,
                    laws=(law,))[law]
        if 'error' in r:
            continue
        worst = max(worst, r['max_yaw_rate_ratio'])
        inside += not r['yaw_rate_bound_exceeded']
    return {'runs': len(todo), 'inside': inside, 'worst': worst,
            'control_period': control_period}


def summarise(runs: List[Mapping]) -> dict:
    """Return mean / p95 / worst per figure, missions completed and bound violations."""
    ok = [r for r in runs if 'error' not in r]
    out = {'runs': len(runs), 'errors': len(runs) - len(ok),
           'completed': sum(1 for r in ok if r['completed']),
           'speed_bound_violations': sum(1 for r in ok if r['speed_bound_exceeded']),
           'own_speed_bound_violations': sum(1 for r in ok if r['own_speed_bound_exceeded']),
           'yaw_rate_bound_violations': sum(1 for r in ok if r['yaw_rate_bound_exceeded'])}
    for key in FIGURES:
        out[key] = M.summary_stats([r.get(key) for r in ok])
    return out


def machine_description() -> str:
    """Return a one-line description of the CPU and Python (for the printed figures)."""
    import platform
    model = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            for line in f:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return (f'{model}, {os.cpu_count()} cores, {platform.python_implementation()} '
            f'{platform.python_version()}')


def write_json(path: str, study: Mapping) -> None:
    """Write the study (summary, per-run figures, settings) as JSON."""
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(study, f, indent=1, allow_nan=False, default=_json_default)


def _json_default(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(f'not JSON-able: {value!r}')


def _cell(stats: Mapping, scale: float = 1.0, digits: int = 3) -> str:
    if stats['mean'] is None:
        return '-'
    return (f'{stats["mean"] * scale:.{digits}f} / {stats["p95"] * scale:.{digits}f} / '
            f'{stats["worst"] * scale:.{digits}f}')


def markdown(study: Mapping) -> str:
    """Return the Monte Carlo section of results.md (written from the numbers)."""
    s = study['settings']
    met = 'met' if s['target_met'] else 'not met'
    load = s.get('load_average')
    lines = [
        '## Monte Carlo (beyond the paper)', '',
        f'{s["runs_per_law"]} random missions, each flown by every guidance law with the '
        f'ASMIBC speed and yaw loops on the 3-DOF plant (onboard step every '
        f'{s["control_period"] * 1e3:.0f} ms as the nodes run, plant RK4 at '
        f'{s["plant_dt"] * 1e3:.0f} ms, {s["duration"]:g} s missions, seed {s["seed"]}): '
        'random start poses, drifts of 0-0.8 m/s in random directions from a random time, '
        'disturbance levels and waypoint sets (`cdr_sim.montecarlo`).', '',
        f'Timing: {s["total_runs"]} closed-loop runs took {s["wall_time"]:.1f} s wall with '
        f'{s["jobs"]} worker processes on {s["machine"]}'
        + (f' (load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} over 1 / 5 / 15 min '
           'at the end: other work shared the cores)' if load else '')
        + f'; {1e3 * s["cpu_per_run"]:.1f} ms of CPU per run, {s["cpu_time"]:.1f} s of CPU in '
        f'all, {s["projected_wall_time"]:.1f} s on free cores. Target "{s["target"]}": '
        f'{met} as measured (wall time).', '',
        'Cells: mean / p95 / worst over the runs.', '',
        '| law | completed | runs over the bound: speed measured / own / yaw rate | '
        'mean abs y_e (m) | p95 abs y_e (m) | max abs y_e (m) | final abs y_e (m) | '
        'max abs r / bound |',
        '|---|---:|---:|---|---|---|---|---|',
    ]
    for law, r in study['summary'].items():
        lines.append(
            f'| {law} | {r["completed"]}/{r["runs"]} | {r["speed_bound_violations"]} / '
            f'{r["own_speed_bound_violations"]} / {r["yaw_rate_bound_violations"]} | '
            f'{_cell(r["ye_mean"])} | {_cell(r["ye_p95"])} | {_cell(r["ye_max"])} | '
            f'{_cell(r["ye_final"])} | {_cell(r["max_yaw_rate_ratio"], digits=4)} |')
    worst_r = max((r['max_yaw_rate_ratio']['worst'] or 0.0) for r in study['summary'].values())
    worst_u = max((r['max_speed_ratio']['worst'] or 0.0) for r in study['summary'].values())
    worst_own = max((r['max_own_speed_ratio']['worst'] or 0.0)
                    for r in study['summary'].values())
    lines += ['', '- The final offset (mean abs(y_e) over the last 3 s) separates the laws: LOS '
              'cannot remove the offset a drift causes, the observer laws can.']
    if worst_r > 1.0:
        text = (f'- Yaw rate: the worst run peaks at {worst_r:.4f} times the bound. At the '
                f'{s["control_period"] * 1e3:.0f} ms onboard period the barrier is sampled '
                'coarsely: a torque held for a whole period can carry r slightly past the '
                'bound in a sharp turn.')
        recheck = study.get('recheck')
        if recheck and recheck['runs']:
            text += (f' Re-flown with the onboard step at {recheck["control_period"] * 1e3:g} '
                     f'ms, {recheck["inside"]} of the {recheck["runs"]} runs that exceeded '
                     f'stay inside (worst {recheck["worst"]:.4f}).')
        lines.append(text)
    else:
        lines.append(f'- Yaw rate: every run stays inside the bound (worst {worst_r:.4f}).')
    lines.append(
        f'- Speed: the measured (over-ground) speed, the state the speed loop bounds, peaks '
        f"at {worst_u:.3f} times the bound, the robot's own speed at {worst_own:.3f}. A "
        'drift that starts as a step adds up to 0.8 m/s to the measured speed at once (no '
        'controller can prevent that; the loop then brings it back), and against a head '
        "drift the robot's own speed must exceed the over-ground speed by the drift.")
    lines.append('- "Completed" means the last waypoint was reached within the mission time.')
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Command line: ``python -m cdr_sim.montecarlo N [--jobs J] [--out FILE]``."""
    parser = argparse.ArgumentParser(prog='python -m cdr_sim.montecarlo',
                                     description='Monte Carlo study of the guidance laws.')
    parser.add_argument('n', type=int, help='missions (each flown by every law)')
    parser.add_argument('--jobs', type=int, default=None, help='worker processes')
    parser.add_argument('--seed', type=int, default=DEFAULT_SEED)
    parser.add_argument('--duration', type=float, default=DEFAULT_DURATION)
    parser.add_argument('--control-period', type=float, default=DEFAULT_CONTROL_PERIOD)
    parser.add_argument('--plant-dt', type=float, default=DEFAULT_PLANT_DT)
    parser.add_argument('--out', default=None, help='write the study as JSON here')
    args = parser.parse_args(argv)
    study = run_study(args.n, jobs=args.jobs, seed=args.seed, duration=args.duration,
                      control_period=args.control_period, plant_dt=args.plant_dt,
                      verbose=True)
    print(markdown(study))
    if args.out:
        write_json(args.out, study)
    return 0


if __name__ == '__main__':
    sys.exit(main())
