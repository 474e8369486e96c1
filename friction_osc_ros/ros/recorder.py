"""MCAP recording in rosbag2's layout (storage plugin mcap, Jazzy), off the real-time loop.

The loop appends messages to a bounded deque (no lock, no wake-up per message: 0.06 us against
queue.Queue's 2.66 us put and get, bench_logs); a writer thread drains it, serializes message
objects with rclpy's own CDR serializer and writes them with `mcapwriter.FastMcapWriter` (the
`mcap` library's records, zstd chunks, a one-pack message path). Chunks are closed at least every
`FLUSH_PERIOD` seconds of wall time, so a killed process (SIGKILL) loses at most that much;
`close()` drains the queue and writes the summary, statistics and rosbag2's metadata record.

Beside a realtime loop the writer holds the GIL only while the loop sleeps (`pacing.LoopWindow`):
it writes in pieces that end before the loop's next deadline by their measured cost, so the loop
does not wake up into a writer holding the GIL (measured in-process: docs/hil.md). A loop that
never leaves it room delays a piece by at most PATIENCE.

A write that fails (a full disk) stops the recording, not the plant: `error` says why, every
message from then on is counted in `dropped`, and the file keeps every chunk written before
(readable by a forward scan; `friction_osc_ros.logs.load_log` does that).
"""
from collections import deque
from dataclasses import dataclass
import json
import math
import os
import threading
import time
from typing import Any, Optional

from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
import yaml

from .. import __version__
from ..scenario import Realism, Scenario
from ..wire.mcapwriter import FastMcapWriter
from . import parameters
from .msgdefs import message_definition, type_hash, type_name_of
from .pacing import LoopWindow
from .parameters import Settings
from .qos import offered_qos_yaml

#: Wall time [s] between chunk flushes: the most a SIGKILL can lose.
FLUSH_PERIOD = 0.1
#: Messages the writer may lag behind before new ones are dropped (and counted): bounds memory.
QUEUE_LIMIT = 200_000
#: Upper bound on a chunk's uncompressed size.
CHUNK_SIZE = 1 << 20
#: The writer's sleep [s] when it has drained everything (it polls: no wake-up per message;
#: at 0.02 s a plant at 1 kHz is written in batches of ~80 messages, not of a few).
WRITER_POLL = 0.02
#: Most messages written under one hold of the lock (between two looks at the flush time).
WRITE_BATCH = 1000
#: The fewest messages a piece waits a window for, the most a piece may wait for one
#: [s], and the margin [s] kept before the loop's deadline (its wake-up, the GIL's hand-over).
PIECE = 16
PATIENCE = 0.01
GUARD = 50e-6
ROSBAG2_LIBRARY = 'friction_osc_ros (mcap python, rosbag2 storage layout)'


@dataclass
class _Channel:
    id: int
    topic: str
    type_name: str
    qos_yaml: str
    count: int = 0


class McapRecorder:
    """Writes a rosbag2-compatible MCAP file; `write` is cheap and thread-safe.

    Parameters
    ----------
    path : str
        File to create; an existing file is never overwritten.
    metadata : dict of str to dict of str to str
        MCAP metadata records written at the start (e.g. the simulation parameters).
    window : LoopWindow, optional
        The realtime loop's sleeps: the writer's Python work goes in them.
    """

    def __init__(self, path: str, metadata: Optional[dict[str, dict[str, str]]] = None,
                 window: Optional[LoopWindow] = None) -> None:
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        self.path = path
        self._file = open(path, 'xb')  # 'x': refuse to overwrite
        self._writer = FastMcapWriter(self._file, chunk_size=CHUNK_SIZE)
        self._writer.start(profile='ros2', library=ROSBAG2_LIBRARY)
        for name, data in (metadata or {}).items():
            self._writer.add_metadata(name, data)
        self._writer.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._pending: deque = deque()
        self._stop = False
        self._lock = threading.Lock()
        self._first_ns: Optional[int] = None
        self._last_ns = 0
        #: Messages not known to be in the file: refused (queue full, after a failure or close)
        #: or lost in a write that failed (everything since the last successful flush).
        self.dropped = 0
        #: Messages known to be in the file (written and flushed).
        self.recorded = 0
        self._unflushed = 0
        #: Why recording stopped (a failed write), or None while it works.
        self.error: Optional[str] = None
        self._closed = False
        self._window = window or LoopWindow()
        self._message_cost = WorkCost()  # [s] a message
        self._flush_cost = WorkCost()  # [s] a chunk
        self._thread = threading.Thread(target=self._run, name='mcap-writer', daemon=True)
        self._thread.start()

    def add_topic(self, topic: str, message_class: type, qos: QoSProfile) -> None:
        """Declare a channel (absolute topic name) before writing to it."""
        type_name = type_name_of(message_class)
        with self._lock:
            if topic in self._channels:
                return
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding='ros2msg',
                    data=message_definition(type_name).encode())
            qos_yaml = offered_qos_yaml(qos)
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
                metadata={'offered_qos_profiles': qos_yaml,
                          'topic_type_hash': type_hash(type_name)})
            self._channels[topic] = _Channel(channel_id, topic, type_name, qos_yaml)

    def write(self, topic: str, message: Any, stamp_ns: int) -> None:
        """Queue `message` on `topic` with log_time = publish_time = `stamp_ns` (never blocks).

        `message` is a message object (serialized here, by rclpy) or its CDR bytes (as
        published: a message is then serialized once). After a failed write, after `close()`,
        or with the queue full, the message is counted in `dropped` instead.
        """
        if self._closed or self.error is not None or len(self._pending) >= QUEUE_LIMIT:
            self.dropped += 1
            return
        self._pending.append((topic, message, stamp_ns))

    def close(self, metadata: Optional[dict[str, dict[str, str]]] = None) -> None:
        """Drain the queue, write the summary and rosbag2's metadata record, close the file.

        `metadata` are records known only at the end (written before the summary).

        After a failed write only the file is closed: what was written stays as it is.
        """
        if self._closed:
            return
        self._closed = True
        self._stop = True  # the writer drains what is pending, then returns
        self._thread.join()
        try:
            if self.error is None:
                with self._lock:
                    for name, record in (metadata or {}).items():
                        self._writer.add_metadata(name, record)
                    self._writer.add_metadata('rosbag2',
                                              {'serialized_metadata': self._bag_metadata()})
                    self._writer.finish()
                    self._file.flush()
                    self.recorded, self._unflushed = self.recorded + self._unflushed, 0
        except OSError as error:
            self._fail(error)
        finally:
            try:
                self._file.close()
            except OSError as error:  # the last buffered bytes did not fit either
                self._fail(error)

    def _fail(self, error: OSError) -> None:
        if self.error is None:
            self.error = f'writing {self.path} failed: {error.strerror or error}'
        self.dropped, self._unflushed = self.dropped + self._unflushed, 0

    def _run(self) -> None:
        next_flush = time.monotonic() + FLUSH_PERIOD
        pending = self._pending
        while True:
            idle = not pending
            if idle:
                if self._stop:
                    return
                time.sleep(WRITER_POLL)
            if self.error is not None:
                while pending:
                    pending.popleft()
                    self.dropped += 1
                continue
            try:
                if not idle:
                    self._write_queued(pending)
                if time.monotonic() >= next_flush:
                    self._wait_for_slack(self._flush_cost.estimate)
                    started = time.perf_counter()
                    with self._lock:
                        self._writer.flush()  # closes the chunk and flushes the file
                        self.recorded, self._unflushed = self.recorded + self._unflushed, 0
                    self._flush_cost.add(time.perf_counter() - started)
                    next_flush = time.monotonic() + FLUSH_PERIOD
            except OSError as error:  # ENOSPC, EIO...: stop recording, keep the plant running
                self._fail(error)

    def _wait_for_slack(self, cost: float) -> bool:
        """Wait for the loop's window to hold work of `cost` s (not when draining at close)."""
        return self._stop or self._window.wait_for_slack(cost + GUARD, PATIENCE)

    def _write_queued(self, pending: deque) -> None:
        """Write up to WRITE_BATCH queued messages in pieces, each in the loop's window.

        A piece is what fits in the window (at least PIECE messages): few holds of the GIL,
        each a chance for the load to preempt its holder. A piece that found no window writes
        the rest of the batch at once (a loop that never sleeps long enough does not make the
        queue overflow).
        """
        gated, left = True, min(len(pending), WRITE_BATCH)
        while left > 0:
            cost, n = self._message_cost.estimate, left
            if gated:
                gated = self._wait_for_slack(min(left, PIECE) * cost)
                room = self._window.room()  # (inf: no paced loop; <= 0: closing)
                if gated and 0.0 < room < math.inf:
                    n = min(left, max(PIECE, int((room - GUARD) / cost) if cost > 0 else 0))
            started = time.perf_counter()
            self._write_piece(pending, n)
            self._message_cost.add((time.perf_counter() - started) / n)
            left -= n

    def _write_piece(self, pending: deque, n: int) -> None:
        """Write `n` queued messages, holding the lock once.

        (`add_topic` may register a channel from another thread meanwhile.)
        """
        channels, add_message = self._channels, self._writer.add_message
        first, last = self._first_ns, self._last_ns
        try:
            with self._lock:
                for _ in range(n):
                    topic, message, stamp_ns = pending.popleft()
                    channel = channels.get(topic)
                    if channel is None:
                        self.dropped += 1
                        continue
                    data = message if isinstance(message, bytes) else serialize_message(message)
                    self._unflushed += 1  # from here on, it is in the file only after a flush
                    add_message(channel.id, stamp_ns, data, stamp_ns, channel.count)
                    channel.count += 1
                    if first is None or stamp_ns < first:
                        first = stamp_ns
                    if stamp_ns > last:
                        last = stamp_ns
        finally:
            self._first_ns, self._last_ns = first, last

    def _bag_metadata(self) -> str:
        """rosbag2's BagMetadata (version 9) as YAML, as the mcap storage plugin stores it."""
        start = self._first_ns or 0
        topics = [{'topic_metadata': {'name': c.topic, 'type': c.type_name,
                                      'serialization_format': 'cdr',
                                      # Jazzy (metadata version 9): a sequence of profiles
                                      'offered_qos_profiles': yaml.safe_load(c.qos_yaml),
                                      'type_description_hash': type_hash(c.type_name)},
                   'message_count': c.count} for c in self._channels.values()]
        meta = {'rosbag2_bagfile_information': {
            'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': max(self._last_ns - start, 0)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(c.count for c in self._channels.values()),
            'topics_with_message_count': topics, 'compression_format': '',
            'compression_mode': '', 'relative_file_paths': [os.path.basename(self.path)],
            'files': [{'path': os.path.basename(self.path),
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': max(self._last_ns - start, 0)},
                       'message_count': sum(c.count for c in self._channels.values())}],
            'custom_data': {}, 'ros_distro': 'jazzy'}}
        return yaml.safe_dump(meta, sort_keys=False)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {c.topic: c.count for c in self._channels.values()}


