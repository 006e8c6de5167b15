"""
The ``terrain_manager`` node: decides ground or water and switches the nodes' parameters.

Inputs: ``odom`` (nav_msgs/Odometry, the position for the geofence and the surge speed),
``terrain/request`` (std_msgs/String: ``ground``, ``water`` or ``auto``) and ``/diagnostics``
(the surge controller's disturbance estimate eta_hat, key ``disturbance_estimate`` of the
status named ``dynamics_status``). The decision logic is :class:`cdr_control.terrain.
TerrainEstimator` (sources, combination, dwell time, shore margin, eta_hat band).

Output: ``terrain/mode`` (std_msgs/String, reliable + transient local) and, on every change
(and once at start-up with ``apply_on_start``), the new domain's parameters, read from the
``ground_params_file`` / ``water_params_file`` params files (the section of each target node,
under its ``/**`` section), set on each of ``target_nodes`` through its standard parameter
service. ``set_parameters_atomically`` is used by default (``atomic``): a node's cross-checks
(a desired speed below its bound) see the whole new set at once, so the order of the values
does not matter; with ``atomic`` false the plain ``set_parameters`` service is used, and the
values a node refused are sent again while that makes progress. Calls are asynchronous with
a timeout in wall time (``service_timeout``; a node whose service does not appear within
``wait_for_service`` counts as unavailable); the executor never blocks. Which node accepted
what goes to the log and to ``/diagnostics``. Once a second the graph is checked for the
targets' ``/parameter_events`` publishers: a target that appears late (after
``wait_for_service``) or starts again (a new process has lost the domain values) gets the
current mode's parameters.

The plant is never a target: in simulation its domain is the truth (its own terrain map),
not a choice of this node.
"""

import math
import sys
import time
from typing import Any, Dict, List, Optional

from cdr_control import terrain
from cdr_control.nodes import common
from cdr_control.nodes._runner import run_node, StartupError
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from std_msgs.msg import String

NODE_NAME = 'terrain_manager'
DEFAULT_TARGETS = ['guidance', 'speed_controller', 'yaw_rate_controller']


def parameter_specs() -> List[common.ParamSpec]:
    """Return the node's parameter table."""
    return [
        common.ParamSpec('sources', ['operator', 'geofence'],
                         'Decision sources in priority order: operator, geofence, dynamics'),
        common.choice('combination', 'priority',
                      'priority: the first source with an opinion decides; unanimous: the '
                      'operator overrides, else the automatic sources must agree',
                      terrain.COMBINATIONS),
        common.choice('initial_mode', 'ground', 'Mode before any evidence', terrain.DOMAINS,
                      read_only=True),
        common.non_negative('dwell_time', 1.0,
                            'Time a new candidate mode must persist before the switch', 's'),
        common.non_negative('shore_margin', 0.5,
                            'Distance past the shore line before the geofence flips', 'm'),
        common.ParamSpec('water_polygons', [''],
                         'Geofence: water polygons in the odom frame, each a string '
                         '"[[x, y], [x, y], [x, y], ...]"; empty strings are ignored'),
        common.ParamSpec('water_threshold', -1.0,
                         'Dynamics source: water once eta_hat <= this', unit='m/s^2'),
        common.ParamSpec('ground_threshold', -0.75,
                         'Dynamics source: ground once eta_hat >= this (> water_threshold)',
                         unit='m/s^2'),
        common.non_negative('min_speed', 0.3,
                            'Dynamics source: no opinion below this surge speed', 'm/s'),
        common.ParamSpec('dynamics_status', 'speed_controller',
                         'Name of the /diagnostics status that carries eta_hat'),
        common.ParamSpec('dynamics_key', 'disturbance_estimate',
                         'Key of eta_hat in that status'),
        common.positive('odom_timeout', 0.5, 'Odometry older than this is ignored', 's'),
        common.positive('diagnostics_timeout', 3.0,
                        'A disturbance estimate older than this is ignored', 's'),
        common.rate('rate_hz', 20.0, 'Decision rate'),
        common.ParamSpec('ground_params_file', '',
                         'Params file of the ground domain (empty: config/ground.yaml of the '
                         'package)'),
        common.ParamSpec('water_params_file', '',
                         'Params file of the water domain (empty: config/water.yaml of the '
                         'package)'),
        common.ParamSpec('target_nodes', list(DEFAULT_TARGETS),
                         'Nodes that receive the domain parameters (never the plant)'),
        common.ParamSpec('atomic', True,
                         'Use set_parameters_atomically (else set_parameters with retries)'),
        common.positive('service_timeout', 2.0,
                        'Wall-time limit of one parameter service call', 's'),
        common.positive('wait_for_service', 5.0,
                        "Wall time to wait for a target node's parameter service", 's'),
        common.ParamSpec('apply_on_start', True,
                         "Set the initial mode's parameters on the targets at start-up"),
    ]


