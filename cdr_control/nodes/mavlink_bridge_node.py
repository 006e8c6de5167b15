"""
The ``mavlink_bridge`` node: pymavlink link to the flight controller.

Commands out, telemetry in, fail-safe.

Topics (relative names, REP-103):

- subscribes ``cmd/thrust`` (wrench.force.x = F_u) and ``cmd/torque`` (wrench.torque.z = T_r),
  geometry_msgs/WrenchStamped, reliable depth 1;
- publishes ``odom`` (nav_msgs/Odometry, ``frame_id`` -> ``child_frame_id``, ENU / FLU) and
  ``imu/data`` (sensor_msgs/Imu) from the autopilot's telemetry, and ``/diagnostics`` (two
  statuses: ``mavlink_bridge: link`` and ``mavlink_bridge: command``) every
  ``diagnostics_period`` and at once on link up / down and fail-safe trips.

Services: ``~/arm`` (std_srvs/SetBool: true arms, false disarms) and ``~/set_mode``
(std_srvs/Trigger: request the mode named by the ``mode`` parameter now) both wait for the
autopilot's COMMAND_ACK (without blocking the executor) and report its result. Setting the
``mode`` parameter also requests that mode.

All pymavlink work runs in the :class:`cdr_control.mavlink.bridge.BridgeCore` thread; the
callbacks here only hand values over. Parameters are declared with descriptors (ranges),
validated in the on-set callback (no side effects; a new key file must load) and applied in
the post-set callback (a new connection, key or id reopens the link). With no autopilot
present the node runs, reports the link down on ``/diagnostics`` and keeps retrying.
"""

import sys
from typing import Any, Dict, Optional

from cdr_control.mavlink.commands import (AUTOPILOTS, describe, MIXING_MODES, OUTPUT_MODES,
                                          OutputConfig, SATURATION_MODES)
from cdr_control.mavlink.connection import is_loopback, parse_connection
from cdr_control.mavlink.signing import key_file_is_private, load_key, SigningKeyError
from cdr_control.mavlink.telemetry import POSITION_SOURCES
from cdr_control.nodes import common
from cdr_control.nodes._runner import run_node
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Imu
from std_srvs.srv import SetBool, Trigger

NODE_NAME = 'mavlink_bridge'
P = common.ParamSpec

