"""
Plain line-of-sight guidance (math.md section 3, LOS).

    psi_d = phi - atan(y_e / Delta)

No side-slip compensation: under a constant body-frame drift v with surge u (psi following
psi_d) the robot settles where the course equals phi, i.e. atan(y_e / Delta) = beta with
beta = atan2(v, u), a steady cross-track offset y_e = Delta tan(beta) = Delta v / u
(-0.5 m for the paper's Case 1: Delta = 2 m, v = -0.5 m/s, u = 2 m/s).
"""

import math

from cdr_control.guidance.base import GuidanceLaw


class LOSGuidance(GuidanceLaw):
    """
    Line-of-sight guidance without side-slip compensation.

    It has no observer, so nothing is carried or reset at a segment switch: the law is a
    static function of y_e. ``sideslip_estimate`` and ``disturbance_estimate`` are 0,
    ``cross_track_estimate`` is the measured y_e. The parameters are those of
    ``GuidanceLaw``.
    """

    name = 'los'
    __slots__ = ()

    def _law(self, x_e, y_e, phi, psi, u, v, dt, restart):
        self._ye_hat = y_e
        return phi - math.atan(y_e / self._delta)
