"""The recorder on its own: a failing disk, a full queue, close after failure (no DDS)."""
import errno
import os
import subprocess
import sys
import time

from mcap.opcode import Opcode
import numpy as np
import pytest
from std_msgs.msg import Float64

from friction_osc_ros.logs import load_log
from friction_osc_ros.ros import recorder as recorder_module
from friction_osc_ros.ros.qos import topic_qos
from friction_osc_ros.ros.recorder import McapRecorder
from friction_osc_ros.wire.mcap import MESSAGE_RECORD


class FailingStream:
    """A file that takes `budget` bytes, then fails as a full disk does."""

    def __init__(self, stream, budget):
        self.stream, self.budget = stream, budget

    def write(self, data):
        if self.budget < len(data):
            raise OSError(errno.ENOSPC, 'No space left on device')
        self.budget -= len(data)
        return self.stream.write(data)

    def __getattr__(self, name):
        return getattr(self.stream, name)


def test_a_failed_write_stops_recording_counts_drops_and_close_does_not_raise(tmp_path):
    path = tmp_path / 'x.mcap'
    rec = McapRecorder(str(path), {'friction_osc_ros': {'parameters': '{}'}})
    rec.add_topic('/joint_states_like', Float64, topic_qos())
    rec._writer._stream = FailingStream(rec._file, 20_000)  # fault injection
    for k in range(30_000):
        rec.write('/joint_states_like', Float64(data=float(k)), k * 1_000_000)
    rec._thread.join(timeout=0.5)
    rec.close()
    assert rec.error is not None and 'No space left' in rec.error
    assert rec.dropped > 0
    assert rec.recorded < 30_000 and rec.recorded + rec.dropped == 30_000
    rec.write('/joint_states_like', Float64(data=1.0), 0)  # after close: counted, no error
    assert path.stat().st_size > 0


def test_the_queue_is_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(recorder_module, 'QUEUE_LIMIT', 10)
    rec = McapRecorder(str(tmp_path / 'q.mcap'))
    rec.add_topic('/a', Float64, topic_qos())
    with rec._lock:  # hold the writer thread: the queue fills
        for k in range(100):
            rec.write('/a', Float64(data=float(k)), k)
        assert rec.dropped >= 89
    rec.close()
    assert rec.recorded + rec.dropped == 100 and rec.recorded == rec.counts['/a']


def _record_states(path, n, metadata=None):
    """A closed recording of n joint states at x = 1, 2, ..., n."""
    from sensor_msgs.msg import JointState
    rec = McapRecorder(str(path), metadata)
    rec.add_topic('/joint_states', JointState, topic_qos())
    for k in range(1, n + 1):
        msg = JointState(name=['mass'], position=[k * 1.0], velocity=[0.0], effort=[0.0])
        msg.header.stamp.nanosec = k * 1000
        rec.write('/joint_states', msg, k * 1000)
    rec.close()
    return rec


def test_the_writer_writes_while_the_loop_sleeps_and_never_starves(tmp_path, monkeypatch):
    """Beside a working loop nothing is written (within the patience); its next sleep lets the
    writer go; a loop that never sleeps long enough still gets everything recorded."""
    from friction_osc_ros.ros.pacing import LoopWindow
    monkeypatch.setattr(recorder_module, 'PATIENCE', 30.0)
    window = LoopWindow()
    window.working()
    rec = McapRecorder(str(tmp_path / 'w.mcap'), window=window)
    rec.add_topic('/x', Float64, topic_qos())
    for k in range(100):
        rec.write('/x', Float64(data=float(k)), k)
    time.sleep(0.3)
    assert len(rec._pending) == 100  # the loop works: nothing written
    window.sleeping_until(time.monotonic() + 1.0)
    deadline = time.monotonic() + 5.0
    while rec._pending and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not rec._pending
    rec.close()
    assert rec.recorded == 100 and rec.dropped == 0
    # A loop that works all the time: each batch waits PATIENCE at most, then goes.
    monkeypatch.setattr(recorder_module, 'PATIENCE', 0.01)
    window.working()
    rec = McapRecorder(str(tmp_path / 'starved.mcap'), window=window)
    rec.add_topic('/x', Float64, topic_qos())
    for k in range(20_000):
        rec.write('/x', Float64(data=float(k)), k)
    deadline = time.monotonic() + 5.0  # written beside the loop, not only by close's drain
    while rec._pending and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not rec._pending
    rec.close()
    assert rec.recorded == 20_000 and rec.dropped == 0