def resolve_params_file(value: str, domain: str) -> str:
    """Return the params file path for ``domain`` (the package default when empty)."""
    return value if value else terrain.default_config_file(f'{domain}.yaml')


def estimator_config(values: Dict[str, Any]) -> terrain.TerrainConfig:
    """Build the estimator configuration from the parameter values."""
    return terrain.TerrainConfig(
        sources=tuple(values['sources']), combination=values['combination'],
        dwell_time=values['dwell_time'], shore_margin=values['shore_margin'],
        water_threshold=values['water_threshold'],
        ground_threshold=values['ground_threshold'], min_speed=values['min_speed'])


def _check_targets(targets: List[str]) -> Optional[str]:
    if not targets or any(not isinstance(t, str) or not t.strip() for t in targets):
        return 'must be a non-empty list of node names'
    if len(set(targets)) != len(targets):
        return 'names a node twice'
    for target in targets:
        if target.rstrip('/').rsplit('/', 1)[-1] == 'plant':
            return ('must not name the plant: in simulation its domain is the truth, '
                    'not a choice')
    return None


def validate(values: Dict[str, Any]) -> Optional[str]:
    """Cross-check a candidate set of values; return a one-line reason or None."""
    try:
        estimator_config(values).validate()
    except ValueError as exc:
        name = str(exc).split(' ', 1)[0].rstrip(':')
        if name in values:
            return common.refusal(name, values[name], str(exc))
        return common.refusal('sources', values['sources'], str(exc))
    try:
        geofence = terrain.TerrainMap.from_strings(values['water_polygons'])
    except ValueError as exc:
        return common.refusal('water_polygons', values['water_polygons'], str(exc))
    if 'geofence' in values['sources'] and not len(geofence):
        return common.refusal('water_polygons', values['water_polygons'],
                              'the geofence source needs at least one water polygon')
    problem = _check_targets(list(values['target_nodes']))
    if problem is not None:
        return common.refusal('target_nodes', values['target_nodes'], problem)
    for key in ('dynamics_status', 'dynamics_key'):
        if not values[key].strip():
            return common.refusal(key, values[key], 'must not be empty')
    for domain in terrain.DOMAINS:
        name = f'{domain}_params_file'
        path = resolve_params_file(values[name], domain)
        try:
            terrain.load_params_file(path)
        except ValueError as exc:
            return common.refusal(name, values[name], str(exc))
    return None


