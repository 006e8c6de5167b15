"""
Shared node infrastructure: parameter tables, QoS profiles, diagnostics, input checks.

Every node of the package declares its parameters from a table of :class:`ParamSpec`
through :class:`ParameterTable`, which

* gives each parameter a ``ParameterDescriptor`` (description, read-only flag, an rclpy
  ``FloatingPointRange`` / ``IntegerRange`` where a range exists), so rclpy enforces the type
  and the closed range itself;
* checks at start-up every value (params file, ``-p`` overrides, ``parameter_overrides``)
  before declaring it, and raises :class:`cdr_control.nodes._runner.StartupError` with ONE
  line naming the parameter, the value and the rule (rclpy's own
  ``InvalidParameterValueException`` / ``InvalidParameterTypeException`` are turned into that
  same line should they fire);
* takes an integer for a floating-point parameter at run time (``ros2 param set ... 2``; a
  pre-set callback converts it; at start-up the one-line error asks for ``2.0``), and
  integers or an empty list for a list of floats;
* installs an on-set validator (no side effects: finite values, open bounds such as
  ``> 0``, choices, and the node's cross-checks such as "desired speed below its bound" on
  the candidate set of values) and a post-set hook (``add_post_set_parameters_callback``)
  where the node applies the accepted values to its state.

QoS (REP-2003 for sensor data):

* :data:`LATCHED_QOS` reliable + transient local, depth 1: ``waypoints``, ``terrain/mode``,
  ``guidance/progress`` (publishers and subscribers alike);
* :data:`SENSOR_PUB_QOS` the system default (reliable, volatile, depth 10) for the ``odom``
  publisher, :data:`SENSOR_SUB_QOS` (``qos_profile_sensor_data``: best effort, volatile,
  depth 5) for every ``odom`` subscription; a best-effort subscriber matches a reliable
  publisher, so ``ros2 topic echo`` and bag recorders still work;
* :data:`STREAM_QOS` reliable, volatile, depth 1, for setpoints and commands (latest value
  wins) on both sides.
"""

from dataclasses import dataclass
import math
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from cdr_control.geometry import quaternion_to_yaw
from cdr_control.nodes._runner import StartupError
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

# --------------------------------------------------------------------------------------------
# QoS profiles

LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
SENSOR_PUB_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
SENSOR_SUB_QOS = qos_profile_sensor_data
STREAM_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


def hot_subscription_events() -> SubscriptionEventCallbacks:
    """
    Return event callbacks without rclpy's defaults, for the subscriptions of the control path.

    rclpy gives every publisher and subscription two event handlers by default (warnings on
    an incompatible QoS or type), and the executor walks every one of them at each wake-up:
    on this project's 2-core test machine, dropping them from the 100 Hz entities of a
    controller node cut its CPU by about 15 %. The odometry subscription is best effort (it
    matches any publisher) and the setpoints and commands use one fixed profile inside the
    package, so the warnings have nothing to report there.
    """
    return SubscriptionEventCallbacks(use_default_callbacks=False)


def hot_publisher_events() -> PublisherEventCallbacks:
    """Return event callbacks without rclpy's defaults, for the control-path publishers."""
    return PublisherEventCallbacks(use_default_callbacks=False)

