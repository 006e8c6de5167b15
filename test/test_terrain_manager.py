# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The terrain_manager node: parameter validation, the mode topic, setting parameters."""

import math
import re
import time

from cdr_control.nodes._runner import StartupError
from cdr_control.nodes.terrain_manager_node import TerrainManagerNode
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
import pytest
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

LAKE = '[[20.0, -50.0], [100.0, -50.0], [100.0, 50.0], [20.0, 50.0]]'
GROUND_FILE = """
guidance:
  ros__parameters:
    desired_speed: 2.0
speed_controller:
  ros__parameters:
    desired_speed: 2.0
    speed_bound: 2.5
yaw_rate_controller:
  ros__parameters:
    yaw_rate_bound: 2.5
plant:
  ros__parameters:
    never_sent: 1.0
"""
WATER_FILE = GROUND_FILE.replace('2.0', '1.0').replace('2.5', '1.5')


@pytest.fixture
def context():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def files(tmp_path):
    ground = tmp_path / 'ground.yaml'
    water = tmp_path / 'water.yaml'
    ground.write_text(GROUND_FILE)
    water.write_text(WATER_FILE)
    return str(ground), str(water)


def manager(context, files, **overrides):
    params = {'ground_params_file': files[0], 'water_params_file': files[1],
              'water_polygons': [LAKE], 'dwell_time': 0.2, 'rate_hz': 50.0,
              'wait_for_service': 3.0}
    params.update(overrides)
    return TerrainManagerNode(
        context=context,
        parameter_overrides=[v if isinstance(v, Parameter) else Parameter(k, value=v)
                             for k, v in params.items()])


# Parameter validation ------------------------------------------------------------------------

BAD_START_VALUES = [
    ('dwell_time', -1.0, r'must be >= 0'),
    ('dwell_time', 1, r'floating-point'),
    ('shore_margin', math.nan, r'finite'),
    ('rate_hz', 0.0, r'in \(0, 1000\]'),
    ('rate_hz', 2000.0, r'in \(0, 1000\]'),
    ('combination', 'vote', r'must be one of priority\|unanimous'),
    ('initial_mode', 'air', r'must be one of ground\|water'),
    ('sources', ['operator', 'radar'], r'unknown source'),
    ('sources', ['geofence', 'geofence'], r'twice'),
    # rclpy types an empty list as a byte array, so the type check answers first.
    ('sources', Parameter('sources', Parameter.Type.STRING_ARRAY, []),
     r'at least one|expecting type .STRING_ARRAY'),
    ('water_threshold', -0.5, r'hysteresis band'),
    ('water_polygons', ['[[0, 0], [2, 2], [2, 0], [0, 2]]'], r'self-intersecting'),
    ('water_polygons', ['[[0, 0], [1, 0]]'], r'at least 3 vertices'),
    ('water_polygons', ['[[0, 0], [1, 0'], r'cannot parse'),
    ('water_polygons', [''], r'needs at least one water polygon'),
    ('target_nodes', ['guidance', 'plant'], r'must not name the plant'),
    ('target_nodes', ['guidance', 'guidance'], r'twice'),
    ('ground_params_file', '/nonexistent/ground.yaml', r'cannot read'),
    ('odom_timeout', 0.0, r'must be > 0'),
    ('service_timeout', -2.0, r'must be > 0'),
    ('min_speed', -0.5, r'must be >= 0'),
    ('dynamics_key', ' ', r'must not be empty'),
]


@pytest.mark.parametrize('name, value, reason', BAD_START_VALUES)
def test_invalid_start_value_stops_the_node_with_one_line(context, files, name, value, reason):
    with pytest.raises(StartupError, match=reason) as info:
        manager(context, files, **{name: value})
    text = str(info.value)
    assert '\n' not in text and name in text


