# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Benchmark of the node graph: latency odom -> cmd/thrust, cmd/torque and CPU share per node.

Starts the five nodes of the simulated stack (plant, terrain_manager, guidance,
speed_controller, yaw_rate_controller) as separate processes (the installed executables,
found through ``AMENT_PREFIX_PATH`` or ``--lib-dir``; ``--from-source`` runs each node's
``main()`` from this source tree instead) with ``config/ground.yaml``, at their default rates
(plant odometry 100 Hz on the wall clock, guidance 100 Hz, controllers on every odometry).
It sends a square mission on ``waypoints`` so that the robot moves, waits ``--warmup``
seconds, then measures for ``--duration`` seconds:

* **latency**: for every ``odom`` message, the ``cmd/thrust`` and ``cmd/torque`` that carry
  its header stamp (the controllers stamp a command with the stamp of the odometry that
  caused it). Latency = reception time of the command here - publication time of the
  odometry at the plant (the middleware's ``source_timestamp``): one DDS hop to the
  controller, the control step, one hop back. Both clocks are this machine's system clock.
  The controller-side part alone (command published - odometry published) is printed too.
* **CPU**: user + system CPU time of each node process over the window, as a percentage of
  one core (psutil).

Targets (issue 5): median latency < 2 ms, p99 < 10 ms, each controller < 10 % of a core.
Exit code 0 when every target is met, 1 otherwise, 2 on a usage or start-up error.

Example::

    source install/setup.bash && python -m cdr_sim.bench_nodes --duration 15
"""

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time

from cdr_control.terrain import default_config_file
import psutil

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ['plant', 'terrain_manager', 'guidance', 'speed_controller', 'yaw_rate_controller']
CONTROLLERS = ('speed_controller', 'yaw_rate_controller')
MODULES = {
    'plant': 'cdr_sim.plant_node',
    'terrain_manager': 'cdr_control.nodes.terrain_manager_node',
    'guidance': 'cdr_control.nodes.guidance_node',
    'speed_controller': 'cdr_control.nodes.speed_controller_node',
    'yaw_rate_controller': 'cdr_control.nodes.yaw_rate_controller_node',
}
MISSION = [(0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0)]
TARGET_MEDIAN_MS = 2.0
TARGET_P99_MS = 10.0
TARGET_CONTROLLER_CPU = 10.0


def find_lib_dir(explicit=None):
    """Return the folder with the installed executables, or None."""
    candidates = [explicit] if explicit else []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(os.path.join(prefix, 'lib', 'cdr_control'))
    candidates.append(os.path.join(ROOT, 'install', 'cdr_control', 'lib', 'cdr_control'))
    for path in candidates:
        if path and all(os.access(os.path.join(path, n), os.X_OK) for n in NODES):
            return path
    return None


def node_command(name, lib_dir, params_files):
    """Return the argv that starts one node."""
    ros_args = ['--ros-args']
    for path in params_files:
        ros_args += ['--params-file', path]
    if lib_dir is None:
        code = f'import sys; from {MODULES[name]} import main; main(sys.argv)'
        return [sys.executable, '-c', code] + ros_args
    return [os.path.join(lib_dir, name)] + ros_args


def percentile(values, q):
    """Return the q-th percentile of a list of floats, q in [0, 100] (linear interpolation)."""
    if not values:
        return math.nan
    s = sorted(values)
    k = (len(s) - 1) * q / 100.0
    lo = math.floor(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def summary(values_ns):
    """Return ``{n, median_ms, p99_ms, max_ms}`` of latencies in nanoseconds."""
    ms = [v * 1e-6 for v in values_ns]
    return {'n': len(ms), 'median_ms': percentile(ms, 50), 'p99_ms': percentile(ms, 99),
            'max_ms': max(ms) if ms else math.nan}


class Probe:
    """The bench's own node: mission out; odom and commands in, with middleware times."""

    def __init__(self, context):
        from cdr_control.nodes import common
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from nav_msgs.msg import Odometry, Path
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.node = Node('bench_nodes', context=context)
        self.measuring = False
        self.odom = {}            # stamp -> source_timestamp of the odometry
        self.cmd = {'thrust': {}, 'torque': {}}    # stamp -> (source, received) timestamps
        self.odom_count = 0
        deep = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Odometry, 'odom', self._on_odom,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.BEST_EFFORT))
        self.node.create_subscription(WrenchStamped, 'cmd/thrust', self._on_cmd('thrust'), deep)
        self.node.create_subscription(WrenchStamped, 'cmd/torque', self._on_cmd('torque'), deep)
        self.path_pub = self.node.create_publisher(Path, 'waypoints', common.LATCHED_QOS)
        path = Path()
        path.header.frame_id = 'odom'
        for x, y in MISSION:
            ps = PoseStamped()
            ps.header.frame_id = 'odom'
            ps.pose.position.x, ps.pose.position.y = x, y
            ps.pose.orientation.w = 1.0
            path.poses.append(ps)
        self.path = path

    @staticmethod
    def _key(msg):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_odom(self, msg, info):
        self.odom_count += 1
        if self.measuring:
            self.odom[self._key(msg)] = info['source_timestamp']

    def _on_cmd(self, name):
        def callback(msg, info):
            if self.measuring:
                self.cmd[name][self._key(msg)] = (info['source_timestamp'],
                                                  info['received_timestamp'])
        return callback

    def latencies(self, name):
        """Return (end-to-end, controller-side) latencies [ns] of one command topic."""
        total, inside = [], []
        for stamp, source in self.odom.items():
            got = self.cmd[name].get(stamp)
            if got is not None:
                total.append(got[1] - source)
                inside.append(got[0] - source)
        return total, inside


