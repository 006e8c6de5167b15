"""
What the ``speed_controller`` and ``yaw_rate_controller`` nodes share.

Both are thin wrappers over the factories of :mod:`cdr_control.control`:

* **Stepping on odometry.** The law runs in the ``odom`` callback with the newest setpoint,
  so the latency odom -> command is one callback; dt is the difference of the odometry
  header stamps (0 on the first step after a (re)start, at most ``input_timeout``). The
  command's header stamp is the stamp of the odometry that caused it (a benchmark can match
  the two), frame ``base_link``.
* **Light callbacks.** Setpoint callbacks only store the message and bump a counter; no clock
  is read per message. A watchdog timer at ``watchdog_rate_hz`` (10 Hz) reads the clock,
  marks an input fresh when its counter moved, and declares the loop **stale** when odometry
  or a setpoint is older than ``input_timeout`` (detected within one watchdog period after
  the timeout). While stale, the node publishes a zero command at every watchdog tick and an
  ERROR diagnostic; the controller is reset on entry (eta_hat, integrators, bound: no
  wound-up state), and the loop resumes at the first watchdog tick that sees every input
  fresh again, with dt = 0 on its first step.
* **Diagnostics** on ``/diagnostics`` at ``diagnostics_rate_hz`` (2 Hz), status named after
  the node, with the controller's ``diagnostics()`` keys (``tracking_error``,
  ``disturbance_estimate`` = eta_hat, ``sliding_gain``, ``bound``, ``bound_margin``,
  ``saturated``, ``bound_violated``, ``command``, ...), the input ages and the count of
  dropped messages. Levels: OK; WARN while the state is beyond its bound; ERROR while stale.
* **Parameters** (table in each node): ``law``; the model value, bound and actuator limit;
  ``bound_guard`` (ASMIBC's discrete-time bound guard, on) and ``latency`` (the known delay
  beyond one period, 0: set it when the loop runs behind more than about two periods);
  the gains of every law as ``<law>.<gain>`` (``asmibc_no_adapt`` uses the ``asmibc.*``
  gains). Every candidate set is checked by building a controller from it (no side effect):
  whatever the control module refuses is refused, with its reason. At run time the bound
  follows through ``set_bound`` (smoothly), the actuator limit is changed in place; a new
  law, gain, model value or ``bound_rate`` re-creates the controller (its adaptive state
  restarts; the effective bound carries over).
* **Domain gate.** ``domain`` names the domain the parameter set is for (the domain params
  files set it; ``''``: not said). A controller that has not yet been given a parameter set
  at run time and reads on the latched ``terrain/mode`` a domain other than its own (a
  process restarted on the water with the launch file's ground section) commands zero until
  the terrain manager sets that domain's section (or the mode comes back to its own): it
  never drives the water with the ground limits. With ``domain_wait`` > 0 (the domain files:
  5 s) it also waits for the first ``terrain/mode``, at most that long after its first
  odometry (a restarted process may match the terrain manager seconds after the plant).
  Once a set has arrived (or the mode agreed, or the wait ran out) the gate is off for good,
  so a normal domain switch is not held up.
"""

from typing import Any, Callable, Dict, List, Optional, Sequence

from cdr_control.control import CONTROL_LAWS, default_gains
from cdr_control.nodes import common
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import String

#: The gain families of the parameter table (``asmibc_no_adapt`` uses ``asmibc``).
GAIN_LAWS = ('asmibc', 'ibc', 'smc', 'pid')
#: The laws that take the known odometry-to-command ``latency`` (gain caps, bound guard).
LATENCY_LAWS = ('asmibc', 'ibc')
#: Values of the ``domain`` parameter.
DOMAIN_CHOICES = ('', 'ground', 'water')
#: Gains that may be 0 (the PID's integral and derivative gains).
NON_NEGATIVE_GAINS = ('pid.k_i', 'pid.k_d')


def gain_specs(loop: str, descriptions: Dict[str, str]) -> List[common.ParamSpec]:
    """
    Return the ``<law>.<gain>`` specs of a loop with the control module's default gains.

    Parameters
    ----------
    loop : str
        ``'speed'`` or ``'yaw'``.
    descriptions : dict
        Gain name -> description (a generic one is used for the others).

    Returns
    -------
    list of ParamSpec
        One spec per gain of every law.

    """
    specs = []
    for law in GAIN_LAWS:
        for gain, value in default_gains(loop, law).items():
            name = f'{law}.{gain}'
            text = f'{law.upper()}: ' + descriptions.get(gain, f'gain {gain}')
            if name in NON_NEGATIVE_GAINS:
                specs.append(common.non_negative(name, value, text))
            else:
                specs.append(common.positive(name, value, text))
    return specs