def test_invalid_params_file_content_is_refused(context, files, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('guidance:\n  desired_speed: 2.0\n')
    with pytest.raises(StartupError, match='ros__parameters'):
        manager(context, files, water_params_file=str(bad))
    bad.write_text('guidance:\n  ros__parameters:\n    mixed: [1.0, a]\n')
    with pytest.raises(StartupError, match='mixes types'):
        manager(context, files, water_params_file=str(bad))


BAD_RUN_TIME_VALUES = [
    ('dwell_time', -0.1, r'out of range Min: 0.0'),   # rclpy's descriptor range
    ('shore_margin', math.inf, r'finite'),
    ('combination', 'vote', r'priority\|unanimous'),
    ('sources', ['operator', 'dynamics', 'sonar'], r'unknown source'),
    ('ground_threshold', -3.0, r'hysteresis band'),
    ('water_polygons', ['[[0, 0], [1, 1], [1, 0], [0, 1]]'], r'self-intersecting'),
    ('target_nodes', ['/sim/plant'], r'must not name the plant'),
    ('water_params_file', '/nonexistent.yaml', r'cannot read'),
    ('initial_mode', 'water', r'read-only|read only'),
]


@pytest.mark.parametrize('name, value, reason', BAD_RUN_TIME_VALUES)
def test_invalid_run_time_value_is_refused_and_the_old_value_kept(context, files, name,
                                                                  value, reason):
    node = manager(context, files)
    try:
        old = node.get_parameter(name).value
        [result] = node.set_parameters([Parameter(name, value=value)])
        assert not result.successful
        assert re.search(reason, result.reason), result.reason
        assert node.get_parameter(name).value == old
        assert node.params[name] == (list(old) if isinstance(old, (list, tuple)) else old)
    finally:
        node.destroy_node()


def test_valid_run_time_change_rebuilds_the_estimator(context, files):
    node = manager(context, files)
    try:
        [result] = node.set_parameters([Parameter('dwell_time', value=3.5)])
        assert result.successful, result.reason
        assert node.estimator.config.dwell_time == 3.5
        [result] = node.set_parameters([Parameter('sources', value=['dynamics'])])
        assert result.successful, result.reason
        assert node.estimator.config.sources == ('dynamics',)
    finally:
        node.destroy_node()


# The graph --------------------------------------------------------------------------------

class Target(Node):
    """A node with domain parameters and a cross-check like the controllers have."""

    def __init__(self, name, context, params, bound_name=None):
        super().__init__(name, context=context)
        for key, value in params.items():
            self.declare_parameter(key, value)
        self.bound_name = bound_name
        self.received = []
        self.add_on_set_parameters_callback(self._check)

    def _check(self, params):
        values = {p.name: p.value for p in params}
        if self.bound_name:
            speed = values.get('desired_speed', self.get_parameter('desired_speed').value)
            bound = values.get(self.bound_name, self.get_parameter(self.bound_name).value)
            if not speed < bound:
                return SetParametersResult(successful=False,
                                           reason=f'desired_speed {speed} >= bound {bound}')
        self.received.append(values)
        return SetParametersResult(successful=True)


class Graph:
    """The manager, the targets and a test node on one executor."""

    def __init__(self, context, nodes, manager_node):
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes = list(nodes) + [manager_node]
        self.manager = manager_node
        self.probe = Node('probe', context=context)
        self.nodes.append(self.probe)
        for node in self.nodes:
            self.executor.add_node(node)
        self.odom = self.probe.create_publisher(Odometry, 'odom', 10)
        self.request = self.probe.create_publisher(String, 'terrain/request', 10)
        self.diag = self.probe.create_publisher(DiagnosticArray, '/diagnostics', 10)

    def spin_until(self, condition, timeout=8.0, each=None):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if each is not None:
                each()
            self.executor.spin_once(timeout_sec=0.01)
            if condition():
                return True
        return False

    def publish_odom(self, x, y, u=1.0):
        msg = Odometry()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.position.x = float(x)
        msg.pose.pose.position.y = float(y)
        msg.pose.pose.orientation.w = 1.0
        msg.twist.twist.linear.x = float(u)
        self.odom.publish(msg)

    def close(self):
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()


def targets(context):
    return [Target('guidance', context, {'desired_speed': 2.0}),
            Target('speed_controller', context, {'desired_speed': 2.0, 'speed_bound': 2.5},
                   bound_name='speed_bound'),
            Target('yaw_rate_controller', context, {'yaw_rate_bound': 2.5})]


def mode_listener(graph):
    received = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    graph.probe.create_subscription(String, 'terrain/mode', lambda m: received.append(m.data),
                                    qos)
    return received


def test_geofence_switch_sets_the_water_parameters_on_every_target(context, files):
    nodes = targets(context)
    graph = Graph(context, nodes, manager(context, files))
    try:
        modes = mode_listener(graph)
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'ground')
        assert graph.spin_until(lambda: modes == ['ground'])
        assert all(r['status'] == 'accepted' for r in graph.manager.apply_report.values())
        # Drive into the lake (x > 20 + margin): water after the dwell time.
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water',
                                each=lambda: graph.publish_odom(25.0, 0.0))
        assert modes[-1] == 'water'
        guidance, speed, yaw = nodes
        assert guidance.get_parameter('desired_speed').value == 1.0
        assert speed.get_parameter('desired_speed').value == 1.0
        assert speed.get_parameter('speed_bound').value == 1.5
        assert yaw.get_parameter('yaw_rate_bound').value == 1.5
        # Atomic: the cross-check saw both values in one call.
        assert speed.received[-1] == {'desired_speed': 1.0, 'speed_bound': 1.5}
        report = graph.manager.apply_report
        assert set(report) == {'guidance', 'speed_controller', 'yaw_rate_controller'}
        assert all(r == {'status': 'accepted', 'mode': 'water',
                         'detail': r['detail']} for r in report.values()), report
        status, message, values = graph.manager._status()
        assert status == DiagnosticStatus.OK and message == 'water'
        assert values['apply.speed_controller'].startswith('water: accepted')
        # And back ashore.
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'ground',
                                each=lambda: graph.publish_odom(10.0, 0.0))
        assert speed.get_parameter('speed_bound').value == 2.5
        assert graph.manager.estimator.switch_count == 2
    finally:
        graph.close()


