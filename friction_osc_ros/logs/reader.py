"""Reading MCAP logs record by record: channels, messages, series, metadata (no ROS).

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
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
import numpy as np

from ..dynamics import OscillatorParams, Trajectory
from ..dynamics.params import FIELD_NAMES
from ..wire import topics as table
from ..wire.cdr import (
    CdrError,
    float64_value,
    parse_joint_state,
    parse_wrench_force_x,
)
from ..wire.mcap import (
    chunk_records,
    unique_chunks,
    walk_messages,
)
from ..wire.topics import role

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

    The value is force.x of a WrenchStamped, twist.linear.x of a TwistStamped, data of a
    Float64, position[0] of a JointState.
    """
    readers = {'geometry_msgs/msg/WrenchStamped': lambda d: parse_wrench_force_x(d)[1],
               'geometry_msgs/msg/TwistStamped': lambda d: parse_wrench_force_x(d)[1],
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


def read_metadata(path: str, warnings: Optional[list[str]] = None,
                  name: str = 'friction_osc_ros') -> dict:
    """The `friction_osc_ros` metadata record of a log, or record `name` ({} if absent).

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
                listed = any(index.name == name
                             for index in summary.metadata_indexes)
                if not listed:
                    return {}
                try:
                    for metadata in reader.iter_metadata():
                        if metadata.name == name:
                            return dict(metadata.metadata)
                except Exception:  # listed but unreadable: the scan may still find it
                    pass
    except Exception:  # no usable summary: scan from the start
        pass
    try:
        with open(path, 'rb') as f:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Metadata) and record.name == name:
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
