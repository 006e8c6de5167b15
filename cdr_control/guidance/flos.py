"""
FLOS: fast line-of-sight guidance with the FESO side-slip observer (paper 13-17).

math.md section 3, FLOS. The fast extended state observer (FESO) is a generalized
super-twisting observer on y_e' = u sin(psi - phi) + g - phi' x_e (phi' = 0 on straight
segments), g = v cos(psi - phi) the unknown cross-track velocity:

    y~     = y_e_hat - y_e
    f1(y~) = k1o |y~|^(1/2) sgn(y~) + y~
    f2(y~) = (k1o^2 / 2) sgn(y~) + (3 k1o / 2) |y~|^(1/2) sgn(y~) + y~     (= f1' f1)
    y_e_hat' = g_hat + u sin(psi - phi) - l1 f1(y~)
    g_hat'   = -l2 f2(y~)

and the guidance law

    tan(beta_hat) = g_hat / (u cos(psi - phi))
    psi_d = phi - atan( tan(beta_hat) + (y_e + k_y |y_e|^p sgn(y_e)) / Delta )

Defaults: k1o = 0.5 (the paper's listed "k1", read as the observer's, math.md [choice]),
k_y = 0.5, p = 0.5 (not given by the paper: [choice]), l1 = 2, l2 = 5, y_e_hat(0) = y_e(0),
g_hat(0) = 0. Guards (math.md section 6): beta_hat is held while |u cos(psi - phi)| < 0.2 m/s
and clipped to |beta_hat| <= pi/3; sgn(0) = 0. With no drift the FESO sees g = 0 and stays at
zero, and FLOS is LOS plus the k_y |y_e|^p term.

Explicit Euler, split into sub-steps when dt exceeds ``max_observer_step``: 10 ms, or half
the Euler stability limit of the observer's linear part (eigenvalues of s^2 + l1 s + l2) when
the gains make that smaller. The FESO chatters by about l2 (k1o^2 / 2) dt per step in
discrete time (6e-4 at 1 ms), which is harmless.
"""

import math

from cdr_control.guidance.base import check_positive, DEFAULT_MAX_OBSERVER_STEP, \
    GuidanceLaw, substeps

HOLD_SPEED = 0.2
BETA_LIMIT = math.pi / 3.0
TAN_BETA_LIMIT = math.tan(BETA_LIMIT)


def feso_max_step(l1: float, l2: float) -> float:
    """
    Return the Euler step the FESO takes at most: half the linear stability limit, <= 10 ms.

    Parameters
    ----------
    l1, l2 : float
        The observer gains. Euler on s^2 + l1 s + l2 is stable for
        dt < min over the roots of 2 |Re s| / |s|^2.

    Returns
    -------
    float
        The sub-step length (s).

    """
    disc = l1 * l1 - 4.0 * l2
    if disc >= 0.0:                         # real roots: the fast one limits
        limit = 2.0 / (0.5 * (l1 + math.sqrt(disc)))
    else:                                   # complex pair: 2 (l1 / 2) / l2
        limit = l1 / l2
    return min(DEFAULT_MAX_OBSERVER_STEP, 0.5 * limit)


