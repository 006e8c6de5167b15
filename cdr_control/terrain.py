"""
Terrain-mode logic: where the water is, and whether the robot is on the ground or on water.

Plain Python (no rclpy), shared by the ``terrain_manager`` node (the robot's belief) and the
``plant`` node (the simulated truth).

- :class:`Polygon`: a simple polygon in the ``odom`` frame (x east, y north), validated
  (at least 3 vertices, finite, non-zero area, not self-intersecting), with point-in-polygon
  and a signed distance to its boundary.
- :class:`TerrainMap`: water polygons; everything outside them is ground.
- :class:`TerrainEstimator`: combines an operator request (``ground`` / ``water`` / ``auto``),
  a geofence (a :class:`TerrainMap` with a shore margin) and an estimate from the dynamics
  (the surge controller's disturbance estimate eta_hat jumps from about -0.5 m/s^2 on the
  ground to about -3 m/s^2 on water, paper section 5.2), debounced with a dwell time, so the
  mode does not flap on the shore line.

Each source keeps its own latched opinion with hysteresis: the geofence flips only once the
robot is ``shore_margin`` metres past the shore line, the dynamics source only once eta_hat
has crossed the far threshold of a band. The combination of the opinions (``priority``: the
first source in ``sources`` with an opinion decides; ``unanimous``: an operator request other
than ``auto`` decides, else the automatic sources must agree) gives a candidate mode, which
becomes the mode once it has persisted for ``dwell_time`` seconds. An explicit operator
request takes effect at once (no dwell): the operator is the authority.
"""

from dataclasses import dataclass
import math
import os
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import yaml

DOMAINS = ('ground', 'water')
REQUESTS = ('ground', 'water', 'auto')
SOURCES = ('operator', 'geofence', 'dynamics')
COMBINATIONS = ('priority', 'unanimous')

Point = Tuple[float, float]


