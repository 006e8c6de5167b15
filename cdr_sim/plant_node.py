"""
The ``plant`` node: the simulated robot (:class:`cdr_sim.dynamics.Plant`) on ROS topics.

Subscribes ``cmd/thrust`` (wrench.force.x = F_u) and ``cmd/torque`` (wrench.torque.z = T_r),
geometry_msgs/WrenchStamped; a command older than ``command_timeout`` (simulated time, from
its reception) counts as zero, as does a command never received. Publishes ``odom``
(nav_msgs/Odometry, ``odom`` -> ``base_link``, twist in base_link: linear.x = u,
linear.y = v, angular.z = r, the over-ground velocity with drift and current, what a sensor
sees) at ``odom_rate_hz`` of simulated time, ``sim/terrain`` (std_msgs/String, reliable +
transient local: the true domain under the robot, from the plant's own terrain map
``water_polygons``, or fixed by ``domain``) and ``/diagnostics``.

Integration: fixed RK4 steps of ``step`` (1 ms), in batches of ``tick_period`` (10 ms, 10
steps): a steady-clock timer at the tick rate integrates the ticks that are due (in lockstep
with controllers, ``max_catch_up`` per callback, 1 by default, and the controllers' answers
trigger the next due tick at once; otherwise all that are due), keeping simulated time
locked to wall time x ``real_time_factor``. A
plant more than ``max_lag`` seconds behind drops the backlog and counts an overrun (the
simulated time then runs slower than asked; everything stays consistent in simulated time).

With ``publish_clock`` the plant drives ``/clock`` (simulated time from ``start_time``; every
message it publishes is stamped with it) so the rest of the graph can run with
``use_sim_time`` at a multiple of real time; without it the plant runs against the wall
clock (``real_time_factor`` must be 1 and the stamps are the node clock's).

Lockstep (``lockstep``, on by default): while commands are coming in (a command younger than
``command_timeout``), the next tick waits until each live command stream has answered the
last odometry (a command stamped at or after it: the controllers stamp their commands with
the odometry's stamp; only a stream whose last command carried the stamp of a published
odometry takes part, so a teleop tool's unstamped commands or a stale controller's watchdog
zeros never hold the plant), for at most ``lockstep_timeout`` of wall time. The simulated
odometry-to-command latency is then that of the real graph (a fraction of a tick) instead
of one or two ticks of executor and scheduling order, also at a real-time factor above 1
and with every node in one process; a graph too slow for the factor slows the simulation
down instead of adding delay. Without commands (or with lockstep off) the plant runs freely.

Hold (``hold_until_commanded``, off by default, on in the sim-in-the-loop runs): until the
first non-zero command the robot stays at its start state (time, odometry and ``/clock`` go
on; no motion, no disturbance), as a real robot waits on the start line while its stack comes
up; the random disturbances then start from their beginning. Zero commands (a stale
controller's watchdog) do not release it.

Model parameters of both domains come from the ``plant`` section of the domain params files
(``ground_params_file`` / ``water_params_file``, by default the package's
``config/ground.yaml`` / ``config/water.yaml``): ``model.*`` are
:class:`cdr_sim.dynamics.ModelParameters` keys (k1, k2, k3 follow from the masses unless
given, formula 12), ``drive.*`` are :class:`cdr_control.mixing.DriveLimits` keys. The plant
reads both files itself, whichever file it was started with: the domain is the truth, it is
never set from outside.

Scenario: ``scenario`` names a mission of :mod:`cdr_sim.scenarios` (or a scenario YAML file);
it then gives the initial state, the water polygons (unless ``water_polygons`` is set), the
disturbances per domain and the drifts (seeded from ``seed``). Without it, the ``initial.*``,
``disturbance.<domain>.<u|v|r>.{mean,std}``, ``drift.*``, ``current.*`` and ``seed``
parameters describe them (all zero by default: a still robot stays still).
"""

from collections import deque
import sys
import time
from typing import Any, Deque, Dict, List, Optional

