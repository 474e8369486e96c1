"""Test a ros2_control controller against stick-slip.

Needs ros2_control, the controllers of ros2_controllers it spawns and ros-controls' topic-based
hardware interface:

    ros2 launch friction_osc_ros ros2_control.launch.py controller:=pid_controller

Starts sim_node (realtime; its joint_states and joint_commands remapped to /plant/..., so that
joint_state_broadcaster owns /joint_states and the params file's `friction_oscillator:` key
still applies), ros2_control_node with the URDF's JointStateTopicSystem and
config/ros2_control/controllers.yaml, robot_state_publisher, and the spawners of
joint_state_broadcaster and the chosen controller. The packages are checked when the launch
runs (an OpaqueFunction, so `--show-args` works without them): without one, the launch ends
with one line naming the Debian packages to install, before any process starts (a launch that
fails later leaves the started plant running: ros2/launch #747).
"""
import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

#: The packages the launch needs, and the Debian packages that bring them.
REQUIRED = {'controller_manager': 'ros-jazzy-ros2-control',
            'robot_state_publisher': 'ros-jazzy-robot-state-publisher',
            'joint_state_topic_hardware_interface':
                'ros-jazzy-joint-state-topic-hardware-interface',
            'joint_state_broadcaster': 'ros-jazzy-joint-state-broadcaster',
            'effort_controllers': 'ros-jazzy-effort-controllers',
            'pid_controller': 'ros-jazzy-pid-controller'}


def _missing() -> list[str]:
    missing = []
    for package, debian in REQUIRED.items():
        try:
            get_package_share_directory(package)
        except PackageNotFoundError:
            missing.append(debian)
    return missing


def _nodes(context: LaunchContext) -> list:
    """The processes, once every package they need is there (else one line, none started)."""
    missing = _missing()
    if missing:
        raise RuntimeError('ros2_control.launch.py: install ' + ' '.join(missing)
                           + ' (apt install ...) and source the workspace again')
    share = get_package_share_directory('friction_osc_ros')
    with open(os.path.join(share, 'urdf', 'friction_oscillator.urdf'), encoding='utf-8') as f:
        robot_description = f.read()
    controllers = os.path.join(share, 'config', 'ros2_control', 'controllers.yaml')
    params_file = LaunchConfiguration('params_file')
    return [
        Node(package='friction_osc_ros', executable='sim_node',
             parameters=[params_file, {'record': LaunchConfiguration('record'),
                                       'joint_name': 'mass'}],
             remappings=[('joint_states', '/plant/joint_states'),
                         ('joint_commands', '/plant/joint_commands')],
             output='screen'),
        Node(package='controller_manager', executable='ros2_control_node',
             parameters=[{'robot_description': robot_description}, controllers],
             output='screen'),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             parameters=[{'robot_description': robot_description}]),
        Node(package='controller_manager', executable='spawner',
             arguments=['joint_state_broadcaster']),
        Node(package='controller_manager', executable='spawner',
             arguments=[LaunchConfiguration('controller')]),
    ]


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this); the packages are checked when it runs."""
    share = get_package_share_directory('friction_osc_ros')
    return LaunchDescription([
        DeclareLaunchArgument('controller', default_value='effort_controller',
                              description='effort_controller or pid_controller'),
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'default.yaml'),
                              description='sim_node parameters'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record an MCAP log (bags/friction_oscillator_*.mcap)'),
        OpaqueFunction(function=_nodes),
    ])
