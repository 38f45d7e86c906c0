# uav-formation on the real ROS 2 Jazzy distribution: system rclpy, the ros2 CLI and SROS2.
# Build from the repository root:  docker build -f docker/Dockerfile -t uav-formation .
# The project is installed without its `ros` extra, so none of the PyPI ROS wheels are
# pulled: rclpy, rmw_fastrtps_cpp (with DDS-Security) and the messages come from apt.
#
# The base is pinned by digest (the ros:jazzy-ros-base-noble of 2026-09). Move it on
# deliberately: `docker buildx imagetools inspect ros:jazzy-ros-base-noble` gives the
# current digest; pass it with --build-arg ROS_IMAGE=ros:jazzy-ros-base-noble@sha256:...
ARG ROS_IMAGE=ros:jazzy-ros-base-noble@sha256:31daab66eef9139933379fb67159449944f4e2dcf2e22c2d12cc715f29873e0f
FROM ${ROS_IMAGE}

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# The ROS apt repository keeps only the newest build of each package (an older pin stops
# resolving at its next sync), so these are not pinned by version: the build writes what
# it installed to /opt/uav-formation/apt-packages.lock, and a rebuild can be compared to it.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv \
        ros-jazzy-domain-coordinator \
        ros-jazzy-diagnostic-msgs \
        ros-jazzy-rosbag2-storage-mcap \
        ros-jazzy-sros2 \
        ros-jazzy-tf2-msgs \
        ros-jazzy-visualization-msgs \
        iproute2 \
    && rm -rf /var/lib/apt/lists/* \
    && mkdir -p /opt/uav-formation \
    && dpkg-query -W -f='${binary:Package}=${Version}\n' | sort > /opt/uav-formation/apt-packages.lock

# What /opt/ros/jazzy/setup.bash sets, as image environment: `docker compose exec` and
# `docker run --entrypoint` skip /ros_entrypoint.sh, and `ros2` and rclpy must still be found.
ENV ROS_DISTRO=jazzy \
    ROS_VERSION=2 \
    ROS_PYTHON_VERSION=3 \
    AMENT_PREFIX_PATH=/opt/ros/jazzy \
    CMAKE_PREFIX_PATH=/opt/ros/jazzy \
    LD_LIBRARY_PATH=/opt/ros/jazzy/lib/x86_64-linux-gnu:/opt/ros/jazzy/lib \
    PYTHONPATH=/opt/ros/jazzy/lib/python3.12/site-packages \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp

WORKDIR /opt/uav-formation
COPY pyproject.toml constraints.txt README.md ./
COPY src ./src
COPY config ./config

# A venv that also sees the system site-packages (rclpy and the messages, on the PYTHONPATH
# above); the pins are the project's constraints.txt.
RUN python3 -m venv --system-site-packages /opt/venv \
    && /opt/venv/bin/pip install "pip==26.3" \
    && /opt/venv/bin/pip install -c constraints.txt .

ENV PATH=/opt/venv/bin:/opt/ros/jazzy/bin:$PATH

# /ros_entrypoint.sh (from the base image) sources /opt/ros/jazzy/setup.bash as well.
CMD ["uav-formation", "--help"]
