# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
What every controller of ``cdr_control.control`` shares.

Gain validation (a ValueError naming the parameter and the rule), the output saturation
limit, the run-time bound with its smooth follower (``set_bound``), the input guard for
non-finite or absurdly large values, and the diagnostics dictionary, built only when
``diagnostics()`` is called (the per-step code only stores a few floats).

Bound follower **[choice]**: ``set_bound(b)`` sets a target; the effective bound used by
the barrier moves towards it at a rate limit of ``bound_rate`` (state units per second,
default 2: a 2.5 -> 1.5 rad/s domain switch takes 0.5 s). While tightening, the effective
bound does not go below ``BOUND_FLOOR`` (1.02) times the measured |state|: it waits for the
controller to pull the state in rather than putting the state beyond the barrier. ASMIBC
pulls it in at once (alpha1 is saturated at 0.96 of the effective bound or less, below the
state).
A law that cannot (IBC or a baseline with a static error, an actuator at its limit) would
hold the old bound for ever, so the bound still creeps down at ``BOUND_CREEP`` (0.1) times
``bound_rate``; if it then passes the state, the soft-constraint fallback pushes the state
in. The target is reached in at most (b_old - b_new) / (0.1 bound_rate), 5 s for
2.5 -> 1.5 at the default rate. Loosening is rate limited as well (the barrier gain K
changes smoothly both ways).

The constants of the caps per control period that ASMIBC and IBC apply (``STEP_RATE_GAIN``,
``STEP_ADAPT_GAIN``, ``MARGIN_RATE``, ``MARGIN_MAX``, ``SOFT_STEP_GAIN``) live here too; the
law is described in ``cdr_control.control.asmibc``, the study behind the numbers in
``docs/delay.md``.

The discrete-time bound guard of ASMIBC (``guard_command``, constants ``GUARD_RATE``,
``GUARD_MAX``, ``GUARD_RETURN``, ``GUARD_MAX_STEP``) lives here too; the law that calls it is
described in ``cdr_control.control.asmibc``.
"""

import math

#: Largest accepted time step [s]; larger, negative or non-finite dt is refused.
DT_MAX = 1.0e6
#: While tightening, the effective bound stays >= BOUND_FLOOR * |state| ...
BOUND_FLOOR = 1.02
#: ... but still creeps down at BOUND_CREEP * bound_rate.
BOUND_CREEP = 0.1
#: Finite inputs larger than this (in magnitude) are clamped to it before the law runs.
INPUT_CLAMP = 1.0e100
#: The soft-constraint fallback pushes the state towards this fraction of the bound.
SOFT_TARGET_FRACTION = 0.9
#: Gains per control period (ASMIBC / IBC, ``period_caps``; docs/delay.md). The laws are
#: continuous-time designs; sampled every dt behind a transport delay of one to two periods
#: (the robot: 40 Hz odometry, 20-40 ms to the motors) they keep their gains only up to
#: (k1 + k3) dt <= STEP_RATE_GAIN (both scaled down together) ...
STEP_RATE_GAIN = 0.15
#: ... and gamma K dt^2 <= STEP_ADAPT_GAIN (the adaptation rate gamma K, amplified by the
#: barrier gain K near the bound, is what turns a delayed loop into an oscillation) ...
STEP_ADAPT_GAIN = 0.015
#: ... alpha1 (r_d) is saturated at most at 1 - min(MARGIN_RATE dt, MARGIN_MAX) of the
#: bound, leaving room for the overshoot of a sampled, delayed rate loop ...
MARGIN_RATE = 10.0
MARGIN_MAX = 0.2
#: ... and the soft-constraint push k_soft is capped at SOFT_STEP_GAIN / dt: per control
#: period it asks for at most half of the excess (a 100 1/s push sampled at 40 Hz behind
#: 40 ms of delay is a relay that locks the loop into a limit cycle).
SOFT_STEP_GAIN = 0.5
#: Bound guard (``guard_command``): the command is clamped so that the state predicted one
#: control period (plus the known latency) ahead stays within (1 - min(GUARD_RATE T,
#: GUARD_MAX)) of the bound, T = dt + latency (1 kHz: 0.998, above what the paper's law
#: reaches; 100 Hz: 0.98; 40 Hz: 0.95) ...
GUARD_RATE = 2.0
GUARD_MAX = 0.1
#: Within GUARD_LOWEST of the bound a prediction is below every level: the guard cannot bind.
GUARD_LOWEST = 1.0 - GUARD_MAX
#: ... and a state already beyond that level is asked to give back at least GUARD_RETURN of
#: its excess per period (not all of it at once: a dead-beat correction behind an unknown
#: delay would ring).
GUARD_RETURN = 0.5
#: The level also keeps GUARD_SIGMAS times the RMS of the guard's own one-period prediction
#: error below the bound (what the model cannot predict: a disturbance redrawn every period,
#: the model's inertia error, a command clipped downstream), averaged over GUARD_NOISE_TIME
#: seconds; the whole margin is at most GUARD_MAX.
GUARD_SIGMAS = 3.0
GUARD_NOISE_TIME = 1.0
#: The guard stands down (the law acts alone) while GUARD_SIGMAS RMS of its prediction
#: error exceed (GUARD_MAX + GUARD_STAND_DOWN) of the bound: its model no longer predicts
#: the loop (a delay of several periods it does not know of: its corrections arrive late
#: and it would ring).
GUARD_STAND_DOWN = 0.2
#: A step longer than this [s] (a gap in the odometry) restarts the guard's history.
GUARD_MAX_STEP = 0.2
# The inline fast path of the guard (asmibc) relies on it: the averaging weight
# dt / GUARD_NOISE_TIME of a step with history is below 1.
assert GUARD_MAX_STEP < GUARD_NOISE_TIME


def check_gain(name: str, value, rule: str = 'positive') -> float:
    """
    Validate a gain and return it as a float.

    Parameters
    ----------
    name : str
        The parameter's name, used in the error message.
    value : float
        The value to check (int or float; bool is refused).
    rule : str
        ``'positive'`` (finite, > 0) or ``'non-negative'`` (finite, >= 0).

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    ValueError
        If the value is not a real number, not finite, or breaks the rule.

    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a {rule} finite number (got {value!r})')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be a {rule} finite number (got {value!r})')
    if rule == 'positive':
        if value <= 0.0:
            raise ValueError(f'{name} must be positive (> 0) (got {value!r})')
    elif rule == 'non-negative':
        if value < 0.0:
            raise ValueError(f'{name} must be non-negative (>= 0) (got {value!r})')
    else:
        raise ValueError(f'unknown rule {rule!r}')
    return value


