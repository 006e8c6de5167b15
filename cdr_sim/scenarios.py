"""
The paper's cases and control scenarios, and the project's mission scenarios, as data.

Two kinds of scenario, each a frozen dataclass that round-trips through a plain mapping
(``to_mapping`` / ``from_mapping``) and so through YAML (``to_yaml`` / ``load_scenario``):

- :class:`MissionScenario`: a waypoint mission for the whole robot (guidance + speed and yaw
  controllers + the 3-DOF plant): start pose, waypoints, duration, the water polygons, the
  disturbances per domain, drifts and currents, the per-domain desired speed and bounds, and
  the guidance settings. ``case1`` and ``case2`` are the paper's section 5.1 cases;
  ``cross_domain`` (ground -> water -> ground, the paper's Figure 3) and ``water_current``
  are the project's sim-in-the-loop missions.
- :class:`ControlScenario`: a single-channel controller test of the paper's section 5.2
  (``second_order``, ``speed``, ``yaw_ground``, ``yaw_water``): phases with a set point, a
  bound, a disturbance and the plant's true gain.

Everything here is data: the simulation lives in :mod:`cdr_sim.closed_loop`. The numbers that
the paper leaves open are chosen here and stated in each scenario's ``description`` (and the
reproduction's results.md):

- **Case 1**: the 45-degree line through the origin, waypoints (0, 0), (10, 10) ... (60, 60)
  (the paper's Figure 6 shows six to eight points on the line; the spacing does not change the
  line), start (2, 1) with heading 0 at 2 m/s, a body drift v = -0.5 m/s from 15 s (math.md
  section 1: the drift to the robot's right that makes the ideal heading
  pi/4 + atan(0.5/2) = 1.0304 rad, the paper's 1.031), 28 s, no other disturbance (the paper
  names none for its guidance study).
- **Case 2**: a hexagon with the paper's segment headings 0, pi/4, 3pi/4, pi, -3pi/4, -pi/4:
  corners (0, 0), (32, 0), (32 + 8 sqrt 2, 8 sqrt 2), (32, 16 sqrt 2), (0, 16 sqrt 2),
  (-8 sqrt 2, 8 sqrt 2), back to (0, 0). Long sides 32 m, short sides 16 m: the first side
  takes the whole 0-15 s window and one lap ends just before 70 s at 2 m/s. Start (2, 3),
  heading 0, 2 m/s, no drift.
- Random disturbances use the paper's means and :data:`cdr_sim.disturbances.PAPER_STD` for
  the spread (the paper gives none), redrawn every 10 ms.
"""

from dataclasses import dataclass, field, fields, replace
import math
from typing import Dict, Mapping, Optional, Tuple

from cdr_control.validation import finite_number as _finite
from cdr_control.validation import positive_number as _positive
from cdr_sim import disturbances as dist
import yaml

__all__ = [
    'ChannelDisturbance', 'DomainDisturbance', 'DriftSpec', 'MissionScenario', 'ControlPhase',
    'ControlScenario', 'MISSIONS', 'CONTROL_SCENARIOS', 'get_scenario', 'load_scenario',
    'case1', 'case2', 'cross_domain', 'water_current', 'second_order', 'speed', 'yaw_ground',
    'yaw_water', 'CASE1_IDEAL_HEADING', 'CASE1_DRIFT_HEADING', 'hexagon_corners',
]

DOMAINS = ('ground', 'water')
#: The paper's ideal heading on the Case 1 line before the drift [rad].
CASE1_IDEAL_HEADING = math.pi / 4.0
#: The compensated heading after the drift: pi/4 + atan(0.5 / 2) [rad] (paper: 1.031).
CASE1_DRIFT_HEADING = math.pi / 4.0 + math.atan2(0.5, 2.0)


def _points(name: str, points, minimum: int = 1) -> Tuple[Tuple[float, float], ...]:
    try:
        out = tuple((_finite(f'{name}[{i}].x', p[0]), _finite(f'{name}[{i}].y', p[1]))
                    for i, p in enumerate(points))
    except (TypeError, IndexError):
        raise ValueError(f'{name} must be a list of (x, y) pairs, got {points!r}') from None
    if len(out) < minimum:
        raise ValueError(f'{name} needs at least {minimum} points, got {len(out)}')
    return out


def _domain(name: str, value: str) -> str:
    if value not in DOMAINS:
        raise ValueError(f"{name} must be 'ground' or 'water', got {value!r}")
    return value


def _per_domain(name: str, value, positive: bool = True) -> Dict[str, float]:
    """Return a value per domain from one number or a mapping with a value for each."""
    check = _positive if positive else _finite
    if isinstance(value, Mapping):
        unknown = set(value) - set(DOMAINS)
        if unknown:
            raise ValueError(f'{name} has unknown domains {sorted(unknown)}')
        missing = set(DOMAINS) - set(value)
        if missing:
            raise ValueError(f'{name} needs a value for {sorted(missing)}')
        return {d: check(f'{name}.{d}', value[d]) for d in DOMAINS}
    v = check(name, value)
    return {d: v for d in DOMAINS}


