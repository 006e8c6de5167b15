"""
Waypoint bookkeeping shared by every guidance law: segments, Frenet-Serret errors, switching.

math.md section 1, formula (2), and section 3 "Waypoints". Segment k runs from waypoint
P_k to P_{k+1}; its path angle is phi = atan2(y_{k+1} - y_k, x_{k+1} - x_k), wrapped to
[-pi, pi) with ``ssa`` (a segment heading due west has phi = -pi). The errors of a position
(x, y) are

    x_e =  (x - x_k) cos(phi) + (y - y_k) sin(phi)     (along-track, 0 at P_k)
    y_e = -(x - x_k) sin(phi) + (y - y_k) cos(phi)     (cross-track, > 0 left of the path)

The active segment switches to the next one when the robot is inside the acceptance circle
of the segment's end (||P - P_{k+1}|| < R, the paper's R = 0.01 m) **or** when the
along-track coordinate has passed the end (x_e >= segment length). The second rule keeps a
robot that misses the 1 cm circle (LOS under drift passes 0.5 m beside it) from orbiting the
waypoint. Several switches can happen in one update (a robot that has passed more than one
segment end, e.g. at the start of a mission); each update makes at most one full lap.

After the last waypoint (``loop=False``) the path is ``done``: the last segment stays active,
and its errors keep being computed on the line through it (x_e grows beyond the segment
length). With ``loop=True`` a closing segment from the last waypoint back to the first is
added (unless the last point already repeats the first) and the path never ends.

A mission is refused with ``MissionError`` (a ``ValueError``) when it has non-finite
coordinates or coordinates beyond +-``POSITION_LIMIT`` (1e9 m), fewer than two distinct
points, repeated consecutive points, an acceptance radius that is not positive and finite,
or an acceptance radius at or above the shortest segment (Fossen's MSS rule: with R >= a
segment length the switch could skip a segment unseen).
"""

from dataclasses import dataclass
import math
import numbers
from typing import Iterable, List, Sequence, Tuple

from cdr_control.geometry import ssa

Point = Tuple[float, float]

#: Waypoint and position coordinates must be within +-POSITION_LIMIT (m): 25 times the
#: Earth's circumference, so any real frame (UTM included) fits, and no product of
#: coordinates in the errors or the observers can overflow.
POSITION_LIMIT = 1e9


class MissionError(ValueError):
    """A waypoint mission that cannot be followed (the message says which rule it breaks)."""


@dataclass(slots=True)
class PathState:
    """
    Where the robot is relative to the active segment, after one ``WaypointPath.update``.

    Attributes
    ----------
    segment_index : int
        Index of the active segment's start waypoint (for the closing segment of a loop,
        the last waypoint).
    start, end : tuple of float
        The active segment's start and end waypoints (x, y).
    path_angle : float
        phi, the segment's tangent angle in [-pi, pi) (rad, counter-clockwise from east).
    along_track_error : float
        x_e (m), 0 at the segment start, the segment length at its end.
    cross_track_error : float
        y_e (m), positive left of the path.
    switched : bool
        The active segment changed during this update.
    done : bool
        The last waypoint has been reached (never True for a loop).

    """

    segment_index: int
    start: Point
    end: Point
    path_angle: float
    along_track_error: float
    cross_track_error: float
    switched: bool
    done: bool


def _as_point(index: int, point) -> Point:
    """Return a waypoint as a pair of finite floats, or raise MissionError."""
    try:
        coords = tuple(point)
    except TypeError:
        raise MissionError(f'waypoint {index} is not an (x, y) pair: {point!r}') from None
    if len(coords) != 2:
        raise MissionError(
            f'waypoint {index} must have exactly 2 coordinates (x, y), got {len(coords)}')
    values = []
    for c in coords:
        if isinstance(c, bool) or not isinstance(c, numbers.Real):
            raise MissionError(f'waypoint {index} has a non-numeric coordinate: {point!r}')
        c = float(c)
        if not math.isfinite(c):
            raise MissionError(f'waypoint {index} has a non-finite coordinate: {point!r}')
        if abs(c) > POSITION_LIMIT:
            raise MissionError(f'waypoint {index} has a coordinate beyond '
                               f'+-{POSITION_LIMIT:g} m: {point!r}')
        values.append(c)
    return (values[0], values[1])


