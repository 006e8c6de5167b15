# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The plant node: odometry, commands (stale ones count as zero), /clock, terrain, params."""

import math
import re
import time

from cdr_control.geometry import quaternion_to_yaw
from cdr_control.nodes._runner import StartupError
from cdr_sim.plant_node import PlantNode
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def context():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def plant(context, **overrides):
    return PlantNode(context=context,
                     parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


class Bench:
    """The plant and a probe node that listens to it and sends commands."""

    def __init__(self, context, node, odom=True):
        self.node = node
        self.probe = Node('probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.executor.add_node(self.probe)
        self.odom = []
        self.clock = []
        self.terrain = []
        if odom:
            self.probe.create_subscription(Odometry, 'odom', self.odom.append, 50)
        self.probe.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(
                (time.monotonic(), m.clock.sec + 1e-9 * m.clock.nanosec)), 50)
        self.probe.create_subscription(String, 'sim/terrain',
                                       lambda m: self.terrain.append(m.data), LATCHED)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.thrust = self.probe.create_publisher(WrenchStamped, 'cmd/thrust', qos)
        self.torque = self.probe.create_publisher(WrenchStamped, 'cmd/torque', qos)

    def spin(self, seconds, each=None, until=None):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if each is not None:
                each()
            self.executor.spin_once(timeout_sec=0.005)
            if until is not None and until():
                return True
        return False

    def command(self, thrust=0.0, torque=0.0):
        msg = WrenchStamped()
        msg.wrench.force.x = float(thrust)
        self.thrust.publish(msg)
        msg = WrenchStamped()
        msg.wrench.torque.z = float(torque)
        self.torque.publish(msg)

    def close(self):
        for n in (self.node, self.probe):
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()


def test_publishes_odometry_at_the_odom_rate_and_a_still_robot_stays_still(context):
    bench = Bench(context, plant(context, **{'initial.x': 3.0, 'initial.y': -2.0,
                                             'initial.yaw': 0.7}))
    try:
        assert bench.spin(3.0, until=lambda: len(bench.odom) >= 60)
        msg = bench.odom[-1]
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                           for m in bench.odom[5:]])
        # 100 Hz of simulated time (here the wall clock): median spacing 10 ms.
        np.testing.assert_allclose(np.median(np.diff(stamps)), 0.01, atol=2e-3)
        # No command, no disturbance: the robot does not move at all.
        for m in bench.odom:
            p = m.pose.pose
            np.testing.assert_allclose([p.position.x, p.position.y], [3.0, -2.0])
            np.testing.assert_allclose(
                quaternion_to_yaw(p.orientation.x, p.orientation.y, p.orientation.z,
                                  p.orientation.w), 0.7)
            t = m.twist.twist
            np.testing.assert_allclose([t.linear.x, t.linear.y, t.angular.z], [0.0, 0.0, 0.0])
        assert bench.node.plant.time > 0.5
    finally:
        bench.close()


def test_zero_command_keeps_the_robot_still(context):
    bench = Bench(context, plant(context))
    try:
        bench.spin(1.0, each=lambda: bench.command(0.0, 0.0))
        assert bench.node.plant.time > 0.5
        np.testing.assert_allclose(bench.node.plant.state, (0.0,) * 6)
        assert bench.node._thrust_ns is not None     # the commands were received
    finally:
        bench.close()


def test_hold_until_commanded_keeps_the_start_state_until_a_non_zero_command(context):
    # The cross-domain scenario's ground disturbances (surge -0.5, yaw +5 on average) would
    # move a free robot within a second (test_scenario_gives_pose_water_and_disturbances).
    bench = Bench(context, plant(context, scenario='cross_domain', hold_until_commanded=True))
    try:
        start = bench.node.plant.state
        bench.spin(0.8, each=lambda: bench.command(0.0, 0.0))    # zeros do not release it
        assert bench.node.plant.time > 0.4
        np.testing.assert_array_equal(bench.node.plant.state, start)
        _, _, values = bench.node._status()
        assert values['holding'] is True and values['held_seconds'] > 0.4
        t_release = bench.node.plant.time
        bench.spin(1.0, each=lambda: bench.command(6.5, 0.0))
        assert bench.node._status()[2]['holding'] is False
        assert bench.node.plant.time > t_release + 0.4
        assert bench.node.plant.state[3] > 0.1                   # it drives now
    finally:
        bench.close()