@dataclass(frozen=True)
class ChannelDisturbance:
    """
    The disturbance of one channel (surge m/s^2, sway m/s^2 or yaw rad/s^2).

    Attributes
    ----------
    mean : float
        Mean of the random part.
    std : float
        Standard deviation of the random part (0: a constant ``mean``).
    period : float
        Redraw period of the random part [s] (paper: 0.01).
    steps : tuple of (float, float)
        Steps ``(time, value)`` added from ``time`` on (the second-order scenario's 3 at 20 s).

    """

    mean: float = 0.0
    std: float = 0.0
    period: float = dist.PAPER_PERIOD
    steps: Tuple[Tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, 'mean', _finite('mean', self.mean))
        std = _finite('std', self.std)
        if std < 0.0:
            raise ValueError(f'std must be >= 0, got {self.std!r}')
        object.__setattr__(self, 'std', std)
        object.__setattr__(self, 'period', _positive('period', self.period))
        object.__setattr__(self, 'steps', tuple(
            (_finite('steps.time', s[0]), _finite('steps.value', s[1])) for s in self.steps))

    @property
    def is_zero(self) -> bool:
        """Whether this channel is identically zero."""
        return self.mean == 0.0 and self.std == 0.0 and not self.steps

    def build(self, seed, start_time: float = 0.0, end_time: float = math.inf):
        """
        Return the :class:`cdr_sim.disturbances.Disturbance` this spec describes.

        Parameters
        ----------
        seed : int or str
            Seed of the random part.
        start_time : float
            The random/constant part is zero before this time [s].
        end_time : float
            ... and from this time on.

        Returns
        -------
        cdr_sim.disturbances.Disturbance
            The disturbance (steps are not windowed: they hold from their own time on).

        """
        terms = []
        if self.std > 0.0:
            terms.append(dist.RandomDisturbance(self.mean, self.std, self.period, seed=seed,
                                                start_time=start_time, end_time=end_time))
        elif self.mean != 0.0:
            terms.append(dist.WindowedDisturbance(dist.ConstantDisturbance(self.mean),
                                                  start_time, end_time))
        for time, value in self.steps:
            terms.append(dist.StepDisturbance(time, value))
        if not terms:
            return dist.ConstantDisturbance(0.0)
        return terms[0] if len(terms) == 1 else dist.SumDisturbance(terms)

    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML-able)."""
        return {'mean': self.mean, 'std': self.std, 'period': self.period,
                'steps': [list(s) for s in self.steps]}

    @classmethod
    def from_mapping(cls, mapping: Optional[Mapping]) -> 'ChannelDisturbance':
        """Build from a mapping (missing keys: defaults); ValueError for unknown keys."""
        return _from_mapping(cls, mapping or {})


@dataclass(frozen=True)
class DomainDisturbance:
    """The disturbances of one domain: surge ``u``, sway ``v`` and yaw ``r`` channels."""

    u: ChannelDisturbance = field(default_factory=ChannelDisturbance)
    v: ChannelDisturbance = field(default_factory=ChannelDisturbance)
    r: ChannelDisturbance = field(default_factory=ChannelDisturbance)

    @property
    def is_zero(self) -> bool:
        """Whether every channel is identically zero."""
        return self.u.is_zero and self.v.is_zero and self.r.is_zero

    def build(self, seed, start_time: float = 0.0,
              end_time: float = math.inf) -> dist.DisturbanceProfile:
        """Return the :class:`cdr_sim.disturbances.DisturbanceProfile` (seeds per channel)."""
        return dist.DisturbanceProfile(
            u=self.u.build(f'{seed}/u', start_time, end_time),
            v=self.v.build(f'{seed}/v', start_time, end_time),
            r=self.r.build(f'{seed}/r', start_time, end_time))

    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML-able)."""
        return {'u': self.u.to_mapping(), 'v': self.v.to_mapping(), 'r': self.r.to_mapping()}

    @classmethod
    def from_mapping(cls, mapping: Optional[Mapping]) -> 'DomainDisturbance':
        """Build from ``{'u': {...}, 'v': {...}, 'r': {...}}`` (each optional)."""
        mapping = dict(mapping or {})
        unknown = set(mapping) - {'u', 'v', 'r'}
        if unknown:
            raise ValueError(f'unknown disturbance channels {sorted(unknown)} (u, v, r)')
        return cls(**{k: ChannelDisturbance.from_mapping(v) for k, v in mapping.items()})

    @classmethod
    def paper(cls, domain: str, surge: bool = True, yaw: bool = True) -> 'DomainDisturbance':
        """Return the paper's random disturbances of a domain (means; our spread)."""
        _domain('domain', domain)
        mean = dist.PAPER_MEAN[domain]
        std = dist.PAPER_STD[domain]
        return cls(u=ChannelDisturbance(mean['u'], std['u']) if surge else ChannelDisturbance(),
                   r=ChannelDisturbance(mean['r'], std['r']) if yaw else ChannelDisturbance())


