"""MCAP recording: three independent readers, signals, damage, replay, the plot tool."""
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys

from conftest import wait_for
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosprobe import answer_each_state, Plant, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from friction_osc_ros.logs import load_log
from friction_osc_ros.ros.msgdefs import message_definition

pytestmark = pytest.mark.ros

STATE_TOPICS = ('/joint_states', '/friction', '/stick', '/clock')


def record_lockstep(launch, probe, path, seconds=2.0, sim_seconds=None, **params):
    """Record a lockstep plant for `seconds` of wall time, or until it is `sim_seconds` in."""
    node = launch(time_mode='lockstep', record=True, record_path=str(path), **params)
    plant = Plant(probe)
    plant.wait_ready()
    for value in (0.2, math.nan, 0.4):
        plant.force.publish(Float64(data=value))
    plant.base_velocity.publish(Float64(data=0.45))
    if sim_seconds is None:
        plant.spin_for(seconds)
    else:
        assert plant.wait(lambda: stamp(plant.states[-1]) >= sim_seconds, 60.0)
    assert node.stop() == 0, node.output()
    return plant, node


def read_mcap(path):
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        decoded = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((message, msg, schema))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return summary, decoded, metadata


def test_recording_opens_in_three_readers_with_exact_values(launch, probe, tmp_path):
    path = tmp_path / 'run.mcap'
    plant, node = record_lockstep(launch, probe, path)
    summary, decoded, metadata = read_mcap(path)
    assert summary is not None and summary.statistics.message_count > 0
    counts = {summary.channels[c].topic: n
              for c, n in summary.statistics.channel_message_counts.items()}
    # Every state topic is published once per step: equal counts, as many as the log said.
    steps = {counts[t] for t in STATE_TOPICS}
    assert len(steps) == 1 and steps.pop() > 100
    assert counts['/force_command'] == 3 and counts['/base_velocity'] == 1  # NaN recorded too
    assert counts.get('/events', 0) == len(decoded.get('/events', []))
    assert int(node.output().split('recorded ')[1].split()[0]) == summary.statistics.message_count
    # Header, schemas, channels as rosbag2 writes them.
    with open(path, 'rb') as f:
        header = make_reader(f).get_header()
    assert header.profile == 'ros2'
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr' and channel.topic.startswith('/')
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        qos = channel.metadata['offered_qos_profiles']
        for key in ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                    'liveliness', 'liveliness_lease_duration',
                    'avoid_ros_namespace_conventions'):
            assert f'{key}:' in qos
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == 'ros2msg'
        assert schema.data.decode() == message_definition(schema.name)
    js = summary.schemas[next(c.schema_id for c in summary.channels.values()
                              if c.topic == '/joint_states')].data.decode()
    assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in js
    assert '\n' + '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in js
    assert 'rosbag2' in metadata and 'serialized_metadata' in metadata['rosbag2']
    assert 'parameters' in metadata['friction_osc_ros']
    assert metadata['friction_osc_ros']['package_version']
    # log_time = publish_time = header stamp; rclpy deserialization agrees with mcap-ros2.
    for message, msg, _ in decoded['/joint_states']:
        assert message.log_time == message.publish_time
        assert message.log_time == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        native = deserialize_message(message.data, JointState)
        assert list(native.position) == list(msg.position)
        assert list(native.velocity) == list(msg.velocity)
        assert list(native.effort) == list(msg.effort)
    # What the probe received live equals what was recorded.
    recorded = {m.log_time: (msg.position[0], msg.velocity[0], msg.effort[0])
                for m, msg, _ in decoded['/joint_states']}
    for live in plant.states:
        ns = live.header.stamp.sec * 10**9 + live.header.stamp.nanosec
        assert recorded[ns] == (live.position[0], live.velocity[0], live.effort[0])
    # rosbags, on the bare .mcap file.
    from rosbags.highlevel import AnyReader
    with AnyReader([Path(path)]) as reader:
        connections = [c for c in reader.connections if c.topic == '/joint_states']
        values = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                  reader.messages(connections=connections)]
    assert len(values) == counts['/joint_states']
    first = decoded['/joint_states'][0][1]
    assert values[0].position[0] == first.position[0]
    assert values[-1].velocity[0] == decoded['/joint_states'][-1][1].velocity[0]


