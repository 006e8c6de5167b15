# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""The node benchmark: the installed executables talk over DDS, commands follow odometry."""

import argparse
import math

from cdr_sim import bench_nodes
from conftest import executable
import pytest


def test_percentile_and_summary():
    assert bench_nodes.percentile([3.0, 1.0, 2.0], 50) == 2.0
    assert bench_nodes.percentile([0.0, 10.0], 99) == pytest.approx(9.9)
    assert math.isnan(bench_nodes.percentile([], 50))
    s = bench_nodes.summary([1_000_000, 3_000_000])
    assert s['n'] == 2 and s['median_ms'] == pytest.approx(2.0) and s['max_ms'] == 3.0


@pytest.mark.slow
def test_the_five_processes_close_the_loop_and_stop_with_exit_0(tmp_path):
    lib = executable('guidance').rsplit('/', 1)[0]
    args = argparse.Namespace(duration=3.0, warmup=1.0, startup_timeout=30.0, domain_id=22,
                              params_file=None, lib_dir=lib, from_source=False,
                              log_dir=str(tmp_path), json=None)
    report, code = bench_nodes.run(args)
    assert report is not None and code in (0, 1), code      # 1: a target missed (load)
    assert report['exit_codes'] == dict.fromkeys(bench_nodes.NODES, 0), (
        report['exit_codes'], report.get('failed_logs'))
    # Odometry at up to 100 Hz (the plant's lockstep slows it on a loaded machine); most
    # messages got their thrust and torque (all of them on a quiet machine).
    assert report['odom_messages'] > 30
    for topic in ('cmd/thrust', 'cmd/torque'):
        lat = report['latency'][topic]
        assert lat['n'] >= 0.5 * report['odom_messages'], (topic, lat)
        assert 0.0 < lat['median_ms'] < 100.0 and lat['controller_side']['median_ms'] > 0.0
    for name, cpu in report['cpu_percent_of_one_core'].items():
        assert 0.0 < cpu < 100.0, (name, cpu)
