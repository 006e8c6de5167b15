"""
Seeded, reproducible disturbances and drifts for the plant (no rclpy, scalar ``random``).

Disturbances are **accelerations**, as the paper gives them: m/s^2 on surge and sway, rad/s^2
on yaw. They enter the model as u' = ... + a_u, v' = ... + a_v, r' = ... + a_r (the paper's
d_u/m1, d_v/m2, d_r/m3 of formula 12).

The paper's values (section 5.2): surge mean -0.5 m/s^2 on the ground ("air resistance and
mechanical loss") and -3 m/s^2 on water ("water resistance, water flow and the uncertain model
parameters"); yaw mean +5 rad/s^2 on the ground and -5 rad/s^2 on water; Gaussian, redrawn
every 10 ms (math.md section 7). **[choice]** The paper gives no spread. ``PAPER_STD`` uses
0.1 m/s^2 (ground surge), 0.5 m/s^2 (water surge) and 1.0 rad/s^2 (yaw): a mean-dominated
signal (10-20 % of the mean) whose 10 ms redraws are filtered by the plant's inertia
(a 1 m/s^2 std redrawn every 10 ms moves the speed by about 1e-2 m/s rms).

Every disturbance is piecewise constant in time and reports when it may change next
(``segment(t) -> (value, t_next)``), so the plant evaluates it only when that time is reached
and a 1 kHz step costs one comparison. A random disturbance's k-th value is the k-th draw of
``random.Random(seed)``: the value at a time depends only on the seed and the time, not on
how often or in which order it was queried (a query back in time replays the stream).

Drifts are velocities added kinematically (they move the robot without a force):
``BodyDrift`` is a velocity in the body frame (Case 1: v = -0.5 m/s from 15 s, a drift to the
robot's right, math.md section 1 "[choice] Sign of the Case 1 drift"), active on the ground
and on water by default; ``Current`` is an earth-frame (ENU) water current, active on water
only by default. On water the hydrodynamic damping acts on the velocity relative to the water
(Fossen's irrotational-current treatment, see ``cdr_sim.dynamics``).
"""

import math
import random
from typing import Iterable, Mapping, Optional, Tuple, Union

from cdr_control.validation import finite_number as _finite

#: Time tolerance [s] for "has this instant been reached": absorbs float rounding of t.
TIME_EPS = 1e-9
INF = math.inf

#: Paper's disturbance means per domain: surge [m/s^2], yaw [rad/s^2].
PAPER_MEAN = {
    'ground': {'u': -0.5, 'r': 5.0},
    'water': {'u': -3.0, 'r': -5.0},
}
#: Our spread for them (the paper gives none), same units.
PAPER_STD = {
    'ground': {'u': 0.1, 'r': 1.0},
    'water': {'u': 0.5, 'r': 1.0},
}
#: Redraw period of the paper's random disturbances [s].
PAPER_PERIOD = 0.01

DOMAINS = ('ground', 'water')


def _time(name: str, value) -> float:
    """Check a start or end time: finite, or +inf (never)."""
    if isinstance(value, bool):
        raise ValueError(f'{name} must be a time in s, got {value!r}')
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a time in s, got {value!r}') from None
    if math.isnan(f) or f == -INF:
        raise ValueError(f'{name} must be finite or +inf, got {value!r}')
    return f


class Disturbance:
    """
    A scalar, piecewise-constant disturbance of time (base class).

    Subclasses implement ``segment(t) -> (value, t_next)``: the value at ``t`` and the earliest
    time after ``t`` at which it may change (``math.inf`` if never; a continuous disturbance
    may return ``t`` itself, which makes the plant re-evaluate it every step).
    """

    __slots__ = ()

    def segment(self, t: float) -> Tuple[float, float]:
        raise NotImplementedError

    def value(self, t: float) -> float:
        """Return the disturbance at time ``t``."""
        return self.segment(t)[0]

    __call__ = value

    def next_change(self, t: float) -> float:
        """Return the earliest time after ``t`` at which the value may change."""
        return self.segment(t)[1]

    def reset(self) -> None:
        """Restart any random stream from its seed (values are replayed identically)."""

    def reseed(self, seed) -> None:
        """Give every random term a new seed (derived from ``seed``) and restart it."""

    def __add__(self, other) -> 'SumDisturbance':
        return SumDisturbance([self, as_disturbance(other)])

    def __radd__(self, other) -> 'SumDisturbance':
        return SumDisturbance([as_disturbance(other), self])