def test_schemas_match_an_independent_type_store(launch, probe, tmp_path):
    # Each schema section (the type, then every dependency under 'MSG: pkg/Type') parsed by
    # rosbags' own .msg parser gives the fields of rosbags' built-in Jazzy type store.
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    path = tmp_path / 'run.mcap'
    record_lockstep(launch, probe, path, seconds=1.0)
    store = get_typestore(Stores.ROS2_JAZZY)
    summary, _, _ = read_mcap(path)
    seen = set()
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg'
        sections = schema.data.decode().split('=' * 80 + '\n')
        names = [schema.name] + [section.split('\n', 1)[0].removeprefix('MSG: ')
                                 for section in sections[1:]]
        bodies = [sections[0]] + [section.split('\n', 1)[1] for section in sections[1:]]
        assert len(set(names)) == len(names)  # each dependency once
        for name, body in zip(names, bodies, strict=True):
            full = name if '/msg/' in name else name.replace('/', '/msg/')
            parsed = get_types_from_msg(body, full)
            assert parsed[full] == store.fielddefs[full], full
            seen.add(full)
    assert {'sensor_msgs/msg/JointState', 'std_msgs/msg/Header',
            'builtin_interfaces/msg/Time', 'geometry_msgs/msg/Wrench'} <= seen


def test_mcap_doctor_passes_a_finalised_recording(launch, probe, tmp_path):
    # pymcap-cli (a fourth reader, on small-mcap, not the mcap library that wrote the file).
    path = tmp_path / 'run.mcap'
    record_lockstep(launch, probe, path, seconds=1.0)
    doctor = os.path.join(os.path.dirname(sys.executable), 'pymcap-cli')
    result = subprocess.run([doctor, 'doctor', str(path)], capture_output=True, text=True,
                            timeout=120)
    out = result.stdout + result.stderr
    assert result.returncode == 0, out
    text = ' '.join(out.split())  # rich wraps its lines
    assert 'passed MCAP doctor checks' in text and 'SUMMARY_OFFSET_WITHOUT_GROUP' not in text, \
        text[-3000:]


def test_record_never_overwrites(launch, probe, tmp_path):
    path = tmp_path / 'exists.mcap'
    path.write_bytes(b'keep me')
    node = launch(record=True, record_path=str(path))
    assert node.proc.wait(30) != 0
    assert path.read_bytes() == b'keep me'
    assert 'exists' in node.output().lower()


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGKILL])
def test_signals_leave_a_readable_file(launch, probe, tmp_path, sig):
    path = tmp_path / 'signal.mcap'
    node = launch(record=True, record_path=str(path), rate=1000.0)
    plant = Plant(probe)
    plant.wait_ready()
    plant.spin_for(2.5)
    last_seen = stamp(plant.states[-1])
    first_seen = stamp(plant.states[0])
    node.signal(sig)
    node.proc.wait(10)
    data = load_log(str(path))
    if sig == signal.SIGTERM:
        assert node.proc.returncode == 0
        assert data.warnings == []
        summary, _, _ = read_mcap(path)
        assert summary.statistics.message_count > 0
        assert data.t[-1] + float(data.metadata['time_origin_ns']) * 1e-9 >= last_seen - 1e-9
    else:
        assert data.warnings  # no summary: scanned
        # At most ~FLUSH_PERIOD (0.1 s of wall time) plus the writer's lag is lost.
        end = data.t[-1] + float(data.metadata.get('time_origin_ns', 0)) * 1e-9
        assert end > last_seen - 0.35
        assert len(data.t) > 0.9 * (end - first_seen) * 1000  # no gaps before the loss


def _cli_argv(*args):
    return [sys.executable, '-m', 'friction_osc_ros.plotting.cli', *args, '--no-progress']


def _concurrently(*commands, timeout=240):
    """Run the commands at once, each its own process: their results, in order (every process
    stopped on the way out)."""
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in commands]
    results = []
    try:
        for command, proc in zip(commands, procs, strict=True):
            stdout, stderr = proc.communicate(timeout=timeout)
            results.append(subprocess.CompletedProcess(command, proc.returncode, stdout, stderr))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return results


