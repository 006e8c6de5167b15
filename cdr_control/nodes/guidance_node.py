"""
The ``guidance`` node: waypoint guidance (FLOS, LOS, ALOS, ELOS) on a timer.

A thin wrapper over :func:`cdr_control.guidance.make_guidance`.

Inputs
    ``odom`` (nav_msgs/Odometry, sensor-data QoS): only stored by its callback; the timer
    parses the newest message once per tick. ``waypoints`` (nav_msgs/Path, reliable +
    transient local): a new mission (>= 2 points). The ``waypoints`` parameter (flat list
    ``[x0, y0, x1, y1, ...]``) is the other way in; the newest of the two wins.
Outputs (every tick while a mission is active and odometry is fresh)
    ``setpoint/pose`` (geometry_msgs/PoseStamped: position = the look-ahead point,
    orientation = psi_d) and ``setpoint/twist`` (geometry_msgs/TwistStamped: linear.x = u_d,
    angular.z = the psi_d rate), reliable, depth 1, frame ``frame_id``.
Mission progress (reliable + transient local, published on every change, so a late
subscriber gets the current state at once)
    ``guidance/progress`` (std_msgs/String, JSON): ``{"mission": n, "state":
    "idle"|"active"|"done"|"stale", "segment": k, "active_waypoint": k + 1 (0-based index of
    the waypoint being approached), "n_waypoints": N, "done": bool, "law": ...}`` and
    ``guidance/done`` (std_msgs/Bool). ``mission`` counts the missions received (a script
    waits for its own); ``state`` is ``stale`` while a mission waits for (fresh) odometry,
    ``idle`` without a mission (an empty ``waypoints`` parameter cancels one). A script waits
    until ``guidance/done`` is true, or for ``"state": "done"`` of its ``mission``.
Diagnostics (``/diagnostics``, at ``diagnostics_rate_hz``)
    y_e, beta_hat, g_hat, y_e_hat, x_e, psi_d, psi_d rate, u_d, the active segment, the
    odometry age and the count of dropped messages; ERROR while odometry is stale.

Stale odometry (none for ``input_timeout``): no setpoints are published (the controllers then
command zero), and the law's observers are reset when odometry returns. Malformed input (NaN
pose, zero quaternion, a Path with fewer than two points or an invalid mission) is dropped
with a throttled warning.

Run-time parameter changes: ``desired_speed``, ``yaw_rate_bound``, ``lookahead``,
``rate_filter_tau`` and the active law's gains are applied in place (observer states kept);
``law``, ``at_end`` and ``acceptance_radius`` rebuild the mission from the active segment on
(progress kept); ``rate_hz`` re-creates the timer. A domain change from the terrain manager
sets ``desired_speed``, ``speed_bound`` and ``yaw_rate_bound`` together
(``set_parameters_atomically``): ``desired_speed < speed_bound`` is checked on the new set.
"""

import json
import math
import sys
from typing import Any, Dict, List, Optional, Tuple

from cdr_control.geometry import yaw_to_quaternion
from cdr_control.guidance import GUIDANCE_LAWS, make_guidance, MissionError, WaypointPath
from cdr_control.nodes import common
from cdr_control.nodes._runner import run_node
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Bool, String

NODE_NAME = 'guidance'

#: Node parameter -> (law, keyword of that law's class).
LAW_PARAMS = {
    'flos.observer_gain': ('flos', 'observer_gain'),
    'flos.convergence_gain': ('flos', 'convergence_gain'),
    'flos.exponent': ('flos', 'exponent'),
    'flos.l1': ('flos', 'l1'),
    'flos.l2': ('flos', 'l2'),
    'alos.gamma': ('alos', 'gamma'),
    'elos.observer_gain': ('elos', 'observer_gain'),
    'elos.use_psid': ('elos', 'use_psid'),
}
#: Parameters applied to the running law by assignment (same name on the law object).
IN_PLACE = ('desired_speed', 'yaw_rate_bound', 'lookahead', 'rate_filter_tau')
#: Parameters that rebuild the mission from the active segment on.
REBUILD = ('law', 'at_end', 'acceptance_radius')


