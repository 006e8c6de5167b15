"""Setup for the cdr_control ament_python package (the repository root is the package)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'cdr_control'


def config_data_files():
    """Install every file under config/ into share/cdr_control/, keeping sub-folders."""
    entries = {}
    for path in glob('config/**/*', recursive=True):
        if os.path.isfile(path):
            target = os.path.join('share', package_name, os.path.dirname(path))
            entries.setdefault(target, []).append(path)
    return sorted(entries.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['cdr_control', 'cdr_control.*', 'cdr_sim', 'cdr_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + config_data_files(),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='cdr_control maintainers',
    maintainer_email='maintainers@cdr-control.org',
    description='FLOS guidance and ASMIBC control for small cross-domain robots (ROS 2 Jazzy).',
    license='Apache-2.0',
    tests_require=['pytest'],
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'guidance = cdr_control.nodes.entry:guidance',
            'speed_controller = cdr_control.nodes.entry:speed_controller',
            'yaw_rate_controller = cdr_control.nodes.entry:yaw_rate_controller',
            'terrain_manager = cdr_control.nodes.entry:terrain_manager',
            'plant = cdr_control.nodes.entry:plant',
            'mavlink_bridge = cdr_control.nodes.entry:mavlink_bridge',
            'fake_flight_controller = cdr_sim.fake_fc:main',
        ],
    },
)
