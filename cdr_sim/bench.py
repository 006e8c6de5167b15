"""
Micro-benchmarks of the per-step code and of closed-loop runs (``python -m cdr_sim.bench``).

Prints the machine and, in microseconds of CPU time per call (best of several repeats of
``timeit`` with ``time.process_time``):

- each guidance law's ``update`` (LOS, ALOS, ELOS, FLOS) on a moving robot;
- each speed and yaw controller's ``update`` (ASMIBC, ASMIBC_NO_ADAPT, IBC, SMC, PID);
- the full onboard step (:class:`cdr_control.pipeline.OnboardPipeline`: waypoint bookkeeping
  + FLOS + speed ASMIBC + yaw ASMIBC);
- the plant step (``cdr_sim.dynamics.Plant.step``, RK4);

and simulated seconds per CPU second (and per wall second) of a closed-loop Case 1 (28 s at
1 kHz, RK4 plant, with the logging of :func:`cdr_sim.closed_loop.run_mission`) and of the
Monte Carlo settings (100 Hz onboard step). Targets (issue 4): the full onboard step under
5 us, closed-loop Case 1 at 150 simulated s per wall s or more. CPU time is the primary clock
because the cores of a shared machine make wall time count the waits for a core; on an idle
machine the two agree. No assertions: the figures are printed (and written as JSON with
``--json FILE``), with the load average.
"""

import argparse
import json
import math
import os
import platform
import sys
import time
import timeit
from typing import Callable, Dict

from cdr_control.control import make_speed_controller, make_yaw_controller
from cdr_control.guidance import GUIDANCE_LAWS, make_guidance
from cdr_control.pipeline import OnboardPipeline
from cdr_sim.closed_loop import run_mission
from cdr_sim.dynamics import ground_parameters, Plant
from cdr_sim.montecarlo import machine_description
from cdr_sim.scenarios import case1

CONTROLLERS = ('asmibc', 'asmibc_no_adapt', 'ibc', 'smc', 'pid')
TARGET_ONBOARD_US = 5.0
TARGET_SIM_RATE = 150.0


#: The clock of every figure: the CPU time of this process. On a machine whose cores are
#: shared with other work, wall time also counts the time spent waiting for a core; CPU time
#: does not (cache and SMT sharing still slow it down somewhat).
TIMER = time.process_time


def _best_us(fn: Callable[[], None], number: int, repeat: int) -> float:
    """Return the best per-call CPU time in microseconds over ``repeat`` runs of ``number``."""
    return min(timeit.repeat(fn, number=number, repeat=repeat, timer=TIMER)) / number * 1e6


class _Motion:
    """A robot state that advances along a slightly curved track (inputs that change)."""

    __slots__ = ('t', 'x', 'y', 'psi')

    def __init__(self) -> None:
        self.t = 0.0
        self.x = 2.0
        self.y = 1.0
        self.psi = 0.3

    def advance(self, dt: float = 0.001):
        self.t += dt
        self.psi = 0.785 + 0.2 * math.sin(0.5 * self.t)
        self.x += 2.0 * math.cos(self.psi) * dt
        self.y += 2.0 * math.sin(self.psi) * dt
        return self.x, self.y, self.psi


def bench_guidance(number: int, repeat: int) -> Dict[str, float]:
    """Return us per ``update`` of each guidance law (the motion update subtracted)."""
    out = {}
    waypoints = [(10.0 * k, 10.0 * k) for k in range(200)]
    motion = _Motion()
    base = _best_us(lambda: motion.advance(), number, repeat)
    for law in GUIDANCE_LAWS:
        g = make_guidance(law, waypoints)
        m = _Motion()

        def step(g=g, m=m):
            x, y, psi = m.advance()
            g.update(x, y, psi, 2.0, -0.3, 0.001)
        out[law.upper()] = max(0.0, _best_us(step, number, repeat) - base)
    return out


def bench_controllers(number: int, repeat: int) -> Dict[str, Dict[str, float]]:
    """Return us per ``update`` of each speed and yaw controller."""
    out = {'speed': {}, 'yaw': {}}
    for law in CONTROLLERS:
        sc = make_speed_controller(law)
        state = [0.0]

        def speed_step(sc=sc, state=state):
            state[0] += 0.001
            sc.update(1.9 + 0.05 * math.sin(state[0]), 2.0, 0.001)
        out['speed'][law.upper()] = _best_us(speed_step, number, repeat)
        yc = make_yaw_controller(law)

        def yaw_step(yc=yc, state=state):
            state[0] += 0.001
            s = math.sin(state[0])
            yc.update(0.7 + 0.1 * s, 0.3 * s, 0.785, 0.0, 0.001)
        out['yaw'][law.upper()] = _best_us(yaw_step, number, repeat)
    return out


def bench_onboard(number: int, repeat: int) -> float:
    """Return us per full onboard step (waypoints + FLOS + speed ASMIBC + yaw ASMIBC)."""
    pipe = OnboardPipeline.build([(10.0 * k, 10.0 * k) for k in range(200)], 'flos',
                                 'asmibc', 'asmibc')
    m = _Motion()
    base = _best_us(lambda: m.advance(), number, repeat)
    m2 = _Motion()

    def step():
        x, y, psi = m2.advance()
        pipe.step(x, y, psi, 2.0, -0.3, 0.2, 0.001)
    return max(0.0, _best_us(step, number, repeat) - base)


