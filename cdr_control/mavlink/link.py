"""
Link logic without I/O: heartbeat state machine, command / ACK tracking, message rates.

Everything takes the time ``now`` (seconds of a monotonic clock) as an argument, so the logic
is tested without sockets or sleeping.

Link states (:class:`LinkMonitor`):

- ``closed``: no connection open (serial device absent, port in use, after a loss); the
  bridge retries opening every ``reconnect_period``;
- ``waiting``: connection open, no valid heartbeat from the target yet;
- ``up``: a valid heartbeat from the target within ``heartbeat_timeout``;
- a heartbeat older than ``heartbeat_timeout`` gives the event ``lost``: the bridge stops
  streaming commands, closes the connection and opens a new one (new socket / device handle,
  fresh signing stream table), and re-requests the message intervals once the target is heard
  again (the event ``acquired``).

A heartbeat counts only when it comes from the target system (and component, unless the
target component is 0), is an autopilot's (``autopilot != MAV_AUTOPILOT_INVALID`` and not a
GCS / onboard controller / gimbal / ADS-B type), and, when signing is required, is signed with
the right key. Unsigned heartbeats are reported (``unsigned_heartbeats``) but never keep the
link up, so a spoofed heartbeat cannot hold a dead link open.

A reboot the heartbeat timeout did not see (the autopilot back within the timeout) shows as
``time_boot_ms`` going backwards: :meth:`LinkMonitor.note_boot_time` turns it into the event
``rebooted``, on which the bridge re-requests the intervals too.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, List, Optional, Tuple

LINK_CLOSED = 'closed'
LINK_WAITING = 'waiting'
LINK_UP = 'up'

MAV_AUTOPILOT_INVALID = 8
#: HEARTBEAT types that are not vehicles: GCS 6, gimbal 26, ADS-B 27, onboard controller 18.
NON_VEHICLE_TYPES = frozenset((6, 18, 26, 27))

#: MAV_RESULT names (COMMAND_ACK.result), plus the bridge's own outcomes.
MAV_RESULTS = {0: 'ACCEPTED', 1: 'TEMPORARILY_REJECTED', 2: 'DENIED', 3: 'UNSUPPORTED',
               4: 'FAILED', 5: 'IN_PROGRESS', 6: 'CANCELLED', 7: 'COMMAND_LONG_ONLY',
               8: 'COMMAND_INT_ONLY', 9: 'COMMAND_UNSUPPORTED_MAV_FRAME'}
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
RESULT_TIMEOUT = 'TIMEOUT'
RESULT_LINK_DOWN = 'LINK_DOWN'


@dataclass
class VehicleInfo:
    """
    What the latest valid heartbeat of the target said.

    Attributes
    ----------
    system, component : int
        Its ids.
    mav_type : int
        MAV_TYPE (10 ground rover, 11 surface boat).
    autopilot : int
        MAV_AUTOPILOT (3 ArduPilot, 12 PX4).
    base_mode, custom_mode, system_status : int
        As sent.

    """

    system: int = 0
    component: int = 0
    mav_type: int = 0
    autopilot: int = 0
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0

    @property
    def armed(self) -> bool:
        """Return True when MAV_MODE_FLAG_SAFETY_ARMED is set."""
        return bool(self.base_mode & 128)


class LinkMonitor:
    """
    Heartbeat-based link state of one target system.

    Parameters
    ----------
    heartbeat_timeout : float
        Seconds without a valid heartbeat after which the link is lost.
    target_system : int
        The autopilot's system id; 0 = lock onto the first autopilot heard.
    target_component : int
        Its component id; 0 = any component of the target system.
    require_signed : bool
        Only signed heartbeats keep the link up (signing enabled).

    """

    def __init__(self, heartbeat_timeout: float = 3.0, target_system: int = 1,
                 target_component: int = 1, require_signed: bool = False) -> None:
        self.heartbeat_timeout = float(heartbeat_timeout)
        self.configured_system = int(target_system)
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.require_signed = bool(require_signed)
        self.state = LINK_CLOSED
        self.reason = 'not opened yet'
        self.last_heartbeat: Optional[float] = None
        self.opened_at: Optional[float] = None
        self.vehicle = VehicleInfo()
        self.losses = 0
        self.acquisitions = 0
        self.unsigned_heartbeats = 0
        self.foreign_heartbeats = 0
        self._boot_ms: Optional[int] = None

    # -- connection -------------------------------------------------------------------------
    def on_open(self, now: float) -> None:
        """Record that the connection was opened: wait for a heartbeat."""
        self.state = LINK_WAITING
        self.reason = 'no heartbeat from the autopilot yet'
        self.opened_at = now
        self.last_heartbeat = None
        self._boot_ms = None

    def on_close(self, reason: str) -> None:
        """Record that the connection was closed (or could not be opened) for ``reason``."""
        self.state = LINK_CLOSED
        self.reason = reason
        self.last_heartbeat = None
        self._boot_ms = None

    # -- messages ---------------------------------------------------------------------------
    def is_target(self, system: int, component: int) -> bool:
        """Return True when a message from (system, component) is the target's."""
        if self.target_system == 0 or system != self.target_system:
            return False
        return self.target_component == 0 or component == self.target_component

    def on_heartbeat(self, now: float, system: int, component: int, mav_type: int,
                     autopilot: int, base_mode: int, custom_mode: int, system_status: int,
                     signed: bool) -> Optional[str]:
        """
        Take a HEARTBEAT; return ``acquired`` when it brings the link up, else None.

        Parameters
        ----------
        now : float
            Receive time [s].
        system, component : int
            Sender ids.
        mav_type, autopilot, base_mode, custom_mode, system_status : int
            HEARTBEAT fields.
        signed : bool
            Whether the frame carried a valid signature.

        Returns
        -------
        str or None
            ``acquired`` on the transition to ``up``.

        """
        if mav_type in NON_VEHICLE_TYPES or autopilot == MAV_AUTOPILOT_INVALID:
            return None
        if self.target_system == 0 and self.configured_system == 0:
            if self.require_signed and not signed:
                self.unsigned_heartbeats += 1
                return None
            self.target_system = int(system)
        if not self.is_target(system, component):
            self.foreign_heartbeats += 1
            return None
        if self.require_signed and not signed:
            self.unsigned_heartbeats += 1
            if self.state == LINK_WAITING:
                self.reason = ('autopilot heard, but its heartbeats are not signed with our key '
                               '(set the same key on the autopilot)')
            return None
        self.vehicle = VehicleInfo(system=system, component=component, mav_type=mav_type,
                                   autopilot=autopilot, base_mode=base_mode,
                                   custom_mode=custom_mode, system_status=system_status)
        self.last_heartbeat = now
        if self.state != LINK_UP:
            self.state = LINK_UP
            self.reason = ''
            self.acquisitions += 1
            return 'acquired'
        return None

    def note_boot_time(self, time_boot_ms: int) -> Optional[str]:
        """Return ``rebooted`` when the target's boot time went back by more than 1 s."""
        previous = self._boot_ms
        self._boot_ms = int(time_boot_ms)
        if previous is not None and self.state == LINK_UP and time_boot_ms + 1000 < previous:
            return 'rebooted'
        return None

    def check(self, now: float) -> Optional[str]:
        """Return ``lost`` when the link was up and the heartbeat is now too old."""
        if self.state == LINK_UP and self.last_heartbeat is not None \
                and now - self.last_heartbeat > self.heartbeat_timeout:
            self.state = LINK_WAITING
            self.losses += 1
            self.reason = (f'heartbeat lost (none for {now - self.last_heartbeat:.1f} s > '
                           f'{self.heartbeat_timeout:g} s)')
            return 'lost'
        if self.state == LINK_WAITING and self.opened_at is not None \
                and now - self.opened_at > self.heartbeat_timeout \
                and self.reason == 'no heartbeat from the autopilot yet':
            self.reason = f'no heartbeat from system {self.target_system or "any"} ' \
                          f'within {self.heartbeat_timeout:g} s of opening the link'
        return None

    @property
    def up(self) -> bool:
        """Return True when the link is up."""
        return self.state == LINK_UP

    def heartbeat_age(self, now: float) -> float:
        """Return the age of the last valid heartbeat [s] (inf if none)."""
        return math.inf if self.last_heartbeat is None else now - self.last_heartbeat


