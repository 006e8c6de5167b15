"""
Angles, yaw <-> quaternion, and the ENU/NED, FLU/FRD conversions.

REP-103 everywhere inside the stack: world ENU (x east, y north, z up), body FLU (x forward,
y left, z up), yaw counter-clockwise from east. NED/FRD appear only at the MAVLink boundary,
and every conversion between the two lives here.
"""

import math
from typing import Tuple

TWO_PI = 2.0 * math.pi


def ssa(angle: float) -> float:
    """
    Smallest signed angle: wrap an angle to [-pi, pi).

    Same contract as Fossen's MSS ``ssa()``: ``ssa(pi) == -pi``.

    Parameters
    ----------
    angle : float
        Angle in radians (any finite value).

    Returns
    -------
    float
        The equivalent angle in [-pi, pi). A non-finite input is returned unchanged.

    """
    if -math.pi <= angle < math.pi:
        # Already in range: returned exactly (the formula below would round values just
        # under pi, e.g. pi - 4e-16, to -pi, so ssa would not be idempotent).
        return angle
    if not math.isfinite(angle):
        return angle
    wrapped = (angle + math.pi) % TWO_PI - math.pi
    # Floating point can give exactly +pi for inputs just below -pi.
    return -math.pi if wrapped >= math.pi else wrapped


def unwrap(previous: float, angle: float) -> float:
    """Return ``angle`` shifted by a multiple of 2 pi to lie within pi of ``previous``."""
    return previous + ssa(angle - previous)


def yaw_to_quaternion(yaw: float) -> Tuple[float, float, float, float]:
    """Return the quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    half = 0.5 * yaw
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """
    Return the yaw (rotation about +z, ZYX convention) of a quaternion.

    Raises
    ------
    ValueError
        If a component is not finite or the quaternion has (near) zero norm.

    """
    norm2 = x * x + y * y + z * z + w * w
    if not math.isfinite(norm2) or norm2 < 1e-12:
        raise ValueError(f'invalid quaternion ({x}, {y}, {z}, {w})')
    # atan2 of the unnormalised form is exact for any non-zero scale.
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_to_rpy(x: float, y: float, z: float, w: float) -> Tuple[float, float, float]:
    """Return (roll, pitch, yaw) of a quaternion (ZYX convention), normalising it first."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-6:
        raise ValueError(f'invalid quaternion ({x}, {y}, {z}, {w})')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def rpy_to_quaternion(roll: float, pitch: float, yaw: float) -> Tuple[float, float, float, float]:
    """Return the quaternion (x, y, z, w) of roll, pitch, yaw (ZYX convention)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def enu_to_ned(x: float, y: float, z: float) -> Tuple[float, float, float]:
    """Convert a world vector from ENU to NED: (x, y, z) -> (y, x, -z)."""
    return (y, x, -z)


def ned_to_enu(north: float, east: float, down: float) -> Tuple[float, float, float]:
    """Convert a world vector from NED to ENU: (n, e, d) -> (e, n, -d)."""
    return (east, north, -down)


def flu_to_frd(x: float, y: float, z: float) -> Tuple[float, float, float]:
    """Convert a body vector from FLU to FRD: (x, y, z) -> (x, -y, -z)."""
    return (x, -y, -z)


def frd_to_flu(x: float, y: float, z: float) -> Tuple[float, float, float]:
    """Convert a body vector from FRD to FLU: (x, y, z) -> (x, -y, -z)."""
    return (x, -y, -z)


def yaw_enu_to_ned(yaw_enu: float) -> float:
    """Convert a yaw (CCW from east) to a heading (CW from north), wrapped to [-pi, pi)."""
    return ssa(0.5 * math.pi - yaw_enu)


def yaw_ned_to_enu(heading_ned: float) -> float:
    """Convert a heading (CW from north) to a yaw (CCW from east), wrapped to [-pi, pi)."""
    return ssa(0.5 * math.pi - heading_ned)


def rpy_ned_frd_to_enu_flu(roll: float, pitch: float,
                           yaw: float) -> Tuple[float, float, float]:
    """
    Convert an attitude of FRD in NED (as MAVLink ATTITUDE gives it) to FLU in ENU.

    Roll keeps its sign (rotation about the forward axis), pitch changes sign (the lateral
    axis flips), and the yaw becomes ``pi/2 - yaw``.
    """
    return (roll, -pitch, yaw_ned_to_enu(yaw))
