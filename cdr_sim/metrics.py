"""
The metric functions of the project, generic over arrays of time and values.

Every summary of a run (the paper reproduction, the Monte Carlo study, the sim-in-the-loop run
report) computes its figures here, so that "convergence time" or "bound exceeded" means the
same thing everywhere. The functions take plain sequences or numpy arrays of sample times ``t``
[s] and values, select a time window ``t0 <= t <= t1`` (either end optional) and return plain
Python floats, ints, bools or ``None`` (a time that never happens, or an empty window), ready for
``json.dump``.

Definitions (the paper states none of them; these are the readings the reproduction uses):

- *settle time* (``settle_time``): time from the window start until ``|e|`` enters the band
  ``|e| < tolerance`` and stays there to the end of the window. 0 if it is inside for the whole
  window, ``None`` if it is outside at the end. The paper's "time for y_e < 0.01 m" after the
  drift appears can only mean this (y_e is near zero when the drift starts).
- *first entry* (``first_entry_time``): time until ``|e| < tolerance`` for the first time.
- *overshoot* (``overshoot``): the largest excursion beyond the target, in the direction of the
  step from ``start`` to ``target``, as a fraction of the step size.
- *crossing overshoot* (``crossing_overshoot``): the largest value on the side opposite to the
  window's first sample, e.g. how far past the path a vehicle that starts 0.7 m right of it
  swings to the left. This is how the paper's "0-15 s max y_e" of 0 for LOS reads.
- *steady error* (``steady_error``): the mean ``|e|`` over the last ``tail`` seconds.
- *settling time* (``settling_time``): time from an event (a set-point change, a disturbance
  step) until ``|e| <= band`` for good.
- *bound exceeded* (``bound_exceeded``): ``|x| > bound`` at any sample (strict; the bound may be
  a per-sample array, as after a domain switch).

Angles: functions with an ``angle`` flag wrap differences to [-pi, pi) first (Fossen's ssa).
"""

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

__all__ = [
    'as_array', 'window', 'wrap', 'std_in_window', 'max_abs_in_window', 'mean_abs_in_window',
    'crossing_overshoot', 'settle_time', 'first_entry_time', 'overshoot', 'steady_error',
    'settling_time', 'max_abs', 'bound_exceeded', 'bound_margin', 'violation_fraction',
    'violation_episodes', 'saturation_fraction', 'abs_stats', 'cross_track_by_domain',
    'segment_intervals', 'segment_settle_times', 'mean_or_none', 'json_number',
    'summary_stats',
]


