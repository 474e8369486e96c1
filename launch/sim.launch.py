r"""The plant, optionally recording, optionally with demo_controller.

    ros2 launch friction_osc_ros sim.launch.py record:=true demo_controller:=true \
        params_file:=/path/to/params.yaml

With demo_controller the plant runs in lockstep waiting for each command (deterministic) and the
controller uses the plant's /clock.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this)."""
    share = get_package_share_directory('friction_osc_ros')
    params_file = LaunchConfiguration('params_file')
    record = LaunchConfiguration('record')
    with_controller = LaunchConfiguration('demo_controller')
    return LaunchDescription([
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'default.yaml'),
                              description='sim_node parameters (config/*.yaml)'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record an MCAP log (bags/friction_oscillator_*.mcap)'),
        DeclareLaunchArgument('demo_controller', default_value='false',
                              description='run demo_controller against a lockstep plant'),
        Node(package='friction_osc_ros', executable='sim_node', output='screen',
             parameters=[params_file, {'record': record}],
             condition=UnlessCondition(with_controller)),
        Node(package='friction_osc_ros', executable='sim_node', output='screen',
             parameters=[params_file, {'record': record, 'time_mode': 'lockstep',
                                       'wait_for_command': True}],
             condition=IfCondition(with_controller)),
        Node(package='friction_osc_ros', executable='demo_controller', output='screen',
             parameters=[{'use_sim_time': True}], condition=IfCondition(with_controller)),
    ])
