# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Integral barrier Lyapunov function (IBLF) terms of Tee and Ge (2012), math.md section 4.

With k = x_bar (the state bound, ``bound``), alpha the virtual control (|alpha| < k) and
x = z + alpha the constrained state (|x| < k)::

    V(z, alpha) = integral_0^z  s k^2 / (k^2 - (s + alpha)^2) ds
                = (k^2/2) ln[(k^2 - alpha^2)/(k^2 - x^2)]
                  - (alpha k/2) ln[(k + x)(k - alpha)/((k - x)(k + alpha))]
    dV/dz     = z K,          K = k^2/(k^2 - x^2)  (>= 1)
    dV/dalpha = z (K - l1)
    l1        = (k/(2 z)) [log1p(z/(k + alpha)) - log1p(-z/(k - alpha))]

l1 has a removable singularity at z = 0; below |z| < 1e-9 k its first-order Taylor limit
k^2/(k^2 - alpha^2) + z alpha k^2/(k^2 - alpha^2)^2 is used. **[choice, math.md]** the
extracted paper reads l1 with squares inside the log and a squared prefactor; the derivative
of V has neither (the "2"s are subscripts).

Guards (math.md section 6): the barrier is singular at |x| = k and |alpha| = k. Every
function here clips x to +-(1 - 1e-3) k (``clip_state``, which also reports the violation) and
alpha to the same band, so that every finite input gives a finite value. Inside the clip band
the values are the exact closed forms. The controllers inline the same arithmetic in their
per-step code for speed; ``test/test_controllers.py`` checks that both agree.
"""

import math
from typing import Tuple

#: The state is clipped to +-(1 - CLIP_MARGIN) * bound inside every barrier term.
CLIP_MARGIN = 1e-3
#: Fraction of the bound the state is clipped to.
CLIP_FRACTION = 1.0 - CLIP_MARGIN
#: The virtual control alpha1 (r_d, u_d) is saturated at +-ALPHA_FRACTION * bound (the
#: controllers' default; the second-order / yaw laws take their own ``alpha_margin``).
ALPHA_FRACTION = 0.96
#: The free fraction of the bound above that saturation, 1 - ALPHA_FRACTION.
ALPHA_MARGIN = 1.0 - ALPHA_FRACTION
#: |xi| = |z2| / k_h is clipped at XI_MAX in the adaptive sliding gain.
XI_MAX = 0.98
#: Below |z| < TAYLOR_RELATIVE * bound, l1 uses its first-order Taylor limit.
TAYLOR_RELATIVE = 1e-9


def _check_bound(bound: float) -> float:
    if not (bound > 0.0 and math.isfinite(bound)):
        raise ValueError(f'bound must be a positive finite number (got {bound!r})')
    return float(bound)


def clip_state(x: float, bound: float) -> Tuple[float, bool]:
    """
    Clip a constrained state into the barrier's domain.

    Parameters
    ----------
    x : float
        The constrained state (x2, r or u).
    bound : float
        The state bound x_bar (> 0).

    Returns
    -------
    tuple of (float, bool)
        ``x`` clipped to +-(1 - 1e-3) ``bound``, and True when the clip was active
        (|x| >= (1 - 1e-3) bound: the state is at or beyond the barrier).

    """
    limit = CLIP_FRACTION * _check_bound(bound)
    if x >= limit:
        return limit, True
    if x <= -limit:
        return -limit, True
    if x != x:
        raise ValueError('the state is NaN')
    return float(x), False


def barrier_gain(x: float, bound: float) -> float:
    """
    Return the barrier gain K = x_bar^2 / (x_bar^2 - x^2) (>= 1), with x clipped.

    Parameters
    ----------
    x : float
        The constrained state x2 (clipped as ``clip_state`` does).
    bound : float
        The state bound x_bar (> 0).

    Returns
    -------
    float
        K, at most about 500 (its value at the clip).

    """
    xc, _ = clip_state(x, bound)
    b2 = bound * bound
    return b2 / (b2 - xc * xc)


def _clip_alpha(alpha: float, bound: float) -> float:
    limit = CLIP_FRACTION * bound
    if alpha != alpha:
        raise ValueError('alpha is NaN')
    return max(-limit, min(limit, float(alpha)))


def _domain(z: float, alpha: float, bound: float) -> Tuple[float, float, float]:
    """Return (z, alpha, bound) with alpha and x = z + alpha clipped into the domain."""
    bound = _check_bound(bound)
    alpha = _clip_alpha(alpha, bound)
    xc, _ = clip_state(z + alpha, bound)
    return xc - alpha, alpha, bound


def _l1(z: float, alpha: float, k: float) -> float:
    """l1 on an already clipped (z, alpha); see ``iblf_l1``."""
    if abs(z) < TAYLOR_RELATIVE * k:
        d = k * k - alpha * alpha
        return k * k / d + z * alpha * k * k / (d * d)
    return k / (2.0 * z) * (math.log1p(z / (k + alpha)) - math.log1p(-z / (k - alpha)))


def iblf_l1(z: float, alpha: float, bound: float) -> float:
    """
    Return l1(z, alpha, x_bar), the alpha-sensitivity of the IBLF (math.md section 4).

    ``l1 = (k/(2 z)) [log1p(z/(k + alpha)) - log1p(-z/(k - alpha))]``, continuous through
    z = 0 (Taylor limit below |z| < 1e-9 k).

    Parameters
    ----------
    z : float
        The error z2 = x2 - alpha1.
    alpha : float
        The virtual control alpha1.
    bound : float
        The state bound x_bar = k.

    Returns
    -------
    float
        l1 (> 0), with x = z + alpha and alpha clipped into the domain.

    """
    z, alpha, k = _domain(z, alpha, bound)
    return _l1(z, alpha, k)


def iblf_value(z: float, alpha: float, bound: float) -> float:
    """
    Return the IBLF V(z, alpha) = integral_0^z s k^2 / (k^2 - (s + alpha)^2) ds.

    Closed form (math.md section 4), written as
    ``-(k^2/2) log1p((alpha^2 - x^2)/(k^2 - alpha^2)) - alpha z l1``.

    Parameters
    ----------
    z : float
        The error z2 = x2 - alpha1.
    alpha : float
        The virtual control alpha1.
    bound : float
        The state bound x_bar = k.

    Returns
    -------
    float
        V >= 0 (z^2/2 <= V <= z^2 K, Lemma 2), with the inputs clipped into the domain.

    """
    z, alpha, k = _domain(z, alpha, bound)
    k2 = k * k
    # alpha^2 - x^2 = -z (z + 2 alpha), exact for small z.
    first = -0.5 * k2 * math.log1p(-z * (z + 2.0 * alpha) / (k2 - alpha * alpha))
    return first - alpha * z * _l1(z, alpha, k)


def iblf_dv_dz(z: float, alpha: float, bound: float) -> float:
    """
    Return dV/dz = z K = z k^2 / (k^2 - (z + alpha)^2).

    Parameters
    ----------
    z : float
        The error z2 = x2 - alpha1.
    alpha : float
        The virtual control alpha1.
    bound : float
        The state bound x_bar = k.

    Returns
    -------
    float
        dV/dz, with the inputs clipped into the domain.

    """
    z, alpha, k = _domain(z, alpha, bound)
    x = z + alpha
    return z * k * k / (k * k - x * x)


def iblf_dv_dalpha(z: float, alpha: float, bound: float) -> float:
    """
    Return dV/dalpha = z (K - l1).

    Parameters
    ----------
    z : float
        The error z2 = x2 - alpha1.
    alpha : float
        The virtual control alpha1.
    bound : float
        The state bound x_bar = k.

    Returns
    -------
    float
        dV/dalpha, with the inputs clipped into the domain.

    """
    z, alpha, k = _domain(z, alpha, bound)
    x = z + alpha
    return z * (k * k / (k * k - x * x) - _l1(z, alpha, k))