def _cross(o: Point, a: Point, b: Point) -> float:
    """Return the z component of (a - o) x (b - o)."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on_segment(p: Point, q: Point, r: Point) -> bool:
    """Return whether r, known to be collinear with p-q, lies on the closed segment p-q."""
    return (min(p[0], q[0]) <= r[0] <= max(p[0], q[0])
            and min(p[1], q[1]) <= r[1] <= max(p[1], q[1]))


def _segments_intersect(p1: Point, p2: Point, q1: Point, q2: Point, eps: float) -> bool:
    """Return whether the closed segments p1-p2 and q1-q2 share a point."""
    d1 = _cross(q1, q2, p1)
    d2 = _cross(q1, q2, p2)
    d3 = _cross(p1, p2, q1)
    d4 = _cross(p1, p2, q2)
    if ((d1 > eps and d2 < -eps) or (d1 < -eps and d2 > eps)) and \
            ((d3 > eps and d4 < -eps) or (d3 < -eps and d4 > eps)):
        return True
    return ((abs(d1) <= eps and _on_segment(q1, q2, p1))
            or (abs(d2) <= eps and _on_segment(q1, q2, p2))
            or (abs(d3) <= eps and _on_segment(p1, p2, q1))
            or (abs(d4) <= eps and _on_segment(p1, p2, q2)))


def _point_segment_distance(px: float, py: float, a: Point, b: Point) -> float:
    """Return the distance from (px, py) to the segment a-b."""
    dx = b[0] - a[0]
    dy = b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = ((px - a[0]) * dx + (py - a[1]) * dy) / length2
    t = min(1.0, max(0.0, t))
    return math.hypot(px - (a[0] + t * dx), py - (a[1] + t * dy))


class Polygon:
    """
    A simple polygon in the odom frame, validated on construction.

    Parameters
    ----------
    vertices : sequence of (x, y)
        The corners in order (either orientation). A closing vertex equal to the first one
        is accepted and dropped.
    name : str
        A label for messages and diagnostics.

    Raises
    ------
    ValueError
        Fewer than 3 distinct vertices, a non-finite or malformed coordinate, a zero-length
        edge, zero area, or edges that cross or touch (self-intersection).

    """

    def __init__(self, vertices: Iterable[Sequence[float]], name: str = 'polygon') -> None:
        self.name = name
        points: List[Point] = []
        try:
            raw = list(vertices)
        except TypeError:
            raise ValueError(f'{name}: vertices must be a list of [x, y] pairs') from None
        for index, vertex in enumerate(raw):
            try:
                x, y = vertex
                point = (float(x), float(y))
            except (TypeError, ValueError):
                raise ValueError(
                    f'{name}: vertex {index} ({vertex!r}) is not an [x, y] pair of numbers'
                ) from None
            if not (math.isfinite(point[0]) and math.isfinite(point[1])):
                raise ValueError(f'{name}: vertex {index} {point} is not finite')
            points.append(point)
        if len(points) >= 2 and points[0] == points[-1]:
            points.pop()
        if len(points) < 3:
            raise ValueError(f'{name}: a polygon needs at least 3 vertices, got {len(points)}')
        n = len(points)
        for i in range(n):
            if points[i] == points[(i + 1) % n]:
                raise ValueError(f'{name}: vertices {i} and {(i + 1) % n} coincide')
        span = max(max(abs(p[0]) for p in points), max(abs(p[1]) for p in points), 1.0)
        eps = 1e-12 * span * span
        for i in range(n):
            a1, a2 = points[i], points[(i + 1) % n]
            for j in range(i + 1, n):
                b1, b2 = points[j], points[(j + 1) % n]
                if j == i + 1 or (i == 0 and j == n - 1):
                    # Adjacent edges share a vertex; they must not fold back onto each other.
                    shared = a2 if j == i + 1 else a1
                    other_a = a1 if j == i + 1 else a2
                    other_b = b2 if j == i + 1 else b1
                    if abs(_cross(shared, other_a, other_b)) <= eps and \
                            ((other_a[0] - shared[0]) * (other_b[0] - shared[0])
                             + (other_a[1] - shared[1]) * (other_b[1] - shared[1])) > 0.0:
                        raise ValueError(
                            f'{name}: edges {i} and {j} overlap (the outline folds back)')
                    continue
                if _segments_intersect(a1, a2, b1, b2, eps):
                    raise ValueError(f'{name}: edges {i} and {j} intersect '
                                     '(the polygon is self-intersecting)')
        area2 = 0.0
        for i in range(n):
            x0, y0 = points[i]
            x1, y1 = points[(i + 1) % n]
            area2 += x0 * y1 - x1 * y0
        if abs(area2) <= 2.0 * eps:
            raise ValueError(f'{name}: the polygon has zero area')
        self.vertices: Tuple[Point, ...] = tuple(points)
        self.area = abs(area2) / 2.0
        self.bounds = (min(p[0] for p in points), min(p[1] for p in points),
                       max(p[0] for p in points), max(p[1] for p in points))

    def contains(self, x: float, y: float) -> bool:
        """Return whether (x, y) is inside the polygon or on its boundary."""
        if not (self.bounds[0] <= x <= self.bounds[2] and self.bounds[1] <= y <= self.bounds[3]):
            return False
        inside = False
        vertices = self.vertices
        n = len(vertices)
        j = n - 1
        for i in range(n):
            xi, yi = vertices[i]
            xj, yj = vertices[j]
            if _point_segment_distance(x, y, vertices[j], vertices[i]) == 0.0:
                return True
            if (yi > y) != (yj > y):
                x_cross = xi + (y - yi) * (xj - xi) / (yj - yi)
                if x < x_cross:
                    inside = not inside
            j = i
        return inside

    def boundary_distance(self, x: float, y: float) -> float:
        """Return the distance from (x, y) to the polygon's outline (always >= 0)."""
        vertices = self.vertices
        n = len(vertices)
        return min(_point_segment_distance(x, y, vertices[i], vertices[(i + 1) % n])
                   for i in range(n))

    def signed_distance(self, x: float, y: float) -> float:
        """Return the distance to the outline, negative inside the polygon."""
        d = self.boundary_distance(x, y)
        return -d if self.contains(x, y) else d

    def to_string(self) -> str:
        """Return the polygon in the parameter format ``[[x, y], [x, y], ...]``."""
        return '[' + ', '.join(f'[{x!r}, {y!r}]' for x, y in self.vertices) + ']'

    def __repr__(self) -> str:
        return f'Polygon({list(self.vertices)!r}, name={self.name!r})'


