# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Seeded disturbances (reproducible, requested statistics, zero-order hold) and drifts."""

import math

from cdr_sim.disturbances import (as_disturbance, as_drift, BodyDrift, ConstantDisturbance,
                                  Current, DisturbanceProfile, DriftSum, PAPER_MEAN,
                                  paper_profile, PAPER_STD, RandomDisturbance, StepDisturbance,
                                  SumDisturbance, WindowedDisturbance)
import numpy as np
import pytest


def samples(d, n, period=0.01, t0=0.0):
    """Value of d at the middle of each of n hold periods."""
    return np.array([d.value(t0 + (k + 0.5) * period) for k in range(n)])


def test_random_is_reproducible_per_seed():
    a = samples(RandomDisturbance(-0.5, 0.2, seed=7), 500)
    b = samples(RandomDisturbance(-0.5, 0.2, seed=7), 500)
    c = samples(RandomDisturbance(-0.5, 0.2, seed=8), 500)
    np.testing.assert_array_equal(a, b)
    assert np.all(a != c)
    s1 = samples(RandomDisturbance(1.0, 1.0, seed='run-3/water/u'), 50)
    s2 = samples(RandomDisturbance(1.0, 1.0, seed='run-3/water/u'), 50)
    np.testing.assert_array_equal(s1, s2)


@pytest.mark.parametrize('mean, std', [(-0.5, 0.1), (-3.0, 0.5), (5.0, 1.0), (-5.0, 1.0),
                                       (0.0, 2.0)])
def test_random_has_the_requested_mean_and_std(mean, std):
    n = 20000
    x = samples(RandomDisturbance(mean, std, seed=123), n)
    # 5-sigma bounds from the sample size: se(mean) = std / sqrt(n),
    # se(std) ~ std / sqrt(2 (n - 1)) for Gaussian samples.
    np.testing.assert_allclose(x.mean(), mean, atol=5.0 * std / math.sqrt(n))
    np.testing.assert_allclose(x.std(ddof=1), std, atol=5.0 * std / math.sqrt(2.0 * (n - 1)))


def test_random_zero_order_hold_and_boundaries():
    d = RandomDisturbance(0.0, 1.0, period=0.01, seed=1)
    v0 = d.value(0.0)
    # Constant within a period, on the 1 ms steps a plant takes (t = k * 1e-3 as floats).
    for k in range(10):
        assert d.value(k * 1e-3) == v0
    v1 = d.value(0.01)
    assert v1 != v0
    # t accumulated by repeated float addition lands on the boundary too.
    t = 0.0
    for _ in range(10):
        t += 0.001
    assert t != 0.01 and d.value(t) == v1
    value, t_next = d.segment(0.0123)
    assert t_next == pytest.approx(0.02)
    assert value == d.value(0.015)


def test_random_value_is_a_function_of_time_not_of_query_order():
    d = RandomDisturbance(0.0, 1.0, seed=5)
    forward = [d.value(k * 0.01) for k in range(100)]
    backward = [d.value(k * 0.01) for k in reversed(range(100))][::-1]
    assert forward == backward
    fresh = RandomDisturbance(0.0, 1.0, seed=5)
    assert fresh.value(0.73) == forward[73]          # skipping ahead gives the same draw


def test_random_reset_and_reseed():
    d = RandomDisturbance(0.0, 1.0, seed=5)
    a = [d.value(k * 0.01) for k in range(20)]
    d.reset()
    assert [d.value(k * 0.01) for k in range(20)] == a
    d.reseed(6)
    assert [d.value(k * 0.01) for k in range(20)] != a
    assert d.seed == 6


def test_random_window_and_zero_std():
    d = RandomDisturbance(2.0, 0.0, start_time=1.0, end_time=2.0)
    assert d.value(0.5) == 0.0
    assert d.segment(0.5) == (0.0, 1.0)
    assert d.value(1.0) == 2.0 and d.value(1.999) == 2.0
    assert d.value(2.0) == 0.0
    assert d.segment(2.5) == (0.0, math.inf)


