# rosdep rules for the workspace's PyPI dependencies that rosdistro's rosdep/python.yaml
# does not define (checked against it; python3-rosbags-pip is defined there too, by
# ros/rosdistro#37795, and is repeated here so that this file stands on its own).
# Register it once, then `rosdep install` resolves every key of the package.xml files:
#   echo "yaml file://$PWD/ros2_ws/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-fastslam.list
#   rosdep update && rosdep install --from-paths ros2_ws/src --ignore-src -y
# The versions the project is tested with are pinned in requirements/constraints.txt.
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