class ConstantDisturbance(Disturbance):
    """A constant acceleration ``value`` for all t."""

    __slots__ = ('constant',)

    def __init__(self, value: float = 0.0) -> None:
        self.constant = _finite('value', value)

    def segment(self, t: float) -> Tuple[float, float]:
        return self.constant, INF

    def __repr__(self) -> str:
        return f'ConstantDisturbance({self.constant!r})'


class StepDisturbance(Disturbance):
    """``before`` until ``time``, then ``value`` (a step of the paper's section 5.2.1)."""

    __slots__ = ('time', 'step_value', 'before')

    def __init__(self, time: float, value: float, before: float = 0.0) -> None:
        self.time = _finite('time', time)
        self.step_value = _finite('value', value)
        self.before = _finite('before', before)

    def segment(self, t: float) -> Tuple[float, float]:
        if t + TIME_EPS >= self.time:
            return self.step_value, INF
        return self.before, self.time

    def __repr__(self) -> str:
        return f'StepDisturbance({self.time!r}, {self.step_value!r}, before={self.before!r})'


#: Draws a ``RandomDisturbance`` makes at a time (even: the Gaussian draws come in pairs).
DRAW_BLOCK = 64
_TWO_PI = 2.0 * math.pi


def _gauss_block_exact(rng: random.Random, mean: float, std: float, n: int) -> list:
    """
    Return the next ``n`` (even) values of ``rng.gauss(mean, std)``, computed inline.

    The same arithmetic as CPython's ``random.Random.gauss`` (Box-Muller, two values from
    two ``random()`` calls, in the same order and with the same rounding), without a method
    call per value. Only used when ``_check_gauss_block`` confirmed that it reproduces the
    running interpreter's ``gauss`` bit for bit; ``rng`` must have no cached second value.
    """
    rand = rng.random
    cos = math.cos
    sin = math.sin
    sqrt = math.sqrt
    log = math.log
    out = []
    append = out.append
    for _ in range(n >> 1):
        x2pi = rand() * _TWO_PI
        g2rad = sqrt(-2.0 * log(1.0 - rand()))
        append(mean + cos(x2pi) * g2rad * std)
        append(mean + sin(x2pi) * g2rad * std)
    return out


def _gauss_block_calls(rng: random.Random, mean: float, std: float, n: int) -> list:
    """Return the next ``n`` values of ``rng.gauss(mean, std)`` (one call per value)."""
    gauss = rng.gauss
    return [gauss(mean, std) for _ in range(n)]


def _check_gauss_block() -> bool:
    """Return True when ``_gauss_block_exact`` equals ``random.Random.gauss`` here."""
    for seed, mean, std in ((1, 0.0, 1.0), ('check/u', -0.5, 0.1), (7, 5.0, 2.0)):
        reference = random.Random(seed)
        values = [reference.gauss(mean, std) for _ in range(2 * DRAW_BLOCK)]
        rng = random.Random(seed)
        if _gauss_block_exact(rng, mean, std, 2 * DRAW_BLOCK) != values:
            return False
        if getattr(rng, 'gauss_next', None) is not None:
            return False
    return True


#: How the draws are made (``_gauss_block_calls`` if this interpreter's gauss differs).
_gauss_block = _gauss_block_exact if _check_gauss_block() else _gauss_block_calls


