# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Docstring style over the package, as ROS 2 packages run it (ament_pep257)."""

import os

from ament_pep257.main import main
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATHS = [os.path.join(ROOT, p) for p in ('cdr_control', 'cdr_sim', 'test')]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