def parse_polygon(text, name: str = 'polygon') -> Polygon:
    """
    Build a :class:`Polygon` from its parameter form.

    Parameters
    ----------
    text : str or sequence
        ``'[[x1, y1], [x2, y2], [x3, y3]]'`` (the Nav2 footprint / polygon string format; YAML
        flow syntax) or an already parsed list of pairs.
    name : str
        A label for error messages.

    Raises
    ------
    ValueError
        Unparseable text, or an invalid polygon (see :class:`Polygon`).

    """
    if isinstance(text, str):
        if not text.strip():
            raise ValueError(f'{name}: empty polygon string')
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
            raise ValueError(f'{name}: cannot parse {text!r} ({first})') from None
    else:
        data = text
    if not isinstance(data, (list, tuple)):
        raise ValueError(f'{name}: expected a list of [x, y] pairs, got {text!r}')
    return Polygon(data, name=name)


class TerrainMap:
    """
    Water polygons in the odom frame; everything outside them is ground.

    Parameters
    ----------
    water : iterable of Polygon
        The water areas (they may overlap).

    """

    def __init__(self, water: Iterable[Polygon] = ()) -> None:
        self.water: Tuple[Polygon, ...] = tuple(water)
        for polygon in self.water:
            if not isinstance(polygon, Polygon):
                raise ValueError(f'TerrainMap takes Polygon objects, got {polygon!r}')

    @classmethod
    def from_strings(cls, texts: Iterable[str], prefix: str = 'water') -> 'TerrainMap':
        """Build a map from polygon strings (see :func:`parse_polygon`); empty ones are skipped."""
        polygons = []
        for index, text in enumerate(texts):
            if isinstance(text, str) and not text.strip():
                continue
            polygons.append(parse_polygon(text, name=f'{prefix}[{index}]'))
        return cls(polygons)

    def domain_at(self, x: float, y: float) -> str:
        """Return ``'water'`` if (x, y) is in a water polygon (boundary included), else ground."""
        return 'water' if any(p.contains(x, y) for p in self.water) else 'ground'

    def water_depth(self, x: float, y: float) -> float:
        """
        Return how far (x, y) is inside the water: > 0 inside, < 0 outside (metres).

        Inside, the value is the largest distance to the outline of a polygon that contains
        the point; outside, minus the distance to the nearest polygon. ``-inf`` for a map
        without water. (For overlapping polygons the inside value is a lower bound.)
        """
        if not self.water:
            return -math.inf
        inside = [p.boundary_distance(x, y) for p in self.water if p.contains(x, y)]
        if inside:
            return max(inside)
        return -min(p.boundary_distance(x, y) for p in self.water)

    def __len__(self) -> int:
        return len(self.water)


