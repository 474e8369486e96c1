"""load_log's indexed read: one-joint JointStates and Bools decoded in bulk with numpy.

At the offsets of each chunk's message index (a 1 h, 1 kHz log in a few seconds,
benchmarks/bench_logs.py); anything else message by message through the small CDR reader.
"""
import struct
from typing import Any, Callable, Optional

from mcap.opcode import Opcode
import numpy as np

from ..wire import topics as table
from ..wire.cdr import (
    align,
    CDR_BASE,
    CdrError,
    first_name,
    is_little_endian,
    names_offset,
    parse_joint_state,
)
from ..wire.mcap import (
    channel_offsets,
    check_offsets,
    chunk_records,
    DATA_AT,
    LENGTH_AT,
    LOG_TIME_AT,
    MESSAGE_FIELDS,
    walk_messages,
)
from ..wire.topics import role
from .reader import _chunks, _damaged, held_at

_UINT32 = struct.Struct('<I')
_UINT64 = struct.Struct('<Q')


_BYTES = {4: np.arange(4), 8: np.arange(8)}


def _gather(buf: np.ndarray, positions: np.ndarray, dtype: str) -> np.ndarray:
    """The `dtype` values at byte `positions` of `buf` (one per position)."""
    size = np.dtype(dtype).itemsize
    return buf[positions[:, None] + _BYTES[size]].copy().view(dtype).ravel()


def _joint_state_layout(data: bytes) -> Optional[tuple[tuple[int, ...], tuple[int, int, int]]]:
    """Offsets of a one-joint JointState's CDR length fields and of its three values.

    (position[0], velocity[0], effort[0]); None for any other shape, or a byte order other than
    little endian (the bulk path reads little-endian numbers; others go message by message).
    """
    if not is_little_endian(data):
        return None
    lengths = [CDR_BASE + 8]  # frame_id length
    o = names_offset(data)
    lengths.append(o)  # names count
    if _UINT32.unpack_from(data, o)[0] != 1:
        return None
    o += 4
    lengths.append(o)  # the name's length
    o += 4 + _UINT32.unpack_from(data, o)[0]
    values = []
    for _ in range(3):
        o = align(o, 4)
        lengths.append(o)
        if _UINT32.unpack_from(data, o)[0] != 1:
            return None
        o = align(o + 4, 8)
        values.append(o)
        o += 8
    if o != len(data):
        return None
    return tuple(lengths), (values[0], values[1], values[2])


def _bulk_joint_states(buf: np.ndarray, records: bytes, offsets: np.ndarray
                       ) -> Optional[tuple[np.ndarray, ...]]:
    """(log time, stamp, position, velocity, effort) of a chunk's JointStates, in bulk.

    None when they are not one-joint states of one layout (then they are decoded one by one).
    """
    lengths = _gather(buf, offsets + LENGTH_AT, '<u8')
    if len(offsets) == 0 or (lengths != lengths[0]).any() or (buf[offsets] != Opcode.MESSAGE
                                                              ).any():
        return None
    start = int(offsets[0]) + DATA_AT
    layout = _joint_state_layout(records[start:start + int(lengths[0]) - MESSAGE_FIELDS])
    if layout is None:
        return None
    data = offsets + DATA_AT
    for position in layout[0]:
        first = _UINT32.unpack_from(records, start + position)[0]
        if (_gather(buf, data + position, '<u4') != first).any():
            return None
    log_time = _gather(buf, offsets + LOG_TIME_AT, '<u8').astype(np.int64)
    stamp = (_gather(buf, data + CDR_BASE, '<i4').astype(np.int64) * 1_000_000_000
             + _gather(buf, data + CDR_BASE + 4, '<u4'))
    x, v, e = (_gather(buf, data + p, '<f8') for p in layout[1])
    return log_time, stamp, x, v, e