# --------------------------------------------------------------------------------------------
# Parameter tables


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter of a node.

    ``low`` / ``high`` give the range (``None``: unbounded on that side); ``low_open`` /
    ``high_open`` make that end strict (``> low`` / ``< high``). rclpy enforces the closed range
    through the descriptor; the open ends, finiteness and ``choices`` are enforced by the table's
    validator. ``dynamic`` False means: settable at start-up only (descriptor ``read_only``).
    """

    name: str
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    unit: str = ''

    def rule(self) -> str:
        """Return the rule as text, e.g. ``must be > 0`` or ``must be in (0, 1)``."""
        if self.choices is not None:
            return 'must be one of ' + '|'.join(self.choices)
        if self.low is not None and self.high is not None:
            left = '(' if self.low_open else '['
            right = ')' if self.high_open else ']'
            return f'must be in {left}{_fmt(self.low)}, {_fmt(self.high)}{right}'
        if self.low is not None:
            return f'must be {">" if self.low_open else ">="} {_fmt(self.low)}'
        if self.high is not None:
            return f'must be {"<" if self.high_open else "<="} {_fmt(self.high)}'
        if isinstance(self.default, float):
            return 'must be a finite number'
        return f'must be a {type(self.default).__name__}'

    def check(self, value: Any) -> Optional[str]:
        """Return None when ``value`` obeys this spec, else the rule it breaks."""
        want = type(self.default)
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            return f'must be a floating-point number (write {value}.0)'
        if want in (list, tuple):
            # Lists are lists of floats (waypoints, polygons) unless the default says otherwise.
            if not isinstance(value, (list, tuple)):
                return 'must be a list'
            if self.default and not isinstance(self.default[0], float):
                return None
            if any(not isinstance(v, float) or not math.isfinite(v) for v in value):
                return 'must be a list of finite floating-point numbers'
            return None
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            return f'must be of type {want.__name__}'
        if want is float and not math.isfinite(value):
            return 'must be a finite number'
        if self.choices is not None and value not in self.choices:
            return self.rule()
        if want in (int, float):
            if self.low is not None and (value < self.low
                                         or (self.low_open and value == self.low)):
                return self.rule()
            if self.high is not None and (value > self.high
                                          or (self.high_open and value == self.high)):
                return self.rule()
        return None

    def descriptor(self) -> ParameterDescriptor:
        """Build the ``ParameterDescriptor`` (description, read-only flag, range)."""
        text = self.description
        if self.unit:
            text += f' [{self.unit}]'
        if self.low is not None or self.high is not None or self.choices is not None:
            text += f' ({self.rule()})'
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        if isinstance(self.default, float) and (self.low is not None or self.high is not None):
            desc.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if self.low is None else float(self.low),
                to_value=math.inf if self.high is None else float(self.high), step=0.0)]
        elif (isinstance(self.default, int) and not isinstance(self.default, bool)
              and (self.low is not None or self.high is not None)):
            desc.integer_range = [IntegerRange(
                from_value=-2 ** 63 if self.low is None else int(self.low),
                to_value=2 ** 63 - 1 if self.high is None else int(self.high), step=0)]
        if self.choices is not None:
            desc.additional_constraints = self.rule()
        return desc


def positive(name: str, default: float, description: str, unit: str = '',
             read_only: bool = False) -> ParamSpec:
    """Return a spec for a value > 0 (gains, bounds, masses)."""
    return ParamSpec(name, float(default), description, low=0.0, low_open=True, unit=unit,
                     read_only=read_only)


def non_negative(name: str, default: float, description: str, unit: str = '',
                 read_only: bool = False) -> ParamSpec:
    """Return a spec for a value >= 0."""
    return ParamSpec(name, float(default), description, low=0.0, unit=unit,
                     read_only=read_only)


def fraction(name: str, default: float, description: str) -> ParamSpec:
    """Return a spec for a value in the open interval (0, 1) (exponents such as p)."""
    return ParamSpec(name, float(default), description, low=0.0, high=1.0, low_open=True,
                     high_open=True)


def rate(name: str, default: float, description: str, read_only: bool = False) -> ParamSpec:
    """Return a spec for a rate in (0, 1000] Hz."""
    return ParamSpec(name, float(default), description, low=0.0, high=1000.0, low_open=True,
                     unit='Hz', read_only=read_only)


def choice(name: str, default: str, description: str, choices: Sequence[str],
           read_only: bool = False) -> ParamSpec:
    """Return a spec for a string chosen from ``choices``."""
    return ParamSpec(name, default, description, choices=tuple(choices), read_only=read_only)


def _fmt(value: Any) -> str:
    """Format a number compactly (``0``, ``2.5``, ``1000``)."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value) if isinstance(value, str) else str(value)