from cdr_control import terrain
from cdr_control.geometry import yaw_to_quaternion
from cdr_control.mixing import DriveLimits, ground_drive_limits, water_drive_limits
from cdr_control.nodes import common
from cdr_control.nodes._runner import run_node, StartupError
from cdr_sim import disturbances as dist
from cdr_sim import dynamics, scenarios
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

NODE_NAME = 'plant'
CHANNELS = ('u', 'v', 'r')
UNITS = {'u': 'm/s^2', 'v': 'm/s^2', 'r': 'rad/s^2'}
MODEL_KEYS = tuple(f.name for f in dynamics.ModelParameters.__dataclass_fields__.values()
                   if f.name != 'domain')
DRIVE_KEYS = tuple(DriveLimits.__dataclass_fields__)


def parameter_specs() -> List[common.ParamSpec]:
    """Return the node's parameter table."""
    specs = [
        common.ParamSpec('ground_params_file', '',
                         'Params file with the ground model (plant.model.*, plant.drive.*); '
                         'empty: config/ground.yaml of the package', read_only=True),
        common.ParamSpec('water_params_file', '',
                         'Params file with the water model; empty: config/water.yaml of the '
                         'package', read_only=True),
        common.choice('domain', 'map', 'map: the terrain map decides (the truth); ground or '
                      'water: fixed', ('map',) + dynamics.DOMAINS),
        common.ParamSpec('water_polygons', [''],
                         'The terrain map: water polygons in the odom frame, each a string '
                         '"[[x, y], [x, y], [x, y], ...]"; empty strings are ignored'),
        common.ParamSpec('scenario', '',
                         'A mission of cdr_sim.scenarios or a scenario YAML file: it gives '
                         'the initial state, water, disturbances, drifts and seed',
                         read_only=True),
        common.rate('odom_rate_hz', 100.0, 'Odometry rate (simulated time)'),
        common.ParamSpec('step', 0.001, 'Integration step (RK4)', low=1e-5, high=0.01,
                         unit='s', read_only=True),
        common.ParamSpec('tick_period', 0.01,
                         'Simulated time integrated per timer tick (a multiple of step)',
                         low=0.0, high=0.1, low_open=True, unit='s', read_only=True),
        common.ParamSpec('max_catch_up', 1, 'Ticks integrated in one timer callback while '
                         'commands come in (1: the other nodes answer every tick)', low=1,
                         high=100),
        common.positive('max_lag', 0.5, 'Wall time the plant may fall behind before it drops '
                        'the backlog (and counts an overrun)', 's'),
        common.ParamSpec('lockstep', True,
                         'Wait (up to lockstep_timeout) for the commands that answer the last '
                         'odometry before the next tick, while commands are coming in'),
        common.positive('lockstep_timeout', 0.05,
                        'Longest wait for an answer to the last odometry (wall time)', 's'),
        common.positive('command_timeout', 0.2,
                        'A command older than this (simulated time) counts as zero', 's'),
        common.ParamSpec('hold_until_commanded', False,
                         'Keep the robot at its start state (time runs, no motion, no '
                         'disturbance) until the first non-zero command', read_only=True),
        common.ParamSpec('publish_clock', False,
                         'Drive /clock with the simulated time (else run on the wall clock)',
                         read_only=True),
        common.ParamSpec('real_time_factor', 1.0,
                         'Simulated seconds per wall second (publish_clock only, else 1)',
                         low=0.0, high=100.0, low_open=True),
        common.ParamSpec('start_time', 0.0, 'Simulated time at start', low=0.0, unit='s',
                         read_only=True),
        common.ParamSpec('frame_id', 'odom', 'Odometry frame', read_only=True),
        common.ParamSpec('child_frame_id', 'base_link', 'Body frame', read_only=True),
        common.ParamSpec('seed', 1, 'Seed of the random disturbances', low=0, read_only=True),
        common.positive('disturbance_period', dist.PAPER_PERIOD,
                        'Redraw period of the random disturbances', 's', read_only=True),
        common.ParamSpec('drift.lateral_velocity', 0.0,
                         'Body-frame lateral drift velocity (FLU: + = left), both domains',
                         unit='m/s', read_only=True),
        common.non_negative('drift.start_time', 0.0, 'Start of the body drift', 's',
                            read_only=True),
        common.ParamSpec('current.east', 0.0, 'Water current, east component (water only)',
                         unit='m/s', read_only=True),
        common.ParamSpec('current.north', 0.0, 'Water current, north component (water only)',
                         unit='m/s', read_only=True),
        common.non_negative('current.start_time', 0.0, 'Start of the water current', 's',
                            read_only=True),
    ]
    for name, unit in (('x', 'm'), ('y', 'm'), ('yaw', 'rad'), ('u', 'm/s'), ('v', 'm/s'),
                       ('r', 'rad/s')):
        specs.append(common.ParamSpec(f'initial.{name}', 0.0, f'Initial {name}', unit=unit,
                                      read_only=True))
    for domain in dynamics.DOMAINS:
        for channel in CHANNELS:
            specs.append(common.ParamSpec(
                f'disturbance.{domain}.{channel}.mean', 0.0,
                f'Mean of the {domain} {channel} disturbance acceleration',
                unit=UNITS[channel], read_only=True))
            specs.append(common.non_negative(
                f'disturbance.{domain}.{channel}.std', 0.0,
                f'Standard deviation of the {domain} {channel} disturbance (0: constant)',
                UNITS[channel], read_only=True))
    return specs