SPECS = (
    P('connection', 'udpin:127.0.0.1:14550',
      'pymavlink connection: a serial device (/dev/ttyAMA0, with baud) or '
      'udpin:|udpout:|tcp:|tcpin:HOST:PORT'),
    P('baud', 921600, 'Serial baud rate', low=1200, high=4000000),
    P('source_system', 255, 'Our MAVLink system id (ArduPilot accepts RC override only from '
      'MAV_GCS_SYSID, default 255)', low=1, high=255),
    P('source_component', 191, 'Our MAVLink component id (191 = onboard computer)',
      low=1, high=255),
    P('target_system', 1, "The autopilot's system id (0 = the first autopilot heard)",
      low=0, high=255),
    P('target_component', 1, "The autopilot's component id (0 = any)", low=0, high=255),
    common.choice('autopilot', 'ardupilot', 'Autopilot firmware (MANUAL_CONTROL encoding, '
                  'modes, IMU message) until its heartbeat says otherwise', AUTOPILOTS),
    P('command_rate_hz', 50.0, 'Command stream rate (keep-alive of the override)',
      low=1.0, high=100.0, unit='Hz'),
    P('command_timeout', 0.25, 'A command older than this is stale: neutral output, ERROR',
      low=0.0, high=5.0, low_open=True, unit='s'),
    P('send_on_update', True, 'Send a fresh (F_u, T_r) pair at once instead of on the next '
      'tick (lower latency; at most two sends per period)'),
    P('heartbeat_timeout', 3.0, 'Link down after this long without a valid autopilot '
      'heartbeat', low=1.5, high=60.0, unit='s'),
    P('reconnect_period', 1.0, 'Delay between attempts to (re)open the link',
      low=0.1, high=60.0, unit='s'),
    common.choice('output_mode', 'manual_control', 'MANUAL_CONTROL or RC_CHANNELS_OVERRIDE',
                  OUTPUT_MODES),
    common.choice('mixing', 'none', "'none': throttle + steering (the autopilot mixes); "
                  "'skid': left / right motors on two RC channels (rc_override)", MIXING_MODES),
    common.choice('saturation', 'per_wheel', "'per_wheel' (as the drive saturates) or 'axis'",
                  SATURATION_MODES),
    common.positive('max_thrust', 25.0, 'F_u at full throttle (drive limit; water: 15)', 'N'),
    common.positive('max_torque', 12.5, 'T_r at full steering (drive limit; water: 7.5)',
                    'N m'),
    P('reverse_throttle', False, 'Flip the throttle sign (wiring)'),
    P('reverse_steering', False, 'Flip the steering sign (wiring)'),
    P('throttle_channel', 3, 'RC channel of the throttle (rc_override)', low=1, high=18),
    P('steering_channel', 1, 'RC channel of the steering (rc_override)', low=1, high=18),
    P('left_channel', 1, 'RC channel of the left motor (mixing skid)', low=1, high=18),
    P('right_channel', 3, 'RC channel of the right motor (mixing skid)', low=1, high=18),
    P('pwm_min', 1100, 'PWM at -1', low=800, high=2200, unit='us'),
    P('pwm_trim', 1500, 'PWM at 0 (neutral)', low=800, high=2200, unit='us'),
    P('pwm_max', 1900, 'PWM at +1', low=800, high=2200, unit='us'),
    P('signing_key_file', '', 'MAVLink 2 signing key file (32 raw bytes or 64 hex digits); '
      "'' = no signing. The key is never logged"),
    P('telemetry_rate_hz', 40.0, 'Requested rate of ATTITUDE and LOCAL_POSITION_NED: the '
      'odom rate (0 = leave as is). ArduPilot Rover at its 50 Hz loop denies > 40: the '
      'bridge then falls back to 40, 20, 10 Hz', low=0.0, high=200.0, unit='Hz'),
    P('imu_rate_hz', 10.0, 'Requested rate of SCALED_IMU / HIGHRES_IMU (0 = leave as is)',
      low=0.0, high=200.0, unit='Hz'),
    P('status_rate_hz', 2.0, 'Requested rate of GLOBAL_POSITION_INT and SYS_STATUS',
      low=0.0, high=50.0, unit='Hz'),
    common.choice('position_source', 'auto', "'auto' (LOCAL_POSITION_NED, else "
                  "GLOBAL_POSITION_INT), 'local' or 'global'", POSITION_SOURCES),
    P('position_timeout', 1.0, 'A position older than this is not used for odom',
      low=0.0, high=10.0, low_open=True, unit='s'),
    P('mode', 'MANUAL', "Flight mode requested on each (re)connection and when set ('' = "
      'leave it alone); MANUAL for direct control'),
    P('ack_timeout', 1.0, 'Wait for a COMMAND_ACK before resending', low=0.1, high=10.0,
      unit='s'),
    P('command_attempts', 3, 'Sends of a COMMAND_LONG before giving up', low=1, high=10),
    P('frame_id', 'odom', 'Frame of the odom pose'),
    P('child_frame_id', 'base_link', 'Frame of the odom twist'),
    P('imu_frame_id', 'base_link', 'Frame of imu/data'),
    P('diagnostics_period', 1.0, 'Period of /diagnostics', low=0.1, high=60.0, unit='s'),
)

OUTPUT_KEYS = ('autopilot', 'output_mode', 'mixing', 'saturation', 'max_thrust', 'max_torque',
               'reverse_throttle', 'reverse_steering', 'throttle_channel', 'steering_channel',
               'left_channel', 'right_channel', 'pwm_min', 'pwm_trim', 'pwm_max')
BRIDGE_KEYS = ('connection', 'baud', 'source_system', 'source_component', 'target_system',
               'target_component', 'heartbeat_timeout', 'reconnect_period', 'command_rate_hz',
               'command_timeout', 'send_on_update', 'signing_key_file', 'telemetry_rate_hz',
               'imu_rate_hz', 'status_rate_hz', 'position_source', 'position_timeout', 'mode',
               'ack_timeout', 'command_attempts')