@dataclass(frozen=True)
class DriftSpec:
    """
    A drift added kinematically to the robot's motion.

    Attributes
    ----------
    kind : str
        ``'body'``: a velocity in the body frame (``lateral`` [m/s], FLU: + = left);
        ``'current'``: an earth-frame water current (``east``, ``north`` [m/s]).
    lateral : float
        Body-frame lateral velocity [m/s] (kind 'body').
    east : float
        Earth-frame east velocity [m/s] (kind 'current').
    north : float
        Earth-frame north velocity [m/s] (kind 'current').
    start_time : float
        When it starts [s].
    domains : tuple of str
        Where it acts (a body drift: both domains by default; a current: water).

    """

    kind: str = 'body'
    lateral: float = 0.0
    east: float = 0.0
    north: float = 0.0
    start_time: float = 0.0
    domains: Tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ('body', 'current'):
            raise ValueError(f"drift kind must be 'body' or 'current', got {self.kind!r}")
        for name in ('lateral', 'east', 'north', 'start_time'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        domains = tuple(self.domains) or (DOMAINS if self.kind == 'body' else ('water',))
        for d in domains:
            _domain('drift domain', d)
        object.__setattr__(self, 'domains', domains)

    def build(self):
        """Return the :mod:`cdr_sim.disturbances` drift (BodyDrift or Current)."""
        if self.kind == 'body':
            return dist.BodyDrift(self.lateral, self.start_time, domains=self.domains)
        return dist.Current(self.east, self.north, self.start_time, domains=self.domains)

    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML-able)."""
        return {'kind': self.kind, 'lateral': self.lateral, 'east': self.east,
                'north': self.north, 'start_time': self.start_time,
                'domains': list(self.domains)}

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> 'DriftSpec':
        """Build from a mapping; ValueError for unknown keys or bad values."""
        mapping = dict(mapping)
        if 'domains' in mapping:
            d = mapping['domains']
            mapping['domains'] = (d,) if isinstance(d, str) else tuple(d)
        return _from_mapping(cls, mapping)


def _from_mapping(cls, mapping: Mapping):
    names = {f.name for f in fields(cls)}
    unknown = set(mapping) - names
    if unknown:
        raise ValueError(f'{cls.__name__}: unknown keys {sorted(unknown)} '
                         f'(known: {sorted(names)})')
    kwargs = dict(mapping)
    if 'steps' in kwargs:
        kwargs['steps'] = tuple(tuple(s) for s in kwargs['steps'] or ())
    return cls(**kwargs)


@dataclass(frozen=True)
class MissionScenario:
    """
    A waypoint mission for the whole robot, as data.

    Attributes
    ----------
    name : str
        Short name (``case1``, ``cross_domain``, ...).
    description : str
        What the scenario is and which choices it makes.
    start : tuple of float
        Initial state (x, y, psi, u, v, r) [m, m, rad, m/s, m/s, rad/s]; (x, y, psi) is
        accepted and padded with zeros.
    waypoints : tuple of (float, float)
        The mission [m] in the odom frame (ENU).
    duration : float
        Simulated time [s].
    water : tuple of polygons
        Water areas, each a tuple of (x, y) vertices; everything else is ground.
    disturbances : dict
        ``{'ground': DomainDisturbance, 'water': DomainDisturbance}``.
    drifts : tuple of DriftSpec
        Drifts and currents.
    desired_speed : dict
        u_d per domain [m/s] (paper: 2 on the ground, 1 on water).
    speed_bound : dict
        Surge-speed bound per domain [m/s].
    yaw_rate_bound : dict
        Yaw-rate bound per domain [rad/s] (paper: 2.5 ground, 1.5 water).
    lookahead : float
        Delta [m].
    acceptance_radius : float
        R [m].
    at_end : str
        ``'hold'``, ``'stop'`` or ``'loop'`` (see the guidance API).
    dt : float
        Integration step [s].
    seed : int
        Seed of the random disturbances.
    ideal_heading : tuple of (float, float)
        Optional ``(from_time, heading)`` pairs: the ideal (drift-compensated) heading the
        metrics compare the planned heading with (Case 1).
    windows : tuple of (float, float)
        Optional metric windows ``(t0, t1)`` (Case 1: 0-15 s and 15-28 s).

    """

    name: str
    description: str
    start: Tuple[float, ...]
    waypoints: Tuple[Tuple[float, float], ...]
    duration: float
    water: Tuple[Tuple[Tuple[float, float], ...], ...] = ()
    disturbances: Dict[str, DomainDisturbance] = field(
        default_factory=lambda: {d: DomainDisturbance() for d in DOMAINS})
    drifts: Tuple[DriftSpec, ...] = ()
    desired_speed: Dict[str, float] = field(
        default_factory=lambda: {'ground': 2.0, 'water': 1.0})
    speed_bound: Dict[str, float] = field(
        default_factory=lambda: {'ground': 2.5, 'water': 1.5})
    yaw_rate_bound: Dict[str, float] = field(
        default_factory=lambda: {'ground': 2.5, 'water': 1.5})
    lookahead: float = 2.0
    acceptance_radius: float = 0.01
    at_end: str = 'hold'
    dt: float = 0.001
    seed: int = 1
    ideal_heading: Tuple[Tuple[float, float], ...] = ()
    windows: Tuple[Tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        start = tuple(_finite(f'start[{i}]', v) for i, v in enumerate(self.start))
        if len(start) == 3:
            start = start + (0.0, 0.0, 0.0)
        if len(start) != 6:
            raise ValueError(f'start must be (x, y, psi) or (x, y, psi, u, v, r), got '
                             f'{self.start!r}')
        object.__setattr__(self, 'start', start)
        object.__setattr__(self, 'waypoints', _points('waypoints', self.waypoints, 2))
        object.__setattr__(self, 'duration', _positive('duration', self.duration))
        object.__setattr__(self, 'water', tuple(_points('water polygon', p, 3)
                                                for p in self.water))
        dists = dict(self.disturbances)
        unknown = set(dists) - set(DOMAINS)
        if unknown:
            raise ValueError(f'disturbances has unknown domains {sorted(unknown)}')
        for d in DOMAINS:
            dists.setdefault(d, DomainDisturbance())
            if not isinstance(dists[d], DomainDisturbance):
                dists[d] = DomainDisturbance.from_mapping(dists[d])
        object.__setattr__(self, 'disturbances', dists)
        object.__setattr__(self, 'drifts', tuple(
            d if isinstance(d, DriftSpec) else DriftSpec.from_mapping(d) for d in self.drifts))
        for name in ('desired_speed', 'speed_bound', 'yaw_rate_bound'):
            object.__setattr__(self, name, _per_domain(name, getattr(self, name)))
        for d in DOMAINS:
            if self.desired_speed[d] >= self.speed_bound[d]:
                raise ValueError(f'desired_speed.{d} ({self.desired_speed[d]}) must be below '
                                 f'speed_bound.{d} ({self.speed_bound[d]})')
        object.__setattr__(self, 'lookahead', _positive('lookahead', self.lookahead))
        object.__setattr__(self, 'acceptance_radius',
                           _positive('acceptance_radius', self.acceptance_radius))
        if self.at_end not in ('hold', 'stop', 'loop'):
            raise ValueError(f"at_end must be 'hold', 'stop' or 'loop', got {self.at_end!r}")
        object.__setattr__(self, 'dt', _positive('dt', self.dt))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f'seed must be an int, got {self.seed!r}')
        object.__setattr__(self, 'ideal_heading', tuple(
            (_finite('ideal_heading.time', a), _finite('ideal_heading.value', b))
            for a, b in self.ideal_heading))
        object.__setattr__(self, 'windows', tuple(
            (_finite('windows.t0', a), _finite('windows.t1', b)) for a, b in self.windows))

    # -- derived ------------------------------------------------------------------------------
    @property
    def initial_domain(self) -> str:
        """Return the domain at the start pose."""
        return self.domain_at(self.start[0], self.start[1])

    def terrain_map(self):
        """Return the water areas as a :class:`cdr_control.terrain.TerrainMap`."""
        from cdr_control.terrain import Polygon, TerrainMap
        return TerrainMap([Polygon(p, name=f'water{i}') for i, p in enumerate(self.water)])

    def domain_at(self, x: float, y: float) -> str:
        """Return 'water' inside a water polygon, else 'ground'."""
        if not self.water:
            return 'ground'
        return self.terrain_map().domain_at(x, y)

    def with_changes(self, **changes) -> 'MissionScenario':
        """Return a copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    # -- serialisation ---------------------------------------------------------------------
    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML- and JSON-able) that ``from_mapping`` reads back."""
        return {
            'type': 'mission',
            'name': self.name,
            'description': self.description,
            'start': list(self.start),
            'waypoints': [list(p) for p in self.waypoints],
            'duration': self.duration,
            'water': [[list(v) for v in p] for p in self.water],
            'disturbances': {d: self.disturbances[d].to_mapping() for d in DOMAINS},
            'drifts': [d.to_mapping() for d in self.drifts],
            'desired_speed': dict(self.desired_speed),
            'speed_bound': dict(self.speed_bound),
            'yaw_rate_bound': dict(self.yaw_rate_bound),
            'lookahead': self.lookahead,
            'acceptance_radius': self.acceptance_radius,
            'at_end': self.at_end,
            'dt': self.dt,
            'seed': self.seed,
            'ideal_heading': [list(p) for p in self.ideal_heading],
            'windows': [list(w) for w in self.windows],
        }

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> 'MissionScenario':
        """Build from a mapping such as ``to_mapping`` gives; ValueError on bad content."""
        mapping = dict(mapping)
        kind = mapping.pop('type', 'mission')
        if kind != 'mission':
            raise ValueError(f"not a mission scenario (type {kind!r}, expected 'mission')")
        names = {f.name for f in fields(cls)}
        unknown = set(mapping) - names
        if unknown:
            raise ValueError(f'mission scenario: unknown keys {sorted(unknown)}')
        for req in ('name', 'start', 'waypoints', 'duration'):
            if req not in mapping:
                raise ValueError(f'mission scenario: missing key {req!r}')
        mapping.setdefault('description', '')
        if 'disturbances' in mapping:
            mapping['disturbances'] = {d: DomainDisturbance.from_mapping(v)
                                       for d, v in (mapping['disturbances'] or {}).items()}
        if 'drifts' in mapping:
            mapping['drifts'] = tuple(DriftSpec.from_mapping(d) for d in mapping['drifts'] or ())
        for key in ('ideal_heading', 'windows', 'water'):
            if key in mapping:
                mapping[key] = tuple(mapping[key] or ())
        return cls(**mapping)

    def to_yaml(self) -> str:
        """Return the scenario as YAML text."""
        return yaml.safe_dump(self.to_mapping(), sort_keys=False)


@dataclass(frozen=True)
class ControlPhase:
    """
    One phase of a control scenario, from ``start_time`` until the next phase.

    Attributes
    ----------
    start_time : float
        When the phase begins [s].
    setpoint : float
        The desired value (speed [m/s], yaw [rad], or x1 of the second-order plant).
    bound : float
        The state bound (speed, yaw rate, or x2) during the phase.
    domain : str
        ``'ground'``, ``'water'`` or ``'ideal'`` (the section 5.1 plant): selects the true
        plant gain (mass / inertia of :mod:`cdr_sim.dynamics`).
    disturbance : ChannelDisturbance
        The disturbance acting during the phase (steps hold from their own time on).

    """

    start_time: float
    setpoint: float
    bound: float
    domain: str = 'ground'
    disturbance: ChannelDisturbance = field(default_factory=ChannelDisturbance)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'start_time', _finite('start_time', self.start_time))
        object.__setattr__(self, 'setpoint', _finite('setpoint', self.setpoint))
        object.__setattr__(self, 'bound', _positive('bound', self.bound))
        if self.domain not in DOMAINS + ('ideal',):
            raise ValueError(f"domain must be 'ground', 'water' or 'ideal', got "
                             f'{self.domain!r}')
        if not isinstance(self.disturbance, ChannelDisturbance):
            object.__setattr__(self, 'disturbance',
                               ChannelDisturbance.from_mapping(self.disturbance))

    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML-able)."""
        return {'start_time': self.start_time, 'setpoint': self.setpoint,
                'bound': self.bound, 'domain': self.domain,
                'disturbance': self.disturbance.to_mapping()}