def test_plot_tool_every_kind_and_the_data_it_plots(launch, probe, tmp_path):
    path = tmp_path / 'forced.mcap'
    record_lockstep(launch, probe, path, seconds=3.0, drive_amplitude=0.5,
                    drive_frequency=1.25, engine='event')
    kinds = ('phase', 'time', 'hysteresis', 'poincare', '3d')
    results = _concurrently(
        *[_cli_argv(str(path), '-o', str(tmp_path / f'{kind}.png'), '--plots', kind, '--overlay')
          for kind in kinds],
        *[_cli_argv(str(path), '-o', str(tmp_path / f'all.{fmt}')) for fmt in ('svg', 'pdf')])
    for result in results:
        assert result.returncode == 0, result.stderr
    for kind in kinds:
        out = tmp_path / f'{kind}.png'
        assert out.stat().st_size > 5000
        assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    for fmt in ('svg', 'pdf'):
        assert (tmp_path / f'all.{fmt}').stat().st_size > 5000
    # The plotted phase portrait is the log's data.
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.figure import Figure

    from friction_osc_ros.plotting import plot_phase_portrait
    data = load_log(str(path))
    ax = Figure().add_subplot()
    line = plot_phase_portrait(ax, data)[0]
    _, decoded, _ = read_mcap(path)
    x = np.array([msg.position[0] for _, msg, _ in decoded['/joint_states']])
    np.testing.assert_array_equal(line.get_xdata(), x)
    slip_v = line.get_ydata()
    v = np.array([msg.velocity[0] for _, msg, _ in decoded['/joint_states']])
    np.testing.assert_array_equal(slip_v[~np.isnan(slip_v)], v[~data.stick])