def parameter_specs() -> List[common.ParamSpec]:
    """Return the parameter table of the guidance node."""
    p = common
    return [
        p.choice('law', 'flos', 'Guidance law', GUIDANCE_LAWS),
        p.rate('rate_hz', 100.0, 'Guidance timer rate'),
        p.ParamSpec('desired_speed', 2.0, 'Desired surge speed u_d (below speed_bound)',
                    low=0.0, low_open=True, unit='m/s'),
        p.positive('speed_bound', 2.5, 'Speed bound u_bar of the speed loop (cross-check of '
                   'desired_speed)', unit='m/s'),
        p.positive('yaw_rate_bound', 2.5, 'Yaw-rate bound r_bar: the psi_d rate is clipped to '
                   'it', unit='rad/s'),
        p.positive('lookahead', 2.0, 'Look-ahead distance Delta', unit='m'),
        p.positive('acceptance_radius', 0.01, 'Waypoint acceptance radius R (below the '
                   'shortest segment)', unit='m'),
        p.choice('at_end', 'stop', 'After the last waypoint: stop (u_d = 0, hold the course), '
                 'hold (keep following the last line) or loop', ('stop', 'hold', 'loop')),
        p.positive('rate_filter_tau', 0.02, 'Time constant of the psi_d rate filter', unit='s'),
        p.positive('flos.observer_gain', 0.5, 'FLOS: FESO gain k1o'),
        p.positive('flos.convergence_gain', 0.5, 'FLOS: convergence gain k_y'),
        p.fraction('flos.exponent', 0.5, 'FLOS: exponent p of |y_e|^p'),
        p.positive('flos.l1', 2.0, 'FLOS: FESO gain l1'),
        p.positive('flos.l2', 5.0, 'FLOS: FESO gain l2'),
        p.positive('alos.gamma', 0.3, 'ALOS: adaptation gain gamma'),
        p.positive('elos.observer_gain', 1.5, 'ELOS: ESO gain k'),
        p.ParamSpec('elos.use_psid', False, 'ELOS: use the previous psi_d in the ESO (the '
                    "paper's literal reading)"),
        p.ParamSpec('waypoints', [], 'Mission as a flat list [x0, y0, x1, y1, ...] in the '
                    'odom frame (empty: none; the waypoints topic is the other way in)'),
        p.ParamSpec('frame_id', 'odom', 'Frame of the setpoints', read_only=True),
        p.positive('input_timeout', 0.5, 'Odometry older than this is stale', unit='s'),
        p.ParamSpec('diagnostics_rate_hz', 1.0, 'Rate of the /diagnostics status', low=0.0,
                    high=50.0, low_open=True, unit='Hz'),
    ]


def law_kwargs(values: Dict[str, Any], law: str) -> Dict[str, Any]:
    """Return the keywords of ``make_guidance`` for ``law`` from the node's parameters."""
    kw = {name: values[name] for name in IN_PLACE}
    kw['acceptance_radius'] = values['acceptance_radius']
    kw['at_end'] = values['at_end']
    for name, (owner, key) in LAW_PARAMS.items():
        if owner == law:
            kw[key] = values[name]
    return kw


def validate(values: Dict[str, Any]) -> Optional[str]:
    """Cross-check a candidate parameter set (no side effects); None if it is fine."""
    if not values['desired_speed'] < values['speed_bound']:
        return (f"parameter 'desired_speed' = {values['desired_speed']!r} refused: must be "
                f"below speed_bound = {values['speed_bound']!r}")
    try:
        points = common.parse_flat_points(values['waypoints'])
        if points:
            WaypointPath(points, acceptance_radius=values['acceptance_radius'])
    except (common.MalformedMessage, MissionError) as exc:
        return f"parameter 'waypoints' refused: {exc}"
    return None


