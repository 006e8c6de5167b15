"""
Skid-steer mixing: body wrench (F_u, T_r) <-> left/right wheel torques <-> normalised outputs.

The paper's formula (9) relates the surge force F_u and the yaw torque T_r to the wheel
torques tau_l, tau_r of the two drive motors (wheel radius r, axle length L):

    F_u = (tau_l + tau_r) / r
    T_r = (tau_r - tau_l) L / r          (this module, REP-103 FLU body, yaw CCW positive)

**[choice] Sign of T_r.** The extracted paper writes T_r = (tau_l - tau_r) L / r. A left wheel
pushing harder than the right one turns the robot clockwise seen from above, which is a
*negative* yaw rate in the project's FLU/ENU convention (REP-103, math.md section 1), whereas
the model r' = T_r / m3 needs positive T_r to raise r. The paper's literal sign is that of a
clockwise-positive (FRD/NED-style) yaw. Read in FLU, formula (9) becomes
T_r = (tau_r - tau_l) L / r; the magnitudes (and so the limits below) are the paper's. The sign
matters only where wheel torques meet hardware (the MAVLink bridge, a fake flight controller):
a wrong sign there turns the yaw loop into positive feedback.

The lever arm is the paper's L (not L/2): if the 0.5 m axle is the full wheel-to-wheel track,
the physical moment of the two wheel forces is (F_r - F_l) L/2 and the true torque authority
is half of ``max_torque``. The yaw loop needs little of it (5 rad/s^2 x 0.158 kg m^2 = 0.8 N m
against 12.5 N m), so the paper's form is kept, consistent with the model the paper simulates.

Actuator limits (``DriveLimits``): two DJI RoboMaster M2006 P36 geared motors (36:1) with
C610 speed controllers.

* Rated (continuous) output torque 1.0 N m per motor (DJI M2006 P36 specification): the
  default ``motor_torque``. Then max_thrust = 2 x 1.0 / 0.08 = 25 N and
  max_torque = 2 x 1.0 x 0.5 / 0.08 = 12.5 N m.
* Peak: the C610 limits the current to 10 A (C610 manual, "max allowable current
  (continuous)"), and the RoboMaster firmware tables give 0.18 N m/A at the output shaft, so
  about 1.8 N m per motor (``M2006_PEAK_TORQUE``; 45 N and 22.5 N m).
* No-load speed about 500 rpm at 24 V, i.e. about 4.2 m/s at the 8 cm wheel: not a limit at
  the paper's 2 m/s, so no speed limit is modelled.

On water the same wheels act as paddles: only part of the wheel force becomes thrust.
``efficiency`` (eta, in (0, 1]) scales every wheel force: max_thrust = 2 eta tau / r.
``water_drive_limits()`` uses eta = 0.6 (a paddle blade enters and leaves the water at an
angle, so part of its force is vertical, and the blades slip): 15 N and 7.5 N m.

Saturation is per wheel: each wheel force (F_u/2 -+ T_r/(2L)) is clipped to
+-eta tau_max / r on its own, so full thrust leaves no torque authority, as in real skid
steering, and the achievable (F_u, T_r) is returned. Every call returns finite values for
finite input and raises ``ValueError`` on non-finite input: no NaN ever leaves this module.
"""

from dataclasses import asdict, dataclass
from typing import Mapping, Tuple

from cdr_control.validation import finite_number as _finite
from cdr_control.validation import positive_number as _positive

#: Rated (continuous) output torque of a DJI M2006 P36 [N m] (DJI specification).
M2006_RATED_TORQUE = 1.0
#: Output torque constant of the M2006 P36 with a C610 [N m / A] (RoboMaster firmware tables).
M2006_TORQUE_CONSTANT = 0.18
#: C610 current limit [A] (C610 manual: max allowable current, continuous).
C610_MAX_CURRENT = 10.0
#: Peak output torque of the M2006 P36 on a C610 [N m]: 10 A x 0.18 N m/A.
M2006_PEAK_TORQUE = M2006_TORQUE_CONSTANT * C610_MAX_CURRENT
#: Wheel radius [m] and axle length [m] (paper, Table 1).
WHEEL_RADIUS = 0.08
AXLE_LENGTH = 0.5
#: Propulsive (force) efficiency of the wheel-paddles on water (our choice; see the docstring).
WATER_EFFICIENCY = 0.6


