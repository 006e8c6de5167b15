# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Bridge link loop against the simulated flight controller over 127.0.0.1 (no ROS)."""

import math
import socket
import time

from cdr_control.geometry import ssa
from cdr_control.mavlink import load_mavutil
from cdr_control.mavlink.bridge import BridgeConfig, BridgeCore, with_output
from cdr_control.mavlink.signing import write_key
from cdr_control.nodes.common import ERROR, OK, WARN
from cdr_control.nodes.mavlink_bridge_node import command_status, link_status
from cdr_sim import dynamics
from cdr_sim.fake_fc import FakeFlightController
import pytest

mavutil = load_mavutil()
RATE = 50.0
PERIOD = 1.0 / RATE
TIMEOUT = 0.25
#: Scheduling allowance on a loaded 2-core machine, on top of the required bound.
SLACK = 0.03


def free_port(kind=socket.SOCK_DGRAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def wait_for(predicate, timeout=3.0, step=0.005):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


class Rig:
    """A BridgeCore and FakeFlightControllers on one loopback port; cleans up after itself."""

    def __init__(self):
        self.port = free_port()
        self.cores = []
        self.fcs = []
        self.events = []
        self.odoms = []

    def core(self, **changes):
        output = changes.pop('output', {})
        cfg = BridgeConfig(connection=changes.pop('connection',
                                                  f'udpin:127.0.0.1:{self.port}'),
                           command_rate_hz=RATE, command_timeout=TIMEOUT, **changes)
        if output:
            cfg = with_output(cfg, **output)
        core = BridgeCore(cfg, on_odometry=self.odoms.append,
                          on_event=lambda n, t: self.events.append((time.monotonic(), n, t)))
        core.start()
        self.cores.append(core)
        # Let the loop thread open (bind) the link first, so the FC's first heartbeat lands.
        wait_for(lambda: core.status()['counters']['opens'] +
                 core.status()['counters']['open_failures'] > 0, 2.0)
        return core

    def fc(self, **kwargs):
        kwargs.setdefault('connection', f'udpout:127.0.0.1:{self.port}')
        fc = FakeFlightController(**kwargs)
        fc.start()
        self.fcs.append(fc)
        return fc

    def close(self):
        for core in self.cores:
            core.stop()
        for fc in self.fcs:
            fc.stop()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def up(core):
    return core.status()['link'] == 'up'


def arm(core):
    results = []
    core.request_arm(True, lambda r, c: results.append(r))
    assert wait_for(lambda: results, 3.0), 'no arm result'
    return results[0]


def feed(core, thrust, torque, duration, rate=RATE):
    """Publish-like: set both commands at ``rate`` for ``duration``; return the last time."""
    end = time.monotonic() + duration
    last = time.monotonic()
    while time.monotonic() < end:
        core.set_thrust(thrust)
        core.set_torque(torque)
        last = time.monotonic()
        time.sleep(1.0 / rate)
    return last


def test_commands_reach_the_fc_with_the_right_signs_and_scaling(rig):
    core = rig.core()
    fc = rig.fc(start=(0.0, 0.0, 0.0))
    assert wait_for(lambda: up(core)), core.status()['link_reason']
    assert arm(core) == 'ACCEPTED' and fc.armed
    feed(core, 10.0, 0.125, 0.6)          # 0.4 throttle, T_r > 0: a (gentle) left turn
    kind, (x, y, z, r), _ = fc.last_command
    assert kind == 'MANUAL_CONTROL' and (x, y, z, r) == (0, -10, 400, 0)
    assert fc.inputs == pytest.approx((0.4, -0.01))
    left, right = fc.motors
    assert right > left > 0.0             # right wheel faster: counter-clockwise
    _, _, psi, u, _, yaw_rate = fc.plant.odometry()
    assert u > 0.0 and yaw_rate > 0.0 and psi > 0.0
    # Odometry comes back in ENU: the heading the bridge reports is the plant's.
    assert wait_for(lambda: rig.odoms and rig.odoms[-1].yaw > 0.0)
    last = rig.odoms[-1]
    assert abs(ssa(last.yaw - fc.plant.odometry()[2])) < 0.2
    assert last.linear_velocity[0] > 0.0 and last.attitude.angular_velocity[2] > 0.0
    s = core.status()
    assert s['intervals'] == {f'interval {n}': 'ACCEPTED' for n in (
        'ATTITUDE', 'LOCAL_POSITION_NED', 'SCALED_IMU', 'GLOBAL_POSITION_INT', 'SYS_STATUS')}
    assert link_status(s)[0] == WARN and 'signing off' in link_status(s)[1]
    assert command_status(s)[0] in (OK, ERROR)


def test_odometry_has_the_start_pose_in_enu(rig):
    core = rig.core()
    rig.fc(start=(3.0, 4.0, 0.7))
    assert wait_for(lambda: len(rig.odoms) >= 3)
    odom = rig.odoms[-1]
    assert odom.position[0] == pytest.approx(3.0, abs=1e-5)
    assert odom.position[1] == pytest.approx(4.0, abs=1e-5)
    assert odom.yaw == pytest.approx(0.7, abs=1e-6)
    assert odom.source == 'local'
    assert core.status()['mode'] == 'MANUAL'


def test_failsafe_trips_within_timeout_plus_one_period_when_commands_stop(rig):
    core = rig.core()
    fc = rig.fc()
    assert wait_for(lambda: up(core))
    arm(core)
    t_last = feed(core, 12.5, -2.5, 0.4)
    time.sleep(TIMEOUT + 0.35)
    after = [h for h in fc.history if h[0] > t_last]
    neutral = [h for h in after if (h[2], h[3]) == (0.0, 0.0)]
    assert neutral, 'no neutral command reached the FC'
    trip = neutral[0][0] - t_last
    assert TIMEOUT - 0.005 <= trip <= TIMEOUT + PERIOD + SLACK, trip
    # Before the trip only the last real command went out; after it, only neutral.
    assert all((h[2], h[3]) == pytest.approx((0.5, 0.2)) for h in after if h[0] < neutral[0][0])
    later = [h for h in after if h[0] >= neutral[0][0]]
    assert all((h[2], h[3]) == (0.0, 0.0) for h in later)
    assert len(later) >= 0.7 * RATE * 0.3          # kept sent at the command rate
    s = core.status()
    assert s['gate'] == 'stale' and command_status(s)[0] == ERROR


def test_failsafe_on_nan_is_immediate_and_latched(rig):
    core = rig.core()
    fc = rig.fc()
    assert wait_for(lambda: up(core))
    arm(core)
    feed(core, 12.5, 0.0, 0.3)
    t_nan = time.monotonic()
    core.set_torque(math.nan)
    end = time.monotonic() + 0.4
    while time.monotonic() < end:          # thrust keeps coming, torque stays NaN
        core.set_thrust(12.5)
        time.sleep(PERIOD)
    after = [h for h in fc.history if h[0] > t_nan]
    assert after and all((h[2], h[3]) == (0.0, 0.0) for h in after[1:])
    assert after[0][0] - t_nan <= PERIOD + SLACK
    s = core.status()
    assert s['gate'] == 'non_finite' and command_status(s)[0] == ERROR
    feed(core, 12.5, 0.0, 0.1)
    assert fc.inputs == pytest.approx((0.5, 0.0))


def test_reacquires_a_restarted_fc_and_re_requests_intervals(rig):
    core = rig.core(heartbeat_timeout=1.5, reconnect_period=0.2)
    fc1 = rig.fc()
    assert wait_for(lambda: up(core) and core.status()['intervals'].get(
        'interval ATTITUDE') == 'ACCEPTED')
    assert fc1.intervals[30] == pytest.approx(1 / 40.0)
    fc1.stop()
    t_stop = time.monotonic()
    assert wait_for(lambda: not up(core), 3.0)
    t_down = time.monotonic() - t_stop
    assert 1.5 - 0.05 <= t_down <= 1.5 + 1.0 + 0.3
    assert any(n == 'link_down' for _, n, _ in rig.events)
    sent = core.status()['counters']['commands_sent']
    time.sleep(0.3)
    assert core.status()['counters']['commands_sent'] == sent     # no streaming while down
    assert 'heartbeat lost' in core.status()['link_reason'] or \
        core.status()['link'] == 'waiting'
    fc2 = rig.fc()
    assert fc2.intervals[30] == pytest.approx(1 / 4.0)              # a fresh boot: defaults
    assert wait_for(lambda: up(core) and fc2.intervals[30] == pytest.approx(1 / 40.0), 4.0)
    assert core.status()['acquisitions'] == 2 and core.status()['link_losses'] == 1
    assert wait_for(lambda: fc2.received.get('COMMAND_LONG', 0) >= 5, 3.0)   # all five
    assert wait_for(lambda: set(core.status()['intervals'].values()) == {'ACCEPTED'}, 2.0)


def test_a_quick_reboot_is_seen_and_intervals_re_requested(rig):
    core = rig.core(heartbeat_timeout=3.0)
    fc = rig.fc()
    assert wait_for(lambda: up(core) and fc.intervals[30] == pytest.approx(1 / 40.0))
    time.sleep(1.2)                       # time_boot_ms well above 1 s before the reboot
    fc.reboot(downtime=0.3)
    assert wait_for(lambda: fc.reboots == 1, 2.0)
    assert wait_for(lambda: core.status()['counters']['reboots'] == 1, 3.0)
    assert wait_for(lambda: fc.intervals[30] == pytest.approx(1 / 40.0), 2.0)
    assert up(core)


def test_signed_link_works_and_unsigned_or_wrong_key_packets_are_rejected(rig, tmp_path):
    key_file = tmp_path / 'mav.key'
    key = bytes(range(32))
    write_key(str(key_file), key)
    core = rig.core(signing_key_file=str(key_file))
    fc = rig.fc(key=key)
    assert wait_for(lambda: up(core)), core.status()['link_reason']
    assert core.status()['signing'] and arm(core) == 'ACCEPTED'
    feed(core, 5.0, 0.0, 0.2)
    assert fc.inputs == pytest.approx((0.2, 0.0))
    fc_port = fc.local_address()[1]
    # A second sender on the link, even with the GCS system id, cannot drive the FC.
    plain = mavutil.mavlink_connection(f'udpout:127.0.0.1:{fc_port}', source_system=255,
                                       source_component=190)
    wrong = mavutil.mavlink_connection(f'udpout:127.0.0.1:{fc_port}', source_system=255,
                                       source_component=190)
    wrong.setup_signing(bytes(range(1, 33)), sign_outgoing=True)
    # ... nor impersonate the FC towards the bridge.
    spoof = mavutil.mavlink_connection(f'udpout:127.0.0.1:{rig.port}', source_system=1,
                                       source_component=1)
    spoof_wrong = mavutil.mavlink_connection(f'udpout:127.0.0.1:{rig.port}',
                                             source_system=1, source_component=1)
    spoof_wrong.setup_signing(bytes(range(2, 34)), sign_outgoing=True)
    try:
        t0 = time.monotonic()
        for _ in range(20):
            for c in (plain, wrong):
                c.mav.manual_control_send(1, 0, 0, 1000, 0, 0)
            for c in (spoof, spoof_wrong):
                c.mav.attitude_send(5000, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0)
                c.mav.local_position_ned_send(5000, 100.0, 100.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.01)
        time.sleep(0.2)
    finally:
        for c in (plain, wrong, spoof, spoof_wrong):
            c.close()
    assert fc.rejected.get('MANUAL_CONTROL', 0) >= 40
    assert not [h for h in fc.history if h[0] > t0 and h[2] > 0.9]
    assert core.status()['counters']['bad_signature'] >= 60
    assert all(abs(o.position[0]) < 50.0 and abs(o.yaw) < 0.1
               for o in rig.odoms)
    assert up(core)


def test_bridge_with_the_wrong_key_never_brings_the_link_up(rig, tmp_path):
    key_file = tmp_path / 'mav.key'
    write_key(str(key_file), bytes(range(1, 33)))
    core = rig.core(signing_key_file=str(key_file))
    fc = rig.fc(key=bytes(range(32)))
    # Its heartbeats arrive (HEARTBEAT is let through unsigned) but do not count as signed;
    # everything else fails the signature check.
    assert wait_for(lambda: core.status()['unsigned_heartbeats'] >= 1 and
                    core.status()['counters']['bad_signature'] > 5, 3.0)
    assert not up(core) and not rig.odoms
    assert 'not signed with our key' in core.status()['link_reason']
    # Nothing but heartbeats goes out while the link is down.
    assert not fc.rejected.get('MANUAL_CONTROL') and not fc.received.get('MANUAL_CONTROL')
    assert link_status(core.status())[0] == ERROR


def test_foreign_system_telemetry_is_ignored(rig):
    core = rig.core()
    rig.fc(start=(1.0, 1.0, 0.0))
    assert wait_for(lambda: up(core) and rig.odoms)
    other = mavutil.mavlink_connection(f'udpout:127.0.0.1:{rig.port}', source_system=7,
                                       source_component=1)
    try:
        for _ in range(20):
            other.mav.heartbeat_send(10, 3, 129, 0, 4)
            other.mav.attitude_send(1000, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0)
            other.mav.local_position_ned_send(1000, 100.0, 100.0, 0.0, 0.0, 0.0, 0.0)
            time.sleep(0.01)
        time.sleep(0.2)
    finally:
        other.close()
    s = core.status()
    assert s['counters']['foreign'] >= 40 and s['foreign_heartbeats'] >= 20
    assert s['target_system'] == 1 and not s['armed']
    assert all(abs(o.position[0] - 1.0) < 1e-3 and abs(o.yaw) < 1e-3 for o in rig.odoms)


@pytest.mark.parametrize('fc_max, result, interval', [
    (40.0, 'ACCEPTED at 40 Hz (asked 80)', 1 / 40.0),     # ArduPilot Rover at 50 Hz
    (15.0, 'ACCEPTED at 10 Hz (asked 80)', 1 / 10.0),     # 80 -> 40 -> 20 -> 10
    (5.0, 'DENIED', 1 / 4.0)])                            # nothing accepted: old rate kept
def test_denied_interval_falls_back_and_is_reported(rig, fc_max, result, interval):
    core = rig.core(telemetry_rate_hz=80.0, imu_rate_hz=5.0)
    fc = rig.fc(max_message_rate=fc_max)
    assert wait_for(lambda: core.status()['intervals'].get('interval ATTITUDE') == result,
                    4.0), core.status()['intervals']
    assert wait_for(lambda: core.status()['intervals'].get('interval SCALED_IMU') ==
                    'ACCEPTED')
    assert fc.intervals[30] == pytest.approx(interval)
    level, text, _ = link_status(core.status())
    assert level == WARN and 'ATTITUDE' in text


def test_no_autopilot_absent_device_retries_with_a_clear_reason(rig):
    core = rig.core(connection='/dev/ttyDOES_NOT_EXIST0', reconnect_period=0.2)
    assert wait_for(lambda: core.status()['counters']['open_failures'] >= 3, 2.0)
    s = core.status()
    assert s['link'] == 'closed' and 'not present' in s['link_reason']
    assert s['counters']['commands_sent'] == 0
    assert link_status(s)[0] == ERROR


def test_arming_reports_the_real_ack_result(rig):
    core = rig.core()                      # listening first: the FC's first heartbeat lands
    fc = rig.fc(prearm_delay=2.0)
    assert wait_for(lambda: up(core))
    assert time.monotonic() - fc.boot_time < 1.0
    assert arm(core) == 'FAILED' and not fc.armed
    assert wait_for(lambda: 'PreArm' in core.status()['statustext'], 1.0)
    time.sleep(max(0.0, fc.boot_time + 2.05 - time.monotonic()))
    assert arm(core) == 'ACCEPTED' and fc.armed
    results = []
    core.request_arm(False, lambda r, c: results.append(r))
    assert wait_for(lambda: results) and results == ['ACCEPTED'] and not fc.armed


def test_mode_is_set_on_connect(rig):
    core = rig.core(mode='MANUAL')
    fc = rig.fc(mode='HOLD')
    assert wait_for(lambda: fc.mode == 'MANUAL', 3.0)
    assert wait_for(lambda: core.status()['mode'] == 'MANUAL', 3.0)


def test_rc_override_and_skid_passthrough(rig):
    core = rig.core(output={'output_mode': 'rc_override'})
    fc = rig.fc()
    assert wait_for(lambda: up(core))
    arm(core)
    feed(core, 12.5, 2.5, 0.2)
    assert fc.last_command[0] == 'RC_CHANNELS_OVERRIDE'
    assert fc.inputs == pytest.approx((0.5, -0.2), abs=3e-3)
    core.stop()
    rig.cores.remove(core)
    core2 = rig.core(output={'output_mode': 'rc_override', 'mixing': 'skid'})
    fc2 = rig.fc(rc_mode='passthrough')
    assert wait_for(lambda: up(core2))
    arm(core2)
    feed(core2, 0.0, 6.25, 0.2)              # turn left on the spot
    assert fc2.motors == pytest.approx((-0.5, 0.5), abs=3e-3)
    assert fc2.wrench[1] > 0.0


def test_px4_flavour(rig):
    core = rig.core(output={'autopilot': 'px4'})
    fc = rig.fc(autopilot='px4')
    assert wait_for(lambda: up(core))
    assert core.status()['autopilot'] == 'px4' and core.status()['mode'] == 'MANUAL'
    arm(core)
    feed(core, -5.0, 2.5, 0.2)
    kind, (x, y, z, r), _ = fc.last_command
    assert (y, z, r) == (-200, 400, -200)
    assert fc.inputs == pytest.approx((-0.2, -0.2))
    assert wait_for(lambda: core.status()['intervals'].get('interval HIGHRES_IMU') ==
                    'ACCEPTED')


def test_tcp_link_survives_the_peer_going_away(rig):
    port = free_port(socket.SOCK_STREAM)
    fc = rig.fc(connection=f'tcpin:127.0.0.1:{port}')
    core = rig.core(connection=f'tcp:127.0.0.1:{port}', reconnect_period=0.2)
    assert wait_for(lambda: up(core), 3.0), core.status()['link_reason']
    fc.stop()
    assert wait_for(lambda: not up(core), 2.0)
    assert core.status()['counters']['stream_errors'] == 0
    rig.fc(connection=f'tcpin:127.0.0.1:{port}')
    assert wait_for(lambda: up(core), 4.0), core.status()['link_reason']


def test_plant_drives_the_fc_telemetry_on_water():
    plant = dynamics.Plant(state=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), domain='water')
    fc = FakeFlightController(connection='udpout:127.0.0.1:9', plant=plant, armed=True)
    fc.handle(_manual(fc, 1000, 0), 0.0)
    fc._last_step = 0.0
    fc.step(0.02)
    # Full throttle on water: the paddles' 15 N, not the ground's 25 N.
    assert fc.wrench == pytest.approx((15.0, 0.0))