def check_inputs(names, values) -> None:
    """
    Raise a ValueError naming the first non-finite input.

    Parameters
    ----------
    names : sequence of str
        The argument names, in order.
    values : sequence of float
        The argument values, in the same order.

    Raises
    ------
    ValueError
        If a value is not a finite real number.

    """
    for name, value in zip(names, values):
        try:
            finite = math.isfinite(value)
        except TypeError:
            finite = False
        if not finite:
            raise ValueError(f'{name} must be a finite number (got {value!r})')


def clamp_input(value: float) -> float:
    """Clamp a finite input to +-INPUT_CLAMP (keeps the law's arithmetic finite)."""
    if value > INPUT_CLAMP:
        return INPUT_CLAMP
    if value < -INPUT_CLAMP:
        return -INPUT_CLAMP
    return float(value)


def dt_error(dt) -> ValueError:
    """Return the error raised for an invalid time step."""
    return ValueError(f'dt must be a finite number in [0, {DT_MAX:g}] s (got {dt!r})')


class ControllerBase:
    """
    Saturation limit, run-time bound and diagnostics shared by every law.

    Subclasses implement ``update`` and store, per step, the attributes read by
    ``diagnostics()``: ``_err`` (tracking error), ``_state`` (the constrained state),
    ``_k2`` (sliding gain), ``_u`` (the saturated command), ``_sat`` (-1, 0 or 1) and
    ``_violated``.

    Parameters
    ----------
    law : str
        The law's name (one of ``CONTROL_LAWS``).
    bound : float
        The bound of the constrained state (x2, r or u), > 0.
    max_output : float
        The actuator limit of the command, > 0; the command is saturated to +-max_output.
    bound_rate : float
        Rate limit of the effective bound after ``set_bound`` [state units per second].
    output_name : str
        The name of the output limit, for error messages.
    bound_name : str
        The name of the bound, for error messages.

    """

    __slots__ = ('law', 'max_output', 'bound_rate', '_bound', '_bound_target', '_bound_name',
                 '_err', '_state', '_k2', '_u', '_sat', '_violated', '_eta', 'bound_guard',
                 '_g_x', '_g_u', '_g_ok', '_g_p1', '_g_on', '_g_count', '_g_pred', '_g_ms',
                 '_g_down')

    def __init__(self, law: str, bound: float, max_output: float, bound_rate: float = 2.0,
                 output_name: str = 'max_output', bound_name: str = 'bound') -> None:
        self.law = law
        self.max_output = check_gain(output_name, max_output)
        self.bound_rate = check_gain('bound_rate', bound_rate)
        self._bound_name = bound_name
        b = check_gain(bound_name, bound)
        self._bound = b
        self._bound_target = b
        self._eta = 0.0
        self.bound_guard = False
        self._clear_guard()
        self._clear_step()

    def _clear_guard(self) -> None:
        self._g_x = 0.0
        self._g_u = 0.0
        self._g_ok = False
        self._g_p1 = 0.0
        self._g_on = False
        self._g_count = 0
        self._g_pred = 0.0
        self._g_ms = 0.0
        self._g_down = 0

    def _clear_step(self) -> None:
        self._err = 0.0
        self._state = 0.0
        self._k2 = 0.0
        self._u = 0.0
        self._sat = 0
        self._violated = False

    @property
    def bound(self) -> float:
        """Return the effective bound used by the law now (follows ``set_bound`` smoothly)."""
        return self._bound

    @property
    def bound_target(self) -> float:
        """Return the bound last given to ``set_bound`` (or the constructor)."""
        return self._bound_target

    @property
    def disturbance_estimate(self) -> float:
        """
        Return the law's estimate of the lumped disturbance (units of the state's rate).

        ASMIBC: eta_hat; PID: k_i times the integral; IBC, SMC and 'asmibc_no_adapt': 0.
        """
        return self._eta

    def set_bound(self, bound: float, immediate: bool = False) -> None:
        """
        Set a new bound for the constrained state, followed smoothly.

        Parameters
        ----------
        bound : float
            The new bound (> 0, finite), e.g. 1.5 rad/s when the robot enters the water.
        immediate : bool
            Jump to the new bound at once (for a controller that is not running yet).
            By default the effective bound ramps at ``bound_rate`` and, while tightening,
            waits above 1.02 times the measured |state|, creeping on at a tenth of the
            rate (see the module docstring).

        Raises
        ------
        ValueError
            If the bound is not a positive finite number.

        """
        b = check_gain(self._bound_name, bound)
        self._bound_target = b
        if immediate:
            self._bound = b

    def _move_bound(self, abs_state: float, dt: float) -> float:
        """Advance the effective bound one step towards the target; return it."""
        b = self._bound
        target = self._bound_target
        step = self.bound_rate * dt
        if target < b:
            nb = b - step
            if nb < target:
                nb = target
            floor = BOUND_FLOOR * abs_state
            if nb < floor:
                # Wait for the law to pull the state in, but creep on: a law that cannot
                # (a static error) must not hold the old bound for ever.
                nb = floor if floor < b else b
                creep = b - BOUND_CREEP * step
                if nb > creep:
                    nb = creep
                if nb < target:
                    nb = target
        else:
            nb = b + step
            if nb > target:
                nb = target
        self._bound = nb
        return nb

    def guard_diagnostics(self) -> dict:
        """
        Return the bound guard's keys of ``diagnostics()`` (ASMIBC and IBC).

        Returns
        -------
        dict
            ``bound_guard_active`` (the last command was clamped by the guard),
            ``bound_guard_count`` (clamped steps since construction or ``reset``, a float),
            ``bound_guard_stood_down`` (steps on which the guard would have been needed but
            stood down, its prediction error too large, a float) and
            ``bound_guard_prediction`` (the state predicted T = dt + latency ahead with the
            last command; 0 before the first guarded step).

        """
        return {'bound_guard_active': self._g_on,
                'bound_guard_count': float(self._g_count),
                'bound_guard_stood_down': float(self._g_down),
                'bound_guard_prediction': self._g_pred}

    def set_disturbance_estimate(self, value: float) -> bool:
        """
        Set the adaptive estimate eta_hat, e.g. to a domain's prior at a terrain switch.

        The paper's disturbances change sign at the shore (yaw +5 -> -5 rad/s^2, 12 rad/s^2
        as the 0.108 kg m^2 model sees it): a sampled, delayed loop that has to learn that
        jump overshoots its rate bound (docs/delay.md). A caller that knows the new
        domain's estimate (its last value there, or a configured prior) can start from it.

        Parameters
        ----------
        value : float
            The new eta_hat, in units of the state's rate (rad/s^2, m/s^2); clipped to
            +-eta_max (default: the actuator authority).

        Returns
        -------
        bool
            True if set; False for a law without an adaptive estimate (IBC, SMC, PID,
            'asmibc_no_adapt'), which is left unchanged.

        Raises
        ------
        ValueError
            If ``value`` is not a finite number.

        """
        check_inputs(('value',), (value,))
        return False

    def reset(self) -> None:
        """Reset the integrating / adaptive states; the bound jumps to its target."""
        self._eta = 0.0
        self._bound = self._bound_target
        self._clear_guard()
        self._clear_step()

    def diagnostics(self) -> dict:
        """
        Return the last step's values (built on call, not per step).

        Returns
        -------
        dict
            ``tracking_error``, ``disturbance_estimate`` (eta_hat), ``sliding_gain`` (k2),
            ``bound`` (effective), ``bound_target``, ``bound_margin`` (bound - |state|),
            ``state`` (the constrained state), ``saturated``, ``bound_violated`` and
            ``command`` (all floats or bools); subclasses add their own keys.

        """
        state = self._state
        return {
            'tracking_error': self._err,
            'disturbance_estimate': self._eta,
            'sliding_gain': self._k2,
            'bound': self._bound,
            'bound_target': self._bound_target,
            'bound_margin': self._bound - abs(state),
            'state': state,
            'saturated': self._sat != 0,
            'bound_violated': self._violated,
            'command': self._u,
        }