def refusal(name: str, value: Any, rule: str) -> str:
    """Return the one-line refusal text: ``parameter 'name' = value refused: rule``."""
    return f"parameter '{name}' = {value!r} refused: {rule}"


Validator = Callable[[Dict[str, Any]], Optional[str]]
Applier = Callable[[Dict[str, Any]], None]


class ParameterTable:
    """
    Declare a node's parameters from a table; validate on set; apply after set.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the parameters.
    specs : iterable of ParamSpec
        The table.
    validate : callable, optional
        Cross-checks on the candidate values ``{name: value}`` (the current values with the
        requested changes applied). Returns None if fine, else a one-line reason. It must not
        change any state.
    apply : callable, optional
        Called after a successful run-time set with ``{name: new value}`` of the parameters
        that changed; this is where the node changes its state.

    Raises
    ------
    StartupError
        At construction, when a start-up value breaks a rule (one line: name, value, rule).

    """

    def __init__(self, node: Node, specs: Iterable[ParamSpec],
                 validate: Optional[Validator] = None,
                 apply: Optional[Applier] = None) -> None:
        self._node = node
        self.specs: Dict[str, ParamSpec] = {s.name: s for s in specs}
        self._validate = validate
        self._apply = apply
        self.values: Dict[str, Any] = {}
        overrides = getattr(node, '_parameter_overrides', {}) or {}
        for spec in self.specs.values():
            override = overrides.get(spec.name)
            if override is not None:
                value = override.value
                if isinstance(spec.default, float) and isinstance(value, int) \
                        and not isinstance(value, bool):
                    # A params file with ``2`` for a double: rclpy refuses the type; say so.
                    raise StartupError(refusal(spec.name, value, spec.check(value)))
                problem = spec.check(value)
                if problem is not None:
                    raise StartupError(refusal(spec.name, value, problem))
            # An empty list cannot give rclpy its type: declare it as a double array.
            default = (Parameter.Type.DOUBLE_ARRAY
                       if isinstance(spec.default, (list, tuple)) and not spec.default
                       else spec.default)
            try:
                param = node.declare_parameter(spec.name, default, spec.descriptor())
            except InvalidParameterValueException as exc:
                raise StartupError(f"parameter '{spec.name}' refused: "
                                   f'{spec.rule()} ({_one_line(exc)})') from None
            except InvalidParameterTypeException as exc:
                raise StartupError(f"parameter '{spec.name}' refused: "
                                   f'{_one_line(exc)}') from None
            value = _plain(param.value)
            if value is None:
                # Give the empty array a value, so that ``get_parameter`` works on it.
                node.set_parameters([Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY, [])])
                value = []
            self.values[spec.name] = value
        if self._validate is not None:
            problem = self._validate(dict(self.values))
            if problem is not None:
                raise StartupError(problem)
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Any:
        """Return the current (accepted) value of a parameter."""
        return self.values[name]

    def check(self, changes: Dict[str, Any]) -> Optional[str]:
        """
        Validate a set of changes without applying them; None if they would be accepted.

        Parameters
        ----------
        changes : dict
            ``{name: value}`` of the requested changes.

        Returns
        -------
        str or None
            The one-line reason of the first refusal.

        """
        candidate = dict(self.values)
        for name, value in changes.items():
            spec = self.specs.get(name)
            if spec is None:
                continue
            problem = spec.check(value)
            if problem is not None:
                return refusal(name, value, problem)
            candidate[name] = value
        if self._validate is not None:
            return self._validate(candidate)
        return None

    def _pre_set(self, params: List[Parameter]) -> List[Parameter]:
        # ``ros2 param set node desired_speed 2`` sends an integer: take it as 2.0 for a
        # floating-point parameter (rclpy would refuse the type). Nothing else is changed.
        # Likewise a list of floats given as integers ([0, 0, 10, 0]) or an empty list (which
        # arrives as a byte, bool, integer or string array).
        out = []
        T = Parameter.Type
        for p in params:
            spec = self.specs.get(p.name)
            if spec is not None and isinstance(spec.default, float) and p.type_ == T.INTEGER:
                p = Parameter(p.name, T.DOUBLE, float(p.value))
            elif (spec is not None and isinstance(spec.default, list)
                  and (not spec.default or isinstance(spec.default[0], float))):
                if p.type_ == T.INTEGER_ARRAY or (
                        p.type_ in (T.BYTE_ARRAY, T.BOOL_ARRAY, T.STRING_ARRAY)
                        and len(p.value) == 0):
                    p = Parameter(p.name, T.DOUBLE_ARRAY, [float(v) for v in p.value])
            out.append(p)
        return out

    def _on_set(self, params: List[Parameter]) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        reason = self.check(changes)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, params: List[Parameter]) -> None:
        changed = {}
        for p in params:
            if p.name in self.specs:
                value = _plain(p.value)
                if self.values.get(p.name) != value:
                    changed[p.name] = value
                self.values[p.name] = value
        if changed and self._apply is not None:
            self._apply(changed)


