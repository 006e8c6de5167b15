# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""
Sim in the loop: scripts/sim.sh, the orchestrator's process handling, the recorder, the report.

The end-to-end test runs a shortened cross-domain mission through ``scripts/sim.sh`` with the
real node processes and checks ``summary.json``; the others check the pieces it relies on:
process groups stopped with SIGINT -> SIGTERM -> SIGKILL (no orphans), the free-domain pick
against a live DDS participant, the MCAP/CSV recorder round trip, and the report's figures
on a run folder whose answers are known.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

from cdr_sim import run_mission, run_report
from cdr_sim.recorder import message_definition, Recorder
from conftest import install_lib_dir
import psutil
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIM = os.path.join(ROOT, 'scripts', 'sim.sh')
DOMAIN = 14


def _group_members(pgid):
    out = []
    for proc in psutil.process_iter(['pid']):
        try:
            if os.getpgid(proc.pid) == pgid and proc.status() != psutil.STATUS_ZOMBIE:
                out.append(proc.pid)
        except (ProcessLookupError, psutil.NoSuchProcess, PermissionError):
            pass
    return out


# --------------------------------------------------------------------------------------------
# Process groups


def test_stop_processes_escalates_and_leaves_no_orphans(tmp_path):
    env = dict(os.environ)
    polite = run_mission.ManagedProcess(
        'polite', [sys.executable, '-c', 'import time\ntry:\n time.sleep(60)\n'
                   'except KeyboardInterrupt:\n pass'], str(tmp_path / 'polite.log'), env)
    # Ignores SIGINT; its grandchild (sleep) inherits that and must go with the group.
    stubborn = run_mission.ManagedProcess(
        'stubborn', ['bash', '-c', 'trap "" INT; sleep 60 & wait'],
        str(tmp_path / 'stubborn.log'), env)
    immortal = run_mission.ManagedProcess(
        'immortal', ['bash', '-c', 'trap "" INT TERM; sleep 60 & wait'],
        str(tmp_path / 'immortal.log'), env)
    procs = [polite, stubborn, immortal]
    time.sleep(0.5)
    for p in procs:
        assert p.poll() is None
        assert os.getpgid(p.proc.pid) == p.pgid != os.getpgid(0)
    assert len(_group_members(stubborn.pgid)) == 2  # bash + sleep
    t0 = time.monotonic()
    how = run_mission.stop_processes(procs, sigint_timeout=1.0, sigterm_timeout=1.0,
                                     sigkill_timeout=2.0)
    assert time.monotonic() - t0 < 6.0
    assert how == {'polite': 'SIGINT', 'stubborn': 'SIGTERM', 'immortal': 'SIGKILL'}
    assert polite.returncode == 0
    assert stubborn.returncode == -signal.SIGTERM
    assert immortal.returncode == -signal.SIGKILL
    for p in procs:
        assert _group_members(p.pgid) == [], p.name


def test_stop_processes_reports_a_process_that_had_exited(tmp_path):
    p = run_mission.ManagedProcess('short', ['bash', '-c', 'echo hello; exit 3'],
                                   str(tmp_path / 'short.log'), dict(os.environ))
    p.proc.wait(timeout=10)
    assert run_mission.stop_processes([p]) == {'short': 'exited'}
    assert p.returncode == 3
    assert 'hello' in p.tail()


# --------------------------------------------------------------------------------------------
# DDS domain


def test_domain_in_use_sees_a_live_participant():
    import rclpy
    from rclpy.context import Context
    assert not run_mission.domain_in_use(DOMAIN), f'domain {DOMAIN} busy before the test'
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        node = rclpy.create_node('probe', context=ctx)
        assert run_mission.domain_in_use(DOMAIN)
        picked = run_mission.pick_domain_id(DOMAIN, DOMAIN + 1)
        assert picked == DOMAIN + 1
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert not run_mission.domain_in_use(DOMAIN)


# --------------------------------------------------------------------------------------------
# Recorder


def test_message_definition_lists_every_dependency_once():
    text = message_definition('nav_msgs/msg/Odometry')
    deps = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert sorted(deps) == sorted({
        'std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/PoseWithCovariance',
        'geometry_msgs/Pose', 'geometry_msgs/Point', 'geometry_msgs/Quaternion',
        'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist', 'geometry_msgs/Vector3'})
    assert text.splitlines()[0].startswith('#') or 'std_msgs/Header header' in text