def as_array(values) -> np.ndarray:
    """Return ``values`` as a 1-D float numpy array (a copy only when needed)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1:
        arr = arr.reshape(-1)
    return arr


def wrap(angles) -> np.ndarray:
    """Wrap angles [rad] to [-pi, pi), element-wise (the array form of ``geometry.ssa``)."""
    a = as_array(angles)
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _check_pair(t: np.ndarray, values: np.ndarray) -> None:
    if t.shape != values.shape:
        raise ValueError(f't and values differ in length ({t.size} vs {values.size})')


def window(t, values, t0: Optional[float] = None,
           t1: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
    """
    Select the samples with ``t0 <= t <= t1``.

    Parameters
    ----------
    t : array_like
        Sample times [s], non-decreasing.
    values : array_like
        One value per sample.
    t0 : float, optional
        Window start (inclusive); the first sample if omitted.
    t1 : float, optional
        Window end (inclusive); the last sample if omitted.

    Returns
    -------
    tuple of numpy.ndarray
        The times and values inside the window (possibly empty).

    """
    t = as_array(t)
    v = as_array(values)
    _check_pair(t, v)
    mask = np.ones(t.shape, dtype=bool)
    if t0 is not None:
        mask &= t >= t0 - 1e-12
    if t1 is not None:
        mask &= t <= t1 + 1e-12
    return t[mask], v[mask]


def _reference_time(tw: np.ndarray, t0: Optional[float]) -> float:
    return float(t0) if t0 is not None else float(tw[0])


def std_in_window(t, values, t0=None, t1=None) -> Optional[float]:
    """Return the population standard deviation of the values in the window (``None`` if empty)."""
    _, v = window(t, values, t0, t1)
    return float(np.std(v)) if v.size else None


def max_abs_in_window(t, values, t0=None, t1=None) -> Optional[float]:
    """Largest ``|value|`` in the window (``None`` if empty)."""
    _, v = window(t, values, t0, t1)
    return float(np.max(np.abs(v))) if v.size else None


def mean_abs_in_window(t, values, t0=None, t1=None) -> Optional[float]:
    """Mean ``|value|`` in the window (``None`` if empty)."""
    _, v = window(t, values, t0, t1)
    return float(np.mean(np.abs(v))) if v.size else None


def crossing_overshoot(t, values, t0=None, t1=None) -> Optional[float]:
    """
    Largest excursion to the side opposite the window's first sample.

    A cross-track error that starts at -0.7 m and swings to +0.2 m before settling has a
    crossing overshoot of 0.2 m; one that approaches zero without crossing has 0. If the first
    sample is exactly zero the largest ``|value|`` is returned.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    values : array_like
        Signed values (e.g. the cross-track error y_e [m]).
    t0 : float, optional
        Window start.
    t1 : float, optional
        Window end.

    Returns
    -------
    float or None
        The overshoot (>= 0, in the units of ``values``), ``None`` for an empty window.

    """
    _, v = window(t, values, t0, t1)
    if not v.size:
        return None
    first = v[0]
    if first == 0.0:
        return float(np.max(np.abs(v)))
    opposite = -math.copysign(1.0, first) * v
    return float(max(0.0, np.max(opposite)))


def settle_time(t, error, tolerance: float, t0=None, t1=None,
                angle: bool = False) -> Optional[float]:
    """
    Time from the window start until ``|error| < tolerance`` for the rest of the window.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    error : array_like
        The error signal (e.g. y_e, or a heading minus its ideal value).
    tolerance : float
        Band half-width (> 0).
    t0 : float, optional
        Window start; times are measured from it.
    t1 : float, optional
        Window end.
    angle : bool
        Wrap ``error`` to [-pi, pi) first.

    Returns
    -------
    float or None
        0.0 if inside the band for the whole window; ``None`` if outside at the window's end or
        the window is empty.

    """
    if not tolerance > 0.0:
        raise ValueError(f'tolerance must be > 0, got {tolerance}')
    tw, e = window(t, error, t0, t1)
    if not e.size:
        return None
    if angle:
        e = wrap(e)
    outside = np.abs(e) >= tolerance
    if not outside.any():
        return 0.0
    if outside[-1]:
        return None
    last = int(np.flatnonzero(outside)[-1])
    return float(tw[last + 1] - _reference_time(tw, t0))


def first_entry_time(t, error, tolerance: float, t0=None, t1=None,
                     angle: bool = False) -> Optional[float]:
    """
    Time from the window start until ``|error| < tolerance`` for the first time.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    error : array_like
        The error signal.
    tolerance : float
        Band half-width (> 0).
    t0 : float, optional
        Window start; times are measured from it.
    t1 : float, optional
        Window end.
    angle : bool
        Wrap ``error`` to [-pi, pi) first.

    Returns
    -------
    float or None
        The time, ``None`` if the band is never entered.

    """
    if not tolerance > 0.0:
        raise ValueError(f'tolerance must be > 0, got {tolerance}')
    tw, e = window(t, error, t0, t1)
    if not e.size:
        return None
    if angle:
        e = wrap(e)
    inside = np.flatnonzero(np.abs(e) < tolerance)
    if not inside.size:
        return None
    return float(tw[int(inside[0])] - _reference_time(tw, t0))


def overshoot(t, values, target: float, start: float, t0=None, t1=None,
              angle: bool = False) -> Optional[float]:
    """
    Overshoot of a step response as a fraction of the step ``target - start``.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    values : array_like
        The response (e.g. the planned heading psi_d [rad]).
    target : float
        The final (ideal) value.
    start : float
        The value the step starts from (sets the direction and the size of the step).
    t0 : float, optional
        Window start.
    t1 : float, optional
        Window end.
    angle : bool
        Treat values as angles (differences wrapped to [-pi, pi)).

    Returns
    -------
    float or None
        ``max(0, max((value - target) * sign(step))) / |step|``; ``None`` for an empty window.

    """
    step = target - start
    if angle:
        step = float(wrap([step])[0])
    if step == 0.0 or not math.isfinite(step):
        raise ValueError(f'overshoot needs a non-zero finite step, got {target} - {start}')
    _, v = window(t, values, t0, t1)
    if not v.size:
        return None
    dev = v - target
    if angle:
        dev = wrap(dev)
    signed = dev * math.copysign(1.0, step)
    return float(max(0.0, np.max(signed)) / abs(step))


def steady_error(t, error, tail: float = 2.0, t1=None, angle: bool = False) -> Optional[float]:
    """
    Mean ``|error|`` over the last ``tail`` seconds before ``t1`` (default: the run's end).

    Parameters
    ----------
    t : array_like
        Sample times [s].
    error : array_like
        The error signal.
    tail : float
        Length of the averaging window [s] (> 0).
    t1 : float, optional
        End of the averaging window; the last sample if omitted.
    angle : bool
        Wrap ``error`` to [-pi, pi) first.

    Returns
    -------
    float or None
        The steady error, ``None`` for an empty window.

    """
    if not tail > 0.0:
        raise ValueError(f'tail must be > 0, got {tail}')
    tt = as_array(t)
    if not tt.size:
        return None
    end = float(tt[-1]) if t1 is None else float(t1)
    _, e = window(tt, error, end - tail, end)
    if not e.size:
        return None
    if angle:
        e = wrap(e)
    return float(np.mean(np.abs(e)))


def settling_time(t, error, band: float, event_time: float = 0.0, t1=None,
                  angle: bool = False) -> Optional[float]:
    """
    Time after ``event_time`` until ``|error| <= band`` for good (to ``t1`` or the run's end).

    Parameters
    ----------
    t : array_like
        Sample times [s].
    error : array_like
        The error signal.
    band : float
        Settling band half-width (> 0), e.g. 5 % of the step.
    event_time : float
        The time of the set-point change or disturbance the settling is counted from.
    t1 : float, optional
        End of the observation window.
    angle : bool
        Wrap ``error`` to [-pi, pi) first.

    Returns
    -------
    float or None
        The settling time, ``None`` if the error is outside the band at the end.

    """
    if not band > 0.0:
        raise ValueError(f'band must be > 0, got {band}')
    tw, e = window(t, error, event_time, t1)
    if not e.size:
        return None
    if angle:
        e = wrap(e)
    outside = np.abs(e) > band
    if not outside.any():
        return 0.0
    if outside[-1]:
        return None
    last = int(np.flatnonzero(outside)[-1])
    return float(tw[last + 1] - event_time)


def max_abs(values) -> Optional[float]:
    """Largest ``|value|`` (``None`` for no samples)."""
    v = as_array(values)
    return float(np.max(np.abs(v))) if v.size else None


def _bound_array(values: np.ndarray, bound) -> np.ndarray:
    b = np.asarray(bound, dtype=float)
    if b.ndim == 0:
        return np.full(values.shape, float(b))
    b = b.reshape(-1)
    if b.shape != values.shape:
        raise ValueError(f'bound has {b.size} samples, values {values.size}')
    return b


def bound_margin(values, bound) -> Optional[float]:
    """Smallest ``bound - |value|`` over the samples (negative when exceeded)."""
    v = as_array(values)
    if not v.size:
        return None
    return float(np.min(_bound_array(v, bound) - np.abs(v)))


def bound_exceeded(values, bound) -> bool:
    """Whether ``|value| > bound`` at any sample (``bound``: a number or one per sample)."""
    v = as_array(values)
    if not v.size:
        return False
    return bool(np.any(np.abs(v) > _bound_array(v, bound)))


def violation_fraction(values, bound) -> float:
    """Fraction of the samples with ``|value| > bound`` (0 for no samples)."""
    v = as_array(values)
    if not v.size:
        return 0.0
    return float(np.mean(np.abs(v) > _bound_array(v, bound)))


def violation_episodes(values, bound) -> int:
    """Count the separate stretches of samples with ``|value| > bound``."""
    v = as_array(values)
    if not v.size:
        return 0
    over = (np.abs(v) > _bound_array(v, bound)).astype(np.int8)
    return int(over[0] + np.count_nonzero(np.diff(over) == 1))


def saturation_fraction(commands, limit=None, rel_tol: float = 1e-6) -> float:
    """
    Fraction of the samples at the actuator limit.

    Parameters
    ----------
    commands : array_like
        Either boolean "saturated" flags (``limit`` omitted) or the commands themselves.
    limit : float or array_like, optional
        The actuator limit (> 0); a command with ``|c| >= limit (1 - rel_tol)`` counts.
    rel_tol : float
        Relative tolerance for "at the limit".

    Returns
    -------
    float
        The fraction in [0, 1] (0 for no samples).

    """
    if limit is None:
        flags = np.asarray(commands, dtype=bool).reshape(-1)
        return float(np.mean(flags)) if flags.size else 0.0
    c = as_array(commands)
    if not c.size:
        return 0.0
    lim = _bound_array(c, limit)
    return float(np.mean(np.abs(c) >= lim * (1.0 - rel_tol)))


def abs_stats(values) -> Dict[str, Optional[float]]:
    """Return ``{'mean', 'p95', 'max'}`` of ``|value|`` and the sample count ``n``."""
    v = np.abs(as_array(values))
    if not v.size:
        return {'mean': None, 'p95': None, 'max': None, 'n': 0}
    return {'mean': float(np.mean(v)), 'p95': float(np.percentile(v, 95.0)),
            'max': float(np.max(v)), 'n': int(v.size)}


def cross_track_by_domain(cross_track, domains=None) -> Dict[str, Dict[str, Optional[float]]]:
    """
    Cross-track error statistics (mean, p95, max of ``|y_e|``) overall and per domain.

    Parameters
    ----------
    cross_track : array_like
        y_e [m] per sample.
    domains : sequence, optional
        A domain label per sample (e.g. 'ground' / 'water'); only ``'all'`` when omitted.

    Returns
    -------
    dict
        ``{'all': stats, '<domain>': stats, ...}`` with the stats of ``abs_stats``.

    """
    y = as_array(cross_track)
    out = {'all': abs_stats(y)}
    if domains is None:
        return out
    labels = np.asarray(domains).reshape(-1)
    if labels.shape != y.shape:
        raise ValueError(f'domains has {labels.size} samples, cross_track {y.size}')
    for name in sorted({str(d) for d in labels.tolist()}):
        out[name] = abs_stats(y[labels.astype(str) == name])
    return out


def _stretches(segment_index) -> List[Tuple[int, int]]:
    seg = np.asarray(segment_index).reshape(-1)
    if not seg.size:
        return []
    starts = np.concatenate(([0], np.flatnonzero(seg[1:] != seg[:-1]) + 1)).tolist()
    ends = starts[1:] + [int(seg.size)]
    return list(zip(starts, ends))


def segment_intervals(t, segment_index) -> List[Tuple[int, float, float]]:
    """
    Split a run into the stretches during which one path segment was active.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    segment_index : array_like
        The active segment per sample.

    Returns
    -------
    list of tuple
        ``(segment, t_start, t_end)`` per stretch, in time order; ``t_end`` is the time of the
        next stretch's first sample (or the last sample's time).

    """
    tt = as_array(t)
    seg = np.asarray(segment_index).reshape(-1)
    if seg.shape != tt.shape:
        raise ValueError(f'segment_index has {seg.size} samples, t {tt.size}')
    out = []
    for i0, i1 in _stretches(seg):
        t_end = float(tt[i1]) if i1 < tt.size else float(tt[-1])
        out.append((int(seg[i0]), float(tt[i0]), t_end))
    return out


def segment_settle_times(t, error, segment_index, tolerance: float, t0=None, t1=None,
                         angle: bool = False) -> List[Tuple[int, float, Optional[float]]]:
    """
    Settle time of ``error`` within each path segment that becomes active inside the window.

    Each stretch from a switch to the next switch (or to ``t1``) is treated as its own window:
    the settle time is counted from the switch.

    Parameters
    ----------
    t : array_like
        Sample times [s].
    error : array_like
        The error per sample (e.g. y_e, or psi_d minus the segment angle).
    segment_index : array_like
        The active segment per sample.
    tolerance : float
        Band half-width (> 0).
    t0 : float, optional
        Only stretches that start at or after ``t0`` count.
    t1 : float, optional
        Stretches are cut at ``t1``.
    angle : bool
        Wrap ``error`` to [-pi, pi) first.

    Returns
    -------
    list of tuple
        ``(segment, t_switch, settle_time_or_None)`` per stretch.

    """
    tt = as_array(t)
    e = as_array(error)
    _check_pair(tt, e)
    seg = np.asarray(segment_index).reshape(-1)
    if seg.shape != tt.shape:
        raise ValueError(f'segment_index has {seg.size} samples, t {tt.size}')
    out = []
    for i0, i1 in _stretches(seg):
        ts = float(tt[i0])
        if t0 is not None and ts < t0 - 1e-12:
            continue
        if t1 is not None and ts > t1 + 1e-12:
            continue
        out.append((int(seg[i0]), ts,
                    settle_time(tt[i0:i1], e[i0:i1], tolerance, t0=ts, t1=t1, angle=angle)))
    return out


def mean_or_none(values: Sequence[Optional[float]]) -> Optional[float]:
    """Mean of the values that are not ``None`` (``None`` if there are none)."""
    good = [float(v) for v in values if v is not None and math.isfinite(v)]
    return float(sum(good) / len(good)) if good else None


def summary_stats(values: Sequence[Optional[float]]) -> Dict[str, Optional[float]]:
    """
    Mean, 95th percentile and worst (max) of a list of per-run figures.

    ``None`` entries (a time that never happened) are left out of the statistics and counted
    in ``n_none``.
    """
    good = np.array([float(v) for v in values if v is not None and math.isfinite(v)])
    n_none = len(values) - good.size
    if not good.size:
        return {'mean': None, 'p95': None, 'worst': None, 'n': 0, 'n_none': int(n_none)}
    return {'mean': float(np.mean(good)), 'p95': float(np.percentile(good, 95.0)),
            'worst': float(np.max(good)), 'n': int(good.size), 'n_none': int(n_none)}


def json_number(value) -> Optional[float]:
    """Return a finite float, or ``None`` for ``None``, NaN or an infinity (JSON null)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None
