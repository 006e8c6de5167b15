"""
Telemetry in: MAVLink (NED world, FRD body) -> REP-103 odometry and IMU (ENU world, FLU body).

This is the one place where the bridge converts frames; every conversion goes through
:mod:`cdr_control.geometry`:

- attitude: ATTITUDE gives roll, pitch, yaw of FRD in NED; ``rpy_ned_frd_to_enu_flu`` gives
  the FLU-in-ENU angles (roll kept, pitch negated, yaw = pi/2 - heading);
- body rates: (p, q, r) FRD -> (p, -q, -r) FLU (``frd_to_flu``): a counter-clockwise turn seen
  from above is a negative MAVLink yawspeed and a positive ``angular.z``;
- position and velocity: NED -> ENU (``ned_to_enu``), LOCAL_POSITION_NED directly (origin: the
  autopilot's EKF origin), GLOBAL_POSITION_INT on a local tangent plane around the first fix
  received (equirectangular, metres; good to millimetres over a few kilometres);
- body velocity: the ENU velocity rotated into FLU with the full attitude, so
  ``twist.linear.x`` is the surge u and ``linear.y`` the sway v of the paper;
- accelerations: SCALED_IMU (ArduPilot, mG) or HIGHRES_IMU (PX4, m/s^2), FRD -> FLU; at rest
  the accelerometer reads +9.81 m/s^2 on z up (REP-145).

:class:`TelemetryState` keeps the latest of each message and emits an :class:`Odometry` on
every ATTITUDE once a position no older than ``position_timeout`` is known (so the odometry
rate is the ATTITUDE rate), and an :class:`ImuSample` on every ATTITUDE.
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

from cdr_control.geometry import (frd_to_flu, ned_to_enu, rpy_ned_frd_to_enu_flu,
                                  rpy_to_quaternion, ssa)

EARTH_RADIUS = 6378137.0   # WGS-84 equatorial radius [m]
GRAVITY = 9.80665          # standard gravity [m/s^2]
POSITION_SOURCES = ('auto', 'local', 'global')

Vector = Tuple[float, float, float]
Quaternion = Tuple[float, float, float, float]


@dataclass(frozen=True)
class Attitude:
    """
    Attitude of base_link (FLU) in the world (ENU).

    Attributes
    ----------
    roll, pitch, yaw : float
        ZYX angles [rad]; yaw counter-clockwise from east, in [-pi, pi).
    quaternion : tuple of float
        (x, y, z, w).
    angular_velocity : tuple of float
        Body rates (p, q, r) in FLU [rad/s].

    """

    roll: float
    pitch: float
    yaw: float
    quaternion: Quaternion
    angular_velocity: Vector


@dataclass(frozen=True)
class Odometry:
    """
    Pose of base_link in odom (ENU) and twist in base_link (FLU), REP-103 / REP-105.

    Attributes
    ----------
    position : tuple of float
        (x east, y north, z up) [m].
    attitude : Attitude
        Orientation and body rates.
    linear_velocity : tuple of float
        (u, v, w) in FLU [m/s].
    source : str
        ``local`` or ``global`` (where the position came from).
    time_boot_ms : int
        The autopilot's time stamp of the ATTITUDE message.

    """

    position: Vector
    attitude: Attitude
    linear_velocity: Vector
    source: str
    time_boot_ms: int

    @property
    def yaw(self) -> float:
        """Return the heading angle, counter-clockwise from east [rad]."""
        return self.attitude.yaw


@dataclass(frozen=True)
class ImuSample:
    """
    One IMU sample in FLU.

    Attributes
    ----------
    attitude : Attitude
        Orientation and angular velocity.
    linear_acceleration : tuple of float or None
        Specific force (x, y, z) FLU [m/s^2]; None when no IMU message is streamed.

    """

    attitude: Attitude
    linear_acceleration: Optional[Vector]


@dataclass(frozen=True)
class Battery:
    """
    Battery state from SYS_STATUS (NaN where the autopilot does not know).

    Attributes
    ----------
    voltage : float
        [V].
    current : float
        [A].
    remaining : float
        Fraction in [0, 1].

    """

    voltage: float
    current: float
    remaining: float


def attitude_from_mavlink(roll: float, pitch: float, yaw: float, rollspeed: float,
                          pitchspeed: float, yawspeed: float) -> Attitude:
    """
    Convert an ATTITUDE (FRD in NED) to the FLU-in-ENU :class:`Attitude`.

    Parameters
    ----------
    roll, pitch, yaw : float
        MAVLink ATTITUDE angles [rad] (yaw: heading, clockwise from north).
    rollspeed, pitchspeed, yawspeed : float
        FRD body rates [rad/s].

    Returns
    -------
    Attitude
        The converted attitude.

    Raises
    ------
    ValueError
        If a value is not finite.

    """
    values = (roll, pitch, yaw, rollspeed, pitchspeed, yawspeed)
    if not all(math.isfinite(v) for v in values):
        raise ValueError('ATTITUDE with a non-finite value')
    r, p, y = rpy_ned_frd_to_enu_flu(float(roll), float(pitch), float(yaw))
    y = ssa(y)
    q = rpy_to_quaternion(r, p, y)
    rates = frd_to_flu(float(rollspeed), float(pitchspeed), float(yawspeed))
    return Attitude(roll=r, pitch=p, yaw=y, quaternion=q, angular_velocity=rates)


def world_to_body(vector: Vector, roll: float, pitch: float, yaw: float) -> Vector:
    """
    Rotate a world (ENU) vector into the body (FLU) frame: R(roll, pitch, yaw)^T v.

    Parameters
    ----------
    vector : tuple of float
        (x, y, z) in the world frame.
    roll, pitch, yaw : float
        ZYX angles of the body in the world [rad].

    Returns
    -------
    tuple of float
        The vector in body axes.

    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    x, y, z = vector
    # Rows of R^T = columns of R = Rz(yaw) Ry(pitch) Rx(roll).
    bx = cy * cp * x + sy * cp * y - sp * z
    by = (cy * sp * sr - sy * cr) * x + (sy * sp * sr + cy * cr) * y + cp * sr * z
    bz = (cy * sp * cr + sy * sr) * x + (sy * sp * cr - cy * sr) * y + cp * cr * z
    return (bx, by, bz)


