# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Terrain logic: polygons, the water map, and the debounced terrain-mode estimator."""

import math
import random

from cdr_control.terrain import (parse_polygon, Polygon, TerrainConfig, TerrainEstimator,
                                 TerrainMap)
import numpy as np
import pytest

SQUARE = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
# Water east of the shore line x = 20 (a 100 m x 200 m lake).
LAKE = Polygon([(20.0, -100.0), (120.0, -100.0), (120.0, 100.0), (20.0, 100.0)], name='lake')


# Polygons -----------------------------------------------------------------------------------

@pytest.mark.parametrize('vertices, message', [
    ([], 'at least 3 vertices'),
    ([(0, 0), (1, 0)], 'at least 3 vertices'),
    ([(0, 0), (1, 0), (0, 0)], 'at least 3 vertices'),          # closing vertex dropped
    ([(0, 0), (1, 0), (2, 0)], 'zero area|overlap'),
    ([(0, 0), (4, 0), (4, 4), (2, 0), (0, 4)], 'intersect'),   # a vertex touches an edge
    ([(0, 0), (2, 2), (2, 0), (0, 2)], 'self-intersecting'),   # bow tie
    ([(0, 0), (1, 0), (1, 0), (0, 1)], 'coincide'),
    ([(0, 0), (math.nan, 0), (0, 1)], 'not finite'),
    ([(0, 0), (math.inf, 0), (0, 1)], 'not finite'),
    ([(0, 0), ('a', 0), (0, 1)], r'not an \[x, y\] pair'),
    ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], r'not an \[x, y\] pair'),
    ([(0, 0), (4, 0), (4, 4), (2, 4), (2, 6), (2, 2), (0, 2)], 'overlap|intersect'),
])
def test_invalid_polygons_are_refused_with_a_reason(vertices, message):
    with pytest.raises(ValueError, match=message):
        Polygon(vertices)


def test_concave_polygon_with_an_inner_corner_is_valid():
    # (1, 1) is a reflex vertex: a valid, simple concave polygon with a notch on top.
    poly = Polygon([(0, 0), (2, 0), (2, 2), (1, 1), (0, 2)])
    assert poly.contains(0.5, 0.5) and not poly.contains(1.0, 1.8)
    np.testing.assert_allclose(poly.area, 3.0)


def test_closed_ring_is_accepted_and_area_is_orientation_free():
    ccw = Polygon(SQUARE + [SQUARE[0]])
    cw = Polygon(list(reversed(SQUARE)))
    assert len(ccw.vertices) == 4
    np.testing.assert_allclose([ccw.area, cw.area], [100.0, 100.0])


def test_contains_and_signed_distance():
    poly = Polygon(SQUARE)
    assert poly.contains(5, 5) and poly.contains(0, 5) and poly.contains(10, 10)  # boundary
    assert not poly.contains(-0.01, 5) and not poly.contains(5, 10.5)
    np.testing.assert_allclose(poly.signed_distance(5, 5), -5.0)
    np.testing.assert_allclose(poly.signed_distance(9, 5), -1.0)
    np.testing.assert_allclose(poly.signed_distance(13, 14), 5.0)
    np.testing.assert_allclose(poly.signed_distance(-2, 5), 2.0)


def test_contains_agrees_with_a_brute_force_reference_on_a_concave_polygon():
    # An L shape: the union of [0, 4] x [0, 2] and [0, 2] x [0, 4].
    poly = Polygon([(0, 0), (4, 0), (4, 2), (2, 2), (2, 4), (0, 4)])
    rng = random.Random(7)
    for _ in range(2000):
        x, y = rng.uniform(-1, 5), rng.uniform(-1, 5)
        expected = (0 <= x <= 4 and 0 <= y <= 2) or (0 <= x <= 2 and 0 <= y <= 4)
        assert poly.contains(x, y) == expected, (x, y)


def test_parse_polygon_string_format_and_errors():
    poly = parse_polygon('[[0, 0], [10, 0], [10, 10], [0, 10]]', name='w')
    assert poly.vertices == tuple(SQUARE)
    assert parse_polygon(poly.to_string()).vertices == poly.vertices
    with pytest.raises(ValueError, match='empty'):
        parse_polygon('  ')
    with pytest.raises(ValueError, match='cannot parse'):
        parse_polygon('[[0, 0], [1, 0]')
    with pytest.raises(ValueError, match='list of'):
        parse_polygon('3.0')
    with pytest.raises(ValueError, match='w: edges'):
        parse_polygon('[[0, 0], [2, 2], [2, 0], [0, 2]]', name='w')


