"""A controller's view of the plant, each state with the inputs stamped with it (exact time).

The plant publishes, at every step, the belt speed in effect (`base_velocity/state`,
TwistStamped) and a scenario's reference (`reference`, JointState) with the state's stamp,
before the state. Across topics DDS keeps no order, so a controller matches them by the exact
stamp, as message_filters' ExactTimeSynchronizer does (on a ROS install that works as well):
`StateInputs` calls back once per state, with its belt speed and reference.
"""
from typing import Any, Callable

from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState

from ..wire.topics import BELT_SPEED, JOINT_STATES, REFERENCE
from .qos import topic_qos

#: Stamps waiting for their other messages, at most (a state that never comes: a dropout).
MAX_PENDING = 1000

#: callback(stamp [ns], {'state': (x, v), 'belt': v0, 'reference': (r, r_dot)})
Callback = Callable[[int, dict[str, Any]], None]


def stamp_ns(msg: Any) -> int:
    """A stamped message's header stamp [ns]."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class StateInputs:
    """Subscribes on `node` to the state and its inputs; `callback` once a state has them all.

    `reference`: also wait for the reference (a scenario that gives one).
    """

    def __init__(self, node: Any, callback: Callback, reference: bool = False) -> None:
        self._callback = callback
        self._wanted = 3 if reference else 2
        self._pending: dict[int, dict[str, Any]] = {}
        qos = topic_qos()
        node.create_subscription(JointState, JOINT_STATES.name, lambda m: self._add(
            'state', stamp_ns(m), (m.position[0], m.velocity[0])), qos)
        node.create_subscription(TwistStamped, BELT_SPEED.name, lambda m: self._add(
            'belt', stamp_ns(m), m.twist.linear.x), qos)
        if reference:
            node.create_subscription(JointState, REFERENCE.name, lambda m: self._add(
                'reference', stamp_ns(m), (m.position[0], m.velocity[0])), qos)

    def _add(self, name: str, ns: int, value: Any) -> None:
        entry = self._pending.setdefault(ns, {})
        entry[name] = value
        if len(entry) == self._wanted:
            del self._pending[ns]
            for older in [k for k in self._pending if k < ns]:  # never to be completed
                del self._pending[older]
            self._callback(ns, entry)
        elif len(self._pending) > MAX_PENDING:
            del self._pending[min(self._pending)]
