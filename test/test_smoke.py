# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Start installed executables as processes and stop them with SIGINT / SIGTERM."""

import os
import signal
import subprocess
import sys
import time

from conftest import executable, wait_for_nodes
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXECUTABLES = ['guidance', 'speed_controller', 'yaw_rate_controller', 'terrain_manager',
               'plant', 'mavlink_bridge']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('name', EXECUTABLES)
def test_executable_starts_and_stops_cleanly(name, sig, ros_domain):
    exe = executable(name)
    params = os.path.join(ROOT, 'config', 'ground.yaml')
    proc = subprocess.Popen([exe, '--ros-args', '--params-file', params],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Signal the node once it is up (in the graph), not at a guessed time: under load the
        # imports alone can take seconds.
        up = wait_for_nodes({name}, timeout=60.0, alive=proc.poll)
        assert proc.poll() is None, f'{name} exited early:\n{proc.stderr.read()}'
        assert up, f'{name} did not appear in the ROS graph'
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, f'{name} exit {proc.returncode}\n{err}'
    assert 'Traceback' not in err and 'Traceback' not in out, err


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('name', ['guidance', 'plant'])
def test_signal_during_start_up_is_a_clean_stop(name, sig, ros_domain, monkeypatch):
    """A signal while the node is still importing / constructing gives exit 0, no traceback."""
    exe = executable(name)
    params = os.path.join(ROOT, 'config', 'ground.yaml')
    monkeypatch.setenv('CDR_ANNOUNCE_START', '1')
    for delay in (0.0, 0.2, 0.5):
        proc = subprocess.Popen([exe, '--ros-args', '--params-file', params],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            first = proc.stderr.readline()
            assert 'entry point started' in first, first
            time.sleep(delay)
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 0, f'{name} after {delay} s: exit {proc.returncode}\n{err}'
        assert 'Traceback' not in err and 'Traceback' not in out, err


# run_node and its signal windows, in a child interpreter running this source tree ----------

_RUNNER_CHILD = """
import os, signal, sys
import rclpy.node
from cdr_control.nodes import _runner

mode = sys.argv[1]


class Probe(rclpy.node.Node):

    def __init__(self):
        super().__init__('runner_probe')
        self.create_timer(0.05, self.tick)

    def tick(self):
        if mode == 'callback_error_during_stop':
            # What a KeyboardInterrupt inside a pybind11 conversion looks like: an error in
            # a callback while the signal's context shutdown is still under way.
            os.kill(os.getpid(), signal.SIGTERM)
            raise RuntimeError('Unable to convert call argument')
        if mode == 'callback_error':
            raise RuntimeError('a genuine fault')


if mode == 'held_signal':
    # The entry point's window: the signal arrives after the handlers went back to their
    # defaults and before rclpy.init installed rclpy's.
    _runner.hold_stop_signals()
    os.kill(os.getpid(), signal.SIGTERM)
sys.exit(_runner.run_node(Probe, args=[]))
"""


def _run_runner_child(mode):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, '-c', _RUNNER_CHILD, mode], env=env,
                          capture_output=True, text=True, timeout=60)
    return proc.returncode, proc.stderr


def test_signal_held_until_rclpy_init_is_a_clean_stop(ros_domain):
    code, err = _run_runner_child('held_signal')
    assert code == 0, f'exit {code}\n{err}'     # -15 without the hold: the default action
    assert 'Traceback' not in err, err


def test_callback_error_during_a_signal_stop_is_a_clean_stop(ros_domain):
    code, err = _run_runner_child('callback_error_during_stop')
    assert code == 0, f'exit {code}\n{err}'
    assert 'Traceback' not in err, err


def test_callback_error_without_a_signal_is_a_fault(ros_domain):
    code, err = _run_runner_child('callback_error')
    assert code == 1, f'exit {code}\n{err}'
    assert 'Traceback' in err and 'a genuine fault' in err, err
