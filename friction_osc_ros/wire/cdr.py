"""CDR (plain, XCDR1) encoders of the plant's messages and decoders of what it reads.

Building a message object and serialising it costs the plant more than its physics
(benchmarks/bench_node.py); these encoders write the same bytes (plain CDR, little endian, as
Fast DDS serialises them) into a copy of a template that holds every constant field (string
lengths, names, sequence counts, alignment), and rclpy publishers accept the bytes as they are.
The decoders read the byte order from the encapsulation header (big- or little-endian plain
CDR), as mcap-ros2-support's reader does; alignment is counted from the end of that header
(`align`). tests/test_cdr.py checks both against `rclpy.serialization`.
No rclpy, no message objects (nor numpy): the wire layer under the log reader, the scenario
reader, the node and a controller that takes its states raw (`demo_controller`).
"""
from functools import lru_cache
import math
import struct
from typing import NamedTuple, Optional

#: Encapsulation header of little-endian plain CDR.
ENCAPSULATION = b'\x00\x01\x00\x00'
#: Where a message's body starts: CDR aligns relative to the end of the encapsulation header.
CDR_BASE = len(ENCAPSULATION)


class CdrError(ValueError):
    """Bytes that are not the CDR of the expected message."""


class _Order(NamedTuple):
    """The structs of one byte order."""

    stamp: struct.Struct
    double: struct.Struct
    u32: struct.Struct


_LITTLE = _Order(struct.Struct('<iI'), struct.Struct('<d'), struct.Struct('<I'))
_BIG = _Order(struct.Struct('>iI'), struct.Struct('>d'), struct.Struct('>I'))
_STAMP, _DOUBLE, _U32 = _LITTLE


def align(offset: int, alignment: int) -> int:
    """`offset` (from the start of the bytes) rounded up to `alignment` within the body."""
    return CDR_BASE + (offset - CDR_BASE + alignment - 1) // alignment * alignment


def byte_order(data: bytes) -> _Order:
    """The structs of the byte order named by the encapsulation header (plain CDR only).

    Raises
    ------
    CdrError
        Too short for a header, or an encapsulation other than plain CDR (0x0000 big endian,
        0x0001 little endian).
    """
    if len(data) < CDR_BASE or data[0] != 0 or data[1] > 1:
        raise CdrError(f'not plain CDR (encapsulation {bytes(data[:2]).hex() or "missing"})')
    return _LITTLE if data[1] == 1 else _BIG


def is_little_endian(data: bytes) -> bool:
    """True if `data` is little-endian plain CDR (the layout the plant writes)."""
    return len(data) >= CDR_BASE and data[0] == 0 and data[1] == 1


class Template:
    """A message's CDR bytes with the offsets of its variable fields (stamp, doubles, bool).

    Alignment is counted from the start of the body, after the encapsulation header.
    """

    def __init__(self) -> None:
        self._body = bytearray()
        self.stamps: list[int] = []
        self.doubles: list[int] = []
        self.bools: list[int] = []
        #: (offset, length) of the alignment padding (its content is unspecified in CDR:
        #: Fast CDR leaves whatever its buffer held; ours is zeros).
        self.padding: list[tuple[int, int]] = []

    def _align(self, alignment: int) -> None:
        here = CDR_BASE + len(self._body)
        pad = align(here, alignment) - here
        if pad:
            self.padding.append((here, pad))
            self._body += b'\x00' * pad

    def stamp(self) -> 'Template':
        """builtin_interfaces/Time: int32 sec, uint32 nanosec."""
        self._align(4)
        self.stamps.append(CDR_BASE + len(self._body))
        self._body += bytes(8)
        return self

    def string(self, text: str) -> 'Template':
        """A constant string (uint32 length with the NUL, UTF-8 bytes, NUL)."""
        data = text.encode() + b'\x00'
        self.count(len(data))
        self._body += data
        return self

    def count(self, n: int) -> 'Template':
        """A constant uint32 (a sequence length)."""
        self._align(4)
        self._body += _U32.pack(n)
        return self

    def double(self) -> 'Template':
        """A float64 field."""
        self._align(8)
        self.doubles.append(CDR_BASE + len(self._body))
        self._body += bytes(8)
        return self

    def boolean(self) -> 'Template':
        """A bool field (one byte)."""
        self.bools.append(CDR_BASE + len(self._body))
        self._body += b'\x00'
        return self

    def end(self) -> 'Template':
        """Close the message: Fast DDS pads the payload to a multiple of 4."""
        self._align(4)
        self.data = ENCAPSULATION + bytes(self._body)
        return self


@lru_cache(maxsize=64)
def joint_state_template(name: str, frame_id: str = '') -> Template:
    """sensor_msgs/JointState with one joint (position, velocity, effort)."""
    t = Template().stamp().string(frame_id).count(1).string(name)
    for _ in range(3):
        t.count(1).double()
    return t.end()


@lru_cache(maxsize=64)
def wrench_stamped_template(frame_id: str) -> Template:
    """geometry_msgs/WrenchStamped (force x, y, z; torque x, y, z)."""
    t = Template().stamp().string(frame_id)
    for _ in range(6):
        t.double()
    return t.end()


