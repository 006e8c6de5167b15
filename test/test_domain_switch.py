# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Ground to water via the geofence: the five nodes in one process on a simulated clock.

The plant drives ``/clock`` (at twice real time) and every other node runs with
``use_sim_time``. The robot starts on the ground at the origin with the ground parameters
(``config/ground.yaml``, as ``--params-file`` would give them), drives east into a lake whose
shore is at x = 8 m, and turns north 6 m inside the water. The test checks that the
terrain manager switched to water once (no flapping), that every target node holds every
value of its section of ``config/water.yaml`` (queried through its parameter service), that
the plant's own parameters were not touched, and that the yaw rate stays within the water
bound (1.5 rad/s) from the moment the switch has settled (the controller's effective bound
has reached the water bound) to the end of the turn. One run (a module fixture: 15 s of
simulated time, about 8 s of wall time on an idle machine, up to a minute on a loaded one)
serves the four tests.
"""

import math
import os
import time

from cdr_control import terrain
from cdr_control.nodes.guidance_node import GuidanceNode
from cdr_control.nodes.speed_controller_node import SpeedControllerNode
from cdr_control.nodes.terrain_manager_node import TerrainManagerNode
from cdr_control.nodes.yaw_rate_controller_node import YawRateControllerNode
from cdr_sim.plant_node import PlantNode
import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GROUND = os.path.join(ROOT, 'config', 'ground.yaml')
WATER = os.path.join(ROOT, 'config', 'water.yaml')
LAKE = '[[8.0, -50.0], [100.0, -50.0], [100.0, 60.0], [8.0, 60.0]]'
TARGETS = ('guidance', 'speed_controller', 'yaw_rate_controller')
REAL_TIME_FACTOR = 2.0
SIM_DURATION = 15.0          # simulated seconds: ground leg, switch, water leg, the turn
WALL_LIMIT = 60.0
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def overrides(node, extra):
    """Return the parameter overrides of ``node``: its ground.yaml section, then ``extra``."""
    values = terrain.node_section(terrain.load_params_file(GROUND), node)
    values.update(extra)
    return [Parameter(k, value=v) for k, v in values.items()]


def query_parameters(probe, executor, node_name, names):
    """Return ``{name: value}`` of another node through its get_parameters service."""
    client = probe.create_client(GetParameters, f'{node_name}/get_parameters')
    deadline = time.monotonic() + 5.0
    while not client.service_is_ready() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    assert client.service_is_ready(), node_name
    future = client.call_async(GetParameters.Request(names=list(names)))
    executor.spin_until_future_complete(future, timeout_sec=5.0)
    assert future.done(), node_name
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values)}


@pytest.fixture(scope='module')
def run():
    """Run the mission once; return what the tests check."""
    context = rclpy.context.Context()
    rclpy.init(context=context)
    sim = {'use_sim_time': True}
    plant = PlantNode(context=context, parameter_overrides=overrides('plant', {
        'publish_clock': True, 'real_time_factor': REAL_TIME_FACTOR,
        'water_polygons': [LAKE]}))
    manager = TerrainManagerNode(context=context, parameter_overrides=overrides(
        'terrain_manager', dict(sim, water_polygons=[LAKE], sources=['operator', 'geofence'],
                                dwell_time=0.5, shore_margin=0.5,
                                ground_params_file=GROUND, water_params_file=WATER)))
    guidance = GuidanceNode(context=context, parameter_overrides=overrides(
        'guidance', dict(sim, waypoints=[0.0, 0.0, 14.0, 0.0, 14.0, 40.0], at_end='hold')))
    speed = SpeedControllerNode(context=context,
                                parameter_overrides=overrides('speed_controller', sim))
    yaw = YawRateControllerNode(context=context,
                                parameter_overrides=overrides('yaw_rate_controller', sim))
    probe = Node('probe', context=context)
    nodes = [plant, manager, guidance, speed, yaw, probe]
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    out = {'modes': [], 'truth': [], 'trace': [], 'settled_at': None}
    probe.create_subscription(String, 'terrain/mode', lambda m: out['modes'].append(m.data),
                              LATCHED)
    probe.create_subscription(String, 'sim/terrain', lambda m: out['truth'].append(m.data),
                              LATCHED)
    water = terrain.load_params_file(WATER)
    water_bound = terrain.node_section(water, 'yaw_rate_controller')['yaw_rate_bound']
    out['water_bound'] = water_bound
    try:
        wall_start = time.monotonic()
        while plant.plant.time < SIM_DURATION and time.monotonic() < wall_start + WALL_LIMIT:
            executor.spin_once(timeout_sec=0.01)
            t = plant.plant.time
            x, y, psi, _, _, r = plant.plant.state
            if out['settled_at'] is None and manager.applied_mode == 'water' and \
                    abs(yaw.controller.bound - water_bound) < 1e-9:
                out['settled_at'] = t
            if out['settled_at'] is not None:
                out['trace'].append((t, x, y, psi, r))
        out['sim_time'] = plant.plant.time
        out['wall_time'] = time.monotonic() - wall_start
        out['switch_count'] = manager.estimator.switch_count
        out['report'] = {k: dict(v) for k, v in manager.apply_report.items()}
        out['queried'] = {}
        for target in TARGETS:
            expected = terrain.node_section(water, target)
            out['queried'][target] = (expected, query_parameters(probe, executor, target,
                                                                 list(expected)))
        out['plant_domain_parameter'] = plant.get_parameter('domain').value
        out['plant_domain'] = plant.plant.domain
        yield out
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


@pytest.mark.slow
def test_the_mission_ran_and_switched_once_without_flapping(run):
    assert run['sim_time'] >= SIM_DURATION, \
        f"simulation too slow: {run['sim_time']:.1f} s in {run['wall_time']:.0f} s"
    assert run['truth'] == ['ground', 'water'], run['truth']
    assert run['modes'] == ['ground', 'water'], run['modes']
    assert run['switch_count'] == 1
    assert run['settled_at'] is not None


@pytest.mark.slow
def test_every_node_received_the_water_parameters(run):
    for target in TARGETS:
        report = run['report'][target]
        assert report['mode'] == 'water' and report['status'] == 'accepted', report
        expected, got = run['queried'][target]
        assert expected, target
        for name, value in expected.items():
            assert got[name] == pytest.approx(value), (target, name, got[name], value)


@pytest.mark.slow
def test_the_plant_domain_is_its_own(run):
    # The plant is never a target: its domain parameter is untouched, its map decides.
    assert 'plant' not in run['report']
    assert run['plant_domain_parameter'] == 'map'
    assert run['plant_domain'] == 'water'


@pytest.mark.slow
def test_yaw_rate_stays_within_the_water_bound_after_the_switch_settled(run):
    trace = run['trace']
    assert trace, 'the switch never settled'
    t_end, x_end, y_end, psi_end, _ = trace[-1]
    # The robot turned north inside the water (so the check below is not idle) ...
    assert x_end > 11.0 and y_end > 2.0, trace[-1]
    assert abs(psi_end - math.pi / 2) < 0.4, psi_end
    rates = [abs(row[4]) for row in trace]
    assert max(rates) > 0.5 * run['water_bound']
    # ... and its yaw rate never crossed the water bound.
    assert max(rates) <= run['water_bound'], max(rates)