@dataclass(frozen=True)
class ControlScenario:
    """
    A single-channel controller scenario of the paper's section 5.2, as data.

    The plants (math.md section 2, notes): ``second_order`` x1' = x2, x2' = g u + d;
    ``speed`` u' = F_u / m1 + d; ``yaw`` psi' = r, r' = T_r / m3 + d, with m1, m3 the true
    values of the phase's domain and the controller assuming the nominal m = 6.5 kg,
    I = 0.108 kg m^2 (the water phases test the model mismatch).

    Attributes
    ----------
    name : str
        ``second_order``, ``speed``, ``yaw_ground`` or ``yaw_water``.
    description : str
        What it is and which choices it makes.
    channel : str
        ``'second_order'``, ``'speed'`` or ``'yaw'``.
    phases : tuple of ControlPhase
        In time order, the first at t = 0.
    duration : float
        Simulated time [s].
    initial_state : tuple of float
        (x1, x2) for second_order / yaw, (u,) for speed.
    dt : float
        Step [s] (paper: 1 ms).
    seed : int
        Seed of the random disturbances.
    settle_band : float
        Half-width of the settling band as a fraction of the last set-point step (or of the
        set point when the last event is a disturbance).
    input_gain : float
        True g of the ideal second-order plant (and the controller's nominal g).

    """

    name: str
    description: str
    channel: str
    phases: Tuple[ControlPhase, ...]
    duration: float
    initial_state: Tuple[float, ...] = (0.0, 0.0)
    dt: float = 0.001
    seed: int = 1
    settle_band: float = 0.05
    input_gain: float = 1.0

    def __post_init__(self) -> None:
        if self.channel not in ('second_order', 'speed', 'yaw'):
            raise ValueError(f"channel must be 'second_order', 'speed' or 'yaw', got "
                             f'{self.channel!r}')
        phases = tuple(p if isinstance(p, ControlPhase) else _phase_from_mapping(p)
                       for p in self.phases)
        if not phases or phases[0].start_time != 0.0:
            raise ValueError('phases must start with a phase at t = 0')
        if any(b.start_time <= a.start_time for a, b in zip(phases, phases[1:])):
            raise ValueError('phase start times must increase')
        object.__setattr__(self, 'phases', phases)
        object.__setattr__(self, 'duration', _positive('duration', self.duration))
        state = tuple(_finite('initial_state', v) for v in self.initial_state)
        want = 1 if self.channel == 'speed' else 2
        if len(state) != want:
            raise ValueError(f'initial_state of a {self.channel} scenario has {want} values, '
                             f'got {self.initial_state!r}')
        object.__setattr__(self, 'initial_state', state)
        object.__setattr__(self, 'dt', _positive('dt', self.dt))
        object.__setattr__(self, 'settle_band', _positive('settle_band', self.settle_band))
        object.__setattr__(self, 'input_gain', _positive('input_gain', self.input_gain))

    def phase_at(self, t: float) -> ControlPhase:
        """Return the phase active at time ``t``."""
        current = self.phases[0]
        for p in self.phases[1:]:
            if t + 1e-9 >= p.start_time:
                current = p
        return current

    @property
    def last_event_time(self) -> float:
        """Return the time of the last set-point change, domain change or disturbance step."""
        times = [p.start_time for p in self.phases]
        for p in self.phases:
            times.extend(s[0] for s in p.disturbance.steps)
        return max(times)

    @property
    def settle_band_abs(self) -> float:
        """Return the settling band in the units of the set point."""
        if len(self.phases) > 1:
            step = abs(self.phases[-1].setpoint - self.phases[-2].setpoint)
        else:
            step = abs(self.phases[0].setpoint - self.initial_state[0])
        if step == 0.0:
            step = abs(self.phases[-1].setpoint) or 1.0
        return self.settle_band * step

    def with_changes(self, **changes) -> 'ControlScenario':
        """Return a copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    def to_mapping(self) -> dict:
        """Return a plain mapping (YAML- and JSON-able)."""
        return {'type': 'control', 'name': self.name, 'description': self.description,
                'channel': self.channel, 'phases': [p.to_mapping() for p in self.phases],
                'duration': self.duration, 'initial_state': list(self.initial_state),
                'dt': self.dt, 'seed': self.seed, 'settle_band': self.settle_band,
                'input_gain': self.input_gain}

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> 'ControlScenario':
        """Build from a mapping such as ``to_mapping`` gives."""
        mapping = dict(mapping)
        kind = mapping.pop('type', 'control')
        if kind != 'control':
            raise ValueError(f"not a control scenario (type {kind!r}, expected 'control')")
        names = {f.name for f in fields(cls)}
        unknown = set(mapping) - names
        if unknown:
            raise ValueError(f'control scenario: unknown keys {sorted(unknown)}')
        mapping['phases'] = tuple(_phase_from_mapping(p) for p in mapping.get('phases', ()))
        if 'initial_state' in mapping:
            mapping['initial_state'] = tuple(mapping['initial_state'])
        mapping.setdefault('description', '')
        return cls(**mapping)

    def to_yaml(self) -> str:
        """Return the scenario as YAML text."""
        return yaml.safe_dump(self.to_mapping(), sort_keys=False)


def _phase_from_mapping(mapping: Mapping) -> ControlPhase:
    mapping = dict(mapping)
    names = {f.name for f in fields(ControlPhase)}
    unknown = set(mapping) - names
    if unknown:
        raise ValueError(f'control phase: unknown keys {sorted(unknown)}')
    if 'disturbance' in mapping:
        mapping['disturbance'] = ChannelDisturbance.from_mapping(mapping['disturbance'])
    return ControlPhase(**mapping)


# -- the paper's cases ------------------------------------------------------------------------

def case1() -> MissionScenario:
    """Paper section 5.1.1: the 45-degree line, a lateral drift from 15 s, 28 s."""
    return MissionScenario(
        name='case1',
        description=(
            'Paper Case 1: straight line y = x through the origin (waypoints every 10 m '
            'along it), start (2, 1), heading 0, 2 m/s; body drift v = -0.5 m/s (to the '
            "robot's right, math.md section 1) from 15 s, so the ideal heading goes from "
            'pi/4 to pi/4 + atan(0.5/2) = 1.0304 rad; 28 s, no other disturbance.'),
        start=(2.0, 1.0, 0.0, 2.0, 0.0, 0.0),
        waypoints=tuple((10.0 * k, 10.0 * k) for k in range(7)),
        duration=28.0,
        drifts=(DriftSpec(kind='body', lateral=-0.5, start_time=15.0),),
        ideal_heading=((0.0, CASE1_IDEAL_HEADING), (15.0, CASE1_DRIFT_HEADING)),
        windows=((0.0, 15.0), (15.0, 28.0)),
    )


def hexagon_corners(long_side: float = 32.0, short_side: float = 16.0
                    ) -> Tuple[Tuple[float, float], ...]:
    """
    Corners of Case 2's hexagon, closed (the first corner repeated at the end).

    Segment headings 0, pi/4, 3pi/4, pi, -3pi/4, -pi/4 (the paper's list); the two sides
    along x are ``long_side``, the four diagonal ones ``short_side``.

    Parameters
    ----------
    long_side : float
        Length of the sides with heading 0 and pi [m].
    short_side : float
        Length of the diagonal sides [m].

    Returns
    -------
    tuple of (float, float)
        Seven points, the last equal to the first.

    """
    a = short_side / math.sqrt(2.0)
    w = long_side
    return ((0.0, 0.0), (w, 0.0), (w + a, a), (w, 2.0 * a), (0.0, 2.0 * a), (-a, a),
            (0.0, 0.0))


def case2() -> MissionScenario:
    """Paper section 5.1.2: the hexagon, start (2, 3), 70 s, no drift."""
    return MissionScenario(
        name='case2',
        description=(
            'Paper Case 2: hexagon with segment headings 0, pi/4, 3pi/4, pi, -3pi/4, -pi/4; '
            'corners (0, 0), (32, 0), (43.31, 11.31), (32, 22.63), (0, 22.63), '
            '(-11.31, 11.31), back to (0, 0) (our choice: the paper gives only the headings); '
            'start (2, 3), heading 0, 2 m/s; 70 s; no drift, no disturbance.'),
        start=(2.0, 3.0, 0.0, 2.0, 0.0, 0.0),
        waypoints=hexagon_corners(),
        duration=70.0,
        windows=((0.0, 15.0), (15.0, 70.0)),
    )


def cross_domain() -> MissionScenario:
    """Ground -> water -> ground round trip with the paper's disturbances and a cross current."""
    water_surge = ChannelDisturbance(-0.5, dist.PAPER_STD['water']['u'])
    return MissionScenario(
        name='cross_domain',
        description=(
            "The paper's Figure 3 as a mission: start on the ground at (0, 0), drive east "
            'across the shore (x = 25 m) onto the lake, turn north, come back west and return '
            'to the start. Ground: 2 m/s, yaw-rate bound 2.5 rad/s, surge -0.5 and yaw +5 '
            'random disturbances (paper means). Water: 1 m/s, 1.5 rad/s, yaw -5 rad/s^2 '
            '(paper), surge -0.5 m/s^2 (the paper lumps the water resistance into its -3; '
            'the 3-DOF plant models the hydrodynamic drag itself, and the paddles give only '
            '15 N, so a residual like the ground one is applied), and a 0.3 m/s cross '
            'current to the north.'),
        start=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        waypoints=((0.0, 0.0), (40.0, 0.0), (40.0, 12.0), (0.0, 12.0), (0.0, 0.0)),
        duration=90.0,
        water=(((25.0, -20.0), (80.0, -20.0), (80.0, 40.0), (25.0, 40.0)),),
        disturbances={
            'ground': DomainDisturbance.paper('ground'),
            'water': DomainDisturbance(u=water_surge, r=ChannelDisturbance(
                dist.PAPER_MEAN['water']['r'], dist.PAPER_STD['water']['r'])),
        },
        drifts=(DriftSpec(kind='current', east=0.0, north=0.3, domains=('water',)),),
        at_end='stop',
    )


def water_current() -> MissionScenario:
    """Return a lawn-mower survey on open water against a 0.5 m/s current."""
    return MissionScenario(
        name='water_current',
        description=(
            'On water the whole time: a lawn-mower survey (legs of 20 m, 8 m apart) at '
            '1 m/s against a 0.5 m/s current to the north (across the long legs, along the '
            'short ones), with the water yaw disturbance of the paper (-5 rad/s^2) and a '
            'residual surge disturbance of -0.5 m/s^2 (see cross_domain).'),
        start=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        waypoints=((0.0, 0.0), (20.0, 0.0), (20.0, 8.0), (0.0, 8.0), (0.0, 16.0),
                   (20.0, 16.0)),
        duration=100.0,
        water=(((-50.0, -50.0), (70.0, -50.0), (70.0, 70.0), (-50.0, 70.0)),),
        disturbances={
            'water': DomainDisturbance(
                u=ChannelDisturbance(-0.5, dist.PAPER_STD['water']['u']),
                r=ChannelDisturbance(dist.PAPER_MEAN['water']['r'],
                                     dist.PAPER_STD['water']['r'])),
        },
        drifts=(DriftSpec(kind='current', east=0.0, north=0.5, domains=('water',)),),
        at_end='stop',
    )


# -- the paper's control scenarios (section 5.2) --------------------------------------------

def second_order() -> ControlScenario:
    """Ideal second-order plant: desired x1 = 1, step disturbance 3 on x2' at 20 s."""
    return ControlScenario(
        name='second_order',
        description=(
            "Paper Figure 11: x1' = x2, x2' = u + d (g = 1), desired x1 = 1 from rest, "
            'state bound |x2| < 2, no disturbance until 20 s, then a step of 3; 40 s.'),
        channel='second_order',
        phases=(ControlPhase(0.0, 1.0, 2.0, 'ideal',
                             ChannelDisturbance(steps=((20.0, 3.0),))),),
        duration=40.0,
        initial_state=(0.0, 0.0),
    )


def speed() -> ControlScenario:
    """Surge speed: 2 m/s on the ground, 1 m/s on water from 15 s, the paper's disturbances."""
    g = dist.PAPER_MEAN['ground']['u'], dist.PAPER_STD['ground']['u']
    w = dist.PAPER_MEAN['water']['u'], dist.PAPER_STD['water']['u']
    return ControlScenario(
        name='speed',
        description=(
            "Paper Figure 14: u' = F_u / m1 + d from rest; ground (m1 = 6.5 kg) at 2 m/s "
            'with d ~ N(-0.5, 0.1^2) m/s^2, then water from 15 s (true m1 of the water '
            'model, controller still assuming 6.5 kg) at 1 m/s with d ~ N(-3, 0.5^2); '
            'speed bound 2.5 m/s; 30 s.'),
        channel='speed',
        phases=(ControlPhase(0.0, 2.0, 2.5, 'ground', ChannelDisturbance(*g)),
                ControlPhase(15.0, 1.0, 2.5, 'water', ChannelDisturbance(*w))),
        duration=30.0,
        initial_state=(0.0,),
    )


def yaw_ground() -> ControlScenario:
    """Yaw on the ground: -1 rad, then 1 rad at 15 s, mean 5 rad/s^2, bound 2.5 rad/s."""
    d = dist.PAPER_MEAN['ground']['r'], dist.PAPER_STD['ground']['r']
    return ControlScenario(
        name='yaw_ground',
        description=(
            "Paper Figures 15-17: psi' = r, r' = T_r / I + d, I = 0.108 kg m^2, from "
            'psi = 0 at rest; desired -1 rad, then 1 rad at 15 s; d ~ N(5, 1^2) rad/s^2; '
            'yaw-rate bound 2.5 rad/s; 30 s.'),
        channel='yaw',
        phases=(ControlPhase(0.0, -1.0, 2.5, 'ground', ChannelDisturbance(*d)),
                ControlPhase(15.0, 1.0, 2.5, 'ground', ChannelDisturbance(*d))),
        duration=30.0,
        initial_state=(0.0, 0.0),
    )


def yaw_water() -> ControlScenario:
    """Yaw on water: 1 rad, then -1 rad at 15 s, mean -5 rad/s^2, bound 1.5 rad/s."""
    d = dist.PAPER_MEAN['water']['r'], dist.PAPER_STD['water']['r']
    return ControlScenario(
        name='yaw_water',
        description=(
            'Paper Figures 18-19: as yaw_ground on water (true m3 of the water model, '
            'controller assuming 0.108 kg m^2); desired 1 rad, then -1 rad at 15 s; '
            'd ~ N(-5, 1^2) rad/s^2; yaw-rate bound 1.5 rad/s; 30 s.'),
        channel='yaw',
        phases=(ControlPhase(0.0, 1.0, 1.5, 'water', ChannelDisturbance(*d)),
                ControlPhase(15.0, -1.0, 1.5, 'water', ChannelDisturbance(*d))),
        duration=30.0,
        initial_state=(0.0, 0.0),
    )


MISSIONS = {'case1': case1, 'case2': case2, 'cross_domain': cross_domain,
            'water_current': water_current}
CONTROL_SCENARIOS = {'second_order': second_order, 'speed': speed, 'yaw_ground': yaw_ground,
                     'yaw_water': yaw_water}


def get_scenario(name: str):
    """Return a built-in scenario by name (a fresh object)."""
    if name in MISSIONS:
        return MISSIONS[name]()
    if name in CONTROL_SCENARIOS:
        return CONTROL_SCENARIOS[name]()
    raise ValueError(f'unknown scenario {name!r} (known: '
                     f'{sorted(MISSIONS) + sorted(CONTROL_SCENARIOS)})')


def scenario_from_mapping(mapping: Mapping):
    """Build a mission or control scenario from a mapping (its ``type`` key decides)."""
    kind = dict(mapping).get('type', 'mission')
    if kind == 'control':
        return ControlScenario.from_mapping(mapping)
    return MissionScenario.from_mapping(mapping)


def load_scenario(name_or_path: str, overrides: Optional[Mapping] = None):
    """
    Return a built-in scenario by name, or read one from a YAML file.

    Parameters
    ----------
    name_or_path : str
        A name of ``MISSIONS`` / ``CONTROL_SCENARIOS``, or the path of a YAML file holding a
        mapping like ``to_mapping`` gives (a file may also hold ``base: <name>`` and only the
        keys it changes).
    overrides : mapping, optional
        Top-level keys to replace after loading.

    Returns
    -------
    MissionScenario or ControlScenario
        The scenario.

    """
    if name_or_path in MISSIONS or name_or_path in CONTROL_SCENARIOS:
        scenario = get_scenario(name_or_path)
        mapping = scenario.to_mapping()
    else:
        try:
            with open(name_or_path, 'r', encoding='utf-8') as f:
                loaded = yaml.safe_load(f)
        except OSError as exc:
            raise ValueError(f'cannot read scenario {name_or_path!r}: {exc.strerror}') from None
        if not isinstance(loaded, Mapping):
            raise ValueError(f'scenario file {name_or_path!r} does not hold a mapping')
        loaded = dict(loaded)
        base = loaded.pop('base', None)
        mapping = get_scenario(base).to_mapping() if base else {}
        mapping.update(loaded)
    if overrides:
        mapping.update(overrides)
    return scenario_from_mapping(mapping)