class FESO:
    """
    The fast extended state observer alone (generalized super-twisting, paper 13).

    Observes a signal y with y' = b + g, b known, g unknown (constant or slow), from
    measurements of y: ``step(y, b, dt)`` advances (y_hat, g_hat) by explicit Euler
    (sub-stepped above ``max_step``).

    Parameters
    ----------
    k1o : float
        Gain of the square-root term (paper's k1, 0.5).
    l1, l2 : float
        Observer gains (paper: 2 and 5).

    """

    __slots__ = ('y_hat', 'g_hat', 'k1o', 'l1', 'l2', 'max_step', '_half_k2', '_three_half_k')

    def __init__(self, k1o: float = 0.5, l1: float = 2.0, l2: float = 5.0) -> None:
        self.y_hat = 0.0
        self.g_hat = 0.0
        self.set_gains(k1o, l1, l2)

    def set_gains(self, k1o: float, l1: float, l2: float) -> None:
        """Set (and validate) the gains; ValueError names the gain and the rule."""
        self.k1o = check_positive('observer_gain', k1o)
        self.l1 = check_positive('l1', l1)
        self.l2 = check_positive('l2', l2)
        self._half_k2 = 0.5 * self.k1o * self.k1o
        self._three_half_k = 1.5 * self.k1o
        self.max_step = feso_max_step(self.l1, self.l2)

    def reset(self, y_hat: float = 0.0, g_hat: float = 0.0) -> None:
        """Set the observer state."""
        self.y_hat = float(y_hat)
        self.g_hat = float(g_hat)

    def step(self, y: float, b: float, dt: float) -> None:
        """
        Advance the observer by dt with the measurement y and the known rate b held.

        Parameters
        ----------
        y : float
            The measured signal (for FLOS: y_e).
        b : float
            The known part of y' (for FLOS: u sin(psi - phi)).
        dt : float
            The step (s, > 0); split into equal Euler sub-steps above ``max_step``.

        """
        n = 1
        if dt > self.max_step:
            n, dt = substeps(dt, self.max_step)
        k1o = self.k1o
        y_hat = self.y_hat
        g_hat = self.g_hat
        while n:
            n -= 1
            y_tilde = y_hat - y
            if y_tilde > 0.0:
                root = math.sqrt(y_tilde)
                f1 = k1o * root + y_tilde
                f2 = self._half_k2 + self._three_half_k * root + y_tilde
            elif y_tilde < 0.0:
                root = math.sqrt(-y_tilde)
                f1 = y_tilde - k1o * root
                f2 = y_tilde - self._half_k2 - self._three_half_k * root
            else:
                f1 = f2 = 0.0
            y_hat += dt * (g_hat + b - self.l1 * f1)
            g_hat -= dt * self.l2 * f2
        self.y_hat = y_hat
        self.g_hat = g_hat


