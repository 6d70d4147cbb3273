# road2track on the vehicle PC: ROS 2 Jazzy (Ubuntu 24.04), dependencies from the packages'
# package.xml through rosdep, the pinned pip ones from requirements/vehicle-pc.txt, the suite
# built by colcon. Not built in CI: no Docker engine runs on the CI machines.
#
#   docker build -f docker/Dockerfile -t road2track .
#
# The vehicle graph (SocketCAN can0 lives in the host's network namespace, so --network host;
# --ipc host lets Fast DDS use shared memory with ROS processes on the host):
#
#   docker run --rm -it --network host --ipc host \
#       -v /data/plans:/data/plans:ro -v /data/recordings:/data/recordings \
#       -v /data/misc:/data/misc road2track \
#       ros2 launch road2track vehicle.launch.xml plan_file:=/data/plans/route.mcap \
#           participant:=P33 condition:=test-track session:=2 mapping:=mapping_vw_mqb.yaml \
#           recording:=/data/recordings/P33_track misc_dir:=/data/misc with_misc:=false
#   # the MISC logger's terminal UI in a terminal of its own (same container, a real tty):
#   docker exec -it <container> /entrypoint.sh ros2 run misc_logger_node misc_logger_node \
#       --ros-args -p session.participant_id:=P33 -p session.condition:=test-track \
#       -p session.session_number:=2 -p output.dir:=/data/misc
#
# The study report (reads the bags and the plan, writes report.html, its CSV and figures):
#
#   docker run --rm --user "$(id -u):$(id -g)" -v /data/study:/data/study:ro \
#       -v /data/plans:/data/plans:ro -v "$PWD/out":/data/out road2track \
#       ros2 run road2track road2track report /data/study --plan /data/plans/route.mcap \
#           -o /data/out/report.html
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# rosdep installs the pip-only keys (casadi-pip, python3-cantools-pip, ...) with pip: allow it
# next to Ubuntu's Python (PEP 668). Matplotlib needs a writable config dir for any --user.
ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1 PIP_NO_CACHE_DIR=1 \
    MPLCONFIGDIR=/tmp/matplotlib

# tools of the vehicle procedure (not package dependencies): candump, ip link, a terminal
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip can-utils iproute2 tmux \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/road2track
# every dependency the packages declare (apt keys and rosdep's pip keys)
COPY src/ src/
RUN apt-get update && rosdep update --rosdistro jazzy \
    && rosdep install --from-paths src --ignore-src --rosdistro jazzy -y \
    && rm -rf /var/lib/apt/lists/*
# the pip dependencies at the versions the suite is tested with, and those without a rosdep
# key (python-can-remote, opendbc, statsmodels, pingouin); numpy etc. stay Ubuntu's
COPY requirements/vehicle-pc.txt requirements/vehicle-pc.txt
RUN pip3 install -r requirements/vehicle-pc.txt

RUN mkdir -p ros2_ws && ln -sfn ../src ros2_ws/src \
    && source /opt/ros/jazzy/setup.bash \
    && cd ros2_ws && colcon build --merge-install --event-handlers console_direct+ \
    && rm -rf build log

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
