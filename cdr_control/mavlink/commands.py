"""
Commands out: (F_u, T_r) -> normalised actuator outputs -> MAVLink fields, and the fail-safe.

Signs (REP-103 inside, the autopilot's convention on the wire):

- F_u > 0 drives forward: throttle > 0.
- T_r > 0 turns left (counter-clockwise seen from above, FLU). ArduPilot's steering input
  and PX4's roll / yaw stick are positive to the **right**, so steering = -T_r / max_torque.

Normalisation and saturation go through :class:`cdr_control.mixing.DriveLimits`, built so that
its limits are exactly ``max_thrust`` and ``max_torque`` (motor torque ``max_thrust r / 2``,
lever arm ``max_torque / max_thrust``). The normalised wheel commands are then

    left  = F_u / max_thrust - T_r / max_torque
    right = F_u / max_thrust + T_r / max_torque

each clipped to [-1, 1] on its own (per-wheel saturation, as the plant model does), and the
throttle / steering pair the autopilot mixes itself (ArduPilot skid steering:
motor_left = throttle + steering, motor_right = throttle - steering) is

    throttle = (left + right) / 2,   steering = (left - right) / 2.

So the autopilot's own mixer reproduces the saturated wheel commands exactly, and the wheel
radius and axle length cancel out of the normalised outputs (only the two limits matter).
With ``saturation='axis'`` each of throttle and steering is clipped on its own instead and
the autopilot's mixer resolves the rest (ArduPilot MOT_STR_THR_MIX).

Encodings:

- MANUAL_CONTROL, ArduPilot Rover: y = steering, z = throttle, both -1000..1000 onto the RC
  input's min..max (x, r unused: 0).
- MANUAL_CONTROL, PX4: y (roll stick) = steering, r (yaw stick) = steering as well (PX4's rover
  modules read one or the other depending on version and type), z = throttle in 0..1000 with
  500 neutral (PX4 maps z to [-1, 1] as z / 500 - 1).
- RC_CHANNELS_OVERRIDE: PWM ``trim + v (max - trim)`` for v >= 0, ``trim + v (trim - min)``
  below; channels not driven are 65535 (ignore) for 1-8 and 0 (ignore) for 9-18.

:class:`CommandGate` is the fail-safe: the latest F_u and T_r with their arrival times; the
output is neutral (and the state says why) when either is missing, older than
``command_timeout`` or was non-finite. A non-finite value is never stored.
"""

from dataclasses import dataclass, field, replace
import math
import threading
from typing import List, Tuple

from cdr_control.mixing import DriveLimits

AUTOPILOTS = ('ardupilot', 'px4')
OUTPUT_MODES = ('manual_control', 'rc_override')
MIXING_MODES = ('none', 'skid')
SATURATION_MODES = ('per_wheel', 'axis')

#: RC_CHANNELS_OVERRIDE "ignore this channel" for channels 1-8 and 9-18.
RC_IGNORE_LOW = 65535
RC_IGNORE_HIGH = 0
RC_CHANNELS = 18


def _clip(value: float, low: float = -1.0, high: float = 1.0) -> float:
    return low if value < low else high if value > high else value


