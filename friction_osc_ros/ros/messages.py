"""Building the plant's messages, in one place (the node publishes, the recorder stores them)."""
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus), ordered.
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def time_of(ns: int) -> Time:
    """builtin_interfaces/Time of `ns` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def clock(ns: int) -> Clock:
    """rosgraph_msgs/Clock at `ns` nanoseconds."""
    return Clock(clock=time_of(ns))


def joint_state(ns: int, name: str, x: float, v: float, effort: float,
                frame_id: str = '') -> JointState:
    """One-joint sensor_msgs/JointState: position x [m], velocity x' [m/s], effort [N]."""
    msg = JointState(name=[name], position=[x], velocity=[v], effort=[effort])
    msg.header.stamp, msg.header.frame_id = time_of(ns), frame_id
    return msg


def friction_wrench(ns: int, frame_id: str, friction: float) -> WrenchStamped:
    """geometry_msgs/WrenchStamped with the friction force in force.x [N]."""
    msg = WrenchStamped()
    msg.header.stamp, msg.header.frame_id = time_of(ns), frame_id
    msg.wrench.force.x = friction
    return msg


def stick_flag(stick: bool) -> Bool:
    """std_msgs/Bool, true while the mass sticks."""
    return Bool(data=bool(stick))


def status(name: str, level: bytes, message: str, values: dict[str, Any]) -> DiagnosticStatus:
    """A DiagnosticStatus with `values` as key/value strings (floats to 9 digits)."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id='simulation',
                            values=[KeyValue(key=k, value=f'{v:.9g}' if isinstance(v, float)
                                             else str(v)) for k, v in values.items()])


def diagnostics(ns: int, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray stamped at `ns`."""
    msg = DiagnosticArray(status=statuses)
    msg.header.stamp = time_of(ns)
    return msg
