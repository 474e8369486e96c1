"""Test a ros2_control controller against stick-slip.

Needs ros2_control, ros2_controllers and ros-controls' topic_based_hardware_interfaces:

    ros2 launch friction_osc_ros ros2_control.launch.py controller:=pid_controller

Starts sim_node (realtime; its joint_states and joint_commands remapped to /plant/..., so that
joint_state_broadcaster owns /joint_states and the params file's `friction_oscillator:` key
still applies), ros2_control_node with the URDF's JointStateTopicSystem and
config/ros2_control/controllers.yaml, robot_state_publisher, and the spawners of
joint_state_broadcaster and the chosen controller.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this)."""
    share = get_package_share_directory('friction_osc_ros')
    with open(os.path.join(share, 'urdf', 'friction_oscillator.urdf'), encoding='utf-8') as f:
        robot_description = f.read()
    controllers = os.path.join(share, 'config', 'ros2_control', 'controllers.yaml')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument('controller', default_value='effort_controller',
                              description='effort_controller or pid_controller'),
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'default.yaml'),
                              description='sim_node parameters'),
        DeclareLaunchArgument('record', default_value='false'),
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
    ])