def _plain(value: Any) -> Any:
    """Turn rclpy's array values (array.array, numpy) into plain lists of floats / ints."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value
    try:
        return list(value)
    except TypeError:
        return value


def _one_line(exc: Exception) -> str:
    return ' '.join(str(exc.args[0] if exc.args else exc).split())


# --------------------------------------------------------------------------------------------
# Diagnostics

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _kv(key: str, value: Any) -> KeyValue:
    if isinstance(value, float):
        text = f'{value:.6g}'
    elif isinstance(value, bool):
        text = 'true' if value else 'false'
    else:
        text = str(value)
    return KeyValue(key=key, value=text)


def diagnostic_status(name: str, level: bytes, message: str, values: Dict[str, Any],
                      hardware_id: str = '') -> DiagnosticStatus:
    """
    Build a ``DiagnosticStatus`` with key values (floats formatted to 6 significant digits).

    Parameters
    ----------
    name : str
        Status name, e.g. ``speed_controller: loop``.
    level : bytes
        ``OK``, ``WARN``, ``ERROR`` or ``STALE`` of this module.
    message : str
        Short human-readable state.
    values : dict
        Key values; floats, bools, ints and strings.
    hardware_id : str
        Hardware id (the node name by default in :class:`DiagnosticsPublisher`).

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticStatus
        The status message.

    """
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[_kv(k, v) for k, v in values.items()])


StatusFn = Callable[[], Tuple[bytes, str, Dict[str, Any]]]


class DiagnosticsPublisher:
    """
    Publish one node's status on ``/diagnostics`` at a low rate (1 Hz by default).

    The node supplies a function returning ``(level, message, values)``; it is called from a
    slow timer, never from the control path. ``publish_now()`` sends a status at once (e.g.
    when a loop goes stale), at most once per ``min_interval`` seconds of wall time.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    status : callable
        Returns ``(level, message, values)``.
    period : float
        Timer period in seconds (node clock, so it follows ``/clock`` with use_sim_time).
    name : str
        Status name; ``<node name>`` by default.
    min_interval : float
        Minimum wall time between two ``publish_now()`` messages.

    """

    def __init__(self, node: Node, status: StatusFn, period: float = 1.0,
                 name: Optional[str] = None, min_interval: float = 0.2) -> None:
        self._node = node
        self._status = status
        self._name = name or node.get_name()
        self._hw = node.get_fully_qualified_name()
        self._min_interval = min_interval
        self._last_now = -math.inf
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self._timer = node.create_timer(period, self.publish)

    def set_period(self, period: float) -> None:
        """Change the publishing period [s] (re-creates the timer)."""
        self._node.destroy_timer(self._timer)
        self._timer = self._node.create_timer(period, self.publish)

    def publish(self) -> None:
        """Call the status function and publish the result."""
        level, message, values = self._status()
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [diagnostic_status(self._name, level, message, values, self._hw)]
        self._pub.publish(msg)

    def publish_now(self) -> None:
        """Publish at once (rate-limited to one per ``min_interval`` of wall time)."""
        now = time.monotonic()
        if now - self._last_now >= self._min_interval:
            self._last_now = now
            self.publish()


# --------------------------------------------------------------------------------------------
# Input checks


class MalformedMessage(ValueError):
    """A message that must not reach the algorithms (non-finite, zero quaternion, short path)."""


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def parse_odometry(msg) -> Tuple[float, float, float, float, float, float]:
    """
    Return ``(x, y, yaw, u, v, r)`` from a nav_msgs/Odometry, or raise MalformedMessage.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        Pose of base_link in odom, twist in base_link (REP-105).

    Returns
    -------
    tuple of float
        Position, yaw (rad, from the quaternion), surge, sway and yaw rate.

    Raises
    ------
    MalformedMessage
        Non-finite position or twist, or a zero / non-finite quaternion.

    """
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    t = msg.twist.twist
    if not _finite(p.x, p.y, p.z):
        raise MalformedMessage('odometry with a non-finite position')
    if not _finite(t.linear.x, t.linear.y, t.angular.z):
        raise MalformedMessage('odometry with a non-finite twist')
    try:
        yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
    except ValueError:
        raise MalformedMessage('odometry with a zero or non-finite quaternion') from None
    return (float(p.x), float(p.y), float(yaw), float(t.linear.x), float(t.linear.y),
            float(t.angular.z))


def parse_path(msg) -> List[Tuple[float, float]]:
    """
    Return the (x, y) points of a nav_msgs/Path, or raise MalformedMessage.

    Parameters
    ----------
    msg : nav_msgs.msg.Path
        The mission; at least two finite points.

    Returns
    -------
    list of (float, float)
        The waypoints.

    Raises
    ------
    MalformedMessage
        Fewer than two points or a non-finite coordinate.

    """
    points = [(float(ps.pose.position.x), float(ps.pose.position.y)) for ps in msg.poses]
    if len(points) < 2:
        raise MalformedMessage(f'path with {len(points)} point(s); at least 2 are needed')
    if not all(_finite(x, y) for x, y in points):
        raise MalformedMessage('path with a non-finite point')
    return points


def parse_flat_points(values: Sequence[float]) -> List[Tuple[float, float]]:
    """
    Return points from a flat list ``[x0, y0, x1, y1, ...]`` (the ``waypoints`` parameter).

    Parameters
    ----------
    values : sequence of float
        Even-length list; empty means "no mission".

    Returns
    -------
    list of (float, float)
        The waypoints (empty for an empty list).

    Raises
    ------
    MalformedMessage
        Odd length, a single point, or a non-finite value.

    """
    values = list(values)
    if not values:
        return []
    if len(values) % 2:
        raise MalformedMessage('waypoints must be a flat list [x0, y0, x1, y1, ...] '
                               f'of even length (got {len(values)} values)')
    if not _finite(*values):
        raise MalformedMessage('waypoints must be finite')
    if len(values) < 4:
        raise MalformedMessage('waypoints need at least 2 points')
    return [(float(values[i]), float(values[i + 1])) for i in range(0, len(values), 2)]


def parse_pose_yaw(msg) -> Tuple[float, float, float]:
    """
    Return ``(x, y, yaw)`` from a geometry_msgs/PoseStamped, or raise MalformedMessage.

    Parameters
    ----------
    msg : geometry_msgs.msg.PoseStamped
        A setpoint pose.

    Returns
    -------
    tuple of float
        Position and yaw.

    Raises
    ------
    MalformedMessage
        Non-finite position or a zero / non-finite quaternion.

    """
    p = msg.pose.position
    q = msg.pose.orientation
    if not _finite(p.x, p.y, p.z):
        raise MalformedMessage('pose with a non-finite position')
    try:
        yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
    except ValueError:
        raise MalformedMessage('pose with a zero or non-finite quaternion') from None
    return float(p.x), float(p.y), float(yaw)


def parse_twist(msg) -> Tuple[float, float]:
    """
    Return ``(linear.x, angular.z)`` from a geometry_msgs/TwistStamped, or raise.

    Parameters
    ----------
    msg : geometry_msgs.msg.TwistStamped
        A setpoint twist (u_d, psi_d rate).

    Returns
    -------
    tuple of float
        Desired speed and desired yaw rate.

    Raises
    ------
    MalformedMessage
        A non-finite component.

    """
    t = msg.twist
    if not _finite(t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z):
        raise MalformedMessage('twist with a non-finite component')
    return float(t.linear.x), float(t.angular.z)


def parse_wrench(msg) -> Tuple[float, float]:
    """
    Return ``(force.x, torque.z)`` from a geometry_msgs/WrenchStamped, or raise.

    Parameters
    ----------
    msg : geometry_msgs.msg.WrenchStamped
        A command (F_u on force.x, T_r on torque.z).

    Returns
    -------
    tuple of float
        Surge force and yaw torque.

    Raises
    ------
    MalformedMessage
        A non-finite component.

    """
    f = msg.wrench.force
    t = msg.wrench.torque
    if not _finite(f.x, f.y, f.z, t.x, t.y, t.z):
        raise MalformedMessage('wrench with a non-finite component')
    return float(f.x), float(t.z)


class ThrottledWarner:
    """
    Log a warning at most once per ``period`` seconds (wall time) per key, counting drops.

    Parameters
    ----------
    node : rclpy.node.Node
        The node whose logger is used.
    period : float
        Minimum wall time between two warnings of the same key.

    """

    def __init__(self, node: Node, period: float = 2.0) -> None:
        self._logger = node.get_logger()
        self._period = period
        self._last: Dict[str, float] = {}
        self._suppressed: Dict[str, int] = {}
        self.counts: Dict[str, int] = {}

    def warn(self, key: str, text: str) -> None:
        """Count one event of ``key`` and log ``text`` unless one was logged recently."""
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self._period:
            extra = self._suppressed.get(key, 0)
            suffix = f' ({extra} more since the last warning)' if extra else ''
            self._logger.warning(text + suffix)
            self._last[key] = now
            self._suppressed[key] = 0
        else:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1

    def total(self) -> int:
        """Return the number of events counted over all keys."""
        return sum(self.counts.values())


class InputWatchdog:
    """
    Track when each input was last received; report the stale ones.

    Times are integers in nanoseconds of the node clock (``node.get_clock().now().nanoseconds``),
    so the watchdog follows ``/clock`` with use_sim_time. An input never received is stale.

    Parameters
    ----------
    names : iterable of str
        The inputs watched, e.g. ``('odom', 'setpoint')``.
    timeout : float
        Seconds after which an input counts as stale.

    """

    def __init__(self, names: Iterable[str], timeout: float) -> None:
        self._last: Dict[str, Optional[int]] = dict.fromkeys(names)
        self.timeout = timeout

    @property
    def timeout(self) -> float:
        """Return the stale timeout in seconds."""
        return self._timeout_ns * 1e-9

    @timeout.setter
    def timeout(self, value: float) -> None:
        self._timeout_ns = int(value * 1e9)

    def feed(self, name: str, now_ns: int) -> None:
        """Record that ``name`` was received at ``now_ns``."""
        self._last[name] = now_ns

    def clear(self) -> None:
        """Forget every input (all stale)."""
        for name in self._last:
            self._last[name] = None

    def stale(self, now_ns: int) -> List[str]:
        """Return the names of the inputs older than the timeout (or never received)."""
        out = []
        limit = now_ns - self._timeout_ns
        for name, last in self._last.items():
            if last is None or last < limit or last > now_ns + self._timeout_ns:
                # A stamp far in the future (clock jumped back) counts as stale as well.
                out.append(name)
        return out

    def age(self, name: str, now_ns: int) -> float:
        """Return the age of ``name`` in seconds (inf when never received)."""
        last = self._last[name]
        return math.inf if last is None else (now_ns - last) * 1e-9
