"""ament_python package recorder_node (layout as ros2/demos demo_nodes_py)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'recorder_node'


def share_tree(folder):
    """Install every file below ``folder`` into share/<package>/<folder>, keeping sub-folders."""
    out = {}
    for path in glob(os.path.join(folder, '**', '*'), recursive=True):
        if os.path.isfile(path):
            dest = os.path.join('share', package_name, os.path.dirname(path))
            out.setdefault(dest, []).append(path)
    return list(out.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'data/*', 'data/**/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + share_tree('config'),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='road2track developers',
    maintainer_email='dev@road2track.org',
    description='The suite recorder (one crash-safe MCAP file or rosbag2 bag per run) and player (recorded topics and raw CAN frames at recorded timing), each a thin node over a plain core.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = recorder_node.node:main',
            'player_node = recorder_node.player_node:main',
        ],
    },
)
