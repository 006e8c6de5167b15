"""
The MAVLink side of the bridge to the flight controller (pymavlink, no rclpy).

Modules:

- :mod:`cdr_control.mavlink.commands`: (F_u, T_r) -> normalised throttle / steering or
  left / right wheel outputs (signs, scaling, saturation through :mod:`cdr_control.mixing`),
  MANUAL_CONTROL and RC_CHANNELS_OVERRIDE fields, and the command fail-safe gate.
- :mod:`cdr_control.mavlink.telemetry`: ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
  IMU and SYS_STATUS -> ENU/FLU odometry and IMU samples (REP-103), done once, here.
- :mod:`cdr_control.mavlink.link`: heartbeat / link-state machine, message-interval requests,
  the COMMAND_LONG / COMMAND_ACK tracker, message-rate meters.
- :mod:`cdr_control.mavlink.signing`: MAVLink 2 signing keys (file, passphrase), setup.
- :mod:`cdr_control.mavlink.connection`: connection strings and opening a pymavlink link.
- :mod:`cdr_control.mavlink.modes`: flight-mode names <-> numbers (ArduPilot Rover, PX4).
- :mod:`cdr_control.mavlink.bridge`: :class:`BridgeCore`, the link loop that ties them
  together and runs in the node's own thread.

MAVLink 2 is required (signing, 18 RC channels). pymavlink chooses the wire protocol from
the ``MAVLINK20`` environment variable when ``pymavlink.mavutil`` is first imported;
:func:`load_mavutil` sets it and switches an already-imported mavutil to MAVLink 2.
"""

import os


def load_mavutil():
    """
    Return ``pymavlink.mavutil`` set to MAVLink 2 (the ``all`` dialect unless one was chosen).

    Returns
    -------
    module
        ``pymavlink.mavutil`` with ``mavutil.mavlink.WIRE_PROTOCOL_VERSION == '2.0'``.

    """
    os.environ['MAVLINK20'] = '1'
    from pymavlink import mavutil
    if mavutil.mavlink is None or mavutil.mavlink.WIRE_PROTOCOL_VERSION != '2.0':
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil
