"""
The bridge's link loop (no rclpy): one thread owns the pymavlink connection.

:class:`BridgeCore` opens the link (retrying every ``reconnect_period`` while the device is
absent or the port busy), sends our HEARTBEAT at 1 Hz, tracks the autopilot's heartbeat
(:class:`~cdr_control.mavlink.link.LinkMonitor`), requests the telemetry message intervals on
every acquisition, turns telemetry into ENU/FLU odometry and IMU samples
(:class:`~cdr_control.mavlink.telemetry.TelemetryState`) handed to callbacks, and streams the
commands let through by the fail-safe gate
(:class:`~cdr_control.mavlink.commands.CommandGate`).

Command timing:

- while the link is up, a command goes out every 1 / ``command_rate_hz`` (the keep-alive the
  autopilot's override timeout needs);
- with ``send_on_update`` a fresh (F_u, T_r) pair goes out as soon as both have arrived
  (at most two sends per period), so the bridge adds well under a millisecond instead of up
  to one period;
- the moment a command goes stale (``command_timeout``) or turns non-finite, neutral goes out
  at once and keeps going out; nothing is sent while the link is down.

Other threads (the ROS node's callbacks) only call :meth:`BridgeCore.set_thrust`,
:meth:`~BridgeCore.set_torque`, :meth:`~BridgeCore.request_arm`,
:meth:`~BridgeCore.request_mode`, :meth:`~BridgeCore.update_config` and
:meth:`~BridgeCore.status`: they queue work for the loop or read a snapshot under a lock, and
never touch the connection. Callbacks (odometry, IMU, events) run in the loop thread, outside
the lock.
"""

from collections import deque
from dataclasses import dataclass, field, replace
import math
import select
import socket
import threading
import time
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

from cdr_control.mavlink import load_mavutil
from cdr_control.mavlink.commands import (Actuation, actuation, CommandGate, GATE_OK,
                                          manual_control_axes, NEUTRAL, OutputConfig,
                                          rc_override_channels)
from cdr_control.mavlink.connection import LinkOpenError, open_connection, parse_connection
from cdr_control.mavlink.link import (CommandTracker, LINK_UP, LinkMonitor, RateMeter,
                                      RESULT_LINK_DOWN)
from cdr_control.mavlink.modes import mode_name, set_mode_params
from cdr_control.mavlink.signing import load_key, setup_signing, SigningKeyError
from cdr_control.mavlink.telemetry import POSITION_SOURCES, TelemetryState

mavutil = load_mavutil()
mavlink = mavutil.mavlink

MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAX_MESSAGES_PER_POLL = 500
#: Messages whose intervals the bridge requests (id, name, which rate parameter).
TELEMETRY_FAST = (('ATTITUDE', 30), ('LOCAL_POSITION_NED', 32))
TELEMETRY_SLOW = (('GLOBAL_POSITION_INT', 33), ('SYS_STATUS', 1))
IMU_MESSAGES = {'ardupilot': ('SCALED_IMU', 26), 'px4': ('HIGHRES_IMU', 105)}
AUTOPILOT_IDS = {3: 'ardupilot', 12: 'px4'}
#: Lower rates tried, in order, when the autopilot DENIES a message interval (ArduPilot Rover
#: at its default 50 Hz loop denies more than 40 Hz).
FALLBACK_RATES = (40.0, 20.0, 10.0)


