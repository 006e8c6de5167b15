# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Link logic with an injected clock: fail-safe gate, heartbeat states, ACKs, signing, config."""

import math
import os
import stat

from cdr_control.mavlink import load_mavutil
from cdr_control.mavlink.bridge import BridgeConfig
from cdr_control.mavlink.commands import (CommandGate, GATE_NON_FINITE, GATE_OK, GATE_STALE,
                                          GATE_WAITING)
from cdr_control.mavlink.connection import is_loopback, LinkOpenError, open_connection, \
    parse_connection
from cdr_control.mavlink.link import CommandTracker, LINK_CLOSED, LINK_WAITING, LinkMonitor, \
    RateMeter
from cdr_control.mavlink.modes import custom_mode_of, mode_name, set_mode_params
from cdr_control.mavlink.signing import (key_file_is_private, key_from_passphrase, load_key,
                                         parse_key, setup_signing, SigningKeyError, write_key)
import pytest

mavlink = load_mavutil().mavlink
ARDUPILOT, ROVER = 3, 10


# ---------------------------------------------------------------------------- fail-safe gate
def test_gate_passes_fresh_commands_and_trips_exactly_at_the_timeout():
    gate = CommandGate(timeout=0.25)
    assert gate.evaluate(0.0).state == GATE_WAITING
    gate.set_thrust(10.0, 1.0)
    out = gate.evaluate(1.0)
    assert out.state == GATE_STALE and out.neutral and 'cmd/torque' in out.reason
    gate.set_torque(-2.0, 1.01)
    out = gate.evaluate(1.2)
    assert (out.state, out.thrust, out.torque) == (GATE_OK, 10.0, -2.0)
    assert gate.expires_at() == pytest.approx(1.25)
    assert gate.evaluate(1.25).state == GATE_OK
    out = gate.evaluate(1.2501)
    assert out.state == GATE_STALE and (out.thrust, out.torque) == (0.0, 0.0)
    assert 'cmd/thrust' in out.reason and 'cmd/torque' not in out.reason
    gate.set_thrust(11.0, 1.3)
    assert gate.evaluate(1.3).state == GATE_STALE       # torque (1.01) is 0.29 s old
    gate.set_torque(-1.0, 1.3)
    assert gate.evaluate(1.3).state == GATE_OK


def test_gate_nan_latches_neutral_until_a_finite_value():
    gate = CommandGate(timeout=0.25)
    gate.set_thrust(5.0, 0.0)
    gate.set_torque(1.0, 0.0)
    gate.set_torque(math.nan, 0.05)
    out = gate.evaluate(0.05)
    assert out.state == GATE_NON_FINITE and (out.thrust, out.torque) == (0.0, 0.0)
    assert gate.evaluate(0.1).state == GATE_NON_FINITE     # kept, not just one period
    gate.mark_non_finite('thrust', 0.1)
    gate.set_torque(2.0, 0.12)
    assert gate.evaluate(0.12).state == GATE_NON_FINITE    # thrust still bad
    gate.set_thrust(4.0, 0.13)
    out = gate.evaluate(0.13)
    assert (out.state, out.thrust, out.torque) == (GATE_OK, 4.0, 2.0)
    assert gate.rejected == 2


def test_gate_future_stamps_and_fresh_pairs():
    gate = CommandGate(timeout=0.25)
    gate.set_thrust(1.0, 10.0)
    gate.set_torque(1.0, 10.0)
    assert gate.evaluate(9.0).state == GATE_STALE           # clock went back a second
    assert gate.fresh_pair()
    gate.clear_fresh()
    assert not gate.fresh_pair()
    gate.set_thrust(2.0, 10.1)
    assert not gate.fresh_pair()
    gate.set_torque(2.0, 10.1)
    assert gate.fresh_pair()
    with pytest.raises(ValueError):
        CommandGate(timeout=0.0)


# ------------------------------------------------------------------------ heartbeat / link
def hb(mon, now, system=1, component=1, mav_type=ROVER, autopilot=ARDUPILOT, signed=True,
       base_mode=1, custom_mode=0):
    return mon.on_heartbeat(now, system, component, mav_type, autopilot, base_mode,
                            custom_mode, 3, signed)


