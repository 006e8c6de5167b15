"""
Flight-mode names <-> numbers for ArduPilot Rover and PX4, and MAV_CMD_DO_SET_MODE params.

ArduPilot Rover (also boats, FRAME_CLASS 2) puts its mode number in HEARTBEAT.custom_mode
(MANUAL 0, ACRO 1, STEERING 3, HOLD 4, ... GUIDED 15). PX4 packs main mode and sub mode into
custom_mode (main << 16 | sub << 24). The tables are pymavlink's own
(``mode_mapping_rover``, ``px4_map``).
"""

from typing import Optional, Tuple

from cdr_control.mavlink import load_mavutil

_mavutil = load_mavutil()
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

ARDUPILOT_ROVER_MODES = dict(_mavutil.mode_mapping_rover)          # number -> name
ARDUPILOT_ROVER_NUMBERS = {v: k for k, v in ARDUPILOT_ROVER_MODES.items()}
PX4_MODES = dict(_mavutil.px4_map)                                  # name -> (base, main, sub)


def mode_name(autopilot: str, base_mode: int, custom_mode: int) -> str:
    """
    Return the mode name of a HEARTBEAT.

    Parameters
    ----------
    autopilot : str
        ``ardupilot`` or ``px4``.
    base_mode : int
        HEARTBEAT.base_mode.
    custom_mode : int
        HEARTBEAT.custom_mode.

    Returns
    -------
    str
        E.g. ``MANUAL``; ``Mode(n)`` for an unknown number.

    """
    if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return f'Mode(base {base_mode})'
    if autopilot == 'px4':
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        for name, (_, m, s) in PX4_MODES.items():
            if m == main and (s == sub or s == 0 and main != 4):
                return name
        return f'Mode({main}.{sub})'
    return ARDUPILOT_ROVER_MODES.get(custom_mode, f'Mode({custom_mode})')


def known_modes(autopilot: str) -> Tuple[str, ...]:
    """Return the mode names that can be requested for ``autopilot``."""
    if autopilot == 'px4':
        return tuple(sorted(PX4_MODES))
    return tuple(sorted(ARDUPILOT_ROVER_NUMBERS))


def set_mode_params(autopilot: str, name: str) -> Optional[Tuple[float, float, float]]:
    """
    Return (param1, param2, param3) of MAV_CMD_DO_SET_MODE for a mode, or None if unknown.

    Parameters
    ----------
    autopilot : str
        ``ardupilot`` or ``px4``.
    name : str
        Mode name (case-insensitive), e.g. ``MANUAL``.

    Returns
    -------
    tuple of float or None
        ArduPilot: (CUSTOM_MODE_ENABLED, mode number, 0); PX4: (base mode, main, sub).

    """
    key = name.strip().upper()
    if autopilot == 'px4':
        if key not in PX4_MODES:
            return None
        base, main, sub = PX4_MODES[key]
        return float(base | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)
    if key not in ARDUPILOT_ROVER_NUMBERS:
        return None
    return float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(ARDUPILOT_ROVER_NUMBERS[key]), 0.0


def custom_mode_of(autopilot: str, name: str) -> Optional[int]:
    """Return HEARTBEAT.custom_mode for a mode name (what an autopilot in that mode reports)."""
    params = set_mode_params(autopilot, name)
    if params is None:
        return None
    if autopilot == 'px4':
        return (int(params[1]) << 16) | (int(params[2]) << 24)
    return int(params[1])
