# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Shared test fixtures: the repository root, the install space, an isolated DDS domain."""

import os
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def install_lib_dir():
    """Return the folder colcon installs the console scripts into, or None."""
    candidates = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(os.path.join(prefix, 'lib', 'cdr_control'))
    candidates.append(os.path.join(ROOT, 'install', 'cdr_control', 'lib', 'cdr_control'))
    for path in candidates:
        if os.path.isfile(os.path.join(path, 'plant')):
            return path
    return None


def executable(name):
    """Return the path of an installed executable of the package (skip the test if absent)."""
    lib = install_lib_dir()
    if lib is None:
        pytest.skip('the package is not installed (run scripts/test.sh)')
    path = os.path.join(lib, name)
    assert os.access(path, os.X_OK), f'{path} is not executable'
    return path


@pytest.fixture
def ros_domain(monkeypatch):
    """Give the test its own ROS_DOMAIN_ID so parallel runs do not talk to each other."""
    # Linux keeps ids 0-101 clear of the ephemeral ports; 30-99 leaves room for others.
    domain = str(30 + (os.getpid() + id(monkeypatch)) % 70)
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain


@pytest.fixture
def repo_root():
    """Return the repository root (the package source)."""
    return ROOT


def wait_for_nodes(names, timeout=30.0, alive=None):
    """
    Wait until every node in ``names`` is in the ROS graph of this process's domain.

    ``alive`` is an optional callable that returns None while the watched process runs
    (``Popen.poll``); the wait ends early when it returns anything else. Returns True when all
    nodes were seen.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        probe = rclpy.create_node('cdr_test_graph_probe', context=context)
        try:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if alive is not None and alive() is not None:
                    return False
                if set(names) <= set(probe.get_node_names()):
                    return True
                time.sleep(0.1)
            return False
        finally:
            probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
