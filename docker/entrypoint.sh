#!/bin/bash
# Source ROS 2 Jazzy and the road2track workspace, then run the command.
set -e
source /opt/ros/jazzy/setup.bash
source /opt/road2track/ros2_ws/install/setup.bash
# The vehicle graph discovers only this machine (the nodes force this too).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec "$@"