class GuidanceNode(Node):
    """
    The guidance node (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``context``, ``parameter_overrides``).

    """

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._guidance = None
        self._points: List[Tuple[float, float]] = []
        self._offset = 0              # index in the mission of the law's first waypoint
        self._mission = 0
        self._odom_msg = None
        self._odom_new = False
        self._odom = None             # (x, y, psi, u, v, r) of the newest valid odometry
        self._stale = True
        self._last_tick_ns = None
        self._out = None
        self._progress_key = None
        self._done = False
        self._warner = common.ThrottledWarner(self)
        self.params = common.ParameterTable(self, parameter_specs(), self._validate,
                                            self._apply)
        values = self.params.values
        self._frame = values['frame_id']
        self._watchdog = common.InputWatchdog(('odom',), values['input_timeout'])

        hot = common.hot_publisher_events
        self._pose_pub = self.create_publisher(PoseStamped, 'setpoint/pose', common.STREAM_QOS,
                                               event_callbacks=hot())
        self._twist_pub = self.create_publisher(TwistStamped, 'setpoint/twist',
                                                common.STREAM_QOS, event_callbacks=hot())
        self._progress_pub = self.create_publisher(String, 'guidance/progress',
                                                   common.LATCHED_QOS)
        self._done_pub = self.create_publisher(Bool, 'guidance/done', common.LATCHED_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, common.SENSOR_SUB_QOS,
                                 event_callbacks=common.hot_subscription_events())
        self.create_subscription(Path, 'waypoints', self._on_path, common.LATCHED_QOS)
        self._pose = PoseStamped()
        self._pose.header.frame_id = self._frame
        self._twist = TwistStamped()
        self._twist.header.frame_id = self._frame

        points = common.parse_flat_points(values['waypoints'])
        if points:
            self._start_mission(points)
        else:
            self._publish_progress()
        self._timer = self.create_timer(1.0 / values['rate_hz'], self._tick)
        self._diag = common.DiagnosticsPublisher(self, self._status,
                                                 1.0 / values['diagnostics_rate_hz'])

    def _validate(self, values: Dict[str, Any]) -> Optional[str]:
        problem = validate(values)
        if problem is None and self._points and values['acceptance_radius'] != \
                self.params.values.get('acceptance_radius'):
            try:
                WaypointPath(self._points[self._offset:],
                             acceptance_radius=values['acceptance_radius'])
            except MissionError as exc:
                return f"parameter 'acceptance_radius' refused: {exc}"
        return problem

    # -- inputs ----------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        # Kept short: the timer parses the newest message once per tick.
        self._odom_msg = msg
        self._odom_new = True

    def _on_path(self, msg: Path) -> None:
        try:
            points = common.parse_path(msg)
            WaypointPath(points, acceptance_radius=self.params['acceptance_radius'])
        except (common.MalformedMessage, MissionError) as exc:
            self._warner.warn('path', f'waypoints message dropped: {exc}')
            return
        self._start_mission(points)

    # -- mission ---------------------------------------------------------------------------

    def _start_mission(self, points: List[Tuple[float, float]]) -> None:
        """Start a new mission (validated points)."""
        values = self.params.values
        law = values['law']
        self._guidance = make_guidance(law, points, **law_kwargs(values, law))
        self._points = list(points)
        self._offset = 0
        self._mission += 1
        self._out = None
        self.get_logger().info(f'mission {self._mission}: {len(points)} waypoints, law {law}')
        self._publish_progress()

    def _rebuild(self) -> None:
        """Rebuild the law from the active segment on (law, at_end or radius changed)."""
        if self._guidance is None:
            return
        values = self.params.values
        law = values['law']
        start = self._offset + self._guidance.segment_index
        remaining = self._points[start:]
        if len(remaining) < 2 or (self._guidance.done and values['at_end'] != 'loop'):
            remaining = self._points[-2:]
            start = len(self._points) - 2
        try:
            self._guidance = make_guidance(law, remaining, **law_kwargs(values, law))
        except (MissionError, ValueError) as exc:   # e.g. a radius above a remaining segment
            self.get_logger().error(f'mission not rebuilt: {exc}; keeping the old settings')
            return
        self._offset = start
        self._publish_progress()

    def _apply(self, changed: Dict[str, Any]) -> None:
        """Post-set hook: apply accepted parameter changes."""
        values = self.params.values
        if 'input_timeout' in changed:
            self._watchdog.timeout = values['input_timeout']
        if 'rate_hz' in changed:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / values['rate_hz'], self._tick)
        if 'diagnostics_rate_hz' in changed:
            self._diag.set_period(1.0 / values['diagnostics_rate_hz'])
        if 'waypoints' in changed:
            points = common.parse_flat_points(values['waypoints'])
            if points:
                self._start_mission(points)
            elif self._guidance is not None:
                # An empty list cancels the mission: no more setpoints (the controllers then
                # command zero once their input_timeout has passed).
                self._guidance = None
                self._points = []
                self._out = None
                self.get_logger().info(f'mission {self._mission} cancelled')
                self._publish_progress()
        g = self._guidance
        if g is None:
            return
        if any(name in changed for name in REBUILD):
            self._rebuild()
            return
        for name in IN_PLACE:
            if name in changed:
                setattr(g, name, values[name])
        law = values['law']
        for name, (owner, key) in LAW_PARAMS.items():
            if name in changed and owner == law:
                setattr(g, key, values[name])

    # -- the loop --------------------------------------------------------------------------

    def _tick(self) -> None:
        now = self.get_clock().now()
        now_ns = now.nanoseconds
        last = self._last_tick_ns
        self._last_tick_ns = now_ns
        if self._odom_new:
            self._odom_new = False
            try:
                self._odom = common.parse_odometry(self._odom_msg)
                self._watchdog.feed('odom', now_ns)
            except common.MalformedMessage as exc:
                self._warner.warn('odom', f'odometry dropped: {exc}')
        g = self._guidance
        if g is None:
            return
        if self._watchdog.stale(now_ns):
            if not self._stale:
                self._stale = True
                self.get_logger().error('odometry stale: setpoints stopped')
                self._publish_progress()
                self._diag.publish_now()
            return
        if self._stale:
            self._stale = False
            g.reset()
            self._publish_progress()
            last = None
        if last is None or now_ns <= last:
            dt = 1.0 / self.params['rate_hz']
        else:
            dt = min((now_ns - last) * 1e-9, 0.5)
        x, y, psi, u, v, _ = self._odom
        try:
            out = g.update(x, y, psi, u, v, dt)
        except ValueError as exc:     # outside the law's input domain (finite but absurd)
            self._warner.warn('update', f'guidance step skipped: {exc}')
            return
        self._out = out
        stamp = now.to_msg()
        pose = self._pose
        pose.header.stamp = stamp
        pose.pose.position.x, pose.pose.position.y = out.lookahead_point
        q = yaw_to_quaternion(out.desired_yaw)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        twist = self._twist
        twist.header.stamp = stamp
        twist.twist.linear.x = out.desired_speed
        twist.twist.angular.z = out.desired_yaw_rate
        self._pose_pub.publish(pose)
        self._twist_pub.publish(twist)
        if out.switched or out.done != self._done:
            self._done = out.done
            self._publish_progress()

    # -- progress and diagnostics ----------------------------------------------------------

    def progress(self) -> Dict[str, Any]:
        """Return the mission progress: the JSON content of the progress topic."""
        g = self._guidance
        n = len(self._points)
        if g is None:
            return {'mission': self._mission, 'state': 'idle', 'segment': -1,
                    'active_waypoint': -1, 'n_waypoints': 0, 'done': False,
                    'law': self.params['law']}
        seg = self._offset + g.segment_index
        done = bool(g.done)
        target = seg + 1
        if target >= n:
            target = 0 if self.params['at_end'] == 'loop' else n - 1
        state = 'stale' if self._stale else ('done' if done else 'active')
        return {'mission': self._mission, 'state': state, 'segment': seg,
                'active_waypoint': target, 'n_waypoints': n, 'done': done,
                'law': self.params['law']}

    def _publish_progress(self) -> None:
        prog = self.progress()
        key = (prog['mission'], prog['segment'], prog['state'], prog['done'])
        if key == self._progress_key:
            return
        self._progress_key = key
        self._progress_pub.publish(String(data=json.dumps(prog)))
        self._done_pub.publish(Bool(data=prog['done']))

    def _status(self):
        now_ns = self.get_clock().now().nanoseconds
        prog = self.progress()
        values = {'law': self.params['law'], 'state': prog['state'],
                  'mission': prog['mission'], 'segment': prog['segment'],
                  'active_waypoint': prog['active_waypoint'],
                  'n_waypoints': prog['n_waypoints'], 'done': prog['done'],
                  'odom_age': self._watchdog.age('odom', now_ns),
                  'dropped_messages': self._warner.total()}
        out = self._out
        if out is not None:
            values.update({
                'cross_track_error': out.cross_track_error,
                'along_track_error': out.along_track_error,
                'sideslip_estimate': out.sideslip_estimate,
                'disturbance_estimate': out.disturbance_estimate,
                'cross_track_estimate': out.cross_track_estimate,
                'desired_yaw': out.desired_yaw,
                'desired_yaw_rate': out.desired_yaw_rate,
                'desired_speed': out.desired_speed,
                'path_angle': out.path_angle,
            })
        if self._guidance is None:
            return common.OK, 'idle: no mission', values
        if self._watchdog.stale(now_ns):
            age = self._watchdog.age('odom', now_ns)
            text = 'never received' if math.isinf(age) else f'{age:.2f} s old'
            return common.ERROR, f'odometry stale ({text}): no setpoints', values
        return common.OK, prog['state'], values


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM."""
    sys.exit(run_node(GuidanceNode, args=args))
