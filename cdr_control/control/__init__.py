# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Controllers of the paper: ASMIBC and the baselines IBC, SMC and PID (math.md sections 4-6).

Three loops, one interface each, any law on any loop::

    from cdr_control.control import (make_speed_controller, make_yaw_controller,
                                     make_second_order_controller, CONTROL_LAWS)
    sc = make_speed_controller('asmibc', mass=6.5, speed_bound=2.5, max_thrust=25.0)
    thrust = sc.update(speed, desired_speed, dt, desired_accel=0.0)       # F_u [N]
    yc = make_yaw_controller('asmibc', inertia=0.108, yaw_rate_bound=2.5, max_torque=12.5)
    torque = yc.update(yaw, yaw_rate, desired_yaw, desired_yaw_rate, dt)  # T_r [N m]
    so = make_second_order_controller('asmibc', input_gain=1.0, state_bound=2.0)
    u = so.update(x1, x2, y_d, y_d_dot, dt, y_d_ddot=0.0)
    c.reset(); c.diagnostics(); c.set_bound(1.5)    # the new bound is followed smoothly

The yaw loop and the section 5.1 plant are the same law (``asmibc.SecondOrderASMIBC`` and
the ``baselines`` second-order classes); the yaw classes only rename the arguments.

Gains: each factory takes the gains as keywords, in the paper's symbols. The yaw factory
accepts k_psi (= k0), k_r1 (= k1), k_r3 (= k3), k_hr (= k_h), gamma_r (= gamma); the speed
factory k_u1 (= k1), k_u3 (= k3), k_hu (= k_h), gamma_u (= gamma); either spelling works, not
both at once. Gains of the other laws of the same loop are accepted and ignored (one config
can hold every law's gains); an unknown name is a ValueError. The defaults
(``default_gains``) were chosen on the paper's section 5.2 scenarios (the paper gives none).

They are continuous-time gains. ASMIBC and IBC cap them per control period (the ``dt`` they
are called with, plus an optional ``latency``): at 1 kHz nothing changes, at the robot's
40 Hz with 20-40 ms to the motors the rate loop runs with (k1 + k3) dt = 0.15, a bounded
adaptation rate and r_d saturated at 0.8 of the bound (``asmibc`` module docstring,
``docs/delay.md``, ``python -m cdr_sim.delay_study``). ``period_caps=False`` turns that off.
"""

from typing import Dict, Mapping

from cdr_control.control.asmibc import SecondOrderASMIBC, SpeedASMIBC, YawASMIBC
from cdr_control.control.barrier import (barrier_gain, clip_state, iblf_dv_dalpha, iblf_dv_dz,
                                         iblf_l1, iblf_value)
from cdr_control.control.base import check_gain, ControllerBase
from cdr_control.control.baselines import (SecondOrderIBC, SecondOrderPID, SecondOrderSMC,
                                           SpeedIBC, SpeedPID, SpeedSMC, YawIBC, YawPID, YawSMC)

__all__ = ['CONTROL_LAWS', 'LOOPS', 'make_speed_controller', 'make_yaw_controller',
           'make_second_order_controller', 'default_gains', 'ControllerBase',
           'SecondOrderASMIBC', 'SecondOrderIBC', 'SecondOrderSMC', 'SecondOrderPID',
           'YawASMIBC', 'YawIBC', 'YawSMC', 'YawPID', 'SpeedASMIBC', 'SpeedIBC', 'SpeedSMC',
           'SpeedPID', 'barrier_gain', 'clip_state', 'iblf_value', 'iblf_dv_dz',
           'iblf_dv_dalpha', 'iblf_l1']

#: The laws every loop offers. 'asmibc_no_adapt' is ASMIBC with eta_hat held at 0.
CONTROL_LAWS = ('asmibc', 'asmibc_no_adapt', 'ibc', 'smc', 'pid')
#: The loops: surge speed, yaw (angle + rate), the ideal second-order plant (section 5.1).
LOOPS = ('speed', 'yaw', 'second_order')

# The keywords each law's class takes (generic names), per loop family.
_SECOND_ORDER_KEYS = {
    'asmibc': ('k0', 'k1', 'k3', 'k_h', 'gamma', 'eta_max', 'k_soft', 'bound_rate', 'adaptive',
               'soft_constraint', 'alpha_margin', 'alpha_hold', 'period_caps', 'latency',
               'bound_guard'),
    'ibc': ('k0', 'k1', 'k_soft', 'bound_rate', 'soft_constraint', 'alpha_margin',
            'period_caps', 'latency', 'bound_guard'),
    'smc': ('c', 'lam', 'k_s', 'phi', 'bound_rate'),
    'pid': ('k_p', 'k_i', 'k_d', 'bound_rate'),
}
_SPEED_KEYS = {
    'asmibc': ('k1', 'k3', 'k_h', 'gamma', 'eta_max', 'k_soft', 'bound_rate', 'adaptive',
               'soft_constraint', 'period_caps', 'latency', 'bound_guard'),
    'ibc': ('k1', 'k_soft', 'bound_rate', 'soft_constraint', 'period_caps', 'latency',
            'bound_guard'),
    'smc': ('lam', 'k_s', 'phi', 'bound_rate'),
    'pid': ('k_p', 'k_i', 'k_d', 'derivative_time_constant', 'bound_rate'),
}
# Paper-symbol spellings -> class keywords.
_YAW_ALIASES = {'k_psi': 'k0', 'k_r1': 'k1', 'k_r3': 'k3', 'k_hr': 'k_h', 'gamma_r': 'gamma'}
_SPEED_ALIASES = {'k_u1': 'k1', 'k_u3': 'k3', 'k_hu': 'k_h', 'gamma_u': 'gamma'}

# Defaults (class keywords), chosen on the paper's section 5.2 scenarios; see README. The
# yaw ASMIBC's alpha_hold (s) acts only while the period caps limit k1 + k3 (docs/delay.md).
# Keywords without a number here (period_caps, latency, alpha_margin) keep the class
# defaults (True, 0, 0.04).
_DEFAULTS = {
    'second_order': {
        'asmibc': {'k0': 1.0, 'k1': 10.0, 'k3': 5.0, 'k_h': 2.0, 'gamma': 25.0},
        'ibc': {'k0': 1.0, 'k1': 10.0},
        'smc': {'c': 1.0, 'lam': 5.0, 'k_s': 1.0, 'phi': 0.05},
        'pid': {'k_p': 3.0, 'k_i': 1.0, 'k_d': 3.0},
    },
    'yaw': {
        'asmibc': {'k0': 2.0, 'k1': 40.0, 'k3': 10.0, 'k_h': 3.0, 'gamma': 30.0,
                   'alpha_hold': 1.5},
        'ibc': {'k0': 2.0, 'k1': 40.0},
        'smc': {'c': 2.0, 'lam': 20.0, 'k_s': 2.0, 'phi': 0.1},
        'pid': {'k_p': 48.0, 'k_i': 64.0, 'k_d': 12.0},
    },
    'speed': {
        'asmibc': {'k1': 10.0, 'k3': 5.0, 'k_h': 2.5, 'gamma': 30.0},
        'ibc': {'k1': 10.0},
        'smc': {'lam': 10.0, 'k_s': 1.0, 'phi': 0.05},
        'pid': {'k_p': 10.0, 'k_i': 10.0, 'k_d': 0.0},
    },
}

_SECOND_ORDER_CLASSES = {'asmibc': SecondOrderASMIBC, 'ibc': SecondOrderIBC,
                         'smc': SecondOrderSMC, 'pid': SecondOrderPID}
_YAW_CLASSES = {'asmibc': YawASMIBC, 'ibc': YawIBC, 'smc': YawSMC, 'pid': YawPID}
_SPEED_CLASSES = {'asmibc': SpeedASMIBC, 'ibc': SpeedIBC, 'smc': SpeedSMC, 'pid': SpeedPID}


def _base_law(law: str) -> str:
    if law not in CONTROL_LAWS:
        raise ValueError(f'law must be one of {CONTROL_LAWS} (got {law!r})')
    return 'asmibc' if law == 'asmibc_no_adapt' else law


def default_gains(loop: str, law: str, paper_names: bool = True) -> Dict[str, float]:
    """
    Return the default gains of a law on a loop (a new dict).

    Parameters
    ----------
    loop : str
        One of ``LOOPS``: 'speed', 'yaw' or 'second_order'.
    law : str
        One of ``CONTROL_LAWS``.
    paper_names : bool
        Spell the gains as the paper does for that loop (k_psi, k_r1, ... for yaw; k_u1,
        ... for speed); False gives the class keywords (k0, k1, ...).

    Returns
    -------
    dict
        Gain name -> value.

    """
    if loop not in LOOPS:
        raise ValueError(f'loop must be one of {LOOPS} (got {loop!r})')
    gains = dict(_DEFAULTS[loop][_base_law(law)])
    if not paper_names:
        return gains
    aliases = {'yaw': _YAW_ALIASES, 'speed': _SPEED_ALIASES}.get(loop, {})
    reverse = {v: k for k, v in aliases.items()}
    return {reverse.get(k, k): v for k, v in gains.items()}


def _resolve(loop: str, law: str, gains: Mapping, keys: Mapping, aliases: Mapping):
    """Map the user's gains onto the class keywords of ``law``, with the loop's defaults."""
    base = _base_law(law)
    known = set(aliases)
    for names in keys.values():
        known.update(names)
    known.add('adaptive')
    given = {}
    spelled = {}
    for name, value in gains.items():
        if name not in known:
            raise ValueError(f'unknown gain {name!r} for the {loop} loop (known: '
                             f'{", ".join(sorted(known))})')
        key = aliases.get(name, name)
        if key in given:
            raise ValueError(f'gain {key!r} given twice (as {name!r} and another spelling)')
        given[key] = value
        spelled[key] = name
    out = dict(_DEFAULTS[loop][base])
    own = keys[base]
    out.update({k: v for k, v in given.items() if k in own})
    if law == 'asmibc_no_adapt':
        if given.get('adaptive', False):
            raise ValueError("adaptive=True contradicts law 'asmibc_no_adapt'")
        out['adaptive'] = False
    if base == 'asmibc':
        out['law'] = law if law == 'asmibc_no_adapt' or out.get('adaptive', True) \
            else 'asmibc_no_adapt'
    else:
        out['law'] = base
    return out, spelled


def _build(cls, spelled: Mapping, *args, **kw) -> ControllerBase:
    """Construct, naming the gain as the caller spelled it in a validation error."""
    try:
        return cls(*args, **kw)
    except ValueError as exc:
        msg = str(exc)
        for key, name in spelled.items():
            if name != key and msg.startswith(key + ' '):
                raise ValueError(f'{name} ({key}){msg[len(key):]}') from None
        raise


def make_second_order_controller(law: str = 'asmibc', input_gain: float = 1.0,
                                 state_bound: float = 2.0, max_input: float = 20.0,
                                 wrap_angle: bool = False, **gains) -> ControllerBase:
    """
    Return a controller for x1' = x2, x2' = f + g u + eta with |x2| < state_bound.

    The ideal second-order plant of the paper's Figure 11 (section 5.1). Call
    ``update(x1, x2, y_d, y_d_dot, dt, y_d_ddot=0.0, nominal_accel=0.0)``.

    Parameters
    ----------
    law : str
        One of ``CONTROL_LAWS``.
    input_gain : float
        g, the plant's input gain.
    state_bound : float
        x_bar, the bound of x2.
    max_input : float
        The actuator limit on u.
    wrap_angle : bool
        Treat x1 as an angle (z1 wrapped to [-pi, pi)).
    **gains
        The law's gains: ASMIBC k0, k1, k3, k_h, gamma, eta_max, k_soft, adaptive,
        soft_constraint; IBC k0, k1, k_soft, soft_constraint; SMC c, lam, k_s, phi; PID k_p,
        k_i, k_d; all laws bound_rate.

    Returns
    -------
    ControllerBase
        A ``SecondOrderASMIBC``, ``SecondOrderIBC``, ``SecondOrderSMC`` or
        ``SecondOrderPID``.

    """
    kw, spelled = _resolve('second_order', law, gains, _SECOND_ORDER_KEYS, {})
    cls = _SECOND_ORDER_CLASSES[_base_law(law)]
    return _build(cls, spelled, input_gain, state_bound, max_input, wrap_angle=wrap_angle,
                  **kw)


def make_yaw_controller(law: str = 'asmibc', inertia: float = 0.108,
                        yaw_rate_bound: float = 2.5, max_torque: float = 12.5,
                        **gains) -> ControllerBase:
    """
    Return a yaw controller: outer r_d = -k_psi e_psi + psi_d', inner yaw-rate law (5.3).

    Call ``update(yaw, yaw_rate, desired_yaw, desired_yaw_rate, dt)`` -> T_r [N m].

    Parameters
    ----------
    law : str
        One of ``CONTROL_LAWS``.
    inertia : float
        I = m3, the yaw inertia the controller assumes [kg m^2] (g = 1/I).
    yaw_rate_bound : float
        r_bar, the yaw-rate bound [rad/s] (2.5 ground, 1.5 water in the paper).
    max_torque : float
        The actuator limit on T_r [N m].
    **gains
        ASMIBC: k_psi, k_r1, k_r3, k_hr, gamma_r (or k0, k1, k3, k_h, gamma), eta_max
        [rad/s^2], k_soft, adaptive, soft_constraint; IBC: k_psi, k_r1, k_soft; SMC: c, lam,
        k_s, phi; PID: k_p, k_i, k_d; all: bound_rate [rad/s per s].

    Returns
    -------
    ControllerBase
        A ``YawASMIBC``, ``YawIBC``, ``YawSMC`` or ``YawPID``.

    """
    kw, spelled = _resolve('yaw', law, gains, _SECOND_ORDER_KEYS, _YAW_ALIASES)
    cls = _YAW_CLASSES[_base_law(law)]
    g = 1.0 / check_gain('inertia', inertia)
    try:
        return _build(cls, spelled, g, yaw_rate_bound, max_torque, wrap_angle=True, **kw)
    except ValueError as exc:
        msg = str(exc)
        for key, name in (('state_bound', 'yaw_rate_bound'), ('max_input', 'max_torque')):
            if msg.startswith(key + ' '):
                raise ValueError(name + msg[len(key):]) from None
        raise


def make_speed_controller(law: str = 'asmibc', mass: float = 6.5, speed_bound: float = 2.5,
                          max_thrust: float = 25.0, **gains) -> ControllerBase:
    """
    Return a surge-speed controller (first-order channel, math.md 5.4).

    Call ``update(speed, desired_speed, dt, desired_accel=0.0)`` -> F_u [N].

    Parameters
    ----------
    law : str
        One of ``CONTROL_LAWS``.
    mass : float
        m = m1, the mass the controller assumes [kg].
    speed_bound : float
        u_bar, the speed bound [m/s].
    max_thrust : float
        The actuator limit on F_u [N].
    **gains
        ASMIBC: k_u1, k_u3, k_hu, gamma_u (or k1, k3, k_h, gamma), eta_max [m/s^2], k_soft,
        adaptive, soft_constraint; IBC: k_u1, k_soft; SMC: lam, k_s, phi; PID: k_p, k_i,
        k_d, derivative_time_constant; all: bound_rate [m/s per s].

    Returns
    -------
    ControllerBase
        A ``SpeedASMIBC``, ``SpeedIBC``, ``SpeedSMC`` or ``SpeedPID``.

    """
    kw, spelled = _resolve('speed', law, gains, _SPEED_KEYS, _SPEED_ALIASES)
    cls = _SPEED_CLASSES[_base_law(law)]
    return _build(cls, spelled, mass, speed_bound, max_thrust, **kw)