def test_terrain_map_domain_and_water_depth():
    terrain = TerrainMap.from_strings(['[[0, 0], [10, 0], [10, 10], [0, 10]]', '',
                                      '[[20, 0], [30, 0], [30, 10]]'])
    assert len(terrain) == 2
    assert terrain.domain_at(5, 5) == 'water' and terrain.domain_at(25, 1) == 'water'
    assert terrain.domain_at(15, 5) == 'ground'
    np.testing.assert_allclose(terrain.water_depth(5, 5), 5.0)
    np.testing.assert_allclose(terrain.water_depth(15, 5), -5.0)
    assert TerrainMap().domain_at(0, 0) == 'ground'
    assert TerrainMap().water_depth(0, 0) == -math.inf


# The estimator ------------------------------------------------------------------------------

def estimator(**kwargs):
    sources = kwargs.pop('sources', ('operator', 'geofence'))
    initial = kwargs.pop('initial_mode', 'ground')
    return TerrainEstimator(TerrainConfig(sources=sources, **kwargs),
                            geofence=TerrainMap([LAKE]), initial_mode=initial)


@pytest.mark.parametrize('kwargs, message', [
    ({'sources': ()}, 'at least one'),
    ({'sources': ('operator', 'radar')}, 'unknown source'),
    ({'sources': ('geofence', 'geofence')}, 'twice'),
    ({'combination': 'vote'}, 'combination'),
    ({'dwell_time': -1.0}, 'dwell_time must be >= 0'),
    ({'shore_margin': math.nan}, 'shore_margin must be finite'),
    ({'water_threshold': -1.0, 'ground_threshold': -2.0}, 'hysteresis band'),
    ({'min_speed': -0.1}, 'min_speed'),
])
def test_invalid_configuration_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TerrainEstimator(TerrainConfig(**kwargs), geofence=TerrainMap([LAKE]))


def test_geofence_source_needs_a_map_and_initial_mode_is_checked():
    with pytest.raises(ValueError, match='water polygon'):
        TerrainEstimator(TerrainConfig(sources=('geofence',)), geofence=TerrainMap())
    with pytest.raises(ValueError, match='initial_mode'):
        TerrainEstimator(TerrainConfig(sources=('operator',)), initial_mode='air')


def test_driving_into_the_water_switches_after_margin_and_dwell():
    est = estimator(dwell_time=1.0, shore_margin=0.5)
    dt, u = 0.01, 2.0
    switch_t = None
    for k in range(1500):
        t = k * dt
        mode = est.update(t, position=(u * t, 0.0))
        if mode == 'water' and switch_t is None:
            switch_t = t
    # The robot reaches x = 20.5 (margin) at t = 10.25 s; then 1 s of dwell.
    assert switch_t is not None
    np.testing.assert_allclose(switch_t, 11.25, atol=2 * dt)
    assert est.switch_count == 1
    assert 'inside the water' in est.reasons['geofence']


def test_jitter_across_the_shore_line_does_not_flap():
    est = estimator(dwell_time=1.0, shore_margin=0.5)
    rng = random.Random(3)
    modes = []
    for k in range(6000):           # 60 s at 100 Hz, +-0.4 m of jitter around x = 20
        t = k * 0.01
        x = 20.0 + 0.3 * math.sin(2 * math.pi * 0.7 * t) + rng.uniform(-0.1, 0.1)
        modes.append(est.update(t, position=(x, 3.0)))
    assert set(modes) == {'ground'}
    assert est.switch_count == 0


