"""
A simulated flight controller (the Pixhack running ArduPilot Rover) on a MAVLink link.

A pymavlink endpoint that behaves like the Pixhack running ArduPilot Rover (skid steering)
in Manual mode, driving :class:`cdr_sim.dynamics.Plant`.

What it does, as ArduPilot Rover does it (and what it leaves out):

- HEARTBEAT at 1 Hz (MAV_TYPE_GROUND_ROVER, MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode = the
  Rover mode number, SAFETY_ARMED in base_mode when armed); ``system_status`` BOOT during
  ``boot_delay``, then STANDBY / ACTIVE.
- COMMAND_LONG: MAV_CMD_COMPONENT_ARM_DISARM (ACCEPTED, or FAILED with a "PreArm:" STATUSTEXT
  while ``prearm_delay`` has not passed, like pre-arm checks waiting for a GPS fix),
  MAV_CMD_DO_SET_MODE (Rover mode numbers), MAV_CMD_SET_MESSAGE_INTERVAL (ACCEPTED up to
  ``max_message_rate`` = 40 Hz, DENIED above it, keeping the old rate, as Rover with its
  50 Hz loop does; -1 disables, 0 restores the default), MAV_CMD_REQUEST_MESSAGE; COMMAND_ACK
  for each, others UNSUPPORTED.
- MANUAL_CONTROL (y = steering, z = throttle, -1000..1000) and RC_CHANNELS_OVERRIDE (steering
  on ``steering_channel``, throttle on ``throttle_channel``, PWM ``pwm_min..pwm_max``, or the
  left / right motors directly with ``rc_mode='passthrough'``), accepted only from
  ``gcs_system`` (MAV_GCS_SYSID, default 255) and only for our system id, held for
  ``override_timeout`` (RC_OVERRIDE_TIME, 3 s), then neutral (no RC: throttle failsafe).
- Manual mode, armed: ArduPilot's skid-steering mixer (motor_left = throttle + steering,
  motor_right = throttle - steering, scaled back together when |throttle| + |steering| > 1,
  MOT_STR_THR_MIX 0.5), optional throttle slew (MOT_SLEWRATE, %/s; 0 = off, the
  documented setting for the bridge) and PILOT_STEER_TYPE (3: steering passes through
  unchanged when backing up, the documented setting; 0: the default, which flips the
  steering while the throttle is negative). Motor commands become wheel torques and the
  wrench through the plant's :class:`cdr_control.mixing.DriveLimits`
  (``wrench_from_normalised``): positive steering turns right. Disarmed or in any other
  mode: no output (HOLD-like).
- Telemetry at ArduPilot-like default rates until the companion asks for others: ATTITUDE
  4 Hz, LOCAL_POSITION_NED 2 Hz, GLOBAL_POSITION_INT 2 Hz, SYS_STATUS 1 Hz, SCALED_IMU 2 Hz
  (times on the 50 Hz loop), NED / FRD, LOCAL_POSITION_NED relative to the plant's origin
  (the EKF origin), GLOBAL_POSITION_INT around ``home``.
- MAVLink 2 signing with a key: outgoing frames signed, incoming frames without a valid
  signature rejected except HEARTBEAT (counted in ``rejected``).
- ``autopilot='px4'``: HEARTBEAT with MAV_AUTOPILOT_PX4 and PX4 mode packing, MANUAL_CONTROL
  z in 0..1000 (500 neutral), its own loss timeout (COM_RC_LOSS_T, 0.5 s), HIGHRES_IMU.

Not modelled: EKF, GPS acquisition, parameters, missions, RC input, GCS failsafe.

Run as a process (``fake_flight_controller`` console script, or ``python -m
cdr_sim.fake_fc``); it talks to the bridge's default ``udpin:127.0.0.1:14550`` with
``--connection udpout:127.0.0.1:14550`` (the default). SIGINT / SIGTERM stop it with exit 0.
"""

import argparse
from collections import deque
import math
import select
import signal
import sys
import threading
import time
from typing import Dict, Optional, Tuple

from cdr_control.geometry import yaw_enu_to_ned
from cdr_control.mavlink import load_mavutil
from cdr_control.mavlink.commands import decode_manual_control, pwm_to_normalised
from cdr_control.mavlink.connection import open_connection
from cdr_control.mavlink.modes import ARDUPILOT_ROVER_MODES, custom_mode_of, mode_name
from cdr_control.mavlink.signing import load_key, setup_signing
from cdr_control.mavlink.telemetry import enu_to_geodetic, GRAVITY
from cdr_sim import dynamics

