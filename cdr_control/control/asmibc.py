# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
ASMIBC, the adaptive sliding-mode integral barrier controller (paper 30-36, math.md 5.2-5.4).

Two channels, one law each:

* ``SecondOrderASMIBC``: the plant x1' = x2, x2' = f + g u + eta with the bound |x2| < x_bar.
  Backstepping virtual control alpha1 = -k0 z1 + y_d' (saturated at +-0.96 x_bar, less at
  coarse sampling, see below; alpha1' := 0 while saturated), z1 = x1 - y_d (wrapped to
  [-pi, pi) for an angle),
  z2 = x2 - alpha1, and::

      u  = u1 + u2
      u1 = (1/g) [-k1 z2 - f - eta_hat - z1/K + l1 alpha1'/K]
      u2 = -(1/g) k2 sgn(z2),   k2 = k3 |z2| / (1 - |xi|),  xi = z2/k_h, |xi| <= 0.98
      eta_hat' = gamma z2 K,    K = x_bar^2 / (x_bar^2 - x2^2)

  The same class is the yaw loop (x1 = psi, x2 = r, g = 1/I, alpha1 = r_d = -k_psi e_psi +
  psi_d', math.md 5.3) and the ideal second-order plant of the paper's Figure 11.
* ``SpeedASMIBC``: the first-order surge channel u' = f + F/m + eta, |u| < u_bar (math.md
  5.4)::

      F = m [-k_u1 e - f - eta_hat - k_u2 sgn(e) + l_u u_d'/K],  e = u - u_d
      k_u2 = k_u3 |e| / (1 - |e|/k_hu),   eta_hat' = gamma_u e K

The traditional IBC (math.md 5.1, eta unknown = 0) is this law with k3 = 0 and no
adaptation; ``cdr_control.control.baselines`` defines it as a subclass, so the law is written
once.

Guards and additions to the paper (math.md section 6):

* The state is clipped to +-(1 - 1e-3) x_bar inside every barrier term and the violation is
  flagged. l1 is evaluated only when alpha1' != 0 (it multiplies alpha1'), with its Taylor
  limit for |z2| < 1e-9 x_bar and otherwise as ``(k/(2 z2)) log1p(2 k z2 / ((k - x)(k +
  alpha)))``: one log1p, algebraically the same as math.md's two-log1p form (the argument is
  the log's ratio minus 1), exact for small z2; the tests check it against
  ``barrier.iblf_l1``.
* Output saturation to +-max_output with conditional integration: eta_hat is not updated in
  the direction that would deepen a saturation, and |eta_hat| <= eta_max.
* Soft-constraint fallback (``soft_constraint=True``): while the measured state is at or
  beyond the clip (noise, a bump, a bound just tightened), the command is the more inward of
  the clipped law and a proportional push ``(1/g)[-f - eta_hat - k_soft (x2 - 0.9 x_bar sgn
  x2)]``, saturated; the adaptation is frozen. The paper's conclusion names this open problem.
* The bound given by ``set_bound`` is followed with a rate limit (``base.ControllerBase``).
* **Gains per control period** (``period_caps=True``, the default; ``docs/delay.md``). The
  paper tunes the laws in continuous time at 1 kHz. On the robot the loop is sampled at the
  40 Hz of the odometry and a command reaches the motors 20-40 ms after its measurement;
  with the 1 kHz gains (k1 + k3 = 50 1/s, gamma K up to 30 x 500, k_soft 100) that loop
  oscillates through the bound (the yaw rate at 2-3 times r_bar, the torque saturated most
  of the time). With T = dt + ``latency`` (dt: the period the law is called with; latency:
  any delay beyond about one period that the caller knows of, default 0), every step uses

  - k1 and k3 scaled down together so that (k1 + k3) T <= 0.15 (``STEP_RATE_GAIN``): the
    rate loop keeps a phase margin of about 50 degrees with up to about two periods of
    delay (40 Hz: 6 1/s);
  - the adaptation rate gamma K capped at 0.015 / T^2 (``STEP_ADAPT_GAIN``; 40 Hz: 24): the
    barrier gain K multiplies the adaptation near the bound, which in continuous time is
    what keeps the state inside, and in a delayed loop what makes eta_hat oscillate;
  - alpha1 saturated at (1 - min(10 T, 0.2)) x_bar at most (``MARGIN_RATE``,
    ``MARGIN_MAX``; 40 Hz: 0.8 x_bar, 100 Hz: 0.9, 1 kHz: the 0.96 of ``alpha_margin``),
    room for the overshoot and the noise of the slower loop;
  - k_soft capped at 0.5 / T (``SOFT_STEP_GAIN``);
  - while the rate gains are capped, alpha1 is saturated and the state is still short of it,
    eta_hat is held for up to ``alpha_hold`` seconds (1.5 s in the yaw defaults): during a
    large heading step z2 is the transient of the slower loop, not the disturbance, and
    integrating it winds eta_hat up by about gamma alpha1 / k1 (conditional integration on
    the virtual control, as on the actuator). After the hold a state kept short of alpha1
    by a wrong estimate is adapted on as usual (no lock-up on a long saturated turn).

  At 1 kHz (k1 + k3 = 50: 0.05 < 0.15, gamma K dt^2 < 0.015 up to K = 500) nothing is
  capped and the law is the paper's, bit for bit; ``period_caps=False`` gives the paper's
  law at any rate.
* **Discrete-time bound keeping** (``bound_guard``, on by default for the adaptive law;
  ``base.guard_command``, ``docs/delay.md``). The barrier keeps |x2| < x_bar in continuous
  time; sampled at the nodes' 100 Hz (a command held over 10 ms of a 1 ms plant) the yaw
  rate rode over its water bound by up to 7 % in FLOS turns, with no fault: alpha1
  saturated at 0.9 x_bar, eta_hat off by 10 rad/s^2 after a turn (the model's inertia is
  0.108 against the water's 0.158, the wheels clip the torque while the surge loop takes
  the thrust), and at the clip the soft-constraint fallback switching with eta_hat frozen
  at its wrong value (an equilibrium 3 % over the bound). After the law (and its
  saturation) the command u is checked against the controller's own model of the channel
  over the next period T = dt + latency::

      d      = (x2 - x2_prev) / dt - g u_prev        (what moved the state last period)
      x_pred = x2 + T (d + g u)

  and clamped, only if |x_pred| would pass the guard level, to the command that puts
  x_pred on it (then saturated again). The level is (1 - min(2 T, 0.1)) x_bar (100 Hz:
  0.98, 40 Hz: 0.95, 1 kHz: 0.998, above the 0.986 the paper's law reaches), lowered by
  three times the RMS of the guard's own one-period prediction error over the last second
  (a disturbance redrawn every 10 ms is what the prediction cannot know), by at most 0.1
  x_bar. From beyond the level the guard asks back half of the excess per period (a
  dead-beat return behind an unknown delay would ring). d is measured, not eta_hat: it
  lumps eta, the inertia error and any clipping downstream, which is what the next
  period will see; eta_hat is only the prior on the first step. A clamp counts as a
  saturation in the conditional integration (eta_hat moves the law's command inward
  only). The guard is a one-period predictor: behind a delay of several periods that it
  is not told of (``latency``) its corrections arrive late and it rings, so while three
  RMS of its prediction error exceed 0.3 x_bar it stands down and the law acts alone
  (100 Hz behind 40 ms untold: the first excursion is still larger than without the
  guard, docs/delay.md). At 1 kHz the guard never binds in the paper's scenarios (outputs
  bit-identical with ``bound_guard=False``); ``bound_guard=False`` is the law without it.
  Diagnostics: ``bound_guard_active``, ``bound_guard_count``, ``bound_guard_stood_down``,
  ``bound_guard_prediction``.
* Non-finite inputs raise ValueError; finite inputs beyond 1e100 are clamped to it. A NaN
  command could then only come from gains so large that products overflow (validated gains
  are merely finite): ArithmeticError is raised rather than a NaN returned.

Every per-step method is plain ``math`` on locals and slots (about 1 us in CPython 3.12;
the period caps add a few multiplications and comparisons).
"""

import math
from typing import Optional

from cdr_control.control.barrier import (ALPHA_FRACTION, ALPHA_MARGIN, CLIP_FRACTION,
                                         TAYLOR_RELATIVE, XI_MAX)
from cdr_control.control.base import (check_gain, check_inputs, clamp_input, ControllerBase,
                                      dt_error, DT_MAX, guard_command, guard_fast_path, GUARD_MAX,
                                      GUARD_RATE, MARGIN_MAX,
                                      MARGIN_RATE, SOFT_STEP_GAIN, SOFT_TARGET_FRACTION,
                                      STEP_ADAPT_GAIN, STEP_RATE_GAIN, YawInterface)

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_log1p = math.log1p

_SECOND_ORDER_INPUTS = ('x1', 'x2', 'y_d', 'y_d_dot', 'dt', 'y_d_ddot', 'nominal_accel')
_SPEED_INPUTS = ('speed', 'desired_speed', 'dt', 'desired_accel', 'nominal_accel')


def guarded_second_order(controller, x1, x2, y_d, y_d_dot, dt, y_d_ddot, nominal_accel) -> float:
    """Refuse non-finite inputs; clamp huge finite ones and run a second-order law's update."""
    check_inputs(_SECOND_ORDER_INPUTS, (x1, x2, y_d, y_d_dot, dt, y_d_ddot, nominal_accel))
    return controller.update(clamp_input(x1), clamp_input(x2), clamp_input(y_d),
                             clamp_input(y_d_dot), dt, clamp_input(y_d_ddot),
                             clamp_input(nominal_accel))


def guarded_speed(controller, speed, desired_speed, dt, desired_accel, nominal_accel) -> float:
    """Refuse non-finite inputs; clamp huge finite ones and run a speed law's update."""
    check_inputs(_SPEED_INPUTS, (speed, desired_speed, dt, desired_accel, nominal_accel))
    return controller.update(clamp_input(speed), clamp_input(desired_speed), dt,
                             clamp_input(desired_accel), clamp_input(nominal_accel))


class SecondOrderASMIBC(ControllerBase):
    """
    ASMIBC for x1' = x2, x2' = f + g u + eta with |x2| < x_bar (paper 30-35, math.md 5.2).

    Parameters
    ----------
    input_gain : float
        g, the input gain of the plant (1/I for the yaw loop), > 0.
    state_bound : float
        x_bar, the bound of x2 (r_bar for the yaw loop), > 0.
    max_input : float
        The actuator limit: the command is saturated to +-max_input, > 0.
    k0 : float
        k0 (k_psi in the yaw loop): gain of the virtual control alpha1 = -k0 z1 + y_d' [1/s].
    k1 : float
        k1 (k_r1): proportional gain on z2 [1/s].
    k3 : float
        k3 (k_r3): adaptive sliding gain, k2 = k3 |z2| / (1 - |z2|/k_h) [1/s].
    k_h : float
        k_h (k_hr): the largest expected |z2|; xi = z2/k_h, |xi| clipped at 0.98.
    gamma : float
        gamma (gamma_r): adaptation rate of eta_hat' = gamma z2 K (paper: 1; 25-40 needed).
    eta_max : float or None
        Bound on |eta_hat| (anti-windup), in units of x2' (e.g. rad/s^2). None (default):
        the actuator's whole authority g max_input, re-read every step.
    k_soft : float
        Gain of the soft-constraint push used while the state is at or beyond the bound [1/s].
    bound_rate : float
        Rate limit of the effective bound after ``set_bound`` [x2 units per second].
    adaptive : bool
        False holds eta_hat at 0 (the paper's "ASMIBC without adaptive compensation").
    wrap_angle : bool
        True wraps z1 = x1 - y_d to [-pi, pi) (x1 an angle, the yaw loop).
    soft_constraint : bool
        Use the soft-constraint fallback beyond the bound (else only the clipped law).
    alpha_margin : float
        Fraction of the bound kept free between the saturation of alpha1 and the bound:
        |alpha1| <= (1 - alpha_margin) x_bar, in (0, 1). 0.04 (the default) is the
        paper-scenario value; at coarse sampling the period caps widen it (module
        docstring).
    alpha_hold : float or None
        While the period caps limit k1 and k3, hold eta_hat for up to this long [s] while
        alpha1 is saturated and the state is still short of it (z2 of the opposite sign to
        alpha1): during a large set-point step z2 then measures the transient, not the
        disturbance (conditional integration on the virtual control). Beyond the saturated
        alpha1 (towards the bound), and once the hold time is used up (a state kept short
        of alpha1 by a wrong estimate), eta_hat adapts as usual. None (the class default)
        never holds; the yaw default is 1.5 s.
    period_caps : bool
        Cap the gains per control period (module docstring): (k1 + k3) T <= 0.15,
        gamma K T^2 <= 0.015, |alpha1| <= (1 - min(10 T, 0.2)) x_bar, k_soft T <= 0.5,
        with T = dt + latency. False: the paper's law at any rate.
    latency : float
        Transport delay [s] beyond about one control period that the caller knows of
        (e.g. a loop run at 100 Hz on odometry 40 ms old); adds to dt in the caps. 0
        (default): the caps assume a command is applied within about two periods. The
        bound guard predicts dt + latency ahead.
    bound_guard : bool or None
        Clamp the command so that the state predicted one period ahead stays inside the
        bound (discrete-time bound keeping, module docstring). None (default): on for the
        adaptive law, off for ``adaptive=False`` ('asmibc_no_adapt', IBC).
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('input_gain', 'k0', 'k1', 'k3', 'k_h', 'gamma', 'eta_max', 'k_soft',
                 'adaptive', 'wrap_angle', 'soft_constraint', 'alpha_hold', 'period_caps',
                 'latency', '_inv_g', '_inv_kh', '_z2', '_alpha', '_alpha_fraction',
                 '_alpha_sat', '_held')

    def __init__(self, input_gain: float = 1.0, state_bound: float = 2.0,
                 max_input: float = 20.0, *, k0: float = 1.0, k1: float = 10.0,
                 k3: float = 5.0, k_h: float = 2.0, gamma: float = 25.0,
                 eta_max: Optional[float] = None, k_soft: float = 100.0,
                 bound_rate: float = 2.0,
                 adaptive: bool = True, wrap_angle: bool = False,
                 soft_constraint: bool = True, alpha_margin: float = ALPHA_MARGIN,
                 alpha_hold: Optional[float] = None, period_caps: bool = True,
                 latency: float = 0.0, bound_guard: Optional[bool] = None,
                 law: str = 'asmibc') -> None:
        super().__init__(law, state_bound, max_input, bound_rate, output_name='max_input',
                         bound_name='state_bound')
        self.bound_guard = bool(adaptive) if bound_guard is None else bool(bound_guard)
        self.alpha_margin = alpha_margin
        self.alpha_hold = 0.0 if alpha_hold is None else check_gain('alpha_hold', alpha_hold)
        self.period_caps = bool(period_caps)
        self.latency = check_gain('latency', latency, 'non-negative')
        self._alpha_sat = False
        self._held = 0.0
        self.input_gain = check_gain('input_gain', input_gain)
        self._inv_g = 1.0 / self.input_gain
        self.k0 = check_gain('k0', k0)
        self.k1 = check_gain('k1', k1)
        self.k3 = check_gain('k3', k3)
        self.k_h = check_gain('k_h', k_h)
        self._inv_kh = 1.0 / self.k_h
        self.gamma = check_gain('gamma', gamma)
        self.eta_max = None if eta_max is None else check_gain('eta_max', eta_max)
        self.k_soft = check_gain('k_soft', k_soft)
        self.adaptive = bool(adaptive)
        self.wrap_angle = bool(wrap_angle)
        self.soft_constraint = bool(soft_constraint)
        self._z2 = 0.0
        self._alpha = 0.0

    @property
    def alpha_margin(self) -> float:
        """Return the free fraction of the bound above the saturation of alpha1."""
        return 1.0 - self._alpha_fraction

    @alpha_margin.setter
    def alpha_margin(self, value: float) -> None:
        m = check_gain('alpha_margin', value)
        if m >= 1.0:
            raise ValueError(f'alpha_margin must be below 1 (got {value!r})')
        self._alpha_fraction = 1.0 - m

    def set_disturbance_estimate(self, value: float) -> bool:
        """Set eta_hat (clipped to +-eta_max); see ``ControllerBase``."""
        super().set_disturbance_estimate(value)
        if not self.adaptive:
            return False
        emax = self.input_gain * self.max_output if self.eta_max is None else self.eta_max
        v = float(value)
        self._eta = emax if v > emax else (-emax if v < -emax else v)
        return True

    def reset(self) -> None:
        """Reset eta_hat to 0 and the effective bound to its target."""
        super().reset()
        self._z2 = 0.0
        self._alpha = 0.0
        self._alpha_sat = False
        self._held = 0.0

    def update(self, x1: float, x2: float, y_d: float, y_d_dot: float, dt: float,
               y_d_ddot: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated command u for one step, then advance eta_hat by dt.

        Parameters
        ----------
        x1 : float
            The measured output (psi for the yaw loop).
        x2 : float
            The measured constrained state (r).
        y_d : float
            The reference of x1 (psi_d).
        y_d_dot : float
            Its derivative (psi_d').
        dt : float
            The time step [s], 0 <= dt <= 1e6 (eta_hat is integrated with explicit Euler).
        y_d_ddot : float
            The reference's second derivative (0 for the paper's runs).
        nominal_accel : float
            f(x), the known part of x2' (0 on the paper's plants).

        Returns
        -------
        float
            u in [-max_input, max_input] (T_r [N m] for the yaw loop).

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        s = x1 + x2 + y_d + y_d_dot + y_d_ddot + nominal_accel
        if s - s != 0.0:
            return self._guarded(x1, x2, y_d, y_d_dot, dt, y_d_ddot, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        ax = x2 if x2 >= 0.0 else -x2
        b = self._bound
        if b != self._bound_target:
            b = self._move_bound(ax, dt)
        z1 = x1 - y_d
        if self.wrap_angle and not -_PI <= z1 < _PI:
            z1 = (z1 + _PI) % _TWO_PI - _PI
        lim = CLIP_FRACTION * b
        if ax < lim:
            xc = x2
            violated = False
        else:
            xc = lim if x2 > 0.0 else -lim
            violated = True
        b2 = b * b
        inv_k = (b2 - xc * xc) / b2
        k0 = self.k0
        k1 = self.k1
        k3 = self.k3
        frac = self._alpha_fraction
        period = dt + self.latency
        caps = self.period_caps and period > 0.0
        limited = False
        if caps:
            # Gains per control period (docs/delay.md): (k1 + k3) T <= STEP_RATE_GAIN and a
            # margin of MARGIN_RATE T (at most MARGIN_MAX) of the bound above the saturation
            # of alpha1, T = dt + latency.
            kp = k1 + k3
            if kp * period > STEP_RATE_GAIN:
                scale = STEP_RATE_GAIN / (kp * period)
                k1 *= scale
                k3 *= scale
                limited = True
            f = MARGIN_RATE * period
            f = 1.0 - (f if f < MARGIN_MAX else MARGIN_MAX)
            if f < frac:
                frac = f
        alim = frac * b
        alpha = y_d_dot - k0 * z1
        if alpha > alim:
            alpha = alim
            z2 = xc - alpha
            l1_term = 0.0
            alpha_sat = True
        elif alpha < -alim:
            alpha = -alim
            z2 = xc - alpha
            l1_term = 0.0
            alpha_sat = True
        else:
            alpha_sat = False
            z2 = xc - alpha
            alpha_dot = y_d_ddot - k0 * (xc - y_d_dot)
            if alpha_dot == 0.0:
                l1_term = 0.0
            elif -TAYLOR_RELATIVE * b < z2 < TAYLOR_RELATIVE * b:
                d = b2 - alpha * alpha
                l1_term = (b2 / d + z2 * alpha * b2 / (d * d)) * alpha_dot * inv_k
            else:
                # l1 = (b/(2 z2)) ln[(b + x)(b - a)/((b - x)(b + a))], one log1p, exact form.
                l1_term = (b / (2.0 * z2) * _log1p(2.0 * b * z2 / ((b - xc) * (b + alpha)))
                           * alpha_dot * inv_k)
        az2 = z2 if z2 >= 0.0 else -z2
        xi = az2 * self._inv_kh
        if xi > XI_MAX:
            xi = XI_MAX
        slide = k3 / (1.0 - xi)
        eta = self._eta
        u_raw = (l1_term - (k1 + slide) * z2 - nominal_accel - eta
                 - z1 * inv_k) * self._inv_g
        if violated and self.soft_constraint:
            ks = self.k_soft
            if caps and ks * period > SOFT_STEP_GAIN:
                ks = SOFT_STEP_GAIN / period
            if x2 > 0.0:
                push = (-nominal_accel - eta
                        - ks * (x2 - SOFT_TARGET_FRACTION * b)) * self._inv_g
                if push < u_raw:
                    u_raw = push
            else:
                push = (-nominal_accel - eta
                        - ks * (x2 + SOFT_TARGET_FRACTION * b)) * self._inv_g
                if push > u_raw:
                    u_raw = push
        umax = self.max_output
        if u_raw > umax:
            u = umax
            sat = 1
        elif u_raw < -umax:
            u = -umax
            sat = -1
        elif u_raw == u_raw:
            u = u_raw
            sat = 0
        else:
            raise ArithmeticError('non-finite command: are the gains absurdly large?')
        limdir = sat
        if self.bound_guard:
            # Discrete-time bound keeping (module docstring): the one-period prediction of
            # x2 with the law's own model stays within the guard level (base.guard_fast_path
            # for the common case where nothing can bind, base.guard_command for the rest).
            gain = self.input_gain
            if not guard_fast_path(self, x2, u, dt, period, gain, b):
                f = GUARD_RATE * period
                u, gdir = guard_command(self, x2, u, dt, self.latency, gain,
                                        1.0 - (f if f < GUARD_MAX else GUARD_MAX),
                                        nominal_accel + eta)
                if gdir:
                    sat = 1 if u >= umax else (-1 if u <= -umax else 0)
                    limdir = sat if sat else gdir
        if limited and alpha_sat and (z2 > 0.0) != (alpha > 0.0):
            # Rate gains capped by the period, alpha1 saturated and the state still short of
            # it: for alpha_hold seconds z2 is taken as the transient of a large step, not
            # the disturbance (conditional integration on the virtual control); after that
            # it is adapted on as usual.
            held = self._held + dt
            self._held = held
            hold = violated or held <= self.alpha_hold
        else:
            self._held = 0.0
            hold = violated
        if self.adaptive and not hold:
            # eta_hat' = gamma z2 K (gamma K dt^2 <= STEP_ADAPT_GAIN per control period);
            # conditional integration against the saturation.
            gamma = self.gamma
            d_eta = gamma * z2 * dt / inv_k
            if caps and gamma * period * period > STEP_ADAPT_GAIN * inv_k:
                d_eta = STEP_ADAPT_GAIN / (period * period) * z2 * dt
            if limdir == 0 or (d_eta > 0.0) == (limdir > 0):
                eta += d_eta
                emax = self.eta_max
                if emax is None:
                    emax = self.input_gain * umax
                if eta > emax:
                    eta = emax
                elif eta < -emax:
                    eta = -emax
                self._eta = eta
        self._err = z1
        self._z2 = z2
        self._alpha = alpha
        self._alpha_sat = alpha_sat
        self._state = x2
        self._k2 = slide * az2
        self._u = u
        self._sat = sat
        self._violated = violated
        return u

    #: The second-order law under its own name (``YawInterface.update`` calls it).
    step = update

    _guarded = guarded_second_order

    def diagnostics(self) -> dict:
        """
        Return the last step's values; see ``ControllerBase.diagnostics``.

        Returns
        -------
        dict
            The common keys plus ``rate_error`` (z2), ``virtual_control`` (alpha1, r_d in
            the yaw loop), ``virtual_control_saturated`` (alpha1 at its saturation, the
            0.96 x_bar of ``alpha_margin`` or less at coarse sampling) and ``barrier_gain``
            (K at the clipped state).

        """
        out = super().diagnostics()
        b = self._bound
        x = min(abs(self._state), CLIP_FRACTION * b)
        out['rate_error'] = self._z2
        out['virtual_control'] = self._alpha
        out['virtual_control_saturated'] = self._alpha_sat
        out['barrier_gain'] = b * b / (b * b - x * x)
        out.update(self.guard_diagnostics())
        return out


class SpeedASMIBC(ControllerBase):
    """
    ASMIBC for the surge speed u' = f + F/m + eta with |u| < u_bar (paper 36, math.md 5.4).

    Parameters
    ----------
    mass : float
        m, the mass the controller assumes [kg], > 0.
    speed_bound : float
        u_bar, the speed bound [m/s], > 0. The desired speed is saturated at 0.96 u_bar.
    max_thrust : float
        The actuator limit: F_u is saturated to +-max_thrust [N], > 0.
    k1 : float
        k_u1: proportional gain on e_u = u - u_d [1/s].
    k3 : float
        k_u3: adaptive sliding gain, k_u2 = k_u3 |e_u| / (1 - |e_u|/k_h) [1/s].
    k_h : float
        k_hu: the largest expected |e_u| [m/s]; |e_u|/k_h is clipped at 0.98.
    gamma : float
        gamma_u: adaptation rate of eta_hat' = gamma e_u K.
    eta_max : float or None
        Bound on |eta_hat| (anti-windup) [m/s^2]. None (default): the actuator's whole
        authority max_thrust / m, re-read every step.
    k_soft : float
        Gain of the soft-constraint push used while |u| is at or beyond the bound [1/s].
    bound_rate : float
        Rate limit of the effective bound after ``set_bound`` [m/s per second].
    adaptive : bool
        False holds eta_hat at 0 ("ASMIBC without adaptive compensation").
    soft_constraint : bool
        Use the soft-constraint fallback beyond the bound (else only the clipped law).
    period_caps : bool
        Cap the gains per control period: (k1 + k3) T <= 0.15, gamma K T^2 <= 0.015,
        k_soft T <= 0.5, T = dt + latency (see the module docstring). False: the paper's
        law at any rate.
    latency : float
        Transport delay [s] beyond about one control period; adds to dt in the caps and to
        the bound guard's horizon.
    bound_guard : bool or None
        Clamp F_u so that the speed predicted one period ahead stays inside the bound
        (module docstring). None (default): on for the adaptive law, off otherwise.
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('mass', 'k1', 'k3', 'k_h', 'gamma', 'eta_max', 'k_soft', 'adaptive',
                 'soft_constraint', 'period_caps', 'latency', '_inv_kh', '_desired', '_e')

    def __init__(self, mass: float = 6.5, speed_bound: float = 2.5, max_thrust: float = 25.0,
                 *, k1: float = 10.0, k3: float = 5.0, k_h: float = 2.5, gamma: float = 30.0,
                 eta_max: Optional[float] = None, k_soft: float = 100.0,
                 bound_rate: float = 2.0,
                 adaptive: bool = True, soft_constraint: bool = True,
                 period_caps: bool = True, latency: float = 0.0,
                 bound_guard: Optional[bool] = None, law: str = 'asmibc') -> None:
        super().__init__(law, speed_bound, max_thrust, bound_rate, output_name='max_thrust',
                         bound_name='speed_bound')
        self.bound_guard = bool(adaptive) if bound_guard is None else bool(bound_guard)
        self.period_caps = bool(period_caps)
        self.latency = check_gain('latency', latency, 'non-negative')
        self.mass = check_gain('mass', mass)
        self.k1 = check_gain('k1', k1)
        self.k3 = check_gain('k3', k3)
        self.k_h = check_gain('k_h', k_h)
        self._inv_kh = 1.0 / self.k_h
        self.gamma = check_gain('gamma', gamma)
        self.eta_max = None if eta_max is None else check_gain('eta_max', eta_max)
        self.k_soft = check_gain('k_soft', k_soft)
        self.adaptive = bool(adaptive)
        self.soft_constraint = bool(soft_constraint)
        self._desired = 0.0
        self._e = 0.0

    def update(self, speed: float, desired_speed: float, dt: float,
               desired_accel: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated surge force F_u for one step, then advance eta_hat by dt.

        Parameters
        ----------
        speed : float
            The measured surge speed u [m/s].
        desired_speed : float
            u_d [m/s] (saturated at +-0.96 u_bar, with u_d' := 0 while saturated).
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        desired_accel : float
            u_d' [m/s^2] (0 for piecewise-constant u_d, the paper's case).
        nominal_accel : float
            f, the known part of u' [m/s^2] (e.g. modelled drag; 0 on the ground).

        Returns
        -------
        float
            F_u [N] in [-max_thrust, max_thrust].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        s = speed + desired_speed + desired_accel + nominal_accel
        if s - s != 0.0:
            return self._guarded(speed, desired_speed, dt, desired_accel, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        ax = speed if speed >= 0.0 else -speed
        b = self._bound
        if b != self._bound_target:
            b = self._move_bound(ax, dt)
        lim = CLIP_FRACTION * b
        if ax < lim:
            xc = speed
            violated = False
        else:
            xc = lim if speed > 0.0 else -lim
            violated = True
        b2 = b * b
        inv_k = (b2 - xc * xc) / b2
        alim = ALPHA_FRACTION * b
        ud = desired_speed
        if ud > alim:
            ud = alim
            l1_term = 0.0
            e = xc - ud
        elif ud < -alim:
            ud = -alim
            l1_term = 0.0
            e = xc - ud
        else:
            e = xc - ud
            if desired_accel == 0.0:
                l1_term = 0.0
            elif -TAYLOR_RELATIVE * b < e < TAYLOR_RELATIVE * b:
                d = b2 - ud * ud
                l1_term = (b2 / d + e * ud * b2 / (d * d)) * desired_accel * inv_k
            else:
                l1_term = (b / (2.0 * e) * _log1p(2.0 * b * e / ((b - xc) * (b + ud)))
                           * desired_accel * inv_k)
        k1 = self.k1
        k3 = self.k3
        period = dt + self.latency
        caps = self.period_caps and period > 0.0
        if caps:
            kp = k1 + k3
            if kp * period > STEP_RATE_GAIN:
                scale = STEP_RATE_GAIN / (kp * period)
                k1 *= scale
                k3 *= scale
        ae = e if e >= 0.0 else -e
        xi = ae * self._inv_kh
        if xi > XI_MAX:
            xi = XI_MAX
        slide = k3 / (1.0 - xi)
        eta = self._eta
        m = self.mass
        f_raw = (l1_term - (k1 + slide) * e - nominal_accel - eta) * m
        if violated and self.soft_constraint:
            ks = self.k_soft
            if caps and ks * period > SOFT_STEP_GAIN:
                ks = SOFT_STEP_GAIN / period
            if speed > 0.0:
                push = (-nominal_accel - eta
                        - ks * (speed - SOFT_TARGET_FRACTION * b)) * m
                if push < f_raw:
                    f_raw = push
            else:
                push = (-nominal_accel - eta
                        - ks * (speed + SOFT_TARGET_FRACTION * b)) * m
                if push > f_raw:
                    f_raw = push
        fmax = self.max_output
        if f_raw > fmax:
            f = fmax
            sat = 1
        elif f_raw < -fmax:
            f = -fmax
            sat = -1
        elif f_raw == f_raw:
            f = f_raw
            sat = 0
        else:
            raise ArithmeticError('non-finite command: are the gains absurdly large?')
        limdir = sat
        if self.bound_guard:
            # Discrete-time bound keeping (base.guard_fast_path, base.guard_command).
            gain = 1.0 / m
            if not guard_fast_path(self, speed, f, dt, period, gain, b):
                g = GUARD_RATE * period
                f, gdir = guard_command(self, speed, f, dt, self.latency, gain,
                                        1.0 - (g if g < GUARD_MAX else GUARD_MAX),
                                        nominal_accel + eta)
                if gdir:
                    sat = 1 if f >= fmax else (-1 if f <= -fmax else 0)
                    limdir = sat if sat else gdir
        if self.adaptive and not violated:
            gamma = self.gamma
            d_eta = gamma * e * dt / inv_k
            if caps and gamma * period * period > STEP_ADAPT_GAIN * inv_k:
                d_eta = STEP_ADAPT_GAIN / (period * period) * e * dt
            if limdir == 0 or (d_eta > 0.0) == (limdir > 0):
                eta += d_eta
                emax = self.eta_max
                if emax is None:
                    emax = fmax / m
                if eta > emax:
                    eta = emax
                elif eta < -emax:
                    eta = -emax
                self._eta = eta
        self._err = speed - desired_speed
        self._e = e
        self._desired = ud
        self._state = speed
        self._k2 = slide * ae
        self._u = f
        self._sat = sat
        self._violated = violated
        return f

    _guarded = guarded_speed

    def set_disturbance_estimate(self, value: float) -> bool:
        """Set eta_hat (clipped to +-eta_max); see ``ControllerBase``."""
        super().set_disturbance_estimate(value)
        if not self.adaptive:
            return False
        emax = self.max_output / self.mass if self.eta_max is None else self.eta_max
        v = float(value)
        self._eta = emax if v > emax else (-emax if v < -emax else v)
        return True

    def reset(self) -> None:
        """Reset eta_hat to 0 and the effective bound to its target."""
        super().reset()
        self._desired = 0.0
        self._e = 0.0

    def diagnostics(self) -> dict:
        """
        Return the last step's values; see ``ControllerBase.diagnostics``.

        Returns
        -------
        dict
            The common keys (``tracking_error`` is u - u_d as measured) plus
            ``desired_speed`` (u_d after its saturation at 0.96 u_bar), ``barrier_error``
            (e_u = u - u_d at the clipped state, what the law uses) and ``barrier_gain`` (K).

        """
        out = super().diagnostics()
        b = self._bound
        x = min(abs(self._state), CLIP_FRACTION * b)
        out['desired_speed'] = self._desired
        out['barrier_error'] = self._e
        out['barrier_gain'] = b * b / (b * b - x * x)
        out.update(self.guard_diagnostics())
        return out


class YawASMIBC(YawInterface, SecondOrderASMIBC):
    """
    ASMIBC yaw loop: ``SecondOrderASMIBC`` with x1 = psi, x2 = r, g = 1/I (math.md 5.3).

    Construct it with ``input_gain = 1/I`` and ``wrap_angle=True`` (``make_yaw_controller``
    does), then call ``update(yaw, yaw_rate, desired_yaw, desired_yaw_rate, dt)``.
    """

    __slots__ = ()
