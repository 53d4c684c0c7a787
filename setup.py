"""ament_python / pip build script for bridge_sim."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'bridge_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['bridge_sim*', 'msgs_adapter*']),
    package_data={'bridge_sim': ['config/*.yaml', 'config/*.xml', 'config/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(
            glob('bridge_sim/config/*.yaml') + glob('bridge_sim/config/*.xml')
            + glob('bridge_sim/config/*.json'))),
    ],
    # What the package imports (requirements.lock pins the tested versions). `pip install .`
    # gives the model's commands (analyze, validate, continue, sweep, identify of a CSV);
    # the node and the recordings need ROS 2 Jazzy: a sourced ROS installation, or its pip
    # wheels, `pip install .[ros]`.
    install_requires=[
        'numpy>=2.0', 'scipy>=1.13', 'numba>=0.60', 'PyYAML>=6.0', 'matplotlib>=3.8',
        'mcap>=1.2', 'rosbags>=0.10', 'rerun-sdk>=0.41,<0.42', 'pyarrow>=15',
        'distributed>=2024.8', 'foxglove-sdk>=0.30',
        # the MCAP reader decompresses chunks itself, bounded (issue 31): mcap's own codecs
        'zstandard>=0.22', 'lz4>=4.0',
    ],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]>=7.1', 'ros-jazzy-common-interfaces>=5.3'],
        # colcon test runs pytest for a package that names it here (ament_python's way)
        'test': ['pytest'],
    },
    zip_safe=True,
    maintainer='bridge_sim developers',
    maintainer_email='bridge-sim@example.org',
    description='Suspension-bridge galloping simulation streamed as a ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bridge-sim = bridge_sim.cli.main:main',
            'bridge_node = bridge_sim.cli.main:node_main',
            'monitor = bridge_sim.cli.main:monitor_main',
        ],
    },
)
