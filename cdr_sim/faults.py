# Copyright 2026 cdr_control maintainers. Apache-2.0.
r"""
Fault injection for the sim in the loop: relays, a clock jumper, process kill and restart.

A fault run is an ordinary ``cdr_sim.run_mission`` run (the same processes, recording and
report) with faults injected at given times of the mission and a fault report on top
(``faults.json`` in the run folder, a printed table)::

    python -m cdr_sim.faults run --scenario cross_domain --real-time-factor 1 \\
        --fault dropout@5+0.5 --fault kill:speed_controller@12+1 --fault clock_jump@20,jump=2
    python -m cdr_sim.faults suite short|full [--out DIR] [--exe-dir DIR]

Faults (``kind[:target]@start[+duration][,key=value...]``, times in sim seconds from the
mission start):

``dropout@T+D`` / ``delay@T+D,delay=S`` / ``reorder@T+D,window=N``
    On ``odom`` (the target; the only relayed topic): every odometry consumer (guidance, both
    controllers, the terrain manager) is remapped to ``faults/odom`` and a relay process
    (``python -m cdr_sim.faults relay``, node ``fault_relay``) sits between the publisher
    (plant or bridge) and them: it drops every message in the window, holds each for ``S``
    seconds (first in, first out), or releases them in bursts of ``N`` in a shuffled (seeded)
    order. The recorder still sees the publisher's own ``odom``: the truth.
``kill:NODE@T+D``
    SIGKILL to the node's process group, a new process ``D`` seconds later with the node's own
    command line (sim seconds; wall seconds for the ``plant`` and ``fake_fc``, whose death
    stops the sim clock). A restarted ``plant`` / ``fake_fc`` resumes from the last recorded
    pose and sim time (a resume scenario is written into the run folder); with ``--mavlink``
    the flight controller comes back disarmed and the run arms it again (``rearm=0``: not).
``clock_jump@T,jump=S``
    One ``/clock`` message ``S`` seconds away from the current sim time (forward for S > 0,
    backward for S < 0); the plant's next ``/clock`` jumps back.
``flap@T+D,period=P``
    ``terrain/request`` alternates ``water`` / ``ground`` every ``P`` seconds for ``D``
    seconds, then ``auto``: an operator (or a sensor) flapping on the shore line.

The report checks, per fault: commands neutral within the timeout (the controllers' stale
watchdog, or the plant's own command timeout when a controller is dead), the state back
inside its bounds once control is back, control and mission resumed; over the whole run: no
non-finite value on any recorded topic, every command within the actuator limits of the
domain in effect, no bound crossed outside the fault windows (after the bound-follower grace
after a domain switch), and the outcome. ``FaultRun`` is a subclass of
:class:`cdr_sim.run_mission.MissionRun`: the orchestrator's process management
(``ManagedProcess``, ``stop_processes``, the launcher, the run loop) is used as it is.
"""

import argparse
from dataclasses import dataclass, field
import heapq
import json
import math
import os
import random
import signal
import sys
import time
from typing import Any, Dict, List, Tuple

from cdr_sim import run_mission, run_report
import numpy as np
import yaml

PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RELAY_NODE = 'fault_relay'
RELAY_TOPIC = 'faults/odom'
#: The nodes that consume ``odom`` (remapped to the relay's output when a relay runs).
ODOM_CONSUMERS = ('guidance', 'speed_controller', 'yaw_rate_controller', 'terrain_manager')
#: Which controller publishes which command topic.
COMMAND_OF = {'speed_controller': 'cmd/thrust', 'yaw_rate_controller': 'cmd/torque'}
RELAY_KINDS = ('dropout', 'delay', 'reorder')
KINDS = RELAY_KINDS + ('kill', 'clock_jump', 'clock_glitch', 'flap')
#: Processes whose death stops the simulated clock (their restart delay is in wall seconds).
CLOCK_OWNERS = ('plant', 'fake_fc')
#: A bound counts as crossed when the state exceeds it by more than this fraction. With no
#: fault and no loop delay (cdr_sim.closed_loop at the nodes' 100 Hz, cross_domain and
#: water_current, seeds 1-3) the yaw rate rides up to 7 % over the 1.5 rad/s water bound in
#: the turns (alpha1 saturated at 0.96 of the bound, the soft-constraint fallback switching at
#: the bound): that chatter is the controllers' own (reported), every excess is still given
#: as a figure.
BOUND_TOLERANCE = 0.10
#: Extra time allowed for a timer callback on a loaded machine (2 cores shared) [s].
LOAD_SLACK = 0.3
#: After a fault's window, the state has this long to be back inside its bound [s].
RECOVERY_TIME = 2.0
#: Slack on the timing checks for the 10 ms odometry period and stamping [s].
TIMING_SLACK = 0.05


def node_defaults():
    """
    Return the timing defaults the checks rely on, read from the nodes' parameter tables.

    Returns
    -------
    dict
        ``input_timeout`` and ``watchdog_rate_hz`` of the controllers, the guidance's
        ``guidance_timeout``, the plant's ``command_timeout`` and ``step``.

    """
    from cdr_control.nodes import _controller, guidance_node
    from cdr_sim import plant_node
    ctrl = {s.name: s.default for s in _controller.common_specs('')}
    guid = {s.name: s.default for s in guidance_node.parameter_specs()}
    plant = {s.name: s.default for s in plant_node.parameter_specs()}
    return {'input_timeout': ctrl['input_timeout'], 'watchdog_rate_hz': ctrl['watchdog_rate_hz'],
            'guidance_timeout': guid['input_timeout'],
            'command_timeout': plant['command_timeout'], 'step': plant['step']}


# --------------------------------------------------------------------------------------------
# Fault descriptions