CLOCK_TEMPLATE = Template().stamp().end()
BOOL_TEMPLATE = Template().boolean().end()
FLOAT64_TEMPLATE = Template().double().end()
_FLOAT64_AT = FLOAT64_TEMPLATE.doubles[0]
_BOOL_BYTES = {}
for _value in (False, True):
    _data = bytearray(BOOL_TEMPLATE.data)
    _data[BOOL_TEMPLATE.bools[0]] = int(_value)
    _BOOL_BYTES[_value] = bytes(_data)


def _stamped(template: Template, ns: int) -> bytearray:
    data = bytearray(template.data)
    _STAMP.pack_into(data, template.stamps[0], ns // 1_000_000_000, ns % 1_000_000_000)
    return data


def joint_state(ns: int, name: str, x: float, v: float, effort: float,
                frame_id: str = '') -> bytes:
    """One-joint sensor_msgs/JointState: position x [m], velocity x' [m/s], effort [N]."""
    template = joint_state_template(name, frame_id)
    data = _stamped(template, ns)
    px, pv, pe = template.doubles
    _DOUBLE.pack_into(data, px, x)
    _DOUBLE.pack_into(data, pv, v)
    _DOUBLE.pack_into(data, pe, effort)
    return bytes(data)


def wrench_x(ns: int, frame_id: str, force_x: float) -> bytes:
    """geometry_msgs/WrenchStamped with `force_x` [N] in force.x, every other component 0."""
    template = wrench_stamped_template(frame_id)
    data = _stamped(template, ns)
    _DOUBLE.pack_into(data, template.doubles[0], force_x)
    return bytes(data)


def twist_x(ns: int, frame_id: str, linear_x: float) -> bytes:
    """geometry_msgs/TwistStamped with `linear_x` [m/s] in twist.linear.x, every other 0.

    A TwistStamped is laid out as a WrenchStamped (a header, then two Vector3): the same bytes.
    """
    return wrench_x(ns, frame_id, linear_x)


def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock at `ns` nanoseconds."""
    return bytes(_stamped(CLOCK_TEMPLATE, ns))


def float64(value: float) -> bytes:
    """std_msgs/Float64."""
    data = bytearray(FLOAT64_TEMPLATE.data)
    _DOUBLE.pack_into(data, _FLOAT64_AT, value)
    return bytes(data)


def boolean(value: bool) -> bytes:
    """std_msgs/Bool."""
    return _BOOL_BYTES[bool(value)]


def float64_value(data: bytes) -> Optional[float]:
    """The value of a std_msgs/Float64 in plain CDR of either byte order.

    None for any other encapsulation or a short payload (rclpy's `deserialize_message` may
    still read it).
    """
    if len(data) < _FLOAT64_AT + 8 or data[0] != 0 or data[1] > 1:
        return None
    return (_DOUBLE if data[1] else _BIG.double).unpack_from(data, _FLOAT64_AT)[0]


def _skip_string(data: bytes, o: int, order: _Order) -> int:
    """The offset after the CDR string at `o` (uint32 length with its NUL, then the bytes)."""
    o = align(o, 4)
    return o + 4 + order.u32.unpack_from(data, o)[0]


def names_offset(data: bytes) -> int:
    """Offset of a CDR JointState's `name` sequence (after the stamp and frame_id)."""
    return align(_skip_string(data, CDR_BASE + 8, byte_order(data)), 4)


def first_name(data: bytes) -> str:
    """The first entry of a CDR JointState's `name` ('' if it has none)."""
    order = byte_order(data)
    o = names_offset(data)
    if not order.u32.unpack_from(data, o)[0]:
        return ''
    n = order.u32.unpack_from(data, o + 4)[0]
    return bytes(data[o + 8:o + 8 + n - 1]).decode()


def parse_joint_state(data: bytes) -> tuple[int, float, float, float]:
    """(stamp ns, position[0], velocity[0], effort[0]) of a CDR JointState (NaN if empty).

    Raises `struct.error` or `CdrError` on bytes that are no JointState.
    """
    order = byte_order(data)
    sec, nsec = order.stamp.unpack_from(data, CDR_BASE)
    o = names_offset(data)
    (count,) = order.u32.unpack_from(data, o)
    o += 4
    for _ in range(count):
        o = _skip_string(data, o, order)
    values = []
    for _ in range(3):
        o = align(o, 4)
        (count,) = order.u32.unpack_from(data, o)
        o += 4
        if count:
            o = align(o, 8)
            values.append(order.double.unpack_from(data, o)[0])
            o += 8 * count
        else:
            values.append(math.nan)
    return sec * 1_000_000_000 + nsec, values[0], values[1], values[2]


def parse_wrench_force_x(data: bytes) -> tuple[int, float]:
    """(stamp ns, wrench.force.x) of a CDR geometry_msgs/WrenchStamped.

    Or (stamp ns, twist.linear.x) of a TwistStamped, laid out alike.
    """
    order = byte_order(data)
    sec, nsec = order.stamp.unpack_from(data, CDR_BASE)
    o = align(_skip_string(data, CDR_BASE + 8, order), 8)
    return sec * 1_000_000_000 + nsec, order.double.unpack_from(data, o)[0]
