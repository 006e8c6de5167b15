"""
Waypoint guidance: LOS, ALOS, ELOS and FLOS (with the FESO side-slip observer).

``make_guidance(law, waypoints, **params)`` builds a law by name (``GUIDANCE_LAWS``); every
law shares the waypoint handling of ``WaypointPath`` and the bookkeeping of
``GuidanceLaw.update``, which returns a ``GuidanceOutput``. See docs/core_api.md and
math.md section 3. No rclpy here.
"""

from cdr_control.guidance.alos import ALOSGuidance
from cdr_control.guidance.base import AT_END_MODES, DT_LIMIT, GuidanceLaw, GuidanceOutput, \
    PARAMETER_LIMIT, SPEED_LIMIT
from cdr_control.guidance.elos import ELOSGuidance
from cdr_control.guidance.flos import FESO, FLOSGuidance
from cdr_control.guidance.los import LOSGuidance
from cdr_control.guidance.waypoints import MissionError, PathState, POSITION_LIMIT, \
    WaypointPath

GUIDANCE_LAWS = ('flos', 'los', 'alos', 'elos')

_CLASSES = {'flos': FLOSGuidance, 'los': LOSGuidance, 'alos': ALOSGuidance,
            'elos': ELOSGuidance}

COMMON_DEFAULTS = {'lookahead': 2.0, 'acceptance_radius': 0.01, 'desired_speed': 2.0,
                   'yaw_rate_bound': 2.5, 'at_end': 'hold', 'rate_filter_tau': 0.02}

LAW_DEFAULTS = {
    'flos': {'observer_gain': 0.5, 'convergence_gain': 0.5, 'exponent': 0.5, 'l1': 2.0,
             'l2': 5.0},
    'los': {},
    'alos': {'gamma': 0.3},
    'elos': {'observer_gain': 1.5, 'use_psid': False},
}


def guidance_class(law: str) -> type:
    """Return the class of a guidance law by name (ValueError for an unknown name)."""
    key = law.strip().lower() if isinstance(law, str) else law
    if key not in _CLASSES:
        raise ValueError(f'unknown guidance law {law!r}; choose one of {GUIDANCE_LAWS}')
    return _CLASSES[key]


def make_guidance(law: str, waypoints, **params) -> GuidanceLaw:
    """
    Build a guidance law by name.

    Parameters
    ----------
    law : str
        One of ``GUIDANCE_LAWS``: ``'flos'``, ``'los'``, ``'alos'``, ``'elos'``.
    waypoints : sequence of (x, y)
        The mission (ENU, m).
    **params
        ``lookahead``, ``acceptance_radius``, ``desired_speed``, ``yaw_rate_bound``,
        ``at_end``, ``rate_filter_tau`` and the law's own parameters (``LAW_DEFAULTS``).

    Returns
    -------
    GuidanceLaw
        The law, ready for ``update``.

    Raises
    ------
    ValueError
        For an unknown law or parameter name, or an invalid value (the message names it).
    MissionError
        For an invalid mission (a ValueError too).

    """
    cls = guidance_class(law)
    allowed = set(COMMON_DEFAULTS) | set(LAW_DEFAULTS[cls.name])
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise ValueError(f'unknown parameter(s) {unknown} for guidance law {cls.name!r}; '
                         f'allowed: {sorted(allowed)}')
    return cls(waypoints, **params)


__all__ = ['ALOSGuidance', 'AT_END_MODES', 'COMMON_DEFAULTS', 'DT_LIMIT', 'ELOSGuidance',
           'FESO', 'FLOSGuidance', 'GUIDANCE_LAWS', 'GuidanceLaw', 'GuidanceOutput',
           'LAW_DEFAULTS', 'LOSGuidance', 'MissionError', 'PARAMETER_LIMIT', 'POSITION_LIMIT',
           'PathState', 'SPEED_LIMIT', 'WaypointPath', 'guidance_class', 'make_guidance']