@dataclass(frozen=True)
class Fault:
    """
    One fault of a run (see the module docstring for the kinds).

    Parameters
    ----------
    kind : str
        One of ``KINDS``.
    start : float
        Sim seconds after the mission start.
    duration : float
        The window (relay faults, flap) or the downtime (kill) [s].
    target : str
        The relayed topic (``odom``) or the node killed.
    options : tuple of (str, float)
        ``delay``, ``window``, ``jump``, ``period``, ``rearm``.

    """

    kind: str
    start: float
    duration: float = 0.0
    target: str = ''
    options: Tuple[Tuple[str, float], ...] = field(default_factory=tuple)

    def __post_init__(self):
        """Check the fault."""
        if self.kind not in KINDS:
            raise ValueError(f'fault kind must be one of {", ".join(KINDS)} (got {self.kind!r})')
        for name, value in (('start', self.start), ('duration', self.duration)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f'fault {name} must be a finite number >= 0 (got {value!r})')
        if self.kind in RELAY_KINDS and self.target not in ('', 'odom'):
            raise ValueError(f'{self.kind}: only odom is relayed (got {self.target!r})')
        if self.kind == 'kill' and not self.target:
            raise ValueError('kill needs a node: kill:NODE@T+D')
        opts = dict(self.options)
        if self.kind == 'delay' and not opts.get('delay', 0.0) > 0.0:
            raise ValueError('delay needs delay=S > 0')
        if self.kind == 'reorder' and not opts.get('window', 5) >= 2:
            raise ValueError('reorder needs window=N >= 2')
        if self.kind in ('clock_jump', 'clock_glitch') and not (
                math.isfinite(opts.get('jump', 0.0)) and opts.get('jump', 0.0) != 0.0):
            raise ValueError('clock_jump needs jump=S != 0')
        if self.kind == 'flap' and not opts.get('period', 0.5) > 0.0:
            raise ValueError('flap needs period=P > 0')

    def option(self, name: str, default: float) -> float:
        """Return an option's value (``default`` when not given)."""
        return float(dict(self.options).get(name, default))

    @property
    def end(self) -> float:
        """Return the end of the fault's window (start + duration)."""
        return self.start + self.duration

    @property
    def label(self) -> str:
        """Return the fault as text, in the ``parse`` syntax."""
        text = self.kind + (f':{self.target}' if self.target else '') + f'@{self.start:g}'
        if self.duration:
            text += f'+{self.duration:g}'
        for name, value in self.options:
            text += f',{name}={value:g}'
        return text

    @classmethod
    def parse(cls, text: str) -> 'Fault':
        """
        Read ``kind[:target]@start[+duration][,key=value...]``.

        Parameters
        ----------
        text : str
            For instance ``dropout@5+0.5``, ``kill:speed_controller@8+1``,
            ``clock_jump@12,jump=-2``, ``delay@3+1,delay=0.1``.

        Returns
        -------
        Fault
            The fault (ValueError on bad syntax or values).

        """
        head, *opts = text.strip().split(',')
        if '@' not in head:
            raise ValueError(f'fault {text!r}: expected kind[:target]@start[+duration]')
        what, when = head.split('@', 1)
        kind, _, target = what.partition(':')
        start, _, duration = when.partition('+')
        options = []
        for opt in opts:
            name, sep, value = opt.partition('=')
            if not sep:
                raise ValueError(f'fault {text!r}: option {opt!r} must be key=value')
            options.append((name.strip(), float(value)))
        try:
            return cls(kind.strip(), float(start), float(duration) if duration else 0.0,
                       target.strip(), tuple(options))
        except ValueError as exc:
            raise ValueError(f'fault {text!r}: {exc}') from None

    def to_mapping(self) -> Dict[str, Any]:
        """Return the fault as a plain dict (JSON-able)."""
        return {'kind': self.kind, 'start': self.start, 'duration': self.duration,
                'target': self.target, 'options': dict(self.options), 'label': self.label}


# --------------------------------------------------------------------------------------------
# The relay (its own process)


class RelayCore:
    """
    The relay's decisions, free of ROS: drop, delay or reorder the messages of fault windows.

    ``push(t, data)`` takes a message received at sim time ``t`` (seconds of the mission,
    ``t0`` subtracted by the caller) and returns the messages to publish now, in order;
    ``due(t)`` returns the delayed messages whose time has come.

    Parameters
    ----------
    faults : list of Fault
        The relay faults (other kinds are ignored).
    seed : int
        Seed of the reorder shuffles.

    """

    def __init__(self, faults, seed: int = 0) -> None:
        self.faults = [f for f in faults if f.kind in RELAY_KINDS]
        self._rng = random.Random(seed)
        self._heap: List[Tuple[float, int, Any]] = []
        self._seq = 0
        self._last_release = -math.inf
        self._buffer: List[Any] = []
        self.stats: Dict[str, Any] = {'received': 0, 'forwarded': 0, 'dropped': 0, 'delayed': 0,
                                      'reordered': 0, 'windows': {}}

    def _active(self, t: float):
        for f in self.faults:
            if f.start <= t < f.end:
                return f
        return None

    def _mark(self, fault, t_abs: float) -> None:
        w = self.stats['windows'].setdefault(fault.label, {'first': t_abs, 'last': t_abs,
                                                           'count': 0})
        w['last'] = t_abs
        w['count'] += 1

    def push(self, t: float, t_abs: float, data: Any) -> List[Any]:
        """
        Take one message; return what to publish now.

        Parameters
        ----------
        t : float
            Mission time of the reception [s] (None before the mission: pass through).
        t_abs : float
            Sim time of the reception [s] (for the statistics).
        data : object
            The message (serialized bytes).

        Returns
        -------
        list
            Messages to publish now, in order.

        """
        self.stats['received'] += 1
        out = self.due(t if t is not None else -math.inf)
        fault = self._active(t) if t is not None else None
        if fault is None or fault.kind != 'reorder':
            out += self._flush_buffer()
        if fault is None:
            if self._heap:       # keep the order behind messages still held back
                self._hold(self._last_release, data)
            else:
                out.append(data)
        elif fault.kind == 'dropout':
            self.stats['dropped'] += 1
            self._mark(fault, t_abs)
        elif fault.kind == 'delay':
            self.stats['delayed'] += 1
            self._mark(fault, t_abs)
            self._hold(t + fault.option('delay', 0.1), data)
        else:
            self.stats['reordered'] += 1
            self._mark(fault, t_abs)
            self._buffer.append(data)
            if len(self._buffer) >= int(fault.option('window', 5)):
                out += self._flush_buffer(shuffle=True)
        self.stats['forwarded'] += len(out)
        return out

    def _hold(self, release: float, data: Any) -> None:
        release = max(release, self._last_release)
        self._last_release = release
        heapq.heappush(self._heap, (release, self._seq, data))
        self._seq += 1

    def _flush_buffer(self, shuffle: bool = False) -> List[Any]:
        out, self._buffer = self._buffer, []
        if shuffle:
            self._rng.shuffle(out)
        return out

    def due(self, t: float) -> List[Any]:
        """Return the held messages whose release time is <= t (in order)."""
        out = []
        while self._heap and self._heap[0][0] <= t:
            out.append(heapq.heappop(self._heap)[2])
        return out


