"""ament_python package rlfj_control: executables install to lib/rlfj_control for `ros2 run`."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'rlfj_control'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['rlfj_control', 'rlfj_control.*', 'rlfj_sim', 'rlfj_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='rlfj maintainers',
    maintainer_email='maintainers@rlfj.example.org',
    description='Robust control of flexible-joint robots with redundant actuators (ROS 2 Jazzy).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = rlfj_control.nodes.controller:main',
            'plant = rlfj_sim.nodes.plant:main',
            'fault_injector = rlfj_control.nodes.fault_injector:main',
            'recorder = rlfj_control.nodes.recorder:main',
            'bringup = rlfj_control.bringup:main',
            'simulate = rlfj_sim.offline:main',
            'bag_reindex = rlfj_control.bag.reindex:main',
            'analyze = rlfj_control.analysis.cli:analyze_main',
            'compare = rlfj_control.analysis.cli:compare_main',
            'tune = rlfj_control.tuning.tune:main',
        ],
    },
)
