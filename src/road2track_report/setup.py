"""ament_python package road2track_report (layout as ros2/demos demo_nodes_py)."""

from setuptools import find_packages, setup

package_name = 'road2track_report'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='road2track developers',
    maintainer_email='dev@road2track.org',
    description="The study report: the paper's results from the suite's MCAP recordings (HTML + CSV), and a study generator with known effects. Plain Python, no rclpy.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