def local_position_enu(x: float, y: float, z: float, vx: float, vy: float,
                       vz: float) -> Tuple[Vector, Vector]:
    """
    Convert LOCAL_POSITION_NED to ENU position and world velocity.

    Parameters
    ----------
    x, y, z : float
        North, east, down [m].
    vx, vy, vz : float
        Velocity north, east, down [m/s].

    Returns
    -------
    tuple
        ((east, north, up), (v_east, v_north, v_up)).

    """
    return ned_to_enu(x, y, z), ned_to_enu(vx, vy, vz)


def geodetic_to_enu(lat: float, lon: float, alt: float, lat0: float, lon0: float,
                    alt0: float) -> Vector:
    """
    Return the ENU offset [m] of (lat, lon, alt) from (lat0, lon0, alt0) (degrees, metres).

    Equirectangular projection on a sphere of radius ``EARTH_RADIUS`` (local tangent plane).

    Parameters
    ----------
    lat, lon, alt : float
        Point [deg, deg, m].
    lat0, lon0, alt0 : float
        Origin [deg, deg, m].

    Returns
    -------
    tuple of float
        (east, north, up) [m].

    """
    dlat = math.radians(lat - lat0)
    dlon = math.radians(((lon - lon0) + 180.0) % 360.0 - 180.0)
    north = dlat * EARTH_RADIUS
    east = dlon * EARTH_RADIUS * math.cos(math.radians(lat0))
    return (east, north, alt - alt0)


def enu_to_geodetic(east: float, north: float, up: float, lat0: float, lon0: float,
                    alt0: float) -> Tuple[float, float, float]:
    """
    Return (lat, lon, alt) of an ENU offset from an origin (the inverse of geodetic_to_enu).

    Parameters
    ----------
    east, north, up : float
        Offset [m].
    lat0, lon0, alt0 : float
        Origin [deg, deg, m].

    Returns
    -------
    tuple of float
        Latitude [deg], longitude [deg], altitude [m].

    """
    lat = lat0 + math.degrees(north / EARTH_RADIUS)
    lon = lon0 + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + up


def imu_acceleration_flu(xacc: float, yacc: float, zacc: float, scale: float) -> Vector:
    """
    Convert an FRD accelerometer reading to FLU [m/s^2].

    Parameters
    ----------
    xacc, yacc, zacc : float
        Reading in FRD.
    scale : float
        Metres per second squared per unit (``GRAVITY / 1000`` for mG, 1 for m/s^2).

    Returns
    -------
    tuple of float
        Specific force in FLU.

    """
    return frd_to_flu(xacc * scale, yacc * scale, zacc * scale)