class RandomDisturbance(Disturbance):
    """
    Gaussian disturbance N(mean, std^2), redrawn every ``period`` s and held in between.

    Draw k holds on [start_time + k period, start_time + (k+1) period); before
    ``start_time`` and from ``end_time`` on the value is 0. Reproducible: the value at a
    time is a function of (seed, mean, std, period, start_time) only: draw k is the k-th
    value of ``random.Random(seed).gauss(mean, std)``. The draws are made ``DRAW_BLOCK`` at a
    time (the same values, fewer calls per step).
    """

    __slots__ = ('mean', 'std', 'period', 'seed', 'start_time', 'end_time',
                 '_rng', '_k', '_val', '_block', '_block_k0', '_block_end')

    def __init__(self, mean: float, std: float, period: float = PAPER_PERIOD, seed=0,
                 start_time: float = 0.0, end_time: float = INF) -> None:
        self.mean = _finite('mean', mean)
        self.std = _finite('std', std)
        if self.std < 0.0:
            raise ValueError(f'std must be >= 0, got {std!r}')
        self.period = _finite('period', period)
        if not self.period > 0.0:
            raise ValueError(f'period must be > 0, got {period!r}')
        if seed is None or isinstance(seed, bool) or not isinstance(seed, (int, str)):
            raise ValueError(f'seed must be an int or a str, got {seed!r}')
        self.seed = seed
        self.start_time = _finite('start_time', start_time)
        self.end_time = _time('end_time', end_time)
        if self.end_time < self.start_time:
            raise ValueError(f'end_time ({end_time!r}) must be >= start_time ({start_time!r})')
        self.reset()

    def reset(self) -> None:
        self._rng = random.Random(self.seed)
        self._k = -1
        self._val = self.mean
        self._block = []            # draws _block_k0 ... _block_end - 1
        self._block_k0 = 0
        self._block_end = 0

    def reseed(self, seed) -> None:
        self.seed = seed
        self.reset()

    def _draw(self, k: int) -> float:
        """Return draw k (k >= 0), drawing further blocks or replaying the stream as needed."""
        if k < self._block_k0:                     # back in time: replay the stream
            self.reset()
        while k >= self._block_end:
            self._block_k0 = self._block_end
            self._block = _gauss_block(self._rng, self.mean, self.std, DRAW_BLOCK)
            self._block_end = self._block_k0 + DRAW_BLOCK
        return self._block[k - self._block_k0]

    def segment(self, t: float) -> Tuple[float, float]:
        te = t + TIME_EPS
        start = self.start_time
        if te < start:
            return 0.0, start
        if te >= self.end_time:
            return 0.0, INF
        k = int((te - start) // self.period)
        if k != self._k:
            k0 = self._block_k0
            if k0 <= k < self._block_end:
                self._val = self._block[k - k0]
            else:
                self._val = self._draw(k)
            self._k = k
        t_next = start + (k + 1) * self.period
        if t_next > self.end_time:
            t_next = self.end_time
        return self._val, t_next

    def __repr__(self) -> str:
        return (f'RandomDisturbance(mean={self.mean!r}, std={self.std!r}, '
                f'period={self.period!r}, seed={self.seed!r}, start_time={self.start_time!r}, '
                f'end_time={self.end_time!r})')


class WindowedDisturbance(Disturbance):
    """``inner`` on [start_time, end_time), 0 elsewhere."""

    __slots__ = ('inner', 'start_time', 'end_time')

    def __init__(self, inner, start_time: float = 0.0, end_time: float = INF) -> None:
        self.inner = as_disturbance(inner)
        self.start_time = _finite('start_time', start_time)
        self.end_time = _time('end_time', end_time)
        if self.end_time < self.start_time:
            raise ValueError(f'end_time ({end_time!r}) must be >= start_time ({start_time!r})')

    def segment(self, t: float) -> Tuple[float, float]:
        if t + TIME_EPS < self.start_time:
            return 0.0, self.start_time
        if t + TIME_EPS >= self.end_time:
            return 0.0, INF
        value, t_next = self.inner.segment(t)
        return value, min(t_next, self.end_time)

    def reset(self) -> None:
        self.inner.reset()

    def reseed(self, seed) -> None:
        self.inner.reseed(seed)

    def __repr__(self) -> str:
        return f'WindowedDisturbance({self.inner!r}, {self.start_time!r}, {self.end_time!r})'


class SumDisturbance(Disturbance):
    """The sum of several disturbances (also what ``a + b`` gives)."""

    __slots__ = ('terms',)

    def __init__(self, terms: Iterable) -> None:
        flat = []
        for term in terms:
            term = as_disturbance(term)
            flat.extend(term.terms if isinstance(term, SumDisturbance) else [term])
        self.terms = tuple(flat)

    def segment(self, t: float) -> Tuple[float, float]:
        total = 0.0
        t_next = INF
        for term in self.terms:
            value, tn = term.segment(t)
            total += value
            if tn < t_next:
                t_next = tn
        return total, t_next

    def reset(self) -> None:
        for term in self.terms:
            term.reset()

    def reseed(self, seed) -> None:
        for i, term in enumerate(self.terms):
            term.reseed(f'{seed}/{i}')

    def __repr__(self) -> str:
        return f'SumDisturbance({list(self.terms)!r})'


def as_disturbance(value) -> Disturbance:
    """Return ``value`` as a Disturbance (numbers and None become constants)."""
    if isinstance(value, Disturbance):
        return value
    if value is None:
        return ConstantDisturbance(0.0)
    return ConstantDisturbance(value)


class DisturbanceProfile:
    """
    One disturbance per channel: surge ``u`` [m/s^2], sway ``v`` [m/s^2], yaw ``r`` [rad/s^2].

    ``profile.at(t) -> (a_u, a_v, a_r)``; ``profile.segment(t) -> (a_u, a_v, a_r, t_next)``.
    Each channel accepts a Disturbance, a number or None (zero).
    """

    __slots__ = ('u', 'v', 'r')

    def __init__(self, u=None, v=None, r=None) -> None:
        self.u = as_disturbance(u)
        self.v = as_disturbance(v)
        self.r = as_disturbance(r)

    def at(self, t: float) -> Tuple[float, float, float]:
        """Return (a_u, a_v, a_r) at time ``t``."""
        return self.u.segment(t)[0], self.v.segment(t)[0], self.r.segment(t)[0]

    def segment(self, t: float) -> Tuple[float, float, float, float]:
        """Return (a_u, a_v, a_r, t_next): the values at ``t`` and when any may change next."""
        au, t_next = self.u.segment(t)
        av, tn = self.v.segment(t)
        if tn < t_next:
            t_next = tn
        ar, tn = self.r.segment(t)
        if tn < t_next:
            t_next = tn
        return au, av, ar, t_next

    def reset(self) -> None:
        """Restart every random stream from its seed."""
        self.u.reset()
        self.v.reset()
        self.r.reset()

    def reseed(self, seed) -> None:
        """Derive a seed per channel from ``seed`` (``'{seed}/u'`` ...) and restart."""
        self.u.reseed(f'{seed}/u')
        self.v.reseed(f'{seed}/v')
        self.r.reseed(f'{seed}/r')

    def __repr__(self) -> str:
        return f'DisturbanceProfile(u={self.u!r}, v={self.v!r}, r={self.r!r})'


def zero_profile() -> DisturbanceProfile:
    """Return a profile that is zero on every channel."""
    return DisturbanceProfile()


def paper_profile(domain: str, seed=0, surge: bool = True, yaw: bool = True,
                  std: Optional[Mapping[str, float]] = None,
                  period: float = PAPER_PERIOD) -> DisturbanceProfile:
    """
    Return the paper's random disturbances for a domain (``PAPER_MEAN``, ``PAPER_STD``).

    ``surge`` / ``yaw`` switch the channels (the paper applies them in separate scenarios);
    ``std`` overrides the spread per channel ('u', 'r').
    """
    if domain not in PAPER_MEAN:
        raise ValueError(f"domain must be 'ground' or 'water', got {domain!r}")
    spread = dict(PAPER_STD[domain])
    if std:
        spread.update(std)
    mean = PAPER_MEAN[domain]
    u = RandomDisturbance(mean['u'], spread['u'], period, seed=f'{seed}/{domain}/u') \
        if surge else None
    r = RandomDisturbance(mean['r'], spread['r'], period, seed=f'{seed}/{domain}/r') \
        if yaw else None
    return DisturbanceProfile(u=u, r=r)


# -- drifts ----------------------------------------------------------------------------------

def _domains(domains) -> frozenset:
    if isinstance(domains, str):
        domains = (domains,)
    result = frozenset(domains)
    bad = result - set(DOMAINS)
    if bad or not result:
        raise ValueError(f'domains must be a non-empty subset of {DOMAINS}, got {domains!r}')
    return result


class Drift:
    """
    A velocity added kinematically (base class).

    ``segment(t, domain) -> (body_u, body_v, east, north, t_next)``: body-frame velocity
    [m/s] (FLU), earth-frame velocity [m/s] (ENU), and when it may change next.
    """

    __slots__ = ('start_time', 'end_time', 'domains')

    def _init_times(self, start_time, end_time, domains) -> None:
        self.start_time = _finite('start_time', start_time)
        self.end_time = _time('end_time', end_time)
        if self.end_time < self.start_time:
            raise ValueError(f'end_time ({end_time!r}) must be >= start_time ({start_time!r})')
        self.domains = _domains(domains)

    def _vector(self) -> Tuple[float, float, float, float]:
        raise NotImplementedError

    def segment(self, t: float, domain: str = 'ground'
                ) -> Tuple[float, float, float, float, float]:
        """Return (body_u, body_v, east, north, t_next) at time ``t`` in ``domain``."""
        if t + TIME_EPS < self.start_time:
            return 0.0, 0.0, 0.0, 0.0, self.start_time
        if t + TIME_EPS >= self.end_time or domain not in self.domains:
            t_next = INF if t + TIME_EPS >= self.end_time else self.end_time
            return 0.0, 0.0, 0.0, 0.0, t_next
        bu, bv, ve, vn = self._vector()
        return bu, bv, ve, vn, self.end_time

    def velocity(self, t: float, domain: str = 'ground') -> Tuple[float, float, float, float]:
        """Return (body_u, body_v, east, north) at time ``t`` in ``domain``."""
        return self.segment(t, domain)[:4]

    def __add__(self, other) -> 'DriftSum':
        return DriftSum([self, other])


class BodyDrift(Drift):
    """
    A lateral (and optionally longitudinal) velocity in the body frame, from ``start_time``.

    Case 1: ``BodyDrift(-0.5, 15.0)``: v = -0.5 m/s, a drift to the robot's right (FLU),
    from 15 s. The robot's own sway state is unchanged; odometry shows v_og = v - 0.5.
    """

    __slots__ = ('lateral_velocity', 'surge_velocity')

    def __init__(self, lateral_velocity: float, start_time: float = 0.0,
                 surge_velocity: float = 0.0, end_time: float = INF,
                 domains=DOMAINS) -> None:
        self.lateral_velocity = _finite('lateral_velocity', lateral_velocity)
        self.surge_velocity = _finite('surge_velocity', surge_velocity)
        self._init_times(start_time, end_time, domains)

    def _vector(self):
        return self.surge_velocity, self.lateral_velocity, 0.0, 0.0

    def __repr__(self) -> str:
        return (f'BodyDrift({self.lateral_velocity!r}, start_time={self.start_time!r}, '
                f'surge_velocity={self.surge_velocity!r}, end_time={self.end_time!r}, '
                f'domains={tuple(sorted(self.domains))!r})')


class Current(Drift):
    """An earth-frame (ENU) water current [m/s] from ``start_time``; on water only by default."""

    __slots__ = ('velocity_east', 'velocity_north')

    def __init__(self, velocity_east: float, velocity_north: float, start_time: float = 0.0,
                 end_time: float = INF, domains=('water',)) -> None:
        self.velocity_east = _finite('velocity_east', velocity_east)
        self.velocity_north = _finite('velocity_north', velocity_north)
        self._init_times(start_time, end_time, domains)

    def _vector(self):
        return 0.0, 0.0, self.velocity_east, self.velocity_north

    def __repr__(self) -> str:
        return (f'Current({self.velocity_east!r}, {self.velocity_north!r}, '
                f'start_time={self.start_time!r}, end_time={self.end_time!r}, '
                f'domains={tuple(sorted(self.domains))!r})')


class DriftSum:
    """The sum of several drifts (also what ``a + b`` gives)."""

    __slots__ = ('terms',)

    def __init__(self, terms: Iterable) -> None:
        flat = []
        for term in terms:
            if isinstance(term, DriftSum):
                flat.extend(term.terms)
            elif isinstance(term, Drift):
                flat.append(term)
            else:
                raise ValueError(f'not a drift: {term!r}')
        self.terms = tuple(flat)

    def segment(self, t: float, domain: str = 'ground'):
        """Return the summed (body_u, body_v, east, north, t_next)."""
        bu = bv = ve = vn = 0.0
        t_next = INF
        for term in self.terms:
            a, b, c, d, tn = term.segment(t, domain)
            bu += a
            bv += b
            ve += c
            vn += d
            if tn < t_next:
                t_next = tn
        return bu, bv, ve, vn, t_next

    def velocity(self, t: float, domain: str = 'ground'):
        """Return the summed (body_u, body_v, east, north)."""
        return self.segment(t, domain)[:4]

    def __add__(self, other) -> 'DriftSum':
        return DriftSum([self, other])

    def __repr__(self) -> str:
        return f'DriftSum({list(self.terms)!r})'


DriftLike = Union[None, Drift, DriftSum, Iterable]


def as_drift(drift: DriftLike) -> Optional[DriftSum]:
    """Return ``drift`` (None, a drift, a sum or an iterable of drifts) as a DriftSum or None."""
    if drift is None:
        return None
    if isinstance(drift, DriftSum):
        return drift
    if isinstance(drift, Drift):
        return DriftSum([drift])
    return DriftSum(list(drift))
