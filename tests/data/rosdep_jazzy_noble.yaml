# Extract of rosdep's database (github.com/ros/rosdistro at the commit below) for the keys of
# package.xml: tools/rosdep_extract.py writes it from a rosdistro checkout.
distro: jazzy
keys:
  ament_flake8:
    jazzy_package: true
  ament_index_python:
    jazzy_package: true
  builtin_interfaces:
    jazzy_package: true
  diagnostic_msgs:
    jazzy_package: true
  geometry_msgs:
    jazzy_package: true
  launch:
    jazzy_package: true
  launch_ros:
    jazzy_package: true
  mcap-ros2-support:
    file: rosdep/python.yaml
    noble:
      pip:
        packages:
        - mcap-ros2-support
  python3-hypothesis:
    file: rosdep/python.yaml
    noble:
    - python3-hypothesis
  python3-matplotlib:
    file: rosdep/python.yaml
    noble:
    - python3-matplotlib
  python3-numpy:
    file: rosdep/python.yaml
    noble:
    - python3-numpy
  python3-pytest:
    file: rosdep/python.yaml
    noble:
    - python3-pytest
  python3-rosbags-pip:
    file: rosdep/python.yaml
    noble:
      pip:
        packages:
        - rosbags
  python3-scipy:
    file: rosdep/python.yaml
    noble:
    - python3-scipy
  python3-tqdm:
    file: rosdep/python.yaml
    noble:
    - python3-tqdm
  python3-yaml:
    file: rosdep/python.yaml
    noble:
    - python3-yaml
  rcl_interfaces:
    jazzy_package: true
  rclpy:
    jazzy_package: true
  rosgraph_msgs:
    jazzy_package: true
  sensor_msgs:
    jazzy_package: true
  std_msgs:
    jazzy_package: true
  std_srvs:
    jazzy_package: true
  urdfdom_py:
    jazzy_package: true
platform: ubuntu noble
rosdistro_commit: 8468e88ccd523427f9131e39d2af0938f1c298b2
