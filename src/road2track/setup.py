"""ament_python package road2track (layout as ros2/demos demo_nodes_py)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'road2track'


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
    ] + share_tree('config') + share_tree('launch') + share_tree('foxglove'),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='road2track developers',
    maintainer_email='dev@road2track.org',
    description='The road2track umbrella CLI (plan, demo, msdv, report, record, replay, watch), the demo and its bringup, launch files and parameters.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'road2track = road2track.cli:main',
        ],
    },
)
