"""ament_python package vehicle_sim_node (layout as ros2/demos demo_nodes_py)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'vehicle_sim_node'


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
    description='A simulated vehicle on the CAN bus: path follower on the bicycle model and the 50 Hz vehicle bus.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'vehicle_sim_node = vehicle_sim_node.node:main',
            'clock_node = vehicle_sim_node.clock_node:main',
        ],
    },
)