mavutil = load_mavutil()
mavlink = mavutil.mavlink

DEFAULT_HOME = (22.5431, 114.0579, 10.0)   # any fixed point; the bridge re-centres on it
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

#: Message id -> (name, default rate [Hz]) of the streams this simulator can send.
ARDUPILOT_STREAMS = {30: ('ATTITUDE', 4.0), 32: ('LOCAL_POSITION_NED', 2.0),
                     33: ('GLOBAL_POSITION_INT', 2.0), 1: ('SYS_STATUS', 1.0),
                     26: ('SCALED_IMU', 2.0)}
PX4_STREAMS = {30: ('ATTITUDE', 20.0), 32: ('LOCAL_POSITION_NED', 10.0),
               33: ('GLOBAL_POSITION_INT', 5.0), 1: ('SYS_STATUS', 1.0),
               105: ('HIGHRES_IMU', 10.0)}


def _clip(v: float, low: float = -1.0, high: float = 1.0) -> float:
    return low if v < low else high if v > high else v


def skid_mix(throttle: float, steering: float) -> Tuple[float, float]:
    """
    Mix (throttle, steering) into (motor_left, motor_right) as ArduPilot's skid steering does.

    Parameters
    ----------
    throttle : float
        In [-1, 1], forward positive.
    steering : float
        In [-1, 1], right turn positive.

    Returns
    -------
    tuple of float
        Left and right motor outputs in [-1, 1]; when |throttle| + |steering| > 1 both are
        scaled back by the same factor (MOT_STR_THR_MIX 0.5).

    """
    t = _clip(throttle)
    s = _clip(steering)
    total = abs(t) + abs(s)
    if total > 1.0:
        t /= total
        s /= total
    return _clip(t + s), _clip(t - s)