class TerrainManagerNode(Node):
    """The terrain-mode manager (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = common.ParameterTable(self, parameter_specs(), validate=validate,
                                            apply=self._apply_parameters)
        values = self.params.values
        self.domain_files: Dict[str, str] = {}
        self.domain_params: Dict[str, Dict[str, Dict[str, Any]]] = {}
        self._load_domain_files(values)
        geofence = terrain.TerrainMap.from_strings(values['water_polygons'])
        self.estimator = terrain.TerrainEstimator(estimator_config(values), geofence,
                                                  values['initial_mode'])
        self.warner = common.ThrottledWarner(self)
        self._position = None
        self._speed = None
        self._odom_ns: Optional[int] = None
        self._eta: Optional[float] = None
        self._eta_ns: Optional[int] = None
        self._request: Optional[str] = None
        self.mode = self.estimator.mode
        self._evidence_seen = False
        # Per target node: {'status', 'detail', 'mode'} of the last application.
        self.apply_report: Dict[str, Dict[str, str]] = {}
        self.applied_mode: Optional[str] = None
        self._generation = 0
        self._jobs: Dict[str, Dict[str, Any]] = {}
        self._param_clients: Dict[tuple, Any] = {}

        self.mode_pub = self.create_publisher(String, 'terrain/mode', common.LATCHED_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, common.SENSOR_SUB_QOS)
        self.create_subscription(String, 'terrain/request', self._on_request,
                                 QoSProfile(depth=10))
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 common.DIAGNOSTICS_QOS)
        self._timer = self.create_timer(1.0 / values['rate_hz'], self._on_timer)
        # Service deadlines run on a steady clock: they mean wall time, also with sim time.
        self._service_timer = self.create_timer(
            0.05, self._on_service_tick, clock=Clock(clock_type=ClockType.STEADY_TIME),
            autostart=False)
        # A target that starts again (a new process) has lost the domain parameters: the
        # graph is checked five times a second (a local query, no traffic) for a new instance
        # of each target (a new endpoint of its /parameter_events publisher) and the mode's
        # parameters are set on it again: a restarted controller commands with the other
        # domain's bound and limit until then.
        self._instances: Dict[str, set] = {t: set() for t in values['target_nodes']}
        self._graph_timer = self.create_timer(
            0.2, self._check_restarts, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diagnostics = common.DiagnosticsPublisher(self, self._status)
        self._publish_mode()
        self.get_logger().info(
            f'terrain mode {self.mode}; sources {list(values["sources"])} '
            f'({values["combination"]}); {len(geofence)} water polygon(s); targets '
            f'{list(values["target_nodes"])}; ground {self.domain_files["ground"]}, '
            f'water {self.domain_files["water"]}')
        if values['apply_on_start']:
            self._start_application(self.mode)

    # Parameters --------------------------------------------------------------------------
    def _load_domain_files(self, values: Dict[str, Any]) -> None:
        for domain in terrain.DOMAINS:
            name = f'{domain}_params_file'
            path = resolve_params_file(values[name], domain)
            try:
                self.domain_params[domain] = terrain.load_params_file(path)
            except ValueError as exc:
                raise StartupError(common.refusal(name, values[name], str(exc))) from None
            self.domain_files[domain] = path
        for target in values['target_nodes']:
            for domain in terrain.DOMAINS:
                if not terrain.node_section(self.domain_params[domain], target):
                    self.get_logger().warning(
                        f'{self.domain_files[domain]} has no parameters for {target}')

    def _apply_parameters(self, changed: Dict[str, Any]) -> None:
        values = self.params.values
        if {'ground_params_file', 'water_params_file', 'target_nodes'} & set(changed):
            self._load_domain_files(values)
        rebuild = {'sources', 'combination', 'dwell_time', 'shore_margin', 'water_polygons',
                   'water_threshold', 'ground_threshold', 'min_speed'}
        if rebuild & set(changed):
            estimator = terrain.TerrainEstimator(
                estimator_config(values),
                terrain.TerrainMap.from_strings(values['water_polygons']), self.mode)
            estimator.request = self.estimator.request
            self.estimator = estimator
        if 'rate_hz' in changed:
            self._timer.timer_period_ns = int(1e9 / values['rate_hz'])
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{k}={v!r}' for k, v in changed.items()))

    # Inputs ------------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_odom(self, msg: Odometry) -> None:
        try:
            x, y, _, u, _, _ = common.parse_odometry(msg)
        except common.MalformedMessage as exc:
            self.warner.warn('odom', f'dropped odom: {exc}')
            return
        self._position = (x, y)
        self._speed = u
        self._odom_ns = self._now_ns()

    def _on_request(self, msg: String) -> None:
        request = msg.data.strip().lower()
        if request not in terrain.REQUESTS:
            self.warner.warn('request', f'dropped terrain/request {msg.data!r}: must be one '
                             'of ' + ', '.join(terrain.REQUESTS))
            return
        if request != self.estimator.request:
            self.get_logger().info(f'operator request: {request}')
        self._request = request
        self._on_timer()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        wanted = self.params['dynamics_status']
        key = self.params['dynamics_key']
        for status in msg.status:
            if status.name != wanted and not status.name.startswith(wanted + ':'):
                continue
            for item in status.values:
                if item.key != key:
                    continue
                try:
                    value = float(item.value)
                except ValueError:
                    value = math.nan
                if not math.isfinite(value):
                    self.warner.warn('diagnostics', f'dropped {status.name}/{key} = '
                                     f'{item.value!r}: not a finite number')
                    return
                self._eta = value
                self._eta_ns = self._now_ns()
                return

    # The decision ------------------------------------------------------------------------
    def _fresh(self, stamp_ns: Optional[int], timeout: float, now_ns: int) -> bool:
        return stamp_ns is not None and abs(now_ns - stamp_ns) <= timeout * 1e9

    def _on_timer(self) -> None:
        now_ns = self._now_ns()
        odom_ok = self._fresh(self._odom_ns, self.params['odom_timeout'], now_ns)
        eta_ok = self._fresh(self._eta_ns, self.params['diagnostics_timeout'], now_ns)
        request, self._request = self._request, None
        mode = self.estimator.update(
            now_ns * 1e-9, position=self._position if odom_ok else None, request=request,
            disturbance=self._eta if eta_ok else None,
            speed=self._speed if odom_ok else None)
        if odom_ok and not self._evidence_seen:
            # The first evidence after a (re)start decides at once: initial_mode was a guess,
            # and a terrain manager restarted on the water must not hold the ground section
            # on every node for a dwell time.
            self._evidence_seen = True
            candidate = self.estimator.candidate
            if mode == self.mode and candidate in terrain.DOMAINS and candidate != mode \
                    and self.estimator.switch_count == 0:
                values = self.params.values
                estimator = terrain.TerrainEstimator(
                    estimator_config(values),
                    terrain.TerrainMap.from_strings(values['water_polygons']), candidate)
                estimator.request = self.estimator.request
                estimator.update(now_ns * 1e-9, position=self._position, request=None,
                                 disturbance=self._eta if eta_ok else None, speed=self._speed)
                estimator.switch_count = 1          # the switch from initial_mode
                estimator.last_switch_time = now_ns * 1e-9
                self.estimator = estimator
                mode = estimator.mode
        if mode != self.mode:
            previous, self.mode = self.mode, mode
            self.get_logger().info(f'terrain mode {previous} -> {mode}: '
                                   f'{self.estimator.reasons["decision"]}')
            self._publish_mode()
            self._start_application(mode)
            self.diagnostics.publish_now()

    def _publish_mode(self) -> None:
        self.mode_pub.publish(String(data=self.mode))

    # Setting the domain parameters on the targets ----------------------------------------
    def domain_parameters(self, mode: str, target: str) -> Dict[str, Any]:
        """Return the parameters the ``mode`` params file gives ``target``."""
        return terrain.node_section(self.domain_params[mode], target)

    def _client(self, target: str, atomic: bool):
        key = (target, atomic)
        if key not in self._param_clients:
            if atomic:
                self._param_clients[key] = self.create_client(
                    SetParametersAtomically, f'{target}/set_parameters_atomically')
            else:
                self._param_clients[key] = self.create_client(
                    SetParameters, f'{target}/set_parameters')
        return self._param_clients[key]

    def _start_application(self, mode: str) -> None:
        self._generation += 1
        self._jobs = {}
        self.applied_mode = None
        now = time.monotonic()
        for target in self.params['target_nodes']:
            values = self.domain_parameters(mode, target)
            if not values:
                self.apply_report[target] = {'status': 'nothing to set', 'mode': mode,
                                             'detail': 'no section in the params file'}
                continue
            self._jobs[target] = {'mode': mode, 'pending': dict(values), 'accepted': [],
                                  'refused': {}, 'state': 'waiting', 'since': now,
                                  'future': None, 'generation': self._generation}
            self.apply_report[target] = {'status': 'pending', 'mode': mode,
                                         'detail': f'{len(values)} parameter(s)'}
        if not self._jobs:
            self.applied_mode = mode
            return
        self._service_timer.reset()
        self._on_service_tick()

    def _full_name(self, target: str) -> str:
        if target.startswith('/'):
            return target.rstrip('/')
        return self.get_namespace().rstrip('/') + '/' + target

    def _check_restarts(self) -> None:
        seen: Dict[str, set] = {}
        for info in self.get_publishers_info_by_topic('/parameter_events'):
            name = info.node_namespace.rstrip('/') + '/' + info.node_name
            seen.setdefault(name, set()).add(bytes(info.endpoint_gid))
        for target in self.params['target_nodes']:
            gids = seen.get(self._full_name(target), set())
            known = self._instances.get(target)
            self._instances[target] = (known or set()) | gids
            if known is None or not gids - known:
                continue                    # a new target's first look, or nothing new
            if known:
                self.get_logger().warning(f'{target} started again: setting the {self.mode} '
                                          'parameters on it')
                self._reapply(target)
                continue
            # Its first appearance: set the mode's parameters unless that is done or under way
            # (a node that came up after wait_for_service, or after the last switch).
            report = self.apply_report.get(target)
            if report is None and not self.params['apply_on_start']:
                continue                    # nothing was ever set on it: leave it alone
            if report is None or report['mode'] != self.mode or \
                    report['status'] not in ('accepted', 'pending'):
                self.get_logger().info(f'{target} appeared: setting the {self.mode} '
                                       'parameters on it')
                self._reapply(target)

    def _reapply(self, target: str) -> None:
        job = self._jobs.get(target)
        if job is not None and job['state'] != 'done':
            job['reapply'] = True      # after the call under way (maybe to the old process)
            return
        values = self.domain_parameters(self.mode, target)
        if not values:
            return
        self._jobs[target] = {'mode': self.mode, 'pending': dict(values), 'accepted': [],
                              'refused': {}, 'state': 'waiting', 'since': time.monotonic(),
                              'future': None, 'generation': self._generation}
        self.apply_report[target] = {'status': 'pending', 'mode': self.mode,
                                     'detail': f'{len(values)} parameter(s), node restarted'}
        self.applied_mode = None
        self._service_timer.reset()

    def _send(self, target: str, job: Dict[str, Any]) -> None:
        atomic = self.params['atomic']
        client = self._client(target, atomic)
        params = []
        for name, value in job['pending'].items():
            params.append(Parameter(name, value=value).to_parameter_msg())
        request = (SetParametersAtomically.Request() if atomic
                   else SetParameters.Request())
        request.parameters = params
        job['sent'] = list(job['pending'])
        job['state'] = 'sent'
        job['since'] = time.monotonic()
        future = client.call_async(request)
        job['future'] = future
        generation = job['generation']
        future.add_done_callback(
            lambda f, t=target, g=generation: self._on_response(t, g, f))

    def _on_response(self, target: str, generation: int, future) -> None:
        job = self._jobs.get(target)
        if job is None or job['generation'] != generation or generation != self._generation:
            return
        try:
            response = future.result()
        except Exception as exc:  # noqa: B902 (a failed call is reported, never raised)
            self._finish(target, job, 'error', f'service call failed: {exc}')
            return
        if response is None:
            self._finish(target, job, 'error', 'service call cancelled')
            return
        sent = job['sent']
        if self.params['atomic']:
            if response.result.successful:
                job['accepted'].extend(sent)
                job['pending'] = {}
            else:
                for name in sent:
                    job['refused'][name] = response.result.reason or 'refused'
                job['pending'] = {}
        else:
            retry = {}
            for name, result in zip(sent, response.results):
                if result.successful:
                    job['accepted'].append(name)
                    job['refused'].pop(name, None)
                else:
                    job['refused'][name] = result.reason or 'refused'
                    retry[name] = job['pending'][name]
            progress = len(retry) < len(sent)
            job['pending'] = retry if (retry and progress) else {}
        if job['pending']:
            self._send(target, job)
            return
        if not job['refused']:
            self._finish(target, job, 'accepted', f'{len(job["accepted"])} parameter(s)')
        elif not job['accepted']:
            self._finish(target, job, 'refused', '; '.join(
                sorted(set(job['refused'].values()))))
        else:
            self._finish(target, job, 'partial', f'{len(job["accepted"])} accepted, refused: '
                         + '; '.join(f'{k}: {v}' for k, v in sorted(job['refused'].items())))

    def _finish(self, target: str, job: Dict[str, Any], status: str, detail: str) -> None:
        job['state'] = 'done'
        if job.pop('reapply', False):
            self._reapply(target)
            return
        self.apply_report[target] = {'status': status, 'mode': job['mode'], 'detail': detail}
        text = f'{job["mode"]} parameters on {target}: {status} ({detail})'
        if status == 'accepted':
            self.get_logger().info(text)
        else:
            self.get_logger().error(text)
        if all(j['state'] == 'done' for j in self._jobs.values()):
            self._service_timer.cancel()
            self.applied_mode = job['mode']
            accepted = [t for t, r in self.apply_report.items() if r['status'] == 'accepted']
            self.get_logger().info(f'{job["mode"]} parameters accepted by '
                                   f'{accepted if accepted else "no node"}')
            self.diagnostics.publish_now()

    def _on_service_tick(self) -> None:
        now = time.monotonic()
        for target, job in list(self._jobs.items()):
            if job['state'] == 'waiting':
                client = self._client(target, self.params['atomic'])
                if client.service_is_ready():
                    self._send(target, job)
                elif now - job['since'] > self.params['wait_for_service']:
                    self._finish(target, job, 'unavailable',
                                 f'no parameter service within '
                                 f'{self.params["wait_for_service"]:g} s')
            elif job['state'] == 'sent' and now - job['since'] > self.params['service_timeout']:
                future = job['future']
                if future is not None:
                    future.cancel()
                self._finish(target, job, 'timeout',
                             f'no answer within {self.params["service_timeout"]:g} s')

    # Diagnostics -------------------------------------------------------------------------
    def _status(self):
        reasons = self.estimator.reasons
        values: Dict[str, Any] = {'mode': self.mode, 'candidate': self.estimator.candidate,
                                  'switch_count': self.estimator.switch_count,
                                  'decision': reasons.get('decision', '')}
        for source in self.estimator.config.sources:
            values[f'source.{source}'] = reasons.get(source, '')
        for target, report in self.apply_report.items():
            values[f'apply.{target}'] = f'{report["mode"]}: {report["status"]} ' \
                                        f'({report["detail"]})'
        statuses = {r['status'] for r in self.apply_report.values()}
        if statuses & {'refused', 'partial', 'timeout', 'unavailable', 'error'}:
            bad = sorted(t for t, r in self.apply_report.items()
                         if r['status'] not in ('accepted', 'pending', 'nothing to set'))
            return common.ERROR, f'{self.mode}; parameters not accepted by {bad}', values
        if 'pending' in statuses:
            return common.WARN, f'{self.mode}; setting parameters', values
        return common.OK, f'{self.mode}', values


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(TerrainManagerNode, args=args))
