"""
The bookkeeping every guidance law shares: path, heading-rate filter, limits, end of mission.

A law class (LOS, ALOS, ELOS, FLOS) only implements ``_law``: from the Frenet-Serret errors
and the measured motion it returns the (unwrapped) desired yaw psi_d and keeps its own
estimates. ``GuidanceLaw.update`` does the rest:

* checks the input (finite pose and velocity, dt > 0; otherwise ``ValueError``),
* advances the ``WaypointPath`` (errors, path angle, switching),
* wraps psi_d with ``ssa`` to [-pi, pi),
* derives the heading-reference rate psi_d_dot needed by the yaw loop (r_d = -k e + psi_d_dot):
  a dirty derivative s / (tau s + 1) of the unwrapped psi_d, tau = 20 ms, discretised exactly
  (zero-order hold of the newest psi_d over the step, so any dt > 0 is stable and a ramp
  gives its exact slope), then clipped to +-yaw_rate_bound. At a segment switch psi_d jumps
  with phi; the filter state is shifted by that jump, so the switch gives no rate spike
  (math.md section 3, "Heading reference derivative"). The filter keeps only the residual
  psi_d,unwrapped - x_f, so nothing grows without bound over many laps.
* the end of the mission (``at_end``): ``'hold'`` keeps following the last segment's line
  past its end at the desired speed (``done`` is True from the last waypoint on);
  ``'stop'`` holds the course psi_d had when the last waypoint was reached, with zero rate
  and zero speed, freezes the observers and reports ``done``; ``'loop'`` goes back to the
  first waypoint (through the closing segment) and is never done.

Observers integrate with explicit Euler at the dt they are given. A dt above the law's
stable step (``max_observer_step``: 10 ms, or less for large gains) is split into equal
Euler sub-steps with the inputs held (at most ``MAX_SUBSTEPS``, so a gap longer than
``MAX_SUBSTEPS * max_observer_step`` is integrated as that long: the data are stale anyway),
so a large or irregular dt cannot make an observer diverge.
"""

from dataclasses import dataclass
import math
import numbers
from typing import Sequence, Tuple

from cdr_control.geometry import ssa
from cdr_control.guidance.waypoints import MissionError, POSITION_LIMIT, WaypointPath

AT_END_MODES = ('hold', 'stop', 'loop')
MAX_SUBSTEPS = 100
DEFAULT_MAX_OBSERVER_STEP = 0.01
#: The input domain of ``update`` (beyond it: ValueError). Wide enough for any real use
#: (UTM coordinates, any vehicle, any message gap), narrow enough that no product inside
#: the laws can overflow.
SPEED_LIMIT = 1e3
DT_LIMIT = 1e4
#: Upper bound of every positive parameter (gains, lengths, bounds, time constants).
PARAMETER_LIMIT = 1e6

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_INF = math.inf


def _input_error(x, y, psi, u, v, dt) -> str:
    """Return the message for an invalid ``update`` input, naming the offending value."""
    values = {'x': x, 'y': y, 'psi': psi, 'u': u, 'v': v, 'dt': dt}
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return f'guidance input {name} must be a number, got {value!r}'
        if not math.isfinite(value):
            return f'guidance input {name} must be finite, got {value!r}'
    if not dt > 0.0:
        return f'guidance input dt must be > 0, got {dt!r}'
    if dt > DT_LIMIT:
        return f'guidance input dt must be <= {DT_LIMIT:g} s, got {dt!r}'
    for name in ('x', 'y'):
        if abs(values[name]) > POSITION_LIMIT:
            return (f'guidance input {name} must be within +-{POSITION_LIMIT:g} m, '
                    f'got {values[name]!r}')
    return (f'guidance inputs u, v must be within +-{SPEED_LIMIT:g} m/s, '
            f'got u={u!r}, v={v!r}')


@dataclass(slots=True)
class GuidanceOutput:
    """
    One guidance step's result (docs/core_api.md).

    Attributes
    ----------
    desired_yaw : float
        psi_d in [-pi, pi) (rad, ENU yaw).
    desired_yaw_rate : float
        Filtered derivative of psi_d, clipped to the yaw-rate bound (rad/s).
    desired_speed : float
        u_d (m/s); 0 after the last waypoint with ``at_end='stop'``.
    cross_track_error : float
        y_e (m), positive left of the path.
    along_track_error : float
        x_e (m) along the active segment from its start.
    path_angle : float
        phi of the active segment in [-pi, pi).
    sideslip_estimate : float
        beta_hat (rad); 0 for LOS.
    disturbance_estimate : float
        g_hat (m/s), the cross-track velocity disturbance (FLOS, ELOS; else 0).
    cross_track_estimate : float
        y_e_hat (FLOS; y_e for the other laws).
    segment_index : int
        Index of the active segment's start waypoint.
    switched : bool
        A segment switch (or a new mission) took effect in this step.
    done : bool
        The last waypoint has been reached (never for ``at_end='loop'``).
    lookahead_point : tuple of float
        The point on the active segment's line ``lookahead`` ahead of the robot's
        projection (x, y).

    """

    desired_yaw: float
    desired_yaw_rate: float
    desired_speed: float
    cross_track_error: float
    along_track_error: float
    path_angle: float
    sideslip_estimate: float
    disturbance_estimate: float
    cross_track_estimate: float
    segment_index: int
    switched: bool
    done: bool
    lookahead_point: Tuple[float, float]


