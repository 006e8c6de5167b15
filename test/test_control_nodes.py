# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The guidance and controller nodes: parameters, malformed input, stale input, the loop."""

import json
import math
import os
import subprocess
import sys

from cdr_control.geometry import yaw_to_quaternion
from cdr_control.nodes import common
from cdr_control.nodes._runner import StartupError
from cdr_control.nodes.guidance_node import GuidanceNode
from cdr_control.nodes.speed_controller_node import SpeedControllerNode
from cdr_control.nodes.yaw_rate_controller_node import YawRateControllerNode
from cdr_sim.dynamics import ground_parameters, Plant
from conftest import ROOT
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, String

NODES = {'guidance': GuidanceNode, 'speed_controller': SpeedControllerNode,
         'yaw_rate_controller': YawRateControllerNode}
SIM = [Parameter('use_sim_time', value=True)]


@pytest.fixture
def context(monkeypatch):
    """Give each test its own rclpy context on this helper's DDS domain (12)."""
    monkeypatch.setenv('ROS_DOMAIN_ID', '12')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def overrides(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Harness:
    """Nodes under test plus a probe node that owns the simulated clock and the topics."""

    def __init__(self, context, *nodes):
        self.nodes = list(nodes)
        self.probe = Node('probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        for n in self.nodes + [self.probe]:
            self.executor.add_node(n)
        p = self.probe
        self.clock_pub = p.create_publisher(Clock, '/clock', 10)
        self.odom_pub = p.create_publisher(Odometry, 'odom', common.SENSOR_PUB_QOS)
        self.pose_pub = p.create_publisher(PoseStamped, 'setpoint/pose', common.STREAM_QOS)
        self.twist_pub = p.create_publisher(TwistStamped, 'setpoint/twist', common.STREAM_QOS)
        self.path_pub = p.create_publisher(Path, 'waypoints', common.LATCHED_QOS)
        self.thrust, self.torque, self.diag, self.progress, self.done = [], [], [], [], []
        self.setpoints = []
        p.create_subscription(WrenchStamped, 'cmd/thrust', self.thrust.append, 100)
        p.create_subscription(WrenchStamped, 'cmd/torque', self.torque.append, 100)
        p.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 100)
        p.create_subscription(String, 'guidance/progress',
                              lambda m: self.progress.append(json.loads(m.data)),
                              common.LATCHED_QOS)
        p.create_subscription(Bool, 'guidance/done', lambda m: self.done.append(m.data),
                              common.LATCHED_QOS)
        p.create_subscription(TwistStamped, 'setpoint/twist', self.setpoints.append, 100)
        self.t_ns = 0

    def spin(self, count=5):
        for _ in range(count):
            self.executor.spin_once(timeout_sec=0.002)

    def spin_until(self, predicate, tries=400):
        for _ in range(tries):
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return predicate()

    def advance(self, seconds=0.01):
        self.t_ns += int(round(seconds * 1e9))
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(self.t_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def stamp(self, msg):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.t_ns, 1_000_000_000)

    def odom(self, x=0.0, y=0.0, yaw=0.0, u=0.0, v=0.0, r=0.0, quaternion=None):
        msg = Odometry()
        self.stamp(msg)
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion if quaternion is not None else yaw_to_quaternion(yaw)
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.angular.z = float(u), float(v), float(r)
        self.odom_pub.publish(msg)

    def setpoint(self, yaw=0.0, speed=1.0, yaw_rate=0.0):
        pose = PoseStamped()
        self.stamp(pose)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = yaw_to_quaternion(yaw)
        self.pose_pub.publish(pose)
        twist = TwistStamped()
        self.stamp(twist)
        twist.twist.linear.x, twist.twist.angular.z = float(speed), float(yaw_rate)
        self.twist_pub.publish(twist)

    def path(self, points):
        msg = Path()
        msg.header.frame_id = 'odom'
        for x, y in points:
            ps = PoseStamped()
            ps.pose.position.x, ps.pose.position.y = float(x), float(y)
            ps.pose.orientation.w = 1.0
            msg.poses.append(ps)
        self.path_pub.publish(msg)

    def statuses(self, name):
        return [s for a in self.diag for s in a.status if s.name == name]

    def close(self):
        for n in self.nodes + [self.probe]:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()


# --------------------------------------------------------------------------------------------
# Parameters

BAD_RUN_TIME = [
    ('guidance', 'law', 'pure_pursuit', 'must be one of flos|los|alos|elos'),
    ('guidance', 'rate_hz', 0.0, 'must be in (0, 1000]'),
    ('guidance', 'rate_hz', 2000.0, 'out of range'),
    ('guidance', 'desired_speed', 3.0, 'below speed_bound'),
    ('guidance', 'desired_speed', 0.0, 'must be > 0'),
    ('guidance', 'speed_bound', 1.5, 'below speed_bound'),
    ('guidance', 'yaw_rate_bound', -1.0, 'out of range'),
    ('guidance', 'lookahead', float('nan'), 'out of range'),
    ('guidance', 'flos.exponent', 1.0, 'must be in (0, 1)'),
    ('guidance', 'flos.l2', 0.0, 'must be > 0'),
    ('guidance', 'waypoints', [0.0, 0.0, 5.0], 'even length'),
    ('guidance', 'waypoints', [1.0, 2.0], 'at least 2 points'),
    ('guidance', 'waypoints', [0.0, 0.0, 0.0, 0.0], 'waypoints'),
    ('guidance', 'waypoints', [0.0, 0.0, 5.0, float('inf')], 'finite'),
    ('guidance', 'at_end', 'park', 'must be one of stop|hold|loop'),
    ('guidance', 'frame_id', 'map', 'read-only'),
    ('guidance', 'desired_speed', 'fast', 'Wrong parameter type'),
    ('guidance', 'desired_speed', 3, 'below speed_bound'),
    ('speed_controller', 'law', 'lqr', 'must be one of asmibc|asmibc_no_adapt|ibc|smc|pid'),
    ('speed_controller', 'speed_bound', 0.0, 'must be > 0'),
    ('speed_controller', 'max_thrust', -5.0, 'out of range'),
    ('speed_controller', 'mass', float('inf'), 'must be a finite number'),
    ('speed_controller', 'asmibc.k_u1', 0.0, 'must be > 0'),
    ('speed_controller', 'asmibc.gamma_u', -1.0, 'out of range'),
    ('speed_controller', 'pid.k_i', -0.1, 'out of range'),
    ('speed_controller', 'input_timeout', 0.0, 'must be > 0'),
    ('speed_controller', 'watchdog_rate_hz', 5000.0, 'out of range'),
    ('speed_controller', 'diagnostics_rate_hz', 0.0, 'must be in (0, 50]'),
    ('yaw_rate_controller', 'law', 'mpc', 'must be one of'),
    ('yaw_rate_controller', 'yaw_rate_bound', 0.0, 'must be > 0'),
    ('yaw_rate_controller', 'inertia', -0.1, 'out of range'),
    ('yaw_rate_controller', 'asmibc.k_hr', 0.0, 'must be > 0'),
    ('yaw_rate_controller', 'smc.phi', float('nan'), 'out of range'),
    ('yaw_rate_controller', 'pid.k_d', -1.0, 'out of range'),
    ('yaw_rate_controller', 'bound_rate', 0.0, 'must be > 0'),
]


@pytest.mark.parametrize('node_name, name, value, reason', BAD_RUN_TIME)
def test_bad_run_time_value_is_refused_with_its_reason_and_the_old_value_kept(
        context, node_name, name, value, reason):
    node = NODES[node_name](context=context)
    try:
        before = node.get_parameter(name).value
        kept = dict(node.params.values)
        bound = getattr(getattr(node, 'controller', None), 'bound_target', None)
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert reason in result.reason, result.reason
        if 'Wrong parameter type' not in reason:      # rclpy's type check names no parameter
            assert name in result.reason or 'read-only' in result.reason, result.reason
        assert node.get_parameter(name).value == before
        assert node.params.values == kept
        if bound is not None:
            assert node.controller.bound_target == bound
    finally:
        node.destroy_node()


BAD_START = [
    ('guidance', {'rate_hz': 0.0}, "parameter 'rate_hz' = 0.0 refused: must be in (0, 1000]"),
    ('guidance', {'desired_speed': 2.0, 'speed_bound': 1.5},
     "parameter 'desired_speed' = 2.0 refused: must be below speed_bound = 1.5"),
    ('guidance', {'law': 'foo'}, "parameter 'law' = 'foo' refused: must be one of"),
    ('guidance', {'flos.exponent': 1.5}, "parameter 'flos.exponent' = 1.5 refused: must be in"),
    ('guidance', {'waypoints': [0.0, 0.0, 1.0]}, "parameter 'waypoints' refused: "),
    ('guidance', {'desired_speed': 2}, "parameter 'desired_speed' = 2 refused: must be a "
     'floating-point number (write 2.0)'),
    ('speed_controller', {'speed_bound': -2.5},
     "parameter 'speed_bound' = -2.5 refused: must be > 0"),
    ('speed_controller', {'asmibc.k_hu': 0.0},
     "parameter 'asmibc.k_hu' = 0.0 refused: must be > 0"),
    ('speed_controller', {'law': 'lqr'}, "parameter 'law' = 'lqr' refused: must be one of"),
    ('yaw_rate_controller', {'max_torque': 0.0},
     "parameter 'max_torque' = 0.0 refused: must be > 0"),
    ('yaw_rate_controller', {'watchdog_rate_hz': 1e4},
     "parameter 'watchdog_rate_hz' = 10000.0 refused: must be in (0, 1000]"),
]


@pytest.mark.parametrize('node_name, values, message', BAD_START)
def test_bad_start_value_stops_the_node_with_one_line(context, node_name, values, message):
    with pytest.raises(StartupError) as info:
        NODES[node_name](context=context, parameter_overrides=overrides(**values))
    text = str(info.value)
    assert text.startswith(message), text
    assert '\n' not in text


def test_params_file_error_exits_2_with_one_line(tmp_path):
    params = tmp_path / 'bad.yaml'
    params.write_text('speed_controller:\n  ros__parameters:\n    speed_bound: 0.0\n')
    code = ('import sys; from cdr_control.nodes.speed_controller_node import main; '
            'main(sys.argv)')
    proc = subprocess.run([sys.executable, '-c', code, '--ros-args', '--params-file',
                           str(params)], capture_output=True, text=True, timeout=30,
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=ROOT, ROS_DOMAIN_ID='12',
                                             ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == ["error: parameter 'speed_bound' = 0.0 refused: must be > 0"], lines


@pytest.mark.parametrize('domain', ['ground', 'water'])
def test_the_domain_files_start_every_node(context, domain):
    path = f'{ROOT}/config/{domain}.yaml'
    rclpy_args = ['--ros-args', '--params-file', path]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, args=rclpy_args)
    try:
        nodes = [cls(context=ctx) for cls in NODES.values()]
        bound = {'ground': 2.5, 'water': 1.5}[domain]
        assert nodes[0].params['desired_speed'] == {'ground': 2.0, 'water': 1.0}[domain]
        assert nodes[1].controller.bound == bound
        assert nodes[2].controller.bound == bound
        for n in nodes:
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_good_run_time_changes_are_applied(context):
    g = GuidanceNode(context=context, parameter_overrides=overrides(
        waypoints=[0.0, 0.0, 10.0, 0.0]))
    s = SpeedControllerNode(context=context)
    y = YawRateControllerNode(context=context)
    try:
        # A domain change as the terrain manager sends it: one atomic set per node.
        assert g.set_parameters_atomically(overrides(
            desired_speed=1.0, speed_bound=1.5, yaw_rate_bound=1.5)).successful
        assert (g._guidance.desired_speed, g._guidance.yaw_rate_bound) == (1.0, 1.5)
        # ... and back: desired_speed 2.0 is only valid together with the new bound.
        assert not g.set_parameters([Parameter('desired_speed', value=2.0)])[0].successful
        assert g.set_parameters_atomically(overrides(
            desired_speed=2.0, speed_bound=2.5, yaw_rate_bound=2.5)).successful
        assert g._guidance.desired_speed == 2.0
        # An integer for a floating-point parameter (ros2 param set ... 1) is taken as 1.0.
        assert g.set_parameters([Parameter('lookahead', value=3)])[0].successful
        assert g.get_parameter('lookahead').value == 3.0 and g._guidance.lookahead == 3.0
        assert g.set_parameters([Parameter('flos.observer_gain', value=0.8)])[0].successful
        assert g._guidance.observer_gain == 0.8
        assert g.set_parameters([Parameter('law', value='alos')])[0].successful
        assert type(g._guidance).__name__ == 'ALOSGuidance'
        assert g._guidance.desired_speed == 2.0
        assert g.progress()['state'] == 'stale'         # a mission, no odometry yet
        # A new mission through the parameter, then an empty list cancels it.
        assert g.set_parameters([Parameter('waypoints', value=[0, 0, 5, 5])])[0].successful
        assert g.progress()['mission'] == 2 and g.progress()['n_waypoints'] == 2
        assert g.set_parameters([Parameter('waypoints', value=[])])[0].successful
        assert g._guidance is None and g.progress()['state'] == 'idle'
        # The controllers: a bound is followed smoothly, the limit changes in place.
        before = s.controller
        assert s.set_parameters_atomically(overrides(speed_bound=1.5,
                                                     max_thrust=15.0)).successful
        assert s.controller is before
        assert s.controller.bound_target == 1.5 and s.controller.bound == 2.5
        assert s.controller.max_output == 15.0
        assert y.set_parameters([Parameter('yaw_rate_bound', value=1.5)])[0].successful
        assert y.controller.bound_target == 1.5
        # A new law re-creates the controller and keeps the bound's progress.
        assert y.set_parameters([Parameter('law', value='pid')])[0].successful
        assert type(y.controller).__name__ == 'YawPID'
        assert y.controller.bound == 2.5 and y.controller.bound_target == 1.5
        assert s.set_parameters([Parameter('asmibc.k_u1', value=12.0)])[0].successful
        assert s.controller.k1 == 12.0
    finally:
        for n in (g, s, y):
            n.destroy_node()


def test_domain_change_through_the_parameter_service(context):
    from rclpy.parameter_client import AsyncParameterClient
    g = GuidanceNode(context=context)
    h = Harness(context, g)
    try:
        client = AsyncParameterClient(h.probe, 'guidance')
        assert h.spin_until(lambda: client.services_are_ready(), tries=2000)
        future = client.set_parameters_atomically(overrides(desired_speed=1.0,
                                                            speed_bound=1.5))
        h.executor.spin_until_future_complete(future, timeout_sec=5.0)
        assert future.result().result.successful
        assert g.params['speed_bound'] == 1.5
        future = client.set_parameters(overrides(speed_bound=0.5))
        h.executor.spin_until_future_complete(future, timeout_sec=5.0)
        result = future.result().results[0]
        assert not result.successful and 'below speed_bound = 0.5' in result.reason
        assert g.params['speed_bound'] == 1.5
    finally:
        h.close()


# --------------------------------------------------------------------------------------------
# Malformed and stale input


def test_malformed_messages_are_dropped_and_no_output_is_nan(context):
    s = SpeedControllerNode(context=context, parameter_overrides=SIM)
    y = YawRateControllerNode(context=context, parameter_overrides=SIM)
    g = GuidanceNode(context=context, parameter_overrides=SIM + overrides(
        waypoints=[0.0, 0.0, 20.0, 0.0]))
    h = Harness(context, s, y, g)
    try:
        h.spin(20)
        assert h.spin_until(lambda: h.progress and h.progress[-1]['mission'] == 1)

        def good(n):
            for _ in range(n):
                h.advance(0.01)
                h.odom(x=1.0, y=0.5, yaw=0.1, u=1.0, r=0.05)
                h.setpoint(yaw=0.0, speed=1.5, yaw_rate=0.0)
                h.spin(4)

        good(40)
        assert h.spin_until(lambda: not s._stale and not y._stale)
        good(5)
        n_thrust = len(h.thrust)
        bad = []
        for kind in ('nan_position', 'zero_quaternion', 'nan_quaternion', 'nan_twist'):
            h.advance(0.01)
            bad.append(h.t_ns)
            if kind == 'nan_position':
                h.odom(x=float('nan'))
            elif kind == 'zero_quaternion':
                h.odom(quaternion=(0.0, 0.0, 0.0, 0.0))
            elif kind == 'nan_quaternion':
                h.odom(quaternion=(0.0, 0.0, float('nan'), 1.0))
            else:
                h.odom(u=float('nan'))
            h.spin(8)
        h.spin(40)          # let the guidance's last tick pass (its setpoints share the topic)
        # Malformed setpoints and a one-point / degenerate mission.
        twist = TwistStamped()
        twist.twist.linear.x = float('nan')
        h.twist_pub.publish(twist)
        pose = PoseStamped()
        pose.pose.orientation.w = 0.0                  # a zero quaternion (default is w = 1)
        h.pose_pub.publish(pose)
        h.spin(10)
        h.advance(0.01)
        h.odom(x=1.0, y=0.5, yaw=0.1, u=1.0, r=0.05)
        h.path([(3.0, 3.0)])
        assert h.spin_until(lambda: g._warner.counts.get('path') == 1)
        h.path([(3.0, 3.0), (3.0, 3.0)])
        assert h.spin_until(lambda: y._warner.counts.get('pose') == 1
                            and s._warner.counts.get('twist') == 1
                            and g._warner.counts.get('path') == 2), (
            y._warner.counts, s._warner.counts, g._warner.counts)
        good(5)
        assert h.spin_until(lambda: len(h.thrust) >= n_thrust + 5)
        for msgs in (h.thrust, h.torque):
            assert not any(stamp_ns(m) in bad for m in msgs), 'a malformed odom caused a command'
            values = [m.wrench.force.x for m in msgs] + [m.wrench.torque.z for m in msgs]
            assert all(math.isfinite(v) for v in values)
        assert s._warner.counts['odom'] == 4 and y._warner.counts['odom'] == 4
        assert s._warner.counts['twist'] == 1 and y._warner.counts['twist'] == 1
        assert y._warner.counts['pose'] == 1
        assert g._warner.counts['path'] == 2
        assert g._mission == 1 and g._points == [(0.0, 0.0), (20.0, 0.0)]
        assert s._sp_twist[0] == 1.5            # the NaN setpoint never replaced it
        ours = [m for m in h.setpoints if m.header.frame_id == 'odom']   # the guidance's
        assert ours
        for m in ours:
            assert math.isfinite(m.twist.linear.x) and math.isfinite(m.twist.angular.z)
        # The last commands are finite and not zero: the loop is still running.
        assert h.thrust[-1].wrench.force.x != 0.0 and h.torque[-1].wrench.torque.z != 0.0
    finally:
        h.close()


def test_stale_input_gives_zero_command_and_error_then_a_clean_resume(context):
    s = SpeedControllerNode(context=context, parameter_overrides=SIM + overrides(
        input_timeout=0.2, diagnostics_rate_hz=5.0))
    y = YawRateControllerNode(context=context, parameter_overrides=SIM + overrides(
        input_timeout=0.2, diagnostics_rate_hz=5.0))
    h = Harness(context, s, y)
    try:
        h.spin(20)

        def run(seconds, setpoints=True, speed=1.4):
            for _ in range(int(round(seconds / 0.01))):
                h.advance(0.01)
                h.odom(yaw=0.2, u=speed, r=0.1)
                if setpoints:
                    h.setpoint(yaw=0.0, speed=1.5, yaw_rate=0.0)
                h.spin(4)

        run(1.5)
        assert not s._stale and not y._stale
        # The speed error e_u = 1.4 - 1.5 (unsaturated) winds up the adaptive estimates.
        assert abs(s.controller.diagnostics()['disturbance_estimate']) > 0.1
        assert abs(y.controller.diagnostics()['disturbance_estimate']) > 0.01
        assert h.thrust[-1].wrench.force.x > 1.0
        # Setpoints stop (odometry goes on): within timeout + one watchdog period, zero.
        mark = len(h.thrust)
        t_stop = h.t_ns
        run(0.8, setpoints=False)
        assert s._stale and y._stale
        first_zero = next(m for m in h.thrust[mark:] if m.wrench.force.x == 0.0)
        assert 0.2 <= (stamp_ns(first_zero) - t_stop) * 1e-9 <= 0.2 + 0.1 + 0.011
        thrust = [m.wrench.force.x for m in h.thrust[mark:]]
        torque = [m.wrench.torque.z for m in h.torque[mark:]]
        assert thrust[-3:] == [0.0] * 3 and torque[-3:] == [0.0] * 3
        assert s.controller.diagnostics()['disturbance_estimate'] == 0.0
        assert y.controller.diagnostics()['disturbance_estimate'] == 0.0
        h.spin(20)
        errors = [st for st in h.statuses('speed_controller') if st.level == common.ERROR]
        assert errors and 'stale input (no twist)' in errors[-1].message
        assert any(st.level == common.ERROR and 'no pose, no twist' in st.message
                   for st in h.statuses('yaw_rate_controller'))
        # Odometry stops too, with the clock going on: still zero commands, from the watchdog.
        mark = len(h.thrust)
        for _ in range(30):
            h.advance(0.01)
            h.spin(3)
        assert h.spin_until(lambda: len(h.thrust) > mark)
        assert all(m.wrench.force.x == 0.0 for m in h.thrust[mark:])
        # Inputs return: the loop resumes from a reset state (no wound-up estimate).
        mark = len(h.thrust)
        run(0.3)
        assert not s._stale and not y._stale
        resumed = [m for m in h.thrust[mark:] if m.wrench.force.x != 0.0]
        assert resumed, 'no command after the inputs returned'
        # First step after the resume: dt = 0, eta_hat = 0: F = m (-(k1 + slide) e) exactly
        # as a fresh controller computes it.
        from cdr_control.control import make_speed_controller
        fresh = make_speed_controller('asmibc')
        np.testing.assert_allclose(resumed[0].wrench.force.x, fresh.update(1.4, 1.5, 0.0))
        eta = abs(s.controller.diagnostics()['disturbance_estimate'])
        assert 0.0 < eta < 0.4 * 30.0 * 0.1 * 2.0       # at most ~0.3 s of adaptation
        h.spin(20)
        assert h.statuses('speed_controller')[-1].level == common.OK
    finally:
        h.close()


def test_bound_guard_and_latency_parameters_reach_the_controllers(context):
    y = YawRateControllerNode(context=context, parameter_overrides=SIM)
    s = SpeedControllerNode(context=context, parameter_overrides=SIM + overrides(
        bound_guard=False, latency=0.03))
    try:
        assert y.controller.bound_guard is True and y.controller.latency == 0.0
        assert s.controller.bound_guard is False and s.controller.latency == 0.03
        assert y.set_parameters([Parameter('latency', value=0.04)])[0].successful
        assert y.controller.latency == 0.04 and y.controller.bound_guard is True
        assert not y.set_parameters([Parameter('latency', value=-0.01)])[0].successful
        # The baselines stay the paper's: no guard for IBC whatever the parameter says.
        assert y.set_parameters([Parameter('law', value='ibc')])[0].successful
        assert y.controller.bound_guard is False and y.controller.latency == 0.04
    finally:
        y.destroy_node()
        s.destroy_node()


def test_a_restarted_controller_on_the_water_waits_for_the_water_section(context):
    """
    Launched with the ground section while terrain/mode says water: zero until the water set.

    Then control resumes within the water limit, and a later change of terrain/mode (a
    normal domain switch) does not hold the commands up again.
    """
    y = YawRateControllerNode(context=context, parameter_overrides=SIM + overrides(
        domain='ground', yaw_rate_bound=2.5, max_torque=12.5, diagnostics_rate_hz=10.0))
    h = Harness(context, y)
    mode_pub = h.probe.create_publisher(String, 'terrain/mode', common.LATCHED_QOS)
    try:
        mode_pub.publish(String(data='water'))
        h.spin(20)

        def run(seconds):
            for _ in range(int(round(seconds / 0.01))):
                h.advance(0.01)
                h.odom(yaw=0.5, r=0.0)                   # 0.5 rad off: a large torque
                h.setpoint(yaw=0.0, yaw_rate=0.0)
                h.spin(4)
            h.spin(20)

        run(0.6)
        assert y.domain_gated()
        assert h.torque and all(m.wrench.torque.z == 0.0 for m in h.torque)
        gated = [st for st in h.statuses('yaw_rate_controller') if st.level == common.WARN]
        assert gated and 'zero command' in gated[-1].message
        assert {v.key: v.value for v in gated[-1].values}['domain_gated'] == 'true'
        # The terrain manager sets the water section: control within the water limit.
        result = y.set_parameters_atomically([
            Parameter('domain', value='water'), Parameter('yaw_rate_bound', value=1.5),
            Parameter('max_torque', value=7.5)])
        assert result.successful
        mark = len(h.torque)
        run(0.5)
        assert not y.domain_gated()
        torque = [m.wrench.torque.z for m in h.torque[mark:]]
        assert any(t != 0.0 for t in torque) and max(abs(t) for t in torque) <= 7.5
        # A later switch to the ground (normal operation): no gate, commands go on.
        mode_pub.publish(String(data='ground'))
        mark = len(h.torque)
        run(0.3)
        assert not y.domain_gated()
        assert all(m.wrench.torque.z != 0.0 for m in h.torque[mark + 2:])
    finally:
        h.close()


def test_the_domain_gate_waits_for_terrain_mode_at_most_domain_wait(context):
    s = SpeedControllerNode(context=context, parameter_overrides=SIM + overrides(
        domain='ground', domain_wait=0.3))
    h = Harness(context, s)
    try:
        h.spin(20)
        t0 = None
        for _ in range(80):
            h.advance(0.01)
            t0 = h.t_ns if t0 is None else t0
            h.odom(u=1.0)
            h.setpoint(speed=1.5)
            h.spin(4)
        h.spin(20)
        # No terrain manager: zero until 0.3 s after the first odometry the node received
        # (on a loaded machine the first few may be lost before the match), then control.
        deadline = s._gate_deadline_ns
        assert deadline is not None and deadline >= t0 + int(0.3e9) - 1
        stamps = [(stamp_ns(m) - deadline) * 1e-9 for m in h.thrust if m.wrench.force.x != 0.0]
        zeros = [(stamp_ns(m) - deadline) * 1e-9 for m in h.thrust if m.wrench.force.x == 0.0]
        assert stamps and -1e-6 <= stamps[0] <= 0.1, stamps[:3]
        assert zeros and max(zeros) < stamps[0]
        assert not s.domain_gated()
    finally:
        h.close()


def test_the_domain_gate_stays_off_when_the_mode_agrees_first(context):
    s = SpeedControllerNode(context=context, parameter_overrides=SIM + overrides(
        domain='ground'))
    h = Harness(context, s)
    mode_pub = h.probe.create_publisher(String, 'terrain/mode', common.LATCHED_QOS)
    try:
        mode_pub.publish(String(data='ground'))
        h.spin(20)
        assert h.spin_until(lambda: s._terrain_mode == 'ground')
        mode_pub.publish(String(data='water'))      # a switch before the section arrives
        assert h.spin_until(lambda: s._terrain_mode == 'water')
        for _ in range(50):
            h.advance(0.01)
            h.odom(u=1.0)
            h.setpoint(speed=1.5)
            h.spin(4)
        h.spin(20)
        assert not s.domain_gated()
        assert h.thrust and h.thrust[-1].wrench.force.x > 0.0
    finally:
        h.close()


@pytest.mark.parametrize('jump', [-1.0, 2.0])
def test_a_lasting_clock_jump_keeps_the_loop_commanding(context, jump):
    """
    /clock moves by ``jump`` s and goes on from there (a restarted clock source).

    The timers follow the jump and the watchdog judges the inputs on the new clock: the
    controllers go on commanding (no stale period longer than one input timeout) and every
    command is finite and within its limit.
    """
    s = SpeedControllerNode(context=context, parameter_overrides=SIM + overrides(
        input_timeout=0.2))
    y = YawRateControllerNode(context=context, parameter_overrides=SIM + overrides(
        input_timeout=0.2))
    h = Harness(context, s, y)
    try:
        h.spin(20)

        def run(seconds):
            for _ in range(int(round(seconds / 0.01))):
                h.advance(0.01)
                h.odom(yaw=0.2, u=1.4, r=0.1)
                h.setpoint(yaw=0.0, speed=1.5, yaw_rate=0.0)
                h.spin(4)

        run(1.0)
        assert h.thrust and h.thrust[-1].wrench.force.x > 1.0
        mark_thrust, mark_torque = len(h.thrust), len(h.torque)
        h.t_ns += int(jump * 1e9)
        t_new = h.t_ns
        run(1.0)
        h.spin(40)

        def on_new_clock(msgs):
            # Commands of the old clock may still arrive after the mark: the new clock's
            # begin where the stamps step by the jump.
            stamps = [stamp_ns(m) for m in msgs]
            first = next(i for i in range(1, len(stamps))
                         if (stamps[i] - stamps[i - 1]) * jump > 0.5e9 * abs(jump))
            return msgs[first:]

        thrust = on_new_clock(h.thrust[mark_thrust - 1:])
        torque = on_new_clock(h.torque[mark_torque - 1:])
        assert all(stamp_ns(m) >= t_new for m in thrust + torque)
        for msgs, axis in ((thrust, 'force'), (torque, 'torque')):
            values = [getattr(m.wrench, axis).x if axis == 'force' else m.wrench.torque.z
                      for m in msgs]
            nonzero = [m for m, v in zip(msgs, values) if v != 0.0]
            assert nonzero, f'no {axis} command on the new clock'
            # Any zero spell (a stale verdict on the jump) is shorter than one input timeout.
            assert (stamp_ns(nonzero[0]) - t_new) * 1e-9 <= 0.2 + 0.1, axis
            assert len(nonzero) >= 0.9 * len(values), (axis, values)
            assert all(math.isfinite(v) for v in values)
        assert max(abs(m.wrench.force.x) for m in thrust) <= s.controller.max_output
        assert max(abs(m.wrench.torque.z) for m in torque) <= y.controller.max_output
        assert not s._stale and not y._stale
    finally:
        h.close()


# --------------------------------------------------------------------------------------------
# The closed loop: guidance + both controllers + a plant, on a simulated clock


def test_closed_loop_follows_a_two_segment_mission(context):
    sim = SIM + overrides(diagnostics_rate_hz=2.0)
    g = GuidanceNode(context=context, parameter_overrides=sim + overrides(
        waypoints=[0.0, 0.0, 10.0, 0.0, 10.0, 10.0], at_end='stop'))
    s = SpeedControllerNode(context=context, parameter_overrides=sim)
    y = YawRateControllerNode(context=context, parameter_overrides=sim)
    h = Harness(context, g, s, y)
    plant = Plant(ground_parameters(), state=(0.0, 1.0, 0.0, 0.0, 0.0, 0.0), seed=1)
    try:
        h.spin(20)
        log = []
        waits = []
        thrust = torque = 0.0
        for _ in range(1400):
            h.advance(0.01)
            x, yy, psi, u, v, r = plant.odometry()
            h.odom(x, yy, psi, u, v, r)
            t = h.t_ns

            def both():
                return (h.thrust and stamp_ns(h.thrust[-1]) == t
                        and h.torque and stamp_ns(h.torque[-1]) == t)

            ok = h.spin_until(both, tries=60)
            waits.append(ok)
            if h.thrust:
                thrust = h.thrust[-1].wrench.force.x
            if h.torque:
                torque = h.torque[-1].wrench.torque.z
            assert math.isfinite(thrust) and math.isfinite(torque)
            for _ in range(10):
                plant.step(thrust, torque, 0.001)
            log.append((t * 1e-9,) + tuple(plant.state))
            if h.done and h.done[-1] and h.progress[-1]['state'] == 'done' and \
                    abs(plant.state[3]) < 0.05:
                break
        arr = np.array(log)
        # Nearly every step got both commands for its own odometry (the loop kept pace).
        assert np.mean(waits[20:]) > 0.95
        assert h.done[-1] is True
        segments = [p['segment'] for p in h.progress if p['mission'] == 1]
        assert segments[0] == 0 and 1 in segments
        # First leg (y = 0): the 1 m initial offset settles before x = 6 m.
        leg1 = arr[(arr[:, 1] > 6.0) & (arr[:, 1] < 9.5) & (arr[:, 2] < 1.0)]
        assert len(leg1) > 50
        assert np.max(np.abs(leg1[:, 2])) < 0.05
        # Second leg (x = 10): the corner overshoot (~0.2 m) settles within ~6 m.
        leg2 = arr[(arr[:, 2] > 6.5) & (arr[:, 2] < 9.8)]
        assert len(leg2) > 50
        assert np.max(np.abs(leg2[:, 1] - 10.0)) < 0.02
        # The mission ends at the last waypoint, the robot at rest: u_d = 0 from there on, so
        # it brakes over 2^2 / (2 * 25 N / 6.5 kg) = 0.52 m past it, on the line.
        assert abs(arr[-1, 1] - 10.0) < 0.02 and 10.0 < arr[-1, 2] < 10.8
        assert abs(arr[-1, 4]) < 0.05
        # Speed and yaw rate stayed inside the ground bounds.
        assert np.max(np.abs(arr[:, 4])) < 2.5 and np.max(np.abs(arr[:, 6])) < 2.5
        h.spin(30)
        diag = h.statuses('guidance')
        assert diag and {'cross_track_error', 'sideslip_estimate', 'segment'} <= {
            kv.key for kv in diag[-1].values}
    finally:
        h.close()
