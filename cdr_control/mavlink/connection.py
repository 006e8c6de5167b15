"""
Connection strings and opening a pymavlink link, with clear reasons when it cannot be opened.

Accepted forms (pymavlink's own):

- a serial device: ``/dev/ttyAMA0``, ``/dev/serial/by-id/...`` (baud from the ``baud``
  parameter), ``COM3``;
- ``udpin:HOST:PORT`` (listen; replies go to whoever sent to us),
  ``udpout:HOST:PORT`` (send to HOST:PORT), ``tcp:HOST:PORT`` (client), ``tcpin:HOST:PORT``
  (server).

Anything else (log files, ``udpbcast:``, websockets, child processes) is refused: pymavlink
would happily open a log file or execute a program named like a device.
"""

import errno
import os
from typing import Tuple

from cdr_control.mavlink import load_mavutil

NETWORK_KINDS = ('udpin', 'udpout', 'tcp', 'tcpin')


class LinkOpenError(Exception):
    """The link could not be opened; the message says why in one line."""


def parse_connection(text: str) -> Tuple[str, str]:
    """
    Split and check a connection string.

    Parameters
    ----------
    text : str
        E.g. ``udpin:127.0.0.1:14550`` or ``/dev/ttyACM0``.

    Returns
    -------
    tuple of str
        (kind, address): kind is ``serial`` or one of ``NETWORK_KINDS``.

    Raises
    ------
    ValueError
        With the rule the string breaks.

    """
    text = text.strip()
    if not text:
        raise ValueError('connection must not be empty')
    head, _, rest = text.partition(':')
    if head in NETWORK_KINDS:
        host, sep, port = rest.rpartition(':')
        if not sep or not host:
            raise ValueError(f'{head}: connections are written {head}:HOST:PORT')
        try:
            number = int(port)
        except ValueError:
            raise ValueError(f'port {port!r} is not a number') from None
        if not 0 < number < 65536:
            raise ValueError(f'port {number} must be in [1, 65535]')
        return head, f'{host}:{number}'
    if text.startswith('/dev/') or (text.upper().startswith('COM') and text[3:].isdigit()):
        return 'serial', text
    raise ValueError('connection must be a serial device (/dev/...) or '
                     'udpin:|udpout:|tcp:|tcpin:HOST:PORT')


def open_connection(text: str, baud: int = 921600, source_system: int = 255,
                    source_component: int = 191):
    """
    Open a MAVLink 2 link with pymavlink; raise :class:`LinkOpenError` with a clear reason.

    Parameters
    ----------
    text : str
        Connection string (see :func:`parse_connection`).
    baud : int
        Serial baud rate.
    source_system, source_component : int
        Our ids in every frame we send.

    Returns
    -------
    pymavlink.mavutil.mavfile
        The open connection (non-blocking).

    Raises
    ------
    LinkOpenError
        Device absent, permission denied, port in use, connection refused, pyserial missing.

    """
    try:
        kind, address = parse_connection(text)
    except ValueError as exc:
        raise LinkOpenError(str(exc)) from None
    mavutil = load_mavutil()
    if kind == 'serial':
        if not os.path.exists(address) and address.startswith('/dev/'):
            raise LinkOpenError(f'serial device {address} is not present')
        try:
            import serial  # noqa: F401  (pymavlink imports it when opening the port)
        except ImportError:
            raise LinkOpenError('serial links need pyserial (pip install pyserial, or apt '
                                'python3-serial)') from None
    try:
        conn = mavutil.mavlink_connection(
            f'{kind}:{address}' if kind != 'serial' else address, baud=int(baud),
            source_system=int(source_system), source_component=int(source_component),
            autoreconnect=False, retries=0, robust_parsing=True)
    except OSError as exc:
        raise LinkOpenError(_os_reason(kind, address, exc)) from None
    except Exception as exc:   # pyserial's SerialException and pymavlink's own errors
        raise LinkOpenError(f'{address}: {" ".join(str(exc).split())}') from None
    if getattr(conn, 'WIRE_PROTOCOL_VERSION', '2.0') != '2.0':
        conn.close()
        raise LinkOpenError('pymavlink is not in MAVLink 2 mode')
    return conn


def _os_reason(kind: str, address: str, exc: OSError) -> str:
    code = exc.errno
    if code == errno.EADDRINUSE:
        return f'{kind}:{address}: address already in use (another program listens there)'
    if code == errno.ECONNREFUSED:
        return f'{kind}:{address}: connection refused (nothing listens there)'
    if code in (errno.EACCES, errno.EPERM):
        return f'{address}: permission denied (serial: add the user to the dialout group)'
    if code == errno.EADDRNOTAVAIL:
        return f'{kind}:{address}: address not available on this machine'
    return f'{kind}:{address}: {exc.strerror or exc}'


def is_loopback(text: str) -> bool:
    """Return True when a network connection string names a loopback address."""
    try:
        kind, address = parse_connection(text)
    except ValueError:
        return False
    if kind == 'serial':
        return False
    host = address.rpartition(':')[0]
    return host == 'localhost' or host.startswith('127.') or host == '::1'
