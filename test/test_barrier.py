# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The integral barrier terms (math.md section 4) against quadrature and finite differences."""

import math
import random

from cdr_control.control.barrier import (barrier_gain, CLIP_FRACTION, clip_state,
                                         iblf_dv_dalpha, iblf_dv_dz, iblf_l1, iblf_value)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from scipy.integrate import quad


def _random_points(n=400, seed=7):
    """Return (z, alpha, k) with |alpha| < 0.95 k and |z + alpha| < 0.95 k, seeded."""
    rng = random.Random(seed)
    pts = []
    while len(pts) < n:
        k = rng.uniform(0.3, 5.0)
        alpha = rng.uniform(-0.95, 0.95) * k
        x = rng.uniform(-0.95, 0.95) * k
        pts.append((x - alpha, alpha, k))
    return pts


def _integrand(s, alpha, k):
    return s * k * k / (k * k - (s + alpha) ** 2)


def test_value_matches_quadrature():
    got, want = [], []
    for z, alpha, k in _random_points():
        got.append(iblf_value(z, alpha, k))
        want.append(quad(_integrand, 0.0, z, args=(alpha, k), epsabs=1e-14, epsrel=1e-13)[0])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-13)


def test_value_is_positive_definite_and_within_lemma_2():
    for z, alpha, k in _random_points(seed=11):
        v = iblf_value(z, alpha, k)
        gain = barrier_gain(z + alpha, k)
        assert 0.5 * z * z * (1.0 - 1e-9) <= v <= z * z * gain * (1.0 + 1e-9) + 1e-15
    assert iblf_value(0.0, 0.3, 1.0) == 0.0


def test_dv_dz_matches_central_difference():
    got, want = [], []
    for z, alpha, k in _random_points(seed=3):
        h = 1e-6 * k
        got.append(iblf_dv_dz(z, alpha, k))
        want.append((iblf_value(z + h, alpha, k) - iblf_value(z - h, alpha, k)) / (2.0 * h))
        # dV/dz = z K is the integrand at the upper limit.
        assert got[-1] == pytest.approx(_integrand(z, alpha, k), rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)


def test_dv_dalpha_matches_central_difference():
    got, want = [], []
    for z, alpha, k in _random_points(seed=5):
        h = 1e-6 * k
        got.append(iblf_dv_dalpha(z, alpha, k))
        want.append((iblf_value(z, alpha + h, k) - iblf_value(z, alpha - h, k)) / (2.0 * h))
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)


def test_l1_is_k_minus_dv_dalpha_over_z():
    for z, alpha, k in _random_points(seed=9):
        if abs(z) < 1e-3:
            continue
        h = 1e-6 * k
        fd = (iblf_value(z, alpha + h, k) - iblf_value(z, alpha - h, k)) / (2.0 * h)
        want = barrier_gain(z + alpha, k) - fd / z
        assert iblf_l1(z, alpha, k) == pytest.approx(want, rel=1e-5)


def test_l1_reference_values_through_zero():
    # math.md section 4: k = 2, alpha = 0.7.
    assert iblf_l1(1e-3, 0.7, 2.0) == pytest.approx(1.139829, abs=5e-7)
    assert iblf_l1(1e-6, 0.7, 2.0) == pytest.approx(1.1396014, abs=5e-8)
    assert iblf_l1(0.0, 0.7, 2.0) == pytest.approx(4.0 / (4.0 - 0.49), rel=1e-15)
    assert iblf_l1(0.0, 0.7, 2.0) == pytest.approx(1.1396011, abs=5e-8)
    assert iblf_l1(-1e-6, 0.7, 2.0) == pytest.approx(1.1396009, abs=5e-8)
    # The differences are the true slope alpha k^2 / (k^2 - alpha^2)^2.
    slope = 0.7 * 4.0 / (4.0 - 0.49) ** 2
    fd = (iblf_l1(1e-6, 0.7, 2.0) - iblf_l1(-1e-6, 0.7, 2.0)) / 2e-6
    assert fd == pytest.approx(slope, rel=1e-4)


def test_l1_is_continuous_across_the_taylor_switch():
    k, alpha = 2.0, -1.3
    edge = 1e-9 * k
    slope = alpha * k * k / (k * k - alpha * alpha) ** 2
    for sign in (1.0, -1.0):
        inside = iblf_l1(sign * edge * 0.999, alpha, k)
        outside = iblf_l1(sign * edge * 1.001, alpha, k)
        assert abs(outside - inside) < abs(slope) * edge * 0.01 + 1e-12


def test_l1_old_squares_reading_differs():
    # The extracted paper's "squares" reading is not the derivative of V (math.md).
    z, alpha, k = 0.4, 0.5, 2.0
    x = z + alpha
    literal = k * k / (2 * z) * math.log((k * k + x * x) * (k * k - alpha * alpha)
                                         / ((k * k - x * x) * (k * k + alpha * alpha)))
    assert abs(literal - iblf_l1(z, alpha, k)) > 0.1


def test_clip_state_and_barrier_gain_guard():
    limit = CLIP_FRACTION * 2.0
    assert clip_state(1.0, 2.0) == (1.0, False)
    assert clip_state(2.0, 2.0) == (limit, True)
    assert clip_state(-7.0, 2.0) == (-limit, True)
    assert clip_state(limit, 2.0) == (limit, True)
    assert barrier_gain(0.0, 2.0) == 1.0
    assert barrier_gain(1.0, 2.0) == pytest.approx(4.0 / 3.0)
    at_bound = barrier_gain(2.0, 2.0)
    assert at_bound == barrier_gain(1e12, 2.0) == barrier_gain(-2.0, 2.0)
    assert at_bound == pytest.approx(1.0 / (1.0 - CLIP_FRACTION ** 2))
    with pytest.raises(ValueError, match='NaN'):
        clip_state(math.nan, 2.0)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match='bound'):
            barrier_gain(0.1, bad)


_finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


@settings(max_examples=300, deadline=None)
@given(z=_finite, alpha=_finite, bound=st.floats(min_value=1e-6, max_value=1e6))
def test_every_term_is_finite_for_finite_input(z, alpha, bound):
    for fn in (iblf_value, iblf_dv_dz, iblf_dv_dalpha, iblf_l1):
        assert math.isfinite(fn(z, alpha, bound))
    assert 1.0 <= barrier_gain(z, bound) < 1.0 / (1.0 - CLIP_FRACTION)