def test_jitter_without_margin_is_held_by_the_dwell_time():
    # No distance margin: only the dwell time keeps the mode; the robot crosses the shore
    # line every 0.25 s, shorter than the 0.5 s dwell.
    est = estimator(dwell_time=0.5, shore_margin=0.0)
    modes = [est.update(k * 0.01, position=(20.0 + (0.2 if (k // 25) % 2 else -0.2), 0.0))
             for k in range(3000)]
    assert set(modes) == {'ground'}
    # Once the robot stays in the water, the mode follows after the dwell time.
    t0 = 30.0
    for k in range(100):
        mode = est.update(t0 + k * 0.01, position=(21.0, 0.0))
    assert mode == 'water'


def test_dwell_restarts_when_the_candidate_goes_back():
    est = estimator(dwell_time=1.0, shore_margin=0.0)
    est.update(0.0, position=(10.0, 0.0))
    assert est.update(0.0, position=(25.0, 0.0)) == 'ground'
    assert est.update(0.9, position=(25.0, 0.0)) == 'ground'
    assert est.update(0.95, position=(10.0, 0.0)) == 'ground'    # back ashore: restart
    assert est.update(1.5, position=(25.0, 0.0)) == 'ground'
    assert est.update(2.4, position=(25.0, 0.0)) == 'ground'
    assert est.update(2.5, position=(25.0, 0.0)) == 'water'
    assert 'switched to water' in est.reasons['decision']


def test_operator_override_is_immediate_and_auto_returns_to_the_geofence():
    est = estimator(dwell_time=2.0)
    assert est.update(0.0, position=(0.0, 0.0)) == 'ground'
    assert est.update(0.1, position=(0.0, 0.0), request='water') == 'water'   # no dwell
    assert 'immediate' in est.reasons['decision']
    for k in range(100):                                # the request holds on dry land
        assert est.update(0.2 + k * 0.1, position=(0.0, 0.0)) == 'water'
    est.update(20.0, position=(0.0, 0.0), request='auto')
    assert est.mode == 'water'                          # back to automatic: dwell applies
    assert est.update(21.9, position=(0.0, 0.0)) == 'water'
    assert est.update(22.0, position=(0.0, 0.0)) == 'ground'
    with pytest.raises(ValueError, match='request'):
        est.update(23.0, request='air')


def test_sources_without_operator_ignore_requests():
    est = estimator(sources=('geofence',), dwell_time=0.0)
    assert est.update(0.0, position=(0.0, 0.0), request='water') == 'ground'
    assert 'operator' not in est.reasons


def test_dynamics_source_switches_on_the_disturbance_estimate_with_hysteresis():
    est = estimator(sources=('dynamics',), dwell_time=0.5)
    rng = random.Random(11)
    modes = []
    for k in range(3000):             # 30 s: ground eta ~ -0.5, water eta ~ -3 from 15 s
        t = k * 0.01
        mean = -0.5 if t < 15.0 else -3.0
        modes.append(est.update(t, disturbance=mean + rng.gauss(0.0, 0.3), speed=1.5))
    modes = np.array(modes)
    times = np.arange(3000) * 0.01
    assert np.all(modes[times < 15.0] == 'ground')
    switch = times[np.argmax(modes == 'water')]
    assert 15.0 <= switch <= 15.7
    assert est.switch_count == 1
    # Inside the band (between the thresholds) the opinion holds.
    assert est.update(31.0, disturbance=-1.6, speed=1.5) == 'water'
    assert 'eta_hat -1.60' in est.reasons['dynamics']


def test_dynamics_source_is_muted_at_low_speed_and_without_data():
    est = estimator(sources=('dynamics',), dwell_time=0.0)
    assert est.update(0.0, disturbance=-3.0, speed=0.1) == 'ground'
    assert 'below' in est.reasons['dynamics']
    assert est.update(0.1, disturbance=None) == 'ground'
    assert 'no opinion' in est.reasons['dynamics']
    assert est.update(0.2, disturbance=-3.0, speed=1.0) == 'water'


def test_priority_falls_through_to_the_next_source_with_an_opinion():
    est = estimator(sources=('operator', 'geofence', 'dynamics'), dwell_time=0.0)
    # No position: the geofence has no opinion, the dynamics decides.
    assert est.update(0.0, position=None, disturbance=-3.0, speed=1.0) == 'water'
    # A position on land: the geofence comes first and says ground.
    assert est.update(0.1, position=(0.0, 0.0), disturbance=-3.0, speed=1.0) == 'ground'


def test_unanimous_needs_the_automatic_sources_to_agree():
    est = estimator(sources=('operator', 'geofence', 'dynamics'), combination='unanimous',
                    dwell_time=0.0, shore_margin=0.0)
    # In the water by the map, but the dynamics still feel ground: no switch.
    assert est.update(0.0, position=(30.0, 0.0), disturbance=-0.5, speed=1.0) == 'ground'
    assert 'disagree' in est.reasons['decision']
    assert est.update(0.1, position=(30.0, 0.0), disturbance=-3.0, speed=1.0) == 'water'
    # The operator still overrides.
    assert est.update(0.2, position=(30.0, 0.0), disturbance=-3.0, speed=1.0,
                      request='ground') == 'ground'


def test_non_finite_inputs_are_refused_and_time_may_restart():
    est = estimator()
    with pytest.raises(ValueError, match='t must be finite'):
        est.update(math.nan)
    with pytest.raises(ValueError, match='x must be finite'):
        est.update(0.0, position=(math.nan, 0.0))
    with pytest.raises(ValueError, match='disturbance'):
        TerrainEstimator(TerrainConfig(sources=('dynamics',))).update(0.0, disturbance=math.inf)
    # A backwards time jump (a restarted simulation) restarts the dwell timer.
    est = estimator(dwell_time=1.0, shore_margin=0.0)
    est.update(10.0, position=(10.0, 0.0))
    est.update(10.5, position=(30.0, 0.0))
    assert est.update(0.0, position=(30.0, 0.0)) == 'ground'
    assert est.update(0.9, position=(30.0, 0.0)) == 'ground'
    assert est.update(1.0, position=(30.0, 0.0)) == 'water'


def test_reset_returns_to_the_initial_mode():
    est = estimator(dwell_time=0.0, initial_mode='water')
    est.update(0.0, position=(0.0, 0.0))
    assert est.mode == 'ground'
    est.reset()
    assert est.mode == 'water' and est.switch_count == 0