def test_thrust_accelerates_and_stale_commands_count_as_zero(context):
    bench = Bench(context, plant(context, command_timeout=0.2))
    try:
        # 6.5 N on 6.5 kg on the ground (no drag): u grows at 1 m/s^2 while commanded.
        bench.spin(1.0, each=lambda: bench.command(6.5, 0.0))
        u_commanded = bench.node.plant.state[3]
        t_commanded = bench.node.plant.time
        assert 0.5 < u_commanded < 1.2
        assert u_commanded <= t_commanded + 1e-9          # at most 1 m/s^2 since t = 0
        # Silence: after command_timeout the thrust counts as zero; on the ground without
        # drag the speed then stays where it was (it grew for at most 0.2 s more).
        bench.spin(1.0)
        u_after = bench.node.plant.state[3]
        assert u_commanded <= u_after <= u_commanded + 0.2 + 0.05
        assert bench.node.plant.applied_thrust == 0.0
        assert bench.node.stale_steps > 0
        status, message, _ = bench.node._status()
        assert 'no fresh cmd/thrust' in message
        u_before = bench.node.plant.state[3]
        bench.spin(0.5)
        np.testing.assert_allclose(bench.node.plant.state[3], u_before, atol=1e-9)
    finally:
        bench.close()


def test_torque_turns_the_robot_counter_clockwise(context):
    bench = Bench(context, plant(context))
    try:
        bench.spin(0.8, each=lambda: bench.command(0.0, 0.108))   # 1 rad/s^2 about +z
        psi, r = bench.node.plant.state[2], bench.node.plant.state[5]
        assert r > 0.3 and psi > 0.05
    finally:
        bench.close()


def test_malformed_commands_are_dropped(context):
    bench = Bench(context, plant(context))
    try:
        bench.spin(0.5, each=lambda: bench.command(math.nan, 0.0))
        assert bench.node.warner.counts.get('cmd/thrust', 0) >= 1
        assert bench.node._thrust_ns is None
        np.testing.assert_allclose(bench.node.plant.state, (0.0,) * 6)
    finally:
        bench.close()


@pytest.mark.parametrize('lockstep', [True, False])
def test_lockstep_waits_for_the_answer_to_the_last_odometry(context, lockstep):
    bench = Bench(context, plant(context, lockstep=lockstep, lockstep_timeout=5.0))
    answering = [True]

    def answer(odom):
        if answering[0]:
            msg = WrenchStamped()
            msg.header.stamp = odom.header.stamp        # as the controllers do
            msg.wrench.force.x = 1.0
            bench.thrust.publish(msg)
    bench.probe.create_subscription(Odometry, 'odom', answer, 50)
    try:
        bench.spin(0.8)
        t0 = bench.node.plant.time
        assert t0 > 0.3 and bench.node._thrust_ns is not None
        answering[0] = False
        bench.spin(1.0)
        advanced = bench.node.plant.time - t0
        if lockstep:
            # No answer to the last odometry: the plant holds (a tick at most).
            assert advanced <= 0.011, advanced
            assert bench.node.lockstep_waits > 0
        else:
            assert advanced > 0.5, advanced
    finally:
        bench.close()


@pytest.mark.parametrize('factor', [1.0, 3.0])
def test_clock_advances_at_the_requested_factor(context, factor):
    # Only /clock is listened to: at 3x the odometry alone would be 300 callbacks/s more.
    bench = Bench(context, plant(context, publish_clock=True, real_time_factor=factor),
                  odom=False)
    try:
        bench.spin(2.0)
        samples = [(w, s) for w, s in bench.clock if w > bench.clock[0][0] + 0.3]
        (w0, s0), (w1, s1) = samples[0], samples[-1]
        np.testing.assert_allclose((s1 - s0) / (w1 - w0), factor, rtol=0.1)
        sims = [s for _, s in bench.clock]
        assert all(b >= a for a, b in zip(sims, sims[1:]))         # never backwards
        # Odometry is stamped with the simulated time.
        stamp = bench.node._odom.header.stamp
        assert abs(stamp.sec + 1e-9 * stamp.nanosec - bench.node.plant.time) < 0.011
        assert abs(sims[-1] - bench.node.plant.time) < 0.011 * factor + 0.02
    finally:
        bench.close()


def test_sim_terrain_follows_the_plant_terrain_map(context):
    lake = '[[1.0, -10.0], [30.0, -10.0], [30.0, 10.0], [1.0, 10.0]]'
    bench = Bench(context, plant(context, water_polygons=[lake], **{'initial.u': 2.0}))
    try:
        assert bench.spin(3.0, until=lambda: bench.terrain[-1:] == ['water'])
        assert bench.terrain[0] == 'ground'
        x = bench.node.plant.state[0]
        assert x > 1.0
        assert bench.node.plant.domain == 'water'
        # A fixed domain overrides the map (and a run-time change is applied at once).
        [result] = bench.node.set_parameters([Parameter('domain', value='ground')])
        assert result.successful, result.reason
        assert bench.spin(1.0, until=lambda: bench.terrain[-1:] == ['ground'])
    finally:
        bench.close()


def test_scenario_gives_pose_water_and_disturbances(context):
    node = plant(context, scenario='cross_domain')
    try:
        assert len(node.terrain_map) == 1
        assert node.terrain_map.domain_at(30.0, 0.0) == 'water'
        # Ground surge disturbance of the paper (mean -0.5 m/s^2): a still robot drifts
        # backwards.
        node.integrate(1000)
        assert node.plant.state[3] < -0.3
    finally:
        node.destroy_node()