def test_link_states_loss_and_reacquisition():
    mon = LinkMonitor(heartbeat_timeout=3.0, target_system=1, target_component=1)
    assert mon.state == LINK_CLOSED
    mon.on_open(0.0)
    assert mon.state == LINK_WAITING
    assert mon.check(5.0) is None and 'within 3 s' in mon.reason
    assert hb(mon, 5.0) == 'acquired' and mon.up
    assert hb(mon, 6.0) is None
    assert mon.check(9.0) is None                 # 3.0 s old: still up
    assert mon.check(9.01) == 'lost' and not mon.up and mon.losses == 1
    assert 'heartbeat lost' in mon.reason
    mon.on_close(mon.reason)
    mon.on_open(9.2)
    assert hb(mon, 12.0) == 'acquired' and mon.acquisitions == 2


def test_only_the_target_autopilot_keeps_the_link():
    mon = LinkMonitor(target_system=1, target_component=1)
    mon.on_open(0.0)
    assert hb(mon, 0.1, system=7) is None and mon.foreign_heartbeats == 1
    assert hb(mon, 0.1, component=2) is None
    assert hb(mon, 0.1, mav_type=6) is None                    # a GCS
    assert hb(mon, 0.1, autopilot=8) is None                   # MAV_AUTOPILOT_INVALID
    assert mon.state == LINK_WAITING
    assert mon.is_target(1, 1) and not mon.is_target(7, 1)


def test_signed_link_ignores_unsigned_heartbeats():
    mon = LinkMonitor(target_system=1, target_component=1, require_signed=True)
    mon.on_open(0.0)
    assert hb(mon, 0.1, signed=False) is None and mon.unsigned_heartbeats == 1
    assert 'not signed' in mon.reason
    assert hb(mon, 0.2, signed=True) == 'acquired'
    for t in (1.0, 2.0, 3.0, 4.0):
        hb(mon, t, signed=False)          # a spoofer's heartbeats do not hold the link
    assert mon.check(3.3) == 'lost'


def test_target_zero_locks_onto_the_first_autopilot():
    mon = LinkMonitor(target_system=0, target_component=0)
    mon.on_open(0.0)
    assert hb(mon, 0.1, mav_type=6, system=200) is None
    assert hb(mon, 0.2, system=42, component=1) == 'acquired'
    assert mon.target_system == 42
    assert hb(mon, 0.3, system=43) is None and mon.foreign_heartbeats == 1


def test_reboot_seen_as_boot_time_going_back():
    mon = LinkMonitor()
    mon.on_open(0.0)
    hb(mon, 0.0)
    assert mon.note_boot_time(50000) is None
    assert mon.note_boot_time(50500) is None
    assert mon.note_boot_time(1200) == 'rebooted'


# --------------------------------------------------------------------------- commands / ACK
def test_tracker_resends_and_times_out_and_serialises_same_command():
    tr = CommandTracker(retry_interval=1.0, attempts=3)
    results = []
    tr.submit(511, (30, 40000), lambda r, c: results.append(('a', r)), 'interval ATTITUDE')
    tr.submit(511, (32, 40000), lambda r, c: results.append(('b', r)), 'interval LOCAL')
    tr.submit(400, (1,), lambda r, c: results.append(('arm', r)), 'arm')
    sent = tr.due(0.0)
    assert [(i.label, conf) for i, conf in sent] == [('interval ATTITUDE', 0), ('arm', 0)]
    assert tr.due(0.5) == []
    assert tr.on_ack(400, 0) is not None and results == [('arm', 'ACCEPTED')]
    assert [(i.label, conf) for i, conf in tr.due(1.0)] == [('interval ATTITUDE', 1)]
    assert tr.on_ack(511, 5) is None           # IN_PROGRESS: keep waiting
    assert tr.due(2.5) == []                   # twice the interval after IN_PROGRESS
    assert [(i.label, conf) for i, conf in tr.due(3.0)] == [('interval ATTITUDE', 2)]
    # The third send was the last: ATTITUDE times out and LOCAL goes out in the same call.
    assert [(i.label, conf) for i, conf in tr.due(4.0)] == [('interval LOCAL', 0)]
    assert ('a', 'TIMEOUT') in results
    assert tr.results['interval ATTITUDE'] == 'TIMEOUT'
    assert tr.on_ack(511, 2) is not None
    assert ('b', 'DENIED') in results
    tr.submit(400, (0,), lambda r, c: results.append(('disarm', r)), 'disarm')
    tr.fail_all()
    assert results[-1] == ('disarm', 'LINK_DOWN') and not tr.queue


