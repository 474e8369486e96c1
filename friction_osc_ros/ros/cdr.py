"""CDR encoders of the plant's messages; decoders of the command it takes and of its states.

Building a message object and serialising it costs the plant more than its physics
(benchmarks/bench_node.py); these encoders write the same bytes (plain CDR, little endian, as
Fast DDS serialises them) into a copy of a template that holds every constant field (string
lengths, names, sequence counts, alignment), and rclpy publishers accept the bytes as they are.
tests/test_cdr.py checks them byte for byte against `rclpy.serialization.serialize_message`.
No rclpy, no message objects (nor numpy): the plant publishes these bytes at every step and
decodes the controller's force_command from the bytes it takes; the decoders of JointState and
WrenchStamped serve the log reader (`friction_osc_ros.logs`) and a controller that takes its
states raw (`demo_controller`).
"""
from functools import lru_cache
import math
import struct
from typing import Optional

#: Encapsulation header of little-endian plain CDR.
ENCAPSULATION = b'\x00\x01\x00\x00'
_STAMP = struct.Struct('<iI')
_DOUBLE = struct.Struct('<d')
_U32 = struct.Struct('<I')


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
        pad = -len(self._body) % alignment
        if pad:
            self.padding.append((len(ENCAPSULATION) + len(self._body), pad))
            self._body += b'\x00' * pad

    def stamp(self) -> 'Template':
        """builtin_interfaces/Time: int32 sec, uint32 nanosec."""
        self._align(4)
        self.stamps.append(len(ENCAPSULATION) + len(self._body))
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
        self.doubles.append(len(ENCAPSULATION) + len(self._body))
        self._body += bytes(8)
        return self

    def boolean(self) -> 'Template':
        """A bool field (one byte)."""
        self.bools.append(len(ENCAPSULATION) + len(self._body))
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


def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock at `ns` nanoseconds."""
    return bytes(_stamped(CLOCK_TEMPLATE, ns))


def float64(value: float) -> bytes:
    """std_msgs/Float64."""
    data = bytearray(FLOAT64_TEMPLATE.data)
    _DOUBLE.pack_into(data, FLOAT64_TEMPLATE.doubles[0], value)
    return bytes(data)


def float64_value(data: bytes) -> Optional[float]:
    """The value of a std_msgs/Float64 in little-endian plain CDR (as Fast DDS sends it).

    None for any other encapsulation or a short payload: decode those with rclpy's
    `deserialize_message`.
    """
    if len(data) < FLOAT64_TEMPLATE.doubles[0] + 8 or data[:2] != ENCAPSULATION[:2]:
        return None
    return _DOUBLE.unpack_from(data, FLOAT64_TEMPLATE.doubles[0])[0]


def boolean(value: bool) -> bytes:
    """std_msgs/Bool."""
    return _BOOL_BYTES[bool(value)]


#: Where a message's body starts: CDR aligns relative to the end of the encapsulation header.
CDR_BASE = 4


def names_offset(data: bytes) -> int:
    """Offset of a CDR JointState's `name` sequence (after the stamp and frame_id)."""
    o = CDR_BASE + 8
    (n,) = _U32.unpack_from(data, o)  # frame_id, length with the terminating NUL
    o += 4 + n
    return CDR_BASE + (o - CDR_BASE + 3) // 4 * 4


def parse_joint_state(data: bytes) -> tuple[int, float, float, float]:
    """(stamp ns, position[0], velocity[0], effort[0]) of a CDR JointState (NaN if empty)."""
    base = CDR_BASE
    sec, nsec = _STAMP.unpack_from(data, base)
    o = names_offset(data)
    (count,) = _U32.unpack_from(data, o)
    o += 4
    for _ in range(count):
        o = base + (o - base + 3) // 4 * 4
        (n,) = _U32.unpack_from(data, o)
        o += 4 + n
    values = []
    for _ in range(3):
        o = base + (o - base + 3) // 4 * 4
        (count,) = _U32.unpack_from(data, o)
        o += 4
        if count:
            o = base + (o - base + 7) // 8 * 8
            values.append(_DOUBLE.unpack_from(data, o)[0])
            o += 8 * count
        else:
            values.append(math.nan)
    return sec * 1_000_000_000 + nsec, values[0], values[1], values[2]


def parse_wrench_force_x(data: bytes) -> tuple[int, float]:
    """(stamp ns, wrench.force.x) of a CDR geometry_msgs/WrenchStamped."""
    sec, nsec = _STAMP.unpack_from(data, CDR_BASE)
    o = CDR_BASE + 8
    (n,) = _U32.unpack_from(data, o)  # frame_id, with its NUL
    o = CDR_BASE + (o + 4 + n - CDR_BASE + 7) // 8 * 8
    return sec * 1_000_000_000 + nsec, _DOUBLE.unpack_from(data, o)[0]