def test_recorder_writes_mcap_and_csv_that_read_back(tmp_path, monkeypatch):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        pub_node = rclpy.create_node('stand_in_publisher', context=ctx)
        rec_node = rclpy.create_node('recorder_under_test', context=ctx)
        odom_pub = pub_node.create_publisher(Odometry, 'odom', 10)
        mode_pub = pub_node.create_publisher(String, 'terrain/mode', run_mission.LATCHED)
        mode_pub.publish(String(data='water'))  # latched: sent before the recorder exists
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(pub_node)
        ex.add_node(rec_node)
        recorder = Recorder(rec_node, str(tmp_path))
        deadline = time.monotonic() + 10.0
        while len(recorder._subs) < 2 and time.monotonic() < deadline:
            recorder.poll()
            ex.spin_once(timeout_sec=0.05)
        assert set(recorder._subs) == {'odom', 'terrain/mode'}
        sent = 0
        deadline = time.monotonic() + 10.0
        while (recorder.counts().get('odom', 0) < 20 or
               recorder.counts().get('terrain/mode', 0) < 1) and time.monotonic() < deadline:
            msg = Odometry()
            msg.header.stamp.sec = sent
            msg.pose.pose.position.x = 0.5 * sent
            msg.pose.pose.orientation.z = math.sin(0.3)
            msg.pose.pose.orientation.w = math.cos(0.3)
            msg.twist.twist.linear.x = 1.25
            msg.twist.twist.angular.z = -0.5
            odom_pub.publish(msg)
            sent += 1
            ex.spin_once(timeout_sec=0.02)
        counts = recorder.counts()
        recorder.close()
        ex.shutdown()
        pub_node.destroy_node()
        rec_node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert counts['odom'] >= 20 and counts['terrain/mode'] == 1
    decoded = {}
    with open(tmp_path / 'topics.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, ros_msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(ros_msg)
    assert len(decoded['/odom']) == counts['odom']
    assert decoded['/terrain/mode'][0].data == 'water'
    xs = [m.pose.pose.position.x for m in decoded['/odom']]
    assert xs == sorted(xs) and xs[1] - xs[0] == pytest.approx(0.5)
    with open(tmp_path / 'csv' / 'odom.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == counts['odom']
    assert float(rows[3]['x']) == pytest.approx(xs[3])
    assert float(rows[3]['yaw']) == pytest.approx(0.6)
    assert float(rows[3]['u']) == 1.25 and float(rows[3]['r']) == -0.5
    with open(tmp_path / 'csv' / 'terrain_mode.csv', newline='') as f:
        assert [r['data'] for r in csv.DictReader(f)] == ['water']


# --------------------------------------------------------------------------------------------
# Command line


def _script_env(tmp_path):
    env = dict(os.environ)
    env['CDR_SKIP_BUILD'] = '1'
    env['CDR_QUIET'] = '1'
    env['ROS_DOMAIN_ID'] = str(DOMAIN)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    lib = install_lib_dir()
    if lib:
        env['CDR_LIBEXEC'] = lib
    return env


@pytest.mark.parametrize('args, message', [
    (['--scenario', 'no_such_mission'], 'unknown scenario'),
    (['--scenario', 'speed'], 'not a mission'),
    (['--real-time-factor', '0'], '--real-time-factor'),
    (['--duration', '-3'], '--duration'),
])
def test_bad_options_exit_2_with_one_line(tmp_path, args, message):
    proc = subprocess.run([SIM] + args + ['--out', str(tmp_path / 'run')], cwd=ROOT,
                          env=_script_env(tmp_path), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert 'Traceback' not in proc.stderr
    assert not (tmp_path / 'run').exists()


def test_bad_scenario_file_exit_2(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('base: cross_domain\nduration: -5\n')
    proc = subprocess.run([SIM, '--scenario', str(bad)], cwd=ROOT, env=_script_env(tmp_path),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'duration' in proc.stderr and 'Traceback' not in proc.stderr


# --------------------------------------------------------------------------------------------
# Report


def _write_csv(path, header, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def test_report_figures_on_a_run_with_known_answers(tmp_path):
    # 30 s at 10 Hz from sim time 100: on the ground 0.2 m left of the first leg, then (the
    # plant's truth switches at 110) 0.4 m right of it; the mode follows at 111.5.
    t_start, t_switch, t_mode = 100.0, 110.0, 111.5
    ts = [t_start + 0.1 * k for k in range(301)]
    odom = []
    for t in ts:
        y = 0.2 if t < t_switch else -0.4
        u = 2.0 if t < 112.0 else 0.9                # above the water bound 1.0 for 0.5 s
        r = 2.0 if abs(t - 125.0) < 1e-6 else 0.1    # one spike over the water bound 1.5
        odom.append([t, t, 1.0 * (t - t_start), y, 0.0, 0.0, u, 0.0, r])
    run = tmp_path / 'run'
    _write_csv(run / 'csv' / 'odom.csv', ['t', 'stamp', 'x', 'y', 'z', 'yaw', 'u', 'v', 'r'],
               [[f'{v:.6f}' for v in row] for row in odom])
    _write_csv(run / 'csv' / 'sim_terrain.csv', ['t', 'stamp', 'data'],
               [[99.0, '', 'ground'], [t_switch, '', 'water']])
    _write_csv(run / 'csv' / 'terrain_mode.csv', ['t', 'stamp', 'data'],
               [[99.5, '', 'ground'], [t_mode, '', 'water']])
    _write_csv(run / 'csv' / 'cmd_thrust.csv', ['t', 'stamp', 'fx', 'fy', 'fz', 'tx', 'ty', 'tz'],
               [[t, t, 10.0 if t < 105.0 else 3.0, 0, 0, 0, 0, 0] for t in ts])
    _write_csv(run / 'csv' / 'cmd_torque.csv', ['t', 'stamp', 'fx', 'fy', 'fz', 'tx', 'ty', 'tz'],
               [[t, t, 0, 0, 0, 0, 0, 0.5] for t in ts])
    limits = {'ground': {'speed_bound': 2.5, 'yaw_rate_bound': 2.5, 'max_thrust': 10.0,
                         'max_torque': 2.0},
              'water': {'speed_bound': 1.0, 'yaw_rate_bound': 1.5, 'max_thrust': 10.0,
                        'max_torque': 2.0}}
    info = {'scenario': {'name': 'known', 'waypoints': [[0, 0], [40, 0], [40, 12]],
                         'water': [[[9, -5], [50, -5], [50, 20], [9, 20]]],
                         'initial_domain': 'ground', 'acceptance_radius': 0.01},
            'options': {'guidance': 'flos'}, 'duration': 60.0, 'outcome': 'completed',
            't_start': t_start, 't_done': 129.0, 't_end': 130.0, 'limits': limits}
    (run / 'run.json').write_text(json.dumps(info))

    summary = run_report.write_report(str(run), plots=True, stream=False)
    assert json.loads((run / 'summary.json').read_text()) == summary
    assert summary['mission_completed'] is True
    assert summary['mission_time'] == pytest.approx(29.0)
    n_ground = sum(1 for t in ts if t < t_switch)
    ct = summary['cross_track']
    assert ct['ground']['n'] == n_ground and ct['water']['n'] == len(ts) - n_ground
    assert ct['ground']['mean'] == pytest.approx(0.2)
    assert ct['water']['max'] == pytest.approx(0.4)
    assert ct['all']['mean'] == pytest.approx((0.2 * n_ground + 0.4 * (len(ts) - n_ground))
                                              / len(ts))
    ter = summary['terrain']
    assert ter['switches'] == 1 and ter['truth_switches'] == 1
    assert ter['missed'] == 0 and ter['spurious'] == 0
    assert ter['pairs'][0]['delay'] == pytest.approx(t_mode - t_switch)
    assert ter['pairs'][0]['t_truth'] == pytest.approx(t_switch - t_start)
    over = sum(1 for t in ts if t_mode <= t < 112.0 - 1e-9)
    assert summary['speed']['violation_samples'] == over
    assert summary['speed']['violation_episodes'] == 1
    assert summary['speed']['after_grace']['violation_samples'] == 0   # inside the 3 s grace
    assert summary['yaw_rate']['violation_samples'] == 1
    assert summary['yaw_rate']['after_grace']['violation_samples'] == 1
    assert summary['yaw_rate']['min_margin'] == pytest.approx(1.5 - 2.0)
    sat = sum(1 for t in ts if t < 105.0) / len(ts)
    assert summary['commands']['thrust']['saturated_fraction'] == pytest.approx(sat)
    assert summary['commands']['torque']['saturated_fraction'] == 0.0
    for name in summary['plots']:
        assert (run / name).stat().st_size > 10000, name
    table = run_report.summary_table(summary)
    assert 'completed            yes' in table and 'delay 1.50 s' in table


# --------------------------------------------------------------------------------------------
# End to end through scripts/sim.sh with the real node processes

SHORT_MISSION = """\
# A shortened cross-domain round trip for CI: 4 m of ground, across the shore (x = 25 m)
# onto the water, 4 m north, back west onto the ground.
base: cross_domain
name: ci_short
start: [21.0, 0.0, 0.0]
waypoints: [[21.0, 0.0], [29.0, 0.0], [29.0, 4.0], [21.0, 4.0]]
duration: 45.0
seed: 3
"""


def _installed():
    lib = install_lib_dir()
    if lib is None:
        pytest.skip('the package is not installed (run scripts/test.sh)')
    return lib


def _start_sim(tmp_path, *args):
    _installed()
    scenario = tmp_path / 'ci_short.yaml'
    scenario.write_text(SHORT_MISSION)
    out = tmp_path / 'run'
    argv = [SIM, '--scenario', str(scenario), '--headless', '--out', str(out)] + list(args)
    proc = subprocess.Popen(argv, cwd=ROOT, env=_script_env(tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _node_pids(proc):
    try:
        return {c.pid: ' '.join(c.cmdline()) for c in psutil.Process(proc.pid).children(
            recursive=True)}
    except psutil.NoSuchProcess:
        return {}


def _assert_all_gone(pids):
    alive = [p for p in pids if psutil.pid_exists(p) and
             psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
    assert alive == [], f'left behind: {[pids[p] for p in alive]}'


def test_sim_script_runs_a_short_cross_domain_mission(tmp_path):
    # Real time (factor 1): the 2-core CI machine is shared, and a loaded machine slows a
    # faster-than-real-time graph into stale commands.
    proc, out = _start_sim(tmp_path)
    pids = {}
    try:
        deadline = time.monotonic() + 55.0
        while proc.poll() is None and time.monotonic() < deadline:
            pids.update(_node_pids(proc))
            time.sleep(0.5)
        stdout, stderr = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=20)
    assert proc.returncode == 0, stdout + stderr
    assert len(pids) >= 5
    _assert_all_gone(pids)
    assert not run_mission.domain_in_use(DOMAIN)

    summary = json.loads((out / 'summary.json').read_text())
    assert summary['scenario'] == 'ci_short'
    assert summary['mission_completed'] is True and summary['outcome'] == 'completed'
    assert 5.0 < summary['mission_time'] < 45.0
    ct = summary['cross_track']
    for domain in ('ground', 'water'):
        assert ct[domain]['n'] > 50, domain
        assert 0.0 <= ct[domain]['mean'] <= ct[domain]['p95'] <= ct[domain]['max'] < 5.0
    ter = summary['terrain']
    assert ter['truth_switches'] == 2 and ter['switches'] == 2
    assert ter['missed'] == 0 and ter['spurious'] == 0
    assert [p['to'] for p in ter['pairs']] == ['water', 'ground']
    for p in ter['pairs']:
        assert 0.0 < p['delay'] < 5.0, p
    for key in ('speed', 'yaw_rate'):
        assert summary[key]['n'] == summary['odom_samples'] > 100
        assert summary[key]['max'] is not None
    for key in ('thrust', 'torque'):
        assert summary['commands'][key]['n'] > 100
        assert 0.0 <= summary['commands'][key]['saturated_fraction'] <= 1.0
    assert set(summary['nodes']) == set(run_mission.NODES)
    for name, node in summary['nodes'].items():
        assert node == {'exit': 0, 'stopped_by': 'SIGINT'}, name
    for name in ('path.png', 'cross_track.png', 'speed_yaw_rate.png', 'terrain.png',
                 'commands.png'):
        assert (out / name).stat().st_size > 10000, name
    for name in run_mission.NODES:
        assert (out / 'logs' / f'{name}.log').is_file()
    assert 'completed            yes' in stdout
    # The recording opens in standard MCAP tools: every odom message decodes.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(out / 'topics.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        odom = [m for _, ch, _, m in reader.iter_decoded_messages(topics=['/odom'])]
    assert len(odom) >= summary['odom_samples']
    assert all(math.isfinite(m.pose.pose.position.x) for m in odom)


@pytest.mark.parametrize('how', ['sigint', 'node_dies'])
def test_sim_script_stops_every_process_on_ctrl_c_or_a_dead_node(tmp_path, how):
    proc, out = _start_sim(tmp_path, '--no-plots')
    pids = {}
    try:
        # The recorder opens waypoints.csv once the mission is published (graph up).
        deadline = time.monotonic() + 40.0
        while time.monotonic() < deadline and proc.poll() is None:
            pids.update(_node_pids(proc))
            if (out / 'csv' / 'waypoints.csv').exists():
                break
            time.sleep(0.2)
        time.sleep(1.0)
        assert proc.poll() is None, proc.communicate()
        pids.update(_node_pids(proc))
        if how == 'sigint':
            proc.send_signal(signal.SIGINT)
        else:
            victim = [p for p, cmd in pids.items() if cmd.split()[1:2] and
                      cmd.split()[1].endswith('/guidance')]
            assert victim, pids
            os.kill(victim[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    _assert_all_gone(pids)
    info = json.loads((out / 'run.json').read_text())
    if how == 'sigint':
        assert proc.returncode == 130, stderr
        assert info['outcome'] == 'interrupted'
        for name, node in info['nodes'].items():
            assert node['exit'] == 0 and node['stopped_by'] == 'SIGINT', name
    else:
        assert proc.returncode == 3, stderr
        assert info['outcome'] == 'node_failed'
        assert 'guidance was killed by SIGKILL' in stderr
        assert info['nodes']['guidance']['exit'] == -signal.SIGKILL
    assert json.loads((out / 'summary.json').read_text())['mission_completed'] is False
    assert not run_mission.domain_in_use(DOMAIN)


def test_out_folder_of_an_earlier_run_is_refused(tmp_path):
    old = tmp_path / 'old'
    old.mkdir()
    (old / 'run.json').write_text('{}')
    proc = subprocess.run([SIM, '--out', str(old)], cwd=ROOT, env=_script_env(tmp_path),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'already holds a run' in proc.stderr
    assert sorted(p.name for p in old.iterdir()) == ['run.json']


FAKE_ROS2 = """\
#!/bin/sh
# A stand-in for the ros2 CLI of a real Jazzy install: logs the call, runs `ros2 run`.
echo "$*" >> "$CDR_FAKE_ROS2_LOG"
[ "$1" = run ] && [ "$2" = cdr_control ] || { echo "fake ros2: $*" >&2; exit 1; }
exe=$3
shift 3
exec "$CDR_FAKE_ROS2_LIB/$exe" "$@"
"""


def test_sim_script_starts_the_nodes_with_ros2_run_where_ros2_exists(tmp_path):
    lib = _installed()
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    ros2 = bin_dir / 'ros2'
    ros2.write_text(FAKE_ROS2)
    ros2.chmod(0o755)
    log = tmp_path / 'ros2.log'
    env = _script_env(tmp_path)
    env.pop('CDR_LIBEXEC', None)        # nothing forced: the script must pick `ros2 run`
    env['PATH'] = f'{bin_dir}{os.pathsep}{env["PATH"]}'
    env['CDR_FAKE_ROS2_LOG'] = str(log)
    env['CDR_FAKE_ROS2_LIB'] = lib
    scenario = tmp_path / 'ci_short.yaml'
    scenario.write_text(SHORT_MISSION)
    out = tmp_path / 'run'
    proc = subprocess.run([SIM, '--scenario', str(scenario), '--headless', '--duration', '6',
                           '--no-plots', '--out', str(out)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    # A 6 s time-out of a longer mission: exit 1 (time-out), not 2 or 3 (options, nodes).
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'ros2 run' in proc.stderr, proc.stderr     # the run-folder line names it
    calls = log.read_text().splitlines()
    started = sorted(c.split()[2] for c in calls)
    assert started == sorted(run_mission.NODES), calls
    for call in calls:
        assert call.startswith('run cdr_control ') and '--ros-args' in call, call
        assert '--params-file' in call, call
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['outcome'] == 'timeout' and summary['odom_samples'] > 100
    assert summary['commands']['thrust']['n'] > 100
    for name, node in summary['nodes'].items():
        assert node == {'exit': 0, 'stopped_by': 'SIGINT'}, name


def test_mavlink_route_gets_a_longer_default_time_out(tmp_path):
    lib = _installed()
    parser = run_mission.build_parser()
    base = ['--exe-dir', lib, '--domain-id', str(DOMAIN)]
    plain = run_mission.build_config(parser.parse_args(base + ['--out', str(tmp_path / 'a')]))
    bridge = run_mission.build_config(parser.parse_args(
        base + ['--mavlink', '--out', str(tmp_path / 'b')]))
    given = run_mission.build_config(parser.parse_args(
        base + ['--mavlink', '--duration', '50', '--out', str(tmp_path / 'c')]))
    case1 = run_mission.build_config(parser.parse_args(
        base + ['--mavlink', '--scenario', 'case1', '--out', str(tmp_path / 'd')]))
    assert plain.duration == 90.0
    assert bridge.duration == pytest.approx(120.0)
    assert given.duration == 50.0           # an explicit --duration is kept
    assert case1.duration == 28.0           # a fixed-span paper case ends at its duration