def test_step_constant_window_and_sum():
    step = StepDisturbance(20.0, 3.0)
    assert step.value(19.999) == 0.0 and step.value(20.0) == 3.0
    assert step.segment(10.0) == (0.0, 20.0)
    assert step.segment(25.0) == (3.0, math.inf)
    const = ConstantDisturbance(-0.5)
    total = step + const + 1.0
    assert isinstance(total, SumDisturbance) and len(total.terms) == 3
    assert total.value(0.0) == pytest.approx(0.5)
    assert total.value(21.0) == pytest.approx(3.5)
    assert total.segment(0.0)[1] == 20.0
    assert (0.25 + const).value(3.0) == pytest.approx(-0.25)
    win = WindowedDisturbance(const, 1.0, 3.0)
    assert [win.value(t) for t in (0.0, 1.0, 2.9, 3.0)] == [0.0, -0.5, -0.5, 0.0]
    assert as_disturbance(None).value(1.0) == 0.0
    assert as_disturbance(2).value(1.0) == 2.0


def test_sum_of_random_terms_statistics():
    n = 20000
    d = RandomDisturbance(1.0, 0.3, seed=1) + RandomDisturbance(-2.0, 0.4, seed=2)
    x = samples(d, n)
    std = 0.5                                          # sqrt(0.3^2 + 0.4^2)
    np.testing.assert_allclose(x.mean(), -1.0, atol=5.0 * std / math.sqrt(n))
    np.testing.assert_allclose(x.std(ddof=1), std, atol=5.0 * std / math.sqrt(2.0 * (n - 1)))
    d.reseed(9)
    assert not np.array_equal(samples(d, 10), x[:10])


def test_profile_channels():
    prof = DisturbanceProfile(u=-0.5, r=StepDisturbance(1.0, 5.0))
    assert prof.at(0.0) == (-0.5, 0.0, 0.0)
    assert prof.at(1.0) == (-0.5, 0.0, 5.0)
    assert prof.segment(0.5) == (-0.5, 0.0, 0.0, 1.0)
    zero = DisturbanceProfile()
    assert zero.segment(3.0) == (0.0, 0.0, 0.0, math.inf)


@pytest.mark.parametrize('domain', ['ground', 'water'])
def test_paper_profile_means(domain):
    n = 20000
    prof = paper_profile(domain, seed=4)
    values = np.array([prof.at((k + 0.5) * 0.01) for k in range(n)])
    for i, ch in ((0, 'u'), (2, 'r')):
        mean, std = PAPER_MEAN[domain][ch], PAPER_STD[domain][ch]
        np.testing.assert_allclose(values[:, i].mean(), mean, atol=5.0 * std / math.sqrt(n))
    assert np.all(values[:, 1] == 0.0)
    assert PAPER_MEAN['ground'] == {'u': -0.5, 'r': 5.0}
    assert PAPER_MEAN['water'] == {'u': -3.0, 'r': -5.0}
    only_yaw = paper_profile(domain, surge=False)
    assert only_yaw.at(0.3)[0] == 0.0 and only_yaw.at(0.3)[2] != 0.0
    # different seeds per domain and channel; reseed derives new ones
    a = paper_profile(domain, seed=1).at(0.5)
    b = paper_profile(domain, seed=2).at(0.5)
    assert a != b
    prof.reseed(11)
    assert prof.at(0.5) != paper_profile(domain, seed=4).at(0.5)


def test_body_drift_case_1():
    drift = BodyDrift(-0.5, 15.0)
    assert drift.velocity(14.0) == (0.0, 0.0, 0.0, 0.0)
    assert drift.segment(14.0) == (0.0, 0.0, 0.0, 0.0, 15.0)
    assert drift.velocity(15.0) == (0.0, -0.5, 0.0, 0.0)
    assert drift.velocity(20.0, 'water') == (0.0, -0.5, 0.0, 0.0)
    assert drift.segment(20.0)[4] == math.inf