def validate(values: Dict[str, Any]) -> Optional[str]:
    """Cross-check a candidate set of values; return a one-line reason or None."""
    ratio = values['tick_period'] / values['step']
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        return common.refusal('tick_period', values['tick_period'],
                              f'must be a whole multiple of step ({values["step"]!r})')
    if not values['publish_clock'] and values['real_time_factor'] != 1.0:
        return common.refusal('real_time_factor', values['real_time_factor'],
                              'must be 1 without publish_clock (the plant then runs against '
                              'the wall clock)')
    try:
        terrain.TerrainMap.from_strings(values['water_polygons'])
    except ValueError as exc:
        return common.refusal('water_polygons', values['water_polygons'], str(exc))
    for key in ('frame_id', 'child_frame_id'):
        if not values[key].strip():
            return common.refusal(key, values[key], 'must not be empty')
    return None


def domain_model(sections: Dict[str, Dict[str, Any]], domain: str, path: str):
    """
    Return ``(ModelParameters, DriveLimits)`` of ``domain`` from a params file's plant section.

    Parameters
    ----------
    sections : dict
        The file, from :func:`cdr_control.terrain.load_params_file`.
    domain : str
        ``'ground'`` or ``'water'``.
    path : str
        The file's path, for the messages.

    Raises
    ------
    ValueError
        One line naming the file, the key, the value and the rule.

    """
    section = terrain.node_section(sections, NODE_NAME)
    model: Dict[str, Any] = {}
    drive: Dict[str, Any] = {}
    for key, value in section.items():
        group, _, name = key.partition('.')
        if group == 'model' and name:
            model[name] = value
        elif group == 'drive' and name:
            drive[name] = value
    where = f'{path}: plant'
    for key, value in list(model.items()) + list(drive.items()):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{where}: {key} = {value!r} must be a number')
    try:
        if not model:
            params = dynamics.default_parameters(domain)
        else:
            if not {'k1', 'k2', 'k3'} & set(model) and {'m1', 'm2', 'm3'} <= set(model):
                model['k1'], model['k2'], model['k3'] = dynamics.water_coupling(
                    float(model['m1']), float(model['m2']), float(model['m3']))
            model['domain'] = domain
            params = dynamics.ModelParameters.from_mapping(
                model, base=dynamics.default_parameters(domain))
    except ValueError as exc:
        raise ValueError(f'{where}.model.{exc}') from None
    base = ground_drive_limits() if domain == 'ground' else water_drive_limits()
    try:
        limits = DriveLimits.from_mapping(drive, base=base)
    except ValueError as exc:
        raise ValueError(f'{where}.drive: {exc}') from None
    return params, limits


