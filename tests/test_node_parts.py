"""sim_node's parts unit-tested without DDS: the command intake, the outputs, the health.

A stand-in node records what the parts create; the messages are rclpy's own objects and bytes.
"""
import math
import struct
from types import SimpleNamespace

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from friction_osc_ros.ros import messages, parameters
from friction_osc_ros.ros.commands import CommandIntake
from friction_osc_ros.ros.health import Health
from friction_osc_ros.ros.outputs import PlantOutputs
from friction_osc_ros.wire import cdr, topics


class _Publisher:
    def __init__(self, name: str) -> None:
        self.topic_name = name
        self.sent: list[bytes] = []
        self.handle = SimpleNamespace(publish_raw=self.sent.append)

    def publish(self, msg: object) -> None:
        self.sent.append(serialize_message(msg))


class _Node:
    """What the parts ask of a node: publishers, subscriptions, names, a context."""

    def __init__(self) -> None:
        self.publishers: dict[str, _Publisher] = {}
        self.callbacks: dict[str, object] = {}
        self.context = None

    def create_publisher(self, cls: type, name: str, qos: object) -> _Publisher:
        self.publishers[name] = _Publisher('/' + name.lstrip('/'))
        return self.publishers[name]

    def create_subscription(self, cls: type, name: str, callback: object, qos: object,
                            **options: object) -> object:
        self.callbacks[name] = callback
        return SimpleNamespace(topic_name='/' + name)

    def resolve_topic_name(self, name: str) -> str:
        return '/' + name.lstrip('/')


class _Recorder:
    def __init__(self) -> None:
        self.written: list[tuple[str, object, int]] = []
        self.error, self.dropped = None, 0

    def add_topic(self, *args: object) -> None:
        pass

    def write(self, topic: str, msg: object, ns: int) -> None:
        self.written.append((topic, msg, ns))


class _Logger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)

    error = warning


def _settings(**changes: object) -> parameters.Settings:
    return parameters.settings(dict(parameters.defaults(), **changes))


def _intake(context: object = None,
            **changes: object) -> tuple[CommandIntake, _Recorder, Health, list[float]]:
    node, recorder, clock = _Node(), _Recorder(), [0.0]
    node.context = context
    settings = _settings(time_mode='lockstep', **changes)
    active = topics.active(lockstep=True, actuator=False, bristles=False)
    outputs = PlantOutputs(node, active, settings.joint_name, recorder)  # type: ignore[arg-type]
    health = Health(_Logger(), '/friction_oscillator', lambda: 1)
    intake = CommandIntake(node, lambda: settings, outputs, health,  # type: ignore[arg-type]
                           stamp=lambda: round(clock[0] * 1e9), now=lambda: clock[0],
                           lockstep=True)
    return intake, recorder, health, clock


def test_every_command_is_recorded_and_validated_against_its_limit():
    intake, recorder, health, _ = _intake(max_force=2.0, max_base_velocity=1.0,
                                          command_timeout=0.0)
    for value in (0.5, math.nan, math.inf, 3.0):
        intake.on_base_velocity(Float64(data=value))
        intake.on_force_cdr(cdr.float64(value + 1.0))
    assert intake.now() == (0.5, 1.5)  # the accepted ones
    assert health.stats['rejected_commands'] == 6
    assert [t for t, _, _ in recorder.written].count('/base_velocity') == 4
    assert [t for t, _, _ in recorder.written].count('/force_command') == 4


def test_a_force_falls_back_to_zero_after_the_command_timeout():
    intake, _, _, clock = _intake(command_timeout=0.5)
    intake.on_force_cdr(cdr.float64(1.25))
    clock[0] = 0.5
    assert intake.now()[1] == 1.25
    clock[0] = 0.5001
    assert intake.now()[1] == 0.0


def test_force_bytes_of_either_byte_order_apply_and_the_log_holds_little_endian():
    intake, recorder, health, _ = _intake(command_timeout=0.0)
    intake.on_force_cdr(b'\x00\x00\x00\x00' + struct.pack('>d', -0.75))
    assert intake.now()[1] == -0.75
    assert recorder.written[-1][1] == cdr.float64(-0.75)
    intake.on_force_cdr(b'\x00\x01\x00')  # no Float64: rejected, not recorded
    assert health.stats['rejected_commands'] == 1 and len(recorder.written) == 1
    assert intake.now()[1] == -0.75  # the force is kept


def test_joint_commands_take_the_effort_of_our_joint_only():
    intake, recorder, health, _ = _intake(command_timeout=0.0)
    intake.on_joint_commands(JointState(name=['other'], effort=[9.0]))
    assert health.stats['ignored_joint_commands'] == 1 and intake.now()[1] == 0.0
    intake.on_joint_commands(JointState(name=['other', 'mass'], effort=[9.0, 0.25]))
    assert intake.now()[1] == 0.25
    intake.on_joint_commands(JointState(name=['mass'], position=[1.0], effort=[0.5]))
    assert health.stats['rejected_commands'] == 1 and intake.now()[1] == 0.25
    assert len(recorder.written) == 3  # every one recorded as received