def gains_of(values: Dict[str, Any], law: str) -> Dict[str, float]:
    """Return the factory keywords (gains) of ``law`` from the node's parameters."""
    family = 'asmibc' if law == 'asmibc_no_adapt' else law
    prefix = family + '.'
    out = {name[len(prefix):]: value for name, value in values.items()
           if name.startswith(prefix)}
    out['bound_rate'] = values['bound_rate']
    if family in LATENCY_LAWS:
        out['latency'] = values['latency']
    if law == 'asmibc':
        # The discrete-time bound guard is the adaptive law's (the baselines stay the paper's).
        out['bound_guard'] = values['bound_guard']
    return out


def common_specs(bound_rate_unit: str) -> List[common.ParamSpec]:
    """Return the specs every controller node has (law, timing, diagnostics)."""
    return [
        common.choice('law', 'asmibc', 'Control law (asmibc_no_adapt: eta_hat held at 0)',
                      CONTROL_LAWS),
        common.positive('bound_rate', 2.0, 'Rate at which the effective bound follows a new '
                        'bound', unit=bound_rate_unit),
        common.ParamSpec('bound_guard', True, 'ASMIBC: clamp a command whose one-period '
                         'prediction would pass the bound (docs/delay.md, the bound guard)'),
        common.ParamSpec('latency', 0.0, 'ASMIBC / IBC: known odometry-to-command delay beyond '
                         'one period (gain caps and bound guard look this far ahead)',
                         low=0.0, high=0.5, unit='s'),
        common.positive('input_timeout', 0.25, 'Odometry or setpoint older than this: zero '
                        'command, ERROR diagnostic', unit='s'),
        common.rate('watchdog_rate_hz', 10.0, 'Rate of the stale-input check (zero commands '
                    'while stale)'),
        common.ParamSpec('diagnostics_rate_hz', 2.0, 'Rate of the /diagnostics status',
                         low=0.0, high=50.0, low_open=True, unit='Hz'),
        common.ParamSpec('frame_id', 'base_link', 'Frame of the command', read_only=True),
        common.choice('domain', '', 'Domain this parameter set is for (set by the domain '
                      "params files; '' = not said): zero commands while terrain/mode names "
                      'another domain and no set has arrived since the start',
                      DOMAIN_CHOICES),
        common.ParamSpec('domain_wait', 0.0, 'With a domain set: zero commands until the first '
                         'terrain/mode (at most this long after the first odometry; 0: do not '
                         'wait)', low=0.0, high=60.0, unit='s'),
    ]