def test_non_atomic_mode_retries_what_a_cross_check_refused(context, files, tmp_path):
    # The water file lists the bound before the speed: one at a time, the bound 1.5 is
    # refused while the speed is still 2.0; the retry after the speed went through succeeds.
    water = tmp_path / 'water2.yaml'
    water.write_text(WATER_FILE.replace('    desired_speed: 1.0\n    speed_bound: 1.5\n',
                                        '    speed_bound: 1.5\n    desired_speed: 1.0\n'))
    nodes = targets(context)
    graph = Graph(context, nodes,
                  manager(context, (files[0], str(water)), atomic=False,
                          sources=['operator'], water_polygons=['']))
    try:
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'ground')
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water',
                                each=lambda: graph.request.publish(String(data='water')))
        speed = nodes[1]
        assert speed.get_parameter('speed_bound').value == 1.5
        assert speed.get_parameter('desired_speed').value == 1.0
        assert graph.manager.apply_report['speed_controller']['status'] == 'accepted'
    finally:
        graph.close()


def test_refusals_and_missing_nodes_are_reported(context, files, tmp_path):
    water = tmp_path / 'water3.yaml'
    # A water speed above the water bound: the speed controller refuses the whole set.
    water.write_text(WATER_FILE.replace('speed_bound: 1.5', 'speed_bound: 0.5'))
    nodes = targets(context)[:2]          # no yaw_rate_controller in the graph
    graph = Graph(context, nodes,
                  manager(context, (files[0], str(water)), wait_for_service=0.5,
                          sources=['operator'], water_polygons=[''], apply_on_start=False))
    try:
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water',
                                each=lambda: graph.request.publish(String(data='water')))
        report = graph.manager.apply_report
        assert report['guidance']['status'] == 'accepted'
        assert report['speed_controller']['status'] == 'refused'
        assert 'desired_speed 1.0 >= bound 0.5' in report['speed_controller']['detail']
        assert report['yaw_rate_controller']['status'] == 'unavailable'
        assert nodes[1].get_parameter('desired_speed').value == 2.0   # nothing applied
        status, message, _ = graph.manager._status()
        assert status == DiagnosticStatus.ERROR
        assert 'speed_controller' in message and 'yaw_rate_controller' in message
    finally:
        graph.close()


