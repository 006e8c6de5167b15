# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Bad parameters: every executable refuses every class of invalid start-up value in one line.

The table below holds, per installed executable, a case of each class that applies to it:
wrong type (a string or a list for a number, a float for an integer, an integer for a
float), out of range (zero, negative, above the top), non-finite, the exponent p outside
(0, 1), a bound below the desired value (or an ordering rule: hysteresis band, PWM range),
a negative mass or inertia (also inside a domain params file), an empty or self-intersecting
water polygon, and an unreadable params file (missing, not YAML, not a mapping, a folder).
Each case goes through the executable's own ``main`` path: in-process through
``cdr_control.nodes._runner.run_node`` (the ROS executables) or ``cdr_sim.fake_fc.main``,
with stderr captured, and at least one case per executable as a real process of the
installed executable, all processes started in parallel. Each must end with exit code 2 and
one line on stderr naming the parameter (or file) and the rule, and no traceback.
"""

from dataclasses import dataclass
import os
import subprocess
import time
from typing import Tuple

from cdr_control.nodes._runner import run_node
from cdr_control.nodes.guidance_node import GuidanceNode
from cdr_control.nodes.mavlink_bridge_node import MavlinkBridgeNode
from cdr_control.nodes.speed_controller_node import SpeedControllerNode
from cdr_control.nodes.terrain_manager_node import TerrainManagerNode
from cdr_control.nodes.yaw_rate_controller_node import YawRateControllerNode
from cdr_sim import fake_fc
from cdr_sim.plant_node import PlantNode
from conftest import executable
import pytest
import rclpy

DOMAIN_ID = '15'
NODES = {'guidance': GuidanceNode, 'speed_controller': SpeedControllerNode,
         'yaw_rate_controller': YawRateControllerNode, 'terrain_manager': TerrainManagerNode,
         'plant': PlantNode, 'mavlink_bridge': MavlinkBridgeNode}
EXECUTABLES = tuple(NODES) + ('fake_flight_controller',)
BOW_TIE = '[[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]'
LAKE = '[[25.0, -20.0], [80.0, -20.0], [80.0, 40.0], [25.0, 40.0]]'

#: Files the cases refer to by name ({tmp} is the test's folder).
FILES = {
    'not_yaml.yaml': 'speed_controller: [\n',
    'a_list.yaml': '- speed_controller\n- guidance\n',
    'mixed_list.yaml': 'yaw_rate_controller:\n  ros__parameters:\n    inertia: [1.0, a]\n',
    'negative_mass.yaml': 'speed_controller:\n  ros__parameters:\n    mass: -6.5\n',
    'negative_inertia.yaml': 'yaw_rate_controller:\n  ros__parameters:\n    inertia: -0.108\n',
    'desired_above_bound.yaml': ('guidance:\n  ros__parameters:\n    desired_speed: 2.0\n'
                                 '    speed_bound: 1.5\n'),
    'bow_tie.yaml': f"terrain_manager:\n  ros__parameters:\n    water_polygons: ['{BOW_TIE}']\n",
    'empty_polygon.yaml': "plant:\n  ros__parameters:\n    water_polygons: ['[]']\n",
    'int_for_float.yaml': 'mavlink_bridge:\n  ros__parameters:\n    command_timeout: 1\n',
    'plant_negative_mass.yaml': ('plant:\n  ros__parameters:\n    model:\n      m1: -6.5\n'
                                 '      m2: 6.5\n      m3: 0.108\n'),
    'plant_negative_inertia.yaml': 'plant:\n  ros__parameters:\n    model:\n      m3: -0.1\n',
    'empty_water.yaml': 'base: cross_domain\nwater: [[]]\n',
}


@dataclass(frozen=True)
class Case:
    """One invalid start-up: the executable, the class, its arguments, the expected line."""

    exe: str
    klass: str
    args: Tuple[str, ...]
    expect: str
    process: bool = False

    @property
    def name(self) -> str:
        return f'{self.exe}-{self.klass}-{"-".join(self.args)[-40:]}'


def p(exe, klass, assignment, expect, process=False):
    """Return a case with one ``-p name:=value`` override."""
    return Case(exe, klass, ('--ros-args', '-p', assignment), expect, process)


def f(exe, klass, name, expect, process=False, extra=()):
    """Return a case with a params file of FILES ('{tmp}/name') or a path of its own."""
    path = name if name.startswith('/') else '{tmp}/' + name
    return Case(exe, klass, ('--ros-args', '--params-file', path) + tuple(extra), expect,
                process)


def a(klass, argv, expect, process=False):
    """Return a case of the fake flight controller (argparse options)."""
    return Case('fake_flight_controller', klass, tuple(argv), expect, process)


GEOFENCE = ('-p', f"water_polygons:=['{LAKE}']")
MISSING = '/nonexistent/cdr_control/params.yaml'

CASES = [
    # guidance
    p('guidance', 'wrong type', 'desired_speed:=fast',
      "parameter 'desired_speed' = 'fast' refused: must be of type float"),
    p('guidance', 'wrong type', 'rate_hz:=5',
      "parameter 'rate_hz' = 5 refused: must be a floating-point number (write 5.0)"),
    p('guidance', 'wrong type', 'law:=[1, 2]',
      "parameter 'law' = [1, 2] refused: must be of type str"),
    p('guidance', 'out of range', 'rate_hz:=0.0',
      "parameter 'rate_hz' = 0.0 refused: must be in (0, 1000]"),
    p('guidance', 'out of range', 'lookahead:=-2.0',
      "parameter 'lookahead' = -2.0 refused: must be > 0"),
    p('guidance', 'out of range', 'at_end:=drift', "parameter 'at_end' = 'drift' refused: "
      'must be one of stop|hold|loop'),
    p('guidance', 'non-finite', 'desired_speed:=.nan',
      "parameter 'desired_speed' = nan refused: must be a finite number"),
    p('guidance', 'p outside (0,1)', 'flos.exponent:=0.0',
      "parameter 'flos.exponent' = 0.0 refused: must be in (0, 1)"),
    p('guidance', 'p outside (0,1)', 'flos.exponent:=1.0',
      "parameter 'flos.exponent' = 1.0 refused: must be in (0, 1)"),
    p('guidance', 'p outside (0,1)', 'flos.exponent:=1.5',
      "parameter 'flos.exponent' = 1.5 refused: must be in (0, 1)", process=True),
    p('guidance', 'p outside (0,1)', 'flos.exponent:=-0.5',
      "parameter 'flos.exponent' = -0.5 refused: must be in (0, 1)"),
    f('guidance', 'bound below desired', 'desired_above_bound.yaml',
      "parameter 'desired_speed' = 2.0 refused: must be below speed_bound = 1.5"),
    p('guidance', 'bound below desired', 'desired_speed:=3.0',
      "parameter 'desired_speed' = 3.0 refused: must be below speed_bound = 2.5"),
    p('guidance', 'invalid mission', 'waypoints:=[0.0, 0.0, 0.0, 0.0]',
      "parameter 'waypoints' refused: a mission needs at least two distinct waypoints"),
    f('guidance', 'unreadable params file', MISSING,
      f'params file {MISSING}: cannot read (No such file or directory)'),
    # speed controller
    p('speed_controller', 'negative mass', 'mass:=-6.5',
      "parameter 'mass' = -6.5 refused: must be > 0"),
    p('speed_controller', 'negative mass', 'mass:=0.0',
      "parameter 'mass' = 0.0 refused: must be > 0"),
    f('speed_controller', 'negative mass', 'negative_mass.yaml',
      "parameter 'mass' = -6.5 refused: must be > 0", process=True),
    p('speed_controller', 'wrong type', 'mass:=heavy',
      "parameter 'mass' = 'heavy' refused: must be of type float"),
    p('speed_controller', 'wrong type', 'law:=3', "parameter 'law' = 3 refused: must be of "
      'type str'),
    p('speed_controller', 'out of range', 'law:=lqr', "parameter 'law' = 'lqr' refused: must "
      'be one of asmibc|asmibc_no_adapt|ibc|smc|pid'),
    p('speed_controller', 'out of range', 'input_timeout:=0.0',
      "parameter 'input_timeout' = 0.0 refused: must be > 0"),
    p('speed_controller', 'out of range', 'watchdog_rate_hz:=10000.0',
      "parameter 'watchdog_rate_hz' = 10000.0 refused: must be in (0, 1000]"),
    p('speed_controller', 'out of range', 'asmibc.k_hu:=-1.0',
      "parameter 'asmibc.k_hu' = -1.0 refused: must be > 0"),
    p('speed_controller', 'out of range', 'speed_bound:=-2.5',
      "parameter 'speed_bound' = -2.5 refused: must be > 0"),
    p('speed_controller', 'non-finite', 'speed_bound:=.inf',
      "parameter 'speed_bound' = inf refused: must be a finite number"),
    f('speed_controller', 'unreadable params file', '/',
      'params file /: cannot read (Is a directory)'),
    # yaw-rate controller
    p('yaw_rate_controller', 'negative mass', 'inertia:=-0.108',
      "parameter 'inertia' = -0.108 refused: must be > 0"),
    f('yaw_rate_controller', 'negative mass', 'negative_inertia.yaml',
      "parameter 'inertia' = -0.108 refused: must be > 0"),
    p('yaw_rate_controller', 'wrong type', 'max_torque:=[1.0]',
      "parameter 'max_torque' = [1.0] refused: must be of type float"),
    p('yaw_rate_controller', 'out of range', 'yaw_rate_bound:=0.0',
      "parameter 'yaw_rate_bound' = 0.0 refused: must be > 0"),
    p('yaw_rate_controller', 'out of range', 'pid.k_d:=-1.0',
      "parameter 'pid.k_d' = -1.0 refused: must be >= 0"),
    p('yaw_rate_controller', 'non-finite', 'max_torque:=.nan',
      "parameter 'max_torque' = nan refused: must be a finite number"),
    f('yaw_rate_controller', 'unreadable params file', 'not_yaml.yaml',
      'params file {tmp}/not_yaml.yaml: not valid YAML (while parsing a flow node)',
      process=True),
    f('yaw_rate_controller', 'unreadable params file', 'mixed_list.yaml',
      "failed to initialize rcl: Couldn't parse params file: '--params-file "
      "{tmp}/mixed_list.yaml'. Error: Sequence should be of same type."),
    # terrain manager
    p('terrain_manager', 'empty water polygon', "water_polygons:=['']",
      "parameter 'water_polygons' = [''] refused: the geofence source needs at least one "
      'water polygon'),
    p('terrain_manager', 'empty water polygon', "water_polygons:=['[]']",
      "parameter 'water_polygons' = ['[]'] refused: water[0]: a polygon needs at least 3 "
      'vertices, got 0'),
    p('terrain_manager', 'empty water polygon', "water_polygons:=['[[0, 0], [1, 1]]']",
      "parameter 'water_polygons' = ['[[0, 0], [1, 1]]'] refused: water[0]: a polygon needs "
      'at least 3 vertices, got 2'),
    f('terrain_manager', 'self-intersecting polygon', 'bow_tie.yaml',
      f"parameter 'water_polygons' = ['{BOW_TIE}'] refused: water[0]: edges 0 and 2 "
      'intersect (the polygon is self-intersecting)', process=True),
    p('terrain_manager', 'out of range', 'dwell_time:=-1.0',
      "parameter 'dwell_time' = -1.0 refused: must be >= 0"),
    p('terrain_manager', 'wrong type', 'dwell_time:=soon',
      "parameter 'dwell_time' = 'soon' refused: must be of type float"),
    Case('terrain_manager', 'bound below desired', ('--ros-args',) + GEOFENCE + (
        '-p', 'water_threshold:=-1.0', '-p', 'ground_threshold:=-2.0'),
        "parameter 'ground_threshold' = -2.0 refused: ground_threshold (-2.0) must be above "
        'water_threshold (-1.0)'),
    Case('terrain_manager', 'out of range', ('--ros-args',) + GEOFENCE + (
        '-p', "target_nodes:=['plant']"),
        "parameter 'target_nodes' = ['plant'] refused: must not name the plant"),
    Case('terrain_manager', 'unreadable params file', ('--ros-args',) + GEOFENCE + (
        '-p', f'ground_params_file:={MISSING}'),
        f"parameter 'ground_params_file' = '{MISSING}' refused: {MISSING}: cannot read "
        '(No such file or directory)'),
    f('terrain_manager', 'unreadable params file', 'a_list.yaml',
      'params file {tmp}/a_list.yaml: not a ROS 2 params file'),
    # plant
    f('plant', 'empty water polygon', 'empty_polygon.yaml',
      "parameter 'water_polygons' = ['[]'] refused: water[0]: a polygon needs at least 3 "
      'vertices, got 0', process=True),
    p('plant', 'self-intersecting polygon', f"water_polygons:=['{BOW_TIE}']",
      f"parameter 'water_polygons' = ['{BOW_TIE}'] refused: water[0]: edges 0 and 2 "
      'intersect (the polygon is self-intersecting)'),
    p('plant', 'negative mass', 'ground_params_file:={tmp}/plant_negative_mass.yaml',
      "parameter 'ground_params_file' = '{tmp}/plant_negative_mass.yaml' refused: "
      '{tmp}/plant_negative_mass.yaml: plant.model.m1: must be > 0 (a mass or inertia), got '
      '-6.5'),
    p('plant', 'negative mass', 'water_params_file:={tmp}/plant_negative_inertia.yaml',
      "parameter 'water_params_file' = '{tmp}/plant_negative_inertia.yaml' refused: "
      '{tmp}/plant_negative_inertia.yaml: plant.model.m3: must be > 0 (a mass or inertia), '
      'got -0.1'),
    p('plant', 'out of range', 'step:=0.5',
      "parameter 'step' = 0.5 refused: must be in [1e-05, 0.01]"),
    p('plant', 'out of range', 'seed:=-1', "parameter 'seed' = -1 refused: must be >= 0"),
    p('plant', 'out of range', 'real_time_factor:=2.0',
      "parameter 'real_time_factor' = 2.0 refused: must be 1 without publish_clock"),
    p('plant', 'wrong type', 'max_catch_up:=2.5',
      "parameter 'max_catch_up' = 2.5 refused: must be of type int"),
    p('plant', 'non-finite', 'initial.x:=.nan',
      "parameter 'initial.x' = nan refused: must be a finite number"),
    p('plant', 'unreadable params file', f'scenario:={MISSING}',
      f"parameter 'scenario' = '{MISSING}' refused: cannot read scenario '{MISSING}': "
      'No such file or directory'),
    p('plant', 'unreadable params file', f'ground_params_file:={MISSING}',
      f"parameter 'ground_params_file' = '{MISSING}' refused: {MISSING}: cannot read "
      '(No such file or directory)'),
    # MAVLink bridge
    f('mavlink_bridge', 'wrong type', 'int_for_float.yaml',
      "parameter 'command_timeout' = 1 refused: must be a floating-point number (write 1.0)",
      process=True),
    p('mavlink_bridge', 'wrong type', 'baud:=fast',
      "parameter 'baud' = 'fast' refused: must be of type int"),
    p('mavlink_bridge', 'wrong type', 'baud:=12.5',
      "parameter 'baud' = 12.5 refused: must be of type int"),
    p('mavlink_bridge', 'out of range', 'command_timeout:=0.0',
      "parameter 'command_timeout' = 0.0 refused: must be in (0, 5]"),
    p('mavlink_bridge', 'out of range', 'command_timeout:=10.0',
      "parameter 'command_timeout' = 10.0 refused: must be in (0, 5]"),
    p('mavlink_bridge', 'out of range', 'max_thrust:=-1.0',
      "parameter 'max_thrust' = -1.0 refused: must be > 0"),
    p('mavlink_bridge', 'non-finite', 'heartbeat_timeout:=.inf',
      "parameter 'heartbeat_timeout' = inf refused: must be a finite number"),
    p('mavlink_bridge', 'bound below desired', 'pwm_min:=1600',
      'mavlink_bridge parameters refused: PWM range must satisfy 800 <= pwm_min < pwm_trim < '
      'pwm_max <= 2200'),
    p('mavlink_bridge', 'out of range', 'connection:=bogus:thing',
      'mavlink_bridge parameters refused: connection: connection must be a serial device'),
    f('mavlink_bridge', 'unreadable params file', MISSING,
      f'params file {MISSING}: cannot read (No such file or directory)'),
    # simulated flight controller (argparse options)
    a('wrong type', ['--rate', 'fast'], "argument --rate: invalid float value: 'fast'"),
    a('out of range', ['--rate', '-5'], 'loop rate must be a finite number > 0 (got -5.0)',
      process=True),
    a('non-finite', ['--rate', 'nan'], 'loop rate must be a finite number > 0 (got nan)'),
    a('out of range', ['--override-timeout', '0'],
      'override timeout must be a finite number > 0 (got 0.0)'),
    a('out of range', ['--port', '99999'], 'port 99999 must be in [1, 65535]'),
    a('non-finite', ['--x', 'inf'], '--x must be a finite number (got inf)'),
    a('unreadable params file', ['--scenario', MISSING],
      f"cannot read scenario '{MISSING}': No such file or directory"),
    a('unreadable params file', ['--scenario', '{tmp}/not_yaml.yaml'], 'while parsing'),
    a('empty water polygon', ['--scenario', '{tmp}/empty_water.yaml'],
      'water polygon needs at least 3 points, got 0'),
]


def _fill(text, tmp):
    return text.replace('{tmp}', str(tmp))


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    """Write the files the cases name; return their folder."""
    tmp = tmp_path_factory.mktemp('bad_params')
    for name, body in FILES.items():
        (tmp / name).write_text(body)
    return tmp


@pytest.fixture(autouse=True)
def _domain(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', DOMAIN_ID)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def _error_lines(err):
    """Return stderr's lines without rcl's own log lines (``[ERROR] [...] [rcl]: ...``)."""
    return [line for line in err.splitlines()
            if line.strip() and not line.startswith('[ERROR]') and not line.startswith('[WARN]')
            and not line.startswith('[INFO]') and not line.lstrip().startswith('usage:')
            and not line.startswith(' ')]


def _guarded(cls):
    """Return a factory that stops the node instead of spinning it (the case was accepted)."""
    def factory():
        node = cls()
        rclpy.try_shutdown()
        return node
    return factory


def _run_in_process(case, tmp, capfd):
    args = [_fill(x, tmp) for x in case.args]
    if case.exe == 'fake_flight_controller':
        with pytest.raises(SystemExit) as info:
            fake_fc.main(args + ['--duration', '0.1'])
        code = info.value.code
    else:
        code = run_node(_guarded(NODES[case.exe]), args=[case.exe] + args)
    return code, capfd.readouterr().err


def _check(case, code, err, tmp, how):
    expect = _fill(case.expect, tmp)
    lines = _error_lines(err)
    assert 'Traceback' not in err, f'{how}: traceback on stderr:\n{err}'
    assert code == 2, f'{how}: exit code {code} (expected 2), stderr:\n{err}'
    assert len(lines) == 1, f'{how}: expected one line, got {lines}'
    line = lines[0]
    prefix = ('fake_flight_controller: error: ' if case.exe == 'fake_flight_controller'
              else 'error: ')
    assert line.startswith(prefix), line
    assert expect in line, f'{how}: {expect!r} not in {line!r}'


@pytest.mark.parametrize('case', CASES, ids=[c.name for c in CASES])
def test_bad_value_is_refused_in_one_line_with_exit_2(case, files, capfd):
    code, err = _run_in_process(case, files, capfd)
    _check(case, code, err, files, 'in-process')


PROCESS_CASES = [c for c in CASES if c.process]


@pytest.fixture(scope='module')
def process_results(files):
    """Start every process case of the table at once; return {case: (code, stderr, wall)}."""
    env = dict(os.environ, ROS_DOMAIN_ID=DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    procs = {}
    for case in PROCESS_CASES:
        argv = [executable(case.exe)] + [_fill(x, files) for x in case.args]
        if case.exe == 'fake_flight_controller':
            argv += ['--duration', '0.1']
        procs[case] = (subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                        text=True, env=env), time.monotonic())
    out = {}
    for case, (proc, t0) in procs.items():
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            err += '\n(still running after 120 s: the value was accepted)'
        out[case] = (proc.returncode, err, time.monotonic() - t0)
    return out


def test_every_executable_has_a_process_case():
    assert {c.exe for c in PROCESS_CASES} == set(EXECUTABLES)
    assert {c.exe for c in CASES} == set(EXECUTABLES)


@pytest.mark.parametrize('case', PROCESS_CASES, ids=[c.name for c in PROCESS_CASES])
def test_installed_executable_refuses_in_one_line_with_exit_2(case, process_results, files):
    code, err, _ = process_results[case]
    _check(case, code, err, files, f'process {case.exe}')


def test_the_table_covers_every_class(capsys):
    classes = {c.klass for c in CASES}
    assert classes >= {'wrong type', 'out of range', 'non-finite', 'p outside (0,1)',
                       'bound below desired', 'negative mass', 'empty water polygon',
                       'self-intersecting polygon', 'unreadable params file'}
    per_exe = {exe: sum(1 for c in CASES if c.exe == exe) for exe in EXECUTABLES}
    with capsys.disabled():
        print(f'\nbad-parameter cases tried: {len(CASES)} in-process + {len(PROCESS_CASES)} as '
              f'processes of the installed executables ({len(classes)} classes; per '
              'executable: ' + ', '.join(f'{k} {v}' for k, v in per_exe.items()) + ')')
    assert min(per_exe.values()) >= 5


def test_a_valid_start_is_not_refused(files, capfd):
    # The harness itself: a valid start is accepted (exit 0, no error line), so a refusal
    # above is the node's doing.
    code = run_node(_guarded(SpeedControllerNode),
                    args=['speed_controller', '--ros-args', '-p', 'mass:=7.0'])
    err = capfd.readouterr().err
    assert code == 0, err
    assert not [line for line in _error_lines(err) if line.startswith('error:')]