def guard_fast_path(c, x: float, u: float, dt: float, period: float, gain: float,
                    bound: float) -> bool:
    """
    Advance the bound guard's history and return True when nothing can bind.

    The common case of :func:`guard_command`, with the same arithmetic in the same order: with
    a usable history, 0 < dt <= ``GUARD_MAX_STEP`` (the averaging weight dt /
    ``GUARD_NOISE_TIME`` is then below 1) and the prediction within the lowest guard level
    ``GUARD_LOWEST`` x_bar, no level can bind, so only the history advances. Otherwise the
    guard's state is left untouched and False is returned: call :func:`guard_command`.

    Parameters
    ----------
    c : ControllerBase
        The controller that owns the guard state.
    x : float
        The measured state.
    u : float
        The command after the law's saturation.
    dt : float
        The time step [s].
    period : float
        The prediction horizon T = dt + latency [s].
    gain : float
        g, the input gain of the law's model (1/m or 1/I).
    bound : float
        The effective bound x_bar.

    Returns
    -------
    bool
        True when the command stands as it is and the history has advanced.

    """
    if not (c._g_ok and dt > 0.0 and dt <= GUARD_MAX_STEP):
        return False
    d = (x - c._g_x) / dt - gain * c._g_u
    pe = x - c._g_p1
    if pe > 1e150:
        pe = 1e150
    elif pe < -1e150:
        pe = -1e150
    ms = c._g_ms
    ms += dt / GUARD_NOISE_TIME * (pe * pe - ms)
    hb = period * gain
    pred = x + period * d + hb * u
    lowest = GUARD_LOWEST * bound
    if pred <= lowest and pred >= -lowest and hb > 0.0:
        c._g_ms = ms
        c._g_on = False
        c._g_pred = pred
        c._g_p1 = x + dt * (d + gain * u)
        c._g_x = x
        c._g_u = u
        return True
    return False


