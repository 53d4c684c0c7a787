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
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='bridge_sim developers',
    maintainer_email='bridge-sim@example.org',
    description='Suspension-bridge galloping simulation streamed as a ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bridge-sim = bridge_sim.cli.main:main',
            'bridge_node = bridge_sim.cli.main:node_main',
        ],
    },
)