def validate_acceptance_radius(acceptance_radius) -> float:
    """Return the acceptance radius as a float, or raise MissionError if it is not > 0."""
    if isinstance(acceptance_radius, bool) or not isinstance(acceptance_radius, numbers.Real):
        raise MissionError(f'acceptance_radius must be a number, got {acceptance_radius!r}')
    radius = float(acceptance_radius)
    if not (math.isfinite(radius) and radius > 0.0):
        raise MissionError(
            f'acceptance_radius must be positive and finite, got {acceptance_radius!r}')
    return radius


def validate_mission(points: Iterable, acceptance_radius: float = 0.01,
                     loop: bool = False) -> Tuple[Tuple[Point, ...], List[tuple]]:
    """
    Check a mission and build its segments.

    Parameters
    ----------
    points : iterable of (x, y)
        The waypoints in the world frame (m).
    acceptance_radius : float
        R (m), must be positive and below the shortest segment.
    loop : bool
        Add the closing segment from the last waypoint back to the first.

    Returns
    -------
    tuple
        ``(points, segments)``: the waypoints as a tuple of float pairs and, per segment,
        ``(x0, y0, x1, y1, cos_phi, sin_phi, length, phi, start_index, end_index)``.

    Raises
    ------
    MissionError
        With a message naming the rule the mission breaks.

    """
    radius = validate_acceptance_radius(acceptance_radius)
    if isinstance(points, (str, bytes)):
        raise MissionError('waypoints must be a sequence of (x, y) pairs, not a string')
    try:
        raw = list(points)
    except TypeError:
        raise MissionError(
            f'waypoints must be a sequence of (x, y) pairs, got {type(points).__name__}') from None
    pts = tuple(_as_point(i, p) for i, p in enumerate(raw))
    if len(set(pts)) < 2:
        raise MissionError(
            f'a mission needs at least two distinct waypoints, got {len(set(pts))} '
            f'(from {len(pts)} points)')
    for i in range(len(pts) - 1):
        if pts[i] == pts[i + 1]:
            raise MissionError(
                f'waypoints {i} and {i + 1} are the same point {pts[i]}: '
                'repeated consecutive waypoints make a zero-length segment')
    pairs = [(i, i + 1) for i in range(len(pts) - 1)]
    if loop and pts[-1] != pts[0]:
        pairs.append((len(pts) - 1, 0))
    segments = []
    for i, j in pairs:
        (x0, y0), (x1, y1) = pts[i], pts[j]
        length = math.hypot(x1 - x0, y1 - y0)
        phi = ssa(math.atan2(y1 - y0, x1 - x0))
        segments.append((x0, y0, x1, y1, (x1 - x0) / length, (y1 - y0) / length, length, phi,
                         i, j))
    shortest = min(segments, key=lambda s: s[6])
    if radius >= shortest[6]:
        raise MissionError(
            f'acceptance_radius {radius} m must be smaller than the shortest segment '
            f'({shortest[6]:.6g} m, waypoints {shortest[8]} -> {shortest[9]}); '
            "Fossen's MSS rule")
    return pts, segments