def test_damaged_logs_give_clear_errors(launch, probe, tmp_path):
    path = tmp_path / 'good.mcap'
    record_lockstep(launch, probe, path, seconds=1.5)
    truncated = tmp_path / 'truncated.mcap'
    data = path.read_bytes()
    truncated.write_bytes(data[:len(data) * 2 // 3])
    corrupt = tmp_path / 'corrupt.mcap'
    corrupt.write_bytes(data[:64] + bytes(range(256)) * 40 + data[64 + 10240:])
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    text = tmp_path / 'text.mcap'
    text.write_text('not a bag')
    bad_files = (corrupt, empty, text, tmp_path / 'missing.mcap')
    bad_params = ((['-p', 'remap:=[nonsense]'], 'remap'),
                  (['-p', 'remap:=["/joint_states:=9bad name"]'], 'remap'),
                  (['-p', 'start_offset:=1e300'], 'past the end'),
                  (['-p', 'start_offset:=100.0'], 'past the end'),
                  (['-p', 'rate:=-1.0'], 'rate'))
    # The plotting runs at once; the replays (each a DDS participant) one after the other.
    results = iter(_concurrently(
        _cli_argv(str(truncated), '-o', str(tmp_path / 't.png'), '--plots', 'phase'),
        *[_cli_argv(str(bad), '-o', str(tmp_path / f'x{i}.png'))
          for i, bad in enumerate(bad_files)]) + [
        _replay(bad) for bad in (text, empty)] + [
        _replay(truncated, '-p', 'rate:=50.0')] + [
        _replay(path, *params) for params, _ in bad_params])
    result = next(results)
    assert result.returncode == 0 and 'warning' in result.stderr
    assert 'Traceback' not in result.stderr
    for _ in bad_files:
        result = next(results)
        assert 'Traceback' not in result.stderr
        assert result.returncode == 2 or 'warning' in result.stderr
        if result.returncode == 2:
            assert len(result.stderr.strip().splitlines()) == 1
    for _ in (text, empty):
        replay = next(results)
        assert replay.returncode == 2 and 'Traceback' not in replay.stdout + replay.stderr
        assert 'replay_node:' in replay.stdout
    # A killed recorder's file (no summary) is replayed up to its end, then the node exits 0.
    replay = next(results)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert 'end of the bag' in replay.stdout + replay.stderr
    for _, reason in bad_params:
        replay = next(results)
        out = replay.stdout + replay.stderr
        assert replay.returncode == 2 and 'Traceback' not in out, out
        assert reason in out and len(replay.stdout.strip().splitlines()) == 1, out


def _replay_argv(bag, *params):
    return [sys.executable, '-m', 'friction_osc_ros.ros.replay_node', '--ros-args', '-p',
            f'bag:={bag}', '-p', 'wait_for_subscribers:=0.0', *params]


def _replay(bag, *params):
    return subprocess.run(_replay_argv(bag, *params), capture_output=True, text=True, timeout=60)


def test_replay_skips_bad_topic_names_in_a_bag_and_is_named_replay_node(probe, tmp_path):
    from mcapfixtures import state_log
    path = tmp_path / 'foreign.mcap'
    path.write_bytes(state_log(3000, extra_topics=('/bad topic!', '/9starts_with_digit')))
    states = []
    probe.create_subscription(JointState, '/joint_states', states.append, 1000)
    log = tmp_path / 'replay.log'
    with open(log, 'w') as output:
        proc = subprocess.Popen([sys.executable, '-m', 'friction_osc_ros.ros.replay_node',
                                 '--ros-args', '-p', f'bag:={path}',
                                 '-p', 'wait_for_subscribers:=5.0'],
                                stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        names = set()
        assert wait_for(lambda: names.update(probe.get_node_names()) or 'replay_node' in names,
                        20.0, spin=probe.spin)
        assert wait_for(lambda: proc.poll() is not None, 60.0, spin=probe.spin)
        out = log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and out.count('is not replayed') == 2, out
    assert len(states) > 1000


def test_replay_never_imports_what_a_schema_name_names():
    from friction_osc_ros.ros.msgdefs import message_class
    for name in ('this/msg/Float64', 'os/msg/Float64', 'antigravity/msg/X', 'std_msgs/Float64',
                 '../../x/msg/Y', 'std_msgs/msg/NoSuchType', 'std_msgs/srv/Float64'):
        with pytest.raises(ValueError):
            message_class(name)
    assert 'this' not in sys.modules and 'antigravity' not in sys.modules
    from std_msgs.msg import Float64
    assert message_class('std_msgs/msg/Float64') is Float64


def test_replay_publishes_clock_at_a_fixed_rate_and_stops_at_the_end(launch, probe, tmp_path):
    from rosgraph_msgs.msg import Clock

    from friction_osc_ros.ros.qos import topic_qos
    path = tmp_path / 'run.mcap'
    # A short bag whatever the plant's speed (a wall-time window holds more steps the faster
    # the plant; the probe trails it): 10 ms steps.
    record_lockstep(launch, probe, path, sim_seconds=2.0, step_size=0.01)
    clocks = []
    # A deeper queue than clock_qos' 1: the probe is busy with the joint states between clocks.
    probe.create_subscription(Clock, '/clock', clocks.append, topic_qos(100))
    joint = []
    probe.create_subscription(JointState, 'joint_states', joint.append, 1000)
    duration = load_log(str(path)).t[-1]
    replay = launch('friction_osc_ros.ros.replay_node', bag=str(path), publish_clock=True,
                    clock_rate=20.0, rate=duration / 2.0)  # two seconds of playback
    assert wait_for(lambda: replay.proc.poll() is not None, 60.0, spin=probe.spin)
    assert replay.proc.returncode == 0, replay.output()
    probe.spin(0.2)
    assert len(joint) > 100
    assert 20 <= len(clocks) <= 200, len(clocks)  # ~20 Hz over ~2 s, not once per message (~3000)


def test_replayed_command_profile_reproduces_the_state_log(launch, probe, tmp_path):
    original = tmp_path / 'original.mcap'
    node = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=10.0,
                  record=True, record_path=str(original))
    plant = Plant(probe)
    done, answering = answer_each_state(plant, lambda k: 0.5 * math.sin(0.02 * k))
    assert plant.wait(lambda: len(done) >= 800, 120.0)
    probe.destroy_subscription(answering)
    assert node.stop() == 0
    replayed = tmp_path / 'replayed.mcap'
    node = launch(time_mode='lockstep', wait_for_command=True, command_wait_timeout=10.0,
                  record=True, record_path=str(replayed))
    replay = launch('friction_osc_ros.ros.replay_node', bag=str(original),
                    topics="['/force_command']")
    assert wait_for(lambda: replay.proc.poll() is None and os.path.exists(replayed), 30)
    n = 700
    assert wait_for(lambda: len(_states(replayed, live=True)) >= n, 120.0)
    node.stop()
    replay.stop()
    a, b = _states(original)[:n], _states(replayed)[:n]
    assert a == b


def _states(path, live=False):
    if live:
        copy = str(path) + '.copy'
        shutil.copy(path, copy)
        path = copy
    try:
        data = load_log(str(path))
    except Exception:
        return []
    return list(zip(data.t, data.x, data.v, data.friction, strict=True))
