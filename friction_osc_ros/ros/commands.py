"""The plant's command topics: base_velocity, force_command and joint_commands.

Each message is recorded as received and goes through one validation (finite, within its
limit); an accepted force is held (and falls back to 0 after `command_timeout` of simulated
time), or, in wait_for_command lockstep, answers one state. The belt speed in effect has one
owner, this intake: the `base_velocity` parameter sets it at start and reset and a live change
of the parameter commands it as a message would; the plant publishes it every step
(`base_velocity/state`).
"""
import math
import threading
from typing import Any, Callable, NamedTuple, Optional, Union

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64

from ..wire import cdr
from ..wire.topics import BASE_VELOCITY, FORCE_COMMAND, JOINT_COMMANDS, Topic
from . import messages
from .health import Health
from .outputs import PlantOutputs, qos_of
from .pacing import CommandQueue
from .parameters import Settings
from .waitset import LoopThreadGroup, SubscriptionWaiter, WaitingCommandQueue


class Rejected(NamedTuple):
    """A command that carried no usable force: why (one line) and what kind of fault."""

    reason: str
    kind: str  # 'non-finite', 'out of range', 'undecodable', 'malformed'


#: What answers a state in wait_for_command: an accepted force [N], or a rejected command.
Answer = Union[float, Rejected]