def test_work_cost_follows_the_long_pieces_and_forgets_a_stall():
    cost = recorder_module.WorkCost()
    for duration in (1e-4, 2e-4, 1e-4, 1e-4):
        cost.add(duration)
    assert cost.estimate == pytest.approx(2e-4 * 0.98 ** 2)  # the peak, decaying
    cost.add(1.0)  # a VM stall counts as twice the estimate at most
    assert cost.estimate == pytest.approx(2 * 2e-4 * 0.98 ** 2)
    for _ in range(200):
        cost.add(1e-4)
    assert cost.estimate == pytest.approx(1e-4)


def test_a_finalised_file_reads_back(tmp_path):
    path = tmp_path / 'ok.mcap'
    rec = _record_states(path, 100)
    log = load_log(str(path))
    assert rec.error is None and log.warnings == [] and list(log.x) == [float(k)
                                                                        for k in range(1, 101)]


def _write_both(tmp_path, messages, chunk_size):
    """The same calls through FastMcapWriter and mcap's Writer; the two paths."""
    from mcap.writer import CompressionType, Writer

    from friction_osc_ros.wire.mcapwriter import FastMcapWriter
    paths = []
    for name, make in (('fast', lambda f: FastMcapWriter(f, chunk_size=chunk_size)),
                       ('mcap', lambda f: Writer(f, chunk_size=chunk_size,
                                                 compression=CompressionType.ZSTD))):
        path = tmp_path / f'{name}.mcap'
        with open(path, 'wb') as f:
            writer = make(f)
            writer.start(profile='ros2', library='test')
            writer.add_metadata('first', {'a': '1'})
            schema = writer.register_schema(name='std_msgs/msg/Float64', encoding='ros2msg',
                                            data=b'float64 data')
            channels = [writer.register_channel(topic=f'/t{c}', message_encoding='cdr',
                                                schema_id=schema, metadata={'c': str(c)})
                        for c in range(3)]
            for k, (channel, log_time, data) in enumerate(messages):
                writer.add_message(channel_id=channels[channel], log_time=log_time, data=data,
                                   publish_time=log_time + 1, sequence=k)
                if k == len(messages) // 2:
                    writer.flush()
            writer.add_metadata('last', {'b': '2'})
            writer.finish()
        paths.append(path)
    return paths


def test_the_fast_mcap_writer_writes_what_the_mcap_library_writes(tmp_path):
    """Schemas, channels, messages (with out-of-order log times), metadata, statistics and the
    indexes read back through mcap's indexed and forward-scan readers as from mcap's Writer."""
    from mcap.reader import make_reader, NonSeekingReader
    rng = np.random.default_rng(3)
    messages = [(int(rng.integers(3)), int(t), rng.bytes(int(rng.integers(0, 300))))
                for t in rng.permutation(5000) * 1000 + 10**18]
    fast, reference = _write_both(tmp_path, messages, chunk_size=64 * 1024)

    def contents(path, reader_class):
        with open(path, 'rb') as f:
            reader = reader_class(f)
            summary = reader.get_summary() if reader_class is not NonSeekingReader else None
            rows = [(c.topic, c.metadata, s.name, s.data, m.log_time, m.publish_time,
                     m.sequence, m.data)
                    for s, c, m in reader.iter_messages(log_time_order=False)]
            metadata = [(m.name, m.metadata) for m in reader.iter_metadata()] \
                if reader_class is not NonSeekingReader else None
        return rows, metadata, summary

    for reader_class in (make_reader, NonSeekingReader):
        rows_fast, meta_fast, summary_fast = contents(fast, reader_class)
        rows_ref, meta_ref, summary_ref = contents(reference, reader_class)
        assert sorted(rows_fast, key=lambda r: r[6]) == sorted(rows_ref, key=lambda r: r[6])
        assert len(rows_fast) == len(messages)
        assert meta_fast == meta_ref
        if summary_fast is not None:
            a, b = summary_fast.statistics, summary_ref.statistics
            assert (a.message_count, a.message_start_time, a.message_end_time,
                    a.channel_message_counts, a.metadata_count, a.schema_count,
                    a.channel_count) == (b.message_count, b.message_start_time,
                                         b.message_end_time, b.channel_message_counts,
                                         b.metadata_count, b.schema_count, b.channel_count)
            assert len(summary_fast.chunk_indexes) > 2
    # In log-time order through the chunk and message indexes, as a player reads it.
    with open(fast, 'rb') as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=True)]
    assert times == sorted(t for _, t, _ in messages)
    # Each message index, as the library parses it, points at its messages in the chunk before.
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader
    import zstandard
    checked = 0
    with open(fast, 'rb') as f:
        for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(record, Chunk):
                assert record.compression in ('zstd', '')
                if record.compression:
                    assert len(record.data) < record.uncompressed_size
                    chunk = zstandard.decompress(record.data)
                else:
                    chunk = record.data
            elif isinstance(record, MessageIndex):
                for log_time, offset in record.records:
                    opcode, _, channel, _, stamp, _ = MESSAGE_RECORD.unpack_from(chunk, offset)
                    assert (opcode, channel, stamp) == (Opcode.MESSAGE, record.channel_id,
                                                        log_time)
                    checked += 1
    assert checked == len(messages)


