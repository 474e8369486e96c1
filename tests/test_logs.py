"""The log loader without ROS, on MCAP files built in memory: exact values, damage, no repeats."""
import subprocess
import sys

from mcap.reader import make_reader
from mcapfixtures import state_log
import numpy as np
import pytest

from friction_osc_ros.logs import iter_messages, load_log, LogError


def write(tmp_path, data: bytes, name='log.mcap'):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


def chunk_offsets(path):
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    return sorted((c.chunk_start_offset, c.chunk_length, c.message_start_time)
                  for c in summary.chunk_indexes)


def test_values_and_stick_flags_are_read_exactly(tmp_path):
    log = load_log(write(tmp_path, state_log(300)))
    k = np.arange(1, 301)
    np.testing.assert_array_equal(log.x, k)
    np.testing.assert_array_equal(log.v, 2.0 * k)
    np.testing.assert_array_equal(log.friction, 3.0 * k)
    np.testing.assert_array_equal(log.stick, k % 2 == 0)
    assert log.warnings == []


def test_a_corrupt_chunk_in_the_middle_is_skipped_once_with_a_warning(tmp_path):
    data = bytearray(state_log(500))
    path = write(tmp_path, bytes(data))
    offsets = chunk_offsets(path)
    start, length, _ = offsets[len(offsets) // 2]
    for i in range(start + 60, start + length - 8, 7):  # damage the compressed body
        data[i] ^= 0xFF
    path = write(tmp_path, bytes(data), 'damaged.mcap')
    log = load_log(path)
    assert len(np.unique(log.t)) == len(log.t), 'a message was yielded twice'
    assert 300 < len(log.t) < 500
    assert log.x[0] == 1 and log.x[-1] == 500  # data on both sides of the damage
    assert any('damaged' in w and 'skipped' in w for w in log.warnings), log.warnings


def test_a_file_without_summary_is_scanned_up_to_the_damage(tmp_path):
    data = bytearray(state_log(500, finish=False))
    path = write(tmp_path, bytes(data))
    data[len(data) // 2:len(data) // 2 + 40] = b'\xff' * 40
    path = write(tmp_path, bytes(data), 'killed.mcap')
    log = load_log(path)
    assert len(np.unique(log.t)) == len(log.t)
    assert 10 < len(log.t) < 500
    np.testing.assert_array_equal(log.x, np.arange(1, len(log.t) + 1))
    assert any('summary' in w for w in log.warnings)


@pytest.mark.parametrize('content', [b'\x89MCAP0\r\n', b'\x89MCAP0\r\n' + b'\0' * 3, b'',
                                     b'not an mcap file at all'])
def test_unreadable_files_give_one_line_errors(tmp_path, content):
    path = write(tmp_path, content)
    with pytest.raises(LogError):
        load_log(path)
    result = subprocess.run([sys.executable, '-m', 'friction_osc_ros.plotting.cli', path,
                             '-o', str(tmp_path / 'out.png'), '--no-progress'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr + result.stdout
    assert len((result.stderr + result.stdout).strip().splitlines()) == 1


def test_iter_messages_in_log_time_order_and_filtered(tmp_path):
    path = write(tmp_path, state_log(200))
    items = list(iter_messages(path, ['/joint_states'], log_time_order=True))
    assert [t for _, _, t, _ in items] == [k * 1_000_000 for k in range(1, 201)]
    assert {topic for topic, _, _, _ in items} == {'/joint_states'}


@pytest.mark.parametrize('plots, code, warned', [('poincare', 2, True),
                                                 ('phase,poincare', 0, True),
                                                 (None, 0, False)])
def test_no_poincare_panel_for_an_unforced_run(tmp_path, plots, code, warned):
    path = write(tmp_path, state_log(300))  # no drive (no parameters recorded at all)
    args = [sys.executable, '-m', 'friction_osc_ros.plotting.cli', path, '--no-progress',
            '-o', str(tmp_path / 'out.png')] + ([] if plots is None else ['--plots', plots])
    result = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert result.returncode == code, result.stderr
    assert ('Poincare section is omitted' in result.stderr) == warned, result.stderr


def test_bulk_decoding_gives_the_arrays_of_the_per_message_path(tmp_path, monkeypatch):
    import io

    from mcap.writer import CompressionType, Writer
    from mcapfixtures import bool_cdr, joint_state_cdr, JOINT_STATE_DEF

    import friction_osc_ros.logs as logs
    out = io.BytesIO()
    writer = Writer(out, chunk_size=2048, compression=CompressionType.ZSTD)
    writer.start(profile='ros2', library='tests')
    js = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg', JOINT_STATE_DEF.encode())
    bs = writer.register_schema('std_msgs/msg/Bool', 'ros2msg', b'bool data\n')
    joint = writer.register_channel('/joint_states', 'cdr', js)
    stick = writer.register_channel('/stick', 'cdr', bs)
    for k in range(1, 400):
        ns = k * 1_000_000
        # some chunks mix layouts (another joint name, a frame_id): the per-message fallback
        name, frame = ('mass', '') if k % 97 else ('slider_joint', 'base')
        writer.add_message(joint, ns, joint_state_cdr(ns - 7, [name], [k * 0.5], [-k * 1.0],
                                                      [k * 0.25], frame), ns)
        writer.add_message(stick, ns, bool_cdr(k % 3 == 0), ns)
    writer.finish()
    path = tmp_path / 'mixed.mcap'
    path.write_bytes(out.getvalue())
    for time_base in ('log', 'header'):
        bulk = load_log(str(path), time_base=time_base)
        with monkeypatch.context() as patch:
            patch.setattr(logs, '_summary', lambda f, p, w: None)
            scanned = load_log(str(path), time_base=time_base)
        for name in ('t', 'x', 'v', 'friction', 'stick'):
            np.testing.assert_array_equal(getattr(bulk, name), getattr(scanned, name))
        assert len(bulk.t) == 399 and bulk.warnings == []


def _tampered_log(tamper) -> bytes:
    """A finished log whose chunk indexes `tamper(list)` edits before the summary is written."""
    import io

    from mcap.writer import CompressionType, Writer
    from mcapfixtures import joint_state_cdr, JOINT_STATE_DEF
    out = io.BytesIO()
    writer = Writer(out, chunk_size=2048, compression=CompressionType.ZSTD)
    writer.start(profile='ros2', library='tests')
    schema = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg',
                                    JOINT_STATE_DEF.encode())
    joint = writer.register_channel('/joint_states', 'cdr', schema)
    for k in range(1, 301):
        writer.add_message(joint, k * 1_000_000, joint_state_cdr(
            k * 1_000_000, ['mass'], [k], [2.0 * k], [3.0 * k]), k * 1_000_000)
    tamper(writer._Writer__chunk_indices)
    writer.finish()
    return out.getvalue()


def test_a_chunk_the_summary_lists_twice_is_read_once(tmp_path):
    path = tmp_path / 'twice.mcap'
    path.write_bytes(_tampered_log(lambda chunks: chunks.append(chunks[0])))
    log = load_log(str(path))
    assert len(log.t) == 300 and len(set(log.t)) == 300
    assert any('more than once' in w for w in log.warnings)


def test_message_indexes_that_point_at_the_wrong_chunk_skip_it_with_a_warning(tmp_path):
    from dataclasses import replace

    def swap(chunks):  # the first chunk's index names the second chunk's message indexes
        chunks[0] = replace(chunks[0], message_index_offsets=chunks[1].message_index_offsets)

    path = tmp_path / 'wrong.mcap'
    path.write_bytes(_tampered_log(swap))
    log = load_log(str(path))  # no IndexError
    assert 0 < len(log.t) < 300 and any('damaged' in w for w in log.warnings)


def test_a_decompression_bomb_is_refused_without_decompressing_it():
    """A chunk that claims 64 MiB from a few kB of zstd is refused before it is decompressed;
    an ordinary chunk (compressed 3-20x) still reads."""
    import io
    from types import SimpleNamespace

    from mcap.data_stream import RecordBuilder
    from mcap.exceptions import McapError
    from mcap.records import Chunk
    import zstandard

    from friction_osc_ros.wire.mcap import chunk_records

    def chunk_file(records: bytes, claimed: int) -> tuple[io.BytesIO, SimpleNamespace]:
        builder = RecordBuilder()
        Chunk(compression='zstd', data=zstandard.ZstdCompressor().compress(records),
              message_start_time=0, message_end_time=0, uncompressed_crc=0,
              uncompressed_size=claimed).write(builder)
        data = builder.end()
        return io.BytesIO(data), SimpleNamespace(chunk_start_offset=0, chunk_length=len(data))

    zeros = bytes(64 << 20)
    f, index = chunk_file(zeros, len(zeros))
    with pytest.raises(McapError, match='bomb'):
        chunk_records(f, index, zstandard.ZstdDecompressor())
    ordinary = bytes(range(256)) * 4096  # 1 MiB that zstd compresses well, but not absurdly
    f, index = chunk_file(ordinary, len(ordinary))
    assert chunk_records(f, index, zstandard.ZstdDecompressor()) == ordinary
