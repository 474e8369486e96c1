"""Driving the plant the way ros2_control's JointStateTopicSystem does, and the shipped files."""
import math
import os
import py_compile
import xml.etree.ElementTree as ET

from conftest import REPO
import pytest
from rosprobe import answer_each_state, Plant
from sensor_msgs.msg import JointState

from friction_osc_ros.logs import load_log

pytestmark = pytest.mark.ros

URDF = os.path.join(REPO, 'urdf', 'friction_oscillator.urdf')
CONTROLLERS = os.path.join(REPO, 'config', 'ros2_control', 'controllers.yaml')


def interface_publisher(probe):
    """Like JointStateTopicSystem::write: reliable QoS depth 1, names of all joints, effort."""
    from rclpy.qos import QoSProfile
    return probe.create_publisher(JointState, 'joint_commands', QoSProfile(depth=1))


def command(probe, effort, names=('mass',), position=(), velocity=()):
    msg = JointState(name=list(names), effort=list(effort), position=list(position),
                     velocity=list(velocity))
    msg.header.stamp = probe.get_clock().now().to_msg()
    return msg


def test_effort_commands_drive_the_plant_in_realtime(launch, probe):
    node = launch(base_velocity=0.0, command_timeout=0.0, rate=500.0)
    plant = Plant(probe)
    plant.wait_ready()
    publisher = interface_publisher(probe)
    assert plant.wait(lambda: publisher.get_subscription_count() > 0, 20.0)
    # As the controller manager's write() at update_rate 500 Hz: one command per cycle.
    import time
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        publisher.publish(command(probe, [0.5]))
        probe.spin(0.002)
    assert plant.wait(lambda: abs(plant.states[-1].effort[0] + 0.5) < 1e-9, 5.0)
    assert plant.diagnostic('friction_oscillator: loop', 'rejected_commands') in (None, '0')
    # Other joints only: ignored and counted. Position commands: rejected, with the reason.
    publisher.publish(command(probe, [9.0], names=('other_joint',)))
    publisher.publish(command(probe, [0.7], position=[1.0]))
    loop = 'friction_oscillator: loop'
    assert plant.wait(lambda: plant.diagnostic(loop, 'ignored_joint_commands') == '1'
                      and plant.diagnostic(loop, 'rejected_commands') == '1', 10.0)
    assert abs(plant.states[-1].effort[0] + 0.5) < 1e-9  # the force is unchanged
    node.stop()
    assert 'force-controlled' in node.output()


def test_joint_commands_and_force_command_give_identical_lockstep_logs(launch, probe,
                                                                         tmp_path):
    def run(name, answer_with_joint_commands):
        path = tmp_path / f'{name}.mcap'
        node = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=10.0,
                      record=True, record_path=str(path))
        plant = Plant(probe)
        extra = {}
        if answer_with_joint_commands:
            extra = {'publisher': interface_publisher(probe),
                     'wrap': lambda force: command(probe, [force])}
        done, sub = answer_each_state(plant, lambda k: 0.4 * math.sin(0.02 * k), **extra)
        assert plant.wait(lambda: len(done) >= 600, 120.0)
        probe.destroy_subscription(sub)
        assert node.stop() == 0, node.output()
        log = load_log(str(path))
        return list(zip(log.t, log.x, log.v, strict=True))[:550]

    assert run('force', False) == run('joint', True)


def test_the_urdf_names_the_plant_joint_and_the_topic_interface():
    urdf_parser = pytest.importorskip('urdf_parser_py.urdf', reason='urdf_parser_py')
    with open(URDF, encoding='utf-8') as f:
        text = f.read()
    robot = urdf_parser.URDF.from_xml_string(text)
    joint = next(j for j in robot.joints if j.name == 'mass')
    assert joint.type == 'prismatic' and list(joint.axis) == [1.0, 0.0, 0.0]
    control = ET.fromstring(text).find('ros2_control')
    assert control.find('hardware/plugin').text == \
        'joint_state_topic_hardware_interface/JointStateTopicSystem'
    params = {p.get('name'): p.text for p in control.findall('hardware/param')}
    assert params['joint_commands_topic'] == '/plant/joint_commands'
    assert params['joint_states_topic'] == '/plant/joint_states'
    j = control.find('joint')
    assert j.get('name') == 'mass'
    assert [c.get('name') for c in j.findall('command_interface')] == ['effort']
    # read() sets <joint>/effort from every JointState with an effort (ours: the friction)
    assert [s.get('name') for s in j.findall('state_interface')] == ['position', 'velocity',
                                                                      'effort']


def test_the_controllers_yaml_loads_as_ros_parameters():
    from rclpy.parameter import Parameter, parameter_dict_from_yaml_file

    def load(node):
        return {name: Parameter.from_parameter_msg(msg).value for name, msg in
                parameter_dict_from_yaml_file(CONTROLLERS, target_nodes=[node]).items()}

    manager = load('controller_manager')
    assert manager['joint_state_broadcaster.type'] == \
        'joint_state_broadcaster/JointStateBroadcaster'
    assert manager['effort_controller.type'] == 'effort_controllers/JointGroupEffortController'
    assert manager['update_rate'] == 500
    pid = load('pid_controller')
    assert list(pid['dof_names']) == ['mass'] and pid['command_interface'] == 'effort'
    assert pid['gains.mass.p'] == 3.0
    assert list(load('effort_controller')['joints']) == ['mass']


@pytest.mark.parametrize('name', sorted(n for n in os.listdir(os.path.join(REPO, 'launch'))
                                         if n.endswith('.launch.py')))
def test_launch_files_load(name, tmp_path):
    path = os.path.join(REPO, 'launch', name)
    py_compile.compile(path, cfile=str(tmp_path / 'launch.pyc'), doraise=True)
    # (`launch` alone would find this repository's launch/ folder as a namespace package)
    pytest.importorskip('launch.launch_description_sources',
                        reason='ROS 2 launch is not installed (no ros2 launch here)')
    pytest.importorskip('launch_ros', reason='launch_ros is not installed')
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    description = PythonLaunchDescriptionSource(path).get_launch_description(None)
    assert description.entities


@pytest.mark.parametrize('name', sorted(n for n in os.listdir(os.path.join(REPO, 'launch'))
                                         if n.endswith('.launch.py')))
def test_every_launch_argument_has_a_description(name):
    """(read with ast: `launch` itself is not installed here)"""
    import ast
    path = os.path.join(REPO, 'launch', name)
    tree = ast.parse(open(path).read(), path)
    declared = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, 'id', '') == 'DeclareLaunchArgument']
    assert declared
    for call in declared:
        keywords = {k.arg: k.value for k in call.keywords}
        text = keywords.get('description')
        assert text is not None, f'{name}: {ast.unparse(call.args[0])} has no description'
