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
                 '_err', '_state', '_k2', '_u', '_sat', '_violated', '_eta')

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
        self._clear_step()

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
