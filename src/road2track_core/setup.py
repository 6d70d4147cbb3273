"""ament_python package road2track_core (the shared library: no rclpy, no node code)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'road2track_core'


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
    description="What several road2track packages share, without ROS: the plan format with its hash and its MCAP file, the file and MCAP I/O (io), the vehicle model, the CAN codec and transport, parameter rows, status levels, the suite's one ConfigError and its vocabulary (conditions, abort sources, event levels). Plain Python, no rclpy, no node code.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