class WaypointPath:
    """
    A validated waypoint mission with its active segment (math.md section 3, "Waypoints").

    Parameters
    ----------
    points : sequence of (x, y)
        Waypoints in the world frame (ENU, m). At least two distinct points, no repeated
        consecutive points, all finite.
    acceptance_radius : float
        R (m), the switching circle around each segment end (paper: 0.01 m). Must be
        positive and smaller than the shortest segment.
    loop : bool
        After the last waypoint, go back to the first (through a closing segment) instead
        of ending.

    Raises
    ------
    MissionError
        When the mission breaks one of the rules above (the message says which).

    """

    __slots__ = ('points', 'acceptance_radius', 'loop', 'segments', 'segment_index', 'done',
                 'switched', 'along_track_error', 'cross_track_error', 'path_angle',
                 '_x0', '_y0', '_x1', '_y1', '_c', '_s', '_len', '_near', '_r2')

    def __init__(self, points: Sequence, acceptance_radius: float = 0.01,
                 loop: bool = False) -> None:
        pts, segments = validate_mission(points, acceptance_radius, bool(loop))
        self.points = pts
        self.acceptance_radius = float(acceptance_radius)
        self.loop = bool(loop)
        self.segments = tuple(segments)
        self._r2 = self.acceptance_radius ** 2
        self.reset()

    @property
    def n_segments(self) -> int:
        """Return the number of segments (the closing one of a loop included)."""
        return len(self.segments)

    @property
    def start(self) -> Point:
        """Return the active segment's start waypoint."""
        return (self._x0, self._y0)

    @property
    def end(self) -> Point:
        """Return the active segment's end waypoint."""
        return (self._x1, self._y1)

    @property
    def segment_length(self) -> float:
        """Return the active segment's length (m)."""
        return self._len

    def reset(self) -> None:
        """Make the first segment active again and clear ``done``."""
        self.done = False
        self.switched = False
        self.along_track_error = 0.0
        self.cross_track_error = 0.0
        self._activate(0)

    def _activate(self, k: int) -> None:
        (self._x0, self._y0, self._x1, self._y1, self._c, self._s, self._len,
         self.path_angle, _, _) = self.segments[k]
        self.segment_index = k
        # The circle test can only succeed once x_e > length - R: a cheap pre-test.
        self._near = self._len - self.acceptance_radius

    def errors(self, x: float, y: float) -> Tuple[float, float]:
        """Return (x_e, y_e) of a position on the active segment, without switching."""
        dx = x - self._x0
        dy = y - self._y0
        return dx * self._c + dy * self._s, dy * self._c - dx * self._s

    def _advance(self, x: float, y: float) -> Tuple[float, float, bool]:
        """
        Update the errors and switch segments; the per-step fast path (no input checks).

        ``GuidanceLaw.update`` inlines the same fast path (keep the two alike).
        """
        dx = x - self._x0
        dy = y - self._y0
        c = self._c
        s = self._s
        x_e = dx * c + dy * s
        if x_e > self._near and not self.done:
            return self._maybe_switch(x, y, x_e)
        y_e = dy * c - dx * s
        self.along_track_error = x_e
        self.cross_track_error = y_e
        self.switched = False
        return x_e, y_e, False

    def _maybe_switch(self, x: float, y: float, x_e: float) -> Tuple[float, float, bool]:
        """Apply the switching rules, possibly several times (slow path)."""
        n = len(self.segments)
        switched = False
        for _ in range(n):
            ex = x - self._x1
            ey = y - self._y1
            if not (x_e >= self._len or ex * ex + ey * ey < self._r2):
                break
            k = self.segment_index + 1
            if k >= n:
                if not self.loop:
                    self.done = True
                    break
                k = 0
            self._activate(k)
            switched = True
            x_e = (x - self._x0) * self._c + (y - self._y0) * self._s
        y_e = (y - self._y0) * self._c - (x - self._x0) * self._s
        self.along_track_error = x_e
        self.cross_track_error = y_e
        self.switched = switched
        return x_e, y_e, switched

    def update(self, x: float, y: float) -> PathState:
        """
        Take a new position, switch segments if due, and return the errors.

        Parameters
        ----------
        x, y : float
            Position in the world frame (m).

        Returns
        -------
        PathState
            The active segment and the Frenet-Serret errors on it.

        Raises
        ------
        ValueError
            If x or y is not finite or beyond +-``POSITION_LIMIT``.

        """
        if not (-POSITION_LIMIT <= x <= POSITION_LIMIT and -POSITION_LIMIT <= y <= POSITION_LIMIT):
            raise ValueError(f'position must be finite and within +-{POSITION_LIMIT:g} m, '
                             f'got ({x}, {y})')
        self._advance(float(x), float(y))
        return self.state()

    def state(self) -> PathState:
        """Return the current PathState (as computed by the last update)."""
        return PathState(self.segment_index, (self._x0, self._y0), (self._x1, self._y1),
                         self.path_angle, self.along_track_error, self.cross_track_error,
                         self.switched, self.done)