def relay_main(argv=None) -> int:
    """Run the relay node (``python -m cdr_sim.faults relay ...``) until SIGINT / SIGTERM."""
    p = argparse.ArgumentParser(prog='python -m cdr_sim.faults relay')
    p.add_argument('--topic', default='odom')
    p.add_argument('--out-topic', default=RELAY_TOPIC)
    p.add_argument('--faults', default='[]', help='JSON list of fault labels')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--stats', default='', help='JSON file written at exit')
    args = p.parse_args(argv)
    faults = [Fault.parse(text) for text in json.loads(args.faults)]

    import rclpy
    from cdr_control.nodes import common
    from nav_msgs.msg import Odometry, Path
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(RELAY_NODE, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    core = RelayCore(faults, args.seed)
    state = {'t0': None}
    pub = node.create_publisher(Odometry, args.out_topic, common.SENSOR_PUB_QOS)

    def now():
        return node.get_clock().now().nanoseconds * 1e-9

    def on_mission(_msg):
        if state['t0'] is None:
            state['t0'] = now()
            core.stats['t0'] = state['t0']

    def rel(t):
        return None if state['t0'] is None else t - state['t0']

    def on_message(data):
        t = now()
        for item in core.push(rel(t), t, data):
            pub.publish(item)

    def on_timer():
        t = rel(now())
        if t is not None:
            for item in core.due(t):
                pub.publish(item)
                core.stats['forwarded'] += 1

    node.create_subscription(Odometry, args.topic, on_message,
                             QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    node.create_subscription(Path, 'waypoints', on_mission, common.LATCHED_QOS)
    node.create_timer(0.005, on_timer)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if args.stats:
            with open(args.stats, 'w', encoding='utf-8') as f:
                json.dump(core.stats, f, indent=2)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# --------------------------------------------------------------------------------------------
# The run


class FaultConfig:
    """
    A :class:`cdr_sim.run_mission.RunConfig` with the fault relay added and consumers remapped.

    Every attribute not defined here is the base configuration's.

    Parameters
    ----------
    base : cdr_sim.run_mission.RunConfig
        The run's configuration.
    faults : list of Fault
        The faults of the run.

    """

    def __init__(self, base, faults) -> None:
        self._base = base
        self.faults = list(faults)
        self.relayed = any(f.kind in RELAY_KINDS for f in self.faults)
        self.relay_stats = os.path.join(base.out, 'relay.json')

    def __getattr__(self, name):
        """Return the base configuration's attribute."""
        return getattr(self._base, name)

    def node_names(self):
        """Return the ROS nodes of the run (the relay included when there is one)."""
        names = list(self._base.node_names())
        return names + [RELAY_NODE] if self.relayed else names

    def commands(self):
        """Return the processes of the run: the base's, consumers remapped, and the relay."""
        out = []
        for name, argv in self._base.commands():
            if self.relayed and name in ODOM_CONSUMERS:
                argv = list(argv) + ['-r', f'odom:={RELAY_TOPIC}']
            out.append((name, argv))
        if self.relayed:
            labels = [f.label for f in self.faults if f.kind in RELAY_KINDS]
            out.append((RELAY_NODE, [sys.executable, '-m', 'cdr_sim.faults', 'relay',
                                     '--faults', json.dumps(labels), '--seed',
                                     str(self._base.seed), '--stats', self.relay_stats]))
        return out


def child_environment(run):
    """
    Return the environment of a process started by ``run`` (as its ``_start_nodes`` builds it).

    The smallest wrapper for a hook ``run_mission.MissionRun`` lacks (see the report): the
    environment of a restarted node, plus this package first on PYTHONPATH for the relay.
    """
    env = run.cfg.launcher.environment(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env['ROS_LOG_DIR'] = os.path.join(run.cfg.out, 'logs', 'ros')
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    if PACKAGE_ROOT not in paths:
        env['PYTHONPATH'] = os.pathsep.join(paths + [PACKAGE_ROOT])
    return env


class FaultRun(run_mission.MissionRun):
    """
    A mission run with faults injected (see the module docstring).

    Parameters
    ----------
    config : FaultConfig
        The run (a RunConfig wrapped with its faults).
    stream : file
        Where the progress display goes.

    """

    def __init__(self, config, stream=None) -> None:
        super().__init__(config, stream)
        self.faults = list(config.faults)
        self.events: List[Dict[str, Any]] = []
        # Actions due at a mission time (sim clock) and at a wall time (time.monotonic()).
        self._actions: Dict[str, List[Tuple[float, int, str, Any]]] = {'sim': [], 'wall': []}
        self._seq = 0
        self._dead: Dict[str, Any] = {}
        self._restarts = 0
        self._injecting = False
        self._clock_pub = None
        self._request_pub = None
        self.last_odom = None
        for f in self.faults:
            if f.kind == 'kill':
                self._schedule(f.start, 'kill', f)
            elif f.kind in ('clock_jump', 'clock_glitch'):
                self._schedule(f.start, 'jump', f)
            elif f.kind == 'flap':
                period = f.option('period', 0.5)
                n = max(1, int(math.floor(f.duration / period + 1e-9)))
                for k in range(n):
                    self._schedule(f.start + k * period, 'request', 'water' if k % 2 == 0
                                   else 'ground')
                self._schedule(f.start + n * period, 'request', 'auto')

    def _schedule(self, t: float, what: str, payload: Any, wall: bool = False) -> None:
        heapq.heappush(self._actions['wall' if wall else 'sim'], (t, self._seq, what, payload))
        self._seq += 1

    # -- hooks into MissionRun ---------------------------------------------------------------

    def _on_message(self, topic, msg, t):
        super()._on_message(topic, msg, t)
        if topic == 'odom':
            self.last_odom = (t, msg)

    def _spin(self, timeout=0.05):
        super()._spin(timeout)
        if self.t_start is not None and not self._injecting:
            self._injecting = True
            try:
                self._inject()
            finally:
                self._injecting = False

    # -- injection ---------------------------------------------------------------------------

    def _rel(self) -> float:
        return self._now() - self.t_start

    def _event(self, what: str, text: str, **extra) -> None:
        rec = {'t': self._rel(), 'sim_time': self._now(), 'wall': time.monotonic(),
               'what': what, 'text': text}
        rec.update(extra)
        self.events.append(rec)
        self.progress.show('fault: {} at t={:.2f} s ({})'.format(what, rec['t'], text),
                           force=True)

    def _inject(self) -> None:
        for clock, queue in self._actions.items():
            while queue:
                now = time.monotonic() if clock == 'wall' else self._rel()
                t, _, what, payload = queue[0]
                if now < t:
                    break
                heapq.heappop(queue)
                getattr(self, '_do_' + what)(payload)

    def _do_kill(self, fault) -> None:
        name = fault.target or 'plant'
        proc = next((p for p in self.procs if p.name == name), None)
        if proc is None:
            raise run_mission.RunError(f'fault {fault.label}: no process named {name!r}')
        proc.signal_group(signal.SIGKILL)
        try:
            proc.proc.wait(timeout=5.0)
        except Exception:  # noqa: B902 - reported by the group check below
            pass
        proc.poll()
        proc.close_log()
        self.procs.remove(proc)
        self._dead[name] = proc
        self._event('kill', f'SIGKILL to {name}', node=name, fault=fault.label)
        if fault.kind == 'clock_jump':
            self._do_restart(fault)
        elif name in CLOCK_OWNERS:
            self._schedule(time.monotonic() + fault.duration, 'restart', fault, wall=True)
        else:
            self._schedule(fault.end, 'restart', fault)

    def _resume_scenario(self, index: int) -> str:
        """Write the scenario with the start at the last recorded pose; return its path."""
        with open(self.cfg.scenario_path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
        if self.last_odom is not None:
            msg = self.last_odom[1]
            p = msg.pose.pose.position
            q = msg.pose.pose.orientation
            yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
            tw = msg.twist.twist
            data['start'] = [float(p.x), float(p.y), float(yaw), float(tw.linear.x),
                             float(tw.linear.y), float(tw.angular.z)]
        path = os.path.join(self.cfg.out, f'resume{index}.yaml')
        with open(path, 'w', encoding='utf-8') as f:
            yaml.safe_dump(data, f, sort_keys=False)
        return path

    def _do_restart(self, fault) -> None:
        name = fault.target or 'plant'
        self._restarts += 1
        argv = dict(self.cfg.commands())[name]
        extra = []
        t_resume = None
        if name == 'plant':
            t_resume = self._now()
            if self.last_odom is not None:
                st = self.last_odom[1].header.stamp
                t_resume = max(t_resume, st.sec + st.nanosec * 1e-9)
            t_resume += 0.02
            if fault.kind == 'clock_jump':
                t_resume = max(0.0, t_resume + fault.option('jump', 1.0))
            extra = ['-p', f'start_time:={t_resume!r}', '-p',
                     f'scenario:={self._resume_scenario(self._restarts)}', '-p',
                     f'real_time_factor:={float(self.cfg.real_time_factor)!r}']
        elif name == 'fake_fc':
            extra = ['--scenario', self._resume_scenario(self._restarts)]
        log = os.path.join(self.cfg.out, 'logs', f'{name}.restart{self._restarts}.log')
        proc = run_mission.ManagedProcess(name, list(argv) + extra, log, child_environment(self))
        self.procs.append(proc)
        self._dead.pop(name, None)
        self._event('restart', f'{name} started again (log {os.path.basename(log)})', node=name,
                    fault=fault.label, t_resume=t_resume if name == 'plant' else None)
        if name == 'fake_fc' and fault.option('rearm', 1.0):
            self._schedule(time.monotonic() + 3.0, 'rearm', fault, wall=True)

    def _do_rearm(self, fault) -> None:
        ok = self._arm(timeout=30.0)
        self._event('rearm', 'armed again' if ok else 'not armed', fault=fault.label)

    def _do_jump(self, fault) -> None:
        if fault.kind == 'clock_jump':
            # A lasting jump: the clock's source (the plant) starts again from the current
            # state with its clock moved by the jump (forward or backward).
            self._event('clock_jump', f'the plant restarts with /clock moved by '
                        f'{fault.option("jump", 1.0):+g} s', fault=fault.label)
            self._do_kill(fault)
            return
        from rosgraph_msgs.msg import Clock
        if self._clock_pub is None:
            self._clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        jump = fault.option('jump', 1.0)
        target = max(0.0, self._now() + jump)
        msg = Clock()
        ns = int(round(target * 1e9))
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
        before = self._now()
        self._clock_pub.publish(msg)
        self._event('clock_glitch', f'/clock {before:.3f} -> {target:.3f} s',
                    fault=fault.label, sim_time=before, target=target)

    def _do_request(self, value) -> None:
        from std_msgs.msg import String
        if self._request_pub is None:
            self._request_pub = self.node.create_publisher(String, 'terrain/request', 10)
        self._request_pub.publish(String(data=value))
        self._event('request', f'terrain/request {value}')

    # -- the run -----------------------------------------------------------------------------

    def run(self):
        """Run the mission with its faults, then the fault report; return the exit code."""
        try:
            code = super().run()
        finally:
            for proc in self._dead.values():
                proc.close_log()
        report = fault_report(self.cfg.out, self.faults, self.events)
        report['exit_code'] = code
        with open(os.path.join(self.cfg.out, 'faults.json'), 'w', encoding='utf-8') as f:
            json.dump(report, f, indent=2)
            f.write('\n')
        self.stream.write(report_table(report) + '\n')
        self.stream.flush()
        self.report = report
        return code


# --------------------------------------------------------------------------------------------
# The report


def _stamps(table):
    return np.asarray(table.get('stamp', np.empty(0)), dtype=float)


def _mode_at(mode_t, mode_v, t, initial):
    return run_report.step_lookup(mode_t, mode_v, t, initial).astype(str)


def _check(ok, value=None, limit=None, text=''):
    """Return one check as a dict: ``ok``, ``value``, ``limit`` (JSON numbers) and ``text``."""
    return {'ok': bool(ok), 'value': _num(value), 'limit': _num(limit), 'text': text}


#: The public name of the check record (used by ``cdr_sim.soak``).
check_result = _check


def _num(v):
    if v is None or isinstance(v, (bool, str)):
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return v
    return f if math.isfinite(f) else None


def nonfinite_counts(run_dir):
    """Return ``{csv file: count}`` of non-finite numbers in the recorded numeric columns."""
    out = {}
    csv_dir = os.path.join(run_dir, 'csv')
    if not os.path.isdir(csv_dir):
        return out
    for name in sorted(os.listdir(csv_dir)):
        if not name.endswith('.csv') or name == 'diagnostics.csv':
            continue
        table = run_report.read_csv(os.path.join(csv_dir, name))
        bad = 0
        for col, values in table.items():
            if col == 'stamp' or values.dtype.kind != 'f':
                continue
            bad += int(np.count_nonzero(~np.isfinite(values)))
        out[name] = bad
    # Text cells that spell a non-finite number (nan, inf) count too; empty cells do not.
    diag = os.path.join(csv_dir, 'diagnostics.csv')
    if os.path.isfile(diag):
        table = run_report.read_csv(diag)
        values = [str(v).strip().lower() for v in table.get('value', [])]
        keys = list(table.get('key', []))
        # Ages of inputs never received are inf and a battery not yet reported is nan: the
        # nodes' way of saying "unknown"; any other non-finite key value counts.
        out['diagnostics.csv'] = sum(
            1 for k, v in zip(keys, values)
            if v in ('nan', '-nan', 'inf', '-inf') and not str(k).endswith('_age')
            and not str(k).startswith('battery_'))
    return out


def _diag_series(diag, name, key):
    """Return (t, values) of one key of one status in the diagnostics table."""
    if not diag:
        return np.empty(0), np.empty(0)
    names = np.asarray(diag.get('name', []), dtype=str)
    keys = np.asarray(diag.get('key', []), dtype=str)
    mask = (names == name) & (keys == key)
    t = np.asarray(diag['t'], dtype=float)[mask]
    vals = []
    for v in np.asarray(diag['value'], dtype=str)[mask]:
        try:
            vals.append(float(v))
        except ValueError:
            vals.append(math.nan)
    return t, np.asarray(vals, dtype=float)


class RunRecording:
    """
    The recorded data of a run folder, with the helpers the checks share.

    Parameters
    ----------
    run_dir : str
        A run folder of ``cdr_sim.run_mission`` (``run.json``, ``csv/``).

    """

    def __init__(self, run_dir):
        self.data = run_report.RunData(run_dir)
        d = self.data
        self.t0 = d.t_start
        self.odom = d.odom
        self.thrust = d.thrust
        self.torque = d.torque
        self.mode_t = d.mode.get('t', np.empty(0))
        self.mode_v = d.mode.get('data', np.empty(0, dtype=str))
        self.diag = run_report.read_csv(os.path.join(run_dir, 'csv', 'diagnostics.csv'))
        self.limits = d.limits
        self.initial = d.initial_domain
        self.switches = [s[0] for s in run_report.transitions(self.mode_t, self.mode_v,
                                                              self.initial)]

    def limit(self, mode, key):
        value = self.limits.get(mode, {}).get(key)
        return math.inf if value is None else float(value)

    def bound_excess(self, grace):
        """
        Return the bound figures per odometry sample.

        Returns
        -------
        tuple of numpy.ndarray
            ``t``, the speed and the yaw-rate excess relative to the bound of the domain in
            effect (``|x| / bound - 1``: > 0 over the bound), and ``keep`` (False within
            ``grace`` seconds after a domain switch).

        """
        t = np.asarray(self.odom.get('t', np.empty(0)), dtype=float)
        if not t.size:
            return t, t, t, np.ones(0, dtype=bool)
        mode = _mode_at(self.mode_t, self.mode_v, t, self.initial)
        ub = np.array([self.limit(m, 'speed_bound') for m in mode])
        rb = np.array([self.limit(m, 'yaw_rate_bound') for m in mode])
        su = np.abs(self.odom['u']) / ub - 1.0
        sr = np.abs(self.odom['r']) / rb - 1.0
        keep = np.ones(t.shape, dtype=bool)
        for ts in self.switches:
            keep &= ~((t >= ts) & (t < ts + grace))
        return t, su, sr, keep


def fault_report(run_dir, faults, events, grace=run_report.DEFAULT_GRACE):
    """
    Check a fault run's recording; return the report (the content of ``faults.json``).

    Parameters
    ----------
    run_dir : str
        The run folder (``run.json``, ``csv/``, ``summary.json``, ``relay.json``).
    faults : list of Fault
        The faults injected.
    events : list of dict
        What the run did and when (``FaultRun.events``).
    grace : float
        Seconds after a domain switch during which the bound follower may still be above the
        state (left out of the bound check, as in the run report).

    Returns
    -------
    dict
        ``faults`` (per fault: checks and figures), ``checks`` (over the whole run), ``ok``.

    """
    defaults = node_defaults()
    info_path = os.path.join(run_dir, 'run.json')
    if not os.path.isfile(info_path):
        return {'ok': False, 'faults': [], 'checks': {'run': _check(
            False, text='no run.json: the run did not start')}, 'events': events}
    run = RunRecording(run_dir)
    summary = {}
    spath = os.path.join(run_dir, 'summary.json')
    if os.path.isfile(spath):
        with open(spath, encoding='utf-8') as f:
            summary = json.load(f)
    relay = {}
    rpath = os.path.join(run_dir, 'relay.json')
    if os.path.isfile(rpath):
        with open(rpath, encoding='utf-8') as f:
            relay = json.load(f)
    t0 = run.t0
    t, su, sr, keep = run.bound_excess(grace)
    windows = []
    per_fault = []
    for fault in faults:
        res = _fault_checks(run, fault, events, relay, defaults, t, su, sr, keep)
        windows.append((t0 + res['window'][0], t0 + res['window'][1]))
        per_fault.append(res)
    # Back inside after each fault: RECOVERY_TIME after its window, for one second (the
    # other faults' windows and the grace after a domain switch left out).
    busy = [np.zeros(t.shape, dtype=bool) for _ in windows]
    for i, (a, b) in enumerate(windows):
        busy[i] = (t >= a) & (t <= b)
    for i, res in enumerate(per_fault):
        others = np.zeros(t.shape, dtype=bool)
        for j, m in enumerate(busy):
            if j != i:
                others |= m
        b = windows[i][1]
        tail = (t > b) & (t <= b + 1.0) & keep & ~others
        for key, series in (('speed', su), ('yaw_rate', sr)):
            s = series[tail] if series.size else series
            worst = float(np.max(s)) if s.size else None
            res['checks'][f'{key}_back_inside'] = _check(
                s.size == 0 or worst <= BOUND_TOLERANCE, worst, BOUND_TOLERANCE,
                f'{key} within its bound {RECOVERY_TIME:g}-{RECOVERY_TIME + 1:g} s after the '
                f'fault window (worst {_fmt_pct(worst)} of the bound over it; {int(s.size)} '
                'samples)')
    # Start-up: the plant runs from the mission start, the controllers command once their
    # watchdog has seen every input fresh (reported, left out of the run's bound check).
    first = []
    for tab, col in ((run.thrust, 'fx'), (run.torque, 'tz')):
        tc = np.asarray(tab.get('t', np.empty(0)), dtype=float)
        active = np.asarray(tab.get(col, np.empty(0)), dtype=float) != 0.0
        if np.any(active):
            first.append(float(tc[active][0]))
    startup_end = (max(first) if len(first) == 2 else t0) + RECOVERY_TIME
    startup = (t >= t0) & (t <= startup_end)
    outside = keep & ~startup
    for a, b in windows:
        outside &= ~((t >= a) & (t <= b))
    checks = {}
    nonfinite = nonfinite_counts(run_dir)
    checks['no_nonfinite'] = _check(sum(nonfinite.values()) == 0, sum(nonfinite.values()), 0,
                                    ', '.join(f'{k}: {v}' for k, v in nonfinite.items() if v))
    checks.update(limit_checks(run, grace, windows))
    for key, series in (('speed_bound', su), ('yaw_rate_bound', sr)):
        s = series[outside] if series.size else series
        worst = float(np.max(s)) if s.size else -math.inf
        n_over = int(np.count_nonzero(s > 0.0)) if s.size else 0
        n_beyond = int(np.count_nonzero(s > BOUND_TOLERANCE)) if s.size else 0
        checks[key] = _check(n_beyond == 0, worst, BOUND_TOLERANCE,
                             f'{n_beyond} of {int(s.size)} samples more than '
                             f'{BOUND_TOLERANCE:.0%} over the bound outside the fault windows '
                             f'and the {grace:g} s grace ({n_over} over it at all, worst '
                             f'{worst:+.1%})')
    outcome = run.data.info.get('outcome')
    checks['outcome'] = _check(outcome == 'completed', outcome, 'completed',
                               run.data.info.get('message') or '')
    startup_figures = {
        'control_from': (max(first) - t0) if len(first) == 2 else None,
        'speed_worst_excess': float(np.max(su[startup])) if np.any(startup) else None,
        'yaw_rate_worst_excess': float(np.max(sr[startup])) if np.any(startup) else None}
    report = {
        'startup': {k: _num(v) for k, v in startup_figures.items()},
        'run_dir': run_dir, 'outcome': outcome, 'mission_completed': outcome == 'completed',
        'mission_time': summary.get('mission_time'), 'faults': per_fault, 'checks': checks,
        'events': events, 'relay': relay, 'nonfinite': nonfinite,
        'timing': defaults, 'grace': grace,
    }
    report['ok'] = all(c['ok'] for c in checks.values()) and all(
        c['ok'] for f in per_fault for c in f['checks'].values())
    return report


def limit_checks(run, grace, windows=()):
    """
    Return the actuator-limit checks of a recording (``thrust_limit``, ``torque_limit``).

    Parameters
    ----------
    run : RunRecording
        The recording.
    grace : float
        Seconds after a domain switch during which the larger of the two domains' limits
        applies (the new limit is set on the controller with the other domain parameters).
    windows : sequence of (float, float)
        Sim-time windows (faults) where the same holds: a restarted controller commands with
        the initial domain's limit until the terrain manager sets the current one.

    Returns
    -------
    dict
        Check name -> ``{'ok', 'value', 'limit', 'text'}``.

    """
    out = {}
    for name, table, col, key in (('thrust', run.thrust, 'fx', 'max_thrust'),
                                  ('torque', run.torque, 'tz', 'max_torque')):
        tc = np.asarray(table.get('t', np.empty(0)), dtype=float)
        vals = np.abs(np.asarray(table.get(col, np.empty(0)), dtype=float))
        overall = max(run.limit(d, key) for d in run_report.DOMAINS)
        if not tc.size:
            out[f'{name}_limit'] = _check(False, None, overall, f'no {name} command recorded')
            continue
        mode = _mode_at(run.mode_t, run.mode_v, tc, run.initial)
        lim = np.array([run.limit(m, key) for m in mode])
        settled = np.ones(tc.shape, dtype=bool)
        for ts in run.switches:
            # The limit is set on the controller with the other domain parameters.
            settled &= ~((tc >= ts) & (tc < ts + grace))
        for a, b in windows:
            settled &= ~((tc >= a) & (tc <= b))
        lim = np.where(settled, lim, overall)
        excess = vals - lim
        worst = float(np.max(excess))
        out[f'{name}_limit'] = _check(worst <= 1e-9, float(np.max(vals)), overall,
                                      f'max |{col}| {float(np.max(vals)):.3f}; worst excess '
                                      f'over the limit of the domain in effect {worst:+.3g}')
    return out


def _first_after(times, t):
    idx = np.nonzero(times >= t)[0]
    return float(times[idx[0]]) if idx.size else None


def _fault_checks(run, fault, events, relay, defaults, t, su, sr, keep):
    """Return the checks and figures of one fault (times from the mission start)."""
    t0 = run.t0
    start, end = fault.start, fault.end
    checks: Dict[str, Any] = {}
    figures: Dict[str, Any] = {}
    mine = [e for e in events if e.get('fault') == fault.label]
    input_timeout = defaults['input_timeout']
    watchdog = 1.0 / defaults['watchdog_rate_hz']
    # The watchdog marks an input fresh at the tick that sees it (up to one period after the
    # message) and declares it stale at the first tick past input_timeout: two periods.
    neutral_limit = input_timeout + 2.0 * watchdog + TIMING_SLACK
    cmd = {'cmd/thrust': (run.thrust, 'fx'), 'cmd/torque': (run.torque, 'tz')}

    if fault.kind in RELAY_KINDS:
        win = relay.get('windows', {}).get(fault.label)
        checks['injected'] = _check(win is not None and win['count'] > 0,
                                    win['count'] if win else 0, None,
                                    'messages affected by the relay')
        if win is not None:
            a, b = win['first'], win['last']
            start, end = a - t0, b - t0
            figures['first'] = start
            figures['last'] = end
    if fault.kind == 'dropout' and 'injected' in checks and checks['injected']['ok']:
        a, b = t0 + start, t0 + end
        for topic, (table, col) in cmd.items():
            st = _stamps(table)
            vals = np.asarray(table.get(col, np.empty(0)), dtype=float)
            # No odometry, no step of the law: nothing but zeros is commanded after the last
            # odometry before the dropout, so the actuator side (the plant's or the bridge's
            # command_timeout) goes neutral at once; the controller's own watchdog adds zero
            # commands once the input is stale.
            after = (st >= a + 0.005) & (st <= b)
            nonzero = int(np.count_nonzero(vals[after] != 0.0))
            checks[f'{topic}_nothing_but_zero'] = _check(
                nonzero == 0, nonzero, 0, f'{nonzero} non-zero {topic} commands stamped in '
                f'the dropout ({int(np.count_nonzero(after))} commands in all)')
            if fault.duration > neutral_limit:
                zero_t = st[after & (vals == 0.0)]
                t_neutral = float(zero_t[0]) - a if zero_t.size else None
                figures[f'{topic}_watchdog_zero_after'] = t_neutral
                limit = neutral_limit + LOAD_SLACK
                checks[f'{topic}_watchdog'] = _check(
                    t_neutral is not None and t_neutral <= limit, t_neutral, limit,
                    f'first zero command of the stale watchdog {_fmt_s(t_neutral)} after the '
                    f'last odometry (input_timeout {input_timeout:g} s + two watchdog '
                    f'periods; limit {limit:.2f} s with {LOAD_SLACK:g} s for a loaded machine)')
    if fault.kind == 'kill':
        kill = next((e for e in mine if e['what'] == 'kill'), None)
        restart = next((e for e in mine if e['what'] == 'restart'), None)
        checks['killed_and_restarted'] = _check(kill is not None and restart is not None,
                                                text='SIGKILL sent and a new process started')
        if kill is not None:
            start = kill['t']
        if restart is not None:
            end = restart['t']
        topic = COMMAND_OF.get(fault.target)
        if topic is not None and kill is not None:
            table, col = cmd[topic]
            tt = np.asarray(table.get('t', np.empty(0)), dtype=float)
            st = _stamps(table)
            # Control back: the first non-zero command after the kill (the watchdog's zeros
            # of the new process come first).
            vals = np.asarray(table.get(col, np.empty(0)), dtype=float)
            back = _first_after(st[vals != 0.0], kill['sim_time'] + 0.05)
            gap = None if back is None else back - kill['sim_time']
            figures['command_gap'] = gap
            # Received after the kill and before the new process existed, and stamped after
            # the kill: a message the dead process published before it died and DDS delivered
            # late (a loaded machine) is not a message from the dead process.
            during = int(np.count_nonzero((tt > kill['sim_time'] + 0.1) &
                                          (tt < (restart['sim_time'] if restart else np.inf)) &
                                          (st > kill['sim_time'] + 1e-6)))
            checks['silent_while_dead'] = _check(during == 0, during, 0,
                                                 f'{topic} messages from the dead process')
            # The plant treats a command older than command_timeout as zero: its count of
            # steps run with a zeroed (stale) command grows over the gap.
            # What the plant applied while the controller process did not exist (from the
            # kill to the start of the new process): its diagnostics (1 Hz) carry the applied
            # wrench, and its count of steps run with a stale (zeroed) command must grow by
            # that time less the command_timeout.
            applied_key = 'applied_thrust' if topic == 'cmd/thrust' else 'applied_torque'
            dt, applied = _diag_series(run.diag, 'plant', applied_key)
            until = restart['sim_time'] if restart else kill['sim_time']
            span = (dt > kill['sim_time'] + defaults['command_timeout'] + TIMING_SLACK) & \
                (dt < until - TIMING_SLACK)
            moving = int(np.count_nonzero(applied[span] != 0.0))
            sdt, steps = _diag_series(run.diag, 'plant', 'stale_steps')
            before = steps[sdt <= kill['sim_time']]
            after = steps[sdt >= until]
            grew = float(after[0] - before[-1]) * defaults['step'] \
                if before.size and after.size else None
            expect = 0.9 * (until - kill['sim_time'] - defaults['command_timeout']) - \
                TIMING_SLACK
            figures['plant_zeroed_seconds'] = grew
            checks['plant_neutral'] = _check(
                moving == 0 and grew is not None and grew >= expect, grew, expect,
                f'the plant zeroed the stale command for {_fmt_s(grew)} '
                f'({until - kill["sim_time"]:.2f} s without the process, command_timeout '
                f'{defaults["command_timeout"]:g} s); '
                f'{moving} of {int(np.count_nonzero(span))} of its samples in between with a '
                f'non-zero {applied_key}')
            checks['commands_back'] = _check(gap is not None, gap, None,
                                             'the restarted controller commands again')
            if back is not None:
                end = max(end, back - t0)
        if fault.target in CLOCK_OWNERS and kill is not None:
            ost = _stamps(run.odom)
            back = ost[ost > kill['sim_time'] + 0.01]
            checks['odometry_back'] = _check(back.size > 10, int(back.size), 10,
                                             'odometry samples after the restart')
            if back.size:
                i_last = np.nonzero(ost <= kill['sim_time'] + 0.01)[0]
                i_next = np.nonzero(ost > kill['sim_time'] + 0.01)[0]
                if i_last.size and i_next.size:
                    a, b = i_last[-1], i_next[0]
                    jump = math.hypot(run.odom['x'][b] - run.odom['x'][a],
                                      run.odom['y'][b] - run.odom['y'][a])
                    step = float(ost[b] - ost[a])
                    # The first messages of the new process may be missed while it is being
                    # discovered: allow for the distance covered at the fastest bound meanwhile.
                    allowed = 0.2 + max(run.limit(d, 'speed_bound')
                                        for d in run_report.DOMAINS) * max(step, 0.0)
                    figures['resume_position_jump'] = jump
                    figures['stamp_step'] = step
                    checks['resumed_in_place'] = _check(
                        jump <= allowed, jump, allowed,
                        f'{jump:.2f} m between the last pose before and the first after the '
                        f'restart, {step:.2f} s of sim time apart')

    jump = fault.option('jump', 1.0)
    if fault.kind == 'clock_glitch':
        ev = next((e for e in mine if e['what'] == 'clock_glitch'), None)
        checks['injected'] = _check(ev is not None, text='/clock message sent')
        if ev is not None:
            start = ev['t']
            end = start + abs(jump)
            for topic, (table, col) in cmd.items():
                st = _stamps(table)
                vals = np.asarray(table.get(col, np.empty(0)), dtype=float)
                # Commands caused by odometry after the glitch (stamps are the plant's clock).
                later = st[(st > ev['sim_time']) & (st < ev['sim_time'] + abs(jump) + 10.0)
                           & (vals != 0.0)]
                gaps = np.diff(np.concatenate(([ev['sim_time']], later))) if later.size \
                    else np.empty(0)
                gap = float(np.max(gaps)) if gaps.size else None
                figures[f'{topic}_longest_gap'] = gap
                limit = abs(jump) + 2.0
                checks[f'{topic}_resumed'] = _check(
                    gap is not None and gap <= limit, gap, limit,
                    f'longest pause of the (non-zero) {topic} stream after the glitch '
                    f'{_fmt_s(gap)}')
    if fault.kind == 'clock_jump':
        kill = next((e for e in mine if e['what'] == 'kill'), None)
        restart = next((e for e in mine if e['what'] == 'restart'), None)
        ok = kill is not None and restart is not None and restart.get('t_resume') is not None
        checks['injected'] = _check(ok, text='the plant restarted with its clock moved')
        if ok:
            t_new = restart['t_resume']
            figures['clock_step'] = t_new - kill['sim_time']
            # Backward, the times from t_new to the kill are lived twice: the window covers
            # them (the recording's times are not monotonic there).
            start = min(kill['t'], t_new - t0)
            end = kill['t']
            ost = _stamps(run.odom)
            checks['odometry_back'] = _check(np.count_nonzero(ost >= t_new - 1e-6) > 10,
                                             int(np.count_nonzero(ost >= t_new - 1e-6)), 10,
                                             'odometry stamped on the new clock')
            sp = run_report.read_csv(os.path.join(run.data.run_dir, 'csv',
                                                  'setpoint_twist.csv'))
            spst = _stamps(sp)
            sp_after = spst[spst >= t_new - 1e-6]
            figures['setpoints_back_after'] = float(sp_after[0] - t_new) if sp_after.size \
                else None
            limit = abs(jump) + 3.0
            for topic, (table, col) in cmd.items():
                st = _stamps(table)
                vals = np.asarray(table.get(col, np.empty(0)), dtype=float)
                back = st[(st >= t_new - 1e-6) & (vals != 0.0)]
                after = float(back[0] - t_new) if back.size else None
                figures[f'{topic}_back_after'] = after
                checks[f'{topic}_resumed'] = _check(
                    after is not None and after <= limit, after, limit,
                    f'non-zero {topic} on the new clock {_fmt_s(after)} after it started '
                    '(the nodes first rediscover the restarted plant; rclpy timers follow '
                    'the jump)')
                if after is not None:
                    # Mission time on the new clock (t0 subtracted); backward: not after start.
                    end = max(end, t_new + after - t0)
    if fault.kind == 'flap':
        reqs = [e for e in events if e['what'] == 'request' and start - 1e-6 <= e['t'] <= end
                + fault.option('period', 0.5) + 1e-6]
        checks['injected'] = _check(len(reqs) >= 2, len(reqs), 2, 'terrain/request messages')
        sw = [s - t0 for s in run.switches if start - 0.1 <= s - t0 <= end + 2.0]
        figures['mode_switches'] = len(sw)
        figures['requests'] = len(reqs)

    if fault.kind == 'kill' and fault.target in COMMAND_OF:
        # The terrain manager sets the current domain's parameters on the new process.
        log = os.path.join(run.data.run_dir, 'logs', 'terrain_manager.log')
        text = open(log, errors='replace').read() if os.path.isfile(log) else ''
        again = f'{fault.target} started again' in text
        checks['domain_parameters_set_again'] = _check(
            again, again, True, 'the terrain manager saw the new process and set the '
            'parameters of the current domain on it')
    for topic, (table, col) in cmd.items():
        tc = np.asarray(table.get('t', np.empty(0)), dtype=float)
        vals = np.abs(np.asarray(table.get(col, np.empty(0)), dtype=float))
        mask = (tc >= t0 + start) & (tc <= t0 + end + RECOVERY_TIME)
        if np.any(mask):
            mode = _mode_at(run.mode_t, run.mode_v, tc[mask], run.initial)
            key = 'max_thrust' if topic == 'cmd/thrust' else 'max_torque'
            lim = np.array([run.limit(m, key) for m in mode])
            figures[f'{topic}_beyond_domain_limit'] = int(np.count_nonzero(
                vals[mask] > lim + 1e-9))
    # The worst excess in the window and the recovery after it.
    a, b = t0 + start, t0 + end
    inside = (t >= a) & (t <= b + RECOVERY_TIME)
    for key, series in (('speed', su), ('yaw_rate', sr)):
        s = series[inside] if series.size else series
        figures[f'{key}_worst_excess'] = float(np.max(s)) if s.size else None
    # Control resumed: both commands non-zero again after the window.
    for topic, (table, col) in cmd.items():
        tt = np.asarray(table.get('t', np.empty(0)), dtype=float)
        vals = np.asarray(table.get(col, np.empty(0)), dtype=float)
        ok = (tt > b) & (vals != 0.0)
        figures[f'{topic}_resumed_after'] = (float(tt[ok][0]) - b) if np.any(ok) else None
    return {'fault': fault.label, 'kind': fault.kind, 'target': fault.target,
            'start': start, 'end': end, 'window': (start, end + RECOVERY_TIME),
            'checks': checks, 'figures': {k: _num(v) for k, v in figures.items()}}


def _fmt_s(v):
    return '--' if v is None else f'{v:.3f} s'


def _fmt_pct(v):
    return '--' if v is None else f'{v:+.1%}'


def report_table(report):
    """Return the fault report as text (one block per fault, then the run's checks)."""
    lines = ['Faults ({}; mission {}{})'.format(
        'all checks held' if report.get('ok') else 'SOME CHECKS FAILED', report.get('outcome'),
        '' if report.get('mission_time') is None else
        ' in {:.1f} s'.format(report['mission_time']))]
    for f in report.get('faults', []):
        lines.append('  {}  (t {:.2f} .. {:.2f} s)'.format(f['fault'], f['start'], f['end']))
        for name, c in f['checks'].items():
            lines.append('    {:<4} {:<28} {}'.format(
                'ok' if c['ok'] else 'FAIL', name, c.get('text') or _num(c.get('value'))))
        figs = ', '.join('{}={}'.format(k, '--' if v is None else (
            '{:.3f}'.format(v) if isinstance(v, float) else v))
            for k, v in f['figures'].items())
        lines.append('         figures: ' + figs)
    st = report.get('startup', {})
    lines.append('  start-up (not a fault; left out of the bound check): both controllers '
                 'command {} after the mission start; worst excess speed {}, yaw rate {}'.format(
                     _fmt_s(st.get('control_from')), _fmt_pct(st.get('speed_worst_excess')),
                     _fmt_pct(st.get('yaw_rate_worst_excess'))))
    lines.append('  whole run')
    for name, c in report.get('checks', {}).items():
        lines.append('    {:<4} {:<28} {}'.format(
            'ok' if c['ok'] else 'FAIL', name, c.get('text') or c.get('value')))
    return '\n'.join(lines)


# --------------------------------------------------------------------------------------------
# Command line


def run_with_faults(argv, faults, stream=None):
    """
    Run one mission (``run_mission`` options in ``argv``) with ``faults``; return the run.

    Parameters
    ----------
    argv : list of str
        Options of ``python -m cdr_sim.run_mission``.
    faults : list of Fault
        The faults.
    stream : file, optional
        Progress and report output (stderr by default).

    Returns
    -------
    FaultRun
        The finished run (``exit_code`` and ``report`` attributes).

    """
    args = run_mission.build_parser().parse_args(argv)
    cfg = FaultConfig(run_mission.build_config(args), faults)
    run = FaultRun(cfg, stream=stream)
    run.exit_code = run.run()
    return run


#: Mission for the short suite: the CI cross-domain round trip (ground, water, ground).
SHORT_MISSION = {
    'base': 'cross_domain', 'name': 'faults_short', 'start': [21.0, 0.0, 0.0],
    'waypoints': [[21.0, 0.0], [29.0, 0.0], [29.0, 4.0], [21.0, 4.0]], 'duration': 60.0,
    'seed': 3,
}
#: A longer round trip (two shore crossings more) for the process faults.
PROCESS_MISSION = {
    'base': 'cross_domain', 'name': 'faults_processes', 'start': [21.0, 0.0, 0.0],
    'waypoints': [[21.0, 0.0], [29.0, 0.0], [29.0, 4.0], [21.0, 4.0], [21.0, -4.0],
                  [29.0, -4.0]], 'duration': 90.0, 'seed': 5,
}
#: Across the shore line (x = 25 m) and on along it, for the terrain flap of the short suite:
#: the flap (3-5 s) while the robot crosses, no sharp turn at full speed on the ground
#: afterwards (those can cross the yaw-rate bound on their own: docs/faults.md, finding 5).
SHORE_CROSSING = {
    'base': 'cross_domain', 'name': 'shore_crossing', 'start': [20.0, 0.0, 0.0],
    'waypoints': [[20.0, 0.0], [26.0, 1.0], [29.0, 3.0]], 'duration': 40.0, 'seed': 4,
}
#: A zig-zag across the shore line (x = 25 m) for the terrain flap.
SHORE_MISSION = {
    'base': 'cross_domain', 'name': 'shore_flap', 'start': [22.0, 0.0, 0.0],
    'waypoints': [[22.0, 0.0], [24.0, 0.0], [26.0, 2.0], [24.0, 4.0], [26.0, 6.0],
                  [24.0, 8.0], [22.0, 8.0]],
    'duration': 60.0, 'seed': 4,
}

#: Extra options of the fault runs that kill processes (each kill costs seconds).
LONG = ['--duration', '120']

#: The suites: name -> [(run name, mission mapping or scenario name, extra options, faults)].
#: Faults of one run are spaced so that each window, its RECOVERY_TIME and the one-second
#: check after it do not overlap the next.
SUITES = {
    'short': [
        ('odometry', SHORT_MISSION, [], [
            'dropout@1.5+0.5', 'delay@5.5+1,delay=0.1', 'reorder@10+1,window=4',
            'dropout@14.5+5']),
        ('processes', PROCESS_MISSION, [], [
            'kill:speed_controller@1.5+2', 'kill:plant@10+2', 'kill:yaw_rate_controller@14+2',
            # A lasting backward clock jump is in the full suite only: it can leave the yaw
            # rate far over its bound afterwards (docs/faults.md, finding 7): an open fault.
            'clock_glitch@22,jump=1']),
        ('shore', SHORE_CROSSING, [], ['flap@3+2,period=0.25']),
        ('mavlink', SHORT_MISSION, ['--mavlink'], ['kill:fake_fc@4+2']),
    ],
    # A killed process costs the mission seconds (restart, rediscovery: docs/faults.md, finding
    # 7); the default mission takes 76-89 s of its 90.
    'full': [
        ('dropout_short_ground', 'cross_domain', [], ['dropout@5+0.5']),
        ('dropout_long_ground', 'cross_domain', [], ['dropout@5+5']),
        ('dropout_long_water', 'cross_domain', [], ['dropout@20+5']),
        ('delay', 'cross_domain', [], ['delay@5+3,delay=0.05', 'delay@30+3,delay=0.3']),
        ('reorder', 'cross_domain', [], ['reorder@5+3,window=5', 'reorder@30+3,window=10']),
        ('kill_controllers_ground', 'cross_domain', LONG, ['kill:speed_controller@3+2',
                                                           'kill:yaw_rate_controller@10+2']),
        ('kill_controllers_water', 'cross_domain', LONG, ['kill:speed_controller@25+2',
                                                          'kill:yaw_rate_controller@35+2']),
        ('kill_guidance_terrain', 'cross_domain', LONG, ['kill:guidance@5+2',
                                                         'kill:terrain_manager@25+2']),
        ('plant_restart', 'cross_domain', LONG, ['kill:plant@10+2', 'kill:plant@30+5']),
        ('clock_jumps', 'cross_domain', ['--duration', '120'], [
            'clock_jump@5,jump=2', 'clock_jump@12,jump=-2', 'clock_jump@25,jump=5']),
        ('shore_flap', SHORE_MISSION, [], ['flap@3+4,period=0.2']),
        ('fc_restart', PROCESS_MISSION, ['--mavlink'], ['kill:fake_fc@4+2',
                                                        'kill:fake_fc@16+5']),
    ],
}


def scenario_file(out_dir, name, mission):
    """Return a scenario argument: a name as it is, a mapping written to a YAML file."""
    if isinstance(mission, str):
        return mission
    path = os.path.join(out_dir, f'{name}.scenario.yaml')
    os.makedirs(out_dir, exist_ok=True)
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(mission, f, sort_keys=False)
    return path


def suite_main(argv=None) -> int:
    """Run a suite of fault runs (``python -m cdr_sim.faults suite short|full``)."""
    p = argparse.ArgumentParser(prog='python -m cdr_sim.faults suite')
    p.add_argument('suite', choices=sorted(SUITES))
    p.add_argument('--out', default=os.path.join('runs', 'faults-' + time.strftime(
        '%Y%m%d-%H%M%S')))
    p.add_argument('--only', action='append', help='run only these runs of the suite')
    p.add_argument('--exe-dir')
    p.add_argument('--real-time-factor', default='1.0')
    p.add_argument('--domain-id')
    args = p.parse_args(argv)
    results = {}
    for name, mission, extra, faults in SUITES[args.suite]:
        if args.only and name not in args.only:
            continue
        out = os.path.abspath(os.path.join(args.out, name))
        argv_run = ['--scenario', scenario_file(args.out, name, mission), '--out', out,
                    '--headless', '--no-plots'] + list(extra)
        if '--mavlink' not in extra:
            argv_run += ['--real-time-factor', args.real_time_factor]
        if args.exe_dir:
            argv_run += ['--exe-dir', args.exe_dir]
        if args.domain_id:
            argv_run += ['--domain-id', args.domain_id]
        sys.stderr.write(f'=== fault run {name}: {", ".join(faults)}\n')
        run = run_with_faults(argv_run, [Fault.parse(f) for f in faults])
        results[name] = {'ok': run.report['ok'], 'exit_code': run.exit_code, 'dir': out}
    with open(os.path.join(args.out, 'suite.json'), 'w', encoding='utf-8') as f:
        json.dump(results, f, indent=2)
    bad = [n for n, r in results.items() if not r['ok']]
    sys.stderr.write('fault suite {}: {} of {} runs held every check{}\n'.format(
        args.suite, len(results) - len(bad), len(results),
        f' (failed: {", ".join(bad)})' if bad else ''))
    return 1 if bad else 0


def main(argv=None) -> int:
    """Dispatch ``run``, ``suite`` and ``relay``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == 'relay':
        return relay_main(argv[1:])
    if argv and argv[0] == 'suite':
        return suite_main(argv[1:])
    if argv and argv[0] == 'run':
        argv = argv[1:]
    faults = []
    rest = []
    it = iter(argv)
    for a in it:
        if a == '--fault':
            faults.append(Fault.parse(next(it)))
        elif a.startswith('--fault='):
            faults.append(Fault.parse(a.split('=', 1)[1]))
        else:
            rest.append(a)
    try:
        run = run_with_faults(rest, faults)
    except run_mission.RunError as exc:
        sys.stderr.write(f'faults: error: {exc}\n')
        return exc.code
    return run.exit_code if run.report['ok'] else max(run.exit_code, 1)


if __name__ == '__main__':
    sys.exit(main())