class TelemetryState:
    """
    Latest telemetry of the target system, turned into odometry and IMU samples.

    Parameters
    ----------
    position_source : str
        ``auto`` (LOCAL_POSITION_NED while it is fresh, else GLOBAL_POSITION_INT), ``local``
        or ``global``.
    position_timeout : float
        A position older than this [s] is not used for odometry.

    """

    def __init__(self, position_source: str = 'auto', position_timeout: float = 1.0) -> None:
        if position_source not in POSITION_SOURCES:
            raise ValueError(f'position_source must be one of {"|".join(POSITION_SOURCES)}')
        self.position_source = position_source
        self.position_timeout = float(position_timeout)
        self.attitude: Optional[Attitude] = None
        self.local: Optional[Tuple[Vector, Vector, float]] = None
        self.global_: Optional[Tuple[Vector, Vector, float]] = None
        self.origin: Optional[Tuple[float, float, float]] = None
        self.acceleration: Optional[Tuple[Vector, float]] = None
        self.battery: Optional[Battery] = None
        self.heading_deg: float = math.nan
        self.rejected = 0

    def reset(self) -> None:
        """Forget the latest messages (after a link loss); the global origin is kept."""
        self.attitude = None
        self.local = None
        self.global_ = None
        self.acceleration = None

    # -- messages ---------------------------------------------------------------------------
    def on_attitude(self, msg, now: float) -> Tuple[Optional[Odometry], Optional[ImuSample]]:
        """
        Take an ATTITUDE; return the odometry (or None, no position yet) and an IMU sample.

        Parameters
        ----------
        msg : pymavlink ATTITUDE message
            Fields roll, pitch, yaw, rollspeed, pitchspeed, yawspeed, time_boot_ms.
        now : float
            Receive time [s, monotonic].

        Returns
        -------
        tuple
            (Odometry or None, ImuSample or None); both None for a non-finite message.

        """
        try:
            att = attitude_from_mavlink(msg.roll, msg.pitch, msg.yaw, msg.rollspeed,
                                        msg.pitchspeed, msg.yawspeed)
        except ValueError:
            self.rejected += 1
            return None, None
        self.attitude = att
        accel = None
        if self.acceleration is not None and now - self.acceleration[1] <= 1.0:
            accel = self.acceleration[0]
        imu = ImuSample(attitude=att, linear_acceleration=accel)
        return self._odometry(now, int(msg.time_boot_ms)), imu

    def on_local_position(self, msg, now: float) -> None:
        """Take a LOCAL_POSITION_NED (x, y, z, vx, vy, vz in NED)."""
        values = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        if not all(math.isfinite(v) for v in values):
            self.rejected += 1
            return
        pos, vel = local_position_enu(*values)
        self.local = (pos, vel, now)

    def on_global_position(self, msg, now: float) -> None:
        """Take a GLOBAL_POSITION_INT (degE7, mm, cm/s NED, cdeg heading)."""
        if msg.lat == 0 and msg.lon == 0:
            return  # no fix yet
        lat = msg.lat * 1e-7
        lon = msg.lon * 1e-7
        alt = msg.alt * 1e-3
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            self.rejected += 1
            return
        if self.origin is None:
            self.origin = (lat, lon, alt)
        pos = geodetic_to_enu(lat, lon, alt, *self.origin)
        vel = ned_to_enu(msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)
        self.global_ = (pos, vel, now)
        self.heading_deg = math.nan if msg.hdg == 65535 else msg.hdg * 0.01

    def on_scaled_imu(self, msg, now: float) -> None:
        """Take a SCALED_IMU / SCALED_IMU2 / RAW_IMU of ArduPilot (accelerations in mG)."""
        self.acceleration = (imu_acceleration_flu(msg.xacc, msg.yacc, msg.zacc,
                                                  GRAVITY / 1000.0), now)

    def on_highres_imu(self, msg, now: float) -> None:
        """Take a HIGHRES_IMU (accelerations in m/s^2)."""
        values = (msg.xacc, msg.yacc, msg.zacc)
        if not all(math.isfinite(v) for v in values):
            self.rejected += 1
            return
        self.acceleration = (imu_acceleration_flu(*values, 1.0), now)

    def on_sys_status(self, msg) -> None:
        """Take a SYS_STATUS (battery voltage mV, current cA, remaining %)."""
        voltage = math.nan if msg.voltage_battery == 65535 else msg.voltage_battery * 1e-3
        current = math.nan if msg.current_battery == -1 else msg.current_battery * 1e-2
        remaining = math.nan if msg.battery_remaining < 0 else msg.battery_remaining * 1e-2
        self.battery = Battery(voltage=voltage, current=current, remaining=remaining)

    # -- output -----------------------------------------------------------------------------
    def position(self, now: float) -> Optional[Tuple[Vector, Vector, str]]:
        """Return the (position, world velocity, source) to use at ``now``, or None."""
        fresh_local = self.local is not None and now - self.local[2] <= self.position_timeout
        fresh_global = (self.global_ is not None
                        and now - self.global_[2] <= self.position_timeout)
        if self.position_source in ('auto', 'local') and fresh_local:
            return self.local[0], self.local[1], 'local'
        if self.position_source in ('auto', 'global') and fresh_global:
            return self.global_[0], self.global_[1], 'global'
        return None

    def _odometry(self, now: float, time_boot_ms: int) -> Optional[Odometry]:
        att = self.attitude
        pos = self.position(now)
        if att is None or pos is None:
            return None
        position, velocity, source = pos
        body = world_to_body(velocity, att.roll, att.pitch, att.yaw)
        return Odometry(position=position, attitude=att, linear_velocity=body, source=source,
                        time_boot_ms=time_boot_ms)