@dataclass(frozen=True)
class BridgeConfig:
    """
    Everything the link loop needs (the node builds it from its parameters).

    Attributes
    ----------
    connection : str
        pymavlink connection string (see :mod:`cdr_control.mavlink.connection`).
    baud : int
        Serial baud rate.
    source_system, source_component : int
        Our ids (255 = ArduPilot's default MAV_GCS_SYSID; 191 = onboard computer).
    target_system, target_component : int
        The autopilot's ids (0 = first autopilot heard / any component).
    heartbeat_timeout : float
        Link lost after this long without a valid heartbeat [s].
    reconnect_period : float
        Delay between attempts to open the link [s].
    command_rate_hz : float
        Command stream (keep-alive) rate.
    command_timeout : float
        A command older than this is stale: neutral goes out [s].
    send_on_update : bool
        Send a fresh (F_u, T_r) pair at once.
    signing_key_file : str
        Key file for MAVLink 2 signing ('' = no signing).
    telemetry_rate_hz : float
        ATTITUDE, LOCAL_POSITION_NED (0 = do not request).
    imu_rate_hz : float
        SCALED_IMU (ArduPilot) / HIGHRES_IMU (PX4) (0 = do not request).
    status_rate_hz : float
        GLOBAL_POSITION_INT, SYS_STATUS (0 = do not request).
    position_source : str
        ``auto``, ``local`` or ``global``.
    position_timeout : float
        A position older than this is not used [s].
    mode : str
        Mode requested on each acquisition ('' = leave the autopilot's mode alone).
    ack_timeout : float
        Wait for a COMMAND_ACK before resending [s].
    command_attempts : int
        Sends of a COMMAND_LONG before giving up.
    output : OutputConfig
        Scaling and encoding of the commands.

    """

    connection: str = 'udpin:127.0.0.1:14550'
    baud: int = 921600
    source_system: int = 255
    source_component: int = 191
    target_system: int = 1
    target_component: int = 1
    heartbeat_timeout: float = 3.0
    reconnect_period: float = 1.0
    command_rate_hz: float = 50.0
    command_timeout: float = 0.25
    send_on_update: bool = True
    signing_key_file: str = ''
    telemetry_rate_hz: float = 40.0
    imu_rate_hz: float = 10.0
    status_rate_hz: float = 2.0
    position_source: str = 'auto'
    position_timeout: float = 1.0
    mode: str = 'MANUAL'
    ack_timeout: float = 1.0
    command_attempts: int = 3
    output: OutputConfig = field(default_factory=OutputConfig)

    def problems(self) -> List[str]:
        """Return the rules this configuration breaks (empty when valid)."""
        out = list(self.output.problems())
        try:
            parse_connection(self.connection)
        except ValueError as exc:
            out.append(f'connection: {exc}')
        if self.position_source not in POSITION_SOURCES:
            out.append(f'position_source must be one of {"|".join(POSITION_SOURCES)}')
        if self.mode and set_mode_params(self.output.autopilot, self.mode) is None:
            out.append(f'mode {self.mode!r} is not a {self.output.autopilot} mode')
        if self.command_timeout * self.command_rate_hz < 1.0:
            out.append('command_timeout must be at least one command period '
                       '(command_timeout * command_rate_hz >= 1)')
        if self.heartbeat_timeout < 1.5:
            out.append('heartbeat_timeout must be >= 1.5 s (heartbeats come at 1 Hz)')
        return out

    def link_key(self) -> Tuple:
        """Return the fields whose change needs a new connection."""
        return (self.connection, self.baud, self.source_system, self.source_component,
                self.signing_key_file)


def wake_pair() -> Tuple[socket.socket, socket.socket]:
    """Return a non-blocking socket pair used to wake the loop's ``select``."""
    r, w = socket.socketpair()
    r.setblocking(False)
    w.setblocking(False)
    return r, w