def _check_finite(name: str, value: float) -> float:
    """Return ``float(value)`` or raise ValueError if it is not a finite number."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return value


@dataclass
class TerrainConfig:
    """
    Settings of :class:`TerrainEstimator` (see the module docstring for the rules).

    Attributes
    ----------
    sources : tuple of str
        Sources in priority order, a subset of ``SOURCES`` without repeats.
    combination : str
        ``'priority'`` or ``'unanimous'``.
    dwell_time : float
        Seconds a new candidate mode must persist before the mode changes (>= 0).
    shore_margin : float
        Metres past the shore line before the geofence flips (>= 0).
    water_threshold : float
        The dynamics source says water once eta_hat <= this (m/s^2). The default -1.0
        separates the paper's -0.5 (ground) from both its -3 (water, drag lumped in) and
        what the surge controller estimates on the 3-DOF plant's water, where the drag is
        modelled (about -0.9 to -1.8 m/s^2 in the ``cross_domain`` mission).
    ground_threshold : float
        The dynamics source says ground once eta_hat >= this; must be > water_threshold
        (default -0.75).
    min_speed : float
        Below this surge speed (m/s) the dynamics source has no opinion (>= 0).

    """

    sources: Tuple[str, ...] = ('operator', 'geofence')
    combination: str = 'priority'
    dwell_time: float = 1.0
    shore_margin: float = 0.5
    water_threshold: float = -1.0
    ground_threshold: float = -0.75
    min_speed: float = 0.3

    def validate(self) -> None:
        """Raise ValueError naming the first invalid setting."""
        sources = tuple(self.sources)
        if not sources:
            raise ValueError('sources must name at least one of ' + ', '.join(SOURCES))
        for source in sources:
            if source not in SOURCES:
                raise ValueError(f'sources: unknown source {source!r} (one of '
                                 + ', '.join(SOURCES) + ')')
        if len(set(sources)) != len(sources):
            raise ValueError(f'sources: {list(sources)} names a source twice')
        if self.combination not in COMBINATIONS:
            raise ValueError(f'combination must be one of {", ".join(COMBINATIONS)}, '
                             f'got {self.combination!r}')
        for name in ('dwell_time', 'shore_margin', 'min_speed'):
            value = _check_finite(name, getattr(self, name))
            if value < 0.0:
                raise ValueError(f'{name} must be >= 0, got {value!r}')
        water = _check_finite('water_threshold', self.water_threshold)
        ground = _check_finite('ground_threshold', self.ground_threshold)
        if not ground > water:
            raise ValueError(f'ground_threshold ({ground!r}) must be above water_threshold '
                             f'({water!r}): they form the hysteresis band')


class TerrainEstimator:
    """
    Decide the terrain mode from the operator, a geofence and the dynamics, with hysteresis.

    Parameters
    ----------
    config : TerrainConfig
        The rules (validated here).
    geofence : TerrainMap, optional
        Where the water is (needed when ``'geofence'`` is a source).
    initial_mode : str
        ``'ground'`` or ``'water'``: the mode before any evidence.

    Raises
    ------
    ValueError
        An invalid configuration or initial mode, or a geofence source without a map.

    """

    def __init__(self, config: Optional[TerrainConfig] = None,
                 geofence: Optional[TerrainMap] = None, initial_mode: str = 'ground') -> None:
        config = TerrainConfig() if config is None else config
        config.validate()
        if initial_mode not in DOMAINS:
            raise ValueError(f'initial_mode must be ground or water, got {initial_mode!r}')
        if 'geofence' in config.sources and (geofence is None or not len(geofence)):
            raise ValueError('the geofence source needs at least one water polygon')
        self.config = config
        self.geofence = geofence if geofence is not None else TerrainMap()
        self.initial_mode = initial_mode
        self.reset()

    def reset(self) -> None:
        """Forget all evidence and return to the initial mode."""
        self.mode = self.initial_mode
        self.candidate = self.initial_mode
        self.request = 'auto'
        self.opinions: Dict[str, Optional[str]] = dict.fromkeys(SOURCES)
        self.reasons: Dict[str, str] = dict.fromkeys(self.config.sources, 'no data')
        self.reasons['decision'] = f'initial mode {self.initial_mode}'
        self.pending_since: Optional[float] = None
        self.last_time: Optional[float] = None
        self.last_switch_time: Optional[float] = None
        self.switch_count = 0

    # The sources -------------------------------------------------------------------------
    def _operator(self, request: Optional[str]) -> Tuple[bool, str]:
        """Record the operator request; return (changed to an explicit request, reason)."""
        changed = False
        if request is not None:
            if request not in REQUESTS:
                raise ValueError(f'request must be one of {", ".join(REQUESTS)}, '
                                 f'got {request!r}')
            changed = request != self.request and request != 'auto'
            self.request = request
        opinion = None if self.request == 'auto' else self.request
        self.opinions['operator'] = opinion
        reason = 'auto (no opinion)' if opinion is None else f'operator requests {opinion}'
        return changed, reason

    def _geofence(self, position: Optional[Tuple[float, float]]) -> str:
        """Update the geofence opinion (hysteresis on the shore margin); return the reason."""
        if position is None:
            self.opinions['geofence'] = None
            return 'no position (no opinion)'
        x = _check_finite('x', position[0])
        y = _check_finite('y', position[1])
        depth = self.geofence.water_depth(x, y)
        margin = self.config.shore_margin
        previous = self.opinions['geofence']
        if previous is None:
            opinion = 'water' if depth >= 0.0 else 'ground'
        elif previous == 'ground' and depth >= margin:
            opinion = 'water'
        elif previous == 'water' and depth <= -margin:
            opinion = 'ground'
        else:
            opinion = previous
        self.opinions['geofence'] = opinion
        where = f'{depth:.2f} m inside the water' if depth >= 0.0 else \
            f'{-depth:.2f} m from the water'
        return f'{opinion} ({where}, margin {margin:g} m)'

    def _dynamics(self, disturbance: Optional[float], speed: Optional[float]) -> str:
        """Update the dynamics opinion (hysteresis band on eta_hat); return the reason."""
        if disturbance is None:
            self.opinions['dynamics'] = None
            return 'no disturbance estimate (no opinion)'
        eta = _check_finite('disturbance', disturbance)
        if speed is not None:
            speed = _check_finite('speed', speed)
            if abs(speed) < self.config.min_speed:
                self.opinions['dynamics'] = None
                return f'speed {speed:.2f} m/s below {self.config.min_speed:g} (no opinion)'
        previous = self.opinions['dynamics']
        if eta <= self.config.water_threshold:
            opinion = 'water'
        elif eta >= self.config.ground_threshold:
            opinion = 'ground'
        elif previous is None:
            # Inside the band with no history: the nearer threshold decides.
            middle = 0.5 * (self.config.water_threshold + self.config.ground_threshold)
            opinion = 'water' if eta < middle else 'ground'
        else:
            opinion = previous
        self.opinions['dynamics'] = opinion
        return (f'{opinion} (eta_hat {eta:.2f} m/s^2; water <= '
                f'{self.config.water_threshold:g}, ground >= {self.config.ground_threshold:g})')

    def _combine(self) -> Tuple[Optional[str], str]:
        """Return the candidate mode from the opinions (None: no evidence) and why."""
        sources = self.config.sources
        if self.config.combination == 'priority':
            for source in sources:
                opinion = self.opinions[source]
                if opinion is not None:
                    return opinion, f'{source} (first source with an opinion)'
            return None, 'no source has an opinion'
        if 'operator' in sources and self.opinions['operator'] is not None:
            return self.opinions['operator'], 'operator override'
        votes = {self.opinions[s] for s in sources if s != 'operator'} - {None}
        if len(votes) == 1:
            return votes.pop(), 'automatic sources agree'
        if not votes:
            return None, 'no source has an opinion'
        return None, 'automatic sources disagree'

    # The step ----------------------------------------------------------------------------
    def update(self, t: float, position: Optional[Tuple[float, float]] = None,
               request: Optional[str] = None, disturbance: Optional[float] = None,
               speed: Optional[float] = None) -> str:
        """
        Take the latest evidence at time ``t`` and return the mode.

        Parameters
        ----------
        t : float
            Time in seconds (monotonic; a backwards jump restarts the dwell timer).
        position : (x, y), optional
            The robot's position in the odom frame; None when unknown or stale.
        request : str, optional
            A new operator request (``ground``, ``water``, ``auto``); None keeps the last.
        disturbance : float, optional
            The surge disturbance estimate eta_hat (m/s^2); None when unknown or stale.
        speed : float, optional
            The surge speed u (m/s), to mute the dynamics source at low speed.

        Returns
        -------
        str
            ``'ground'`` or ``'water'``.

        Raises
        ------
        ValueError
            A non-finite time or input, or an unknown request.

        """
        t = _check_finite('t', t)
        if self.last_time is not None and t < self.last_time:
            self.pending_since = None
        self.last_time = t
        active = self.config.sources
        request_changed, reason = self._operator(request)
        if 'operator' in active:
            self.reasons['operator'] = reason
        if 'geofence' in active:
            self.reasons['geofence'] = self._geofence(position)
        if 'dynamics' in active:
            self.reasons['dynamics'] = self._dynamics(disturbance, speed)
        candidate, why = self._combine()
        if candidate is None:
            self.pending_since = None
            self.candidate = self.mode
            self.reasons['decision'] = f'{self.mode} kept: {why}'
            return self.mode
        self.candidate = candidate
        if candidate == self.mode:
            self.pending_since = None
            self.reasons['decision'] = f'{self.mode}: {why}'
            return self.mode
        immediate = 'operator' in active and request_changed and \
            self.opinions['operator'] == candidate
        if self.pending_since is None:
            self.pending_since = t
        waited = t - self.pending_since
        if immediate or waited >= self.config.dwell_time:
            self._switch(candidate, t)
            self.reasons['decision'] = (f'switched to {candidate}: {why}'
                                        + (' (immediate)' if immediate else
                                           f' for {waited:.2f} s'))
        else:
            self.reasons['decision'] = (f'{self.mode} kept: {candidate} pending for '
                                        f'{waited:.2f} of {self.config.dwell_time:g} s ({why})')
        return self.mode

    def _switch(self, mode: str, t: float) -> None:
        self.mode = mode
        self.pending_since = None
        self.last_switch_time = t
        self.switch_count += 1


# Params files ------------------------------------------------------------------------------

def default_config_file(name: str) -> str:
    """
    Return the path of a config file of the package (``ground.yaml``, ``water.yaml``).

    The ``config/`` folder next to the code wins when it exists (a source tree: the code and
    its config come from the same place); otherwise the installed
    ``share/cdr_control/config/<name>`` found through ament_index_python; otherwise the
    source-tree path (which then does not exist, and loading it says so).
    """
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    source = os.path.join(here, 'config', name)
    if os.path.isfile(source):
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory('cdr_control')
    except Exception:  # noqa: B902 (PackageNotFoundError, no ament index at all)
        return source
    installed = os.path.join(share, 'config', name)
    return installed if os.path.isfile(installed) else source


def _flatten(prefix: str, body: dict, out: Dict[str, object], where: str) -> None:
    for key, value in body.items():
        if not isinstance(key, str) or not key:
            raise ValueError(f'{where}: parameter name {key!r} is not a string')
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(name + '.', value, out, where)
            continue
        if value is None:
            raise ValueError(f'{where}: parameter {name!r} has no value')
        if isinstance(value, list):
            kinds = {bool if isinstance(v, bool) else type(v) for v in value}
            if len(kinds) > 1 or (kinds and kinds.pop() not in (bool, int, float, str)):
                raise ValueError(f'{where}: parameter {name!r} = {value!r} mixes types '
                                 '(a ROS parameter array holds one type)')
        elif not isinstance(value, (bool, int, float, str)):
            raise ValueError(f'{where}: parameter {name!r} = {value!r} is not a ROS '
                             'parameter value')
        out[name] = value


def load_params_file(path: str) -> Dict[str, Dict[str, object]]:
    """
    Read a ROS 2 params file into ``{node name: {dotted parameter name: value}}``.

    Parameters
    ----------
    path : str
        The YAML file (``node: ros__parameters: {...}``; nested mappings become dotted
        names, as ROS does; a ``/**`` section is kept under that key).

    Returns
    -------
    dict
        The flattened sections.

    Raises
    ------
    ValueError
        One line naming the file and the problem (missing, unreadable, not YAML, not a
        params file, a value that is not a ROS parameter value).

    """
    try:
        with open(path) as stream:
            data = yaml.safe_load(stream)
    except OSError as exc:
        raise ValueError(f'{path}: cannot read ({exc.strerror or exc})') from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
        raise ValueError(f'{path}: not valid YAML ({first})') from None
    if not isinstance(data, dict) or not data:
        raise ValueError(f'{path}: not a ROS 2 params file (expected node: ros__parameters:)')
    sections: Dict[str, Dict[str, object]] = {}
    for node, body in data.items():
        if not isinstance(body, dict) or set(body) != {'ros__parameters'} or \
                not isinstance(body['ros__parameters'], dict):
            raise ValueError(f'{path}: section {node!r} must hold only a ros__parameters '
                             'mapping')
        flat: Dict[str, object] = {}
        _flatten('', body['ros__parameters'], flat, f'{path}: {node}')
        sections[str(node)] = flat
    return sections


def node_section(sections: Dict[str, Dict[str, object]], node: str) -> Dict[str, object]:
    """
    Return the parameters a params file gives ``node``: its ``/**`` section, then its own.

    Parameters
    ----------
    sections : dict
        From :func:`load_params_file`.
    node : str
        A node name, possibly with a namespace (``/robot/guidance``): the file's section is
        looked up by the full name without the leading slash, then by the base name.

    Returns
    -------
    dict
        ``{dotted name: value}`` (empty when the file has nothing for the node).

    """
    out: Dict[str, object] = dict(sections.get('/**', {}))
    full = node.lstrip('/')
    base = full.rsplit('/', 1)[-1]
    for key in (base, full, '/' + full):
        if key in sections:
            out.update(sections[key])
    return out
