# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""flake8 over the package, as ROS 2 packages run it (ament_flake8)."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATHS = [os.path.join(ROOT, p) for p in ('cdr_control', 'cdr_sim', 'test', 'setup.py')]
# flake8 forks worker processes; forked from a test process that already runs rclpy's threads
# they can crash, so ament_flake8 runs in a fresh interpreter.
SCRIPT = ('import sys\n'
          'from ament_flake8.main import main_with_errors\n'
          'rc, errors = main_with_errors(argv=sys.argv[1:])\n'
          'print("\\n".join(errors))\n'
          'sys.exit(rc)\n')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    proc = subprocess.run([sys.executable, '-c', SCRIPT] + PATHS, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, 'code style errors / warnings:\n' + proc.stdout[-5000:] + \
        proc.stderr[-2000:]