def bench_plant(number: int, repeat: int) -> float:
    """Return us per ``Plant.step`` (RK4, 1 ms, ground, no disturbance)."""
    plant = Plant(ground_parameters(), state=(0.0, 0.0, 0.0, 2.0, 0.0, 0.0))
    return _best_us(lambda: plant.step(3.0, 0.1, 0.001), number, repeat)


def bench_closed_loop(repeat: int = 3, duration: float = None) -> Dict[str, float]:
    """
    Return simulated s per CPU s (and per wall s) of closed-loop Case 1, 1 kHz and 100 Hz.

    Parameters
    ----------
    repeat : int
        Runs per setting (the fastest is kept).
    duration : float, optional
        Shorter runs than Case 1's 28 s (tests).

    Returns
    -------
    dict
        Simulated seconds per CPU second per setting, and per wall second (``*_wall``).

    """
    scenario = case1()
    if duration is not None:
        scenario = scenario.with_changes(duration=duration)
    out = {}
    for key, kwargs in (('case1_1khz', {}),
                        ('case1_1khz_log_10ms', {'log_period': 0.01}),
                        ('case1_100hz_control_1ms_plant', {'control_period': 0.01}),
                        ('case1_100hz_control_10ms_plant', {'control_period': 0.01,
                                                            'plant_dt': 0.01})):
        best = math.inf
        best_wall = math.inf
        for _ in range(repeat):
            c0 = TIMER()
            t0 = time.perf_counter()
            run_mission(scenario, 'flos', **kwargs)
            best_wall = min(best_wall, time.perf_counter() - t0)
            best = min(best, TIMER() - c0)
        out[key] = scenario.duration / best
        out[key + '_wall'] = scenario.duration / best_wall
    return out


def run(number: int = 20000, repeat: int = 5, loop_repeat: int = 3,
        loop_duration: float = None) -> dict:
    """
    Run every benchmark and return the figures.

    Parameters
    ----------
    number : int
        Calls per timing repeat of the per-step benchmarks.
    repeat : int
        Timing repeats (the best is kept).
    loop_repeat : int
        Closed-loop runs per setting.
    loop_duration : float, optional
        Duration of the closed-loop runs (default: Case 1's 28 s).

    Returns
    -------
    dict
        The figures (``report`` prints them).

    """
    return {
        'machine': machine_description(),
        'platform': platform.platform(),
        'guidance_us': bench_guidance(number, repeat),
        'controller_us': bench_controllers(number, repeat),
        'onboard_step_us': bench_onboard(number, repeat),
        'plant_step_us': bench_plant(number, repeat),
        'closed_loop_sim_s_per_wall_s': bench_closed_loop(loop_repeat, loop_duration),
        'timer': 'time.process_time (CPU time of the process)',
        'load_average': list(os.getloadavg()) if hasattr(os, 'getloadavg') else None,
        'targets': {'onboard_step_us': TARGET_ONBOARD_US,
                    'case1_sim_s_per_wall_s': TARGET_SIM_RATE},
    }


def report(fig: dict) -> str:
    """Return the figures as a printable table."""
    lines = [f'machine: {fig["machine"]}', f'platform: {fig["platform"]}']
    if fig.get('load_average'):
        lines.append('load average (1, 5, 15 min) at the end: '
                     + ', '.join(f'{v:.2f}' for v in fig['load_average'])
                     + ' (other processes share the cores; the figures are best-of)')
    lines += ['', 'per call (us of CPU time, best of repeats):']
    for law, us in fig['guidance_us'].items():
        lines.append(f'  guidance {law:16s} {us:7.2f}')
    for loop in ('speed', 'yaw'):
        for law, us in fig['controller_us'][loop].items():
            lines.append(f'  {loop:5s} controller {law:16s} {us:7.2f}')
    onboard = fig['onboard_step_us']
    lines.append(f'  full onboard step (FLOS + ASMIBC x2) {onboard:7.2f}   target < '
                 f'{TARGET_ONBOARD_US:g}: {"met" if onboard < TARGET_ONBOARD_US else "NOT met"}')
    lines.append(f'  plant step (RK4)         {fig["plant_step_us"]:7.2f}')
    lines.append('')
    lines.append('closed loop (simulated s per CPU s; *_wall: per wall s):')
    for key, rate in fig['closed_loop_sim_s_per_wall_s'].items():
        extra = ''
        if key in ('case1_1khz', 'case1_1khz_wall'):
            extra = (f'   target >= {TARGET_SIM_RATE:g}: '
                     f'{"met" if rate >= TARGET_SIM_RATE else "NOT met"}')
        lines.append(f'  {key:32s} {rate:8.1f}{extra}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Command line entry point (``python -m cdr_sim.bench``)."""
    parser = argparse.ArgumentParser(prog='python -m cdr_sim.bench',
                                     description='Per-step and closed-loop timing.')
    parser.add_argument('--number', type=int, default=20000, help='calls per repeat')
    parser.add_argument('--repeat', type=int, default=5, help='repeats (the best is kept)')
    parser.add_argument('--loop-repeat', type=int, default=3,
                        help='closed-loop runs per setting (the best is kept; more on a busy '
                        'machine)')
    parser.add_argument('--json', default=None, metavar='FILE', help='also write JSON here')
    args = parser.parse_args(argv)
    fig = run(args.number, args.repeat, args.loop_repeat)
    print(report(fig))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as f:
            json.dump(fig, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
