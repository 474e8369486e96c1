"""A controller-test scenario with a controller of your choice (what friction_osc_test runs).

    ros2 launch friction_osc_ros scenario.launch.py scenario:=$SCENARIOS/belt_speed_steps.yaml
        controller_package:=friction_osc_ros controller_executable:=demo_controller

($SCENARIOS: $(ros2 pkg prefix friction_osc_ros)/share/friction_osc_ros/config/scenarios; one
command line.) The plant plays the scenario (lockstep, one force_command per controller period),
records to `log`, and exits at its end; `friction_osc_test` gives the verdicts (and isolates the
ROS domain).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this)."""
    return LaunchDescription([
        DeclareLaunchArgument('scenario', description='scenario YAML file'),
        DeclareLaunchArgument('log', default_value='', description="MCAP log ('' = bags/...)"),
        DeclareLaunchArgument('controller_package', default_value='friction_osc_ros'),
        DeclareLaunchArgument('controller_executable', default_value='demo_controller'),
        Node(package='friction_osc_ros', executable='sim_node', output='screen',
             parameters=[{'scenario': LaunchConfiguration('scenario'), 'record': True,
                          'record_path': LaunchConfiguration('log'),
                          'clock_check_timeout': 0.0}]),
        Node(package=LaunchConfiguration('controller_package'),
             executable=LaunchConfiguration('controller_executable'), output='screen',
             parameters=[{'use_sim_time': True}]),
    ])