def test_rate_meter():
    meter = RateMeter(window=1.0)
    for i in range(20):
        meter.count('ATTITUDE', 0.05 * i)
    meter.update(1.0)
    assert meter.rates['ATTITUDE'] == pytest.approx(20.0)
    meter.update(2.5)
    assert meter.rates['ATTITUDE'] == 0.0


# ----------------------------------------------------------------------------------- modes
def test_mode_tables():
    assert set_mode_params('ardupilot', 'manual') == (1.0, 0.0, 0.0)
    assert set_mode_params('ardupilot', 'HOLD') == (1.0, 4.0, 0.0)
    assert set_mode_params('ardupilot', 'TAKEOFF') is None
    assert mode_name('ardupilot', 1 | 128, 15) == 'GUIDED'
    base, main, sub = set_mode_params('px4', 'MANUAL')
    assert (main, sub) == (1.0, 0.0) and int(base) & 1
    assert mode_name('px4', 1, custom_mode_of('px4', 'MANUAL')) == 'MANUAL'
    assert mode_name('px4', 1, custom_mode_of('px4', 'MISSION')) == 'MISSION'


# --------------------------------------------------------------------------------- signing
def test_key_files(tmp_path):
    key = bytes(range(32))
    raw = tmp_path / 'raw.key'
    raw.write_bytes(key)
    assert load_key(str(raw)) == key
    hexfile = tmp_path / 'hex.key'
    write_key(str(hexfile), key)
    assert load_key(str(hexfile)) == key
    assert stat.S_IMODE(os.stat(hexfile).st_mode) == 0o600 and key_file_is_private(str(hexfile))
    os.chmod(raw, 0o644)
    assert not key_file_is_private(str(raw))
    for bad in (b'short', b'zz' * 32, b'\xff' * 40):
        with pytest.raises(SigningKeyError) as info:
            parse_key(bad, 'k')
        assert bad.decode('latin-1') not in str(info.value)     # never echo the contents
    with pytest.raises(SigningKeyError, match='No such file'):
        load_key(str(tmp_path / 'missing.key'))
    assert key_from_passphrase('secret') == bytes.fromhex(
        '2bb80d537b1da3e38bd30361aa855686bde0eacd7162fef6a25fe97bf527a25b')


class _Sink:
    def __init__(self):
        self.data = bytearray()

    def write(self, buf):
        self.data += buf


class _FakeConn:
    """Enough of a mavfile for setup_signing (pymavlink's MAVLink object inside)."""

    def __init__(self, system):
        self.mav = mavlink.MAVLink(_Sink(), srcSystem=system, srcComponent=1)
        self.mav.robust_parsing = True    # as mavutil sets it: bad frames become BAD_DATA

    def setup_signing(self, key, sign_outgoing, allow_unsigned_callback, link_id):
        self.mav.signing.secret_key = key
        self.mav.signing.sign_outgoing = sign_outgoing
        self.mav.signing.allow_unsigned_callback = allow_unsigned_callback
        self.mav.signing.link_id = link_id
        self.mav.signing.timestamp = 1000


def frame(sender, build):
    sender.mav.file.data = bytearray()
    build(sender.mav)
    return bytes(sender.mav.file.data)


def parse(receiver, data):
    return receiver.mav.parse_buffer(data) or []