def guard_command(c, x: float, u: float, dt: float, latency: float, gain: float,
                  fraction: float, prior: float) -> tuple:
    """
    Clamp a command so that the predicted state stays inside the bound (the bound guard).

    The controller's own model of the channel, x' = d + gain u (gain = g, 1/I or 1/m), with
    d the lumped known term and disturbance measured over the last period, is stepped
    ``horizon`` = T = dt + latency ahead of the measurement ``x`` (see
    ``cdr_control.control.asmibc``)::

        d      = (x - x_prev) / dt - gain u_prev
        x_pred = x + T (d + gain u)

    ``u`` is clamped, only if needed, so that |x_pred| <= level: ``fraction`` of the
    effective bound, lowered by GUARD_SIGMAS times the RMS of the guard's own one-period
    prediction error (scaled by sqrt(T / dt); by at most GUARD_MAX of the bound); from a
    state beyond the level at least GUARD_RETURN of the excess is asked back. While that
    noise margin exceeds GUARD_MAX + GUARD_STAND_DOWN of the bound the guard stands down
    (its model does not describe the loop: an unknown delay of several periods). The
    measured d lumps eta, the model's input-gain error and any clipping of the command
    downstream; without a usable history (first step, after ``reset``, after a step longer
    than GUARD_MAX_STEP) it is ``prior`` (f + eta_hat). The result is saturated to
    +-max_output again. A step with dt = 0 only replaces the last command.

    Parameters
    ----------
    c : ControllerBase
        The controller (its guard state is read and updated).
    x : float
        The measured constrained state (finite).
    u : float
        The law's saturated command (finite).
    dt : float
        The period since the last step [s].
    latency : float
        The known delay beyond the period [s]; the horizon is T = dt + latency.
    gain : float
        The input gain of the channel's model (g, 1/I or 1/m).
    fraction : float
        The guard level as a fraction of the bound, before the noise margin.
    prior : float
        The model's d when there is no history: f + eta_hat.

    Returns
    -------
    tuple of (float, int)
        The command, and +1 / -1 when the guard lowered / raised it (0: unchanged).

    """
    if dt <= 0.0:
        if c._g_ok:
            c._g_u = u
        c._g_on = False
        return u, 0
    if c._g_ok and dt <= GUARD_MAX_STEP:
        d = (x - c._g_x) / dt - gain * c._g_u
        # RMS of the error of the last one-period prediction (what the margin must cover).
        e = x - c._g_p1
        if e > 1e150:
            e = 1e150
        elif e < -1e150:
            e = -1e150
        w = dt / GUARD_NOISE_TIME
        ms = c._g_ms
        c._g_ms = ms + (w if w < 1.0 else 1.0) * (e * e - ms)
    else:
        d = prior
    horizon = dt + latency
    base = x + horizon * d
    hb = horizon * gain
    if base - base != 0.0 or not hb > 0.0:
        # An overflowing estimate (absurd inputs) or a vanishing period: no prediction.
        c._g_ok = False
        c._g_on = False
        return u, 0
    b = c._bound
    pred = base + hb * u
    direction = 0
    lowest = GUARD_LOWEST * b
    if not -lowest <= pred <= lowest:
        # Within the lowest possible level nothing can bind (the common, fast case).
        level = b - GUARD_SIGMAS * math.sqrt(c._g_ms * (dt + latency) / dt)
        if level < lowest - GUARD_STAND_DOWN * b:
            # The model no longer predicts the loop (a delay longer than it assumes, the
            # guard's own corrections arriving late): stand down, the law alone acts.
            c._g_down += 1
            level = math.inf
        elif level > fraction * b:
            level = fraction * b
        elif level < lowest:
            level = lowest
        hi = level
        if x > level:
            hi += (1.0 - GUARD_RETURN) * (x - level)
        lo = -level
        if x < -level:
            lo += (1.0 - GUARD_RETURN) * (x + level)
        if pred > hi:
            u = (hi - base) / hb
            direction = 1
        elif pred < lo:
            u = (lo - base) / hb
            direction = -1
    if direction:
        umax = c.max_output
        if u > umax:
            u = umax
        elif u < -umax:
            u = -umax
        elif u != u:
            raise ArithmeticError('non-finite guarded command')
        c._g_count += 1
    c._g_on = direction != 0
    c._g_pred = base + hb * u
    c._g_p1 = x + dt * (d + gain * u)
    c._g_x = x
    c._g_u = u
    c._g_ok = True
    return u, direction


