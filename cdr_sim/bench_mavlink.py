"""
Benchmark of the MAVLink bridge: added latency (command in -> MAVLink out) and sustained rate.

Two measurements, both against the simulated flight controller on 127.0.0.1 (its receive
times, on the same monotonic clock as the sender's):

- ``core``: :class:`cdr_control.mavlink.bridge.BridgeCore` fed directly (no ROS): the latency
  the bridge's own loop adds, from ``set_torque`` (the pair complete) to the MANUAL_CONTROL
  frame arriving at the FC's socket;
- ``node``: the ``mavlink_bridge`` node as a separate process, commands published on
  ``cmd/thrust`` / ``cmd/torque`` by this process: latency from the ``cmd/torque`` publish
  (DDS transport included) to the frame at the FC, the sustained output rate, and the node's
  CPU use (psutil).

Each command carries a unique thrust (so a unique MANUAL_CONTROL z) and is matched to the
first frame with that value. ``--send-on-update false`` measures the tick-only mode, whose
latency is up to one command period.

``python -m cdr_sim.bench_mavlink [--duration 5] [--rate 50] [--which core,node]``
"""

import argparse
import os
import statistics
import subprocess
import sys
import time
from typing import Dict, List, Optional

from cdr_control.mavlink.bridge import BridgeConfig, BridgeCore
from cdr_sim.fake_fc import FakeFlightController

MAX_THRUST = 25.0
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _free_port() -> int:
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def thrust_for(k: int) -> float:
    """Return the thrust of command ``k``: a unique MANUAL_CONTROL z in -800..799."""
    return MAX_THRUST * (((k % 1600) - 800) / 1000.0)


def z_for(k: int) -> int:
    """Return the MANUAL_CONTROL z that command ``k`` produces."""
    return (k % 1600) - 800


def match_latencies(sent: Dict[int, float], history) -> List[float]:
    """
    Return the latencies [s] of the commands that arrived (first frame with their z).

    Parameters
    ----------
    sent : dict
        z -> send time of the command carrying it (the latest use of each z).
    history : iterable
        The FC's (receive time, type, throttle, steering) records.

    Returns
    -------
    list of float
        One latency per matched command.

    """
    seen = set()
    out = []
    for t, kind, throttle, _ in history:
        if kind != 'MANUAL_CONTROL':
            continue
        z = int(round(throttle * 1000.0))
        if z in sent and z not in seen and t >= sent[z]:
            seen.add(z)
            out.append(t - sent[z])
    return out


def summarise(name: str, lat: List[float], published: int, frames: int, duration: float,
              cpu: Optional[float] = None) -> Dict[str, float]:
    """Print and return the figures of one measurement."""
    res = {'published': published, 'matched': len(lat), 'frames_per_s': frames / duration}
    if lat:
        ms = sorted(v * 1000.0 for v in lat)
        res.update(mean_ms=statistics.fmean(ms), median_ms=statistics.median(ms),
                   p95_ms=ms[int(0.95 * (len(ms) - 1))], p99_ms=ms[int(0.99 * (len(ms) - 1))],
                   max_ms=ms[-1])
    if cpu is not None:
        res['cpu_percent'] = cpu
    line = (f'{name}: {published} commands, {len(lat)} matched, out '
            f'{res["frames_per_s"]:.1f} frames/s')
    if lat:
        line += (f'; latency mean {res["mean_ms"]:.3f} ms, median {res["median_ms"]:.3f}, '
                 f'p95 {res["p95_ms"]:.3f}, p99 {res["p99_ms"]:.3f}, max {res["max_ms"]:.3f}')
    if cpu is not None:
        line += f'; bridge CPU {cpu:.1f} % of one core'
    print(line, flush=True)
    return res


def bench_core(duration: float, rate: float, send_on_update: bool) -> Dict[str, float]:
    """Measure the BridgeCore alone (no ROS)."""
    port = _free_port()
    core = BridgeCore(BridgeConfig(connection=f'udpin:127.0.0.1:{port}',
                                   send_on_update=send_on_update))
    core.start()
    fc = FakeFlightController(connection=f'udpout:127.0.0.1:{port}', armed=True)
    fc.start()
    try:
        end = time.monotonic() + 5.0
        while core.status()['link'] != 'up' and time.monotonic() < end:
            time.sleep(0.01)
        if core.status()['link'] != 'up':
            raise RuntimeError('bridge core: link did not come up')
        sent: Dict[int, float] = {}
        period = 1.0 / rate
        t0 = time.monotonic()
        n0 = len(fc.history)
        k = 0
        next_t = t0
        while time.monotonic() - t0 < duration:
            core.set_thrust(thrust_for(k))
            sent[z_for(k)] = time.monotonic()
            core.set_torque(0.0)
            k += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        time.sleep(0.1)
        history = list(fc.history)[n0:]
        lat = match_latencies(sent, history)
        frames = sum(1 for h in history if h[0] <= t0 + duration)
        return summarise(f'core (send_on_update={send_on_update})', lat, k, frames, duration)
    finally:
        fc.stop()
        core.stop()


