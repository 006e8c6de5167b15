# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The mavlink_bridge node end to end: ROS topics and services <-> the simulated FC."""

import math
import os
import signal
import socket
import subprocess
import sys
import time

from cdr_control.geometry import quaternion_to_yaw, ssa
from cdr_control.nodes import common
from cdr_control.nodes.mavlink_bridge_node import MavlinkBridgeNode
from cdr_sim.fake_fc import FakeFlightController
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool, Trigger

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOMAIN = 11


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def ros(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN))
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    executor = SingleThreadedExecutor(context=ctx)
    yield ctx, executor
    executor.shutdown()
    rclpy.try_shutdown(context=ctx)


def spin_until(executor, predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if predicate():
            return True
    return predicate()


def status_of(diags, name):
    for array in reversed(diags):
        for st in array.status:
            if st.name == name:
                return st
    return None


def values(st):
    return {kv.key: kv.value for kv in st.values}


def test_bridge_node_with_the_fake_fc(ros):
    ctx, executor = ros
    port = free_port()
    node = MavlinkBridgeNode(context=ctx, parameter_overrides=[
        Parameter('connection', value=f'udpin:127.0.0.1:{port}'),
        Parameter('diagnostics_period', value=0.2)])
    fc = FakeFlightController(connection=f'udpout:127.0.0.1:{port}', start=(3.0, 4.0, 0.7))
    fc.start()
    probe = rclpy.create_node('probe', context=ctx)
    odoms, imus, diags = [], [], []
    probe.create_subscription(Odometry, 'odom', odoms.append, common.SENSOR_SUB_QOS)
    probe.create_subscription(Imu, 'imu/data', imus.append, common.SENSOR_SUB_QOS)
    probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    thrust_pub = probe.create_publisher(WrenchStamped, 'cmd/thrust', common.STREAM_QOS)
    torque_pub = probe.create_publisher(WrenchStamped, 'cmd/torque', common.STREAM_QOS)
    arm_client = probe.create_client(SetBool, '/mavlink_bridge/arm')
    mode_client = probe.create_client(Trigger, '/mavlink_bridge/set_mode')
    executor.add_node(node)
    executor.add_node(probe)
    try:
        # Odometry in ENU with the start pose; IMU with +g up.
        assert spin_until(executor, lambda: len(odoms) >= 3 and imus, 10.0), 'no odom'
        o = odoms[-1]
        assert (o.header.frame_id, o.child_frame_id) == ('odom', 'base_link')
        assert o.pose.pose.position.x == pytest.approx(3.0, abs=1e-4)
        assert o.pose.pose.position.y == pytest.approx(4.0, abs=1e-4)
        q = o.pose.pose.orientation
        assert quaternion_to_yaw(q.x, q.y, q.z, q.w) == pytest.approx(0.7, abs=1e-5)
        assert imus[-1].linear_acceleration.z == pytest.approx(9.80665, abs=0.05)

        # Arming waits for the COMMAND_ACK without blocking the executor.
        assert arm_client.wait_for_service(timeout_sec=5.0)
        n_odom = len(odoms)
        future = arm_client.call_async(SetBool.Request(data=True))
        assert spin_until(executor, future.done, 5.0)
        assert future.result().success and future.result().message == 'arm: ACCEPTED'
        assert fc.armed and len(odoms) >= n_odom

        # Commands: F_u 10 N, T_r 0.125 N m (a gentle left turn) at 50 Hz for 1 s.
        t_end = time.monotonic() + 1.0
        yaw0 = quaternion_to_yaw(q.x, q.y, q.z, q.w)
        while time.monotonic() < t_end:
            thrust, torque = WrenchStamped(), WrenchStamped()
            thrust.wrench.force.x = 10.0
            torque.wrench.torque.z = 0.125
            thrust_pub.publish(thrust)
            torque_pub.publish(torque)
            spin_until(executor, lambda: False, 0.02)
        assert fc.inputs == pytest.approx((0.4, -0.01))
        assert fc.last_command[1] == (0, -10, 400, 0)
        spin_until(executor, lambda: False, 0.1)
        o = odoms[-1]
        assert o.twist.twist.linear.x > 0.0 and o.twist.twist.angular.z > 0.0
        q = o.pose.pose.orientation
        # About +0.6 rad in 1 s (r' = 0.01 x 12.5 / 0.108 rad/s^2): turned left, not wrapped.
        assert 0.05 < ssa(quaternion_to_yaw(q.x, q.y, q.z, q.w) - yaw0) < 2.5
        # The armed flag comes from the FC's 1 Hz HEARTBEAT: wait for the first one after
        # the arm (up to 3 heartbeat periods on a loaded machine).

        def link_says_armed():
            st = status_of(diags, 'mavlink_bridge: link')
            return st is not None and values(st).get('armed') == 'true'
        spin_until(executor, link_says_armed, 3.0)
        st = status_of(diags, 'mavlink_bridge: link')
        assert st is not None and st.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN)
        assert values(st)['state'] == 'up' and values(st)['armed'] == 'true'

        # Commands stop: the fail-safe sends neutral and reports ERROR.
        assert spin_until(executor, lambda: fc.inputs == (0.0, 0.0), 1.0)
        spin_until(executor, lambda: False, 0.5)
        st = status_of(diags, 'mavlink_bridge: command')
        assert st.level == DiagnosticStatus.ERROR and 'fail-safe' in st.message

        # A NaN command is never forwarded.
        bad, good = WrenchStamped(), WrenchStamped()
        bad.wrench.force.x = math.nan
        good.wrench.torque.z = 0.5
        t_nan = time.monotonic()
        for _ in range(10):
            thrust_pub.publish(bad)
            torque_pub.publish(good)
            spin_until(executor, lambda: False, 0.02)
        assert all((h[2], h[3]) == (0.0, 0.0) for h in fc.history if h[0] > t_nan)
        spin_until(executor, lambda: False, 0.3)
        st = status_of(diags, 'mavlink_bridge: command')
        assert values(st)['gate'] == 'non_finite'

        # Parameters: a bad value is refused with a reason; the mode parameter is applied.
        result = node.set_parameters([Parameter('max_thrust', value=-1.0)])[0]
        assert not result.successful and 'max_thrust' in result.reason
        result = node.set_parameters([Parameter('mixing', value='skid')])[0]
        assert not result.successful and 'rc_override' in result.reason
        result = node.set_parameters([Parameter('mode', value='HOLD')])[0]
        assert result.successful
        assert spin_until(executor, lambda: fc.mode == 'HOLD', 3.0)
        node.set_parameters([Parameter('mode', value='MANUAL')])
        future = mode_client.call_async(Trigger.Request())
        assert spin_until(executor, future.done, 5.0)
        assert future.result().success and fc.mode == 'MANUAL'
    finally:
        executor.remove_node(probe)
        executor.remove_node(node)
        node.destroy_node()
        probe.destroy_node()
        fc.stop()


