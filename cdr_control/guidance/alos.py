"""
Adaptive LOS (Fossen, Pettersen, Galeazzi 2015; paper formula 38; math.md section 3, ALOS).

    psi_d      = phi - beta_hat - atan(y_e / Delta)
    beta_hat'  = gamma U Delta y_e / sqrt(Delta^2 + (y_e + Delta beta_hat)^2),  U = sqrt(u^2 + v^2)

gamma = 0.3 (paper). The sign of beta_hat' follows from V = y_e^2/2 + (beta - beta_hat)^2 /
(2 gamma), which cancels the beta-tilde term. beta_hat(0) = 0; explicit Euler at the given
dt; |beta_hat| is clipped to 1 rad (math.md section 6) with the integration stopped there.
"""

import math

from cdr_control.guidance.base import check_positive, GuidanceLaw

BETA_LIMIT = 1.0


class ALOSGuidance(GuidanceLaw):
    """
    Adaptive LOS guidance (Fossen 2015) with the adaptive side-slip estimate beta_hat.

    Segment switch: beta_hat is **carried**. It estimates the vehicle's side-slip, which is
    set by the drift (or current) and the speed, not by the segment, so the value learned on
    one segment is the best initial value on the next. Resetting it would restart the slow
    adaptation (gamma = 0.3) at every corner, which is exactly ALOS's weakness the paper
    points out. For an earth-fixed current the true side-slip does change with the course;
    the carried value is then still a better start than 0.

    Parameters
    ----------
    waypoints : sequence of (x, y)
        The mission; see ``GuidanceLaw`` for ``lookahead``, ``acceptance_radius``,
        ``desired_speed``, ``yaw_rate_bound``, ``at_end`` and ``rate_filter_tau``.
    gamma : float
        Adaptation gain gamma (paper: 0.3), positive and finite; settable at run time.
    **common
        The ``GuidanceLaw`` parameters.

    """

    name = 'alos'
    __slots__ = ('_gamma', '_beta_state')

    def __init__(self, waypoints, gamma: float = 0.3, **common) -> None:
        self._gamma = check_positive('gamma', gamma)
        super().__init__(waypoints, **common)

    def _reset_law(self) -> None:
        self._beta_state = 0.0

    @property
    def gamma(self) -> float:
        """Return the adaptation gain (positive, finite)."""
        return self._gamma

    @gamma.setter
    def gamma(self, value: float) -> None:
        self._gamma = check_positive('gamma', value)

    def _law(self, x_e, y_e, phi, psi, u, v, dt, restart):
        delta = self._delta
        beta_hat = self._beta_state
        psi_d = phi - beta_hat - math.atan(y_e / delta)
        self._beta_hat = beta_hat      # the reported estimate is the one psi_d used
        self._ye_hat = y_e
        # beta_hat' is bounded by gamma U |y_e| / |y_e + Delta beta_hat|-ish and beta_hat is
        # clipped, so plain Euler at any dt stays bounded.
        beta_hat += dt * self._gamma * math.hypot(u, v) * delta * y_e \
            / math.hypot(delta, y_e + delta * beta_hat)
        if beta_hat > BETA_LIMIT:
            beta_hat = BETA_LIMIT
        elif beta_hat < -BETA_LIMIT:
            beta_hat = -BETA_LIMIT
        self._beta_state = beta_hat
        return psi_d