def test_a_chunk_zstd_would_not_shrink_is_stored_raw(tmp_path):
    """A flush that closes a chunk of one short message (a stop, a periodic flush on a loaded
    machine): zstd would grow it, which MCAP doctor warns of (CHUNK_COMPRESSION_INEFFICIENT)."""
    from mcap.reader import make_reader

    from friction_osc_ros.wire.mcapwriter import FastMcapWriter
    path = tmp_path / 'small.mcap'
    with open(path, 'wb') as f:
        writer = FastMcapWriter(f)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(name='std_msgs/msg/Float64', encoding='ros2msg',
                                        data=b'float64 data')
        channel = writer.register_channel(topic='/t', message_encoding='cdr', schema_id=schema,
                                          metadata={})
        start = 1_766_590_000_123_456_789  # a wall-clock stamp (ns): its bytes do not repeat
        writer.add_message(channel_id=channel, log_time=start, publish_time=start,
                           data=b'\x00\x01\x00\x00' + np.random.default_rng(1).bytes(16))
        writer.flush()
        for k in range(2000):  # a chunk that shrinks stays zstd
            writer.add_message(channel_id=channel, log_time=start + 10 + k,
                               data=b'\x00\x01\x00\x00' + bytes(8), publish_time=start + 10 + k)
        writer.finish()
    with open(path, 'rb') as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        assert [c.compression for c in chunks] == ['', 'zstd']
        assert chunks[0].compressed_size == chunks[0].uncompressed_size
        assert [m.log_time - start for _, _, m in reader.iter_messages()] == \
            [0] + list(range(10, 2010))
    doctor = os.path.join(os.path.dirname(sys.executable), 'pymcap-cli')
    result = subprocess.run([doctor, 'doctor', str(path)], capture_output=True, text=True,
                            timeout=120)
    text = ' '.join((result.stdout + result.stderr).split())
    assert result.returncode == 0 and 'passed MCAP doctor checks' in text, text


def test_a_damaged_metadata_record_is_reported_and_the_states_still_load(tmp_path):
    """The parameters record sits before the chunks: a log damaged there loads with a warning
    (and no parameters), not silently without them."""
    from mcap.reader import make_reader
    path = tmp_path / 'm.mcap'
    _record_states(path, 50, {'friction_osc_ros': {'parameters': '{"mass": 2.0}'}})
    assert load_log(str(path)).params.mass == 2.0
    with open(path, 'rb') as f:
        index = next(i for i in make_reader(f).get_summary().metadata_indexes
                     if i.name == 'friction_osc_ros')
    data = bytearray(path.read_bytes())
    data[index.offset:index.offset + index.length] = b'\xa5' * index.length  # same length
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    log = load_log(str(damaged))
    assert log.params is None and list(log.x) == [float(k) for k in range(1, 51)]
    assert any('metadata record' in w and 'damaged' in w for w in log.warnings), log.warnings