def build_config(values: Dict[str, Any]):
    """
    Return the :class:`~cdr_control.mavlink.bridge.BridgeConfig` for parameter values.

    Parameters
    ----------
    values : dict
        Parameter name -> value (all of ``SPECS``).

    Returns
    -------
    BridgeConfig
        The configuration (ValueError when the output part is invalid).

    """
    # pymavlink (imported by the bridge module) takes a while to import: it is imported here,
    # after rclpy.init() has installed the signal handlers, so SIGINT / SIGTERM during start-up
    # still end the process cleanly.
    from cdr_control.mavlink.bridge import BridgeConfig
    output = OutputConfig(**{k: values[k] for k in OUTPUT_KEYS})
    fields = {k: values[k] for k in BRIDGE_KEYS}
    fields['mode'] = fields['mode'].strip().upper()
    return BridgeConfig(output=output, **fields)


def config_problem(values: Dict[str, Any]) -> Optional[str]:
    """Return the first rule a set of values breaks (one line), or None."""
    try:
        config = build_config(values)
    except ValueError as exc:
        return f'mavlink_bridge parameters refused: {exc}'
    problems = config.problems()
    if problems:
        return f'mavlink_bridge parameters refused: {problems[0]}'
    return None


class MavlinkBridgeNode(Node):
    """The mavlink_bridge node (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._table = None
        self.params = common.ParameterTable(self, SPECS, validate=self._validate,
                                            apply=self._apply)
        self._table = self.params
        config = build_config(self.params.values)
        self._check_key_at_start(config)
        if parse_connection(config.connection)[0] != 'serial' and \
                not is_loopback(config.connection):
            self.get_logger().info(f'connection {config.connection} is not loopback: the '
                                   'link leaves this machine')
        self._odom_pub = self.create_publisher(Odometry, 'odom', common.SENSOR_PUB_QOS)
        self._imu_pub = self.create_publisher(Imu, 'imu/data', common.SENSOR_PUB_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               common.DIAGNOSTICS_QOS)
        self.create_subscription(WrenchStamped, 'cmd/thrust', self._on_thrust,
                                 common.STREAM_QOS)
        self.create_subscription(WrenchStamped, 'cmd/torque', self._on_torque,
                                 common.STREAM_QOS)
        self.create_service(SetBool, '~/arm', self._on_arm)
        self.create_service(Trigger, '~/set_mode', self._on_set_mode)
        self._diag_timer = self.create_timer(self.params['diagnostics_period'],
                                             self.publish_diagnostics)
        from cdr_control.mavlink.bridge import BridgeCore
        self.core = BridgeCore(config, on_odometry=self._publish_odom,
                               on_imu=self._publish_imu, on_event=self._on_event)
        self.get_logger().info(f'mavlink_bridge: {config.connection}, target system '
                               f'{config.target_system or "any"}, {describe(config.output)}, '
                               f'{config.command_rate_hz:g} Hz, timeout '
                               f'{config.command_timeout:g} s, signing '
                               f'{"on" if config.signing_key_file else "off"}')
        self.core.start()

    def destroy_node(self) -> None:
        """Stop the link loop (a last neutral command goes out) and destroy the node."""
        core = getattr(self, 'core', None)
        if core is not None:
            core.stop()
        super().destroy_node()

    # ------------------------------------------------------------------ parameters
    def _check_key_at_start(self, config) -> None:
        path = config.signing_key_file
        if not path:
            self.get_logger().warning('MAVLink signing is off (signing_key_file empty): any '
                                      'sender on the link can command the autopilot')
            return
        try:
            load_key(path)
        except SigningKeyError as exc:
            self.get_logger().error(f'{exc}; the link stays closed until the key loads')
            return
        if not key_file_is_private(path):
            self.get_logger().warning(f'signing key file {path} is readable by group/others '
                                      '(chmod 600 it)')

    def _validate(self, values: Dict[str, Any]) -> Optional[str]:
        problem = config_problem(values)
        if problem is not None:
            return problem
        if self._table is not None:
            path = values['signing_key_file']
            if path and path != self._table.values.get('signing_key_file'):
                try:
                    load_key(path)
                except SigningKeyError as exc:
                    return f"parameter 'signing_key_file' refused: {exc}"
        return None

    def _apply(self, changed: Dict[str, Any]) -> None:
        config = build_config(self.params.values)
        self.core.update_config(config)
        if 'diagnostics_period' in changed:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(changed['diagnostics_period'],
                                                 self.publish_diagnostics)
        if 'mode' in changed and config.mode:
            self.core.request_mode(config.mode, self._mode_logger(config.mode))
        self.get_logger().info('parameters applied: ' + ', '.join(
            f'{k}={v!r}' for k, v in sorted(changed.items())))

    def _mode_logger(self, mode: str):
        logger = self.get_logger()

        def done(result: str, code: int) -> None:
            logger.info(f'mode {mode}: {result}')

        return done

    # ---------------------------------------------------------------------- commands
    def _on_thrust(self, msg: WrenchStamped) -> None:
        try:
            thrust, _ = common.parse_wrench(msg)
        except common.MalformedMessage:
            self.core.mark_non_finite('thrust')
            return
        self.core.set_thrust(thrust)

    def _on_torque(self, msg: WrenchStamped) -> None:
        try:
            _, torque = common.parse_wrench(msg)
        except common.MalformedMessage:
            self.core.mark_non_finite('torque')
            return
        self.core.set_torque(torque)

    # ---------------------------------------------------------------------- services
    def _await_result(self, submit) -> Future:
        future = Future(executor=self.executor)
        # A done callback makes set_result (from the link thread) wake the executor.
        future.add_done_callback(lambda _f: None)

        def done(result: str, code: int) -> None:
            if not future.done():
                future.set_result((result, code))

        submit(done)
        return future

    async def _on_arm(self, request, response):
        what = 'arm' if request.data else 'disarm'
        result, _ = await self._await_result(lambda cb: self.core.request_arm(request.data, cb))
        response.success = result == 'ACCEPTED'
        text = self.core.status().get('statustext', '')
        response.message = f'{what}: {result}' + (f' ({text})' if text and not
                                                  response.success else '')
        self.get_logger().info(response.message)
        return response

    async def _on_set_mode(self, request, response):
        mode = self.params['mode'].strip().upper()
        if not mode:
            response.success = False
            response.message = "parameter 'mode' is empty: nothing to request"
            return response
        result, _ = await self._await_result(lambda cb: self.core.request_mode(mode, cb))
        response.success = result == 'ACCEPTED'
        response.message = f'mode {mode}: {result}'
        self.get_logger().info(response.message)
        return response

    # --------------------------------------------------------------------- telemetry
    def _publish_odom(self, odom) -> None:
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.params['frame_id']
        msg.child_frame_id = self.params['child_frame_id']
        p = msg.pose.pose.position
        p.x, p.y, p.z = (float(v) for v in odom.position)
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in odom.attitude.quaternion)
        t = msg.twist.twist
        t.linear.x, t.linear.y, t.linear.z = (float(v) for v in odom.linear_velocity)
        t.angular.x, t.angular.y, t.angular.z = (float(v)
                                                 for v in odom.attitude.angular_velocity)
        self._odom_pub.publish(msg)

    def _publish_imu(self, sample) -> None:
        msg = Imu()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.params['imu_frame_id']
        q = msg.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in sample.attitude.quaternion)
        w = msg.angular_velocity
        w.x, w.y, w.z = (float(v) for v in sample.attitude.angular_velocity)
        if sample.linear_acceleration is None:
            msg.linear_acceleration_covariance[0] = -1.0   # sensor_msgs/Imu: not provided
        else:
            a = msg.linear_acceleration
            a.x, a.y, a.z = (float(v) for v in sample.linear_acceleration)
        self._imu_pub.publish(msg)

    # ------------------------------------------------------------------- diagnostics
    def _on_event(self, name: str, text: str) -> None:
        logger = self.get_logger()
        if name in ('link_down', 'failsafe', 'open_failed'):
            logger.warning(f'{name}: {text}')
        else:
            logger.info(f'{name}: {text}')
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """Publish the link and command statuses on /diagnostics."""
        if not rclpy.ok(context=self.context):
            return
        s = self.core.status()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        hw = self.get_fully_qualified_name()
        msg.status = [
            common.diagnostic_status(f'{NODE_NAME}: link', *link_status(s), hardware_id=hw),
            common.diagnostic_status(f'{NODE_NAME}: command', *command_status(s),
                                     hardware_id=hw),
        ]
        try:
            self._diag_pub.publish(msg)
        except Exception:   # the context is shutting down
            pass


def link_status(s: Dict[str, Any]):
    """Return (level, message, values) of the link status from a BridgeCore snapshot."""
    c = s['counters']
    values = {
        'connection': s['connection'], 'state': s['link'], 'reason': s['link_reason'],
        'target_system': s['target_system'], 'autopilot': s['autopilot'],
        'vehicle_type': s['vehicle_type'], 'armed': s['armed'], 'mode': s['mode'],
        'heartbeat_age': s['heartbeat_age'], 'battery_voltage': s['battery_voltage'],
        'battery_current': s['battery_current'], 'battery_remaining': s['battery_remaining'],
        'link_losses': s['link_losses'], 'acquisitions': s['acquisitions'],
        'reboots_seen': c['reboots'], 'opens': c['opens'], 'open_failures': c['open_failures'],
        'signing': s['signing'], 'unsigned_heartbeats': s['unsigned_heartbeats'],
        'bad_signature': c['bad_signature'], 'bad_data': c['bad_data'],
        'foreign_messages': c['foreign'] + s['foreign_heartbeats'],
        'odom_published': c['odometry'], 'position_source': s['position_source'],
        'statustext': s['statustext'],
    }
    for name, rate in sorted(s['rates'].items()):
        values[f'rate.{name}'] = rate
    for label, result in sorted(s['intervals'].items()):
        values[label.replace(' ', '.')] = result
    if s['link'] != 'up':
        return common.ERROR, f'link down: {s["link_reason"]}', values
    warnings = []
    denied = [f'{k.split(" ", 1)[1]} {v}' for k, v in s['intervals'].items()
              if v not in ('ACCEPTED', 'PENDING')]
    if denied:
        warnings.append('message interval not as requested: ' + ', '.join(sorted(denied)))
    if not s['signing']:
        warnings.append('signing off')
    text = (f'connected to system {s["target_system"]} ({s["autopilot"]}), {s["mode"]}, '
            f'{"armed" if s["armed"] else "disarmed"}')
    if warnings:
        return common.WARN, text + '; ' + '; '.join(warnings), values
    return common.OK, text, values


def command_status(s: Dict[str, Any]):
    """Return (level, message, values) of the command status from a BridgeCore snapshot."""
    c = s['counters']
    values = {
        'gate': s['gate'], 'reason': s['gate_reason'], 'command_age': s['command_age'],
        'throttle': s['throttle'], 'steering': s['steering'], 'saturated': s['saturated'],
        'commands_sent': c['commands_sent'], 'neutral_sent': c['neutral_sent'],
        'rejected_non_finite': s['command_rejected'], 'last_send_age': s['last_send_age'],
        'streaming': s['link'] == 'up',
    }
    if s['gate'] in ('stale', 'non_finite'):
        return common.ERROR, f'fail-safe: neutral output ({s["gate_reason"]})', values
    if s['link'] != 'up':
        return common.WARN, 'not streaming: link down', values
    if s['gate'] == 'waiting':
        return common.WARN, 'no command received yet: neutral output', values
    text = f'streaming: throttle {s["throttle"]:+.3f}, steering {s["steering"]:+.3f}'
    if s['saturated']:
        return common.WARN, text + ' (saturated)', values
    return common.OK, text, values


def main(args=None) -> None:
    """Run the node until SIGINT or SIGTERM (exit 0, also during construction)."""
    sys.exit(run_node(MavlinkBridgeNode, args=args))


if __name__ == '__main__':
    main()