def test_arm_without_autopilot_reports_link_down(ros):
    ctx, executor = ros
    node = MavlinkBridgeNode(context=ctx, parameter_overrides=[
        Parameter('connection', value=f'udpin:127.0.0.1:{free_port()}')])
    probe = rclpy.create_node('probe2', context=ctx)
    client = probe.create_client(SetBool, '/mavlink_bridge/arm')
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(SetBool.Request(data=True))
        assert spin_until(executor, future.done, 3.0)
        assert not future.result().success and 'LINK_DOWN' in future.result().message
    finally:
        executor.remove_node(probe)
        executor.remove_node(node)
        node.destroy_node()
        probe.destroy_node()


@pytest.mark.parametrize('params_file, sig', [('ground.yaml', signal.SIGINT),
                                              ('mavlink.yaml', signal.SIGTERM)])
def test_process_with_package_params_and_no_autopilot(ros, params_file, sig):
    ctx, executor = ros
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    cmd = [sys.executable, '-m', 'cdr_control.nodes.mavlink_bridge_node', '--ros-args',
           '--params-file', os.path.join(ROOT, 'config', params_file),
           '-p', f'connection:=udpin:127.0.0.1:{free_port()}']
    probe = rclpy.create_node('probe3', context=ctx)
    diags = []
    probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    executor.add_node(probe)
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        got = spin_until(executor, lambda: status_of(diags, 'mavlink_bridge: link')
                         is not None, 20.0)
        assert proc.poll() is None, proc.stderr.read()
        assert got, 'no diagnostics from the bridge'
        st = status_of(diags, 'mavlink_bridge: link')
        assert st.level == DiagnosticStatus.ERROR and st.message.startswith('link down')
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        executor.remove_node(probe)
        probe.destroy_node()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and 'Traceback' not in out, err