def bench_node(duration: float, rate: float, send_on_update: bool) -> Dict[str, float]:
    """Measure the mavlink_bridge node process through DDS."""
    import psutil
    import rclpy
    from cdr_control.nodes import common
    from geometry_msgs.msg import WrenchStamped

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cdr_control.nodes.mavlink_bridge_node', '--ros-args',
         '-p', f'connection:=udpin:127.0.0.1:{port}',
         '-p', f'send_on_update:={"true" if send_on_update else "false"}',
         '--log-level', 'warn'], env=env, cwd=ROOT,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    fc = FakeFlightController(connection=f'udpout:127.0.0.1:{port}', armed=True)
    fc.start()
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_mavlink', context=ctx)
    thrust_pub = node.create_publisher(WrenchStamped, 'cmd/thrust', common.STREAM_QOS)
    torque_pub = node.create_publisher(WrenchStamped, 'cmd/torque', common.STREAM_QOS)
    try:
        end = time.monotonic() + 30.0
        while time.monotonic() < end and (thrust_pub.get_subscription_count() < 1
                                          or torque_pub.get_subscription_count() < 1
                                          or not fc.history):
            if proc.poll() is not None:
                raise RuntimeError(f'bridge exited: {proc.stderr.read()}')
            time.sleep(0.05)
        if not fc.history:
            raise RuntimeError('bridge node: no MAVLink commands reached the FC')
        ps = psutil.Process(proc.pid)
        ps.cpu_percent(None)
        sent: Dict[int, float] = {}
        period = 1.0 / rate
        thrust, torque = WrenchStamped(), WrenchStamped()
        t0 = time.monotonic()
        n0 = len(fc.history)
        k = 0
        next_t = t0
        while time.monotonic() - t0 < duration:
            thrust.wrench.force.x = thrust_for(k)
            thrust_pub.publish(thrust)
            sent[z_for(k)] = time.monotonic()
            torque_pub.publish(torque)
            k += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        cpu = ps.cpu_percent(None)
        time.sleep(0.1)
        history = list(fc.history)[n0:]
        lat = match_latencies(sent, history)
        frames = sum(1 for h in history if h[0] <= t0 + duration)
        return summarise(f'node (send_on_update={send_on_update})', lat, k, frames,
                         duration, cpu)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        fc.stop()
        if proc.poll() is None:
            proc.send_signal(2)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


def bench_idle_cpu(seconds: float = 3.0) -> float:
    """Return the CPU use of the node with the link up and no commands (telemetry only)."""
    import psutil
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cdr_control.nodes.mavlink_bridge_node', '--ros-args',
         '-p', f'connection:=udpin:127.0.0.1:{port}', '--log-level', 'warn'],
        env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    fc = FakeFlightController(connection=f'udpout:127.0.0.1:{port}')
    fc.start()
    try:
        time.sleep(3.0)
        ps = psutil.Process(proc.pid)
        ps.cpu_percent(None)
        time.sleep(seconds)
        cpu = ps.cpu_percent(None)
    finally:
        fc.stop()
        proc.send_signal(2)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    print(f'node idle (link up, default telemetry in: 40 Hz odom, 50 Hz neutral out): CPU '
          f'{cpu:.1f} % of one core', flush=True)
    return cpu


def main(argv=None) -> int:
    """Run the benchmark and print the figures."""
    p = argparse.ArgumentParser(prog='python -m cdr_sim.bench_mavlink', description=__doc__
                                .split('\n\n')[0].strip())
    p.add_argument('--duration', type=float, default=5.0, help='seconds per measurement')
    p.add_argument('--rate', type=float, default=50.0, help='command rate [Hz]')
    p.add_argument('--which', default='core,node,idle',
                   help='comma-separated: core, node, idle')
    p.add_argument('--send-on-update', default='both', choices=('true', 'false', 'both'))
    args = p.parse_args(argv)
    modes = {'true': [True], 'false': [False], 'both': [True, False]}[args.send_on_update]
    which = {w.strip() for w in args.which.split(',') if w.strip()}
    print(f'bench_mavlink: {args.rate:g} Hz commands, {args.duration:g} s each, loopback UDP',
          flush=True)
    for mode in modes:
        if 'core' in which:
            bench_core(args.duration, args.rate, mode)
        if 'node' in which:
            bench_node(args.duration, args.rate, mode)
    if 'idle' in which:
        bench_idle_cpu()
    return 0


if __name__ == '__main__':
    sys.exit(main())
