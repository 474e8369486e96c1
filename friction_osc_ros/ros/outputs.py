"""The plant's outputs: its publishers, the recorder and the Foxglove server, from one table.

Every publication is serialised once (or arrives as the CDR bytes of `wire.cdr`) and the same
bytes go to DDS, to the log and to Foxglove. What the node publishes is `wire.topics`.
"""
import datetime
import os
from typing import Any, Optional, Union

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

from ..dynamics import Event
from ..wire.sequence import actuation_messages, PlantState, state_messages
from ..wire.topics import Direction, GROUND_TRUTH, Topic
from .msgdefs import message_class
from .qos import clock_qos, topic_qos
from .recorder import McapRecorder

Message = Union[bytes, Any]


def qos_of(topic: Topic) -> QoSProfile:
    """The QoS profile a topic of the table names."""
    return clock_qos() if topic.qos == 'clock' else topic_qos()


def default_bag_path() -> str:
    """bags/friction_oscillator_<time>.mcap under the working directory, never an old one."""
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    base = os.path.join(os.getcwd(), 'bags', f'friction_oscillator_{stamp}')
    path, n = base + '.mcap', 1
    while os.path.exists(path):
        path, n = f'{base}_{n}.mcap', n + 1
    return path


class PlantOutputs:
    """Publishers of the active topics, with the recorder and Foxglove as further sinks.

    Parameters
    ----------
    node : Node
        The plant node (publishers are created on it, relative names resolved by it).
    topics : tuple of Topic
        The active topics (`wire.topics.active`): publications are created, every topic is
        declared to the recorder.
    joint_name : str
        The joint's name in the states and the frame of the wrenches.
    recorder : McapRecorder, optional
        Where everything published and received is written.
    """

    def __init__(self, node: Node, topics: tuple[Topic, ...], joint_name: str,
                 recorder: Optional[McapRecorder] = None) -> None:
        self.joint_name = joint_name
        self.recorder = recorder
        self.foxglove: Optional[Any] = None
        #: Stamp [ns] of simulated time 0 (0 in lockstep; the wall clock at start or reset).
        self.origin_ns = 0
        #: True once the node is shutting down: nothing more is published.
        self.closing = False
        self.topics = topics
        self.publishers = {t: node.create_publisher(message_class(t.type), t.name, qos_of(t))
                           for t in topics if t.direction is Direction.OUT}
        # Each publisher's topic name and rcl handle, looked up once (both are rclpy calls).
        self._sinks = {t: (p.topic_name, p.handle) for t, p in self.publishers.items()}
        self.names = {t: node.resolve_topic_name(t.name) for t in topics}
        if recorder is not None:
            for t in topics:
                if t.recorded:
                    recorder.add_topic(self.names[t], message_class(t.type), qos_of(t))

    def has(self, topic: Topic) -> bool:
        """True if `topic` is published by this plant."""
        return topic in self.publishers

    def publish(self, topic: Topic, msg: Message, stamp_ns: int, record: bool = True) -> None:
        """Publish a message, or its CDR bytes, serialised once for every sink.

        The same bytes go to the log (unless `record` is false: heartbeats, the log holds each
        state once) and to Foxglove. Bytes go straight to the rcl handle: `Publisher.publish`
        enters the handle's context (a guard against a destroy from another thread) and
        type-checks on every call (2.21 against 1.13 us, bench_node); the loop thread is joined
        before the node is destroyed, and publishes nothing once `closing`.
        """
        if self.closing:
            return
        recorder = self.recorder if record and topic.recorded else None
        name, handle = self._sinks[topic]
        if isinstance(msg, bytes):
            data = msg
            handle.publish_raw(data)
        elif recorder is None and self.foxglove is None:
            self.publishers[topic].publish(msg)
            return
        else:
            data = serialize_message(msg)  # serialised once
            handle.publish_raw(data)
        if recorder is not None:
            recorder.write(name, data, stamp_ns)
        if self.foxglove is not None:
            self.foxglove.log(name, data, stamp_ns)
            if topic is GROUND_TRUTH:  # the state's time is the plant's
                self.foxglove.time(stamp_ns)

    def record(self, topic: Topic, msg: Message, stamp_ns: int) -> None:
        """Write a received message (a command) to the log, as received."""
        if self.recorder is not None:
            self.recorder.write(self.names[topic], msg, stamp_ns)

    def state(self, ns: int, engine: PlantState, events: list[Event],
              measured: Optional[tuple[float, float]], belt_speed: float, record: bool = True,
              reference: Optional[tuple[float, float]] = None) -> None:
        """The per-step publications, stamped `ns` (`wire.sequence.state_messages`).

        `measured` is what the sensors delivered (None: no sample, no joint_states).
        """
        for topic, data, stamp in state_messages(ns, self.joint_name, engine, events, measured,
                                                 belt_speed, reference, self.publishers,
                                                 self.origin_ns):
            self.publish(topic, data, stamp, record)

    def forces(self, ns: int, command: float, applied: float) -> None:
        """The actuator model's command in effect and the force it applies."""
        for topic, data, stamp in actuation_messages(ns, self.joint_name, command, applied):
            self.publish(topic, data, stamp)

    def close(self, metadata: Optional[dict[str, dict[str, str]]] = None) -> Optional[str]:
        """Stop publishing; close Foxglove and the recorder; the recording's summary.

        `metadata`: records known only at the end (the run's timing).
        """
        self.closing = True
        if self.foxglove is not None:
            self.foxglove.close()
        if self.recorder is None:
            return None
        self.recorder.close(metadata)
        text = f'recorded {self.recorder.recorded} messages to {self.recorder.path}'
        if self.recorder.error:
            text += (f' before the recording stopped ({self.recorder.error}; '
                     f'{self.recorder.dropped} dropped)')
        return text
