"""
ELOS: LOS with a reduced-order extended state observer (Liu, Wang, Peng 2017; paper (37)).

math.md section 3, ELOS. The ESO works on y_e' = U sin(psi - phi) + g - phi' x_e
(phi' = 0 on straight segments), U = sqrt(u^2 + v^2) measured:

    g_hat    = p + k y_e
    p'       = -k p - k^2 y_e - k U sin(psi - phi)           =>  g_hat' = k (g - g_hat)
    beta_hat = g_hat / (U cos(psi - phi))
    psi_d    = phi - atan(y_e / Delta + beta_hat)

k = 1.5 (paper). In steady state g_hat = U sin(beta), so beta_hat = tan(beta) and
psi_d = phi - beta exactly. p(0) = 0 gives g_hat(0) = k y_e(0), the "large initial
observation error" the paper mentions. ``use_psid=True`` (ELOS*) puts the previous step's
psi_d in place of the measured psi inside sin/cos, the literal reading of (37); the default
uses the measured psi (exact ESO, no algebraic loop).

Guards (math.md section 6): beta_hat is held while |U cos(psi - phi)| < 0.2 m/s (at a 90 deg
switch the denominator crosses 0) and clipped to |atan(beta_hat)| <= 1 rad. The internal
beta_hat is the tangent-like quantity of the formula; ``sideslip_estimate`` reports
atan(beta_hat) in rad. Explicit Euler, split into sub-steps when dt exceeds
``max_observer_step`` = min(10 ms, 1 / k) (half the Euler stability limit 2 / k).
"""

import math

from cdr_control.guidance.base import check_positive, DEFAULT_MAX_OBSERVER_STEP, \
    GuidanceLaw, substeps

HOLD_SPEED = 0.2
TAN_BETA_LIMIT = math.tan(1.0)


class ELOSGuidance(GuidanceLaw):
    """
    LOS with a reduced-order ESO estimating the cross-track disturbance g and beta.

    Segment switch: the observer is **re-initialised through its side-slip**, as math.md
    says: p := beta_hat U cos(psi - phi_new) - k y_e(new), so g_hat(new) = beta_hat U
    cos(psi - phi_new). g_hat is the cross-track velocity disturbance *in the active
    segment's frame* and y_e jumps at a switch; carrying p unchanged would jump g_hat by
    k Delta(y_e) and kick psi_d. beta_hat, a property of the drift and not of the segment,
    is carried; only the frame-dependent part is recomputed.

    Parameters
    ----------
    waypoints : sequence of (x, y)
        The mission; see ``GuidanceLaw`` for the common parameters.
    observer_gain : float
        k (paper: 1.5), positive and finite; settable at run time.
    use_psid : bool
        Use the previous psi_d instead of the measured psi in the ESO (ELOS*).
    **common
        The ``GuidanceLaw`` parameters.

    """

    name = 'elos'
    __slots__ = ('_k', '_p', '_tan_beta', '_use_psid')

    def __init__(self, waypoints, observer_gain: float = 1.5, use_psid: bool = False,
                 **common) -> None:
        self._k = check_positive('observer_gain', observer_gain)
        if not isinstance(use_psid, bool):
            raise ValueError(f'use_psid must be a bool, got {use_psid!r}')
        self._use_psid = use_psid
        super().__init__(waypoints, **common)
        self._max_step = min(DEFAULT_MAX_OBSERVER_STEP, 1.0 / self._k)

    @property
    def observer_gain(self) -> float:
        """k, the ESO gain (positive, finite)."""
        return self._k

    @observer_gain.setter
    def observer_gain(self, value: float) -> None:
        self._k = check_positive('observer_gain', value)
        self._max_step = min(DEFAULT_MAX_OBSERVER_STEP, 1.0 / self._k)

    @property
    def use_psid(self) -> bool:
        """Use the previous psi_d in the ESO instead of the measured psi (ELOS*)."""
        return self._use_psid

    @use_psid.setter
    def use_psid(self, value: bool) -> None:
        if not isinstance(value, bool):
            raise ValueError(f'use_psid must be a bool, got {value!r}')
        self._use_psid = value

    def _reset_law(self) -> None:
        self._p = 0.0
        self._tan_beta = 0.0

    def _law(self, x_e, y_e, phi, psi, u, v, dt, restart):
        k = self._k
        if self._use_psid and self._started:
            psi = self._psi_prev
        ang = psi - phi
        sn = math.sin(ang)
        speed = math.hypot(u, v)
        den = speed * math.cos(ang)
        tan_beta = self._tan_beta
        if restart and self._started:
            self._p = tan_beta * den - k * y_e      # switch (math.md); p(0) = 0 at start
        p = self._p
        g_hat = p + k * y_e
        if den >= HOLD_SPEED or den <= -HOLD_SPEED:
            tan_beta = g_hat / den
            if tan_beta > TAN_BETA_LIMIT:
                tan_beta = TAN_BETA_LIMIT
            elif tan_beta < -TAN_BETA_LIMIT:
                tan_beta = -TAN_BETA_LIMIT
            self._tan_beta = tan_beta
            self._beta_hat = math.atan(tan_beta)
        self._g_hat = g_hat
        self._ye_hat = y_e
        psi_d = phi - math.atan(y_e / self._delta + tan_beta)
        # p' = -k p - k^2 y_e - k U sin(psi - phi), inputs held over the step.
        forcing = k * (k * y_e + speed * sn)
        if dt <= self._max_step:
            p -= dt * (k * p + forcing)
        else:
            n, h = substeps(dt, self._max_step)
            for _ in range(n):
                p -= h * (k * p + forcing)
        self._p = p
        return psi_d
