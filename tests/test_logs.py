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
