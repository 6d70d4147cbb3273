# road2track on the vehicle PC: ROS 2 Jazzy (Ubuntu 24.04) with the suite built by colcon.
#
#   docker build -f docker/Dockerfile -t road2track .
#   docker run --rm -it --network host --cap-add NET_ADMIN road2track \
#       ros2 run can_bridge_node can_bridge_node --ros-args --params-file /params/bridge.yaml
#
# --network host gives the container the vehicle's can0 (SocketCAN lives in the network
# namespace). Not built in CI: no Docker engine runs on the CI machines.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1 PIP_NO_CACHE_DIR=1

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-scipy python3-yaml python3-matplotlib \
        python3-pandas ros-jazzy-diagnostic-msgs ros-jazzy-nav-msgs ros-jazzy-std-srvs \
        can-utils iproute2 tmux \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/road2track
COPY requirements/vehicle-pc.txt requirements/vehicle-pc.txt
RUN pip3 install -r requirements/vehicle-pc.txt

COPY src/ src/
RUN mkdir -p ros2_ws && ln -sfn ../src ros2_ws/src \
    && source /opt/ros/jazzy/setup.bash \
    && cd ros2_ws && colcon build --merge-install --event-handlers console_direct+ \
    && rm -rf build log

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
