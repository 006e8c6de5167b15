# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Start installed executables as processes and stop them with SIGINT / SIGTERM."""

import os
import signal
import subprocess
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