def run(args):
    """Run the benchmark; return (report dict, exit code)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    params = [default_config_file('ground.yaml')] + list(args.params_file or [])
    lib_dir = None if args.from_source else find_lib_dir(args.lib_dir)
    if lib_dir is None and not args.from_source:
        print('error: installed executables not found (source install/setup.bash, pass '
              '--lib-dir, or use --from-source)', file=sys.stderr)
        return None, 2
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    if args.from_source:
        env['PYTHONPATH'] = ROOT + os.pathsep + env.get('PYTHONPATH', '')
    os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    procs = {}
    logs = {}
    context = rclpy.context.Context()
    rclpy.init(context=context)
    probe = Probe(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe.node)
    code = 0
    report = None
    try:
        for name in NODES:
            logs[name] = open(os.path.join(args.log_dir, name + '.log'), 'w')
            procs[name] = subprocess.Popen(node_command(name, lib_dir, params), env=env,
                                           stdout=logs[name], stderr=subprocess.STDOUT,
                                           start_new_session=True)
        # Wait for the graph: odometry flowing, then the mission, then the warm-up.
        deadline = time.monotonic() + args.startup_timeout
        while probe.odom_count < 20:
            executor.spin_once(timeout_sec=0.05)
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{name} exited with {p.returncode} at start '
                                       f'(log: {logs[name].name})')
            if time.monotonic() > deadline:
                raise RuntimeError('no odometry within the start-up timeout')
        probe.path_pub.publish(probe.path)
        end = time.monotonic() + args.warmup
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        ps = {name: psutil.Process(p.pid) for name, p in procs.items()}
        cpu0 = {name: sum(pr.cpu_times()[:2]) for name, pr in ps.items()}
        t0 = time.monotonic()
        probe.measuring = True
        end = t0 + args.duration
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        probe.measuring = False
        elapsed = time.monotonic() - t0
        cpu = {name: 100.0 * (sum(pr.cpu_times()[:2]) - cpu0[name]) / elapsed
               for name, pr in ps.items()}
        end = time.monotonic() + 0.5           # the last commands in flight
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        report = {'duration_s': elapsed, 'odom_messages': len(probe.odom),
                  'cpu_percent_of_one_core': cpu, 'latency': {},
                  'executables': lib_dir or 'source tree', 'params_file': params}
        for topic in ('thrust', 'torque'):
            total, inside = probe.latencies(topic)
            report['latency'][f'cmd/{topic}'] = dict(summary(total),
                                                     controller_side=summary(inside))
        ok = True
        for topic, lat in report['latency'].items():
            ok = ok and lat['median_ms'] < TARGET_MEDIAN_MS and lat['p99_ms'] < TARGET_P99_MS
            ok = ok and lat['n'] >= 0.9 * report['odom_messages']
        ok = ok and all(cpu[c] < TARGET_CONTROLLER_CPU for c in CONTROLLERS)
        report['targets_met'] = ok
        code = 0 if ok else 1
    except RuntimeError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    finally:
        exits = stop(procs)
        for f in logs.values():
            f.close()
        executor.remove_node(probe.node)
        probe.node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    if report is not None:
        report['exit_codes'] = exits
        for name, rc in exits.items():
            if rc != 0:
                with open(os.path.join(args.log_dir, name + '.log')) as f:
                    report.setdefault('failed_logs', {})[name] = f.read()[-4000:]
    return report, code


def stop(procs, timeout=10.0):
    """Stop every started process with SIGINT (SIGKILL after ``timeout``); return exits."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    exits = {}
    for name, p in procs.items():
        try:
            exits[name] = p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            exits[name] = p.wait()
    return exits


