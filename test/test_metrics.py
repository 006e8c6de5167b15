# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The metric functions of cdr_sim.metrics against signals whose answers are known by hand."""

import json
import math

from cdr_sim import metrics
import numpy as np
import pytest

DT = 0.001


def exp_decay(y0=-0.7, tau=1.0, duration=10.0):
    """Return t and y0 exp(-t / tau): |y| < tol first (and for good) at tau ln(|y0| / tol)."""
    t = np.arange(0.0, duration + DT / 2, DT)
    return t, y0 * np.exp(-t / tau)


def test_window_is_inclusive_and_checks_lengths():
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    tw, vw = metrics.window(t, t, 2.0, 3.0)
    assert tw[0] == pytest.approx(2.0) and tw[-1] == pytest.approx(3.0)
    assert tw.size == 1001
    np.testing.assert_array_equal(tw, vw)
    with pytest.raises(ValueError):
        metrics.window(t, t[:-1])


def test_std_and_max_in_window():
    t = np.arange(0.0, 20.0, DT)
    y = np.where(t < 10.0, 0.0, np.sin(2 * math.pi * t))
    assert metrics.std_in_window(t, y, 0.0, 9.9) == pytest.approx(0.0)
    # a sine over whole periods: std = 1 / sqrt(2), max = 1
    assert metrics.std_in_window(t, y, 10.0, 19.999) == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert metrics.max_abs_in_window(t, y, 10.0, None) == pytest.approx(1.0, abs=1e-5)
    assert metrics.mean_abs_in_window(t, y, 10.0, 19.999) == pytest.approx(2 / math.pi, rel=1e-3)
    assert metrics.std_in_window(t, y, 30.0, 40.0) is None


def test_settle_time_of_an_exponential():
    t, y = exp_decay()
    expected = math.log(0.7 / 0.01)   # 4.248 s
    np.testing.assert_allclose(metrics.settle_time(t, y, 0.01), expected, atol=2 * DT)
    np.testing.assert_allclose(metrics.first_entry_time(t, y, 0.01), expected, atol=2 * DT)
    # measured from the window start
    np.testing.assert_allclose(metrics.settle_time(t, y, 0.01, t0=1.0), expected - 1.0,
                               atol=2 * DT)
    # inside for the whole window -> 0, outside at the end -> None
    assert metrics.settle_time(t, y, 0.01, t0=6.0) == 0.0
    assert metrics.settle_time(t, y, 0.01, t0=0.0, t1=3.0) is None
    with pytest.raises(ValueError):
        metrics.settle_time(t, y, 0.0)


def test_settle_time_differs_from_first_entry_after_a_disturbance():
    # near zero until 15 s, then a bump that decays: the paper's "time for y_e < 0.01 after
    # the drift" is the settle time, not the (immediate) first entry
    t = np.arange(0.0, 28.0, DT)
    s = np.clip(t - 15.0, 0.0, None)
    y = 0.3 * s * np.exp(-s)
    first = metrics.first_entry_time(t, y, 0.01, t0=15.0)
    settle = metrics.settle_time(t, y, 0.01, t0=15.0)
    assert first == 0.0
    # 0.3 s exp(-s) = 0.01 on the decaying side: s = 5.18...
    s_exact = 5.0
    for _ in range(50):
        s_exact = math.log(30.0 * s_exact)
    np.testing.assert_allclose(settle, s_exact, atol=2 * DT)


def test_angle_wrap_in_settle_time_and_overshoot():
    # a heading that settles at -pi + 0.01 against a target of +pi: the error is small
    t = np.arange(0.0, 5.0, DT)
    psi = np.where(t < 2.0, 2.0, -math.pi + 0.01)
    assert metrics.settle_time(t, psi - math.pi, 0.05, angle=True) == pytest.approx(2.0, abs=DT)
    assert metrics.settle_time(t, psi - math.pi, 0.05) is None
    wrapped = metrics.wrap([math.pi, -math.pi, 3 * math.pi, 0.5])
    np.testing.assert_allclose(wrapped, [-math.pi, -math.pi, -math.pi, 0.5], atol=1e-12)


def test_overshoot_fraction():
    t = np.arange(0.0, 10.0, DT)
    # second-order step response 0 -> 0.785 with a 30 % peak
    target = 0.785
    zeta = 0.3579   # exp(-pi zeta / sqrt(1 - zeta^2)) = 0.30
    wn = 2.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    resp = target * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                                   + zeta / math.sqrt(1 - zeta ** 2)
                                                   * np.sin(wd * t)))
    np.testing.assert_allclose(metrics.overshoot(t, resp, target, 0.0), 0.30, atol=2e-3)
    # a monotone approach has none; a downward step measures the excursion below
    assert metrics.overshoot(t, target * (1 - np.exp(-t)), target, 0.0) == 0.0
    down = 1.0 - resp / target * 0.5        # 1 -> 0.5 with a 30 % undershoot
    np.testing.assert_allclose(metrics.overshoot(t, down, 0.5, 1.0), 0.30, atol=2e-3)
    with pytest.raises(ValueError):
        metrics.overshoot(t, resp, 1.0, 1.0)


def test_crossing_overshoot():
    t = np.arange(0.0, 10.0, DT)
    approach = -0.7 * np.exp(-t)
    assert metrics.crossing_overshoot(t, approach) == 0.0
    swing = -0.7 * np.exp(-t) * np.cos(2.0 * t)
    peak = np.max(swing)
    assert peak > 0.05
    assert metrics.crossing_overshoot(t, swing) == pytest.approx(peak)
    # mirrored: starts at +0.7, swings below zero by the same amount
    assert metrics.crossing_overshoot(t, -swing) == pytest.approx(peak)
    assert metrics.crossing_overshoot(t, swing, t0=20.0) is None