@pytest.fixture
def rcl_context():
    """An rclpy context (the waiter's guard condition needs one; no node, no discovery)."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


def test_with_wait_for_command_each_command_answers_one_state_in_order(rcl_context):
    intake, _, _, _ = _intake(wait_for_command=True, max_force=1.0, command_timeout=0.0,
                              context=rcl_context)
    intake.on_force_cdr(cdr.float64(0.5))
    intake.on_force_cdr(cdr.float64(5.0))  # rejected: answers, keeps the force
    intake.on_force_cdr(b'\x00')  # undecodable: answers too
    assert [intake.now()[1] for _ in range(4)] == [0.5, 0.5, 0.5, 0.5]
    assert not intake.answers.pending()


def test_a_belt_speed_change_and_a_reset():
    intake, _, _, _ = _intake(base_velocity=0.25)
    assert intake.belt_speed == 0.25
    intake.on_base_velocity(Float64(data=-0.5))
    assert intake.belt_speed == -0.5
    intake.command_belt(0.75)  # a parameter change
    assert intake.now()[0] == 0.75
    intake.reset()
    assert intake.now() == (0.25, 0.0)


def test_the_outputs_publish_the_active_topics_and_record_once():
    node, recorder = _Node(), _Recorder()
    active = topics.active(lockstep=False, actuator=False, bristles=False)
    outputs = PlantOutputs(node, active, 'mass', recorder)  # type: ignore[arg-type]
    assert '/clock' not in node.publishers and 'actuator/force' not in node.publishers
    assert set(node.publishers) == {t.name for t in active
                                    if t.direction is topics.Direction.OUT}
    engine = SimpleNamespace(t=1.0, x=0.1, v=-0.2, friction=0.8, stick=False, bristle=None)
    outputs.state(7, engine, [], (0.125, -0.25), 0.5)  # type: ignore[arg-type]
    assert node.publishers['joint_states'].sent == [cdr.joint_state(7, 'mass', 0.125, -0.25,
                                                                    0.8)]
    assert cdr.parse_wrench_force_x(node.publishers['base_velocity/state'].sent[0]) == (7, 0.5)
    # the inputs a controller reads with the state come before it, with its stamp
    assert [t for t, _, _ in recorder.written] == ['/base_velocity/state',
                                                   '/ground_truth/joint_states', '/joint_states',
                                                   '/friction', '/stick']
    outputs.state(8, engine, [], None, 0.5, record=False)  # a heartbeat: not logged
    assert len(recorder.written) == 5


@pytest.mark.parametrize(('halted', 'overruns', 'level'), [
    ('the engine failed', 0, messages.ERROR), (None, 3, messages.WARN), (None, 0, messages.OK)])
def test_the_health_level_follows_the_last_seconds(halted, overruns, level):
    health = Health(_Logger(), '/plant', lambda: 1)
    health.overruns.add(overruns)
    outputs = SimpleNamespace(recorder=None, has=lambda topic: False)
    got, text = health.status(halted, False, outputs)  # type: ignore[arg-type]
    assert got == level and (halted is None or halted in text)


def test_warnings_are_throttled_per_key():
    logger = _Logger()
    health = Health(logger, '/plant', lambda: 1)
    for _ in range(3):
        health.warn('a', 'first')
        health.warn('b', 'second')
    assert logger.lines == ['first', 'second']



def test_diagnostics_come_in_stages_and_go_out_after_the_last():
    """A realtime loop runs one stage a tick (together they would overrun a 1 ms period): the
    message is published once, after the last stage, with the values of the first's instant."""
    from diagnostic_msgs.msg import DiagnosticArray

    from friction_osc_ros.analysis.cycles import CycleTracker
    from friction_osc_ros.ros.pacing import LatenessLog
    health = Health(_Logger(), '/plant', lambda: 1)
    health.lateness = LatenessLog(5000)
    for k in range(1000):
        health.lateness.add(k * 1e-6)
    published = []
    outputs = SimpleNamespace(recorder=None, has=lambda topic: False,
                              publish=lambda topic, msg, ns: published.append((topic, msg)))
    engine = SimpleNamespace(t=1.5, x=0.25, v=-0.5)
    tracker = CycleTracker(parameters.physics(parameters.defaults()))
    stages = health.diagnostics(outputs, engine, tracker, 7, None, False)  # type: ignore
    next(stages)
    engine.t, engine.x = 9.0, 9.0  # the loop steps on between two stages
    ran = 1 + sum(1 for _ in stages)
    assert ran >= 3 and len(published) == 1
    topic, msg = published[0]
    assert topic is topics.DIAGNOSTICS and isinstance(msg, DiagnosticArray)
    loop = {v.key: v.value for v in msg.status[0].values}
    assert float(loop['sim_time_s']) == 1.5  # the first stage's instant
    assert float(loop['lateness_max_ms']) == pytest.approx(0.999)
