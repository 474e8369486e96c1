"""A controller-test scenario with a controller of your choice (what friction_osc_test runs).

    ros2 launch friction_osc_ros scenario.launch.py scenario:=$SCENARIOS/belt_speed_steps.yaml
        controller_package:=friction_osc_ros controller_executable:=demo_controller

($SCENARIOS: $(ros2 pkg prefix friction_osc_ros)/share/friction_osc_ros/config/scenarios; one
command line.) The plant plays the scenario (lockstep, one force_command per controller period),
records to `log`, and exits at its end; the launch then ends: 0 when the plant exited 0, and a
failure (`ros2 launch` exits 1, the only other code launch gives) naming the plant's code
otherwise. `friction_osc_test` gives the verdicts (and isolates the ROS domain).
"""
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.events.process import ProcessExited
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _end_with_the_plant(event: ProcessExited, context: LaunchContext) -> list:
    """Stop the launch (the controller too) when the plant exits; fail unless it exited 0."""
    if event.returncode != 0:
        raise RuntimeError(f'scenario.launch.py: sim_node exited with code {event.returncode}')
    return [EmitEvent(event=Shutdown(reason='the scenario is over'))]


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this)."""
    plant = Node(package='friction_osc_ros', executable='sim_node', output='screen',
                 parameters=[{'scenario': LaunchConfiguration('scenario'), 'record': True,
                              'record_path': LaunchConfiguration('log'),
                              'clock_check_timeout': 0.0}])
    return LaunchDescription([
        DeclareLaunchArgument('scenario', description='scenario YAML file'),
        DeclareLaunchArgument('log', default_value='', description="MCAP log ('' = bags/...)"),
        DeclareLaunchArgument('controller_package', default_value='friction_osc_ros',
                              description='package of the controller executable'),
        DeclareLaunchArgument('controller_executable', default_value='demo_controller',
                              description='the controller under test (started with '
                                          'use_sim_time)'),
        plant,
        Node(package=LaunchConfiguration('controller_package'),
             executable=LaunchConfiguration('controller_executable'), output='screen',
             parameters=[{'use_sim_time': True}]),
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=_end_with_the_plant)),
    ])