def test_a_late_or_restarted_target_gets_the_current_parameters(context, files):
    nodes = targets(context)[:2]          # the yaw-rate controller comes up late
    graph = Graph(context, nodes,
                  manager(context, files, wait_for_service=0.3, sources=['operator'],
                          water_polygons=['']))
    try:
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water',
                                each=lambda: graph.request.publish(String(data='water')))
        assert graph.manager.apply_report['yaw_rate_controller']['status'] == 'unavailable'
        late = Target('yaw_rate_controller', context, {'yaw_rate_bound': 2.5})
        graph.executor.add_node(late)
        graph.nodes.append(late)
        assert graph.spin_until(lambda: late.get_parameter('yaw_rate_bound').value == 1.5,
                                timeout=6.0)
        assert graph.spin_until(
            lambda: graph.manager.apply_report['yaw_rate_controller']['status'] == 'accepted')
        # The speed controller starts again (a new instance, launched with ground values).
        old = nodes[1]
        graph.executor.remove_node(old)
        graph.nodes.remove(old)
        old.destroy_node()
        new = Target('speed_controller', context, {'desired_speed': 2.0, 'speed_bound': 2.5},
                     bound_name='speed_bound')
        graph.executor.add_node(new)
        graph.nodes.append(new)
        assert graph.spin_until(lambda: new.get_parameter('speed_bound').value == 1.5,
                                timeout=6.0)
        assert new.get_parameter('desired_speed').value == 1.0
    finally:
        graph.close()


def test_dynamics_source_reads_eta_hat_from_diagnostics(context, files):
    nodes = targets(context)
    graph = Graph(context, nodes,
                  manager(context, files, sources=['dynamics'], water_polygons=['']))

    def publish(eta):
        status = DiagnosticStatus(name='speed_controller', level=DiagnosticStatus.OK,
                                  values=[KeyValue(key='disturbance_estimate',
                                                   value=f'{eta:.3f}')])
        graph.diag.publish(DiagnosticArray(status=[status]))
        graph.publish_odom(0.0, 0.0, u=1.0)

    try:
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'ground')
        start = time.monotonic()
        assert not graph.spin_until(lambda: graph.manager.mode == 'water', timeout=0.5,
                                    each=lambda: publish(-0.5))
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water',
                                each=lambda: publish(-3.0))
        assert time.monotonic() - start > 0.5
        assert 'eta_hat -3.00' in graph.manager.estimator.reasons['dynamics']
        assert nodes[2].get_parameter('yaw_rate_bound').value == 1.5
        # A malformed value is dropped (the estimate stays -3.0).
        publish_bad = DiagnosticStatus(name='speed_controller', values=[
            KeyValue(key='disturbance_estimate', value='nan')])
        graph.diag.publish(DiagnosticArray(status=[publish_bad]))
        graph.spin_until(lambda: False, timeout=0.2)
        assert graph.manager._eta == pytest.approx(-3.0)
    finally:
        graph.close()


def test_operator_request_overrides_and_bad_requests_are_dropped(context, files):
    nodes = targets(context)
    graph = Graph(context, nodes, manager(context, files, dwell_time=5.0))
    try:
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'ground')
        graph.request.publish(String(data='swim'))
        graph.spin_until(lambda: False, timeout=0.3,
                         each=lambda: graph.publish_odom(0.0, 0.0))
        assert graph.manager.mode == 'ground' and graph.manager.warner.counts['request'] >= 1
        # Immediate, despite the 5 s dwell, and while the geofence says ground.
        assert graph.spin_until(lambda: graph.manager.mode == 'water', timeout=2.0,
                                each=lambda: (graph.request.publish(String(data='water')),
                                              graph.publish_odom(0.0, 0.0)))
        assert graph.spin_until(lambda: graph.manager.applied_mode == 'water')
    finally:
        graph.close()


def test_malformed_odometry_never_reaches_the_estimator(context, files):
    graph = Graph(context, [], manager(context, files, target_nodes=['guidance'],
                                       wait_for_service=0.2))
    try:
        def bad():
            msg = Odometry()
            msg.pose.pose.position.x = math.nan
            msg.pose.pose.orientation.w = 1.0
            graph.odom.publish(msg)
        graph.spin_until(lambda: graph.manager.warner.counts.get('odom', 0) >= 1, timeout=3.0,
                         each=bad)
        assert graph.manager.warner.counts.get('odom', 0) >= 1
        assert graph.manager._position is None
    finally:
        graph.close()