class ControllerNode(Node):
    """
    Base of the two controller nodes (see the module docstring).

    Subclasses define the class attributes below, ``_make_controller(values)``,
    ``_setpoint_subscriptions()`` and ``_step(odom, dt) -> float``.

    Parameters
    ----------
    name : str
        The node name.
    specs : list of ParamSpec
        The node's full parameter table.
    **kwargs
        Passed to ``rclpy.node.Node``.

    """

    #: Name of the bound parameter (``speed_bound`` / ``yaw_rate_bound``).
    BOUND = ''
    #: Name of the actuator-limit parameter (``max_thrust`` / ``max_torque``).
    LIMIT = ''
    #: Topic of the command.
    COMMAND_TOPIC = ''
    #: Setpoint inputs, by name.
    SETPOINTS: Sequence[str] = ()
    #: Parameters that do not re-create the controller when they change.
    LIGHT = ('input_timeout', 'watchdog_rate_hz', 'diagnostics_rate_hz', 'frame_id', 'domain',
             'domain_wait')

    def __init__(self, name: str, specs: List[common.ParamSpec], **kwargs) -> None:
        super().__init__(name, **kwargs)
        self._warner = common.ThrottledWarner(self)
        self.params = common.ParameterTable(self, specs, self._validate, self._apply)
        values = self.params.values
        self.controller = self._make_controller(values)
        self._inputs = ('odom',) + tuple(self.SETPOINTS)
        self._seq = dict.fromkeys(self._inputs, 0)
        self._seen_seq = dict.fromkeys(self._inputs, 0)
        self._watchdog = common.InputWatchdog(self._inputs, values['input_timeout'])
        self._stale = True
        self._stale_reason = 'starting'
        self._last_stamp_ns: Optional[int] = None
        self._command = 0.0
        self._commands = 0
        self._msg = WrenchStamped()
        self._msg.header.frame_id = values['frame_id']
        self._pub = self.create_publisher(WrenchStamped, self.COMMAND_TOPIC, common.STREAM_QOS,
                                          event_callbacks=common.hot_publisher_events())
        self.create_subscription(Odometry, 'odom', self._on_odom, common.SENSOR_SUB_QOS,
                                 event_callbacks=common.hot_subscription_events())
        self._setpoint_subscriptions()
        self._terrain_mode: Optional[str] = None
        self._domain_confirmed = False
        self._domain_mismatch_seen = False
        self._gate_deadline_ns: Optional[int] = None
        self._last_odom_ns = 0
        self.create_subscription(String, 'terrain/mode', self._on_terrain_mode,
                                 common.LATCHED_QOS)
        self._watch_timer = self.create_timer(1.0 / values['watchdog_rate_hz'], self._watch)
        self._diag = common.DiagnosticsPublisher(self, self._status,
                                                 1.0 / values['diagnostics_rate_hz'])

    # -- to be defined by the nodes --------------------------------------------------------

    def _make_controller(self, values: Dict[str, Any]):
        raise NotImplementedError

    def _setpoint_subscriptions(self) -> None:
        raise NotImplementedError

    def _step(self, odom, dt: float) -> float:
        raise NotImplementedError

    def _setpoint_values(self) -> Dict[str, Any]:
        return {}

    # -- parameters ------------------------------------------------------------------------

    def _validate(self, values: Dict[str, Any]) -> Optional[str]:
        try:
            self._make_controller(values)
        except ValueError as exc:
            return f'parameters refused by the {values["law"]} controller: {exc}'
        return None

    def _apply(self, changed: Dict[str, Any]) -> None:
        values = self.params.values
        # Any set at run time (the terrain manager's section, an operator) ends the start-up
        # domain gate: the node's parameters are now someone's decision, not the launch file's.
        self._confirm_domain('parameters set')
        if 'input_timeout' in changed:
            self._watchdog.timeout = values['input_timeout']
        if 'watchdog_rate_hz' in changed:
            self.destroy_timer(self._watch_timer)
            self._watch_timer = self.create_timer(1.0 / values['watchdog_rate_hz'],
                                                  self._watch)
        if 'diagnostics_rate_hz' in changed:
            self._diag.set_period(1.0 / values['diagnostics_rate_hz'])
        heavy = [n for n in changed if n not in self.LIGHT and n not in (self.BOUND, self.LIMIT)]
        if heavy:
            old = self.controller
            new = self._make_controller(dict(values, **{self.BOUND: old.bound}))
            new.set_bound(values[self.BOUND])
            self.controller = new
            self.get_logger().info(f'controller re-created ({", ".join(sorted(heavy))})')
            return
        if self.BOUND in changed:
            self.controller.set_bound(values[self.BOUND])
        if self.LIMIT in changed:
            self.controller.max_output = float(values[self.LIMIT])

    # -- inputs ----------------------------------------------------------------------------

    def _setpoint_callback(self, name: str, parse: Callable) -> Callable:
        """Return a subscription callback that validates and stores one setpoint input."""
        def callback(msg) -> None:
            try:
                value = parse(msg)
            except common.MalformedMessage as exc:
                self._warner.warn(name, f'{name} dropped: {exc}')
                return
            setattr(self, '_sp_' + name, value)
            self._seq[name] += 1
        return callback

    def _on_terrain_mode(self, msg: String) -> None:
        mode = msg.data.strip().lower()
        if mode not in ('ground', 'water'):
            self._warner.warn('terrain/mode', f'terrain/mode {msg.data!r} ignored')
            return
        self._terrain_mode = mode
        if mode == self.params.values['domain']:
            self._confirm_domain(f'terrain/mode {mode}')

    def _confirm_domain(self, why: str) -> None:
        if not self._domain_confirmed:
            self._domain_confirmed = True
            if self._domain_mismatch_seen:
                self.get_logger().info(f'domain gate off ({why}): control resumed')

    def domain_gated(self) -> bool:
        """Return whether the start-up domain gate holds the command at zero."""
        if self._domain_confirmed:
            return False
        values = self.params.values
        own = values['domain']
        if own == '':
            return False
        if self._terrain_mode is None:
            # No terrain/mode yet: wait for it up to domain_wait after the first odometry
            # (a restarted process may see the terrain manager seconds after the plant).
            if values['domain_wait'] <= 0.0:
                return False
            if self._gate_deadline_ns is None or self._last_odom_ns < self._gate_deadline_ns:
                return True
            self._confirm_domain(f'no terrain/mode within domain_wait {values["domain_wait"]:g} s')
            return False
        return own != self._terrain_mode

    def _gate_clock(self, stamp_ns: int) -> None:
        """Track the odometry stamps the start-up domain gate's wait is judged on."""
        if self._gate_deadline_ns is None:
            self._gate_deadline_ns = stamp_ns + int(self.params.values['domain_wait'] * 1e9)
        self._last_odom_ns = stamp_ns

    def _on_odom(self, msg: Odometry) -> None:
        try:
            odom = common.parse_odometry(msg)
        except common.MalformedMessage as exc:
            self._warner.warn('odom', f'odometry dropped: {exc}')
            return
        self._seq['odom'] += 1
        if self._stale:
            return
        stamp = msg.header.stamp
        stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        last = self._last_stamp_ns
        self._last_stamp_ns = stamp_ns
        if last is None or stamp_ns <= last:
            dt = 0.0
        else:
            dt = (stamp_ns - last) * 1e-9
            limit = self._watchdog.timeout
            if dt > limit:
                dt = limit
        if not self._domain_confirmed:
            self._gate_clock(stamp_ns)
        if self.domain_gated():
            if not self._domain_mismatch_seen:
                self._domain_mismatch_seen = True
                mode = self._terrain_mode or 'not received yet'
                self.get_logger().warning(
                    f'parameters for the {self.params.values["domain"]} while terrain/mode is '
                    f'{mode}: zero command until its section is set')
            self._last_stamp_ns = None
            self._publish(0.0, stamp)
            return
        try:
            command = self._step(odom, dt)
        except (ValueError, ArithmeticError) as exc:
            self._warner.warn('step', f'control step failed ({exc}): zero command, reset')
            self.controller.reset()
            self._last_stamp_ns = None
            command = 0.0
        self._publish(command, stamp)

    def _publish(self, command: float, stamp) -> None:
        msg = self._msg
        msg.header.stamp = stamp
        self._set_command(msg.wrench, command)
        self._pub.publish(msg)
        self._command = command
        self._commands += 1

    def _set_command(self, wrench, command: float) -> None:
        raise NotImplementedError

    # -- watchdog and diagnostics ----------------------------------------------------------

    def _watch(self) -> None:
        now = self.get_clock().now()
        now_ns = now.nanoseconds
        wd = self._watchdog
        for name in self._inputs:
            seq = self._seq[name]
            if seq != self._seen_seq[name]:
                self._seen_seq[name] = seq
                wd.feed(name, now_ns)
        stale = wd.stale(now_ns)
        if stale:
            reason = 'no ' + ', no '.join(stale)
            if not self._stale:
                self._stale = True
                self.controller.reset()
                self.get_logger().error(f'stale input ({reason}): zero command, controller '
                                        'reset')
                self._stale_reason = reason
                self._diag.publish_now()
            self._stale_reason = reason
            self._publish(0.0, now.to_msg())
        elif self._stale:
            self._stale = False
            self.controller.reset()
            self._last_stamp_ns = None
            self.get_logger().info('inputs fresh: control resumed')
            self._diag.publish_now()

    def _status(self):
        now_ns = self.get_clock().now().nanoseconds
        values = dict(self.controller.diagnostics())
        values.update(self._setpoint_values())
        for name in self._inputs:
            values[f'{name}_age'] = self._watchdog.age(name, now_ns)
        values['commands_published'] = self._commands
        values['dropped_messages'] = self._warner.total()
        values['stale'] = self._stale
        values['domain'] = self.params.values['domain']
        values['terrain_mode'] = self._terrain_mode or ''
        values['domain_gated'] = self.domain_gated()
        if self._stale:
            return common.ERROR, f'stale input ({self._stale_reason}): zero command', values
        if values['domain_gated']:
            where = self._terrain_mode or 'unknown domain (no terrain/mode yet)'
            return (common.WARN, f'parameters for the {values["domain"]} on the {where}: zero '
                    'command', values)
        if values.get('bound_violated'):
            return common.WARN, 'state beyond its bound', values
        return common.OK, 'running', values
