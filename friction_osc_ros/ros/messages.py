"""The plant's message types and its non-periodic messages (the per-step ones: cdr.py)."""
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

__all__ = ['Bool', 'Clock', 'clock', 'DiagnosticArray', 'diagnostics', 'DiagnosticStatus',
           'ERROR', 'JointState', 'KeyValue', 'OK', 'status', 'time_of', 'WARN', 'WrenchStamped']

#: Diagnostic levels (diagnostic_msgs/DiagnosticStatus), ordered.
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def time_of(ns: int) -> Time:
    """builtin_interfaces/Time of `ns` nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def clock(ns: int) -> Clock:
    """rosgraph_msgs/Clock at `ns` nanoseconds."""
    return Clock(clock=time_of(ns))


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
