# Copyright 2026 cdr_control maintainers. Apache-2.0.
"""Package metadata: package.xml, console scripts, params files."""

import configparser
import glob
import importlib
import os
import re

from catkin_pkg.package import parse_package
import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXECUTABLES = {'guidance', 'speed_controller', 'yaw_rate_controller', 'terrain_manager',
               'plant', 'mavlink_bridge'}


def console_scripts():
    """Read the console_scripts of setup.py without running setuptools."""
    text = open(os.path.join(ROOT, 'setup.py')).read()
    block = text[text.index("'console_scripts'"):]
    block = block[:block.index(']')]
    return dict(re.findall(r"'([\w-]+) = ([\w.]+:\w+)'", block))


def test_package_xml_parses_as_ament_python():
    pkg = parse_package(os.path.join(ROOT, 'package.xml'))
    assert pkg.name == 'cdr_control'
    assert pkg.package_format == 3
    assert pkg.get_build_type() == 'ament_python'
    exec_deps = {d.name for d in pkg.exec_depends}
    for dep in ('rclpy', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'sensor_msgs',
                'diagnostic_msgs', 'rosgraph_msgs', 'rcl_interfaces', 'std_srvs'):
        assert dep in exec_deps, dep


def test_setup_cfg_installs_scripts_where_ros2_run_looks():
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(ROOT, 'setup.cfg'))
    assert cfg['develop']['script_dir'] == '$base/lib/cdr_control'
    assert cfg['install']['install_scripts'] == '$base/lib/cdr_control'


def test_every_console_script_resolves_to_a_callable():
    scripts = console_scripts()
    assert EXECUTABLES <= set(scripts), sorted(EXECUTABLES - set(scripts))
    for name, target in scripts.items():
        module, func = target.split(':')
        obj = getattr(importlib.import_module(module), func)
        assert callable(obj), name


@pytest.mark.parametrize('path', sorted(glob.glob(os.path.join(ROOT, 'config', '*.yaml'))))
def test_config_file_is_a_ros2_params_file(path):
    with open(path) as f:
        data = yaml.safe_load(f)
    assert isinstance(data, dict) and data, path
    for node, body in data.items():
        assert isinstance(body, dict) and set(body) == {'ros__parameters'}, (path, node)
        assert isinstance(body['ros__parameters'], dict), (path, node)


def test_domain_files_exist_and_name_the_same_nodes():
    with open(os.path.join(ROOT, 'config', 'ground.yaml')) as f:
        ground = yaml.safe_load(f)
    with open(os.path.join(ROOT, 'config', 'water.yaml')) as f:
        water = yaml.safe_load(f)
    assert set(ground) == set(water)
    for node in ground:
        assert set(ground[node]['ros__parameters']) == set(water[node]['ros__parameters']), node
