"""
MAVLink 2 message signing: the 32-byte secret key, and signing a pymavlink link.

Key file: either exactly 32 raw bytes, or 64 hexadecimal digits (whitespace around them is
ignored). ``key_from_passphrase`` gives the key MAVProxy's ``signing setup <passphrase>``
derives from a passphrase (SHA-256 of it), so the same passphrase set on the autopilot and
written to the file with
``python -m cdr_control.mavlink.signing passphrase FILE`` makes both ends agree.

The key is never logged, printed or put in an exception message; error messages name the
file and what is wrong with its *shape* only.

:func:`setup_signing` signs every outgoing frame and accepts an incoming frame only when its
signature is valid, except the message ids in ``accept_unsigned`` (HEARTBEAT by default, so a
link whose key is wrong still shows up as "heard, unsigned" in the diagnostics instead of as
silence). It also fixes a weakness of pymavlink 2.4.50's ``check_signature``: the stream's
timestamp is recorded before the signature is checked, so one forged frame with a timestamp
far in the future would make every later genuine frame of that stream look replayed. The
wrapper restores the recorded timestamp when the signature does not verify.
"""

import argparse
import getpass
import hashlib
import os
import stat
import sys
from typing import Iterable, Optional

KEY_LENGTH = 32


class SigningKeyError(ValueError):
    """The key file is missing, unreadable or not a 32-byte key (the key is never shown)."""


def parse_key(data: bytes, where: str = 'key') -> bytes:
    """
    Return the 32-byte key held in ``data`` (raw bytes or 64 hex digits).

    Parameters
    ----------
    data : bytes
        File contents.
    where : str
        Name used in the error message (the file name).

    Returns
    -------
    bytes
        The key.

    Raises
    ------
    SigningKeyError
        When ``data`` is neither form.

    """
    if len(data) == KEY_LENGTH:
        return bytes(data)
    try:
        text = data.decode('ascii').strip()
    except UnicodeDecodeError:
        raise SigningKeyError(f'{where}: expected {KEY_LENGTH} raw bytes or '
                              f'{2 * KEY_LENGTH} hex digits, got {len(data)} bytes') from None
    if len(text) == 2 * KEY_LENGTH:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    raise SigningKeyError(f'{where}: expected {KEY_LENGTH} raw bytes or {2 * KEY_LENGTH} hex '
                          f'digits, got {len(data)} bytes')


def load_key(path: str) -> bytes:
    """
    Read the signing key from a file.

    Parameters
    ----------
    path : str
        Key file (``~`` is expanded).

    Returns
    -------
    bytes
        The 32-byte key.

    Raises
    ------
    SigningKeyError
        Missing, unreadable or malformed file.

    """
    full = os.path.expanduser(path)
    try:
        with open(full, 'rb') as f:
            data = f.read(4096)
    except OSError as exc:
        raise SigningKeyError(f'signing key file {path}: {exc.strerror or exc}') from None
    return parse_key(data, f'signing key file {path}')


def key_file_is_private(path: str) -> bool:
    """Return True unless the key file can be read by group or others."""
    try:
        mode = os.stat(os.path.expanduser(path)).st_mode
    except OSError:
        return True
    return not mode & (stat.S_IRGRP | stat.S_IROTH)


def key_from_passphrase(passphrase: str) -> bytes:
    """Return SHA-256(passphrase): the key MAVProxy's ``signing setup`` derives."""
    return hashlib.sha256(passphrase.encode('utf-8')).digest()


def write_key(path: str, key: bytes) -> None:
    """Write ``key`` as 64 hex digits to ``path``, readable by the owner only (0600)."""
    if len(key) != KEY_LENGTH:
        raise SigningKeyError(f'a signing key has {KEY_LENGTH} bytes')
    full = os.path.expanduser(path)
    fd = os.open(full, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, 'w') as f:
        f.write(key.hex() + '\n')
    os.chmod(full, 0o600)


def _harden(mav) -> None:
    """Make a failed signature check leave the stream timestamps as they were."""
    original = mav.check_signature

    def check_signature(msgbuf, src_system, src_component):
        key = (msgbuf[-13], src_system, src_component)
        table = mav.signing.stream_timestamps
        had = key in table
        before = table.get(key)
        ok = original(msgbuf, src_system, src_component)
        if not ok:
            if had:
                table[key] = before
            else:
                table.pop(key, None)
        return ok

    mav.check_signature = check_signature


def setup_signing(conn, key: bytes, link_id: int = 1,
                  accept_unsigned: Optional[Iterable[int]] = None) -> None:
    """
    Sign a pymavlink connection: sign outgoing frames, reject unsigned and badly signed ones.

    Parameters
    ----------
    conn : pymavlink.mavutil.mavfile
        The connection (MAVLink 2).
    key : bytes
        The 32-byte secret key.
    link_id : int
        Our link id in the signature (0-255).
    accept_unsigned : iterable of int, optional
        Message ids accepted without a valid signature (default: HEARTBEAT only).

    """
    if len(key) != KEY_LENGTH:
        raise SigningKeyError(f'a signing key has {KEY_LENGTH} bytes')
    allowed = frozenset((0,) if accept_unsigned is None else accept_unsigned)

    def allow_unsigned(_mav, msg_id):
        return msg_id in allowed

    conn.setup_signing(bytes(key), sign_outgoing=True, allow_unsigned_callback=allow_unsigned,
                       link_id=int(link_id) & 0xFF)
    _harden(conn.mav)


def main(argv=None) -> int:
    """Write a signing key file: ``generate FILE`` (random) or ``passphrase FILE``."""
    parser = argparse.ArgumentParser(
        prog='python -m cdr_control.mavlink.signing',
        description='Write a MAVLink 2 signing key file (64 hex digits, mode 0600). The key '
                    'is never printed.')
    sub = parser.add_subparsers(dest='what', required=True)
    gen = sub.add_parser('generate', help='a random key (set it on the autopilot yourself)')
    gen.add_argument('file')
    pas = sub.add_parser('passphrase', help='SHA-256 of a passphrase read from the terminal '
                         '(the key MAVProxy "signing setup" derives)')
    pas.add_argument('file')
    args = parser.parse_args(argv)
    if args.what == 'generate':
        key = os.urandom(KEY_LENGTH)
    else:
        phrase = getpass.getpass('passphrase: ') if sys.stdin.isatty() else \
            sys.stdin.readline().rstrip('\n')
        if not phrase:
            print('error: empty passphrase', file=sys.stderr)
            return 2
        key = key_from_passphrase(phrase)
    write_key(args.file, key)
    print(f'wrote {args.file} (mode 0600)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