def wheel_torques(thrust: float, torque: float, wheel_radius: float = WHEEL_RADIUS,
                  axle_length: float = AXLE_LENGTH) -> Tuple[float, float]:
    """
    Wheel torques (tau_l, tau_r) [N m] for a body wrench (paper formula 9, FLU sign).

    tau_l = r (F_u - T_r / L) / 2,  tau_r = r (F_u + T_r / L) / 2. No limits applied (see
    ``DriveLimits.saturate``). ValueError on non-finite input or non-positive geometry.
    """
    f = _finite('thrust', thrust)
    t = _finite('torque', torque)
    r = _positive('wheel_radius', wheel_radius)
    length = _positive('axle_length', axle_length)
    half = 0.5 * r
    return half * (f - t / length), half * (f + t / length)


def body_wrench(tau_l: float, tau_r: float, wheel_radius: float = WHEEL_RADIUS,
                axle_length: float = AXLE_LENGTH) -> Tuple[float, float]:
    """
    Body wrench (F_u [N], T_r [N m]) from the wheel torques: the inverse of ``wheel_torques``.

    F_u = (tau_l + tau_r) / r,  T_r = (tau_r - tau_l) L / r.
    """
    tl = _finite('tau_l', tau_l)
    tr = _finite('tau_r', tau_r)
    r = _positive('wheel_radius', wheel_radius)
    length = _positive('axle_length', axle_length)
    return (tl + tr) / r, (tr - tl) * length / r