class _Columns:
    """What load_log collects: states, stick flags, events; per message or in bulk."""

    def __init__(self, state_role: table.Topic, time_base: str, warnings: list[str]) -> None:
        self.state_role, self.header = state_role, time_base == 'header'
        self.warnings = warnings
        self.states: list[tuple[np.ndarray, ...]] = []
        self.sticks: list[tuple[np.ndarray, np.ndarray]] = []
        self.events: list[tuple[int, str, float, float]] = []
        self._rows: list[tuple[int, float, float, float]] = []
        self._stick_rows: list[tuple[int, bool]] = []
        self._unparseable: set[str] = set()

    def message(self, topic: str, schema: str, log_time: int, data: bytes) -> None:
        """One message, decoded by hand (the fallback of the bulk path, and the scan's path)."""
        name = role(topic)
        try:
            if name is self.state_role and schema == 'sensor_msgs/msg/JointState':
                ns, p0, v0, e0 = parse_joint_state(data)
                self._rows.append((ns if self.header else log_time, p0, v0, e0))
            elif name is table.STICK and schema == 'std_msgs/msg/Bool':
                self._stick_rows.append((log_time, data[4] != 0))
            elif name is table.EVENTS and schema == 'sensor_msgs/msg/JointState':
                ns, p0, v0, _ = parse_joint_state(data)
                self.events.append((ns if self.header else log_time, first_name(data), p0, v0))
        except (struct.error, IndexError, UnicodeDecodeError, CdrError):
            if topic not in self._unparseable:
                self._unparseable.add(topic)
                self.warnings.append(f'{topic}: a message could not be parsed (skipped)')

    def _flush(self) -> None:
        if self._rows:
            t, x, v, e = zip(*self._rows, strict=True)
            self.states.append((np.asarray(t, dtype=np.int64), np.asarray(x, dtype=float),
                                np.asarray(v, dtype=float), np.asarray(e, dtype=float)))
            self._rows = []
        if self._stick_rows:
            t, flag = zip(*self._stick_rows, strict=True)
            self.sticks.append((np.asarray(t, dtype=np.int64), np.asarray(flag, dtype=bool)))
            self._stick_rows = []

    def bulk_states(self, log_time: np.ndarray, stamp: np.ndarray, x: np.ndarray,
                    v: np.ndarray, e: np.ndarray) -> None:
        """A chunk's states decoded in bulk (kept in file order with the per-message ones)."""
        self._flush()
        self.states.append((stamp if self.header else log_time, x, v, e))

    def bulk_sticks(self, log_time: np.ndarray, flag: np.ndarray) -> None:
        """A chunk's stick flags decoded in bulk."""
        self._flush()
        self.sticks.append((log_time, flag))

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(stamps, x, v, effort, stick times, stick flags), in the order read."""
        self._flush()

        def join(parts: list, dtypes: tuple) -> list[np.ndarray]:
            columns: list = [list(c) for c in zip(*parts, strict=True)] if parts else \
                [[] for _ in dtypes]
            parts.clear()
            out = []
            for i, dtype in enumerate(dtypes):
                out.append(np.concatenate(columns[i]) if columns[i] else np.empty(0, dtype))
                columns[i] = None  # free that column's pieces before the next is joined
            return out

        states = join(self.states, (np.int64, float, float, float))
        sticks = join(self.sticks, (np.int64, bool))
        return (*states, *sticks)


def _load_indexed(f, path: str, summary: Any, columns: _Columns, warnings: list[str],
                  progress: Optional[Callable]) -> None:
    """The indexed read of load_log, chunk by chunk.

    One-joint JointStates and Bools are decoded in bulk with numpy at the offsets of the chunk's
    message index; anything else message by message.
    """
    import zstandard
    decompressor = zstandard.ZstdDecompressor()
    if progress:
        progress(summary.statistics.message_count if summary.statistics else None)
    roles = (columns.state_role, table.STICK, table.EVENTS)  # not the other state topic
    wanted = {cid: (c.topic, summary.schemas[c.schema_id].name
                    if c.schema_id in summary.schemas else '')
              for cid, c in summary.channels.items() if role(c.topic) in roles}
    for index in _chunks(path, summary, warnings):
        try:
            records = chunk_records(f, index, decompressor)
            offsets = channel_offsets(f, index, wanted)
            if offsets is not None:
                check_offsets(records, offsets)
        except Exception as error:  # zstd, lz4, struct, truncation: skip this chunk only
            warnings.append(_damaged(path, index, error))
            continue
        if offsets is None:  # no message index in this file: walk the records
            for message in walk_messages(records, wanted):
                columns.message(*message)
            continue
        buf = np.frombuffer(records, dtype=np.uint8)
        for channel_id, where in offsets.items():
            topic, schema = wanted[channel_id]
            kind = role(topic)
            if kind is columns.state_role and schema == 'sensor_msgs/msg/JointState':
                bulk = _bulk_joint_states(buf, records, where)
                if bulk is not None:
                    columns.bulk_states(*bulk)
                    continue
            elif kind is table.STICK and schema == 'std_msgs/msg/Bool':
                lengths = _gather(buf, where + LENGTH_AT, '<u8')
                # (the CDR of a Bool is 5 bytes, or 8 with the padding rclpy writes)
                if len(where) and lengths[0] >= MESSAGE_FIELDS + CDR_BASE + 1 \
                        and (lengths == lengths[0]).all():
                    columns.bulk_sticks(_gather(buf, where + LOG_TIME_AT, '<u8').astype(np.int64),
                                        buf[where + DATA_AT + CDR_BASE] != 0)
                    continue
            for o in where:
                o = int(o)
                length = _UINT64.unpack_from(records, o + LENGTH_AT)[0]
                log_time = _UINT64.unpack_from(records, o + LOG_TIME_AT)[0]
                columns.message(topic, schema, log_time,
                                records[o + DATA_AT:o + DATA_AT - MESSAGE_FIELDS + length])


def _stick_at(stamps: np.ndarray, stick_t: np.ndarray, stick_v: np.ndarray) -> np.ndarray:
    """Stick flag at each state stamp (the last /stick message at or before it)."""
    if len(stick_t) == 0:
        return np.zeros(len(stamps), dtype=bool)
    if np.array_equal(stick_t, stamps):  # one flag per state (the recorder's layout)
        return stick_v
    order = np.argsort(stick_t, kind='stable')
    stick_t, stick_v = stick_t[order], stick_v[order]
    return held_at(stick_t, stick_v, stamps, False)