# --------------------------------------------------------------------------------------------
# COMMAND_LONG / COMMAND_ACK

Callback = Callable[[str, int], None]


@dataclass
class PendingCommand:
    """
    One COMMAND_LONG waiting to be sent or acknowledged.

    Attributes
    ----------
    command : int
        MAV_CMD.
    params : tuple of float
        param1 .. param7.
    callback : callable or None
        ``callback(result_name, result_code)`` when it ends (code -1 for our own outcomes).
    label : str
        What it is, for diagnostics (``arm``, ``interval ATTITUDE``).
    attempts : int
        Sends so far.
    sent_at : float or None
        Time of the last send.

    """

    command: int
    params: Tuple[float, ...]
    callback: Optional[Callback] = None
    label: str = ''
    attempts: int = 0
    sent_at: Optional[float] = None
    extended: bool = False


@dataclass
class CommandTracker:
    """
    MAVLink command protocol: one command per MAV_CMD in flight, resent until ACKed.

    A COMMAND_ACK names only the command id, so two commands with the same id are never in
    flight together (message-interval requests go one after the other). A command is resent
    with ``confirmation`` + 1 every ``retry_interval`` until ``attempts`` sends; then it ends
    with ``TIMEOUT``. ``IN_PROGRESS`` extends the wait by one interval.

    Attributes
    ----------
    retry_interval : float
        Seconds between sends.
    attempts : int
        Sends before giving up.

    """

    retry_interval: float = 1.0
    attempts: int = 3
    queue: List[PendingCommand] = field(default_factory=list)
    results: Dict[str, str] = field(default_factory=dict)

    def submit(self, command: int, params, callback: Optional[Callback] = None,
               label: str = '') -> PendingCommand:
        """Queue a command (params: up to 7 floats, padded with 0)."""
        p = tuple(float(v) for v in params)[:7]
        p = p + (0.0,) * (7 - len(p))
        item = PendingCommand(command=int(command), params=p, callback=callback,
                              label=label or f'command {command}')
        self.queue.append(item)
        return item

    def due(self, now: float) -> List[Tuple[PendingCommand, int]]:
        """
        Return the (command, confirmation) pairs to send now; time out the exhausted ones.

        Parameters
        ----------
        now : float
            Current time [s].

        Returns
        -------
        list
            Commands to (re)send, with the confirmation number to use.

        """
        out = []
        in_flight = set()
        for item in list(self.queue):
            if item.command in in_flight:
                continue
            wait = self.retry_interval * (2 if item.extended else 1)
            if item.sent_at is not None and now - item.sent_at < wait:
                in_flight.add(item.command)
                continue
            if item.attempts >= self.attempts:
                self._finish(item, RESULT_TIMEOUT, -1)
                continue
            in_flight.add(item.command)
            item.attempts += 1
            item.extended = False
            item.sent_at = now
            out.append((item, item.attempts - 1))
        return out

    def on_ack(self, command: int, result: int) -> Optional[PendingCommand]:
        """Match a COMMAND_ACK to the command in flight; return it when it ended."""
        for item in self.queue:
            if item.command == command and item.sent_at is not None:
                if result == MAV_RESULT_IN_PROGRESS:
                    item.extended = True
                    return None
                self._finish(item, MAV_RESULTS.get(result, f'RESULT_{result}'), result)
                return item
        return None

    def fail_all(self, reason: str = RESULT_LINK_DOWN) -> None:
        """End every queued command with ``reason`` (link lost)."""
        for item in list(self.queue):
            self._finish(item, reason, -1)

    def cancel(self, predicate: Callable[[PendingCommand], bool], reason: str) -> None:
        """End the queued commands matching ``predicate`` with ``reason`` (superseded)."""
        for item in [c for c in self.queue if predicate(c)]:
            self._finish(item, reason, -1)

    def _finish(self, item: PendingCommand, name: str, code: int) -> None:
        if item in self.queue:
            self.queue.remove(item)
        self.results[item.label] = name
        if item.callback is not None:
            try:
                item.callback(name, code)
            except Exception:   # a caller's callback must not stop the link loop
                pass