class BridgeCore:
    """
    The MAVLink link loop of the bridge.

    Parameters
    ----------
    config : BridgeConfig
        Initial configuration (ValueError when invalid).
    on_odometry : callable, optional
        ``on_odometry(Odometry)`` for each odometry sample (loop thread).
    on_imu : callable, optional
        ``on_imu(ImuSample)`` for each IMU sample (loop thread).
    on_event : callable, optional
        ``on_event(name, text)`` on link up / down, fail-safe trips and recoveries.
    clock : callable
        Monotonic clock in seconds (``time.monotonic``).

    """

    def __init__(self, config: BridgeConfig,
                 on_odometry: Optional[Callable[[Any], None]] = None,
                 on_imu: Optional[Callable[[Any], None]] = None,
                 on_event: Optional[Callable[[str, str], None]] = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        problems = config.problems()
        if problems:
            raise ValueError('; '.join(problems))
        self.config = config
        self._on_odometry = on_odometry
        self._on_imu = on_imu
        self._on_event = on_event
        self.clock = clock
        self._lock = threading.Lock()
        self._requests: Deque[Tuple] = deque()
        self._wake_r, self._wake_w = wake_pair()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._conn = None
        self._kind = ''
        self._signed = False
        self._next_open = -math.inf
        self._next_heartbeat = -math.inf
        self._last_send = -math.inf
        self._last_sent_ok = False
        self._events: List[Tuple[str, str]] = []
        self._outputs: List[Tuple[str, Any]] = []
        self.gate = CommandGate(config.command_timeout)
        self.monitor = LinkMonitor(config.heartbeat_timeout, config.target_system,
                                   config.target_component,
                                   require_signed=bool(config.signing_key_file))
        self.tracker = CommandTracker(retry_interval=config.ack_timeout,
                                      attempts=config.command_attempts)
        self.telemetry = TelemetryState(config.position_source, config.position_timeout)
        self.rates = RateMeter()
        self.counters: Dict[str, int] = dict.fromkeys(
            ('opens', 'open_failures', 'commands_sent', 'neutral_sent', 'heartbeats_sent',
             'bad_data', 'bad_signature', 'foreign', 'received', 'reboots', 'odometry',
             'stream_errors', 'callback_errors'), 0)
        self.interval_results: Dict[str, str] = {}
        self.last_actuation: Actuation = NEUTRAL
        self.last_gate = self.gate.evaluate(clock())
        self.last_send_time = -math.inf
        self.last_statustext = ''
        self.open_error = ''

    # ---------------------------------------------------------------- thread-safe interface
    def set_thrust(self, value: float, now: Optional[float] = None) -> None:
        """Store F_u [N] (any thread); wakes the loop."""
        self.gate.set_thrust(value, self.clock() if now is None else now)
        self.wake()

    def set_torque(self, value: float, now: Optional[float] = None) -> None:
        """Store T_r [N m] (any thread); wakes the loop."""
        self.gate.set_torque(value, self.clock() if now is None else now)
        self.wake()

    def mark_non_finite(self, channel: str) -> None:
        """Record a malformed command on ``thrust`` or ``torque`` (any thread)."""
        self.gate.mark_non_finite(channel, self.clock())
        self.wake()

    def request_arm(self, arm: bool, callback: Callable[[str, int], None]) -> None:
        """Arm (True) or disarm (False); ``callback(result, code)`` from the loop thread."""
        self._requests.append(('arm', bool(arm), callback))
        self.wake()

    def request_mode(self, name: str, callback: Optional[Callable[[str, int], None]]) -> None:
        """Request a flight mode by name; ``callback(result, code)`` from the loop thread."""
        self._requests.append(('mode', str(name), callback))
        self.wake()

    def update_config(self, config: BridgeConfig) -> None:
        """Replace the configuration (validated by the caller); applied by the loop."""
        problems = config.problems()
        if problems:
            raise ValueError('; '.join(problems))
        self._requests.append(('config', config, None))
        self.wake()

    def wake(self) -> None:
        """Wake the loop's ``select`` (any thread)."""
        try:
            self._wake_w.send(b'\0')
        except (BlockingIOError, OSError):
            pass

    def status(self) -> Dict[str, Any]:
        """Return a snapshot of the link, telemetry and command state (any thread)."""
        with self._lock:
            now = self.clock()
            mon = self.monitor
            veh = mon.vehicle
            kind = self._autopilot_kind()
            battery = self.telemetry.battery
            gate = self.last_gate
            return {
                'link': mon.state,
                'link_reason': mon.reason,
                'connection': self.config.connection,
                'target_system': mon.target_system,
                'target_component': mon.target_component,
                'heartbeat_age': mon.heartbeat_age(now),
                'autopilot': kind if mon.state == LINK_UP else '',
                'vehicle_type': veh.mav_type,
                'armed': veh.armed if mon.state == LINK_UP else False,
                'mode': (mode_name(kind, veh.base_mode, veh.custom_mode)
                         if mon.state == LINK_UP else ''),
                'system_status': veh.system_status,
                'battery_voltage': battery.voltage if battery else math.nan,
                'battery_current': battery.current if battery else math.nan,
                'battery_remaining': battery.remaining if battery else math.nan,
                'link_losses': mon.losses,
                'acquisitions': mon.acquisitions,
                'unsigned_heartbeats': mon.unsigned_heartbeats,
                'foreign_heartbeats': mon.foreign_heartbeats,
                'signing': self._signed,
                'rates': dict(self.rates.rates),
                'intervals': dict(self.interval_results),
                'gate': gate.state,
                'gate_reason': gate.reason,
                'command_age': gate.age,
                'command_rejected': self.gate.rejected,
                'throttle': self.last_actuation.throttle,
                'steering': self.last_actuation.steering,
                'saturated': self.last_actuation.saturated,
                'last_send_age': now - self.last_send_time,
                'statustext': self.last_statustext,
                'open_error': self.open_error,
                'counters': dict(self.counters),
                'commands_pending': len(self.tracker.queue),
                'position_source': (self.telemetry.position(now) or (None, None, ''))[2],
            }

    # -------------------------------------------------------------------------- lifecycle
    def start(self) -> None:
        """Start the loop thread (daemon)."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name='mavlink_bridge', daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop, send a last neutral command when the link is up, close the link."""
        self._stop.set()
        self.wake()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        with self._lock:
            if self._conn is not None and self.monitor.up:
                try:
                    self._send_command(NEUTRAL, self.clock(), neutral=True)
                except Exception:
                    pass
            self._close('bridge stopped')
        for s in (self._wake_r, self._wake_w):
            try:
                s.close()
            except OSError:
                pass

    def run(self) -> None:
        """Run the loop until :meth:`stop` (the thread's target)."""
        while not self._stop.is_set():
            try:
                self.poll(0.1)
            except Exception as exc:   # never let the link thread die
                with self._lock:
                    self.counters['stream_errors'] += 1
                    self._close(f'link error: {" ".join(str(exc).split())}')
                    self._next_open = self.clock() + self.config.reconnect_period
                self._emit()

    # ------------------------------------------------------------------------------- loop
    def poll(self, max_wait: float = 0.1) -> None:
        """
        Run one iteration: open if needed, wait for data or a deadline, handle, send.

        Parameters
        ----------
        max_wait : float
            Longest wait in ``select`` [s].

        """
        now = self.clock()
        with self._lock:
            self._handle_requests(now)
            if self._conn is None and now >= self._next_open:
                self._open(now)
            wait = max(0.0, min(max_wait, self._next_deadline(now) - now))
            fds = [self._wake_r]
            conn_fd = getattr(self._conn, 'fd', None) if self._conn is not None else None
            if conn_fd is not None:
                fds.append(conn_fd)
        try:
            readable, _, _ = select.select(fds, [], [], wait)
        except (OSError, ValueError):
            readable = []
        if self._wake_r in readable:
            try:
                while self._wake_r.recv(4096):
                    pass
            except (BlockingIOError, OSError):
                pass
        with self._lock:
            now = self.clock()
            self._handle_requests(now)
            if self._conn is not None:
                self._read(now, conn_fd is not None and conn_fd in readable)
            self._periodic(self.clock())
        self._emit()

    def _emit(self) -> None:
        """Run the callbacks collected during the iteration (outside the lock)."""
        with self._lock:
            outputs, self._outputs = self._outputs, []
            events, self._events = self._events, []
        calls = [(self._on_odometry if kind == 'odom' else self._on_imu, (value,))
                 for kind, value in outputs]
        calls += [(self._on_event, event) for event in events]
        for cb, args in calls:
            if cb is None:
                continue
            try:
                cb(*args)
            except Exception:   # a consumer's error (e.g. ROS shutting down) is not the link's
                with self._lock:
                    self.counters['callback_errors'] += 1

    def _event(self, name: str, text: str) -> None:
        self._events.append((name, text))

    def _next_deadline(self, now: float) -> float:
        deadline = self._next_heartbeat
        if self._conn is None:
            deadline = min(deadline, self._next_open)
        elif self.monitor.up:
            period = 1.0 / self.config.command_rate_hz
            deadline = min(deadline, self._last_send + period)
            if self._last_sent_ok:
                deadline = min(deadline, self.gate.expires_at())
            if self.config.send_on_update and self.gate.fresh_pair():
                deadline = min(deadline, self._last_send + 0.5 * period)
        if self.monitor.up:
            for item in self.tracker.queue:
                if item.sent_at is None:
                    return now
                deadline = min(deadline, item.sent_at + self.tracker.retry_interval)
        if self.monitor.last_heartbeat is not None:
            deadline = min(deadline, self.monitor.last_heartbeat
                           + self.monitor.heartbeat_timeout + 1e-3)
        return deadline

    # -------------------------------------------------------------------------- requests
    def _handle_requests(self, now: float) -> None:
        while self._requests:
            what, value, callback = self._requests.popleft()
            if what == 'config':
                self._apply_config(value, now)
            elif what == 'arm':
                if not self.monitor.up:
                    _call(callback, RESULT_LINK_DOWN, -1)
                else:
                    self.tracker.submit(MAV_CMD_COMPONENT_ARM_DISARM,
                                        (1.0 if value else 0.0,), callback,
                                        'arm' if value else 'disarm')
            elif what == 'mode':
                self._submit_mode(value, callback)

    def _submit_mode(self, name: str, callback) -> None:
        if not self.monitor.up:
            _call(callback, RESULT_LINK_DOWN, -1)
            return
        params = set_mode_params(self._autopilot_kind(), name)
        if params is None:
            _call(callback, 'UNKNOWN_MODE', -1)
            return
        self.tracker.cancel(lambda c: c.command == MAV_CMD_DO_SET_MODE, 'SUPERSEDED')
        self.tracker.submit(MAV_CMD_DO_SET_MODE, params, callback, f'mode {name.upper()}')

    def _apply_config(self, config: BridgeConfig, now: float) -> None:
        old = self.config
        self.config = config
        self.gate.timeout = config.command_timeout
        self.monitor.heartbeat_timeout = config.heartbeat_timeout
        self.tracker.retry_interval = config.ack_timeout
        self.tracker.attempts = config.command_attempts
        self.telemetry.position_source = config.position_source
        self.telemetry.position_timeout = config.position_timeout
        ids_changed = (old.target_system, old.target_component) != (
            config.target_system, config.target_component)
        if ids_changed:
            self.monitor = LinkMonitor(config.heartbeat_timeout, config.target_system,
                                       config.target_component,
                                       require_signed=bool(config.signing_key_file))
        if old.link_key() != config.link_key() or ids_changed:
            self.monitor.require_signed = bool(config.signing_key_file)
            self._close('configuration changed: reopening the link')
            self._next_open = now
            return
        if self.monitor.up:
            rates_old = (old.telemetry_rate_hz, old.imu_rate_hz, old.status_rate_hz,
                         old.output.autopilot)
            rates_new = (config.telemetry_rate_hz, config.imu_rate_hz, config.status_rate_hz,
                         config.output.autopilot)
            if rates_old != rates_new:
                self._request_intervals()
            if config.mode and config.mode != old.mode:
                self._submit_mode(config.mode, None)

    # ---------------------------------------------------------------------- connection
    def _open(self, now: float) -> None:
        cfg = self.config
        key = None
        try:
            if cfg.signing_key_file:
                key = load_key(cfg.signing_key_file)
            conn = open_connection(cfg.connection, cfg.baud, cfg.source_system,
                                   cfg.source_component)
        except (LinkOpenError, SigningKeyError) as exc:
            self.counters['open_failures'] += 1
            reason = str(exc)
            if reason != self.open_error:
                self._event('open_failed', reason)
            self.open_error = reason
            self.monitor.on_close(f'cannot open the link: {reason}')
            self._next_open = now + cfg.reconnect_period
            return
        if key is not None:
            setup_signing(conn, key, link_id=1)
        self._signed = key is not None
        self._kind = parse_connection(cfg.connection)[0]
        if self._kind in ('tcp', 'tcpin'):
            _raise_on_eof(conn)
        self._conn = conn
        self.open_error = ''
        self.counters['opens'] += 1
        self.monitor.on_open(now)
        self._next_heartbeat = now
        self._event('opened', f'{cfg.connection} open, waiting for a heartbeat')

    def _close(self, reason: str) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except Exception:
                pass
            self._conn = None
        was_up = self.monitor.up
        self.monitor.on_close(reason)
        self.tracker.fail_all(RESULT_LINK_DOWN)
        self.telemetry.reset()
        self.rates.reset()
        if was_up:
            self._event('link_down', reason)

    # --------------------------------------------------------------------------- reading
    def _read(self, now: float, readable: bool) -> None:
        conn = self._conn
        before = conn.mav.total_bytes_received
        # A listening TCP socket turns readable for a new client: that read carries no data.
        accepting = self._kind == 'tcpin' and getattr(conn, 'port', None) is None
        try:
            for _ in range(MAX_MESSAGES_PER_POLL):
                msg = conn.recv_msg()
                if msg is None:
                    break
                self._handle(msg, now)
                if self._conn is not conn:
                    return
        except _PeerClosed:
            self._close('the peer closed the TCP connection')
            self._next_open = now + self.config.reconnect_period
            return
        except Exception as exc:
            self.counters['stream_errors'] += 1
            self._close(f'read error: {" ".join(str(exc).split())}')
            self._next_open = now + self.config.reconnect_period
            return
        if readable and not accepting and conn.mav.total_bytes_received == before \
                and self._kind in ('serial', 'tcp', 'tcpin'):
            # Readable with no bytes: the device went away or the peer closed the stream.
            self._close('the device or peer went away (readable, no data)')
            self._next_open = now + self.config.reconnect_period

    def _handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            reason = getattr(msg, 'reason', '')
            if 'signature' in reason.lower():
                self.counters['bad_signature'] += 1
            else:
                self.counters['bad_data'] += 1
            return
        self.counters['received'] += 1
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        signed = bool(msg.get_signed()) or not self._signed
        if kind == 'HEARTBEAT':
            event = self.monitor.on_heartbeat(now, src, comp, msg.type, msg.autopilot,
                                              msg.base_mode, msg.custom_mode,
                                              msg.system_status, signed)
            if self.monitor.is_target(src, comp):
                self.rates.count(kind, now)
            if event == 'acquired':
                self._on_acquired(now)
            return
        if not self.monitor.is_target(src, comp) or not signed:
            self.counters['foreign'] += 1
            return
        self.rates.count(kind, now)
        if not self.monitor.up:
            return
        if kind == 'ATTITUDE':
            if self.monitor.note_boot_time(msg.time_boot_ms) == 'rebooted':
                self.counters['reboots'] += 1
                self._event('rebooted', 'the autopilot rebooted: re-requesting intervals')
                self._on_acquired(now, rebooted=True)
            odom, imu = self.telemetry.on_attitude(msg, now)
            if odom is not None:
                self.counters['odometry'] += 1
                self._outputs.append(('odom', odom))
            if imu is not None:
                self._outputs.append(('imu', imu))
        elif kind == 'LOCAL_POSITION_NED':
            self.telemetry.on_local_position(msg, now)
        elif kind == 'GLOBAL_POSITION_INT':
            self.telemetry.on_global_position(msg, now)
        elif kind in ('SCALED_IMU', 'SCALED_IMU2', 'RAW_IMU') \
                and self._autopilot_kind() == 'ardupilot':
            self.telemetry.on_scaled_imu(msg, now)
        elif kind == 'HIGHRES_IMU':
            self.telemetry.on_highres_imu(msg, now)
        elif kind == 'SYS_STATUS':
            self.telemetry.on_sys_status(msg)
        elif kind == 'COMMAND_ACK':
            target = getattr(msg, 'target_system', 0)
            if target in (0, self.config.source_system):
                self.tracker.on_ack(msg.command, msg.result)
        elif kind == 'STATUSTEXT':
            if msg.severity <= 4:   # WARNING or worse
                text = msg.text if isinstance(msg.text, str) else msg.text.decode(
                    'utf-8', 'replace')
                self.last_statustext = text.rstrip('\0')

    def _on_acquired(self, now: float, rebooted: bool = False) -> None:
        self._request_intervals()
        if not rebooted:
            veh = self.monitor.vehicle
            self._event('link_up', f'system {veh.system} ({AUTOPILOT_IDS.get(veh.autopilot, "?")}'
                                   f' type {veh.mav_type}) heard on {self.config.connection}')
        cfg = self.config
        if cfg.mode:
            veh = self.monitor.vehicle
            current = mode_name(self._autopilot_kind(), veh.base_mode, veh.custom_mode)
            if current != cfg.mode.upper():
                self._submit_mode(cfg.mode, None)

    def _request_intervals(self) -> None:
        cfg = self.config
        self.tracker.cancel(lambda c: c.command == MAV_CMD_SET_MESSAGE_INTERVAL, 'SUPERSEDED')
        self.interval_results = {}
        for label in [k for k in self.tracker.results if k.startswith('interval ')]:
            del self.tracker.results[label]
        wanted = [(name, mid, cfg.telemetry_rate_hz) for name, mid in TELEMETRY_FAST]
        imu_name, imu_id = IMU_MESSAGES[self._autopilot_kind()]
        wanted.append((imu_name, imu_id, cfg.imu_rate_hz))
        wanted += [(name, mid, cfg.status_rate_hz) for name, mid in TELEMETRY_SLOW]
        for name, mid, rate in wanted:
            if rate > 0.0:
                self._request_interval(f'interval {name}', mid, rate, rate)

    def _request_interval(self, label: str, mid: int, rate: float, asked: float) -> None:
        """Request one message interval; on DENIED retry at the next lower fallback rate."""
        self.interval_results[label] = 'PENDING'

        def done(result: str, code: int) -> None:
            if result == 'DENIED':
                lower = [r for r in FALLBACK_RATES if r < rate]
                if lower:
                    self._request_interval(label, mid, lower[0], asked)
                    return
            if result == 'SUPERSEDED':
                return
            if result == 'ACCEPTED' and rate != asked:
                result = f'ACCEPTED at {rate:g} Hz (asked {asked:g})'
            self.interval_results[label] = result

        self.tracker.submit(MAV_CMD_SET_MESSAGE_INTERVAL, (mid, 1e6 / rate), done, label)

    def _autopilot_kind(self) -> str:
        if self.monitor.up or self.monitor.vehicle.autopilot:
            kind = AUTOPILOT_IDS.get(self.monitor.vehicle.autopilot)
            if kind is not None:
                return kind
        return self.config.output.autopilot

    # -------------------------------------------------------------------------- sending
    def _periodic(self, now: float) -> None:
        conn = self._conn
        if conn is None:
            self.last_gate = self.gate.evaluate(now)
            return
        if self.monitor.check(now) == 'lost':
            reason = self.monitor.reason
            self._close(reason)
            self._event('link_down', reason)
            self._next_open = now + min(self.config.reconnect_period, 0.2)
            return
        try:
            if now >= self._next_heartbeat:
                conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                                        mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                        mavlink.MAV_STATE_ACTIVE)
                self.counters['heartbeats_sent'] += 1
                self._next_heartbeat = now + 1.0
            gate = self.gate.evaluate(now)
            if gate.state != self.last_gate.state:
                if gate.state == GATE_OK:
                    self._event('commands_ok', 'commands flowing')
                elif self.last_gate.state == GATE_OK:
                    self._event('failsafe', f'neutral output: {gate.reason}')
            self.last_gate = gate
            if self.monitor.up:
                self._maybe_send(gate, now)
                for item, confirmation in self.tracker.due(now):
                    conn.mav.command_long_send(self.monitor.target_system,
                                               self.monitor.target_component or 1,
                                               item.command, confirmation, *item.params)
            elif self.tracker.queue:
                self.tracker.fail_all(RESULT_LINK_DOWN)
            self.rates.update(now)
        except _PeerClosed:
            self._close('the peer closed the TCP connection')
            self._next_open = now + self.config.reconnect_period

    def _maybe_send(self, gate, now: float) -> None:
        period = 1.0 / self.config.command_rate_hz
        since = now - self._last_send
        due = since >= period
        if not due and self._last_sent_ok and gate.state != GATE_OK:
            due = True   # the fail-safe tripped: neutral at once
        if not due and self.config.send_on_update and gate.state == GATE_OK \
                and since >= 0.5 * period and self.gate.fresh_pair():
            due = True
        if not due:
            return
        if gate.state == GATE_OK:
            act = actuation(gate.thrust, gate.torque, self.config.output)
            self._send_command(act, now, neutral=False)
        else:
            self._send_command(NEUTRAL, now, neutral=True)
        self.gate.clear_fresh()

    def _send_command(self, act: Actuation, now: float, neutral: bool) -> None:
        cfg = self.config.output
        conn = self._conn
        if conn is None:
            return
        target = self.monitor.target_system
        if cfg.output_mode == 'rc_override':
            channels = rc_override_channels(act, cfg)
            conn.mav.rc_channels_override_send(target, self.monitor.target_component or 1,
                                               *channels)
        else:
            x, y, z, r = manual_control_axes(act, self._autopilot_kind())
            conn.mav.manual_control_send(target, x, y, z, r, 0)
        self.last_actuation = act
        self._last_send = now
        self.last_send_time = now
        self._last_sent_ok = not neutral
        self.counters['commands_sent'] += 1
        if neutral:
            self.counters['neutral_sent'] += 1


class _PeerClosed(Exception):
    """The TCP peer closed the connection (pymavlink would only print and carry on)."""


def _raise_on_eof(conn) -> None:
    def closed():
        raise _PeerClosed()

    conn.handle_eof = closed
    conn.handle_disconnect = closed


def _call(callback, name: str, code: int) -> None:
    if callback is not None:
        try:
            callback(name, code)
        except Exception:
            pass


def with_output(config: BridgeConfig, **changes) -> BridgeConfig:
    """Return ``config`` with fields of its :class:`OutputConfig` changed."""
    return replace(config, output=replace(config.output, **changes))
