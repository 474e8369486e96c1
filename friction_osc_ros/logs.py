"""Reading our MCAP logs (and any rosbag2 MCAP with our topics) into numpy arrays, without ROS.

Reads with the `mcap` library: the summary first (indexed), and, when the file is damaged or has
no summary (a killed recorder), a forward scan that keeps every complete record before the damage
and says so in `warnings`. With the index, each chunk's one-joint JointStates and Bools are
decoded in bulk with numpy at the offsets of its message index (a 1 h, 1 kHz log in a few
seconds, benchmarks/bench_logs.py); anything else, and the scan, go message by message through a
small CDR reader (1.4 us a message against 7-12 us for mcap-ros2-support and rclpy).
"""
from dataclasses import dataclass
import heapq
import json
import struct
from typing import Any, Callable, Iterable, Iterator, Optional, Union

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
import numpy as np

from .dynamics import Event, OscillatorParams, Trajectory
from .dynamics.params import FIELD_NAMES
from .wire import topics as table
from .wire.cdr import (
    align,
    CDR_BASE,
    CdrError,
    first_name,
    float64_value,
    is_little_endian,
    names_offset,
    parse_joint_state,
    parse_wrench_force_x,
)
from .wire.mcap import (
    channel_offsets,
    check_offsets,
    chunk_records,
    DATA_AT,
    LENGTH_AT,
    LOG_TIME_AT,
    MESSAGE_FIELDS,
    unique_chunks,
    walk_messages,
)
from .wire.topics import role

TIME_BASES = ('log', 'header')
_UINT32 = struct.Struct('<I')
_UINT64 = struct.Struct('<Q')


class LogError(Exception):
    """A log that cannot be read at all (one-line message)."""


#: A log read into arrays: the same record type as a simulation (`dynamics.Trajectory`).
LogData = Trajectory


