"""Test a ros2_control controller against stick-slip (needs ros2_control, ros2_controllers and
ros-controls' topic_based_hardware_interfaces).

    ros2 launch friction_osc_ros ros2_control.launch.py controller:=pid_controller

Starts sim_node in the namespace /plant (realtime), ros2_control_node with the URDF's
JointStateTopicSystem and config/ros2_control/controllers.yaml, robot_state_publisher, and the
spawners of joint_state_broadcaster and the chosen controller.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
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
        Node(package='friction_osc_ros', executable='sim_node', namespace='plant',
             parameters=[params_file, {'record': LaunchConfiguration('record'),
                                       'joint_name': 'mass'}],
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
