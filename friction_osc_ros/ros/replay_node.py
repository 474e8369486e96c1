"""replay_node: publish the messages of an MCAP bag at their recorded timing.

Works on our logs and on any rosbag2 MCAP whose message types are installed (messages are
deserialized with rclpy's own serializer from the type named by each channel's schema).
Parameters: bag (path), rate (speed factor), loop, start_offset [s], topics (list; empty = all),
remap (list of 'from:=to'), publish_clock (publish /clock from the recorded times),
wait_for_subscribers [s] (hold the start until every topic has a subscriber, at most this long).
"""
import importlib
from typing import Any, Optional

from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from ..logs import LogError
from .qos import clock_qos, topic_qos
from .runner import spin
from .sim_node import nanoseconds_to_time

#: After every publisher has matched a subscriber, wait this long before the first message:
#: a reliable, volatile reader that has not finished its side of the match drops samples.
DISCOVERY_SETTLE_NS = 500_000_000


def message_class(type_name: str) -> type:
    """The generated class of 'pkg/msg/Type' (what rosidl_runtime_py's get_message does)."""
    package, namespace, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{namespace}'), name)


class ReplayNode(Node):
    """Replays a bag in a timer-driven loop on the steady clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('replay', **kwargs)
        self.declare_parameter('bag', '')
        self.declare_parameter('rate', 1.0)
        self.declare_parameter('loop', False)
        self.declare_parameter('start_offset', 0.0)
        self.declare_parameter('topics', [''])
        self.declare_parameter('remap', [''])
        self.declare_parameter('publish_clock', False)
        self.declare_parameter('wait_for_subscribers', 10.0)  # s; 0 = start at once
        path = self.get_parameter('bag').value
        rate = self.get_parameter('rate').value
        if not path:
            raise LogError('parameter `bag` (an MCAP file) is required')
        if not rate > 0:
            raise LogError(f'`rate` must be positive, got {rate!r}')
        self._rate = rate
        self._loop = self.get_parameter('loop').value
        wanted = {t for t in self.get_parameter('topics').value if t}
        remap = dict(r.split(':=', 1) for r in self.get_parameter('remap').value if ':=' in r)
        self._messages = self._read(path, wanted)
        if not self._messages:
            raise LogError(f'{path}: no messages to replay')
        offset_ns = round(self.get_parameter('start_offset').value * 1e9)
        first = self._messages[0][0]
        self._messages = [m for m in self._messages if m[0] - first >= offset_ns]
        self._outputs = {}
        for _, topic, cls, _ in self._messages:
            if topic not in self._outputs:
                self._outputs[topic] = self.create_publisher(cls, remap.get(topic, topic),
                                                                topic_qos())
        self._clock_pub = (self.create_publisher(Clock, '/clock', clock_qos())
                       if self.get_parameter('publish_clock').value else None)
        self.published = 0
        self._wait_until = (self.get_clock().now().nanoseconds
                            + round(self.get_parameter('wait_for_subscribers').value * 1e9))
        self._start_wall = None
        self._matched_at = None
        self._index = 0
        self.create_timer(0.001, self._tick)
        self.get_logger().info(f'replaying {len(self._messages)} messages from {path}')

    def _read(self, path: str, wanted: set) -> list:
        out = []
        try:
            with open(path, 'rb') as f:
                if f.read(5) != b'\x89MCAP':
                    raise LogError(f'{path} is not an MCAP file')
                f.seek(0)
                reader = make_reader(f)
                classes = {}
                for schema, channel, message in reader.iter_messages(log_time_order=True):
                    if wanted and channel.topic not in wanted:
                        continue
                    if schema.name not in classes:
                        try:
                            classes[schema.name] = message_class(schema.name)
                        except (ImportError, AttributeError, ValueError):
                            classes[schema.name] = None
                            self.get_logger().warning(
                                f'type {schema.name} is not installed: {channel.topic} '
                                'is not replayed')
                    if classes[schema.name] is None:
                        continue
                    msg = deserialize_message(message.data, classes[schema.name])
                    out.append((message.log_time, channel.topic, classes[schema.name], msg))
        except LogError:
            raise
        except OSError as error:
            raise LogError(f'cannot read {path}: {error.strerror}') from None
        except Exception as error:  # damaged file: say so in one line
            raise LogError(f'{path}: unreadable MCAP ({error.__class__.__name__}: {error}); '
                           'a truncated file can be recovered with `mcap recover`') from None
        return out

    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._start_wall is None:
            if now < self._wait_until and any(p.get_subscription_count() == 0
                                               for p in self._outputs.values()):
                return  # let discovery finish before the first message
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at < DISCOVERY_SETTLE_NS:
                return  # the subscriber's side of the match completes a little later
            self._start_wall = now
        first = self._messages[0][0]
        elapsed = (now - self._start_wall) * self._rate
        while self._index < len(self._messages):
            log_time, topic, _, msg = self._messages[self._index]
            if log_time - first > elapsed:
                break
            if self._clock_pub is not None:
                self._clock_pub.publish(Clock(clock=nanoseconds_to_time(log_time)))
            self._outputs[topic].publish(msg)
            self.published += 1
            self._index += 1
        if self._index >= len(self._messages) and self._loop:
            self._index, self._start_wall = 0, now


def main(args: Optional[list[str]] = None) -> None:
    """Entry point of `ros2 run friction_osc_ros replay_node --ros-args -p bag:=LOG.mcap`."""
    spin(ReplayNode, args, 'replay_node', fatal=(LogError,), exit_code=2)


if __name__ == '__main__':
    main()