class FLOSGuidance(GuidanceLaw):
    """
    Fast LOS with the FESO side-slip observer (the paper's proposed guidance).

    Segment switch: the observer is **re-initialised through its side-slip**, as math.md
    says: y_e_hat := y_e(new segment) and g_hat := tan(beta_hat) u cos(psi - phi_new).
    y_e_hat is a cross-track estimate of the old segment and means nothing on the new one;
    starting from zero innovation avoids a super-twisting kick (the sqrt term has infinite
    gain at 0). g_hat = v cos(psi - phi) depends on the segment's frame, so it is recomputed
    from beta_hat, which belongs to the drift and is carried unchanged.

    Parameters
    ----------
    waypoints : sequence of (x, y)
        The mission; see ``GuidanceLaw`` for the common parameters.
    observer_gain : float
        k1o (0.5), gain of the FESO's square-root term; positive, finite.
    convergence_gain : float
        k_y (0.5), gain of the |y_e|^p term; positive, finite.
    exponent : float
        p (0.5), in (0, 1).
    l1 : float
        FESO gain l1 (2); positive, finite.
    l2 : float
        FESO gain l2 (5); positive, finite.
    **common
        The ``GuidanceLaw`` parameters.

    """

    name = 'flos'
    __slots__ = ('_feso', '_k_y', '_p', '_tan_beta')

    def __init__(self, waypoints, observer_gain: float = 0.5, convergence_gain: float = 0.5,
                 exponent: float = 0.5, l1: float = 2.0, l2: float = 5.0, **common) -> None:
        self._feso = FESO(observer_gain, l1, l2)
        self._k_y = check_positive('convergence_gain', convergence_gain)
        self._p = check_positive('exponent', exponent, upper_open=1.0)
        super().__init__(waypoints, **common)
        self._max_step = self._feso.max_step

    @property
    def observer_gain(self) -> float:
        """k1o, the FESO square-root gain (positive, finite)."""
        return self._feso.k1o

    @observer_gain.setter
    def observer_gain(self, value: float) -> None:
        f = self._feso
        f.set_gains(value, f.l1, f.l2)

    @property
    def l1(self) -> float:
        """Return the FESO gain on f1 (positive, finite)."""
        return self._feso.l1

    @l1.setter
    def l1(self, value: float) -> None:
        f = self._feso
        f.set_gains(f.k1o, value, f.l2)
        self._max_step = f.max_step

    @property
    def l2(self) -> float:
        """Return the FESO gain on f2 (positive, finite)."""
        return self._feso.l2

    @l2.setter
    def l2(self, value: float) -> None:
        f = self._feso
        f.set_gains(f.k1o, f.l1, value)
        self._max_step = f.max_step

    @property
    def convergence_gain(self) -> float:
        """k_y, the gain of the |y_e|^p term (positive, finite)."""
        return self._k_y

    @convergence_gain.setter
    def convergence_gain(self, value: float) -> None:
        self._k_y = check_positive('convergence_gain', value)

    @property
    def exponent(self) -> float:
        """p, the exponent of the |y_e|^p term, in (0, 1)."""
        return self._p

    @exponent.setter
    def exponent(self, value: float) -> None:
        self._p = check_positive('exponent', value, upper_open=1.0)

    @property
    def observer(self) -> FESO:
        """Return the FESO (read its state; do not step it)."""
        return self._feso

    def _reset_law(self) -> None:
        self._feso.reset()
        self._tan_beta = 0.0

    def _law(self, x_e, y_e, phi, psi, u, v, dt, restart):
        feso = self._feso
        ang = psi - phi
        sn = math.sin(ang)
        den = u * math.cos(ang)
        tan_beta = self._tan_beta
        if restart:
            # Start (tan_beta = 0: y_e_hat(0) = y_e(0), g_hat(0) = 0) or switch (math.md).
            feso.y_hat = y_e
            feso.g_hat = tan_beta * den
        g_hat = feso.g_hat
        if den >= HOLD_SPEED or den <= -HOLD_SPEED:
            tan_beta = g_hat / den
            if tan_beta > TAN_BETA_LIMIT:
                tan_beta = TAN_BETA_LIMIT
            elif tan_beta < -TAN_BETA_LIMIT:
                tan_beta = -TAN_BETA_LIMIT
            self._tan_beta = tan_beta
            self._beta_hat = math.atan(tan_beta)
        self._g_hat = g_hat
        self._ye_hat = feso.y_hat
        if y_e > 0.0:
            shaped = y_e + self._k_y * y_e ** self._p
        elif y_e < 0.0:
            shaped = y_e - self._k_y * (-y_e) ** self._p
        else:
            shaped = 0.0
        psi_d = phi - math.atan(tan_beta + shaped / self._delta)
        b = u * sn
        if dt > feso.max_step:
            feso.step(y_e, b, dt)
            return psi_d
        # One Euler step: FESO.step inlined (the same arithmetic; the tests compare them).
        y_hat = feso.y_hat
        y_tilde = y_hat - y_e
        if y_tilde > 0.0:
            root = math.sqrt(y_tilde)
            f1 = feso.k1o * root + y_tilde
            f2 = feso._half_k2 + feso._three_half_k * root + y_tilde
        elif y_tilde < 0.0:
            root = math.sqrt(-y_tilde)
            f1 = y_tilde - feso.k1o * root
            f2 = y_tilde - feso._half_k2 - feso._three_half_k * root
        else:
            f1 = f2 = 0.0
        feso.y_hat = y_hat + dt * (g_hat + b - feso.l1 * f1)
        feso.g_hat = g_hat - dt * feso.l2 * f2
        return psi_d
