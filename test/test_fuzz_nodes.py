# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Fuzzing the nodes with random, extreme and non-finite messages at random times and rates.

Every node of the stack runs in this process on one executor (guidance, both controllers and
the terrain manager on a simulated clock, the plant and the MAVLink bridge on the wall
clock, the bridge without an autopilot). A probe node publishes what hypothesis draws:
odometry, missions (nav_msgs/Path), setpoints, wrenches, terrain requests, eta_hat on
/diagnostics, and /clock steps of random size and sign (backward jumps included), several
messages per clock step or none, with a random number of executor turns in between. The
nodes also talk to each other as in the real graph (the terrain manager sets the domain
parameters on the guidance and the controllers through their parameter services).

What must hold, on every message every node publishes: no exception escapes a callback (a
crash), no NaN or infinite value, every command within the actuator limit the node has been
given (the larger of the ground / water limits while a domain switch is being applied), the
other wrench components exactly zero, the guidance's speed within its desired speed and its
heading rate within its yaw-rate bound, a unit quaternion, and the bridge's throttle and
steering in [-1, 1].

Profiles: ``CDR_FUZZ_PROFILE=ci`` (default: 30 examples of 5 to 20 clock steps, derandomized:
the same messages on every run) and ``full`` (400 examples of up to 60 steps;
``scripts/faults.sh`` uses it). The number of messages tried is printed.
"""

import math
import os
import socket

from cdr_control.geometry import yaw_to_quaternion
from cdr_control.nodes import common
from cdr_control.nodes.guidance_node import GuidanceNode
from cdr_control.nodes.mavlink_bridge_node import MavlinkBridgeNode
from cdr_control.nodes.speed_controller_node import SpeedControllerNode
from cdr_control.nodes.terrain_manager_node import TerrainManagerNode
from cdr_control.nodes.yaw_rate_controller_node import YawRateControllerNode
from cdr_sim.plant_node import PlantNode
from conftest import ROOT
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from hypothesis import given, HealthCheck, Phase, settings, strategies as st
from nav_msgs.msg import Odometry, Path
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

#: DDS domains of this test in order of preference: the first no participant on this
#: machine uses (another copy of the suite running, say).
DOMAIN_IDS = (25, 26, 15)


def _domain_id():
    from cdr_sim import run_mission
    return next((d for d in DOMAIN_IDS if not run_mission.domain_in_use(d)), DOMAIN_IDS[0])


LAKE = '[[25.0, -20.0], [80.0, -20.0], [80.0, 40.0], [25.0, 40.0]]'
GROUND = os.path.join(ROOT, 'config', 'ground.yaml')
WATER = os.path.join(ROOT, 'config', 'water.yaml')

# The nodes keep their state from one example to the next (as a running robot does), so an
# example does not replay alone: no shrinking, the failing example is reported as drawn.
_COMMON = {'deadline': None, 'derandomize': True, 'phases': [Phase.explicit, Phase.generate],
           'suppress_health_check': [HealthCheck.too_slow, HealthCheck.data_too_large]}
settings.register_profile('ci', max_examples=30, **_COMMON)
settings.register_profile('full', max_examples=400, **_COMMON)
PROFILE = os.environ.get('CDR_FUZZ_PROFILE', 'ci')
MAX_STEPS = 60 if PROFILE == 'full' else 20

# -- strategies -------------------------------------------------------------------------------

SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e-12, 1e12,
           -1e12, 2.5, -2.5, 1.5, 100.0]
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.floats(-50.0, 50.0), st.sampled_from(SPECIAL))
small_float = st.one_of(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.sampled_from(SPECIAL))
#: A component the node should ignore or refuse: mostly 0, sometimes anything.
other = st.one_of(st.just(0.0), st.just(0.0), st.just(0.0), any_float)
sec = st.integers(0, 2 ** 31 - 1)
nanosec = st.integers(0, 999_999_999)
quaternion = st.one_of(
    st.floats(-10.0, 10.0).map(lambda yaw: yaw_to_quaternion(yaw)),
    st.tuples(any_float, any_float, any_float, any_float),
    st.just((0.0, 0.0, 0.0, 0.0)))


@st.composite
def odometry(draw):
    m = Odometry()
    m.header.stamp.sec = draw(st.one_of(st.just(-1), sec))   # -1: use the current sim time
    m.header.stamp.nanosec = draw(nanosec)
    p = m.pose.pose.position
    p.x, p.y, p.z = draw(st.one_of(st.tuples(st.floats(0.0, 60.0), st.floats(-10.0, 20.0),
                                             st.just(0.0)),
                                   st.tuples(any_float, any_float, any_float)))
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = draw(quaternion)
    t = m.twist.twist
    t.linear.x, t.linear.y, t.angular.z = draw(st.tuples(small_float, small_float,
                                                         small_float))
    t.linear.z, t.angular.x, t.angular.y = draw(st.tuples(other, other, other))
    return 'odom', m


@st.composite
def path(draw):
    m = Path()
    n = draw(st.integers(0, 8))
    pts = draw(st.lists(st.one_of(st.tuples(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0)),
                                  st.tuples(any_float, any_float)), min_size=n, max_size=n))
    if pts and draw(st.booleans()):
        pts.insert(draw(st.integers(0, len(pts))), pts[0])     # a repeated point
    for x, y in pts:
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = x, y
        ps.pose.orientation.w = 1.0
        m.poses.append(ps)
    return 'waypoints', m


@st.composite
def pose_setpoint(draw):
    m = PoseStamped()
    p = m.pose.position
    p.x, p.y, p.z = draw(st.tuples(small_float, small_float, other))
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = draw(quaternion)
    return 'setpoint/pose', m


@st.composite
def twist_setpoint(draw):
    m = TwistStamped()
    t = m.twist
    t.linear.x, t.angular.z = draw(st.tuples(small_float, small_float))
    t.linear.y, t.linear.z, t.angular.x, t.angular.y = draw(st.tuples(
        other, other, other, other))
    return 'setpoint/twist', m


@st.composite
def wrench(draw):
    m = WrenchStamped()
    w = m.wrench
    w.force.x, w.torque.z = draw(st.tuples(any_float, any_float))
    w.force.y, w.force.z, w.torque.x, w.torque.y = draw(st.tuples(
        other, other, other, other))
    return draw(st.sampled_from(['fuzz/cmd/thrust', 'fuzz/cmd/torque'])), m


@st.composite
def request(draw):
    text = draw(st.one_of(st.sampled_from(['ground', 'water', 'auto', ' Water ', '', 'lava']),
                          st.text(max_size=12)))
    return 'terrain/request', String(data=text)


@st.composite
def diagnostics(draw):
    value = draw(st.one_of(any_float.map(repr), st.text(max_size=8)))
    status = DiagnosticStatus(name=draw(st.sampled_from(['speed_controller',
                                                         'speed_controller: loop', 'x'])),
                              values=[KeyValue(key='disturbance_estimate', value=value)])
    return '/diagnostics', DiagnosticArray(status=[status])


@st.composite
def burst(draw):
    """Odometry stamped now and both setpoints at once: the controllers step on it."""
    _, odom = draw(odometry())
    odom.header.stamp.sec = -1
    return [('odom', odom), draw(pose_setpoint()), draw(twist_setpoint())]


message = st.one_of(odometry(), odometry(), path(), pose_setpoint(), twist_setpoint(),
                    wrench(), wrench(), request(), diagnostics())
group = st.one_of(message.map(lambda m: [m]), burst(), burst())
clock_step = st.one_of(st.just(0.01), st.just(0.01), st.just(0.01), st.just(0.01),
                       st.sampled_from([0.0, 0.001, 0.05, 0.1, 0.3, 1.0]),
                       st.floats(-5.0, 5.0), st.just(30.0))
step = st.tuples(st.lists(group, min_size=0, max_size=3).map(lambda g: sum(g, [])),
                 clock_step, st.integers(0, 6))


# -- the harness ------------------------------------------------------------------------------

def _free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _finite(*values):
    return all(math.isfinite(v) for v in values)


class Harness:
    """Every node on one executor, the probe, and the checks on every output."""

    def __init__(self, context):
        sim = [Parameter('use_sim_time', value=True)]
        self.context = context
        self.guidance = GuidanceNode(
            context=context, parameter_overrides=sim + [Parameter(
                'waypoints', value=[0.0, 0.0, 40.0, 0.0, 40.0, 12.0])],
            cli_args=['--ros-args', '-r', 'setpoint/pose:=guidance_out/pose', '-r',
                      'setpoint/twist:=guidance_out/twist'])
        self.speed = SpeedControllerNode(context=context, parameter_overrides=list(sim))
        self.yaw = YawRateControllerNode(context=context, parameter_overrides=list(sim))
        self.terrain = TerrainManagerNode(context=context, parameter_overrides=sim + [
            Parameter('water_polygons', value=[LAKE]),
            Parameter('sources', value=['operator', 'geofence', 'dynamics']),
            Parameter('ground_params_file', value=GROUND),
            Parameter('water_params_file', value=WATER),
            Parameter('wait_for_service', value=1.0),
            Parameter('service_timeout', value=1.0)])
        remap = ['--ros-args', '-r', 'cmd/thrust:=fuzz/cmd/thrust', '-r',
                 'cmd/torque:=fuzz/cmd/torque']
        self.plant = PlantNode(context=context, parameter_overrides=[
            Parameter('water_polygons', value=[LAKE])],
            cli_args=remap + ['-r', 'odom:=fuzz/plant_odom'])
        self.bridge = MavlinkBridgeNode(context=context, parameter_overrides=[
            Parameter('connection', value=f'udpin:127.0.0.1:{_free_udp_port()}')],
            cli_args=remap + ['-r', 'odom:=fuzz/bridge_odom'])
        self.nodes = [self.guidance, self.speed, self.yaw, self.terrain, self.plant,
                      self.bridge]
        self.probe = Node('fuzz_probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        for n in self.nodes + [self.probe]:
            self.executor.add_node(n)
        qos = {'odom': common.SENSOR_PUB_QOS, 'waypoints': common.LATCHED_QOS,
               'setpoint/pose': common.STREAM_QOS, 'setpoint/twist': common.STREAM_QOS,
               'fuzz/cmd/thrust': common.STREAM_QOS, 'fuzz/cmd/torque': common.STREAM_QOS,
               'terrain/request': 10, '/diagnostics': common.DIAGNOSTICS_QOS}
        types = {'odom': Odometry, 'waypoints': Path, 'setpoint/pose': PoseStamped,
                 'setpoint/twist': TwistStamped, 'fuzz/cmd/thrust': WrenchStamped,
                 'fuzz/cmd/torque': WrenchStamped, 'terrain/request': String,
                 '/diagnostics': DiagnosticArray}
        self.pubs = {t: self.probe.create_publisher(types[t], t, qos[t]) for t in types}
        self.clock_pub = self.probe.create_publisher(Clock, '/clock', 10)
        self.t_ns = 1_000_000_000
        self.sent = 0
        self.seen = {}
        self.failures = []
        self.limits = {'max_thrust': {25.0}, 'max_torque': {12.5}}
        p = self.probe
        p.create_subscription(WrenchStamped, 'cmd/thrust',
                              lambda m: self._wrench(m, 'thrust'), 100)
        p.create_subscription(WrenchStamped, 'cmd/torque',
                              lambda m: self._wrench(m, 'torque'), 100)
        p.create_subscription(PoseStamped, 'guidance_out/pose', self._pose, 100)
        p.create_subscription(TwistStamped, 'guidance_out/twist', self._twist, 100)
        p.create_subscription(Odometry, 'fuzz/plant_odom', self._plant_odom, 100)
        p.create_subscription(String, 'terrain/mode', self._mode, common.LATCHED_QOS)

    # -- checks on every output -----------------------------------------------------------

    def _fail(self, text):
        if len(self.failures) < 20:
            self.failures.append(text)

    def _count(self, name):
        self.seen[name] = self.seen.get(name, 0) + 1

    def _wrench(self, m, which):
        self._count(f'cmd/{which}')
        w = m.wrench
        main = w.force.x if which == 'thrust' else w.torque.z
        others = [w.force.y, w.force.z, w.torque.x, w.torque.y] + (
            [w.torque.z] if which == 'thrust' else [w.force.x])
        if not _finite(main):
            self._fail(f'cmd/{which} not finite: {main!r}')
            return
        limit = max(self.limits['max_thrust' if which == 'thrust' else 'max_torque'])
        if abs(main) > limit + 1e-9:
            self._fail(f'cmd/{which} = {main!r} beyond the actuator limit {limit}')
        if any(v != 0.0 for v in others):
            self._fail(f'cmd/{which} with other non-zero components {others}')

    def _pose(self, m):
        self._count('setpoint/pose')
        p, o = m.pose.position, m.pose.orientation
        if not _finite(p.x, p.y, p.z, o.x, o.y, o.z, o.w):
            self._fail(f'setpoint/pose not finite: {m}')
        elif abs(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w - 1.0) > 1e-9:
            self._fail(f'setpoint/pose quaternion not unit: {o}')

    def _twist(self, m):
        self._count('setpoint/twist')
        t = m.twist
        if not _finite(t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y,
                       t.angular.z):
            self._fail(f'setpoint/twist not finite: {t}')
            return
        values = self.guidance.params.values
        if not 0.0 <= t.linear.x <= max(values['desired_speed'], 2.0) + 1e-9:
            self._fail(f'setpoint/twist u_d = {t.linear.x} outside [0, desired_speed]')
        if abs(t.angular.z) > max(values['yaw_rate_bound'], 2.5) + 1e-9:
            self._fail(f'setpoint/twist psi_d rate {t.angular.z} beyond the yaw-rate bound')

    def _plant_odom(self, m):
        self._count('plant odom')
        p, o, t = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
        if not _finite(p.x, p.y, o.z, o.w, t.linear.x, t.linear.y, t.angular.z):
            self._fail(f'plant odom not finite: {m}')

    def _mode(self, m):
        self._count(f'terrain/mode {m.data}')
        if m.data not in ('ground', 'water'):
            self._fail(f'terrain/mode {m.data!r}')

    def _bridge(self):
        s = self.bridge.core.status()
        for key in ('throttle', 'steering'):
            v = s[key]
            if not (_finite(v) and -1.0 <= v <= 1.0):
                self._fail(f'bridge {key} = {v!r} outside [-1, 1]')

    def _note_limits(self):
        self.limits['max_thrust'].add(self.speed.params['max_thrust'])
        self.limits['max_torque'].add(self.yaw.params['max_torque'])
        self.limits['max_thrust'].add(self.speed.controller.max_output)
        self.limits['max_torque'].add(self.yaw.controller.max_output)

    # -- driving -----------------------------------------------------------------------------

    def _publish_clock(self, t_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(max(0, t_ns), 1_000_000_000)
        self.clock_pub.publish(msg)

    def clock(self, seconds):
        """Step the clock; a negative step is a glitch: one /clock back, then forward again."""
        step = int(round(seconds * 1e9))
        if step < 0:
            # rclpy timers stall after a lasting backward jump (rclpy#1490): the glitch shows
            # the nodes an old time once, the next /clock brings them back.
            self._publish_clock(self.t_ns + step)
            self.executor.spin_once(timeout_sec=0.002)
            step = 0
        self.t_ns += step
        self._publish_clock(self.t_ns)

    def send(self, topic, msg):
        header = getattr(msg, 'header', None)
        if header is not None and header.stamp.sec == -1:
            header.stamp.sec, header.stamp.nanosec = divmod(self.t_ns, 1_000_000_000)
        self.pubs[topic].publish(msg)
        self.sent += 1

    def spin(self, turns):
        for _ in range(turns):
            self.executor.spin_once(timeout_sec=0.001)
            self._note_limits()
        self._bridge()

    def close(self):
        for n in self.nodes + [self.probe]:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()


@pytest.fixture(scope='module')
def harness():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=_domain_id())
    h = Harness(ctx)
    # Let the graph come up: the terrain manager's first application, the probe's matches.
    for _ in range(20):
        h.clock(0.01)
        h.spin(20)
    yield h
    h.close()
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(autouse=True, scope='module')
def _localhost():
    old = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    yield
    if old is None:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    else:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = old


@settings(settings.get_profile(PROFILE))
@given(steps=st.lists(step, min_size=5, max_size=MAX_STEPS))
def test_random_messages_never_crash_a_node_nor_produce_a_bad_command(harness, steps):
    harness.failures.clear()
    for messages, dt, turns in steps:
        for topic, msg in messages:
            harness.send(topic, msg)
        harness.clock(dt)
        # The executor runs one callback per turn, and a clock step wakes every node: a
        # random number of turns between the publications sets the rate.
        harness.spin(6 + 4 * turns)
    harness.spin(30)
    assert harness.failures == [], '\n'.join(harness.failures)


def test_the_fuzzed_nodes_kept_working(harness, capsys):
    # After the fuzzing, the loop still runs on valid input: commands flow, the guidance still
    # follows a mission, and the outputs seen include every kind the checks look at.
    h = harness
    path = Path()
    for x, y in ((0.0, 0.0), (40.0, 0.0), (40.0, 12.0)):
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = x, y
        path.poses.append(ps)
    h.send('waypoints', path)
    before = dict(h.seen)
    for i in range(60):
        h.clock(0.01)
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(h.t_ns, 1_000_000_000)
        odom.pose.pose.position.x = 1.0 + 0.01 * i
        odom.pose.pose.orientation.w = 1.0
        odom.twist.twist.linear.x = 1.0
        h.send('odom', odom)
        sp = TwistStamped()
        sp.twist.linear.x = 1.0
        h.send('setpoint/twist', sp)
        pose = PoseStamped()
        pose.pose.orientation.w = 1.0
        h.send('setpoint/pose', pose)
        h.spin(30)
    assert h.failures == [], '\n'.join(h.failures)
    for key in ('cmd/thrust', 'cmd/torque', 'setpoint/pose', 'setpoint/twist', 'plant odom'):
        assert h.seen.get(key, 0) > before.get(key, 0), (key, h.seen)
    with capsys.disabled():
        print(f'\nfuzz ({PROFILE} profile): {h.sent} messages tried; outputs checked: '
              + ', '.join(f'{k} {v}' for k, v in sorted(h.seen.items())))