class WorkCost:
    """A running estimate [s] of a piece of work's duration: a decaying peak of the measured.

    A window is judged against the long pieces, not the mean one. Each duration counts at most
    CAP times the estimate (a piece the loop preempted, a VM stall, do not make the next pieces
    look too big for any window); the peak decays by DECAY a piece.
    """

    DECAY, CAP = 0.02, 2.0

    def __init__(self) -> None:
        self.estimate = 0.0

    def add(self, duration: float) -> None:
        """One measured duration [s]."""
        if self.estimate <= 0.0:
            self.estimate = duration
            return
        self.estimate = max(min(duration, self.CAP * self.estimate),
                            self.estimate * (1.0 - self.DECAY))


def plant_metadata(s: Settings, *, origin_ns: int, node: str,
                   realism: Optional[Realism] = None,
                   scenario: Optional[Scenario] = None) -> dict[str, dict[str, str]]:
    """The `friction_osc_ros` metadata record of a plant's log (sim_node's, an in-process run's).

    Parameters and units (JSON, every sim_node parameter), the version, time mode, engine, time
    origin, joint name, node; with realism or a scenario its name, sensors, actuator and the
    seed its random streams really use.
    """
    extra = {'package_version': __version__, 'time_mode': s.time_mode, 'engine': s.engine,
             'time_origin_ns': str(origin_ns), 'joint_name': s.joint_name, 'node': node,
             'scenario': scenario.name if scenario is not None else '',
             'scenario_fingerprint': scenario.fingerprint() if scenario is not None else '',
             # what ran: a scenario's plant steps on the wall clock with realtime timing
             'controller_timing': scenario.controller_timing if scenario is not None else '',
             'controller': s.controller_name}
    seeded = scenario or realism
    if seeded is not None:
        extra['seed'] = str(seeded.seed if s.seed < 0 else s.seed)
        extra['sensors'] = json.dumps({k: repr(v) for k, v in seeded.sensors.items()},
                                      sort_keys=True)
        extra['actuator'] = repr(seeded.actuator)
    return {'friction_osc_ros': {
        'parameters': json.dumps(parameters.settings_values(s), sort_keys=True),
        'units': json.dumps(parameters.units(), sort_keys=True), **extra}}
