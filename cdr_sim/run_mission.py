# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Sim in the loop without launch files: run the real node processes against the simulated plant.

``python -m cdr_sim.run_mission [options]`` (``scripts/sim.sh`` is the thin wrapper that sets
the environment up and builds first):

1. resolves the scenario (a name from ``cdr_sim.scenarios`` or a YAML file of the user's own)
   and writes the run folder (default ``runs/<timestamp>-<scenario>/``) with the params file of
   the run (``params.yaml``: the scenario's plant and terrain-map values, the chosen laws,
   ``use_sim_time``);
2. picks a free ``ROS_DOMAIN_ID`` (unless one is given) and keeps discovery on this machine
   (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set);
3. starts every node as its own process in its own process group (``ros2 run cdr_control
   <exe>`` where ``ros2`` exists, else the installed executables), with its log in
   ``logs/<node>.log``;
4. waits until the graph is up (every node seen, ``/clock`` advancing, guidance listening on
   ``waypoints``), sends the mission (nav_msgs/Path on ``waypoints``, reliable + transient
   local), records the contract topics (``cdr_sim.recorder``) and shows a one-line progress
   display (sim time, active waypoint, y_e, mode);
5. stops at mission end or time-out, on Ctrl-C / SIGTERM, or when a node dies, and stops every
   process it started (SIGINT, then SIGTERM, then SIGKILL to the whole process group, each
   with a time-out);
6. writes ``summary.json``, prints the summary table and draws the plots (``cdr_sim.run_report``).

Exit codes: 0 mission completed, 1 mission not completed (time-out), 2 bad arguments or
scenario, 3 a node failed (did not start, died, or the graph never came up), 130 / 143
interrupted by SIGINT / SIGTERM.
"""

import argparse
import ctypes
import datetime
import json
import math
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import time

from cdr_sim import run_report
from cdr_sim.recorder import Recorder
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import psutil
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'cdr_control'
DOMAINS = ('ground', 'water')
NODES = ['plant', 'terrain_manager', 'guidance', 'speed_controller', 'yaw_rate_controller']
MAVLINK_NODES = ['terrain_manager', 'guidance', 'speed_controller', 'yaw_rate_controller',
                 'mavlink_bridge']
SOURCES = ('plant', 'fake_fc', 'mavlink_bridge')
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_NODE, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 2, 3, 130, 143
#: The plant's real-time factor while the graph comes up: sim time crawls (20 ms a second)
#: so the robot does not stand under the disturbances while DDS discovery completes.
STARTUP_RTF = 0.02
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RunError(Exception):
    """A run could not go on; ``code`` is the exit code, the message is one line."""

    def __init__(self, message, code=EXIT_NODE):
        super().__init__(message)
        self.code = code


# --------------------------------------------------------------------------------------------
# DDS domain


def domain_in_use(domain_id, participants=4):
    """
    Tell whether a DDS participant already runs in ``domain_id`` on this machine.

    Fast DDS binds the metatraffic unicast port 7400 + 250 d + 10 + 2 p of the first free
    participant index p (the RTPS well-known port mapping); if none of the first
    ``participants`` ports can be bound, the domain is taken.
    """
    for p in range(participants):
        port = 7400 + 250 * domain_id + 10 + 2 * p
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(('0.0.0.0', port))
        except OSError:
            return True
        finally:
            sock.close()
    return False


def pick_domain_id(low=40, high=99, rng=None):
    """Return a ROS_DOMAIN_ID in [low, high] no participant on this machine uses."""
    rng = rng or random.Random(os.getpid() ^ time.time_ns())
    ids = list(range(low, high + 1))
    rng.shuffle(ids)
    for d in ids:
        if not domain_in_use(d):
            return d
    raise RunError(f'no free ROS_DOMAIN_ID in {low}..{high}; pass --domain-id')


# --------------------------------------------------------------------------------------------
# Processes


def _set_parent_death_signal():
    """In the child: SIGTERM when the orchestrator dies (Linux), a last guard against orphans."""
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def find_libexec():
    """Return the folder of the installed executables, or None."""
    cands = []
    if os.environ.get('CDR_LIBEXEC'):
        cands.append(os.environ['CDR_LIBEXEC'])
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            cands.append(os.path.join(prefix, 'lib', PACKAGE))
    cands.append(os.path.join(ROOT, 'install', PACKAGE, 'lib', PACKAGE))
    for path in cands:
        if os.path.isfile(os.path.join(path, 'plant')):
            return os.path.abspath(path)
    return None


def _site_packages(libexec):
    """Return the site-packages folder beside an install's lib/cdr_control, or None."""
    lib = os.path.dirname(libexec)
    ver = f'python{sys.version_info.major}.{sys.version_info.minor}'
    cands = (os.path.join(lib, ver, 'site-packages'),
             os.path.join(lib, 'python3', 'site-packages'))
    for cand in cands:
        if os.path.isdir(os.path.join(cand, PACKAGE)):
            return cand
    return None


class Launcher:
    """
    Build the command of one of the package's executables.

    ``ros2 run cdr_control <exe>`` where a ROS 2 install provides ``ros2`` (and no executable
    folder was forced), else ``<libexec>/<exe>``. With a forced folder the children import the
    package from that install (its site-packages first on PYTHONPATH).

    Parameters
    ----------
    exe_dir : str, optional
        Use the executables of this folder even where ``ros2`` exists.

    """

    def __init__(self, exe_dir=None):
        self.forced = exe_dir is not None
        self.libexec = os.path.abspath(exe_dir) if exe_dir else find_libexec()
        self.ros2 = None if self.forced else shutil.which('ros2')
        if self.ros2 is None and self.libexec is None:
            raise RunError('the package is not installed: no ros2 and no install space '
                           '(run scripts/sim.sh, which builds it)', EXIT_USAGE)

    def command(self, exe, args):
        """Return the argv list that runs ``exe`` with ``args``."""
        if self.ros2:
            return [self.ros2, 'run', PACKAGE, exe] + list(args)
        path = os.path.join(self.libexec, exe)
        if not os.access(path, os.X_OK):
            raise RunError(f'{path} is not an installed executable', EXIT_USAGE)
        return [path] + list(args)

    def has(self, exe):
        """Tell whether the install provides the executable ``exe``."""
        if self.libexec and os.access(os.path.join(self.libexec, exe), os.X_OK):
            return True
        return False

    def environment(self, base):
        """Return the environment of the children (a forced install first on PYTHONPATH)."""
        env = dict(base)
        if self.forced and self.libexec:
            site = _site_packages(self.libexec)
            if site:
                env['PYTHONPATH'] = os.pathsep.join(
                    [site] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
        return env


class ManagedProcess:
    """
    One child process in its own process group (session), its output in a log file.

    Parameters
    ----------
    name : str
        Short name (the node name) for messages and the log file.
    argv : list of str
        The command.
    log_path : str
        File that receives stdout and stderr.
    env : dict
        The environment.

    """

    def __init__(self, name, argv, log_path, env):
        self.name = name
        self.argv = argv
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self._log.write(('$ ' + ' '.join(argv) + '\n').encode())
        self._log.flush()
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, env=env, start_new_session=True,
                                     preexec_fn=_set_parent_death_signal)
        self.pgid = self.proc.pid
        self.returncode = None

    def poll(self):
        """Return the exit code, or None while it runs."""
        if self.returncode is None:
            self.returncode = self.proc.poll()
        return self.returncode

    def group_alive(self):
        """
        Tell whether any process of the group is still there (zombies do not count).

        A member whose parent died is reaped by init in its own time; as a zombie it has
        already stopped, so it does not hold the stop sequence up.
        """
        self.poll()   # reap the leader
        try:
            os.killpg(self.pgid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        for proc in psutil.process_iter(['status']):
            try:
                if os.getpgid(proc.pid) == self.pgid and \
                        proc.info['status'] != psutil.STATUS_ZOMBIE:
                    return True
            except (ProcessLookupError, PermissionError, psutil.Error):
                continue
        return False

    def signal_group(self, sig):
        """Send ``sig`` to every process of the group."""
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def tail(self, lines=8):
        """Return the last lines of the log."""
        try:
            with open(self.log_path, 'rb') as f:
                f.seek(0, os.SEEK_END)
                f.seek(max(0, f.tell() - 8192))
                text = f.read().decode(errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    def close_log(self):
        """Close the log file."""
        self._log.close()


def stop_processes(procs, sigint_timeout=5.0, sigterm_timeout=3.0, sigkill_timeout=2.0):
    """
    Stop every process group: SIGINT, then SIGTERM, then SIGKILL, each with a time-out.

    The groups are signalled together; a group counts as stopped when no process of it is
    left. Returns ``{name: how}`` with how = 'exited' (had already ended), 'SIGINT', 'SIGTERM',
    'SIGKILL' or 'orphaned' (still alive after SIGKILL: should not happen).
    """
    how = {}
    running = []
    for p in procs:
        if p.poll() is not None and not p.group_alive():
            how[p.name] = 'exited'
        else:
            running.append(p)
    for sig, timeout in ((signal.SIGINT, sigint_timeout), (signal.SIGTERM, sigterm_timeout),
                         (signal.SIGKILL, sigkill_timeout)):
        if not running:
            break
        for p in running:
            p.signal_group(sig)
        deadline = time.monotonic() + timeout
        while running and time.monotonic() < deadline:
            for p in list(running):
                p.poll()
                if not p.group_alive():
                    how[p.name] = sig.name
                    running.remove(p)
            if running:
                time.sleep(0.05)
    for p in running:
        how[p.name] = 'orphaned'
    for p in procs:
        try:
            p.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass
        p.poll()
        p.close_log()
    return how


# --------------------------------------------------------------------------------------------
# Signals


class StopFlag:
    """SIGINT / SIGTERM / SIGHUP handlers that only record the signal (the loop acts on it)."""

    def __init__(self):
        self.signum = None
        self._old = {}

    def install(self):
        """Install the handlers."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._old[sig] = signal.signal(sig, self._handle)

    def restore(self):
        """Put the previous handlers back."""
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def _handle(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            # A second Ctrl-C: the user insists; the cleanup still runs (no orphans).
            sys.stderr.write('\nstopping (again): shutting the nodes down now\n')
        self.signum = signum

    def exit_code(self):
        """Return the exit code for the recorded signal."""
        return 128 + int(self.signum or signal.SIGINT)


# --------------------------------------------------------------------------------------------
# Progress display


class Progress:
    r"""
    A one-line progress display: rewritten with ``\r`` on a TTY, periodic lines otherwise.

    Parameters
    ----------
    stream : file
        Where to write (stderr by default).
    headless : bool
        Periodic lines even on a TTY.
    period : float
        Wall seconds between lines when not rewriting.

    """

    def __init__(self, stream=None, headless=False, period=5.0):
        self.stream = stream or sys.stderr
        self.rewrite = (not headless) and hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.period = 0.2 if self.rewrite else period
        self._last = -math.inf
        self._width = 0

    def show(self, text, force=False):
        """Show ``text`` if the period has passed (or ``force``)."""
        now = time.monotonic()
        if not force and now - self._last < self.period:
            return
        self._last = now
        if self.rewrite:
            cols = shutil.get_terminal_size((100, 20)).columns - 1
            text = text[:cols]
            pad = max(0, self._width - len(text))
            self.stream.write('\r' + text + ' ' * pad)
            self._width = len(text)
        else:
            self.stream.write(text + '\n')
        self.stream.flush()

    def end(self):
        """Finish the rewritten line."""
        if self.rewrite and self._width:
            self.stream.write('\n')
            self.stream.flush()
            self._width = 0


def format_progress(state):
    """Return the progress line from a state dict (t, waypoint, n_waypoints, y_e, mode...)."""
    t = state.get('t')
    wp = state.get('waypoint')
    n = state.get('n_waypoints')
    y_e = state.get('y_e')
    parts = ['t={:7.1f} s'.format(t) if t is not None else 't=     -- s']
    if state.get('duration'):
        parts[0] += ' / {:.0f}'.format(state['duration'])
    parts.append('wp {}/{}'.format('-' if wp is None else wp, '-' if n is None else n))
    parts.append('y_e={:+7.3f} m'.format(y_e) if y_e is not None else 'y_e=   --   ')
    parts.append('mode={}'.format(state.get('mode') or '--'))
    if state.get('truth'):
        parts.append('(truth {})'.format(state['truth']))
    if state.get('state') == 'stale':
        parts.append('(guidance: odometry stale)')
    if state.get('done'):
        parts.append('DONE')
    return '  '.join(parts)


# --------------------------------------------------------------------------------------------
# Mission progress


def parse_progress(text):
    """
    Read the guidance's progress message (JSON text on ``guidance/progress``).

    The guidance node publishes ``{"mission": n, "state": ..., "segment": k,
    "active_waypoint": k + 1, "n_waypoints": N, "done": bool, "law": ...}``. Returns a dict
    with ``waypoint`` (the waypoint approached), ``segment``, ``n_waypoints``, ``done`` and
    ``state`` where present (negative indices, as before a mission, are left out); an
    unreadable message gives an empty dict.
    """
    try:
        data = json.loads(text)
    except (TypeError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    out = {}
    for key in ('active_waypoint', 'waypoint', 'target'):
        if isinstance(data.get(key), int) and data[key] >= 0:
            out['waypoint'] = data[key]
            break
    for key in ('segment', 'segment_index'):
        if isinstance(data.get(key), int) and data[key] >= 0:
            out['segment'] = data[key]
            if 'waypoint' not in out:
                out['waypoint'] = data[key] + 1
            break
    for key in ('n_waypoints', 'waypoints', 'count'):
        if isinstance(data.get(key), int):
            out['n_waypoints'] = data[key]
            break
    if isinstance(data.get('done'), bool):
        out['done'] = data['done']
    if isinstance(data.get('state'), str):
        out['state'] = data['state']
    if isinstance(data.get('mission'), int):
        out['mission'] = data['mission']
    for key in ('y_e', 'cross_track_error'):
        if isinstance(data.get(key), (int, float)):
            out['y_e'] = float(data[key])
    return out


def make_path(points, frame_id='odom', stamp=None):
    """Return a nav_msgs/Path of the mission (headings along the legs)."""
    msg = Path()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    for i, (x, y) in enumerate(points):
        ps = PoseStamped()
        ps.header = msg.header
        ps.pose.position.x = float(x)
        ps.pose.position.y = float(y)
        j = min(i, len(points) - 2)
        yaw = math.atan2(points[j + 1][1] - points[j][1], points[j + 1][0] - points[j][0])
        ps.pose.orientation.z = math.sin(yaw / 2.0)
        ps.pose.orientation.w = math.cos(yaw / 2.0)
        msg.poses.append(ps)
    return msg


# --------------------------------------------------------------------------------------------
# The run


class MissionRun:
    """
    One sim-in-the-loop run: processes, graph, mission, recording, stop, report.

    Parameters
    ----------
    config : RunConfig
        What to run (see :func:`build_config`).
    stream : file
        Where the progress display goes (stderr by default).

    """

    def __init__(self, config, stream=None):
        self.cfg = config
        self.stream = stream or sys.stderr
        self.procs = []
        self.node = None
        self.recorder = None
        self.state = {'duration': config.duration, 'n_waypoints': len(config.waypoints) - 1}
        self.t_start = None
        self.t_done = None
        self.t_end = None
        self.outcome = None
        self.message = ''
        self.stop = StopFlag()
        self.progress = Progress(self.stream, headless=config.headless)
        self.wall = {}
        self._replay = None          # the guidance's waypoint bookkeeping, replayed on odom
        self._guidance_progress = False

    # -- messages -----------------------------------------------------------------------------

    def _on_message(self, topic, msg, t):
        if topic == 'odom':
            if self._replay is not None:
                p = msg.pose.pose.position
                try:
                    st = self._replay.update(p.x, p.y)
                except ValueError:   # a non-finite pose: the guidance drops it too
                    return
                self.state['y_e'] = st.cross_track_error
                if not self._guidance_progress:
                    self.state['waypoint'] = min(st.segment_index + 1, len(self.cfg.waypoints) - 1)
                    if st.done and self.t_done is None:
                        # No progress topic from the guidance: its bookkeeping, replayed.
                        self.t_done = t
                        self.state['done'] = True
        elif topic == 'terrain/mode':
            self.state['mode'] = msg.data
        elif topic == 'sim/terrain':
            self.state['truth'] = msg.data
        elif topic == 'guidance/progress':
            prog = parse_progress(msg.data)
            self._guidance_progress = self._guidance_progress or bool(prog)
            self.state.update({k: v for k, v in prog.items() if k != 'n_waypoints'})
            if prog.get('done') and self.t_start is not None and self.t_done is None:
                self.t_done = t

    def _now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _status(self):
        state = dict(self.state)
        if self.t_start is not None:
            state['t'] = self._now() - self.t_start
        return format_progress(state)

    # -- steps --------------------------------------------------------------------------------

    def _start_nodes(self, names):
        env = self.cfg.launcher.environment(os.environ)
        env['PYTHONUNBUFFERED'] = '1'
        env['RCUTILS_COLORIZED_OUTPUT'] = '0'
        env['ROS_LOG_DIR'] = os.path.join(self.cfg.out, 'logs', 'ros')
        logs = os.path.join(self.cfg.out, 'logs')
        for name, argv in self.cfg.commands():
            if name in names:
                self.procs.append(ManagedProcess(name, argv, os.path.join(logs, name + '.log'),
                                                 env))

    def _check_procs(self):
        for p in self.procs:
            code = p.poll()
            if code is not None:
                tail = p.tail()
                how = (f'was killed by {signal.Signals(-code).name}' if code < 0
                       else f'exited with code {code}')
                raise RunError(f'{p.name} {how} (log: {p.log_path})'
                               + ('\n' + tail if tail else ''))

    def _spin(self, timeout=0.05):
        rclpy.spin_once(self.node, timeout_sec=timeout)

    def _wait_for(self, what, conditions, deadline):
        """
        Spin until every condition holds; False if a stop signal came first.

        ``conditions`` maps a description (shown while waiting, and in the error at the
        deadline) to a function returning bool.
        """
        last_poll = 0.0
        while True:
            if self.stop.signum is not None:
                return False
            self._check_procs()
            self._spin(0.1)
            now = time.monotonic()
            if now - last_poll > 0.5:
                self.recorder.poll()
                last_poll = now
            missing = [text for text, check in conditions.items() if not check()]
            if not missing:
                return True
            if now > deadline:
                raise RunError('{} within {:.0f} s: still waiting for {}'.format(
                    what, self.cfg.startup_timeout, '; '.join(missing)))
            self.progress.show('waiting for {}'.format(missing[0]))

    def _nodes_seen(self, names):
        def check():
            seen = {n for n, _ in self.node.get_node_names_and_namespaces()}
            return set(names) <= seen
        return check

    def _clock_running(self):
        first = []

        def check():
            t = self._now()
            if t <= 0.0:
                return False
            if not first:
                first.append(t)
            return t > first[0]
        return check

    def _start_graph(self):
        """
        Bring the graph up and hand the mission over; False if a stop signal came first.

        Plant mode: the onboard nodes first; once they listen (guidance on ``waypoints``,
        controllers publishing, a terrain mode out) the mission is published (latched) and
        the guidance has taken it, the plant starts and drives ``/clock`` from 0: the
        mission runs from sim time 0 as the scenario says, without the robot standing
        under the disturbances while the graph comes up. MAVLink mode: everything at once,
        odometry from the bridge, arming through the bridge, then the mission.
        """
        cfg = self.cfg
        deadline = time.monotonic() + cfg.startup_timeout
        counts = self.recorder.counts
        if cfg.mavlink:
            self._start_nodes([n for n, _ in cfg.commands()])
            ok = self._wait_for('the graph did not come up', {
                'the nodes': self._nodes_seen(cfg.node_names()),
                'the guidance to listen on waypoints':
                    lambda: self.node.count_subscribers('waypoints') > 0,
                'odometry from the bridge': lambda: counts().get('odom', 0) > 0,
            }, deadline)
            if not ok or not self._arm():
                return False
            self._send_mission(self._now())
            return True
        # Plant mode: all nodes at once, the plant crawling (STARTUP_RTF) until the loop is
        # closed, then at the requested real-time factor.
        self._start_nodes([n for n, _ in cfg.commands()])
        ok = self._wait_for('the graph did not come up', {
            'the nodes': self._nodes_seen(cfg.node_names()),
            'the guidance to listen on waypoints':
                lambda: self.node.count_subscribers('waypoints') > 0,
            'the controllers to publish commands':
                lambda: (self.node.count_publishers('cmd/thrust') > 0 and
                         self.node.count_publishers('cmd/torque') > 0),
            'a terrain mode': lambda: counts().get('terrain/mode', 0) > 0,
            '/clock': self._clock_running(),
            'odometry': lambda: counts().get('odom', 0) > 0,
        }, deadline)
        if not ok:
            return False
        self._send_mission(self._now())
        ok = self._wait_for('the guidance did not take the mission', {
            'the guidance to take the mission':
                lambda: (self.state.get('mission', 0) >= 1 or not self._guidance_progress),
            'setpoints from the guidance': lambda: counts().get('setpoint/twist', 0) > 0,
        }, deadline)
        if not ok:
            return False
        # A moment for the commands caused by those setpoints to reach the plant.
        settle = time.monotonic() + 1.0
        if not self._wait_for('', {'the loop to close': lambda: time.monotonic() > settle},
                              deadline + 5.0):
            return False
        return self._set_plant_rate(cfg.real_time_factor, deadline + 10.0)

    def _set_plant_rate(self, factor, deadline):
        """Set the plant's ``real_time_factor`` through its parameter service."""
        from rcl_interfaces.srv import SetParameters
        client = self.node.create_client(SetParameters, '/plant/set_parameters')
        ok = self._wait_for('the plant parameter service did not appear', {
            'the plant parameter service': client.service_is_ready}, deadline)
        if not ok:
            return False
        request = SetParameters.Request(parameters=[
            Parameter('real_time_factor', value=float(factor)).to_parameter_msg()])
        future = client.call_async(request)
        ok = self._wait_for('the plant did not answer', {
            'the plant to take the real-time factor': future.done}, deadline)
        if not ok:
            return False
        result = future.result().results[0] if future.result() else None
        if result is None or not result.successful:
            raise RunError('the plant refused real_time_factor {}: {}'.format(
                factor, result.reason if result else 'no answer'))
        return True

    def _arm(self, timeout=20.0):
        """Arm the (simulated) flight controller through the bridge's ``~/arm`` service."""
        from std_srvs.srv import SetBool
        client = self.node.create_client(SetBool, '/mavlink_bridge/arm')
        deadline = time.monotonic() + timeout
        last = 'the service did not appear'
        while time.monotonic() < deadline:
            if self.stop.signum is not None:
                return False
            self._check_procs()
            if not client.service_is_ready():
                self._spin(0.1)
                continue
            future = client.call_async(SetBool.Request(data=True))
            while not future.done() and time.monotonic() < deadline:
                self._spin(0.05)
                self._check_procs()
            if future.done() and future.result() is not None:
                if future.result().success:
                    self.progress.end()
                    self.stream.write('armed: {}\n'.format(future.result().message))
                    return True
                last = future.result().message
            time.sleep(0.5)
        raise RunError('could not arm the flight controller within {:.0f} s ({})'.format(
            timeout, last))

    def _send_mission(self, t_start):
        from cdr_control.guidance import WaypointPath
        self._replay = WaypointPath(self.cfg.waypoints,
                                    acceptance_radius=self.cfg.mission.acceptance_radius)
        self._mission_pub = self.node.create_publisher(Path, 'waypoints', LATCHED)
        self.t_start = t_start
        self._mission_pub.publish(make_path(self.cfg.waypoints, stamp=self.node.get_clock()
                                            .now().to_msg()))

    def _run_loop(self):
        cfg = self.cfg
        wall_limit = time.monotonic() + cfg.wall_limit()
        last_poll = 0.0
        last_t, last_t_wall = self._now(), time.monotonic()
        while True:
            self._spin(0.05)
            now_wall = time.monotonic()
            if now_wall - last_poll > 1.0:
                self.recorder.poll()
                last_poll = now_wall
            if self.stop.signum is not None:
                self.outcome = 'interrupted'
                self.message = 'stopped by {}'.format(signal.Signals(self.stop.signum).name)
                return self.stop.exit_code()
            self._check_procs()
            t = self._now()
            if t != last_t:
                last_t, last_t_wall = t, now_wall
            elif now_wall - last_t_wall > cfg.stall_timeout:
                raise RunError('sim time stopped advancing for {:.0f} s (plant stuck?)'.format(
                    cfg.stall_timeout))
            self.progress.show(self._status())
            if self.t_done is not None and t >= self.t_done + cfg.tail:
                self.outcome = 'completed'
                self.message = 'mission completed in {:.1f} s'.format(self.t_done - self.t_start)
                return EXIT_OK
            if t - self.t_start >= cfg.duration:
                if cfg.fixed_time:
                    self.outcome = 'completed'
                    self.message = ('fixed-time run of {:.0f} s completed (the window of the '
                                    'paper case; the route goes on)'.format(cfg.duration))
                    return EXIT_OK
                self.outcome = 'timeout'
                self.message = 'mission not completed within {:.0f} s'.format(cfg.duration)
                return EXIT_FAILED
            if now_wall > wall_limit:
                self.outcome = 'timeout'
                self.message = 'wall-clock limit of {:.0f} s reached'.format(cfg.wall_limit())
                return EXIT_FAILED

    def run(self):
        """Run the mission and the report; return the exit code."""
        cfg = self.cfg
        os.makedirs(os.path.join(cfg.out, 'logs'), exist_ok=True)
        cfg.write_files()
        os.environ['ROS_DOMAIN_ID'] = str(cfg.domain_id)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.stream.write('run folder {}  (ROS_DOMAIN_ID={}, {})\n'.format(
            cfg.out, cfg.domain_id, 'ros2 run' if cfg.launcher.ros2 else cfg.launcher.libexec))
        self.stream.flush()
        self.stop.install()
        code = EXIT_NODE
        how = {}
        wall0 = time.monotonic()
        try:
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node('cdr_sim_mission', parameter_overrides=[
                Parameter('use_sim_time', value=bool(cfg.use_sim_time))])
            self.recorder = Recorder(self.node, cfg.out)
            self.recorder.listeners.append(self._on_message)
            if self._start_graph():
                self.wall['startup'] = time.monotonic() - wall0
                code = self._run_loop()
                self.wall['mission'] = time.monotonic() - wall0 - self.wall['startup']
            else:
                self.outcome = 'interrupted'
                self.message = 'stopped before the mission started'
                code = self.stop.exit_code()
        except RunError as exc:
            self.outcome = 'node_failed'
            self.message = str(exc)
            code = exc.code
        finally:
            if self.node is not None and self.t_start is not None:
                self.t_end = self._now()
            self.progress.end()
            if self.procs:
                self.stream.write('stopping {} processes\n'.format(len(self.procs)))
                self.stream.flush()
            wall1 = time.monotonic()
            # The simulated robot first (the source of /clock and odom), then the rest: the
            # onboard nodes then stop with no high-rate traffic arriving.
            first = [p for p in self.procs if p.name in SOURCES]
            how = stop_processes(first)
            how.update(stop_processes([p for p in self.procs if p.name not in SOURCES]))
            self.wall['stop'] = time.monotonic() - wall1
            if self.recorder is not None:
                self.recorder.close()
            if self.node is not None:
                self.node.destroy_node()
            rclpy.try_shutdown()
        if self.message:
            self.stream.write(self.message.splitlines()[0] + '\n')
            if len(self.message.splitlines()) > 1:
                self.stream.write('\n'.join(self.message.splitlines()[1:]) + '\n')
        orphans = [n for n, h in how.items() if h == 'orphaned']
        if orphans:
            self.stream.write('warning: still running after SIGKILL: {}\n'.format(
                ', '.join(orphans)))
        self._write_run_json(how)
        if self.t_start is not None:
            try:
                run_report.write_report(cfg.out, plots=cfg.plots)
            except Exception as exc:  # noqa: B902 - the run's outcome matters more
                self.stream.write('report failed: {}: {}\n'.format(type(exc).__name__, exc))
                if code == EXIT_OK:
                    code = EXIT_FAILED
        self.stop.restore()
        return code

    def _write_run_json(self, how):
        cfg = self.cfg
        nodes = {}
        for p in self.procs:
            nodes[p.name] = {'argv': p.argv, 'exit': p.returncode,
                             'stopped_by': how.get(p.name), 'log': os.path.relpath(
                                 p.log_path, cfg.out)}
        info = {
            'scenario': cfg.scenario_record(),
            'options': cfg.options(),
            'duration': cfg.duration,
            'domain_id': cfg.domain_id,
            'outcome': self.outcome,
            'message': self.message,
            't_start': self.t_start,
            't_done': self.t_done,
            't_end': self.t_end,
            'limits': cfg.limits,
            'nodes': nodes,
            'messages': self.recorder.counts() if self.recorder else {},
            'wall_seconds': {k: round(v, 3) for k, v in self.wall.items()},
        }
        with open(os.path.join(cfg.out, 'run.json'), 'w', encoding='utf-8') as f:
            json.dump(info, f, indent=2)
            f.write('\n')


# --------------------------------------------------------------------------------------------
# Configuration


MAVLINK_TIMEOUT_FACTOR = 4.0 / 3.0
"""The time-out of a route through the MAVLink bridge, relative to the scenario's duration."""


def _config_dir():
    """Return the config folder: the source tree's, else the installed share folder."""
    here = os.path.join(ROOT, 'config')
    if os.path.isfile(os.path.join(here, 'ground.yaml')):
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        share = os.path.join(get_package_share_directory(PACKAGE), 'config')
        if os.path.isfile(os.path.join(share, 'ground.yaml')):
            return share
    except (ImportError, LookupError, OSError):
        pass
    raise RunError('config/ground.yaml not found (source tree or install space)', EXIT_USAGE)


def _load_yaml(path):
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise RunError(f'{path}: not a mapping', EXIT_USAGE)
    return data


def _node_params(params_file_data, node):
    section = params_file_data.get(node) or params_file_data.get('/' + node) or {}
    return dict(section.get('ros__parameters', {}) or {})


def _first(params, *keys):
    for key in keys:
        if params.get(key) is not None:
            return float(params[key])
    return None


def domain_limits(domain_params):
    """
    Return the bounds and actuator limits per domain from the domains' params-file data.

    ``{domain: {speed_bound, yaw_rate_bound, desired_speed, max_thrust, max_torque}}``; a
    value the files do not hold is left out.
    """
    out = {}
    for domain in DOMAINS:
        data = domain_params[domain]
        sc = _node_params(data, 'speed_controller')
        yc = _node_params(data, 'yaw_rate_controller')
        gd = _node_params(data, 'guidance')
        lim = {
            'speed_bound': _first(sc, 'speed_bound', 'bound'),
            'yaw_rate_bound': _first(yc, 'yaw_rate_bound', 'bound'),
            'desired_speed': _first(gd, 'desired_speed') or _first(sc, 'desired_speed'),
            'max_thrust': _first(sc, 'max_thrust', 'max_command'),
            'max_torque': _first(yc, 'max_torque', 'max_command'),
        }
        out[domain] = {k: v for k, v in lim.items() if v is not None}
    return out


class RunConfig:
    """
    Everything one run needs: the scenario, the options, the commands of the processes.

    Parameters
    ----------
    mission : cdr_sim.scenarios.MissionScenario
        The mission.
    args : argparse.Namespace
        The parsed command line (see :func:`build_parser`).
    launcher : Launcher
        How to start the package's executables.

    """

    def __init__(self, mission, args, launcher):
        self.mission = mission
        self.scenario = normalise_scenario(mission)
        self.launcher = launcher
        self.guidance = args.guidance
        self.speed_law = args.speed_law
        self.yaw_law = args.yaw_law
        self.duration = float(args.duration if args.duration is not None
                              else mission.duration)
        self.real_time_factor = float(args.real_time_factor)
        self.seed = int(args.seed if args.seed is not None else mission.seed)
        self.scenario['seed'] = self.seed
        self.headless = bool(args.headless)
        self.mavlink = bool(args.mavlink)
        self.plots = not args.no_plots
        self.startup_timeout = float(args.startup_timeout)
        self.stall_timeout = 20.0
        self.tail = 0.5
        self.use_sim_time = not self.mavlink
        self.mavlink_port = free_udp_port() if self.mavlink else None
        self.extra_params = [os.path.abspath(p) for p in (args.params or [])]
        self.waypoints = [tuple(map(float, p)) for p in mission.waypoints]
        self.initial_domain = mission.initial_domain
        # A scenario analysed over a fixed time span (metric windows ending at its duration:
        # the paper's Case 1 and Case 2) ends at its duration; the others at the route's end.
        windows = getattr(mission, 'windows', ())
        self.fixed_time = bool(windows) and abs(
            max(w[1] for w in windows) - mission.duration) < 1e-6
        if self.mavlink and args.duration is None and not self.fixed_time:
            # Through the bridge the loop runs on 40 Hz telemetry and the wall clock: the
            # default mission took 78 s in-process and through the nodes, 89 s through the
            # bridge on a loaded machine (its limit was 90 s).
            self.duration *= MAVLINK_TIMEOUT_FACTOR
        self.config_dir = _config_dir()
        if args.domain_id is not None:
            self.domain_id = int(args.domain_id)
        elif os.environ.get('ROS_DOMAIN_ID', '').strip():
            self.domain_id = int(os.environ['ROS_DOMAIN_ID'])
        else:
            self.domain_id = pick_domain_id()
        stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
        self.out = os.path.abspath(args.out or os.path.join(
            'runs', '{}-{}'.format(stamp, _safe(mission.name))))
        self.params_path = os.path.join(self.out, 'params.yaml')
        self.scenario_path = os.path.join(self.out, 'scenario.yaml')
        self.domain_files = {d: os.path.join(self.out, d + '.yaml') for d in DOMAINS}
        self.domain_params = {d: self._domain_params(d) for d in DOMAINS}
        self.limits = domain_limits(self.domain_params)
        for d in DOMAINS:
            self.limits[d].setdefault('speed_bound', mission.speed_bound[d])
            self.limits[d].setdefault('yaw_rate_bound', mission.yaw_rate_bound[d])
            self.limits[d].setdefault('desired_speed', mission.desired_speed[d])

    def node_names(self):
        """Return the names of the ROS nodes the run starts."""
        return MAVLINK_NODES if self.mavlink else NODES

    def _domain_params(self, domain):
        """
        Return ``config/<domain>.yaml`` with this run's choices applied.

        The scenario's per-domain values (desired speed, bounds, look-ahead, acceptance
        radius, behaviour at the end) and the laws chosen on the command line go into the
        sections of guidance and the controllers; the terrain manager sets these very files on
        a domain change, so the choices hold in both domains.
        """
        data = _load_yaml(os.path.join(self.config_dir, domain + '.yaml'))
        m = self.mission
        wanted = {
            'guidance': {'desired_speed': m.desired_speed[domain],
                         'yaw_rate_bound': m.yaw_rate_bound[domain],
                         'lookahead': m.lookahead,
                         'acceptance_radius': m.acceptance_radius,
                         'at_end': m.at_end,
                         'law': self.guidance},
            'speed_controller': {'desired_speed': m.desired_speed[domain],
                                 'speed_bound': m.speed_bound[domain],
                                 'law': self.speed_law},
            'yaw_rate_controller': {'yaw_rate_bound': m.yaw_rate_bound[domain],
                                    'law': self.yaw_law},
        }
        for node, values in wanted.items():
            section = data.setdefault(node, {}).setdefault('ros__parameters', {})
            for key, value in values.items():
                if value is None:
                    continue
                if key in section or key == 'law' or node == 'guidance' and key in (
                        'at_end', 'lookahead', 'acceptance_radius'):
                    section[key] = value
        return data

    def run_params(self):
        """Return the params-file content of the run (``params.yaml``)."""
        sim = {'use_sim_time': bool(self.use_sim_time)}
        params = {
            'guidance': dict(sim),
            'speed_controller': dict(sim),
            'yaw_rate_controller': dict(sim),
            'terrain_manager': dict(sim, **{
                'ground_params_file': self.domain_files['ground'],
                'water_params_file': self.domain_files['water'],
                'initial_mode': self.initial_domain,
                'water_polygons': [_polygon_string(p) for p in self.mission.water] or [''],
            }),
        }
        if not self.mission.water:
            # No water anywhere: no geofence (it needs a polygon); the mode stays put.
            params['terrain_manager']['sources'] = ['operator']
        if self.mavlink:
            params['mavlink_bridge'] = dict(sim, connection='udpin:127.0.0.1:{}'.format(
                self.mavlink_port))
        else:
            params['plant'] = plant_params(self)
        return {name: {'ros__parameters': values} for name, values in params.items()}

    def write_files(self):
        """Write the params files and ``scenario.yaml`` into the run folder."""
        os.makedirs(self.out, exist_ok=True)
        for domain, path in self.domain_files.items():
            with open(path, 'w', encoding='utf-8') as f:
                f.write('# config/{}.yaml with the choices of this run (cdr_sim.run_mission)\n'
                        .format(domain))
                yaml.safe_dump(self.domain_params[domain], f, sort_keys=False)
        with open(self.params_path, 'w', encoding='utf-8') as f:
            f.write('# Parameters of this run (cdr_sim.run_mission); every node gets {}.yaml '
                    'first.\n'.format(self.initial_domain))
            yaml.safe_dump(self.run_params(), f, sort_keys=False)
        with open(self.scenario_path, 'w', encoding='utf-8') as f:
            f.write('# The mission of this run (cdr_sim.scenarios mapping; --scenario takes it)\n')
            yaml.safe_dump(self.mission.with_changes(seed=self.seed).to_mapping(), f,
                           sort_keys=False)

    def commands(self):
        """Return ``[(name, argv), ...]`` of the processes to start."""
        ros_args = ['--ros-args', '--params-file', self.domain_files[self.initial_domain],
                    '--params-file', self.params_path]
        for extra in self.extra_params:
            ros_args += ['--params-file', extra]
        out = []
        if self.mavlink:
            out += mavlink_commands(self)
        for name in self.node_names():
            args = list(ros_args)
            if name == 'mavlink_bridge':
                # config/mavlink.yaml, then the run's file (the loopback port) after it.
                args[3:3] = ['--params-file', os.path.join(self.config_dir, 'mavlink.yaml')]
            out.append((name, self.launcher.command(name, args)))
        return out

    def wall_limit(self):
        """Return the wall-clock limit of the mission part of the run [s]."""
        return self.duration / max(self.real_time_factor, 1e-3) * 3.0 + 60.0

    def options(self):
        """Return the options of the run (recorded in run.json and summary.json)."""
        return {'guidance': self._law('guidance', self.guidance, 'flos'),
                'speed_law': self._law('speed_controller', self.speed_law, 'asmibc'),
                'yaw_law': self._law('yaw_rate_controller', self.yaw_law, 'asmibc'),
                'seed': self.seed,
                'real_time_factor': self.real_time_factor, 'mavlink': self.mavlink,
                'duration': self.duration, 'domain_id': self.domain_id,
                'fixed_time': self.fixed_time}

    def _law(self, node, chosen, default):
        """Return the law a node runs: the option, else the params file's, else its default."""
        if chosen:
            return chosen
        section = _node_params(self.domain_params[self.initial_domain], node)
        return str(section.get('law') or default)

    def scenario_record(self):
        """Return the scenario as recorded in run.json."""
        return dict(self.scenario)


def _polygon_string(points):
    return '[' + ', '.join('[{!r}, {!r}]'.format(float(x), float(y)) for x, y in points) + ']'


def _safe(name):
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', str(name)) or 'run'


SCENARIO_NAMES = ('case1', 'case2', 'cross_domain', 'water_current')


def plant_params(cfg):
    """
    Return the ``plant`` node's parameters of a run.

    The plant reads the run's ``scenario.yaml`` (start state, disturbances per domain, drifts;
    ``cdr_sim.scenarios``) itself, takes its terrain map from the scenario's water polygons
    (set explicitly: the params files carry a map of their own), its models from the run's
    domain files, and drives ``/clock``: at ``STARTUP_RTF`` while the graph comes up, then
    (set by the orchestrator) at the run's real-time factor.
    """
    return {
        'publish_clock': True,
        # The robot waits at its start until the controllers command (docs/faults.md,
        # finding 1: else the disturbances turn it before the loop is closed).
        'hold_until_commanded': True,
        'real_time_factor': STARTUP_RTF,
        'seed': int(cfg.seed),
        'scenario': cfg.scenario_path,
        'water_polygons': [_polygon_string(p) for p in cfg.mission.water] or [''],
        'ground_params_file': cfg.domain_files['ground'],
        'water_params_file': cfg.domain_files['water'],
    }


def free_udp_port():
    """Return a UDP port on 127.0.0.1 that nothing is bound to right now."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]
    finally:
        sock.close()


def mavlink_commands(cfg):
    """
    Return the extra process of a --mavlink run: the simulated flight controller.

    ``fake_flight_controller`` (``cdr_sim.fake_fc``: ArduPilot Rover in Manual mode over
    MAVLink, driving the plant of the run's scenario on the wall clock) sends to the bridge's
    ``udpin`` on a free loopback port.
    """
    args = ['--port', str(cfg.mavlink_port), '--scenario', cfg.scenario_path,
            '--seed', str(cfg.seed)]
    if cfg.launcher.has('fake_flight_controller'):
        return [('fake_fc', cfg.launcher.command('fake_flight_controller', args))]
    return [('fake_fc', [sys.executable, '-m', 'cdr_sim.fake_fc'] + args)]


def load_mission(name_or_path):
    """
    Return the mission scenario (``cdr_sim.scenarios.MissionScenario``) of a name or YAML file.

    Raises RunError (exit code 2) for an unknown name, an unreadable or invalid file, or a
    control scenario (those have no mission).
    """
    from cdr_sim import scenarios
    if name_or_path not in scenarios.MISSIONS and not os.path.isfile(name_or_path):
        if name_or_path in scenarios.CONTROL_SCENARIOS:
            raise RunError(f'{name_or_path!r} is a single-channel controller scenario, not a '
                           'mission (python -m cdr_sim.reproduce runs those)', EXIT_USAGE)
        raise RunError(f'unknown scenario {name_or_path!r}: give one of '
                       f'{", ".join(sorted(scenarios.MISSIONS))} or a YAML file', EXIT_USAGE)
    try:
        scenario = scenarios.load_scenario(name_or_path)
    except (ValueError, TypeError, KeyError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RunError(f'scenario {name_or_path!r}: {first}', EXIT_USAGE) from None
    if not isinstance(scenario, scenarios.MissionScenario):
        raise RunError(f'scenario {name_or_path!r} is not a mission (type: mission)',
                       EXIT_USAGE)
    return scenario


def normalise_scenario(mission):
    """
    Return the run's view of a ``MissionScenario``: a plain dict (JSON- and YAML-able).

    Keys: everything of ``to_mapping()`` plus ``initial_domain``.
    """
    rec = mission.to_mapping()
    rec['initial_domain'] = mission.initial_domain
    return rec


# --------------------------------------------------------------------------------------------
# Command line


def build_parser():
    """Return the argument parser of ``python -m cdr_sim.run_mission`` / ``scripts/sim.sh``."""
    p = argparse.ArgumentParser(
        prog=os.environ.get('CDR_PROG', 'python -m cdr_sim.run_mission'),
        description='Run the cdr_control nodes as processes against the simulated plant: '
                    'the mission, a recording, a summary and plots in a run folder.')
    p.add_argument('--scenario', default='cross_domain',
                   help='case1, case2, cross_domain (default), water_current, or a YAML file '
                        '(a scenario mapping; "base: <name>" plus the keys it changes)')
    p.add_argument('--guidance', choices=('flos', 'los', 'alos', 'elos'),
                   help='guidance law (default: the params file, flos)')
    p.add_argument('--speed-law', choices=('asmibc', 'asmibc_no_adapt', 'ibc', 'smc', 'pid'),
                   help='speed controller law (default: the params file, asmibc)')
    p.add_argument('--yaw-law', choices=('asmibc', 'asmibc_no_adapt', 'ibc', 'smc', 'pid'),
                   help='yaw-rate controller law (default: the params file, asmibc)')
    p.add_argument('--duration', type=float,
                   help='time-out of the mission in sim seconds (default: the scenario '
                   'duration; 4/3 of it with --mavlink)')
    p.add_argument('--real-time-factor', type=float, default=1.0,
                   help='sim seconds per wall second of the plant /clock (default 1)')
    p.add_argument('--seed', type=int, help='seed of the random disturbances')
    p.add_argument('--out', help='run folder (default runs/<timestamp>-<scenario>/)')
    p.add_argument('--headless', action='store_true',
                   help='progress as periodic lines (no terminal line rewrite)')
    p.add_argument('--mavlink', action='store_true',
                   help='through the MAVLink bridge and the simulated flight controller')
    p.add_argument('--domain-id', type=int,
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free one)')
    p.add_argument('--exe-dir',
                   help='folder of the installed executables (default: ros2 run, else '
                        '$CDR_LIBEXEC / the install space)')
    p.add_argument('--params', action='append', metavar='FILE',
                   help='an extra ROS 2 params file given to every node (last wins)')
    p.add_argument('--startup-timeout', type=float, default=60.0,
                   help='wall seconds for the graph to come up (default 60)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    return p


def build_config(args):
    """Check the options and return the :class:`RunConfig` (RunError with code 2 if bad)."""
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise RunError(f'--duration must be > 0, got {args.duration}', EXIT_USAGE)
    rtf = args.real_time_factor
    if not (math.isfinite(rtf) and 0.0 < rtf <= 100.0):
        raise RunError(f'--real-time-factor must be in (0, 100], got {rtf}', EXIT_USAGE)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise RunError(f'--domain-id must be in 0..232, got {args.domain_id}', EXIT_USAGE)
    if args.mavlink and rtf != 1.0:
        raise RunError('--mavlink runs on the wall clock: --real-time-factor must be 1',
                       EXIT_USAGE)
    if args.seed is not None and args.seed < 0:
        raise RunError(f'--seed must be >= 0, got {args.seed}', EXIT_USAGE)
    for path in args.params or []:
        if not os.path.isfile(path):
            raise RunError(f'--params {path}: no such file', EXIT_USAGE)
    if args.out and os.path.isfile(os.path.join(args.out, 'run.json')):
        raise RunError(f'--out {args.out} already holds a run (run.json); give a new folder',
                       EXIT_USAGE)
    mission = load_mission(args.scenario)
    launcher = Launcher(args.exe_dir)
    return RunConfig(mission, args, launcher)


def main(argv=None):
    """Run one mission; return the exit code (0 only when the mission was completed)."""
    args = build_parser().parse_args(argv)
    try:
        cfg = build_config(args)
    except RunError as exc:
        sys.stderr.write('sim: error: {}\n'.format(exc))
        return exc.code
    return MissionRun(cfg).run()


if __name__ == '__main__':
    sys.exit(main())