class YawInterface:
    """
    The yaw-loop call signature over a second-order law (math.md 5.3).

    The yaw loop is the second-order channel with x1 = psi, x2 = r, g = 1/I and
    alpha1 = r_d = -k_psi e_psi + psi_d'. This mixin only renames the arguments of the
    second-order law's ``step`` (the law itself is written once).
    """

    __slots__ = ()

    def update(self, yaw: float, yaw_rate: float, desired_yaw: float,
               desired_yaw_rate: float, dt: float, desired_yaw_accel: float = 0.0,
               nominal_accel: float = 0.0) -> float:
        """
        Return the saturated yaw torque T_r for one step.

        Parameters
        ----------
        yaw : float
            psi [rad] (any branch: e_psi = psi - psi_d is wrapped to [-pi, pi)).
        yaw_rate : float
            r [rad/s], the constrained state.
        desired_yaw : float
            psi_d [rad].
        desired_yaw_rate : float
            psi_d' [rad/s] (the guidance's filtered heading rate).
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        desired_yaw_accel : float
            psi_d'' [rad/s^2] (math.md: taken as 0).
        nominal_accel : float
            f_r, the known part of r' [rad/s^2] (0 on the paper's plants).

        Returns
        -------
        float
            T_r [N m] in [-max_torque, max_torque].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        return self.step(yaw, yaw_rate, desired_yaw, desired_yaw_rate, dt, desired_yaw_accel,
                         nominal_accel)
