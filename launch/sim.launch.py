r"""The plant, optionally recording, optionally with demo_controller.

    ros2 launch friction_osc_ros sim.launch.py record:=true demo_controller:=true \
        params_file:=/path/to/params.yaml

With demo_controller the plant runs in lockstep waiting for each command (deterministic) and the
controller uses the plant's /clock. A params_file that does not exist ends the launch before
any process starts (launch_ros would only warn and drop it, and the plant would start with its
defaults).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _flag(context: LaunchContext, name: str) -> bool:
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ('true', 'false'):
        raise RuntimeError(f'sim.launch.py: {name}:={value!r} must be true or false')
    return value == 'true'


def _nodes(context: LaunchContext) -> list:
    """The plant (and the controller), once the arguments are checked."""
    params_file = LaunchConfiguration('params_file').perform(context)
    if not os.path.isfile(params_file):
        raise RuntimeError(f'sim.launch.py: params_file {params_file!r} is not a file')
    record, with_controller = _flag(context, 'record'), _flag(context, 'demo_controller')
    overrides = {'record': record}
    if with_controller:
        overrides.update(time_mode='lockstep', wait_for_command=True)
    nodes = [Node(package='friction_osc_ros', executable='sim_node', output='screen',
                  parameters=[params_file, overrides])]
    if with_controller:
        nodes.append(Node(package='friction_osc_ros', executable='demo_controller',
                          output='screen', parameters=[{'use_sim_time': True}]))
    return nodes


def generate_launch_description() -> LaunchDescription:
    """The launch description (`ros2 launch` calls this)."""
    share = get_package_share_directory('friction_osc_ros')
    return LaunchDescription([
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'default.yaml'),
                              description='sim_node parameters (config/*.yaml); must exist'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record an MCAP log (bags/friction_oscillator_*.mcap)'),
        DeclareLaunchArgument('demo_controller', default_value='false',
                              description='run demo_controller against a lockstep plant'),
        OpaqueFunction(function=_nodes),
    ])
