# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
The baselines the paper compares ASMIBC with: IBC, SMC and PID (math.md 5.1, 5.4, 5.5).

* IBC (traditional integral barrier control, math.md 5.1 with eta unknown = 0)::

      u = (1/g) [-k1 z2 - f - z1/K + l1 alpha1'/K]      (speed: F = m(-k_u1 e_u - f + l_u u_d'/K))

  It is ASMIBC with k3 = 0 and no adaptation, so it subclasses the ASMIBC classes (one law,
  one implementation), keeping their guards (clip, alpha1 saturation, soft fallback) and
  their caps per control period (docs/delay.md).
* SMC, second order: s = (x2 - y_d') + c z1,
  ``u = (1/g)(-f + y_d'' - c (x2 - y_d') - lam s - k_s sat(s/phi))``;
  speed: ``F = m(-f + u_d' - lam e - k_s sat(e/phi))``.
* PID, second order: ``u = (1/g)(-f - k_p z1 - k_i int z1 - k_d (x2 - y_d'))``;
  speed (PI, D optional): ``F = m(-f + u_d' - k_p e - k_i int e - k_d e_f')`` with e_f' a
  dirty derivative (time constant 20 ms).

SMC and PID are the paper's baselines as written, in continuous time: they have no caps per
control period (``cdr_sim.delay_study`` shows what that costs at 40 Hz). They know nothing
of the bound: they only report it (``bound_margin``, ``bound_violated``) so that the
reproduction can show how they fare. The PID integral has the same anti-windup as eta_hat:
conditional integration against the saturation and |k_i int| <= g max_input (the integral
alone can never ask for more than the actuator has).
``disturbance_estimate`` of the PID is k_i int z1, the integral's estimate of eta.
"""

import math

from cdr_control.control.asmibc import (guarded_second_order, guarded_speed, SecondOrderASMIBC,
                                        SpeedASMIBC)
from cdr_control.control.barrier import ALPHA_MARGIN, CLIP_FRACTION
from cdr_control.control.base import (check_gain, ControllerBase,
                                      dt_error, DT_MAX, YawInterface)

_PI = math.pi
_TWO_PI = 2.0 * math.pi


class SecondOrderIBC(SecondOrderASMIBC):
    """
    Traditional IBC for x1' = x2, x2' = f + g u + eta, eta unknown (math.md 5.1).

    Parameters
    ----------
    input_gain : float
        g (1/I for the yaw loop), > 0.
    state_bound : float
        x_bar, the bound of x2, > 0.
    max_input : float
        The actuator limit, > 0.
    k0 : float
        k0 (k_psi): gain of alpha1 = -k0 z1 + y_d' [1/s].
    k1 : float
        k1 (k_r1): gain on z2 [1/s].
    k_soft : float
        Gain of the soft-constraint push beyond the bound [1/s].
    bound_rate : float
        Rate limit of the effective bound after ``set_bound``.
    wrap_angle : bool
        Wrap z1 to [-pi, pi) (yaw loop).
    soft_constraint : bool
        Use the soft-constraint fallback beyond the bound.
    alpha_margin : float
        Free fraction of the bound above the saturation of alpha1, in (0, 1).
    period_caps : bool
        Cap k1, k_soft and the margin of alpha1 per control period (see
        ``SecondOrderASMIBC``).
    latency : float
        Transport delay [s] beyond about one control period; adds to dt in the caps.
    bound_guard : bool
        The discrete-time bound guard of ASMIBC (``cdr_control.control.asmibc``); off by
        default: IBC is the paper's baseline.
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ()

    def __init__(self, input_gain: float = 1.0, state_bound: float = 2.0,
                 max_input: float = 20.0, *, k0: float = 1.0, k1: float = 10.0,
                 k_soft: float = 100.0, bound_rate: float = 2.0, wrap_angle: bool = False,
                 soft_constraint: bool = True, alpha_margin: float = ALPHA_MARGIN,
                 period_caps: bool = True, latency: float = 0.0, bound_guard: bool = False,
                 law: str = 'ibc') -> None:
        super().__init__(input_gain, state_bound, max_input, k0=k0, k1=k1, k_soft=k_soft,
                         bound_rate=bound_rate, adaptive=False, wrap_angle=wrap_angle,
                         soft_constraint=soft_constraint, alpha_margin=alpha_margin,
                         period_caps=period_caps, latency=latency, bound_guard=bound_guard,
                         law=law)
        self.k3 = 0.0


class SpeedIBC(SpeedASMIBC):
    """
    Traditional IBC for the surge speed: F = m(-k_u1 e_u - f + l_u u_d'/K) (math.md 5.4).

    Parameters
    ----------
    mass : float
        m [kg], > 0.
    speed_bound : float
        u_bar [m/s], > 0.
    max_thrust : float
        The actuator limit [N], > 0.
    k1 : float
        k_u1: gain on e_u [1/s].
    k_soft : float
        Gain of the soft-constraint push beyond the bound [1/s].
    bound_rate : float
        Rate limit of the effective bound after ``set_bound``.
    soft_constraint : bool
        Use the soft-constraint fallback beyond the bound.
    period_caps : bool
        Cap k1 and k_soft per control period (see ``cdr_control.control.asmibc``).
    latency : float
        Transport delay [s] beyond about one control period; adds to dt in the caps.
    bound_guard : bool
        The discrete-time bound guard of ASMIBC (``cdr_control.control.asmibc``); off by
        default: IBC is the paper's baseline.
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ()

    def __init__(self, mass: float = 6.5, speed_bound: float = 2.5, max_thrust: float = 25.0,
                 *, k1: float = 10.0, k_soft: float = 100.0, bound_rate: float = 2.0,
                 soft_constraint: bool = True, period_caps: bool = True,
                 latency: float = 0.0, bound_guard: bool = False, law: str = 'ibc') -> None:
        super().__init__(mass, speed_bound, max_thrust, k1=k1, k_soft=k_soft,
                         bound_rate=bound_rate, adaptive=False,
                         soft_constraint=soft_constraint, period_caps=period_caps,
                         latency=latency, bound_guard=bound_guard, law=law)
        self.k3 = 0.0


class _Baseline(ControllerBase):
    """Bound bookkeeping of a law that does not use the bound (SMC, PID)."""

    __slots__ = ()

    def _track_bound(self, ax: float, dt: float) -> bool:
        b = self._bound
        if b != self._bound_target:
            b = self._move_bound(ax, dt)
        return ax >= CLIP_FRACTION * b


class SecondOrderSMC(_Baseline):
    """
    Sliding-mode control of x1' = x2, x2' = f + g u + eta (math.md 5.5).

    Parameters
    ----------
    input_gain : float
        g (1/I for the yaw loop), > 0.
    state_bound : float
        x_bar, only reported (SMC does not use it), > 0.
    max_input : float
        The actuator limit, > 0.
    c : float
        Slope of the sliding surface s = (x2 - y_d') + c z1 [1/s].
    lam : float
        lambda, the proportional reaching gain on s [1/s].
    k_s : float
        K_s, the switching gain [units of x2'].
    phi : float
        Boundary-layer width of sat(s/phi) [units of x2].
    bound_rate : float
        Rate limit of the reported bound after ``set_bound``.
    wrap_angle : bool
        Wrap z1 to [-pi, pi) (yaw loop).
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('input_gain', 'c', 'lam', 'k_s', 'phi', 'wrap_angle', '_inv_g', '_inv_phi',
                 '_s')

    def __init__(self, input_gain: float = 1.0, state_bound: float = 2.0,
                 max_input: float = 20.0, *, c: float = 1.0, lam: float = 2.0,
                 k_s: float = 1.0, phi: float = 0.1, bound_rate: float = 2.0,
                 wrap_angle: bool = False, law: str = 'smc') -> None:
        super().__init__(law, state_bound, max_input, bound_rate, output_name='max_input',
                         bound_name='state_bound')
        self.input_gain = check_gain('input_gain', input_gain)
        self._inv_g = 1.0 / self.input_gain
        self.c = check_gain('c', c)
        self.lam = check_gain('lam', lam)
        self.k_s = check_gain('k_s', k_s)
        self.phi = check_gain('phi', phi)
        self._inv_phi = 1.0 / self.phi
        self.wrap_angle = bool(wrap_angle)
        self._s = 0.0

    def update(self, x1: float, x2: float, y_d: float, y_d_dot: float, dt: float,
               y_d_ddot: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated command u for one step.

        Parameters
        ----------
        x1 : float
            The measured output (psi).
        x2 : float
            The measured state x2 (r).
        y_d : float
            The reference of x1.
        y_d_dot : float
            Its derivative.
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        y_d_ddot : float
            The reference's second derivative.
        nominal_accel : float
            f(x), the known part of x2'.

        Returns
        -------
        float
            u in [-max_input, max_input].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        t = x1 + x2 + y_d + y_d_dot + y_d_ddot + nominal_accel
        if t - t != 0.0:
            return self._guarded(x1, x2, y_d, y_d_dot, dt, y_d_ddot, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        violated = self._track_bound(x2 if x2 >= 0.0 else -x2, dt)
        z1 = x1 - y_d
        if self.wrap_angle and not -_PI <= z1 < _PI:
            z1 = (z1 + _PI) % _TWO_PI - _PI
        ed = x2 - y_d_dot
        c = self.c
        s = ed + c * z1
        q = s * self._inv_phi
        if q > 1.0:
            q = 1.0
        elif q < -1.0:
            q = -1.0
        u_raw = (y_d_ddot - nominal_accel - c * ed - self.lam * s - self.k_s * q) * self._inv_g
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
        self._err = z1
        self._s = s
        self._state = x2
        self._u = u
        self._sat = sat
        self._violated = violated
        return u

    #: The second-order law under its own name (``YawInterface.update`` calls it).
    step = update

    _guarded = guarded_second_order

    def reset(self) -> None:
        """Reset the step values (SMC has no internal state)."""
        super().reset()
        self._s = 0.0

    def diagnostics(self) -> dict:
        """
        Return the last step's values; see ``ControllerBase.diagnostics``.

        Returns
        -------
        dict
            The common keys plus ``sliding_surface`` (s).

        """
        out = super().diagnostics()
        out['sliding_surface'] = self._s
        return out


class SecondOrderPID(_Baseline):
    """
    PID control of x1' = x2, x2' = f + g u + eta (math.md 5.5), with anti-windup.

    Parameters
    ----------
    input_gain : float
        g (1/I for the yaw loop), > 0.
    state_bound : float
        x_bar, only reported (PID does not use it), > 0.
    max_input : float
        The actuator limit, > 0.
    k_p : float
        K_p, proportional gain on z1 [1/s^2], > 0.
    k_i : float
        K_i, integral gain on z1 [1/s^3], >= 0.
    k_d : float
        K_d, derivative gain on x2 - y_d' [1/s], >= 0.
    bound_rate : float
        Rate limit of the reported bound after ``set_bound``.
    wrap_angle : bool
        Wrap z1 to [-pi, pi) (yaw loop).
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('input_gain', 'k_p', 'k_i', 'k_d', 'wrap_angle', '_inv_g', '_integral')

    def __init__(self, input_gain: float = 1.0, state_bound: float = 2.0,
                 max_input: float = 20.0, *, k_p: float = 3.0, k_i: float = 1.0,
                 k_d: float = 3.0, bound_rate: float = 2.0, wrap_angle: bool = False,
                 law: str = 'pid') -> None:
        super().__init__(law, state_bound, max_input, bound_rate, output_name='max_input',
                         bound_name='state_bound')
        self.input_gain = check_gain('input_gain', input_gain)
        self._inv_g = 1.0 / self.input_gain
        self.k_p = check_gain('k_p', k_p)
        self.k_i = check_gain('k_i', k_i, 'non-negative')
        self.k_d = check_gain('k_d', k_d, 'non-negative')
        self.wrap_angle = bool(wrap_angle)
        self._integral = 0.0

    def update(self, x1: float, x2: float, y_d: float, y_d_dot: float, dt: float,
               y_d_ddot: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated command u for one step, then integrate z1 by dt.

        Parameters
        ----------
        x1 : float
            The measured output (psi).
        x2 : float
            The measured state x2 (r).
        y_d : float
            The reference of x1.
        y_d_dot : float
            Its derivative.
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        y_d_ddot : float
            Unused by the PID (kept for the common interface).
        nominal_accel : float
            f(x), the known part of x2'.

        Returns
        -------
        float
            u in [-max_input, max_input].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        t = x1 + x2 + y_d + y_d_dot + y_d_ddot + nominal_accel
        if t - t != 0.0:
            return self._guarded(x1, x2, y_d, y_d_dot, dt, y_d_ddot, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        violated = self._track_bound(x2 if x2 >= 0.0 else -x2, dt)
        z1 = x1 - y_d
        if self.wrap_angle and not -_PI <= z1 < _PI:
            z1 = (z1 + _PI) % _TWO_PI - _PI
        integral = self._integral
        k_i = self.k_i
        u_raw = (-nominal_accel - self.k_p * z1 - k_i * integral
                 - self.k_d * (x2 - y_d_dot)) * self._inv_g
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
        d_int = z1 * dt
        if k_i > 0.0 and (sat == 0 or (d_int > 0.0) == (sat > 0)):
            integral += d_int
            # |k_i * integral| <= g * max_input (all the actuator can give).
            imax = self.input_gain * umax / k_i
            if integral > imax:
                integral = imax
            elif integral < -imax:
                integral = -imax
            self._integral = integral
            self._eta = k_i * integral
        self._err = z1
        self._state = x2
        self._u = u
        self._sat = sat
        self._violated = violated
        return u

    #: The second-order law under its own name (``YawInterface.update`` calls it).
    step = update

    _guarded = guarded_second_order

    def reset(self) -> None:
        """Reset the integral to 0."""
        super().reset()
        self._integral = 0.0

    def diagnostics(self) -> dict:
        """
        Return the last step's values; see ``ControllerBase.diagnostics``.

        Returns
        -------
        dict
            The common keys plus ``integral`` (int z1).

        """
        out = super().diagnostics()
        out['integral'] = self._integral
        return out


class SpeedSMC(_Baseline):
    """
    Sliding-mode speed control: F = m(-f + u_d' - lam e - k_s sat(e/phi)) (math.md 5.5).

    Parameters
    ----------
    mass : float
        m [kg], > 0.
    speed_bound : float
        u_bar, only reported [m/s], > 0.
    max_thrust : float
        The actuator limit [N], > 0.
    lam : float
        lambda, the proportional gain on e = u - u_d [1/s].
    k_s : float
        K_s, the switching gain [m/s^2].
    phi : float
        Boundary-layer width of sat(e/phi) [m/s].
    bound_rate : float
        Rate limit of the reported bound after ``set_bound``.
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('mass', 'lam', 'k_s', 'phi', '_inv_phi')

    def __init__(self, mass: float = 6.5, speed_bound: float = 2.5, max_thrust: float = 25.0,
                 *, lam: float = 5.0, k_s: float = 1.0, phi: float = 0.1,
                 bound_rate: float = 2.0, law: str = 'smc') -> None:
        super().__init__(law, speed_bound, max_thrust, bound_rate, output_name='max_thrust',
                         bound_name='speed_bound')
        self.mass = check_gain('mass', mass)
        self.lam = check_gain('lam', lam)
        self.k_s = check_gain('k_s', k_s)
        self.phi = check_gain('phi', phi)
        self._inv_phi = 1.0 / self.phi

    def update(self, speed: float, desired_speed: float, dt: float,
               desired_accel: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated surge force F_u for one step.

        Parameters
        ----------
        speed : float
            The measured surge speed u [m/s].
        desired_speed : float
            u_d [m/s].
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        desired_accel : float
            u_d' [m/s^2].
        nominal_accel : float
            f, the known part of u' [m/s^2].

        Returns
        -------
        float
            F_u [N] in [-max_thrust, max_thrust].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        t = speed + desired_speed + desired_accel + nominal_accel
        if t - t != 0.0:
            return self._guarded(speed, desired_speed, dt, desired_accel, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        violated = self._track_bound(speed if speed >= 0.0 else -speed, dt)
        e = speed - desired_speed
        q = e * self._inv_phi
        if q > 1.0:
            q = 1.0
        elif q < -1.0:
            q = -1.0
        f_raw = (desired_accel - nominal_accel - self.lam * e - self.k_s * q) * self.mass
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
        self._err = e
        self._state = speed
        self._u = f
        self._sat = sat
        self._violated = violated
        return f

    _guarded = guarded_speed


class SpeedPID(_Baseline):
    """
    PI(D) speed control with anti-windup: F = m(-f + u_d' - k_p e - k_i int e - k_d e_f').

    Parameters
    ----------
    mass : float
        m [kg], > 0.
    speed_bound : float
        u_bar, only reported [m/s], > 0.
    max_thrust : float
        The actuator limit [N], > 0.
    k_p : float
        K_p, proportional gain on e = u - u_d [1/s], > 0.
    k_i : float
        K_i, integral gain [1/s^2], >= 0.
    k_d : float
        K_d, derivative gain on the filtered de/dt (default 0: PI) [-], >= 0.
    derivative_time_constant : float
        Time constant of the dirty derivative of e [s], > 0.
    bound_rate : float
        Rate limit of the reported bound after ``set_bound``.
    law : str
        The name reported in the diagnostics.

    """

    __slots__ = ('mass', 'k_p', 'k_i', 'k_d', 'derivative_time_constant', '_integral',
                 '_e_filt', '_started')

    def __init__(self, mass: float = 6.5, speed_bound: float = 2.5, max_thrust: float = 25.0,
                 *, k_p: float = 5.0, k_i: float = 5.0, k_d: float = 0.0,
                 derivative_time_constant: float = 0.02, bound_rate: float = 2.0,
                 law: str = 'pid') -> None:
        super().__init__(law, speed_bound, max_thrust, bound_rate, output_name='max_thrust',
                         bound_name='speed_bound')
        self.mass = check_gain('mass', mass)
        self.k_p = check_gain('k_p', k_p)
        self.k_i = check_gain('k_i', k_i, 'non-negative')
        self.k_d = check_gain('k_d', k_d, 'non-negative')
        self.derivative_time_constant = check_gain('derivative_time_constant',
                                                   derivative_time_constant)
        self._integral = 0.0
        self._e_filt = 0.0
        self._started = False

    def update(self, speed: float, desired_speed: float, dt: float,
               desired_accel: float = 0.0, nominal_accel: float = 0.0) -> float:
        """
        Return the saturated surge force F_u for one step, then integrate e by dt.

        Parameters
        ----------
        speed : float
            The measured surge speed u [m/s].
        desired_speed : float
            u_d [m/s].
        dt : float
            The time step [s], 0 <= dt <= 1e6.
        desired_accel : float
            u_d' [m/s^2] (feed-forward).
        nominal_accel : float
            f, the known part of u' [m/s^2].

        Returns
        -------
        float
            F_u [N] in [-max_thrust, max_thrust].

        Raises
        ------
        ValueError
            If an input is not finite or dt is out of range.

        """
        t = speed + desired_speed + desired_accel + nominal_accel
        if t - t != 0.0:
            return self._guarded(speed, desired_speed, dt, desired_accel, nominal_accel)
        if not 0.0 <= dt <= DT_MAX:
            raise dt_error(dt)
        violated = self._track_bound(speed if speed >= 0.0 else -speed, dt)
        e = speed - desired_speed
        k_d = self.k_d
        if k_d > 0.0:
            if not self._started:
                self._e_filt = e
                self._started = True
            # Dirty derivative (e - e_f)/tau, e_f' = (e - e_f)/tau, exact-decay update.
            tau = self.derivative_time_constant
            e_dot = (e - self._e_filt) / tau
            self._e_filt = e - (e - self._e_filt) * math.exp(-dt / tau)
        else:
            e_dot = 0.0
        integral = self._integral
        k_i = self.k_i
        f_raw = (desired_accel - nominal_accel - self.k_p * e - k_i * integral
                 - k_d * e_dot) * self.mass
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
        d_int = e * dt
        if k_i > 0.0 and (sat == 0 or (d_int > 0.0) == (sat > 0)):
            integral += d_int
            imax = fmax / (self.mass * k_i)
            if integral > imax:
                integral = imax
            elif integral < -imax:
                integral = -imax
            self._integral = integral
            self._eta = k_i * integral
        self._err = e
        self._state = speed
        self._u = f
        self._sat = sat
        self._violated = violated
        return f

    _guarded = guarded_speed

    def reset(self) -> None:
        """Reset the integral and the derivative filter."""
        super().reset()
        self._integral = 0.0
        self._e_filt = 0.0
        self._started = False

    def diagnostics(self) -> dict:
        """
        Return the last step's values; see ``ControllerBase.diagnostics``.

        Returns
        -------
        dict
            The common keys plus ``integral`` (int e).

        """
        out = super().diagnostics()
        out['integral'] = self._integral
        return out


class YawIBC(YawInterface, SecondOrderIBC):
    """IBC yaw loop: ``SecondOrderIBC`` with the yaw signature (``make_yaw_controller``)."""

    __slots__ = ()


class YawSMC(YawInterface, SecondOrderSMC):
    """SMC yaw loop: ``SecondOrderSMC`` with the yaw signature (``make_yaw_controller``)."""

    __slots__ = ()


class YawPID(YawInterface, SecondOrderPID):
    """PID yaw loop: ``SecondOrderPID`` with the yaw signature (``make_yaw_controller``)."""

    __slots__ = ()
