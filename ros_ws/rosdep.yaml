# rosdep keys of parabot's pip-only dependencies (rosdistro's rosdep/python.yaml has none for
# them; the ROS package `ruckig` of Jazzy is the C++ library 0.9, without the Python binding).
# Register with: echo "yaml file://$PWD/ros_ws/rosdep.yaml" \
#   | sudo tee /etc/ros/rosdep/sources.list.d/50-parabot.list && rosdep update
# Versions are pinned in requirements/python.txt.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-ruckig-pip:
  debian:
    pip:
      packages: [ruckig]
  ubuntu:
    pip:
      packages: [ruckig]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-imageio-ffmpeg-pip:
  debian:
    pip:
      packages: [imageio-ffmpeg]
  ubuntu:
    pip:
      packages: [imageio-ffmpeg]
python3-cvxpy-pip:
  debian:
    pip:
      packages: [cvxpy]
  ubuntu:
    pip:
      packages: [cvxpy]
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-ompl-pip:
  debian:
    pip:
      packages: [ompl]
  ubuntu:
    pip:
      packages: [ompl]