def test_parameter_disturbance_and_current(context):
    node = plant(context, **{'disturbance.ground.u.mean': -0.5, 'disturbance.ground.u.std': 0.1,
                             'domain': 'water', 'current.north': 0.3, 'seed': 4})
    try:
        node.integrate(1000)
        x, y, _, u, _, _ = node.plant.state
        assert abs(u) < 1e-12            # the ground disturbance does not act on water
        np.testing.assert_allclose(y, 0.3, atol=1e-6)      # carried by the current
        _, _, _, u_og, v_og, _ = node.plant.odometry()
        np.testing.assert_allclose([u_og, v_og], [0.0, 0.3], atol=1e-9)
    finally:
        node.destroy_node()


BAD_START_VALUES = [
    ('odom_rate_hz', 0.0, r'in \(0, 1000\]'),
    ('odom_rate_hz', 5000.0, r'in \(0, 1000\]'),
    ('step', 0.1, r'in \[1e-05, 0.01\]'),
    ('tick_period', 0.0105, r'whole multiple of step'),
    ('command_timeout', 0.0, r'must be > 0'),
    ('command_timeout', 1, r'floating-point'),
    ('real_time_factor', 2.0, r'must be 1 without publish_clock'),
    ('real_time_factor', -1.0, r'in \(0, 100\]'),
    ('domain', 'air', r'must be one of map\|ground\|water'),
    ('water_polygons', ['[[0, 0], [1, 1], [1, 0], [0, 1]]'], r'self-intersecting'),
    ('scenario', 'nowhere', r'cannot read scenario .nowhere.'),
    ('scenario', 'speed', r'must be a mission scenario'),
    ('disturbance.water.r.std', -1.0, r'must be >= 0'),
    ('initial.x', math.nan, r'finite'),
    ('ground_params_file', '/nonexistent.yaml', r'cannot read'),
    ('max_catch_up', 0, r'in \[1, 100\]'),
    ('max_lag', 0.0, r'must be > 0'),
    ('lockstep_timeout', 0.0, r'must be > 0'),
]


@pytest.mark.parametrize('name, value, reason', BAD_START_VALUES)
def test_invalid_start_value_stops_the_node_with_one_line(context, name, value, reason):
    with pytest.raises(StartupError, match=reason) as info:
        plant(context, **{name: value})
    assert '\n' not in str(info.value) and name in str(info.value)


@pytest.mark.parametrize('body, reason', [
    ('    model:\n      m1: -6.5\n', r'model\.m1: must be > 0'),
    ('    model:\n      m1: 6.5\n      X_uu: -1.0\n', r'X_uu: must be >= 0'),
    ('    model:\n      mass: 6.5\n', r'mass: unknown model parameter'),
    ('    model:\n      m1: fast\n', r'm1 = .fast. must be a number'),
    ('    drive:\n      efficiency: 1.5\n', r'efficiency must be in \(0, 1\]'),
])
def test_invalid_model_in_the_params_file_stops_the_node(context, tmp_path, body, reason):
    path = tmp_path / 'water.yaml'
    path.write_text('plant:\n  ros__parameters:\n' + body)
    with pytest.raises(StartupError, match=reason) as info:
        plant(context, water_params_file=str(path))
    assert '\n' not in str(info.value) and 'water_params_file' in str(info.value)


def test_models_come_from_both_params_files(context, tmp_path):
    path = tmp_path / 'water.yaml'
    path.write_text('plant:\n  ros__parameters:\n    model:\n      m1: 9.0\n      m2: 9.0\n'
                    '      m3: 0.2\n    drive:\n      efficiency: 0.5\n')
    node = plant(context, water_params_file=str(path))
    try:
        water = node.plant.parameters('water')
        assert (water.m1, water.m2, water.m3) == (9.0, 9.0, 0.2)
        np.testing.assert_allclose([water.k1, water.k2, water.k3], [1.0, -1.0, 0.0])
        np.testing.assert_allclose(node.plant.drive_limits('water').efficiency, 0.5)
        ground = node.plant.parameters('ground')
        np.testing.assert_allclose([ground.m1, ground.lateral_grip], [6.5, 50.0])  # config
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name, value, reason', [
    ('odom_rate_hz', -5.0, r'out of range|in \(0, 1000\]'),
    ('domain', 'space', r'map\|ground\|water'),
    ('water_polygons', ['[[0, 0], [1, 0]]'], r'at least 3 vertices'),
    ('step', 0.002, r'read-only|read only'),
    ('command_timeout', math.inf, r'finite|out of range'),
])
def test_invalid_run_time_value_is_refused_and_the_old_value_kept(context, name, value,
                                                                  reason):
    node = plant(context)
    try:
        old = node.get_parameter(name).value
        [result] = node.set_parameters([Parameter(name, value=value)])
        assert not result.successful and re.search(reason, result.reason), result.reason
        assert node.get_parameter(name).value == old
    finally:
        node.destroy_node()
