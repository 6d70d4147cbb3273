"""ament_python package mpc_planner_node (layout as ros2/demos demo_nodes_py)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'mpc_planner_node'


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
    description='Offline MPC planner (CasADi) that maps an on-road drive onto a compact test track, the plan file format and the planner node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mpc_planner_node = mpc_planner_node.node:main'
        ],
    },
)