def print_report(report, stream=sys.stdout):
    """Print the report as a table."""
    w = stream.write
    w(f"odometry messages measured: {report['odom_messages']} in "
      f"{report['duration_s']:.1f} s ({report['executables']})\n\n")
    w('latency odom -> command     n    median     p99      max   '
      '(controller side: median / p99)\n')
    for topic, lat in report['latency'].items():
        inside = lat['controller_side']
        w(f"  {topic:<22} {lat['n']:5d} {lat['median_ms']:7.3f} ms {lat['p99_ms']:6.3f} ms "
          f"{lat['max_ms']:6.2f} ms   ({inside['median_ms']:.3f} / {inside['p99_ms']:.3f} ms)"
          '\n')
    w(f'  targets: median < {TARGET_MEDIAN_MS:g} ms, p99 < {TARGET_P99_MS:g} ms\n\n')
    w('CPU (% of one core)\n')
    for name, value in report['cpu_percent_of_one_core'].items():
        mark = ''
        if name in CONTROLLERS:
            mark = '  (target < 10 %)'
        w(f'  {name:<22} {value:6.1f} %{mark}\n')
    w(f"\nexit codes on SIGINT: {report.get('exit_codes')}\n")
    for name, text in report.get('failed_logs', {}).items():
        w(f'--- end of the log of {name}:\n{text}\n')
    w(f"targets met: {'yes' if report['targets_met'] else 'NO'}\n")


def build_parser():
    """Return the command-line parser."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    p.add_argument('--duration', type=float, default=15.0, help='measuring window [s]')
    p.add_argument('--warmup', type=float, default=3.0, help='after the mission starts [s]')
    p.add_argument('--startup-timeout', type=float, default=30.0)
    p.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID') or 22))
    p.add_argument('--params-file', action='append',
                   help='extra params file after config/ground.yaml (repeatable)')
    p.add_argument('--lib-dir', help='folder of the installed executables')
    p.add_argument('--from-source', action='store_true',
                   help="run each node's main() from this source tree")
    p.add_argument('--log-dir', default=None, help='node logs (default: a temporary folder)')
    p.add_argument('--json', help='also write the report to this file')
    return p


def main(argv=None):
    """Entry point: run, print, exit with 0 (targets met), 1 (missed) or 2 (error)."""
    import tempfile
    args = build_parser().parse_args(argv)
    if args.log_dir is None:
        args.log_dir = tempfile.mkdtemp(prefix='bench_nodes-')
    os.makedirs(args.log_dir, exist_ok=True)
    report, code = run(args)
    if report is not None:
        print_report(report)
        print(f'node logs: {args.log_dir}')
        if args.json:
            with open(args.json, 'w') as f:
                json.dump(report, f, indent=2)
    return code


if __name__ == '__main__':
    sys.exit(main())