#: ``GuidanceOutput(...)`` in two calls that skip the generic class call (its tuple of
#: arguments): the same object, about 0.1 us less per update.
_new_object = object.__new__
_init_output = GuidanceOutput.__init__


def check_positive(name: str, value, upper_open: float = None) -> float:
    """
    Return ``value`` as a float if it is a positive finite number, else raise ValueError.

    Gains and lengths are also capped at ``PARAMETER_LIMIT`` (1e6): far beyond any sensible
    value (a larger one is a typo), and it keeps every product inside the laws finite.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : float
        The value to check.
    upper_open : float, optional
        If given, the value must be strictly below it (instead of <= ``PARAMETER_LIMIT``).

    Returns
    -------
    float
        The validated value.

    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a number, got {value!r}')
    f = float(value)
    if upper_open is None:
        if not 0.0 < f <= PARAMETER_LIMIT:
            raise ValueError(f'{name} must be positive, finite and <= {PARAMETER_LIMIT:g}, '
                             f'got {value!r}')
    elif not 0.0 < f < upper_open:
        raise ValueError(f'{name} must be in the open interval (0, {upper_open:g}), '
                         f'got {value!r}')
    return f


def check_non_negative(name: str, value, limit: float = None) -> float:
    """Return ``value`` as a float if it is in [0, limit] (default ``PARAMETER_LIMIT``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a number, got {value!r}')
    limit = PARAMETER_LIMIT if limit is None else limit
    f = float(value)
    if not 0.0 <= f <= limit:
        raise ValueError(f'{name} must be non-negative, finite and <= {limit:g}, '
                         f'got {value!r}')
    return f


def check_at_end(value) -> str:
    """Return a valid ``at_end`` mode or raise ValueError."""
    if value not in AT_END_MODES:
        raise ValueError(f'at_end must be one of {AT_END_MODES}, got {value!r}')
    return value


def substeps(dt: float, max_step: float) -> Tuple[int, float]:
    """
    Split dt into Euler sub-steps no longer than ``max_step``.

    Parameters
    ----------
    dt : float
        The step given to ``update`` (s, > 0).
    max_step : float
        The longest stable Euler step of the observer (s).

    Returns
    -------
    tuple
        ``(n, h)``: the number of sub-steps (at most ``MAX_SUBSTEPS``) and their length.

    """
    if dt <= max_step:
        return 1, dt
    n = math.ceil(dt / max_step)
    if n > MAX_SUBSTEPS:
        return MAX_SUBSTEPS, max_step
    return n, dt / n


class GuidanceLaw:
    """
    Common base of the guidance laws: the shared bookkeeping, ``_law`` left to subclasses.

    Parameters
    ----------
    waypoints : sequence of (x, y)
        The mission (ENU, m); see ``WaypointPath`` for the rules.
    lookahead : float
        Delta (m), the look-ahead distance (paper: 2 m).
    acceptance_radius : float
        R (m), the waypoint switching circle (paper: 0.01 m).
    desired_speed : float
        u_d (m/s) passed through to the speed loop (paper: 2 on ground, 1 on water); >= 0.
    yaw_rate_bound : float
        r_bar (rad/s); psi_d_dot is clipped to +-r_bar (paper: 2.5 ground, 1.5 water).
    at_end : str
        ``'hold'``, ``'stop'`` or ``'loop'`` (see the module docstring).
    rate_filter_tau : float
        tau (s) of the dirty derivative of psi_d (math.md: 20 ms).

    """

    name = 'base'

    __slots__ = ('_path', '_delta', '_u_d', '_r_bar', '_at_end', '_tau', '_started',
                 '_pending_switch', '_psi_prev', '_resid', '_dt_cached', '_gain_cached',
                 '_keep_cached', '_stopped', '_stop_yaw', '_beta_hat', '_g_hat', '_ye_hat',
                 '_max_step')

    def __init__(self, waypoints: Sequence, lookahead: float = 2.0,
                 acceptance_radius: float = 0.01, desired_speed: float = 2.0,
                 yaw_rate_bound: float = 2.5, at_end: str = 'hold',
                 rate_filter_tau: float = 0.02) -> None:
        self._delta = check_positive('lookahead', lookahead)
        self._u_d = check_non_negative('desired_speed', desired_speed, SPEED_LIMIT)
        self._r_bar = check_positive('yaw_rate_bound', yaw_rate_bound)
        self._tau = check_positive('rate_filter_tau', rate_filter_tau)
        self._at_end = check_at_end(at_end)
        self._path = WaypointPath(waypoints, acceptance_radius, loop=(at_end == 'loop'))
        self._max_step = DEFAULT_MAX_OBSERVER_STEP
        self._dt_cached = -1.0
        self._gain_cached = 0.0
        self._keep_cached = 1.0
        self._reset_common()

    # ----------------------------------------------------------------- run-time settings
    @property
    def lookahead(self) -> float:
        """Delta (m), positive and finite."""
        return self._delta

    @lookahead.setter
    def lookahead(self, value: float) -> None:
        self._delta = check_positive('lookahead', value)

    @property
    def desired_speed(self) -> float:
        """u_d (m/s), finite and >= 0 (0 means: stand still, keep steering)."""
        return self._u_d

    @desired_speed.setter
    def desired_speed(self, value: float) -> None:
        self._u_d = check_non_negative('desired_speed', value, SPEED_LIMIT)

    @property
    def yaw_rate_bound(self) -> float:
        """r_bar (rad/s), the clip of psi_d_dot; positive and finite."""
        return self._r_bar

    @yaw_rate_bound.setter
    def yaw_rate_bound(self, value: float) -> None:
        self._r_bar = check_positive('yaw_rate_bound', value)

    @property
    def rate_filter_tau(self) -> float:
        """Time constant (s) of the psi_d dirty derivative; positive and finite."""
        return self._tau

    @rate_filter_tau.setter
    def rate_filter_tau(self, value: float) -> None:
        self._tau = check_positive('rate_filter_tau', value)
        self._dt_cached = -1.0

    @property
    def at_end(self) -> str:
        """Return the end-of-mission mode (change it with ``set_waypoints``)."""
        return self._at_end

    @property
    def acceptance_radius(self) -> float:
        """Return R (m) (change it with ``set_waypoints``)."""
        return self._path.acceptance_radius

    @property
    def path(self) -> WaypointPath:
        """Return the active ``WaypointPath`` (read it, do not step it)."""
        return self._path

    @property
    def waypoints(self) -> Tuple[Tuple[float, float], ...]:
        """Return the mission's waypoints."""
        return self._path.points

    @property
    def segment_index(self) -> int:
        """Return the index of the active segment's start waypoint."""
        return self._path.segment_index

    @property
    def done(self) -> bool:
        """Return True once the last waypoint has been reached."""
        return self._path.done

    @property
    def max_observer_step(self) -> float:
        """Return the longest Euler step the observer takes (s); longer dt are split."""
        return self._max_step

    # ----------------------------------------------------------------- mission and reset
    def set_waypoints(self, points: Sequence, at_end: str = None,
                      acceptance_radius: float = None) -> None:
        """
        Start a new mission; the next update is treated as a segment switch.

        The observers carry their side-slip estimate into the new mission (it belongs to
        the drift, not to the path) and re-initialise their path-dependent states as at a
        switch; the heading-rate filter is shifted, so the new mission gives no rate spike.
        On error nothing changes.

        Parameters
        ----------
        points : sequence of (x, y)
            The new waypoints.
        at_end : str, optional
            New end-of-mission mode (default: keep).
        acceptance_radius : float, optional
            New R (m) (default: keep).

        Raises
        ------
        MissionError
            If the mission is invalid.

        """
        mode = self._at_end if at_end is None else check_at_end(at_end)
        radius = self._path.acceptance_radius if acceptance_radius is None \
            else acceptance_radius
        self._path = WaypointPath(points, radius, loop=(mode == 'loop'))
        self._at_end = mode
        self._stopped = False
        self._pending_switch = True

    def reset(self) -> None:
        """Return the path to its first segment and every state to its initial value."""
        self._path.reset()
        self._reset_common()

    def _reset_common(self) -> None:
        self._started = False
        self._pending_switch = False
        self._psi_prev = 0.0
        self._resid = 0.0
        self._stopped = False
        self._stop_yaw = 0.0
        self._beta_hat = 0.0
        self._g_hat = 0.0
        self._ye_hat = 0.0
        self._reset_law()

    def _reset_law(self) -> None:
        """Reset the law's own states (subclasses)."""

    # ----------------------------------------------------------------- the step
    def _law(self, x_e: float, y_e: float, phi: float, psi: float, u: float, v: float,
             dt: float, restart: bool) -> float:
        """
        Return psi_d (any range) and update the estimates; implemented by each law.

        ``restart`` is True at the first step after construction or ``reset`` (then
        ``self._started`` is still False) and at a segment switch or a new mission: the law
        (re-)initialises its path-dependent observer states there.
        """
        raise NotImplementedError

    def update(self, x: float, y: float, psi: float, u: float, v: float,
               dt: float) -> GuidanceOutput:
        """
        Run one guidance step.

        Parameters
        ----------
        x, y : float
            Position in the world frame (ENU, m).
        psi : float
            Measured yaw (rad, ENU, any range).
        u, v : float
            Measured body-frame velocity (FLU, m/s): surge, sway.
        dt : float
            Time since the previous update (s, > 0).

        Returns
        -------
        GuidanceOutput
            Desired yaw, its rate and the desired speed, with the errors and estimates.

        Raises
        ------
        ValueError
            If an input is not finite, dt <= 0, or an input is outside the domain the laws
            are defined on: |x|, |y| <= ``POSITION_LIMIT`` (1e9 m), |u|, |v| <=
            ``SPEED_LIMIT`` (1e3 m/s), dt <= ``DT_LIMIT`` (1e4 s). States are left unchanged.

        """
        # Range tests are False for NaN and +-inf too: one pass checks both.
        if not (-POSITION_LIMIT <= x <= POSITION_LIMIT and -POSITION_LIMIT <= y <= POSITION_LIMIT
                and -SPEED_LIMIT <= u <= SPEED_LIMIT and -SPEED_LIMIT <= v <= SPEED_LIMIT
                and 0.0 < dt <= DT_LIMIT and -_INF < psi < _INF):
            raise ValueError(_input_error(x, y, psi, u, v, dt))
        # Plain floats from here on (no numpy scalar reaches an output).
        x = float(x)
        y = float(y)
        dt = float(dt)
        path = self._path
        # WaypointPath._advance, its fast path inlined (no switch due): the errors only.
        dx = x - path._x0
        dy = y - path._y0
        c = path._c
        s = path._s
        x_e = dx * c + dy * s
        if x_e > path._near and not path.done:
            x_e, y_e, switched = path._maybe_switch(x, y, x_e)
        else:
            y_e = dy * c - dx * s
            path.along_track_error = x_e
            path.cross_track_error = y_e
            path.switched = switched = False
        if self._pending_switch:
            switched = True
            self._pending_switch = False
        done = path.done
        u_d = self._u_d
        phi = path.path_angle

        if self._stopped:
            psi_d = self._stop_yaw
            rate = 0.0
            u_d = 0.0
        else:
            restart = switched or not self._started
            psi_d = self._law(x_e, y_e, phi, float(psi), float(u), float(v), dt, restart)
            if not -_PI <= psi_d < _PI:     # cheap pre-test; NaN fails it too
                psi_d = ssa(psi_d)
                if not math.isfinite(psi_d):
                    raise ValueError('guidance produced a non-finite desired yaw')
            # Dirty derivative of the unwrapped psi_d, exact ZOH discretisation.
            if dt != self._dt_cached:
                gain = -math.expm1(-dt / self._tau)
                self._gain_cached = gain / dt
                self._keep_cached = 1.0 - gain
                self._dt_cached = dt
            if restart:
                err = self._resid          # shift the filter by the jump of psi_d
                self._started = True
            else:
                # Both angles are in [-pi, pi): one shift wraps the difference.
                step = psi_d - self._psi_prev
                if step >= _PI:
                    step -= _TWO_PI
                elif step < -_PI:
                    step += _TWO_PI
                err = self._resid + step
            self._psi_prev = psi_d
            self._resid = err * self._keep_cached
            rate = err * self._gain_cached
            r_bar = self._r_bar
            if rate > r_bar:
                rate = r_bar
            elif rate < -r_bar:
                rate = -r_bar
            if done and self._at_end == 'stop':
                self._stopped = True
                self._stop_yaw = psi_d
                rate = 0.0
                u_d = 0.0

        ahead = x_e + self._delta
        out = _new_object(GuidanceOutput)
        _init_output(out, psi_d, rate, u_d, y_e, x_e, phi, self._beta_hat, self._g_hat,
                     self._ye_hat, path.segment_index, switched, done,
                     (path._x0 + ahead * path._c, path._y0 + ahead * path._s))
        return out


__all__ = ['AT_END_MODES', 'DT_LIMIT', 'GuidanceLaw', 'GuidanceOutput', 'MissionError',
           'PARAMETER_LIMIT', 'POSITION_LIMIT', 'SPEED_LIMIT', 'check_non_negative',
           'check_positive', 'substeps']
