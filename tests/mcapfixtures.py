"""MCAP logs built in memory without ROS (mcap `Writer`, CDR written by hand as the spec says).

Independent of the package's writer and reader: the CDR layout follows the XCDR1 rules
(4-byte encapsulation header, alignment relative to its end), as mcap's tests/generate.py builds
its fixtures.
"""
import io
import struct

from mcap.writer import CompressionType, Writer

JOINT_STATE_DEF = 'std_msgs/Header header\nstring[] name\nfloat64[] position\n' \
    'float64[] velocity\nfloat64[] effort\n'
BOOL_DEF = 'bool data\n'


class _Cdr:
    def __init__(self) -> None:
        self.body = bytearray()

    def align(self, n: int) -> None:
        self.body += b'\0' * (-len(self.body) % n)

    def u32(self, value: int) -> None:
        self.align(4)
        self.body += struct.pack('<I', value)

    def i32(self, value: int) -> None:
        self.align(4)
        self.body += struct.pack('<i', value)

    def string(self, text: str) -> None:
        data = text.encode() + b'\0'
        self.u32(len(data))
        self.body += data

    def doubles(self, values: list[float]) -> None:
        self.u32(len(values))
        if values:
            self.align(8)
            self.body += struct.pack(f'<{len(values)}d', *values)

    def bytes(self) -> bytes:
        return b'\x00\x01\x00\x00' + bytes(self.body)


def joint_state_cdr(ns: int, names: list[str], x: list[float], v: list[float],
                    e: list[float], frame_id: str = '') -> bytes:
    c = _Cdr()
    c.i32(ns // 1_000_000_000)
    c.u32(ns % 1_000_000_000)
    c.string(frame_id)
    c.u32(len(names))
    for name in names:
        c.string(name)
    for values in (x, v, e):
        c.doubles(values)
    return c.bytes()


def bool_cdr(value: bool) -> bytes:
    return b'\x00\x01\x00\x00' + (b'\x01' if value else b'\x00')


def state_log(n: int = 500, chunk_size: int = 4096, step_ns: int = 1_000_000,
              finish: bool = True, extra_topics: tuple[str, ...] = ()) -> bytes:
    """A log of `n` one-joint states x = k, v = 2k, effort = 3k at k * step_ns (k >= 1).

    `extra_topics` get a std_msgs/Bool each step (names are not validated: a foreign bag).
    """
    out = io.BytesIO()
    writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile='ros2', library='tests')
    js = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg', JOINT_STATE_DEF.encode())
    bs = writer.register_schema('std_msgs/msg/Bool', 'ros2msg', BOOL_DEF.encode())
    joint = writer.register_channel('/joint_states', 'cdr', js)
    stick = writer.register_channel('/stick', 'cdr', bs)
    extra = [writer.register_channel(topic, 'cdr', bs) for topic in extra_topics]
    for k in range(1, n + 1):
        ns = k * step_ns
        for channel in extra:
            writer.add_message(channel, ns, bool_cdr(True), ns)
        writer.add_message(joint, ns, joint_state_cdr(ns, ['mass'], [k], [2.0 * k], [3.0 * k]),
                           ns)
        writer.add_message(stick, ns, bool_cdr(k % 2 == 0), ns)
    if finish:
        writer.finish()
    else:
        writer.flush()
    return out.getvalue()