def test_steady_error_and_settling_time():
    t = np.arange(0.0, 30.0, DT)
    error = np.where(t < 15.0, 0.1, 0.1 + 0.9 * np.exp(-(t - 15.0)))
    assert metrics.steady_error(t, error, tail=2.0, t1=14.0) == pytest.approx(0.1)
    np.testing.assert_allclose(metrics.steady_error(t, error - 0.1, tail=2.0),
                               np.mean(0.9 * np.exp(-(t[t >= t[-1] - 2.0 - 1e-12] - 15.0))),
                               rtol=1e-6)
    # |e| <= 0.15 after 15 s from ln(0.9 / 0.05) = 2.89 s
    np.testing.assert_allclose(metrics.settling_time(t, error, 0.15, event_time=15.0),
                               math.log(0.9 / 0.05), atol=2 * DT)
    assert metrics.settling_time(t, error, 0.05, event_time=15.0) is None
    assert metrics.settling_time(t, error, 0.2, event_time=20.0) == 0.0


def test_bounds_and_violations():
    x = np.array([0.0, 1.0, 2.4, 2.6, 2.4, -2.7, -2.0, 3.0])
    assert metrics.bound_exceeded(x, 2.5)
    assert not metrics.bound_exceeded(x, 3.0)       # strict: |x| = bound is inside
    assert metrics.bound_margin(x, 2.5) == pytest.approx(-0.5)
    assert metrics.violation_episodes(x, 2.5) == 3
    assert metrics.violation_fraction(x, 2.5) == pytest.approx(3 / 8)
    # a bound per sample (a domain switch from 2.5 to 1.5 at sample 4)
    bound = np.array([2.5] * 4 + [1.5] * 4)
    assert metrics.violation_episodes(np.array([2.4, 2.4, 2.4, 2.4, 1.4, 1.6, 1.4, 1.4]),
                                      bound) == 1
    assert metrics.max_abs(x) == 3.0
    assert metrics.max_abs([]) is None
    assert not metrics.bound_exceeded([], 1.0)


def test_saturation_fraction():
    c = np.array([25.0, 24.0, -25.0, 0.0])
    assert metrics.saturation_fraction(c, 25.0) == pytest.approx(0.5)
    assert metrics.saturation_fraction([True, False, False, False]) == pytest.approx(0.25)
    assert metrics.saturation_fraction([], 1.0) == 0.0


def test_cross_track_by_domain():
    rng = np.random.default_rng(3)
    y = rng.normal(0.0, 0.1, 2000)
    domains = np.array(['ground'] * 1000 + ['water'] * 1000)
    y[1000:] *= 3.0
    stats = metrics.cross_track_by_domain(y, domains)
    assert set(stats) == {'all', 'ground', 'water'}
    assert stats['ground']['n'] == 1000 and stats['all']['n'] == 2000
    np.testing.assert_allclose(stats['water']['mean'], 3 * stats['ground']['mean'],
                               rtol=0.15)
    np.testing.assert_allclose(stats['ground']['p95'], np.percentile(np.abs(y[:1000]), 95))
    assert stats['water']['max'] == pytest.approx(np.max(np.abs(y[1000:])))
    assert metrics.cross_track_by_domain(y)['all']['max'] == pytest.approx(np.max(np.abs(y)))


def test_segment_settle_times():
    # three segments; after each switch y_e jumps and decays with its own time constant
    t = np.arange(0.0, 30.0, DT)
    seg = np.select([t < 10.0, t < 20.0], [0, 1], 2)
    t_local = t - 10.0 * seg
    tau = np.array([0.5, 1.0, 20.0])[seg]
    y = 0.5 * np.exp(-t_local / tau)
    res = metrics.segment_settle_times(t, y, seg, 0.01)
    assert [r[0] for r in res] == [0, 1, 2]
    np.testing.assert_allclose([r[1] for r in res], [0.0, 10.0, 20.0], atol=DT)
    np.testing.assert_allclose(res[0][2], 0.5 * math.log(50), atol=2 * DT)
    np.testing.assert_allclose(res[1][2], math.log(50), atol=2 * DT)
    assert res[2][2] is None
    later = metrics.segment_settle_times(t, y, seg, 0.01, t0=5.0)
    assert [r[0] for r in later] == [1, 2]
    assert metrics.mean_or_none([r[2] for r in res]) == pytest.approx(
        (0.5 * math.log(50) + math.log(50)) / 2, abs=2 * DT)
    intervals = metrics.segment_intervals(t, seg)
    assert [(s, round(a, 3), round(b, 3)) for s, a, b in intervals] == [
        (0, 0.0, 10.0), (1, 10.0, 20.0), (2, 20.0, 29.999)]


def test_summary_stats_and_json_number():
    s = metrics.summary_stats([1.0, 2.0, 3.0, None, 4.0])
    assert s['n'] == 4 and s['n_none'] == 1
    assert s['mean'] == pytest.approx(2.5) and s['worst'] == 4.0
    assert s['p95'] == pytest.approx(np.percentile([1, 2, 3, 4], 95))
    assert metrics.summary_stats([None])['mean'] is None
    assert metrics.json_number(float('nan')) is None
    assert metrics.json_number(None) is None
    assert metrics.json_number(np.float64(2.5)) == 2.5
    assert type(metrics.json_number(np.float64(2.5))) is float
    # everything a metric returns is JSON-serialisable as it is
    t, y = exp_decay()
    json.dumps({'a': metrics.settle_time(t, y, 0.01), 'b': metrics.abs_stats(y),
                'c': metrics.bound_exceeded(y, 1.0), 'd': metrics.violation_episodes(y, 0.1)})