def test_current_acts_on_water_only_by_default():
    cur = Current(0.3, -0.2, start_time=2.0)
    assert cur.velocity(3.0, 'water') == (0.0, 0.0, 0.3, -0.2)
    assert cur.velocity(3.0, 'ground') == (0.0, 0.0, 0.0, 0.0)
    assert cur.velocity(1.0, 'water') == (0.0, 0.0, 0.0, 0.0)
    everywhere = Current(0.3, -0.2, domains=('ground', 'water'))
    assert everywhere.velocity(0.0, 'ground') == (0.0, 0.0, 0.3, -0.2)
    ended = Current(1.0, 0.0, end_time=5.0)
    assert ended.velocity(5.0, 'water') == (0.0, 0.0, 0.0, 0.0)


def test_drift_sum():
    total = BodyDrift(-0.5, 1.0) + Current(0.1, 0.2, start_time=2.0)
    assert isinstance(total, DriftSum)
    assert total.segment(0.0, 'water') == (0.0, 0.0, 0.0, 0.0, 1.0)
    assert total.segment(1.5, 'water') == (0.0, -0.5, 0.0, 0.0, 2.0)
    assert total.velocity(3.0, 'water') == (0.0, -0.5, 0.1, 0.2)
    assert as_drift(None) is None
    assert as_drift([BodyDrift(1.0)]).velocity(0.0) == (0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        as_drift([1.0])


@pytest.mark.parametrize('make', [
    lambda: RandomDisturbance(math.nan, 1.0),
    lambda: RandomDisturbance(0.0, -1.0),
    lambda: RandomDisturbance(0.0, 1.0, period=0.0),
    lambda: RandomDisturbance(0.0, 1.0, seed=None),
    lambda: RandomDisturbance(0.0, 1.0, seed=1.5),
    lambda: RandomDisturbance(0.0, 1.0, start_time=2.0, end_time=1.0),
    lambda: StepDisturbance(math.inf, 1.0),
    lambda: ConstantDisturbance(math.nan),
    lambda: ConstantDisturbance('x'),
    lambda: ConstantDisturbance(True),
    lambda: BodyDrift(math.nan),
    lambda: BodyDrift(0.5, domains=('air',)),
    lambda: BodyDrift(0.5, domains=()),
    lambda: Current(0.1, math.inf),
    lambda: Current(0.1, 0.1, start_time=3.0, end_time=1.0),
])
def test_invalid_arguments_raise(make):
    with pytest.raises(ValueError):
        make()


@pytest.mark.parametrize('mean, std, seed', [(-0.5, 0.1, 'mc3/ground/u'), (5.0, 1.0, 11),
                                             (0.0, 0.0, 2)])
def test_random_draws_are_the_gauss_stream_of_the_seed(mean, std, seed):
    # The draws are made in blocks (DRAW_BLOCK at a time); draw k must stay the k-th value
    # of random.Random(seed).gauss(mean, std), across block ends, jumps and replays.
    import random
    from cdr_sim.disturbances import DRAW_BLOCK
    n = 3 * DRAW_BLOCK + 5
    rng = random.Random(seed)
    stream = [rng.gauss(mean, std) for _ in range(n)]
    d = RandomDisturbance(mean, std, period=0.01, seed=seed)
    assert samples(d, n).tolist() == stream
    for k in (2 * DRAW_BLOCK + 1, 3, DRAW_BLOCK - 1, DRAW_BLOCK, n - 1, 0):
        assert d.value((k + 0.5) * 0.01) == stream[k]
    d.reset()
    assert d.value((n - 1.5) * 0.01) == stream[n - 2]
    assert d.segment(0.005) == (stream[0], 0.01)