def test_signing_rejects_unsigned_and_wrong_key_except_heartbeat():
    key, wrong = bytes(range(32)), bytes(range(1, 33))
    fc = _FakeConn(1)
    setup_signing(fc, key)
    good = _FakeConn(255)
    setup_signing(good, key)
    rogue_wrong = _FakeConn(255)
    setup_signing(rogue_wrong, wrong)
    rogue_plain = _FakeConn(255)

    def manual(m):
        m.manual_control_send(1, 0, 0, 1000, 0, 0)

    def heartbeat(m):
        m.heartbeat_send(18, 8, 0, 0, 4)

    assert [m.get_type() for m in parse(fc, frame(good, manual))] == ['MANUAL_CONTROL']
    for rogue in (rogue_wrong, rogue_plain):
        out = parse(fc, frame(rogue, manual))
        assert [m.get_type() for m in out] == ['BAD_DATA']
        assert 'signature' in out[0].reason.lower()
    hb_plain = parse(fc, frame(rogue_plain, heartbeat))
    assert [m.get_type() for m in hb_plain] == ['HEARTBEAT'] and not hb_plain[0].get_signed()


def test_forged_future_timestamp_does_not_lock_out_the_real_stream():
    # pymavlink records a stream's timestamp before checking the signature; the wrapper
    # undoes that for a bad signature, so a forged frame cannot make real frames "old".
    key, wrong = bytes(range(32)), bytes(range(1, 33))
    fc = _FakeConn(1)
    setup_signing(fc, key)
    good = _FakeConn(255)
    setup_signing(good, key)
    forger = _FakeConn(255)
    setup_signing(forger, wrong)
    forger.mav.signing.timestamp = good.mav.signing.timestamp + 10 ** 9
    forger.mav.signing.link_id = good.mav.signing.link_id
    assert parse(fc, frame(forger, lambda m: m.manual_control_send(1, 0, 0, 1000, 0, 0)))[0] \
        .get_type() == 'BAD_DATA'
    out = parse(fc, frame(good, lambda m: m.manual_control_send(1, 0, 0, 0, 0, 0)))
    assert [m.get_type() for m in out] == ['MANUAL_CONTROL']


# ----------------------------------------------------------------------------- connections
@pytest.mark.parametrize('text, kind', [('udpin:127.0.0.1:14550', 'udpin'),
                                        ('udpout:10.0.0.2:14550', 'udpout'),
                                        ('tcp:127.0.0.1:5760', 'tcp'),
                                        ('/dev/ttyAMA0', 'serial'), ('COM3', 'serial')])
def test_connection_strings(text, kind):
    assert parse_connection(text)[0] == kind


@pytest.mark.parametrize('text', ['', 'udpin:14550', 'udpin:host:99999', 'mylog.tlog',
                                  'udpbcast:255.255.255.255:14550', '/tmp/x.bin',
                                  'tcp:host:port'])
def test_bad_connection_strings(text):
    with pytest.raises(ValueError):
        parse_connection(text)


def test_absent_device_and_busy_port_give_clear_reasons():
    with pytest.raises(LinkOpenError, match='not present'):
        open_connection('/dev/ttyDOES_NOT_EXIST0')
    with pytest.raises(LinkOpenError, match='refused'):
        open_connection('tcp:127.0.0.1:1')
    assert is_loopback('udpin:127.0.0.1:14550') and not is_loopback('udpout:10.0.0.2:14550')


def test_default_bridge_config_is_valid_and_loopback():
    cfg = BridgeConfig()
    assert cfg.problems() == []
    assert is_loopback(cfg.connection)
    bad = BridgeConfig(command_timeout=0.01, command_rate_hz=50.0, mode='FLY')
    problems = ' | '.join(bad.problems())
    assert 'command_timeout' in problems and "mode 'FLY'" in problems


def test_benchmark_matching():
    from cdr_sim.bench_mavlink import match_latencies, thrust_for, z_for
    assert z_for(0) == -800 and z_for(1599) == 799 and z_for(1600) == -800
    assert thrust_for(800) == 0.0
    sent = {z_for(k): 10.0 + 0.02 * k for k in range(5)}
    history = [(10.001, 'MANUAL_CONTROL', z_for(0) / 1000.0, 0.0),
               (10.002, 'MANUAL_CONTROL', z_for(0) / 1000.0, 0.0),   # repeat: not matched
               (10.0405, 'MANUAL_CONTROL', z_for(2) / 1000.0, 0.0),
               (10.05, 'RC_CHANNELS_OVERRIDE', z_for(3) / 1000.0, 0.0)]
    lat = match_latencies(sent, history)
    assert lat == pytest.approx([0.001, 0.0005])