def _manual(fc, z, y):
    mav = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    msg = mav.manual_control_encode(1, 0, y, z, 0, 0)
    msg._header = mavutil.mavlink.MAVLink_header(msg.get_msgId(), srcSystem=255,
                                                 srcComponent=191)
    return msg


def test_fc_holds_the_plant_until_it_is_driven():
    from cdr_sim.disturbances import ConstantDisturbance, DisturbanceProfile
    spin = DisturbanceProfile(ConstantDisturbance(0.0), ConstantDisturbance(0.0),
                              ConstantDisturbance(5.0))          # 5 rad/s^2 on yaw
    fc = FakeFlightController(connection='udpout:127.0.0.1:9', armed=True,
                              plant=dynamics.Plant(disturbance=spin))
    fc._last_step = 0.0
    for i in range(1, 26):                 # half a second of neutral input
        fc.step(0.02 * i)
    assert fc.plant.time == 0.0 and fc.plant.odometry()[5] == 0.0 and not fc.driven
    fc.handle(_manual(fc, 100, 0), 0.5)
    fc.step(0.52)
    assert fc.driven and fc.plant.time == pytest.approx(0.02)
    free = FakeFlightController(connection='udpout:127.0.0.1:9', armed=True,
                                plant=dynamics.Plant(disturbance=spin),
                                hold_until_driven=False)
    free._last_step = 0.0
    free.step(0.2)
    assert free.plant.odometry()[5] == pytest.approx(1.0, rel=1e-6)   # 5 rad/s^2 x 0.2 s