@dataclass(frozen=True)
class DriveLimits:
    """
    Actuator limits of the two-motor skid-steer drive.

    Attributes
    ----------
    motor_torque : float
        Torque limit of each motor at the wheel [N m] (default: M2006 P36 rated, 1.0).
    wheel_radius : float
        Wheel radius r [m] (0.08).
    axle_length : float
        Axle length L [m] (0.5), the lever arm of formula 9.
    efficiency : float
        Fraction of the wheel force that becomes thrust, in (0, 1] (1 on the ground,
        ``WATER_EFFICIENCY`` for the wheel-paddles on water).

    """

    motor_torque: float = M2006_RATED_TORQUE
    wheel_radius: float = WHEEL_RADIUS
    axle_length: float = AXLE_LENGTH
    efficiency: float = 1.0

    def __post_init__(self) -> None:
        for name in ('motor_torque', 'wheel_radius', 'axle_length', 'efficiency'):
            value = getattr(self, name)
            if isinstance(value, bool):
                raise ValueError(f'{name} must be a number > 0, got {value!r}')
            object.__setattr__(self, name, _positive(name, value))
        if self.efficiency > 1.0:
            raise ValueError(f'efficiency must be in (0, 1], got {self.efficiency!r}')

    # -- derived limits ------------------------------------------------------------------
    @property
    def wheel_force(self) -> float:
        """Largest thrust one wheel can give [N]: eta tau_max / r."""
        return self.efficiency * self.motor_torque / self.wheel_radius

    @property
    def max_thrust(self) -> float:
        """Largest surge force F_u [N] (zero torque): 2 eta tau_max / r."""
        return 2.0 * self.wheel_force

    @property
    def max_torque(self) -> float:
        """Largest yaw torque T_r [N m] (zero thrust): 2 eta tau_max L / r."""
        return 2.0 * self.wheel_force * self.axle_length

    # -- per-wheel saturation ---------------------------------------------------------------
    def saturate_flag(self, thrust: float, torque: float) -> Tuple[float, float, bool]:
        """Return (F_u, T_r, clipped): the achievable wrench and whether a wheel was clipped."""
        f = _finite('thrust', thrust)
        t = _finite('torque', torque)
        limit = self.wheel_force
        half_f = 0.5 * f
        half_t = 0.5 * t / self.axle_length
        left = half_f - half_t
        right = half_f + half_t
        clipped = False
        if left > limit:
            left, clipped = limit, True
        elif left < -limit:
            left, clipped = -limit, True
        if right > limit:
            right, clipped = limit, True
        elif right < -limit:
            right, clipped = -limit, True
        if not clipped:
            return f, t, False
        return left + right, (right - left) * self.axle_length, True

    def saturate(self, thrust: float, torque: float) -> Tuple[float, float]:
        """
        Clip a wrench per wheel and return the achievable (F_u, T_r).

        Each wheel's share F_u/2 -+ T_r/(2L) is clipped to +-``wheel_force`` on its own, so
        full thrust leaves no torque authority. ValueError on non-finite input.
        """
        f, t, _ = self.saturate_flag(thrust, torque)
        return f, t

    def is_feasible(self, thrust: float, torque: float) -> bool:
        """Return True when the wrench is reachable without clipping."""
        return not self.saturate_flag(thrust, torque)[2]

    def wheel_torques(self, thrust: float, torque: float) -> Tuple[float, float]:
        """Motor torques (tau_l, tau_r) [N m] after saturation (efficiency included)."""
        f, t = self.saturate(thrust, torque)
        scale = 0.5 * self.wheel_radius / self.efficiency
        t_over_l = t / self.axle_length
        return scale * (f - t_over_l), scale * (f + t_over_l)

    def normalised_wheels(self, thrust: float, torque: float) -> Tuple[float, float]:
        """
        Wheel commands (left, right) in [-1, 1]: motor torque over ``motor_torque``.

        The wrench is saturated per wheel first, so the outputs never leave [-1, 1].
        ValueError on non-finite input.
        """
        tau_l, tau_r = self.wheel_torques(thrust, torque)
        m = self.motor_torque
        return max(-1.0, min(1.0, tau_l / m)), max(-1.0, min(1.0, tau_r / m))

    def wrench_from_normalised(self, left: float, right: float) -> Tuple[float, float]:
        """
        Body wrench (F_u, T_r) produced by normalised wheel commands (clipped to [-1, 1]).

        The inverse of ``normalised_wheels`` for achievable wrenches; what a flight
        controller's skid-steer outputs do to the plant.
        """
        lc = max(-1.0, min(1.0, _finite('left', left)))
        rc = max(-1.0, min(1.0, _finite('right', right)))
        w = self.wheel_force
        return (lc + rc) * w, (rc - lc) * w * self.axle_length

    # -- configuration ----------------------------------------------------------------------
    def to_mapping(self) -> dict:
        """Flat mapping of the fields (for a params file)."""
        return asdict(self)

    @classmethod
    def from_mapping(cls, mapping: Mapping, base: 'DriveLimits' = None) -> 'DriveLimits':
        """
        Build from a flat mapping (keys: the field names); missing keys come from ``base``.

        ValueError naming the key for unknown keys or invalid values.
        """
        fields = cls.__dataclass_fields__
        values = asdict(base if base is not None else cls())
        for key, value in dict(mapping).items():
            if key not in fields:
                raise ValueError(f'unknown drive limit key {key!r} (known: {sorted(fields)})')
            values[key] = value
        return cls(**values)


def ground_drive_limits(motor_torque: float = M2006_RATED_TORQUE) -> DriveLimits:
    """Drive limits on the ground: wheels, efficiency 1 (25 N, 12.5 N m at the rated torque)."""
    return DriveLimits(motor_torque=motor_torque)


def water_drive_limits(motor_torque: float = M2006_RATED_TORQUE,
                       efficiency: float = WATER_EFFICIENCY) -> DriveLimits:
    """Drive limits on water: wheel-paddles with efficiency 0.6 (15 N, 7.5 N m)."""
    return DriveLimits(motor_torque=motor_torque, efficiency=efficiency)


_DEFAULT_LIMITS = DriveLimits()


def normalised_wheels(thrust: float, torque: float,
                      limits: DriveLimits = _DEFAULT_LIMITS) -> Tuple[float, float]:
    """Wheel commands (left, right) in [-1, 1] for a wrench (``DriveLimits.normalised_wheels``)."""
    return limits.normalised_wheels(thrust, torque)


def saturate(thrust: float, torque: float,
             limits: DriveLimits = _DEFAULT_LIMITS) -> Tuple[float, float]:
    """Achievable (F_u, T_r) after per-wheel clipping (``DriveLimits.saturate``)."""
    return limits.saturate(thrust, torque)