def read_series(path: str, topic: str, warnings: Optional[list[str]] = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """(log time [ns], value) of every message on `topic`, in log-time order.

    The value is force.x of a WrenchStamped, data of a Float64, position[0] of a JointState.
    """
    readers = {'geometry_msgs/msg/WrenchStamped': lambda d: parse_wrench_force_x(d)[1],
               'std_msgs/msg/Float64': _float64,
               'sensor_msgs/msg/JointState': lambda d: parse_joint_state(d)[1]}
    times, values = [], []
    for _, schema, log_time, data in iter_messages(path, [topic], warnings, log_time_order=True):
        reader = readers.get(schema)
        if reader is None:
            raise LogError(f'{path}: {topic} is a {schema}, not a numeric message it reads')
        times.append(log_time)
        values.append(reader(data))
    return np.asarray(times, dtype=np.int64), np.asarray(values, dtype=float)


def held_at(times: np.ndarray, values: np.ndarray, stamps: np.ndarray,
            before: Any = np.nan) -> np.ndarray:
    """The last value at or before each of `stamps` (`times` sorted), `before` ahead of all."""
    if not len(times):
        return np.full(len(stamps), before)
    idx = np.searchsorted(times, stamps, side='right') - 1
    return np.where(idx >= 0, values[np.maximum(idx, 0)], before)


#: The roles (rows of the topic table) that `load_log` reads message by message.
_LOADED = (table.JOINT_STATES, table.GROUND_TRUTH, table.STICK, table.EVENTS)


@dataclass(frozen=True)
class ChannelInfo:
    """A channel of a log: topic, schema (type) name and message encoding."""

    topic: str
    schema: str
    encoding: str


def _is_loaded(topic: str) -> bool:
    return role(topic) in _LOADED


def _open(path: str):
    try:
        f = open(path, 'rb')
    except OSError as error:
        raise LogError(f'cannot open {path}: {error.strerror}') from None
    if f.read(8)[:5] != b'\x89MCAP':
        f.close()
        raise LogError(f'{path} is not an MCAP file')
    f.seek(0)
    return f


def _summary(f, path: str, warnings: list[str]):
    """The file's summary, or None (with a warning) when it is missing or unreadable."""
    try:
        summary = make_reader(f).get_summary()
        if summary is None:
            raise McapError('no summary')
        if not summary.chunk_indexes and summary.statistics \
                and summary.statistics.message_count:
            raise McapError('no chunk index')
        return summary
    except Exception as error:  # a killed recorder, a damaged tail: anything, never a crash
        warnings.append(f'{path}: no usable summary ({error.__class__.__name__}: '
                        f'{error}); scanning the file')
        return None
    finally:
        f.seek(0)


def channels(path: str, warnings: Optional[list[str]] = None) -> dict[str, ChannelInfo]:
    """Channels of a log by topic: from the summary, else from a scan up to the first message.

    (A scan finds the channels a writer declares before its first message, as rosbag2 and our
    recorder do; `iter_messages` reports any later one with its messages.)
    """
    warnings = [] if warnings is None else warnings
    with _open(path) as f:
        summary = _summary(f, path, warnings)
        if summary is not None:
            return {c.topic: ChannelInfo(c.topic, summary.schemas[c.schema_id].name
                                         if c.schema_id in summary.schemas else '',
                                         c.message_encoding)
                    for c in summary.channels.values()}
        found, schemas = {}, {}
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    found[record.topic] = ChannelInfo(record.topic,
                                                      schemas.get(record.schema_id, ''),
                                                      record.message_encoding)
                elif isinstance(record, Message):
                    break
        except Exception as error:  # damaged before the first message
            warnings.append(f'{path}: damaged before the first message ({error})')
        return found


def iter_messages(path: str,
                  topics: Optional[Union[Iterable[str], Callable[[str], bool]]] = None,
                  warnings: Optional[list[str]] = None, log_time_order: bool = False,
                  progress: Optional[Callable] = None) -> Iterator[tuple[str, str, int, bytes]]:
    """Stream (topic, schema name, log_time [ns], CDR bytes) of a log's messages.

    Bounded memory (one chunk at a time). With a usable summary the chunks are read through
    its index, and a damaged chunk is skipped with a warning naming its offset and time span;
    without one (a killed recorder) the file is scanned from the start and read up to the
    damage. Every message is yielded at most once. `topics` (full names, or a predicate on
    them) filters;
    `log_time_order` yields in log-time order (exact with the index, file order otherwise).

    Raises
    ------
    LogError
        The file cannot be opened or is not MCAP.
    """
    warnings = [] if warnings is None else warnings
    if topics is None or callable(topics):
        wanted = topics
    else:
        names = set(topics)
        wanted = names.__contains__
    with _open(path) as f:
        summary = _summary(f, path, warnings)
        if summary is not None:
            if progress:
                progress(summary.statistics.message_count if summary.statistics else None)
            selected = {cid: (c.topic, summary.schemas[c.schema_id].name
                              if c.schema_id in summary.schemas else '')
                        for cid, c in summary.channels.items()
                        if wanted is None or wanted(c.topic)}
            yield from _iter_indexed(f, path, summary, selected, warnings, log_time_order)
            return
        if progress:
            progress(None)
        yield from _iter_scan(f, path, wanted, warnings)


def time_span(path: str, topics: Optional[Iterable[str]] = None,
              warnings: Optional[list[str]] = None) -> Optional[tuple[int, int]]:
    """First and last log time [ns] of the (wanted) messages, or None if there are none.

    From the summary's statistics when it covers every topic, else from one streaming pass.
    """
    warnings = [] if warnings is None else warnings
    if topics is None:
        with _open(path) as f:
            summary = _summary(f, path, [])
        if summary is not None and summary.statistics:
            stats = summary.statistics
            return (stats.message_start_time, stats.message_end_time) \
                if stats.message_count else None
    span: Optional[tuple[int, int]] = None
    for _, _, log_time, _ in iter_messages(path, topics, warnings):
        span = (log_time, log_time) if span is None else (min(span[0], log_time),
                                                          max(span[1], log_time))
    return span


def _iter_scan(f, path: str, wanted: Optional[Callable[[str], bool]], warnings: list[str]
               ) -> Iterator:
    channels_by_id, schemas = {}, {}
    try:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels_by_id[record.id] = (record.topic, record.schema_id)
            elif isinstance(record, Message) and record.channel_id in channels_by_id:
                topic, sid = channels_by_id[record.channel_id]
                if wanted is None or wanted(topic):
                    yield topic, schemas.get(sid, ''), record.log_time, record.data
    except Exception as error:  # a damaged tail: keep every complete record before it
        warnings.append(f'{path}: damaged after the last complete record '
                        f'({error.__class__.__name__}: {error}); the rest is skipped')


def _chunks(path: str, summary: Any, warnings: list[str]) -> list[Any]:
    """The chunks to read, each once (a summary listing one twice is said in `warnings`)."""
    chunks, repeated = unique_chunks(summary)
    if repeated:
        warnings.append(f'{path}: the summary lists {repeated} chunk(s) more than once (an '
                        'inconsistent summary): each chunk is read once')
    return chunks


def _damaged(path: str, index: Any, error: Exception) -> str:
    return (f'{path}: chunk at byte {index.chunk_start_offset} (messages '
            f'{index.message_start_time * 1e-9:.9g}-{index.message_end_time * 1e-9:.9g} s '
            f'log time) is damaged ({error.__class__.__name__}: {error}): skipped')


def _iter_indexed(f, path: str, summary, wanted: dict, warnings: list[str],
                  log_time_order: bool) -> Iterator:
    """Messages of the `wanted` channels, walking each chunk's records with struct.

    The mcap library's summary gives the chunk offsets; records inside a chunk are walked by
    hand because the generic record parser costs ~10 us per message (benchmarks/bench_logs.py).
    """
    import zstandard
    decompressor = zstandard.ZstdDecompressor()
    key = ((lambda c: (c.message_start_time, c.chunk_start_offset)) if log_time_order
           else (lambda c: c.chunk_start_offset))
    pending: list = []  # log-time order: messages not yet due (a heap)
    for index in sorted(_chunks(path, summary, warnings), key=key):
        if log_time_order:
            while pending and pending[0][0] < index.message_start_time:
                yield heapq.heappop(pending)[2]
        try:
            records = chunk_records(f, index, decompressor)
            out = walk_messages(records, wanted)
        except Exception as error:  # zstd, lz4, struct, truncation: skip this chunk only
            warnings.append(_damaged(path, index, error))
            continue
        if log_time_order:
            for n, item in enumerate(out):
                heapq.heappush(pending, (item[2], index.chunk_start_offset + n, item))
        else:
            yield from out
    while pending:
        yield heapq.heappop(pending)[2]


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


def read_metadata(path: str, warnings: Optional[list[str]] = None) -> dict:
    """The `friction_osc_ros` metadata record of a log ({} if absent or unreadable).

    From the summary's index when there is one; else from a scan (the recorder writes the record
    first, so a killed recorder's file still has it). A record the summary lists but that cannot
    be read, or a scan that fails before any record, is said in `warnings`; a log without the
    record (another recorder's) is not.
    """
    damaged = f'{path}: the friction_osc_ros metadata record (parameters, units) is damaged'
    try:
        with open(path, 'rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None:
                listed = any(index.name == 'friction_osc_ros'
                             for index in summary.metadata_indexes)
                if not listed:
                    return {}
                try:
                    for metadata in reader.iter_metadata():
                        if metadata.name == 'friction_osc_ros':
                            return dict(metadata.metadata)
                except Exception:  # listed but unreadable: the scan may still find it
                    pass
    except Exception:  # no usable summary: scan from the start
        pass
    try:
        with open(path, 'rb') as f:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Metadata) and record.name == 'friction_osc_ros':
                    return dict(record.metadata)
    except Exception:  # damaged before the record: no metadata
        if warnings is not None:
            warnings.append(f'{damaged}: read without it')
        return {}
    return {}


def params_from_metadata(metadata: dict) -> Optional[OscillatorParams]:
    """The OscillatorParams recorded in the metadata, or None."""
    if 'parameters' not in metadata:
        return None
    values = json.loads(metadata['parameters'])
    return OscillatorParams(**{k: v for k, v in values.items() if k in FIELD_NAMES})


def load_log(path: str, time_base: str = 'log', start: Optional[float] = None,
             end: Optional[float] = None, progress: Optional[Callable] = None,
             ground_truth: bool = False) -> LogData:
    """Read states (joint_states), stick flags, events and (LuGre) bristle deflections of a log.

    Parameters
    ----------
    path : str
        MCAP file.
    ground_truth : bool
        Read the exact state (`ground_truth/joint_states`) instead of what the sensors measured
        (`joint_states`; the two are equal without sensor realism).
    time_base : {'log', 'header'}
        Message log time, or the header stamp of each message.
    start, end : float, optional
        Time window [s] relative to the time origin.
    progress : callable, optional
        Called with the total message count (None if unknown), then with each chunk of
        progress as ``progress(n)`` messages read.

    Raises
    ------
    LogError
        Not an MCAP file, unreadable, or without any state message.
    """
    state_role = table.GROUND_TRUTH if ground_truth else table.JOINT_STATES
    if time_base not in TIME_BASES:
        raise ValueError(f'`time_base` must be one of {TIME_BASES}, got {time_base!r}.')
    warnings: list[str] = []
    metadata = read_metadata(path, warnings)
    columns = _Columns(state_role, time_base, warnings)
    with _open(path) as f:
        summary = _summary(f, path, [])
        if summary is not None:
            _load_indexed(f, path, summary, columns, warnings, progress)
    if summary is None:  # no usable summary: the streaming scan (it says so in `warnings`)
        for message in iter_messages(path, _is_loaded, warnings, progress=progress):
            columns.message(*message)
    stamps, x, v, eff, stick_t, stick_v = columns.arrays()
    events = columns.events
    if not len(stamps):
        raise LogError(f'{path}: no {state_role.name} messages (is this a friction_osc_ros '
                       'log?)')
    if (np.diff(stamps) < 0).any():  # out of order in the file: sort (stable)
        order = np.argsort(stamps, kind='stable')
        stamps, x, v, eff = stamps[order], x[order], v[order], eff[order]
    stamps_ns, xs, vs, fs = stamps, x, v, eff
    origin = int(metadata.get('time_origin_ns', stamps_ns[0]))
    t = (stamps_ns - origin) * 1e-9
    stick = _stick_at(stamps_ns, stick_t, stick_v)
    names = channels(path, [])
    bristle = _bristle_at(path, names, stamps_ns, warnings)
    params = params_from_metadata(metadata)
    belt = _belt_at(path, names, stamps_ns, params, metadata, warnings)
    del stamps_ns
    mask: Any = slice(None)  # no copies without a window
    if start is not None or end is not None:
        inside = np.ones(len(t), dtype=bool)
        if start is not None:
            inside &= t >= start
        if end is not None:
            inside &= t <= end
        mask = inside
    ev = [Event((ns - origin) * 1e-9, kind, p0, v0) for ns, kind, p0, v0 in sorted(events)]
    ev = [e for e in ev if (start is None or e.t >= start) and (end is None or e.t <= end)]
    if not len(t[mask]):
        raise LogError(f'{path}: no states in the time window [{start}, {end}] s')
    return LogData(t[mask], xs[mask], vs[mask], fs[mask], stick[mask], ev, params, metadata,
                   list(dict.fromkeys(warnings)),  # each read of a damaged file says it once
                   None if bristle is None else bristle[mask],
                   None if belt is None else belt[mask])


def _bristle_at(path: str, names: Iterable[str], stamps: np.ndarray,
                warnings: list[str]) -> Optional[np.ndarray]:
    """z [m] at the state stamps (the recorder logs both at the state's time), or None."""
    found = [t for t in names if role(t) is table.BRISTLE_DEFLECTION]
    if not found:
        return None
    times, values = read_series(path, found[0], warnings)
    if not len(times):
        return None
    return np.interp(stamps, times, values)


def _belt_at(path: str, names: Iterable[str], stamps: np.ndarray,
             params: Optional[OscillatorParams], metadata: dict,
             warnings: list[str]) -> Optional[np.ndarray]:
    """The belt speed v0 [m/s] in effect at each state stamp, or None if unknown.

    From `base_velocity/state` (the belt speed the plant publishes every step); for a log
    without it, from the recorded `base_velocity` commands the plant would accept (finite,
    within max_base_velocity), held from the model's v0 on.
    """
    initial = params.base_velocity if params is not None else None
    by_role = {role(t): t for t in names}
    if table.BELT_SPEED in by_role:
        times, values = read_series(path, by_role[table.BELT_SPEED], warnings)
    elif table.BASE_VELOCITY in by_role:
        times, values = read_series(path, by_role[table.BASE_VELOCITY], warnings)
        limit = json.loads(metadata.get('parameters', '{}')).get('max_base_velocity', np.inf)
        keep = np.isfinite(values) & (np.abs(values) <= limit)
        times, values = times[keep], values[keep]
    else:
        times = values = np.empty(0)
    if not len(times):
        return None if initial is None else np.full(len(stamps), initial)
    return held_at(times, values, stamps, np.nan if initial is None else initial)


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


def _float64(data: bytes) -> float:
    value = float64_value(data)
    if value is None:
        raise CdrError('not a std_msgs/Float64')
    return value


def step_lateness(path: str) -> np.ndarray:
    """Every realtime step's lateness [s] in a log (its `~/timing` channel; empty if none).

    `np.histogram(step_lateness(path), bins=...)` is the run's lateness histogram; the log's
    `friction_osc_ros_timing` metadata record has its percentiles.
    """
    names = [t for t in channels(path, []) if role(t) is table.TIMING]
    if not names:
        return np.empty(0)
    return read_series(path, names[0])[1]