class CommandIntake:
    """The subscriptions, their one validation and recording path, the commands in effect.

    Parameters
    ----------
    node : Node
        Where the subscriptions are created.
    settings : callable
        The settings in effect (limits, joint name, wait_for_command, command_timeout).
    outputs : PlantOutputs
        Records what is received, stamped with `stamp()`.
    health : Health
        Counts and throttles the warnings of rejected and lost commands.
    stamp, now : callable
        The stamp [ns] of the plant's current state, and its simulated time [s].
    lockstep : bool
        Lockstep without wait_for_command takes commands by executor callbacks; otherwise the
        loop thread takes them itself (`waiter`: no executor pass per command).
    """

    def __init__(self, node: Node, settings: Callable[[], Settings], outputs: PlantOutputs,
                 health: Health, stamp: Callable[[], int], now: Callable[[], float],
                 lockstep: bool) -> None:
        self._settings, self._outputs, self._health = settings, outputs, health
        self._stamp, self._now = stamp, now
        s = settings()
        self._lock = threading.Lock()
        self._belt = s.base_velocity
        self._force, self._force_time = 0.0, 0.0
        lost = SubscriptionEventCallbacks(message_lost=self._on_message_lost)
        self._sub_base = node.create_subscription(
            Float64, BASE_VELOCITY.name, self.on_base_velocity, qos_of(BASE_VELOCITY),
            event_callbacks=lost)
        # The loop thread takes the controller's commands itself (waitset.py) when it waits on
        # them (wait_for_command) or polls them every tick (realtime). Such subscriptions have
        # no QoS event handlers (with Fast DDS they wake the executor on every message).
        loop_takes = s.wait_for_command or not lockstep
        #: The loop's waiter on the command subscriptions (None: executor callbacks).
        self.waiter = SubscriptionWaiter(node.context) if loop_takes else None
        group = LoopThreadGroup() if loop_takes else None
        events = SubscriptionEventCallbacks(use_default_callbacks=False) if loop_takes else lost
        # force_command arrives as its CDR bytes (raw): decoded once here and recorded as
        # received, with no message object and no second serialisation in the writer.
        self._sub_force = node.create_subscription(
            Float64, FORCE_COMMAND.name, self.on_force_cdr, qos_of(FORCE_COMMAND),
            event_callbacks=events, callback_group=group, raw=True)
        # ros2_control's topic-based hardware interface commands the joint's effort as a
        # JointState: the same command path as force_command.
        self._sub_joints = node.create_subscription(
            messages.JointState, JOINT_COMMANDS.name, self.on_joint_commands,
            qos_of(JOINT_COMMANDS), event_callbacks=events, callback_group=group)
        #: wait_for_command: the answers to the states, in order.
        self.answers: CommandQueue[Answer] = CommandQueue()
        if self.waiter is not None:
            self.waiter.add(self._sub_force)
            self.waiter.add(self._sub_joints)
            if s.wait_for_command:
                self.answers = WaitingCommandQueue(self.waiter)

    # ----------------------------------------------------------------- the loop's side
    def now(self) -> tuple[float, float]:
        """(belt speed [m/s], force [N]) for the step that starts now; takes one answer."""
        s = self._settings()
        answer = self.answers.pop() if s.wait_for_command else None
        with self._lock:
            if isinstance(answer, float):  # (a rejected one keeps the force)
                self._force, self._force_time = answer, self._now()
            force = self._force
            if s.command_timeout > 0 and self._now() - self._force_time > s.command_timeout:
                force = 0.0
            return self._belt, force

    @property
    def belt_speed(self) -> float:
        """The belt speed in effect [m/s]."""
        return self._belt

    def command_belt(self, value: float) -> None:
        """Set the belt speed (a validated parameter change)."""
        with self._lock:
            self._belt = float(value)

    def reset(self) -> None:
        """The commands of the initial state: the parameter's belt speed, no force."""
        self.answers.clear()
        with self._lock:
            self._belt, self._force, self._force_time = (self._settings().base_velocity,
                                                         0.0, 0.0)

    def matched_publishers(self) -> int:
        """Publishers matched (at the DDS level) to force_command and joint_commands.

        The graph may show a publisher before its match with our subscription completes: a
        message sent in between is lost; the match is what a first answer needs.
        """
        return self._sub_force.get_publisher_count() + self._sub_joints.get_publisher_count()

    def subscription_name(self, topic: Topic) -> str:
        """The resolved name of a command subscription."""
        return self._outputs.names[topic]

    # ----------------------------------------------------------------- the messages
    def on_base_velocity(self, msg: Float64) -> None:
        """A belt speed command [m/s]."""
        self._outputs.record(BASE_VELOCITY, msg, self._stamp())
        value = msg.data
        if self._check(BASE_VELOCITY, value, self._settings().max_base_velocity) is None:
            self.command_belt(value)

    def on_force(self, msg: Float64) -> None:
        """A force_command message object (from Foxglove): the path of the subscription's bytes."""
        self.on_force_cdr(cdr.float64(msg.data))

    def on_force_cdr(self, data: bytes) -> None:
        """force_command as its CDR bytes (the subscription is raw).

        Plain CDR of either byte order is decoded here; little endian (what Fast DDS sends) is
        recorded as received, anything else re-encoded, so that the log holds one layout.
        Bytes that are no std_msgs/Float64 (a raw publisher can send any) are rejected, not
        recorded; they still answer a waiting state.
        """
        value = cdr.float64_value(data)
        if value is None:
            try:  # another encapsulation rclpy may know
                value = deserialize_message(data, Float64).data
            except Exception as error:  # rclpy raises its RMWError
                self._reject(FORCE_COMMAND, Rejected(
                    f'a force_command of {len(data)} bytes that is not a std_msgs/Float64 '
                    f'({error})', 'undecodable'))
                return
        if not cdr.is_little_endian(data):
            data = cdr.float64(value)
        self._outputs.record(FORCE_COMMAND, data, self._stamp())
        self._force_command(FORCE_COMMAND, value)

    def on_joint_commands(self, msg: Any) -> None:
        """A JointState command: the effort of our joint is the force [N].

        Messages for other joints only are ignored (and counted); position or velocity commands
        for our joint are rejected: the plant is force-controlled.
        """
        self._outputs.record(JOINT_COMMANDS, msg, self._stamp())
        name = self._settings().joint_name
        if name not in msg.name:
            self._health.stats['ignored_joint_commands'] += 1
            return
        i = list(msg.name).index(name)
        reason = None
        if len(msg.position) > i or len(msg.velocity) > i:
            reason = ('carries a position or velocity command: the plant is force-controlled '
                      '(command the effort interface)')
        elif len(msg.effort) <= i:
            reason = 'has no effort for the joint'
        if reason is not None:
            self._reject(JOINT_COMMANDS, Rejected(f'joint_commands for {name!r}: it {reason}',
                                                  'malformed'))
            return
        self._force_command(JOINT_COMMANDS, msg.effort[i])

    def _force_command(self, topic: Topic, value: float) -> None:
        """A force from either topic: limits, counting, the lockstep handshake."""
        rejected = self._check(topic, value, self._settings().max_force)
        if self._settings().wait_for_command:
            # Each command answers one state, in order (a rejected one keeps the force).
            self.answers.put(float(value) if rejected is None else rejected)
        elif rejected is None:
            with self._lock:
                self._force, self._force_time = float(value), self._now()

    def _check(self, topic: Topic, value: float, limit: float) -> Optional[Rejected]:
        """None for a finite value within +-limit; else the rejection (counted, warned)."""
        if math.isfinite(value) and abs(value) <= limit:
            return None
        rejected = Rejected(f'{topic.name} command {value!r}: must be finite and within '
                            f'+-{limit:g}', 'out of range' if math.isfinite(value)
                            else 'non-finite')
        self._count(topic, rejected)
        return rejected

    def _count(self, topic: Topic, rejected: Rejected) -> None:
        self._health.stats['rejected_commands'] += 1
        self._health.warn(topic.name, f'rejected {rejected.reason}')

    def _reject(self, topic: Topic, rejected: Rejected) -> None:
        """Count and warn of a command that carries no usable force.

        In wait_for_command it still answers the state (the force is kept).
        """
        self._count(topic, rejected)
        if self._settings().wait_for_command:
            self.answers.put(rejected)

    def _on_message_lost(self, info: Any) -> None:
        self._health.stats['lost_commands'] += info.total_count_change
        self._health.warn('lost', f'DDS reported {info.total_count_change} lost command(s)')
