# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Barrier edge: states driven to and beyond the speed and yaw-rate bounds.

The paper's barrier (IBLF) is a hard constraint that the law alone cannot restore once it is
broken: an outside push (a collision, a wave, a wheel slipping off a ledge) or a bound
tightened below the state at a domain switch puts the state past it. What must hold then,
for every law on both loops: the output stays finite and within the actuator limit (at the
limit, inward, while the soft-constraint fallback of ASMIBC and IBC acts), and the state
comes back inside its bound within the time the actuator authority allows, then stays
inside. Checked on the algorithm classes (every law, both signs, extreme states, repeated
seeded pushes, a bound tightened gradually and at once), on the full onboard pipeline
against the unified plant (a push on the ground, a push as the robot enters the water), and
through the controller nodes (in process, simulated clock, a plant integrated by the test in
lockstep with the commands, the domain switch made through the node's parameter service).
"""

import math
import random

from cdr_control.control import CONTROL_LAWS, make_speed_controller, make_yaw_controller
from cdr_control.geometry import quaternion_to_yaw, yaw_to_quaternion
from cdr_control.nodes import common
from cdr_control.nodes.speed_controller_node import SpeedControllerNode
from cdr_control.nodes.yaw_rate_controller_node import YawRateControllerNode
from cdr_sim import disturbances as dist
from cdr_sim.closed_loop import make_pipeline, run_mission
from cdr_sim.dynamics import ground_parameters, Plant, water_parameters
from cdr_sim.scenarios import cross_domain, MissionScenario
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.srv import SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

DT = 0.001
#: DDS domains of this test in order of preference: the first no participant on this
#: machine uses (another copy of the suite running, say).
DOMAIN_IDS = (26, 25, 15)


def _domain_id():
    from cdr_sim import run_mission
    return next((d for d in DOMAIN_IDS if not run_mission.domain_in_use(d)), DOMAIN_IDS[0])


#: Laws with the soft-constraint fallback (the others only flag the violation).
SOFT = ('asmibc', 'asmibc_no_adapt', 'ibc')
YAW = {'inertia': 0.108, 'bound': 2.5, 'limit': 12.5, 'disturbance': 5.0}
SPEED = {'mass': 6.5, 'bound': 2.5, 'limit': 25.0, 'disturbance': -0.5}


class Channel:
    """A single-channel plant (yaw: psi, r; speed: u) under one controller, at 1 kHz."""

    def __init__(self, loop, law, **kw):
        self.loop = loop
        p = YAW if loop == 'yaw' else SPEED
        self.p = p
        self.bound = kw.pop('bound', p['bound'])
        self.limit = p['limit']
        self.gain = 1.0 / (p['inertia'] if loop == 'yaw' else p['mass'])
        if loop == 'yaw':
            self.c = make_yaw_controller(law, yaw_rate_bound=self.bound, max_torque=self.limit,
                                         **kw)
        else:
            self.c = make_speed_controller(law, speed_bound=self.bound, max_thrust=self.limit,
                                           **kw)
        self.psi = 0.0
        self.x = 0.0          # the constrained state: r or u
        self.t = 0.0
        self.rate = 0.5       # yaw: psi_d rate; speed: u_d
        if loop == 'speed':
            self.rate = 2.0

    def command(self):
        if self.loop == 'yaw':
            return self.c.update(self.psi, self.x, self.rate * self.t, self.rate, DT)
        return self.c.update(self.x, self.rate, DT)

    def step(self, push=0.0):
        """One control step and one plant step; return the command."""
        u = self.command()
        a = u * self.gain + self.p['disturbance'] + push
        self.x += a * DT
        self.psi += self.x * DT
        self.t += DT
        return u


def _authority(ch):
    """Return the net acceleration the actuator has against the disturbance."""
    return ch.limit * ch.gain - abs(ch.p['disturbance'])


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['outward+', 'outward-'])
@pytest.mark.parametrize('law', CONTROL_LAWS)
@pytest.mark.parametrize('loop', ['yaw', 'speed'])
def test_a_push_beyond_the_bound_is_undone_by_every_law(loop, law, sign):
    ch = Channel(loop, law)
    bound = ch.bound
    for _ in range(1000):               # settle on the set point
        ch.step()
    # The push: an outside acceleration for 40 ms that takes the state about a bound beyond
    # its bound against the controller at its limit.
    push = (sign * 2.0 * bound - ch.x) / 0.04 + sign * ch.limit * ch.gain
    peak, first_out, back, cmds = 0.0, None, None, []
    for i in range(3000):
        pushing = i < 40
        u = ch.step(push if pushing else 0.0)
        cmds.append(u)
        assert math.isfinite(u) and abs(u) <= ch.limit + 1e-9, (i, u)
        x = ch.x
        peak = max(peak, abs(x))
        d = ch.c.diagnostics()
        if abs(x) > bound:
            first_out = i if first_out is None else first_out
            if law in SOFT:
                assert back is None or pushing, f'left the bound again at step {i}: {x}'
            if law in SOFT and not pushing:
                # The fallback: inward, and at the limit once its push k_soft (|x| - 0.9 b)
                # exceeds the authority (with a margin for the frozen eta_hat).
                assert u * x < 0.0, (i, x, u)
                if abs(x) >= 0.9 * bound + 1.5 * ch.limit * ch.gain / ch.c.k_soft:
                    assert u == pytest.approx(-math.copysign(ch.limit, x)), (i, x, u)
        elif first_out is not None and back is None and not pushing:
            back = i
        if first_out is not None and abs(x) > bound and i > first_out + 1 and law in SOFT:
            assert d['bound_violated'] and d['bound_margin'] < 0.0
    assert peak > 1.5 * bound, 'the push did not reach beyond the bound'
    assert back is not None, f'{law} did not bring {loop} back inside ({ch.x})'
    # Back inside within the time the actuator's net authority needs, plus a margin.
    need = (peak - bound) / _authority(ch)
    assert (back - 40) * DT <= 1.5 * need + 0.06, (back, need)
    # ... and tracking again.
    err = ch.x - (ch.rate if loop == 'speed' else ch.rate)
    assert abs(err) < 0.2 * bound


@pytest.mark.parametrize('law', CONTROL_LAWS)
@pytest.mark.parametrize('loop', ['yaw', 'speed'])
def test_extreme_states_give_a_finite_saturated_inward_command(loop, law):
    for x in (1.01, 2.0, 10.0, 1e6, 1e100, 1e300):
        for sign in (1.0, -1.0):
            ch = Channel(loop, law)
            ch.x = sign * x * ch.bound
            u = ch.command()
            assert math.isfinite(u) and abs(u) <= ch.limit, (x, u)
            if law in SOFT or x >= 2.0:
                assert u * sign < 0.0, (x, sign, u)       # pushes inward
            if law in SOFT and x >= 1.2:
                assert abs(u) == ch.limit, (x, u)         # at the limit
            d = ch.c.diagnostics()
            assert all(math.isfinite(v) for v in d.values() if isinstance(v, float)), d
            assert d['bound_violated'] or law not in SOFT


@pytest.mark.parametrize('law', CONTROL_LAWS)
@pytest.mark.parametrize('loop', ['yaw', 'speed'])
def test_repeated_random_pushes(loop, law):
    rng = random.Random(f'{loop}/{law}')
    ch = Channel(loop, law)
    bound = ch.bound
    pushes = []
    t = 1.0
    while t < 18.0:
        pushes.append((t, rng.choice((-1.0, 1.0)) * rng.uniform(0.5, 3.0) * ch.limit * ch.gain,
                       rng.uniform(0.005, 0.05)))
        t += rng.uniform(0.8, 1.5)
    recover = 1.5 * (3.0 * ch.limit * ch.gain * 0.05) / _authority(ch) + 0.1
    out_since = None
    for i in range(int(20.0 / DT)):
        now = i * DT
        push = sum(a for t0, a, w in pushes if t0 <= now < t0 + w)
        u = ch.step(push)
        assert math.isfinite(u) and abs(u) <= ch.limit + 1e-9
        if abs(ch.x) > bound:
            out_since = now if out_since is None else out_since
            last_push = max((t0 + w for t0, _, w in pushes if t0 <= now), default=0.0)
            assert now - max(out_since, last_push) <= recover, (now, ch.x)
        else:
            out_since = None
    assert abs(ch.x) <= bound


@pytest.mark.parametrize('law', CONTROL_LAWS)
@pytest.mark.parametrize('immediate', [False, True], ids=['smooth', 'at_once'])
def test_bound_tightened_below_the_state_at_a_domain_switch(law, immediate):
    # Yaw rate 2.4 rad/s on the ground; entering the water: 1.5 rad/s and 7.5 N m.
    ch = Channel('yaw', law)
    ch.rate = 2.4
    for _ in range(3000):
        ch.step()
    assert ch.x > 2.0          # well above the water bound
    ch.c.set_bound(1.5, immediate=immediate)
    ch.c.max_output = ch.limit = 7.5
    ch.rate = 1.0
    bounds = []
    inside_since = None
    for i in range(8000):
        u = ch.step()
        assert math.isfinite(u) and abs(u) <= 7.5 + 1e-9
        b = ch.c.bound
        bounds.append(b)
        if abs(ch.x) <= 1.5:
            inside_since = i if inside_since is None else inside_since
        else:
            inside_since = None
        if law in SOFT and not immediate:
            # ASMIBC and IBC keep the state inside the effective bound while it follows.
            assert abs(ch.x) <= b * 1.001, (i, ch.x, b)
    b = np.array(bounds)
    assert np.all(np.diff(b) <= 1e-12) and b[-1] == 1.5
    assert np.all(b >= 1.5)
    # Reached within the follower's worst case, (2.5 - 1.5) / (0.1 * bound_rate) = 5 s.
    assert int(np.argmax(b <= 1.5)) * DT <= 5.0 + 1e-9
    assert inside_since is not None and abs(ch.x) <= 1.5


# -- the whole onboard step against the unified plant ---------------------------------------

def _push_plant(scenario, push_at, push, width=0.05):
    spec = scenario.disturbances
    profiles = {}
    for d in ('ground', 'water'):
        base = spec[d].build(f'{scenario.name}/{scenario.seed}/{d}')
        kick = dist.WindowedDisturbance(dist.ConstantDisturbance(push), push_at,
                                        push_at + width)
        profiles[d] = dist.DisturbanceProfile(base.u, base.v, base.r + kick)
    return Plant(state=scenario.start, ground=ground_parameters(), water=water_parameters(),
                 domain=scenario.initial_domain, disturbance=profiles,
                 terrain=scenario.terrain_map().domain_at if scenario.water else None)


@pytest.mark.parametrize('where, push_at, push', [
    ('ground', 4.0, 300.0), ('ground', 4.0, -300.0),
    ('water entry', None, 150.0)])
def test_pipeline_brings_the_yaw_rate_back_after_a_push(where, push_at, push):
    sc = cross_domain().with_changes(duration=20.0)
    if push_at is None:
        # At the shore: the first sample on the water (the bound then tightens as well).
        probe = run_mission(sc, control_period=0.01, duration=20.0)
        push_at = float(probe.t[np.argmax(probe.water > 0.5)])
    plant = _push_plant(sc, push_at, push)
    pipe = make_pipeline(sc, 'flos', 'asmibc', 'asmibc')
    log = run_mission(sc, control_period=0.01, plant=plant, pipeline=pipe, duration=20.0)
    t, r, b = log.t, np.abs(log.r), log.yaw_rate_bound
    assert np.all(np.isfinite(log.thrust)) and np.all(np.isfinite(log.torque))
    assert np.all(np.abs(log.torque) <= 12.5 + 1e-9)
    after = (t > push_at) & (t < push_at + 1.0)
    assert np.max(r[after]) > 1.2 * np.max(b[after]), 'the push did not cross the bound'
    # Back inside within the authority's time: 12.5 N m on 0.108 kg m^2 on the ground,
    # 7.5 N m on 0.158 kg m^2 (with water damping) on the water.
    end = push_at + 0.05
    inside = (t > end) & (r <= b)
    back = float(t[inside][0]) - end
    assert back < (0.2 if where == 'ground' else 0.4), back
    later = t > end + back
    if where == 'ground':
        assert np.all(r[later] <= b[later]), float(np.max(r[later] - b[later]))
    else:
        # On the water the state may ride on the bound a while (the fallback's push
        # k_soft (|r| - 0.9 b) against a frozen eta_hat and the 46 % inertia mismatch):
        # at most 5 % over it, and strictly inside again 2 s after the push.
        assert np.all(r[later] <= 1.05 * b[later]), float(np.max(r[later] / b[later]))
        final = t > push_at + 2.0
        assert np.all(r[final] <= b[final])


# -- through the nodes ----------------------------------------------------------------------

class NodeLoop:
    """
    The two controller nodes on a simulated clock, the plant integrated by the test.

    Each 10 ms: /clock, odometry (stamped now) and the setpoints are published, the executor
    runs until both commands caused by that odometry arrived (lockstep: no loop delay), and
    the single-axis plant is integrated over the 10 ms with them (1 ms steps).
    """

    def __init__(self, context, yaw_law='asmibc', speed_law='asmibc'):
        sim = [Parameter('use_sim_time', value=True)]
        self.yaw = YawRateControllerNode(context=context, parameter_overrides=sim + [
            Parameter('law', value=yaw_law)])
        self.speed = SpeedControllerNode(context=context, parameter_overrides=sim + [
            Parameter('law', value=speed_law)])
        self.probe = Node('edge_probe', context=context)
        self.ex = SingleThreadedExecutor(context=context)
        for n in (self.yaw, self.speed, self.probe):
            self.ex.add_node(n)
        p = self.probe
        self.clock_pub = p.create_publisher(Clock, '/clock', 10)
        self.odom_pub = p.create_publisher(Odometry, 'odom', common.SENSOR_PUB_QOS)
        self.pose_pub = p.create_publisher(PoseStamped, 'setpoint/pose', common.STREAM_QOS)
        self.twist_pub = p.create_publisher(TwistStamped, 'setpoint/twist', common.STREAM_QOS)
        self.torque = {}
        self.thrust = {}
        p.create_subscription(WrenchStamped, 'cmd/torque', lambda m: self._cmd(m, True), 100)
        p.create_subscription(WrenchStamped, 'cmd/thrust', lambda m: self._cmd(m, False), 100)
        self.t_ns = 1_000_000_000
        self.psi, self.r, self.u = 0.0, 0.0, 0.0
        self.psi_rate, self.u_d = 0.5, 2.0
        self.inertia, self.mass = 0.108, 6.5
        self.d_r, self.d_u = 5.0, -0.5
        self.commands = []
        self.stale_events = 0

    def _cmd(self, m, yaw):
        ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        if yaw:
            self.torque[ns] = m.wrench.torque.z
        else:
            self.thrust[ns] = m.wrench.force.x

    def _stamp(self, msg):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.t_ns, 1_000_000_000)

    def cycle(self, push_r=0.0, push_u=0.0):
        """One 10 ms control cycle; return (torque, thrust) applied."""
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(self.t_ns, 1_000_000_000)
        self.clock_pub.publish(clock)
        odom = Odometry()
        # 1 us before the clock: a command caused by this odometry carries this stamp, a
        # zero command of a stale watchdog the clock's.
        odom_ns = self.t_ns - 1000
        odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(odom_ns, 1_000_000_000)
        o = odom.pose.pose.orientation
        o.x, o.y, o.z, o.w = yaw_to_quaternion(self.psi)
        odom.twist.twist.linear.x = self.u
        odom.twist.twist.angular.z = self.r
        pose = PoseStamped()
        self._stamp(pose)
        t = self.t_ns * 1e-9
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, \
            pose.pose.orientation.w = yaw_to_quaternion(self.psi_rate * t)
        twist = TwistStamped()
        self._stamp(twist)
        twist.twist.linear.x = self.u_d
        twist.twist.angular.z = self.psi_rate
        # The setpoints go out with the odometry (the controller may still use the previous
        # cycle's, 10 ms old, as it would with the guidance running beside it).
        self.pose_pub.publish(pose)
        self.twist_pub.publish(twist)
        self.odom_pub.publish(odom)
        for _ in range(500):
            if odom_ns in self.torque and odom_ns in self.thrust:
                break
            self.ex.spin_once(timeout_sec=0.002)
        for _ in range(5):               # drain: nothing left over for the next cycle
            self.ex.spin_once(timeout_sec=0.0)
        tq = self.torque.get(odom_ns, 0.0)
        th = self.thrust.get(odom_ns, 0.0)
        self.commands.append((t, odom_ns in self.torque and odom_ns in self.thrust, tq, th))
        self.stale_events += int(self.yaw._stale) + int(self.speed._stale)
        for _ in range(10):
            self.r += DT * (tq / self.inertia + self.d_r + push_r)
            self.psi += DT * self.r
            self.u += DT * (th / self.mass + self.d_u + push_u)
        self.t_ns += 10_000_000
        return tq, th

    def set_domain_parameters(self, node, values):
        """Set parameters through the node's own set_parameters_atomically service."""
        client = self.probe.create_client(SetParametersAtomically,
                                          f'/{node.get_name()}/set_parameters_atomically')
        assert client.wait_for_service(timeout_sec=10.0)
        req = SetParametersAtomically.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(req)
        self.ex.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.result().result.successful, future.result().result.reason

    def close(self):
        for n in (self.yaw, self.speed, self.probe):
            self.ex.remove_node(n)
            n.destroy_node()


@pytest.fixture
def loop(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=_domain_id())
    loops = []

    def make(**kw):
        loops.append(NodeLoop(ctx, **kw))
        return loops[-1]
    yield make
    for lp in loops:
        lp.close()
    rclpy.try_shutdown(context=ctx)


def _start(lp):
    # Until both controllers command (the watchdog has seen every input fresh).
    for _ in range(100):
        lp.cycle()
        if len(lp.commands) > 3 and all(c[1] for c in lp.commands[-3:]):
            break
    assert lp.commands[-1][1], 'the controllers never commanded'
    lp.stale_events = 0
    for _ in range(150):
        lp.cycle()


@pytest.mark.parametrize('law', ['asmibc', 'ibc', 'pid'])
def test_nodes_bring_the_state_back_after_a_push(loop, law):
    lp = loop(yaw_law=law, speed_law=law)
    _start(lp)
    assert abs(lp.r - 0.5) < 0.3 and abs(lp.u - 2.0) < 0.3
    peak_r = peak_u = 0.0
    back_r = back_u = None
    for k in range(150):
        push = k < 4                                  # 40 ms
        tq, th = lp.cycle(push_r=300.0 if push else 0.0, push_u=100.0 if push else 0.0)
        assert math.isfinite(tq) and abs(tq) <= 12.5 + 1e-9
        assert math.isfinite(th) and abs(th) <= 25.0 + 1e-9
        peak_r, peak_u = max(peak_r, abs(lp.r)), max(peak_u, abs(lp.u))
        if not push:
            if abs(lp.r) > 2.5:
                assert back_r is None, 'yaw rate left the bound again'
                if law in SOFT:
                    assert tq * lp.r < 0.0, (k, lp.r, tq)
                    if abs(lp.r) >= 0.9 * 2.5 + 1.5 * 12.5 / 0.108 / 100.0:
                        assert tq == pytest.approx(-12.5 * math.copysign(1.0, lp.r))
            elif back_r is None and peak_r > 2.5:
                back_r = k
            if abs(lp.u) > 2.5:
                assert back_u is None, 'speed left the bound again'
                if law in SOFT:
                    assert th * lp.u < 0.0, (k, lp.u, th)
                    if abs(lp.u) >= 0.9 * 2.5 + 1.5 * 25.0 / 6.5 / 100.0:
                        assert th == pytest.approx(-25.0 * math.copysign(1.0, lp.u))
            elif back_u is None and peak_u > 2.5:
                back_u = k
    assert peak_r > 5.0 and peak_u > 3.5, (peak_r, peak_u)
    assert back_r is not None and (back_r - 4) * 0.01 <= 0.2, back_r
    assert back_u is not None and (back_u - 4) * 0.01 <= 0.8, back_u
    diag = lp.yaw.controller.diagnostics()
    assert not diag['bound_violated'] and abs(lp.r - 0.5) < 0.5
    assert lp.stale_events == 0 and all(c[1] for c in lp.commands[-150:])


def test_nodes_follow_a_bound_tightened_below_the_state(loop):
    lp = loop()
    lp.psi_rate = 2.4
    _start(lp)
    assert lp.r > 2.0          # well above the water bound
    # The terrain manager's water section, through the node's parameter service.
    lp.set_domain_parameters(lp.yaw, {'yaw_rate_bound': 1.5, 'max_torque': 7.5})
    lp.set_domain_parameters(lp.speed, {'speed_bound': 1.5, 'max_thrust': 15.0})
    lp.psi_rate, lp.u_d = 1.0, 1.0
    assert lp.yaw.controller.bound_target == 1.5 and lp.yaw.controller.bound > 2.0
    bounds = []
    for k in range(600):
        tq, th = lp.cycle()
        assert math.isfinite(tq) and abs(tq) <= 7.5 + 1e-9
        assert math.isfinite(th) and abs(th) <= 15.0 + 1e-9
        b = lp.yaw.controller.bound
        bounds.append(b)
        assert abs(lp.r) <= b * 1.02 + 1e-9, (k, lp.r, b)
    b = np.array(bounds)
    assert np.all(np.diff(b) <= 1e-12) and b[-1] == 1.5
    assert abs(lp.r - 1.0) < 0.3 and abs(lp.u - 1.0) < 0.3
    assert lp.speed.controller.bound == 1.5
    assert lp.stale_events == 0 and all(c[1] for c in lp.commands[-600:])


def test_node_quaternion_round_trip_used_by_the_loop():
    # The loop above hands the yaw over as a quaternion: it must come back as the same angle.
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert quaternion_to_yaw(*yaw_to_quaternion(yaw)) == pytest.approx(yaw)


def test_push_scenarios_are_valid_missions():
    sc = cross_domain().with_changes(duration=20.0)
    assert isinstance(sc, MissionScenario) and sc.water