@dataclass(frozen=True)
class OutputConfig:
    """
    How commands are scaled and encoded for the autopilot.

    Attributes
    ----------
    autopilot : str
        ``ardupilot`` or ``px4`` (MANUAL_CONTROL throttle range and axes).
    output_mode : str
        ``manual_control`` (default) or ``rc_override``.
    mixing : str
        ``none``: send throttle and steering (the autopilot mixes); ``skid``: send the left and
        right wheel commands on two RC channels (needs ``rc_override``).
    saturation : str
        ``per_wheel`` (default) or ``axis``.
    max_thrust : float
        F_u giving full throttle [N] (the drive's limit: ``DriveLimits.max_thrust``).
    max_torque : float
        T_r giving full steering [N m] (``DriveLimits.max_torque``).
    reverse_throttle, reverse_steering : bool
        Flip a sign after the REP-103 -> autopilot conversion (wiring).
    throttle_channel, steering_channel, left_channel, right_channel : int
        RC channels (1-18) for ``rc_override``.
    pwm_min, pwm_trim, pwm_max : int
        PWM range of those channels [us].

    """

    autopilot: str = 'ardupilot'
    output_mode: str = 'manual_control'
    mixing: str = 'none'
    saturation: str = 'per_wheel'
    max_thrust: float = 25.0
    max_torque: float = 12.5
    reverse_throttle: bool = False
    reverse_steering: bool = False
    throttle_channel: int = 3
    steering_channel: int = 1
    left_channel: int = 1
    right_channel: int = 3
    pwm_min: int = 1100
    pwm_trim: int = 1500
    pwm_max: int = 1900
    limits: DriveLimits = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        problems = self.problems()
        if problems:
            raise ValueError('; '.join(problems))
        # DriveLimits with exactly these two limits (see the module docstring).
        radius = 0.08
        object.__setattr__(self, 'limits', DriveLimits(
            motor_torque=0.5 * self.max_thrust * radius, wheel_radius=radius,
            axle_length=self.max_torque / self.max_thrust))

    def problems(self) -> List[str]:
        """Return the rules this configuration breaks (empty when valid)."""
        out = []
        if self.autopilot not in AUTOPILOTS:
            out.append(f'autopilot must be one of {"|".join(AUTOPILOTS)}')
        if self.output_mode not in OUTPUT_MODES:
            out.append(f'output_mode must be one of {"|".join(OUTPUT_MODES)}')
        if self.mixing not in MIXING_MODES:
            out.append(f'mixing must be one of {"|".join(MIXING_MODES)}')
        if self.saturation not in SATURATION_MODES:
            out.append(f'saturation must be one of {"|".join(SATURATION_MODES)}')
        if self.mixing == 'skid' and self.output_mode != 'rc_override':
            out.append("mixing 'skid' needs output_mode 'rc_override' (MANUAL_CONTROL has "
                       'no left/right axes)')
        for name in ('max_thrust', 'max_torque'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                out.append(f'{name} must be > 0')
        if not 800 <= self.pwm_min < self.pwm_trim < self.pwm_max <= 2200:
            out.append('PWM range must satisfy 800 <= pwm_min < pwm_trim < pwm_max <= 2200')
        if self.output_mode == 'rc_override':
            used = ((self.left_channel, self.right_channel) if self.mixing == 'skid'
                    else (self.throttle_channel, self.steering_channel))
            names = ('left_channel', 'right_channel') if self.mixing == 'skid' else (
                'throttle_channel', 'steering_channel')
            for name, ch in zip(names, used):
                if not 1 <= ch <= RC_CHANNELS:
                    out.append(f'{name} must be in [1, {RC_CHANNELS}]')
            if used[0] == used[1]:
                out.append(f'{names[0]} and {names[1]} must differ')
        return out

    def with_changes(self, **changes) -> 'OutputConfig':
        """Return a copy with some fields changed (ValueError when the result is invalid)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class Actuation:
    """
    One command in the autopilot's terms, every value in [-1, 1].

    Attributes
    ----------
    throttle : float
        Forward positive.
    steering : float
        Right turn positive (ArduPilot / PX4 convention).
    left, right : float
        Normalised wheel commands (forward positive).
    saturated : bool
        Whether the requested wrench was clipped.

    """

    throttle: float = 0.0
    steering: float = 0.0
    left: float = 0.0
    right: float = 0.0
    saturated: bool = False


NEUTRAL = Actuation()


def actuation(thrust: float, torque: float, config: OutputConfig) -> Actuation:
    """
    Map a body wrench (F_u [N], T_r [N m], FLU) to normalised autopilot outputs.

    Parameters
    ----------
    thrust : float
        Surge force F_u.
    torque : float
        Yaw torque T_r, positive turning left.
    config : OutputConfig
        Limits, saturation and sign options.

    Returns
    -------
    Actuation
        Outputs in [-1, 1]; :data:`NEUTRAL` when an input is not finite (never NaN out).

    """
    try:
        f = float(thrust)
        t = float(torque)
    except (TypeError, ValueError):
        return NEUTRAL
    if not (math.isfinite(f) and math.isfinite(t)):
        return NEUTRAL
    if config.saturation == 'per_wheel':
        left, right = config.limits.normalised_wheels(f, t)
        saturated = config.limits.saturate_flag(f, t)[2]
        throttle = 0.5 * (left + right)
        steering = 0.5 * (left - right)
    else:
        thr = f / config.max_thrust
        ccw = t / config.max_torque
        saturated = abs(thr) > 1.0 or abs(ccw) > 1.0
        throttle = _clip(thr)
        steering = -_clip(ccw)
        left = _clip(throttle + steering)
        right = _clip(throttle - steering)
    if config.reverse_throttle:
        throttle = -throttle
    if config.reverse_steering:
        steering = -steering
    return Actuation(throttle=_clip(throttle), steering=_clip(steering), left=_clip(left),
                     right=_clip(right), saturated=saturated)


def manual_control_axes(act: Actuation, autopilot: str = 'ardupilot') -> Tuple[int, int, int,
                                                                               int]:
    """
    Return the MANUAL_CONTROL axes (x, y, z, r) for an actuation.

    Parameters
    ----------
    act : Actuation
        Normalised outputs.
    autopilot : str
        ``ardupilot`` (z in -1000..1000) or ``px4`` (z in 0..1000, 500 neutral; r = y).

    Returns
    -------
    tuple of int
        x, y, z, r as int16 values.

    """
    steering = int(round(1000.0 * _clip(act.steering)))
    throttle = _clip(act.throttle)
    if autopilot == 'px4':
        return 0, steering, int(round(500.0 + 500.0 * throttle)), steering
    return 0, steering, int(round(1000.0 * throttle)), 0


def pwm(value: float, pwm_min: int, pwm_trim: int, pwm_max: int) -> int:
    """
    Return the PWM [us] for a normalised value in [-1, 1] (clipped), trim at 0.

    Parameters
    ----------
    value : float
        Normalised output; a non-finite value gives the trim.
    pwm_min, pwm_trim, pwm_max : int
        The channel's range.

    Returns
    -------
    int
        Pulse width in microseconds, within [pwm_min, pwm_max].

    """
    if not math.isfinite(value):
        return int(pwm_trim)
    v = _clip(value)
    span = (pwm_max - pwm_trim) if v >= 0.0 else (pwm_trim - pwm_min)
    return int(max(pwm_min, min(pwm_max, round(pwm_trim + v * span))))


def rc_override_channels(act: Actuation, config: OutputConfig) -> List[int]:
    """
    Return the 18 RC_CHANNELS_OVERRIDE values (chan1_raw .. chan18_raw) for an actuation.

    Parameters
    ----------
    act : Actuation
        Normalised outputs.
    config : OutputConfig
        Channel map, PWM range and mixing.

    Returns
    -------
    list of int
        Driven channels carry a PWM, the others "ignore" (65535 for 1-8, 0 for 9-18).

    """
    values = [RC_IGNORE_LOW] * 8 + [RC_IGNORE_HIGH] * (RC_CHANNELS - 8)
    if config.mixing == 'skid':
        pairs = ((config.left_channel, act.left), (config.right_channel, act.right))
    else:
        pairs = ((config.throttle_channel, act.throttle),
                 (config.steering_channel, act.steering))
    for channel, value in pairs:
        values[channel - 1] = pwm(value, config.pwm_min, config.pwm_trim, config.pwm_max)
    return values


def decode_manual_control(x: int, y: int, z: int, r: int,
                          autopilot: str = 'ardupilot') -> Tuple[float, float]:
    """
    Return (throttle, steering) in [-1, 1] as an autopilot reads MANUAL_CONTROL.

    The inverse of :func:`manual_control_axes` (used by the simulated flight controller).

    Parameters
    ----------
    x, y, z, r : int
        The axes; INT16_MAX (32767) marks an axis as unused (read as neutral).
    autopilot : str
        ``ardupilot`` or ``px4``.

    Returns
    -------
    tuple of float
        Throttle (forward positive) and steering (right positive).

    """
    unused = 32767
    steering = 0.0 if y == unused else _clip(y / 1000.0)
    if z == unused:
        throttle = 0.0
    elif autopilot == 'px4':
        throttle = _clip(z / 500.0 - 1.0)
    else:
        throttle = _clip(z / 1000.0)
    return throttle, steering


def pwm_to_normalised(value: int, pwm_min: int, pwm_trim: int, pwm_max: int) -> float:
    """
    Return the normalised value in [-1, 1] of a PWM (the inverse of :func:`pwm`).

    Parameters
    ----------
    value : int
        Pulse width [us].
    pwm_min, pwm_trim, pwm_max : int
        The channel's range.

    Returns
    -------
    float
        Normalised value, clipped.

    """
    if value >= pwm_trim:
        return _clip((value - pwm_trim) / float(pwm_max - pwm_trim))
    return _clip((value - pwm_trim) / float(pwm_trim - pwm_min))


# --------------------------------------------------------------------------------------------
# Fail-safe gate

#: Gate states, in the order of severity.
GATE_OK = 'ok'
GATE_WAITING = 'waiting'        # no command received yet (idle): neutral, WARN
GATE_STALE = 'stale'            # a command older than command_timeout: neutral, ERROR
GATE_NON_FINITE = 'non_finite'  # the latest value of a command was NaN / inf: neutral, ERROR


@dataclass(frozen=True)
class GateOutput:
    """
    What the gate lets through at one instant.

    Attributes
    ----------
    thrust, torque : float
        The command to send (0.0, 0.0 unless ``state`` is ``ok``).
    state : str
        ``ok``, ``waiting``, ``stale`` or ``non_finite``.
    reason : str
        Human-readable reason when not ``ok``.
    age : float
        Age of the older of the two commands [s] (inf when one is missing).

    """

    thrust: float
    torque: float
    state: str
    reason: str
    age: float

    @property
    def neutral(self) -> bool:
        """Return True when the output is the neutral command."""
        return self.state != GATE_OK


class CommandGate:
    """
    The latest F_u and T_r with their arrival times; neutral when stale, missing or non-finite.

    Thread-safe: the ROS callbacks feed it, the link thread reads it. Times are seconds of a
    monotonic clock (the caller's ``now``).

    Parameters
    ----------
    timeout : float
        ``command_timeout`` [s]: a command older than this is stale.

    """

    _CHANNELS = ('thrust', 'torque')

    def __init__(self, timeout: float = 0.25) -> None:
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f'command_timeout must be > 0, got {timeout!r}')
        self._lock = threading.Lock()
        self._timeout = float(timeout)
        self._value = dict.fromkeys(self._CHANNELS, 0.0)
        self._time: dict = dict.fromkeys(self._CHANNELS)
        self._bad = dict.fromkeys(self._CHANNELS, False)
        self._fresh = set()
        self.rejected = 0

    @property
    def timeout(self) -> float:
        """Return ``command_timeout`` [s]."""
        return self._timeout

    @timeout.setter
    def timeout(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'command_timeout must be > 0, got {value!r}')
        with self._lock:
            self._timeout = float(value)

    def set_thrust(self, value: float, now: float) -> None:
        """Store F_u [N] received at ``now`` (a non-finite value latches neutral)."""
        self._set('thrust', value, now)

    def set_torque(self, value: float, now: float) -> None:
        """Store T_r [N m] received at ``now`` (a non-finite value latches neutral)."""
        self._set('torque', value, now)

    def mark_non_finite(self, channel: str, now: float) -> None:
        """Record that a malformed (non-finite) message arrived on ``channel``."""
        self._set(channel, math.nan, now)

    def _set(self, channel: str, value, now: float) -> None:
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = math.nan
        with self._lock:
            self._time[channel] = float(now)
            if math.isfinite(v):
                self._value[channel] = v
                self._bad[channel] = False
                self._fresh.add(channel)
            else:
                self._value[channel] = 0.0
                self._bad[channel] = True
                self.rejected += 1

    def fresh_pair(self) -> bool:
        """Return True when both commands were updated since the last :meth:`clear_fresh`."""
        with self._lock:
            return len(self._fresh) == len(self._CHANNELS)

    def clear_fresh(self) -> None:
        """Mark the current commands as sent."""
        with self._lock:
            self._fresh.clear()

    def expires_at(self) -> float:
        """Return the time at which the current command goes stale (inf when none)."""
        with self._lock:
            times = [self._time[c] for c in self._CHANNELS]
            timeout = self._timeout
        if any(t is None for t in times):
            return math.inf
        return min(times) + timeout

    def reset(self) -> None:
        """Forget both commands (back to ``waiting``)."""
        with self._lock:
            for c in self._CHANNELS:
                self._value[c] = 0.0
                self._time[c] = None
                self._bad[c] = False
            self._fresh.clear()

    def evaluate(self, now: float) -> GateOutput:
        """
        Return the command to send at ``now``.

        Parameters
        ----------
        now : float
            Current time on the clock the commands were stamped with [s].

        Returns
        -------
        GateOutput
            The stored command when both are present, finite and at most ``timeout`` old
            (a time stamp in the future by more than ``timeout`` counts as stale too), else
            zero thrust and torque with the state and reason.

        """
        with self._lock:
            times = dict(self._time)
            values = dict(self._value)
            bad = dict(self._bad)
            timeout = self._timeout
        bad_names = [c for c in self._CHANNELS if bad[c]]
        missing = [c for c in self._CHANNELS if times[c] is None]
        if missing:
            age = math.inf
        else:
            age = max(now - times[c] for c in self._CHANNELS)
        if bad_names:
            return GateOutput(0.0, 0.0, GATE_NON_FINITE,
                              'non-finite ' + ' and '.join(f'cmd/{c}' for c in bad_names),
                              age)
        if missing:
            if len(missing) == len(self._CHANNELS):
                return GateOutput(0.0, 0.0, GATE_WAITING, 'no command received yet', age)
            return GateOutput(0.0, 0.0, GATE_STALE,
                              'no ' + ' and '.join(f'cmd/{c}' for c in missing) + ' yet', age)
        stale = [c for c in self._CHANNELS
                 if now - times[c] > timeout or times[c] - now > timeout]
        if stale:
            return GateOutput(0.0, 0.0, GATE_STALE,
                              ' and '.join(f'cmd/{c}' for c in stale)
                              + f' older than {timeout:g} s', age)
        return GateOutput(values['thrust'], values['torque'], GATE_OK, '', age)


def describe(config: OutputConfig) -> str:
    """Return a one-line description of the output path (for logs and diagnostics)."""
    what = ('left/right on RC channels %d/%d' % (config.left_channel, config.right_channel)
            if config.mixing == 'skid' else
            (f'RC channels throttle {config.throttle_channel} steering '
             f'{config.steering_channel}' if config.output_mode == 'rc_override'
             else 'MANUAL_CONTROL z/y'))
    return (f'{config.autopilot} {what}, F_u/{config.max_thrust:g} N, '
            f'T_r/{config.max_torque:g} N m, {config.saturation} saturation')