class PlantNode(Node):
    """The simulated robot (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = common.ParameterTable(self, parameter_specs(), validate=validate,
                                            apply=self._apply_parameters)
        values = self.params.values
        self.model_files: Dict[str, str] = {}
        models: Dict[str, Any] = {}
        limits: Dict[str, Any] = {}
        for domain in dynamics.DOMAINS:
            name = f'{domain}_params_file'
            path = values[name] or terrain.default_config_file(f'{domain}.yaml')
            try:
                models[domain], limits[domain] = domain_model(
                    terrain.load_params_file(path), domain, path)
            except ValueError as exc:
                raise StartupError(common.refusal(name, values[name], str(exc))) from None
            self.model_files[domain] = path
        setup = self._scenario_setup(values)
        self.terrain_map = terrain.TerrainMap.from_strings(values['water_polygons'])
        if not len(self.terrain_map) and setup['water']:
            self.terrain_map = terrain.TerrainMap(
                [terrain.Polygon(p, name=f'scenario water[{i}]')
                 for i, p in enumerate(setup['water'])])
        start = values['start_time']
        try:
            self.plant = dynamics.Plant(
                ground=models['ground'], water=models['water'], state=setup['state'],
                disturbance=setup['disturbance'], drift=setup['drift'], limits=limits,
                domain=self._fixed_or_map_domain(setup['state'][0], setup['state'][1]),
                terrain=self._terrain_function(), time=start, seed=setup['seed'])
        except ValueError as exc:
            raise StartupError(f'plant: {exc}') from None
        self._dt = values['step']
        self._steps_per_tick = int(round(values['tick_period'] / values['step']))
        self._odom_period_ns = int(round(1e9 / values['odom_rate_hz']))
        self._next_odom_ns = int(round(start * 1e9))
        self._thrust = 0.0
        self._torque = 0.0
        self._thrust_ns: Optional[int] = None
        self._torque_ns: Optional[int] = None
        # Header stamps (ns) of the last commands and of the last odometry (lockstep).
        self._thrust_stamp = -1
        self._torque_stamp = -1
        self._thrust_echo = False
        self._torque_echo = False
        self._odom_stamp = -1
        self._odom_stamps: Deque[int] = deque(maxlen=64)
        self._odom_wall = 0.0
        self.lockstep_waits = 0
        self._waiting = False
        self.lockstep_timeouts = 0
        self.stale_steps = 0
        self.overruns = 0
        # hold_until_commanded: the state the robot is held at until the first command.
        self._held_state = setup['state'] if values['hold_until_commanded'] else None
        self.held_seconds = 0.0
        self.ticks = 0
        self.warner = common.ThrottledWarner(self)
        self.terrain_pub = self.create_publisher(String, 'sim/terrain', common.LATCHED_QOS)
        self.odom_pub = self.create_publisher(Odometry, 'odom', common.SENSOR_PUB_QOS)
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', 10)
                          if values['publish_clock'] else None)
        self.create_subscription(WrenchStamped, 'cmd/thrust', self._on_thrust,
                                 common.STREAM_QOS)
        self.create_subscription(WrenchStamped, 'cmd/torque', self._on_torque,
                                 common.STREAM_QOS)
        self._odom = Odometry()
        self._odom.header.frame_id = values['frame_id']
        self._odom.child_frame_id = values['child_frame_id']
        self._published_domain = None
        self._publish_terrain()
        self._publish_odom()
        self._publish_clock()
        # The wall-time reference is taken at the first tick (spinning may start later).
        self._wall0: Optional[float] = None
        self._sim0_ns = self._now_ns()
        self._tick_wall = values['tick_period'] / values['real_time_factor']
        self._timer = self.create_timer(self._tick_wall, self._on_tick,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diagnostics = common.DiagnosticsPublisher(self, self._status)
        x, y, psi = setup['state'][:3]
        self.get_logger().info(
            f'plant at ({x:g}, {y:g}, {psi:g}) on {self.plant.domain}; domain '
            f'{values["domain"]}; {len(self.terrain_map)} water polygon(s); step '
            f'{self._dt:g} s x {self._steps_per_tick} per tick; real-time factor '
            f'{values["real_time_factor"]:g}; '
            + ('driving /clock' if values['publish_clock'] else 'wall clock')
            + f'; models from {self.model_files["ground"]}, {self.model_files["water"]}'
            + (f'; scenario {values["scenario"]}' if values['scenario'] else ''))

    # Set-up ------------------------------------------------------------------------------
    def _scenario_setup(self, values: Dict[str, Any]) -> Dict[str, Any]:
        """Return state, disturbance profiles, drifts, water and seed (scenario or params)."""
        if values['scenario']:
            try:
                scenario = scenarios.load_scenario(values['scenario'])
            except ValueError as exc:
                raise StartupError(common.refusal('scenario', values['scenario'],
                                                  str(exc))) from None
            if not isinstance(scenario, scenarios.MissionScenario):
                raise StartupError(common.refusal('scenario', values['scenario'],
                                                  'must be a mission scenario'))
            seed = values['seed']
            return {
                'state': tuple(scenario.start),
                'disturbance': {d: scenario.disturbances[d].build(f'{seed}/{d}')
                                for d in dynamics.DOMAINS},
                'drift': [d.build() for d in scenario.drifts] or None,
                'water': scenario.water, 'seed': None}
        period = values['disturbance_period']
        profiles = {}
        for domain in dynamics.DOMAINS:
            channels = {}
            for channel in CHANNELS:
                prefix = f'disturbance.{domain}.{channel}'
                channels[channel] = scenarios.ChannelDisturbance(
                    values[f'{prefix}.mean'], values[f'{prefix}.std'], period)
            profiles[domain] = scenarios.DomainDisturbance(**channels).build(
                f'{values["seed"]}/{domain}')
        drifts = []
        if values['drift.lateral_velocity'] != 0.0:
            drifts.append(dist.BodyDrift(values['drift.lateral_velocity'],
                                         values['drift.start_time']))
        if values['current.east'] != 0.0 or values['current.north'] != 0.0:
            drifts.append(dist.Current(values['current.east'], values['current.north'],
                                       values['current.start_time']))
        state = tuple(values[f'initial.{k}'] for k in ('x', 'y', 'yaw', 'u', 'v', 'r'))
        return {'state': state, 'disturbance': profiles, 'drift': drifts or None,
                'water': (), 'seed': None}

    def _fixed_or_map_domain(self, x: float, y: float) -> str:
        fixed = self.params['domain']
        return fixed if fixed != 'map' else self.terrain_map.domain_at(x, y)

    def _terrain_function(self):
        if self.params['domain'] != 'map':
            return None
        return self.terrain_map.domain_at

    def _apply_parameters(self, changed: Dict[str, Any]) -> None:
        values = self.params.values
        if 'water_polygons' in changed:
            self.terrain_map = terrain.TerrainMap.from_strings(values['water_polygons'])
        if {'water_polygons', 'domain'} & set(changed):
            self.plant.terrain = self._terrain_function()
            x, y = self.plant.state[:2]
            self.plant.set_domain(self._fixed_or_map_domain(x, y))
            self._publish_terrain()
        if 'odom_rate_hz' in changed:
            self._odom_period_ns = int(round(1e9 / values['odom_rate_hz']))
            self._next_odom_ns = self._now_ns()
        if 'real_time_factor' in changed:
            self._tick_wall = values['tick_period'] / values['real_time_factor']
            self._timer.timer_period_ns = int(round(self._tick_wall * 1e9))
            self._rebase()
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{k}={v!r}' for k, v in changed.items()))

    def _rebase(self) -> None:
        self._wall0 = time.monotonic()
        self._sim0_ns = self._now_ns()
        self.ticks = 0

    # Commands ----------------------------------------------------------------------------
    def _on_thrust(self, msg: WrenchStamped) -> None:
        try:
            force, _ = common.parse_wrench(msg)
        except common.MalformedMessage as exc:
            self.warner.warn('cmd/thrust', f'dropped cmd/thrust: {exc}')
            return
        self._thrust = force
        self._thrust_ns = self._now_ns()
        if self._held_state is not None and force != 0.0:
            self._release_hold('cmd/thrust')
        self._thrust_stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._thrust_echo = self._thrust_stamp in self._odom_stamps
        if self._waiting or self.params['lockstep']:
            self._on_tick()             # an answer: the next tick may go on at once

    def _on_torque(self, msg: WrenchStamped) -> None:
        try:
            _, torque = common.parse_wrench(msg)
        except common.MalformedMessage as exc:
            self.warner.warn('cmd/torque', f'dropped cmd/torque: {exc}')
            return
        self._torque = torque
        self._torque_ns = self._now_ns()
        if self._held_state is not None and torque != 0.0:
            self._release_hold('cmd/torque')
        self._torque_stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._torque_echo = self._torque_stamp in self._odom_stamps
        if self._waiting or self.params['lockstep']:
            self._on_tick()             # an answer: the next tick may go on at once

    # The loop ----------------------------------------------------------------------------
    def _on_tick(self) -> None:
        if self._wall0 is None:
            self._rebase()
            self._wall0 -= self._tick_wall      # one tick is due now
        due = int((time.monotonic() - self._wall0) / self._tick_wall) - self.ticks
        if due <= 0:
            return
        if due * self._tick_wall > self.params['max_lag']:
            self.overruns += 1
            self.warner.warn('overrun', f'plant behind real time x '
                             f'{self.params["real_time_factor"]:g} by {due} ticks: '
                             'dropping the backlog')
            self.ticks += due - 1
            due = 1
        if self.params['lockstep'] and self._waiting_for_commands():
            self._waiting = True
            return
        self._waiting = False
        # In lockstep with a controller, one tick per callback (each tick's odometry is
        # answered before the next; the answers themselves trigger the ticks that are due);
        # otherwise catch up at once (a loaded machine wakes the process late).
        lockstep = self.params['lockstep'] and self._commands_live()
        n = min(due, self.params['max_catch_up']) if lockstep else due
        self.integrate(n * self._steps_per_tick)
        self.ticks += n
        self._publish_clock()

    def _commands_live(self) -> bool:
        """Return whether a command younger than command_timeout has been received."""
        now = self._now_ns()
        timeout_ns = int(self.params['command_timeout'] * 1e9)
        return any(received is not None and now - received <= timeout_ns
                   for received in (self._thrust_ns, self._torque_ns))

    def _waiting_for_commands(self) -> bool:
        """Return whether a live controller has not yet answered the last odometry."""
        now = self._now_ns()
        timeout_ns = int(self.params['command_timeout'] * 1e9)
        for received, stamp, echo in ((self._thrust_ns, self._thrust_stamp, self._thrust_echo),
                                      (self._torque_ns, self._torque_stamp, self._torque_echo)):
            if received is None or now - received > timeout_ns or not echo or \
                    stamp >= self._odom_stamp:
                continue                    # not live, not an answer to odometry, or answered
            if time.monotonic() - self._odom_wall > self.params['lockstep_timeout']:
                self.lockstep_timeouts += 1
                return False
            self.lockstep_waits += 1
            return True
        return False

    def _release_hold(self, topic: str) -> None:
        self._held_state = None
        self.get_logger().info(f'first command on {topic} after {self.held_seconds:.2f} s of '
                               'hold: the robot moves')

    def _hold(self, steps: int) -> None:
        """Let ``steps`` steps of time pass with the robot held at its start state."""
        plant = self.plant
        dt = self._dt
        for _ in range(steps):
            plant.reset(state=self._held_state, time=plant.time + dt, domain=plant.domain)
            self.held_seconds += dt
            if self._now_ns() >= self._next_odom_ns:
                self._publish_odom()

    def integrate(self, steps: int) -> None:
        """Integrate ``steps`` RK4 steps with the current commands, publishing on the way."""
        if self._held_state is not None:
            self._hold(steps)
            return
        plant = self.plant
        dt = self._dt
        timeout_ns = int(self.params['command_timeout'] * 1e9)
        for _ in range(steps):
            t_ns = self._now_ns()
            thrust = self._thrust if (self._thrust_ns is not None
                                      and t_ns - self._thrust_ns <= timeout_ns) else 0.0
            torque = self._torque if (self._torque_ns is not None
                                      and t_ns - self._torque_ns <= timeout_ns) else 0.0
            if (thrust == 0.0 and self._thrust != 0.0) or (torque == 0.0 and self._torque != 0.0):
                self.stale_steps += 1
            try:
                plant.step(thrust, torque, dt)
            except FloatingPointError as exc:
                self.warner.warn('nonfinite', str(exc))
                return
            if plant.domain != self._published_domain:
                self._publish_terrain()
            if self._now_ns() >= self._next_odom_ns:
                self._publish_odom()

    def _now_ns(self) -> int:
        """Return the simulated time in integer nanoseconds."""
        return int(round(self.plant.time * 1e9))

    def sim_time(self) -> Time:
        """Return the simulated time as an rclpy Time."""
        return Time(nanoseconds=self._now_ns(), clock_type=ClockType.ROS_TIME)

    def _stamp(self):
        if self.clock_pub is not None:
            return self.sim_time().to_msg()
        return self.get_clock().now().to_msg()

    def _publish_odom(self) -> None:
        x, y, psi, u, v, r = self.plant.odometry()
        msg = self._odom
        msg.header.stamp = self._stamp()
        self._odom_stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._odom_stamps.append(self._odom_stamp)
        self._odom_wall = time.monotonic()
        pose = msg.pose.pose
        pose.position.x = x
        pose.position.y = y
        qx, qy, qz, qw = yaw_to_quaternion(psi)
        pose.orientation.z = qz
        pose.orientation.w = qw
        twist = msg.twist.twist
        twist.linear.x = u
        twist.linear.y = v
        twist.angular.z = r
        self.odom_pub.publish(msg)
        self._next_odom_ns += self._odom_period_ns
        if self._next_odom_ns <= self._now_ns():
            self._next_odom_ns = self._now_ns() + self._odom_period_ns

    def _publish_terrain(self) -> None:
        self._published_domain = self.plant.domain
        self.terrain_pub.publish(String(data=self.plant.domain))

    def _publish_clock(self) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=self.sim_time().to_msg()))

    # Diagnostics -------------------------------------------------------------------------
    def _status(self):
        plant = self.plant
        wall = 0.0 if self._wall0 is None else time.monotonic() - self._wall0
        sim = (self._now_ns() - self._sim0_ns) * 1e-9
        values = dict(plant.diagnostics())
        values.update({'achieved_real_time_factor': sim / wall if wall > 0.0 else 0.0,
                       'overruns': self.overruns, 'stale_steps': self.stale_steps,
                       'lockstep_waits': self.lockstep_waits,
                       'lockstep_timeouts': self.lockstep_timeouts,
                       'holding': self._held_state is not None,
                       'held_seconds': self.held_seconds,
                       'dropped_commands': self.warner.counts.get('cmd/thrust', 0)
                       + self.warner.counts.get('cmd/torque', 0)})
        now = self._now_ns()
        timeout_ns = int(self.params['command_timeout'] * 1e9)
        stale = [name for name, stamp in (('cmd/thrust', self._thrust_ns),
                                          ('cmd/torque', self._torque_ns))
                 if stamp is None or now - stamp > timeout_ns]
        if stale:
            return common.WARN, f'{plant.domain}; no fresh {", ".join(stale)} (zero)', values
        return common.OK, plant.domain, values


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(PlantNode, args=args))