class FakeFlightController:
    """
    The simulated Pixhack (see the module docstring).

    Parameters
    ----------
    connection : str
        pymavlink connection string (``udpout:127.0.0.1:14550`` talks to the bridge's default).
    system, component : int
        Our ids (SYSID_THISMAV, 1).
    gcs_system : int
        MAV_GCS_SYSID: the only sender whose MANUAL_CONTROL / RC override is used.
    key : bytes, optional
        32-byte signing key (signing off when None).
    autopilot : str
        ``ardupilot`` or ``px4``.
    loop_rate : float
        Main loop rate [Hz] (Rover: 50).
    override_timeout : float
        RC_OVERRIDE_TIME [s] (PX4: COM_RC_LOSS_T 0.5 s by default for px4).
    plant : cdr_sim.dynamics.Plant, optional
        The robot; by default a ground plant at ``start``.
    start : tuple of float
        (x, y, yaw) of the default plant [m, m, rad], ENU.
    home : tuple of float
        (lat, lon, alt) of the plant's origin.
    prearm_delay : float
        Seconds after boot before arming is accepted.
    boot_delay : float
        Seconds after boot before telemetry streams (heartbeats come from the start).
    max_message_rate : float
        Highest rate SET_MESSAGE_INTERVAL accepts [Hz].
    slew_rate : float
        Throttle slew limit [%/s] (MOT_SLEWRATE; 0 = off).
    pilot_steer_type : int
        3 (steering unchanged when reversing) or 0 (ArduPilot's default: flipped).
    rc_mode : str
        ``steer_throttle`` or ``passthrough`` (RC channels drive the motors directly).
    throttle_channel, steering_channel : int
        RC channels (RCMAP_THROTTLE 3, RCMAP_ROLL 1); left / right in passthrough.
    pwm_range : tuple of int
        (min, trim, max) of the RC channels.
    armed : bool
        Start armed.
    mode : str
        Starting mode (INITIAL_MODE, MANUAL).
    plant_dt : float
        Integration step of the plant [s].
    hold_until_driven : bool
        Keep the plant (and its time) frozen until the first non-neutral motor output after
        boot: a robot standing disarmed or with neutral commands does not drift under the
        scenario's disturbances while the rest of the stack starts (they are accelerations of
        a moving robot). False integrates from boot on.
    clock : callable
        Monotonic clock [s].

    """

    def __init__(self, connection: str = 'udpout:127.0.0.1:14550', system: int = 1,
                 component: int = 1, gcs_system: int = 255, key: Optional[bytes] = None,
                 autopilot: str = 'ardupilot', loop_rate: float = 50.0,
                 override_timeout: Optional[float] = None, plant=None,
                 start: Tuple[float, float, float] = (0.0, 0.0, 0.0),
                 home: Tuple[float, float, float] = DEFAULT_HOME, prearm_delay: float = 0.0,
                 boot_delay: float = 0.0, max_message_rate: float = 40.0,
                 slew_rate: float = 0.0, pilot_steer_type: int = 3,
                 rc_mode: str = 'steer_throttle', throttle_channel: int = 3,
                 steering_channel: int = 1, pwm_range: Tuple[int, int, int] = (1100, 1500, 1900),
                 armed: bool = False, mode: str = 'MANUAL', plant_dt: float = 0.005,
                 hold_until_driven: bool = True, clock=time.monotonic) -> None:
        if autopilot not in ('ardupilot', 'px4'):
            raise ValueError("autopilot must be 'ardupilot' or 'px4'")
        if rc_mode not in ('steer_throttle', 'passthrough'):
            raise ValueError("rc_mode must be 'steer_throttle' or 'passthrough'")
        if pilot_steer_type not in (0, 3):
            raise ValueError('pilot_steer_type must be 0 or 3')
        _check_number('loop rate', loop_rate, low=0.0, low_open=True)
        if override_timeout is not None:
            _check_number('override timeout', override_timeout, low=0.0, low_open=True)
        _check_number('prearm delay', prearm_delay, low=0.0)
        _check_number('boot delay', boot_delay, low=0.0)
        _check_number('max message rate', max_message_rate, low=0.0, low_open=True)
        _check_number('slew rate', slew_rate, low=0.0)
        _check_number('plant dt', plant_dt, low=0.0, low_open=True)
        for name, value in zip(('home latitude', 'home longitude', 'home altitude'), home):
            _check_number(name, value)
        self.connection = connection
        self.system = int(system)
        self.component = int(component)
        self.gcs_system = int(gcs_system)
        self.key = key
        self.autopilot = autopilot
        self.loop_rate = float(loop_rate)
        self.override_timeout = float(
            override_timeout if override_timeout is not None
            else (0.5 if autopilot == 'px4' else 3.0))
        self.home = tuple(float(v) for v in home)
        self.prearm_delay = float(prearm_delay)
        self.boot_delay = float(boot_delay)
        self.max_message_rate = float(max_message_rate)
        self.slew_rate = float(slew_rate)
        self.pilot_steer_type = int(pilot_steer_type)
        self.rc_mode = rc_mode
        self.throttle_channel = int(throttle_channel)
        self.steering_channel = int(steering_channel)
        self.pwm_range = tuple(int(v) for v in pwm_range)
        self.plant_dt = float(plant_dt)
        self.hold_until_driven = bool(hold_until_driven)
        self.clock = clock
        self.plant = plant if plant is not None else dynamics.Plant(
            dynamics.ground_parameters(), state=(float(start[0]), float(start[1]),
                                                 float(start[2]), 0.0, 0.0, 0.0))
        self.start_armed = bool(armed)
        self.start_mode = mode.upper()
        if custom_mode_of(autopilot, self.start_mode) is None:
            raise ValueError(f'unknown {autopilot} mode {mode!r}')
        self.streams_default = dict(PX4_STREAMS if autopilot == 'px4' else ARDUPILOT_STREAMS)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.conn = None
        self.reboots = 0
        self._reboot_request: Optional[float] = None
        self._boot()

    # -------------------------------------------------------------------------- state
    def _boot(self) -> None:
        now = self.clock()
        self.boot_time = now
        self.armed = self.start_armed
        self.custom_mode = custom_mode_of(self.autopilot, self.start_mode)
        self.intervals: Dict[int, float] = {mid: 1.0 / rate
                                            for mid, (_, rate) in self.streams_default.items()}
        self._next_due: Dict[int, float] = {mid: now for mid in self.intervals}
        self._next_heartbeat = now
        self.override: Optional[Tuple[float, float]] = None   # (throttle, steering) or l/r
        self.override_time = -math.inf
        self.override_source = ''
        self.override_timeouts = 0
        self._override_active = False
        self.inputs = (0.0, 0.0)          # (throttle, steering) applied this loop
        self.motors = (0.0, 0.0)          # (left, right)
        self.wrench = (0.0, 0.0)          # (F_u, T_r)
        self._slewed_throttle = 0.0
        self.driven = not self.hold_until_driven
        self._last_step = now
        self._last_vel = None
        self.accel_flu = (0.0, 0.0, GRAVITY)
        self.battery_voltage = 12.6
        self.received: Dict[str, int] = {}
        self.rejected: Dict[str, int] = {}
        self.ignored: Dict[str, int] = {}
        self.acks: Dict[int, int] = {}
        #: (receive time, type, a, b) of every accepted drive command: a, b = throttle,
        #: steering (or left, right in RC passthrough).
        self.history = deque(maxlen=20000)
        self.last_command = None          # (type, fields, receive time)

    def _count(self, table: Dict[str, int], name: str) -> None:
        table[name] = table.get(name, 0) + 1

    @property
    def mode(self) -> str:
        """Return the current mode name."""
        base = 1 | (128 if self.armed else 0)
        return mode_name(self.autopilot, base, self.custom_mode)

    # ------------------------------------------------------------------------- link
    def open_link(self) -> None:
        """Open the MAVLink connection (and set up signing)."""
        self.conn = open_connection(self.connection, source_system=self.system,
                                    source_component=self.component)
        if self.key is not None:
            setup_signing(self.conn, self.key, link_id=0)

    def close(self) -> None:
        """Close the connection."""
        if self.conn is not None:
            try:
                self.conn.close()
            except Exception:
                pass
            self.conn = None

    def local_address(self) -> Tuple[str, int]:
        """Return the (host, port) our socket is bound to (UDP)."""
        return self.conn.port.getsockname()

    # ------------------------------------------------------------------------- loop
    def start(self) -> None:
        """Open the link and run the loop in a thread."""
        if self.conn is None:
            self.open_link()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name='fake_fc', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the loop and close the link."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        self.close()

    def reboot(self, downtime: float = 1.0) -> None:
        """Simulate a reboot: silent for ``downtime`` s, then a fresh boot and a new socket."""
        with self._lock:
            self._reboot_request = float(downtime)

    def run(self, duration: float = math.inf) -> None:
        """Run in the calling thread for ``duration`` s (or until :meth:`stop`)."""
        if self.conn is None:
            self.open_link()
        end = self.clock() + duration
        self._run(end)

    def _run(self, end: float = math.inf) -> None:
        period = 1.0 / self.loop_rate
        next_tick = self.clock()
        while not self._stop.is_set():
            now = self.clock()
            if now >= end:
                break
            with self._lock:
                reboot, self._reboot_request = self._reboot_request, None
            if reboot is not None:
                self.close()
                self._stop.wait(reboot)
                self.reboots += 1
                self._boot()
                self.open_link()
                next_tick = self.clock()
                continue
            wait = max(0.0, next_tick - now)
            fd = getattr(self.conn, 'fd', None)
            if fd is not None:
                try:
                    select.select([fd], [], [], wait)
                except (OSError, ValueError):
                    time.sleep(wait)
            else:
                time.sleep(wait)
            with self._lock:
                self._receive(self.clock())
                now = self.clock()
                if now >= next_tick:
                    self.step(now)
                    next_tick += period
                    if next_tick < now - 5 * period:
                        next_tick = now + period

    # ---------------------------------------------------------------------- receive
    def _receive(self, now: float) -> None:
        if self.conn is None:
            return
        for _ in range(500):
            try:
                msg = self.conn.recv_msg()
            except Exception:
                return
            if msg is None:
                return
            self.handle(msg, now)

    def handle(self, msg, now: float) -> None:
        """Handle one received message (public for tests)."""
        kind = msg.get_type()
        if kind == 'BAD_DATA':
            data = bytes(getattr(msg, 'data', b''))
            name = 'BAD_DATA'
            if 'signature' in getattr(msg, 'reason', '').lower() and len(data) > 9:
                mid = data[7] | (data[8] << 8) | (data[9] << 16)
                cls = mavlink.mavlink_map.get(mid)
                name = cls.msgname if cls is not None else f'id{mid}'
            self._count(self.rejected, name)
            return
        self._count(self.received, kind)
        src = msg.get_srcSystem()
        if kind == 'MANUAL_CONTROL':
            if src != self.gcs_system or msg.target not in (0, self.system):
                self._count(self.ignored, kind)
                return
            throttle, steering = decode_manual_control(msg.x, msg.y, msg.z, msg.r,
                                                       self.autopilot)
            self._set_override((throttle, steering), now, kind,
                               (msg.x, msg.y, msg.z, msg.r))
        elif kind == 'RC_CHANNELS_OVERRIDE':
            if src != self.gcs_system or msg.target_system != self.system \
                    or self.autopilot == 'px4':
                self._count(self.ignored, kind)
                return
            chans = [getattr(msg, f'chan{i}_raw') for i in range(1, 19)]
            a = self._channel(chans, self.throttle_channel)
            b = self._channel(chans, self.steering_channel)
            if a is None and b is None:
                return
            lo, trim, hi = self.pwm_range
            va = 0.0 if a is None else pwm_to_normalised(a, lo, trim, hi)
            vb = 0.0 if b is None else pwm_to_normalised(b, lo, trim, hi)
            if self.rc_mode == 'passthrough':
                # steering channel = left motor, throttle channel = right motor
                self._set_override((vb, va), now, kind, tuple(chans))
            else:
                self._set_override((va, vb), now, kind, tuple(chans))
        elif kind == 'COMMAND_LONG':
            if msg.target_system not in (0, self.system):
                return
            self._command(msg, now)

    @staticmethod
    def _channel(chans, number: int) -> Optional[int]:
        value = chans[number - 1]
        if value in (0, 65535) or (number > 8 and value == 65534):
            return None
        return value

    def _set_override(self, value, now: float, kind: str, fields) -> None:
        self.override = value
        self.override_time = now
        self.override_source = kind
        self._override_active = True
        self.history.append((now, kind, value[0], value[1]))
        self.last_command = (kind, fields, now)

    def _ack(self, msg, result: int) -> None:
        self.acks[msg.command] = result
        self.conn.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(),
                                       msg.get_srcComponent())

    def _statustext(self, text: str, severity: int = 4) -> None:
        self.conn.mav.statustext_send(severity, text.encode('ascii')[:50])

    def _command(self, msg, now: float) -> None:
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 >= 0.5:
                if now - self.boot_time < self.prearm_delay and msg.param2 != 21196:
                    self._statustext('PreArm: waiting for GPS fix')
                    self._ack(msg, MAV_RESULT_FAILED)
                    return
                self.armed = True
            else:
                self.armed = False
            self._ack(msg, MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if self.autopilot == 'px4':
                custom = (int(msg.param2) << 16) | (int(msg.param3) << 24)
                known = mode_name('px4', 1, custom)
                ok = not known.startswith('Mode(')
            else:
                custom = int(msg.param2)
                ok = custom in ARDUPILOT_ROVER_MODES
            if ok:
                self.custom_mode = custom
            self._ack(msg, MAV_RESULT_ACCEPTED if ok else MAV_RESULT_FAILED)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid = int(msg.param1)
            interval_us = msg.param2
            if mid not in self.streams_default:
                self._ack(msg, MAV_RESULT_DENIED)
                return
            if interval_us < 0:
                self.intervals[mid] = math.inf
            elif interval_us == 0:
                self.intervals[mid] = 1.0 / self.streams_default[mid][1]
            else:
                rate = 1e6 / interval_us
                if rate > self.max_message_rate + 1e-6:
                    self._ack(msg, MAV_RESULT_DENIED)
                    return
                self.intervals[mid] = interval_us * 1e-6
            self._next_due[mid] = now
            self._ack(msg, MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            mid = int(msg.param1)
            if mid in self.streams_default or mid == 0:
                self._ack(msg, MAV_RESULT_ACCEPTED)
                self._send_stream(mid, now)
            else:
                self._ack(msg, MAV_RESULT_DENIED)
        else:
            self._ack(msg, MAV_RESULT_UNSUPPORTED)

    # -------------------------------------------------------------------------- step
    def control_inputs(self, now: float) -> Tuple[float, float]:
        """Return the (throttle, steering) in effect (neutral once the override lapsed)."""
        if self.override is None:
            return 0.0, 0.0
        if now - self.override_time > self.override_timeout:
            if self._override_active:
                self._override_active = False
                self.override_timeouts += 1
            return 0.0, 0.0
        return self.override

    def _manual(self) -> bool:
        if self.autopilot == 'px4':
            return self.mode == 'MANUAL'
        return self.custom_mode in (0, 1, 3)   # MANUAL, ACRO, STEERING take pilot input

    def step(self, now: float) -> None:
        """Advance one loop: inputs -> motors -> plant; heartbeat and telemetry."""
        dt = max(0.0, min(now - self._last_step, 0.25))
        self._last_step = now
        a, b = self.control_inputs(now)
        if not (self.armed and self._manual()):
            left = right = 0.0
            throttle = steering = 0.0
        elif self.override_source == 'RC_CHANNELS_OVERRIDE' and self.rc_mode == 'passthrough':
            left, right = _clip(a), _clip(b)
            throttle, steering = 0.5 * (left + right), 0.5 * (left - right)
        else:
            throttle, steering = a, b
            if self.pilot_steer_type == 0 and throttle < 0.0:
                steering = -steering
            if self.slew_rate > 0.0 and dt > 0.0:
                limit = self.slew_rate * 0.01 * dt
                throttle = self._slewed_throttle + _clip(throttle - self._slewed_throttle,
                                                         -limit, limit)
            left, right = skid_mix(throttle, steering)
        self._slewed_throttle = throttle
        self.inputs = (throttle, steering)
        self.motors = (left, right)
        thrust, torque = self.plant.limits.wrench_from_normalised(left, right)
        self.wrench = (thrust, torque)
        if not self.driven and (left != 0.0 or right != 0.0):
            self.driven = True
        if dt > 0.0 and self.driven:
            steps = max(1, int(round(dt / self.plant_dt)))
            h = dt / steps
            for _ in range(steps):
                self.plant.step(thrust, torque, h)
            self._update_accel(dt)
        self.battery_voltage = max(10.5, self.battery_voltage - dt * (2e-5 + 4e-5 * (
            abs(left) + abs(right))))
        if self.conn is None:
            return
        if now >= self._next_heartbeat:
            self._send_heartbeat(now)
            self._next_heartbeat = now + 1.0
        if now - self.boot_time < self.boot_delay:
            return
        for mid, interval in self.intervals.items():
            if math.isfinite(interval) and now >= self._next_due[mid]:
                self._send_stream(mid, now)
                due = self._next_due[mid] + interval
                self._next_due[mid] = due if due > now - interval else now + interval

    def _update_accel(self, dt: float) -> None:
        _, _, _, u, v, r = self.plant.odometry()
        if self._last_vel is None:
            du = dv = 0.0
        else:
            du = (u - self._last_vel[0]) / dt
            dv = (v - self._last_vel[1]) / dt
        self._last_vel = (u, v)
        self.accel_flu = (du - v * r, dv + u * r, GRAVITY)

    def time_boot_ms(self, now: float) -> int:
        """Return milliseconds since (simulated) boot."""
        return int((now - self.boot_time) * 1000.0) & 0xFFFFFFFF

    def _send_heartbeat(self, now: float) -> None:
        base = 1 | 64 | (128 if self.armed else 0)   # custom mode, manual input, armed
        if now - self.boot_time < self.boot_delay:
            status = mavlink.MAV_STATE_BOOT
        else:
            status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        autopilot = (mavlink.MAV_AUTOPILOT_PX4 if self.autopilot == 'px4'
                     else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GROUND_ROVER, autopilot, base,
                                     self.custom_mode, status)

    def _send_stream(self, mid: int, now: float) -> None:
        mav = self.conn.mav
        x, y, psi, u, v, r = self.plant.odometry()
        ms = self.time_boot_ms(now)
        c, s = math.cos(psi), math.sin(psi)
        v_east = u * c - v * s
        v_north = u * s + v * c
        if mid == 0:
            self._send_heartbeat(now)
        elif mid == 30:
            mav.attitude_send(ms, 0.0, 0.0, yaw_enu_to_ned(psi), 0.0, 0.0, -r)
        elif mid == 32:
            mav.local_position_ned_send(ms, y, x, 0.0, v_north, v_east, 0.0)
        elif mid == 33:
            lat, lon, alt = enu_to_geodetic(x, y, 0.0, *self.home)
            heading = math.degrees(yaw_enu_to_ned(psi)) % 360.0
            mav.global_position_int_send(ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                         int(round(alt * 1000)), 0,
                                         int(round(v_north * 100)), int(round(v_east * 100)),
                                         0, int(round(heading * 100)) % 36000)
        elif mid == 1:
            left, right = self.motors
            current = 0.3 + 4.0 * (abs(left) + abs(right))
            remaining = int(_clip((self.battery_voltage - 10.5) / 2.1, 0.0, 1.0) * 100)
            mav.sys_status_send(0, 0, 0, 250, int(self.battery_voltage * 1000),
                                int(current * 100), remaining, 0, 0, 0, 0, 0, 0)
        elif mid in (26, 105):
            ax, ay, az = self.accel_flu
            # FLU -> FRD: (x, -y, -z)
            if mid == 26:
                k = 1000.0 / GRAVITY
                mav.scaled_imu_send(ms, int(round(ax * k)), int(round(-ay * k)),
                                    int(round(-az * k)), 0, 0, int(round(-r * 1000)),
                                    0, 0, 0)
            else:
                mav.highres_imu_send(int((now - self.boot_time) * 1e6), ax, -ay, -az, 0.0,
                                     0.0, -r, 0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 25.0, 0x1FFF)

    # ------------------------------------------------------------------------ report
    def summary(self) -> Dict[str, object]:
        """Return counters and state for logs and tests."""
        x, y, psi, u, v, r = self.plant.odometry()
        return {'armed': self.armed, 'mode': self.mode, 'x': x, 'y': y, 'yaw': psi, 'u': u,
                'r': r, 'inputs': self.inputs, 'received': dict(self.received),
                'rejected': dict(self.rejected), 'ignored': dict(self.ignored),
                'override_timeouts': self.override_timeouts, 'reboots': self.reboots}


def build_plant(scenario: str = '', start=(0.0, 0.0, 0.0), domain: str = 'ground',
                seed: int = 1):
    """
    Return a :class:`cdr_sim.dynamics.Plant` for a scenario or a start pose.

    Parameters
    ----------
    scenario : str
        A mission of :mod:`cdr_sim.scenarios` or a scenario YAML file ('' = none): start
        state, water areas (the plant's terrain), disturbances and drifts.
    start : tuple of float
        (x, y, yaw) without a scenario.
    domain : str
        ``ground`` or ``water`` without a scenario.
    seed : int
        Seed of the scenario's random disturbances.

    Returns
    -------
    cdr_sim.dynamics.Plant
        The plant.

    """
    if scenario:
        from cdr_sim import scenarios
        sc = scenarios.load_scenario(scenario)
        if not isinstance(sc, scenarios.MissionScenario):
            raise ValueError(f'{scenario}: not a mission scenario')
        terrain = sc.terrain_map().domain_at if sc.water else None
        return dynamics.Plant(
            state=tuple(sc.start),
            disturbance={d: sc.disturbances[d].build(f'{seed}/{d}') for d in dynamics.DOMAINS},
            drift=[d.build() for d in sc.drifts] or None, terrain=terrain,
            domain=sc.initial_domain)
    return dynamics.Plant(state=(float(start[0]), float(start[1]), float(start[2]),
                                 0.0, 0.0, 0.0), domain=domain)


def _check_number(name: str, value, low: Optional[float] = None,
                  low_open: bool = False) -> None:
    """Raise a one-line ValueError unless ``value`` is a finite number above ``low``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if not ok:
        rule = 'a finite number' if low is None else \
            f'a finite number {">" if low_open else ">="} {low:g}'
        raise ValueError(f'{name} must be {rule} (got {value!r})')


def parse_args(argv=None) -> argparse.Namespace:
    """Parse the command line of ``fake_flight_controller``."""
    p = argparse.ArgumentParser(
        prog='fake_flight_controller',
        description='Simulated Pixhack (ArduPilot Rover in Manual mode) on a MAVLink link, '
                    'driving the cdr_sim plant. Loopback by default.')
    p.add_argument('--connection', default='',
                   help='pymavlink connection (default udpout:127.0.0.1:14550, the '
                        "bridge's default udpin)")
    p.add_argument('--port', type=int, default=0,
                   help='shorthand for --connection udpout:127.0.0.1:PORT')
    p.add_argument('--system', type=int, default=1, help='our system id (1)')
    p.add_argument('--component', type=int, default=1, help='our component id (1)')
    p.add_argument('--gcs-system', type=int, default=255,
                   help='MAV_GCS_SYSID: commands accepted only from it (255)')
    p.add_argument('--key-file', default='', help='MAVLink 2 signing key file (32 bytes / '
                   '64 hex digits); signing off without it')
    p.add_argument('--autopilot', choices=('ardupilot', 'px4'), default='ardupilot')
    p.add_argument('--rate', type=float, default=50.0, help='main loop rate [Hz] (50)')
    p.add_argument('--override-timeout', type=float, default=None,
                   help='RC_OVERRIDE_TIME [s] (3; px4: 0.5)')
    p.add_argument('--max-message-rate', type=float, default=40.0,
                   help='SET_MESSAGE_INTERVAL above this is DENIED [Hz] (40)')
    p.add_argument('--scenario', default='', help='mission scenario (start, water, '
                   'disturbances, drifts) from cdr_sim.scenarios or a YAML file')
    p.add_argument('--x', type=float, default=0.0, help='start x (east) [m]')
    p.add_argument('--y', type=float, default=0.0, help='start y (north) [m]')
    p.add_argument('--yaw', type=float, default=0.0, help='start yaw (CCW from east) [rad]')
    p.add_argument('--domain', choices=('ground', 'water'), default='ground')
    p.add_argument('--seed', type=int, default=1, help='seed of the scenario disturbances')
    p.add_argument('--home', default=','.join(str(v) for v in DEFAULT_HOME),
                   help='LAT,LON,ALT of the plant origin')
    p.add_argument('--prearm-delay', type=float, default=0.0,
                   help='arming FAILS until this long after boot [s]')
    p.add_argument('--boot-delay', type=float, default=0.0,
                   help='telemetry starts this long after boot [s]')
    p.add_argument('--slew-rate', type=float, default=0.0,
                   help='MOT_SLEWRATE [%%/s] (0 = off)')
    p.add_argument('--pilot-steer-type', type=int, choices=(0, 3), default=3)
    p.add_argument('--rc-mode', choices=('steer_throttle', 'passthrough'),
                   default='steer_throttle')
    p.add_argument('--armed', action='store_true', help='start armed')
    p.add_argument('--mode', default='MANUAL', help='starting mode (MANUAL)')
    p.add_argument('--duration', type=float, default=math.inf, help='run time [s]')
    p.add_argument('--reboot-at', type=float, default=None,
                   help='simulate a reboot this long after start [s]')
    p.add_argument('--reboot-downtime', type=float, default=2.0,
                   help='silence during the simulated reboot [s]')
    p.add_argument('--no-hold', action='store_true',
                   help='integrate the plant from boot (default: frozen until the first '
                        'non-neutral motor output)')
    p.add_argument('--status-period', type=float, default=0.0,
                   help='print a status line every N s (0 = only at exit)')
    return p.parse_args(argv)


def main(argv=None) -> None:
    """Run the simulated flight controller until SIGINT / SIGTERM or ``--duration``."""
    args = parse_args(argv)
    connection = args.connection or (f'udpout:127.0.0.1:{args.port}' if args.port
                                     else 'udpout:127.0.0.1:14550')
    try:
        _check_number('--duration', args.duration if args.duration != math.inf else 1.0,
                      low=0.0, low_open=True)
        _check_number('--reboot-downtime', args.reboot_downtime, low=0.0)
        if args.reboot_at is not None:
            _check_number('--reboot-at', args.reboot_at, low=0.0)
        _check_number('--status-period', args.status_period, low=0.0)
        for name in ('x', 'y', 'yaw'):
            _check_number(f'--{name}', getattr(args, name))
        key = load_key(args.key_file) if args.key_file else None
        home = tuple(float(v) for v in args.home.split(','))
        if len(home) != 3:
            raise ValueError('--home must be LAT,LON,ALT')
        plant = build_plant(args.scenario, (args.x, args.y, args.yaw), args.domain, args.seed)
        fc = FakeFlightController(
            connection=connection, system=args.system, component=args.component,
            gcs_system=args.gcs_system, key=key, autopilot=args.autopilot,
            loop_rate=args.rate, override_timeout=args.override_timeout, plant=plant,
            home=home, prearm_delay=args.prearm_delay, boot_delay=args.boot_delay,
            max_message_rate=args.max_message_rate, slew_rate=args.slew_rate,
            pilot_steer_type=args.pilot_steer_type, rc_mode=args.rc_mode, armed=args.armed,
            mode=args.mode, hold_until_driven=not args.no_hold)
        fc.open_link()
    except Exception as exc:   # one clear line, no traceback
        print(f'fake_flight_controller: error: {" ".join(str(exc).split())}', file=sys.stderr)
        sys.exit(2)

    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
        fc._stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f'fake_flight_controller: system {args.system} ({args.autopilot}) on {connection}'
          f'{", signed" if key else ""}', flush=True)
    started = time.monotonic()
    fc.start()
    next_status = started + args.status_period if args.status_period > 0 else math.inf
    rebooted = False
    try:
        while not stop.is_set():
            now = time.monotonic()
            if now - started >= args.duration:
                break
            if args.reboot_at is not None and not rebooted and now - started >= args.reboot_at:
                fc.reboot(args.reboot_downtime)
                rebooted = True
            if now >= next_status:
                _print_status(fc)
                next_status += args.status_period
            stop.wait(0.1)
    finally:
        fc.stop()
        _print_status(fc)
    sys.stdout.flush()
    sys.exit(0)


def _print_status(fc: FakeFlightController) -> None:
    s = fc.summary()
    print(f"fake_flight_controller: {s['mode']} {'armed' if s['armed'] else 'disarmed'} "
          f"x={s['x']:.2f} y={s['y']:.2f} yaw={s['yaw']:.3f} u={s['u']:.2f} "
          f"inputs=({s['inputs'][0]:.3f}, {s['inputs'][1]:.3f}) received={s['received']} "
          f"rejected={s['rejected']} ignored={s['ignored']} "
          f"override_timeouts={s['override_timeouts']} reboots={s['reboots']}", flush=True)


if __name__ == '__main__':
    main()