# --------------------------------------------------------------------------------------------
# Message rates


class RateMeter:
    """
    Count messages per type and turn the counts into rates once per ``window`` seconds.

    Parameters
    ----------
    window : float
        Averaging window [s].

    """

    def __init__(self, window: float = 2.0) -> None:
        self.window = float(window)
        self._counts: Dict[str, int] = {}
        self._start: Optional[float] = None
        self.rates: Dict[str, float] = {}
        self.totals: Dict[str, int] = {}

    def count(self, name: str, now: float) -> None:
        """Count one message of type ``name`` at ``now``."""
        if self._start is None:
            self._start = now
        self._counts[name] = self._counts.get(name, 0) + 1
        self.totals[name] = self.totals.get(name, 0) + 1
        self.update(now)

    def update(self, now: float) -> None:
        """Close the window when it is over (rates of types not seen become 0)."""
        if self._start is None:
            self._start = now
            return
        elapsed = now - self._start
        if elapsed >= self.window:
            names = set(self.rates) | set(self._counts)
            self.rates = {n: self._counts.get(n, 0) / elapsed for n in names}
            self._counts = {}
            self._start = now

    def reset(self) -> None:
        """Forget the current window and the rates (totals are kept)."""
        self._counts = {}
        self._start = None
        self.rates = {}
