"""Reading a 1 h log at 1 kHz (3.6 M state messages) with the offline loader.

The log is synthesised with the same layout the recorder writes in realtime mode
(joint_states, ground_truth/joint_states, friction, stick at every step); BENCH_LOG_MINUTES
shortens it.
"""
import os
import statistics
import subprocess
import sys
import tempfile
import time

from common import per_call_us, row
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

MINUTES = float(os.environ.get('BENCH_LOG_MINUTES', '60'))


def synthesise(path: str, n: int) -> None:
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from friction_osc_ros.ros.msgdefs import message_definition
    with open(path, 'wb') as f:
        writer = Writer(f, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='bench')
        channels = {}
        for topic, name in (('/joint_states', 'sensor_msgs/msg/JointState'),
                            ('/ground_truth/joint_states', 'sensor_msgs/msg/JointState'),
                            ('/friction', 'geometry_msgs/msg/WrenchStamped'),
                            ('/stick', 'std_msgs/msg/Bool')):
            sid = writer.register_schema(name, 'ros2msg', message_definition(name).encode())
            channels[topic] = writer.register_channel(topic, 'cdr', sid)
        js = JointState(name=['mass'], position=[0.0], velocity=[0.0], effort=[0.0])
        wrench = WrenchStamped()
        for i in range(n):
            ns = i * 1_000_000
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            js.position[0] = 1e-3 * (i % 7000)
            js.velocity[0] = 0.5
            js.effort[0] = 0.8
            state = serialize_message(js)
            writer.add_message(channels['/joint_states'], ns, state, ns)
            writer.add_message(channels['/ground_truth/joint_states'], ns, state, ns)
            wrench.wrench.force.x = 0.8
            writer.add_message(channels['/friction'], ns, serialize_message(wrench), ns)
            stick = serialize_message(Bool(data=i % 7000 < 800))
            writer.add_message(channels['/stick'], ns, stick, ns)
        writer.finish()


def main() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from friction_osc_ros.wire.cdr import parse_joint_state
    n = int(MINUTES * 60 * 1000)
    path = os.path.join(tempfile.mkdtemp(), 'hour.mcap')
    start = time.perf_counter()
    synthesise(path, n)
    row('logs', f'synthesise {n / 1e6:.2f} M-state log [s] ({os.path.getsize(path) / 1e6:.0f} MB)',
        f'{time.perf_counter() - start:.1f}')
    # In a fresh process, so that its peak RSS is the loader's alone (medians of 3).
    code = ('import sys, time, resource; from friction_osc_ros.logs import load_log; '
            't = time.perf_counter(); d = load_log(sys.argv[1]); '
            'print(time.perf_counter() - t, len(d.t), '
            'resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)')
    runs = []
    for _ in range(3):
        out = subprocess.run([sys.executable, '-c', code, path], capture_output=True,
                             text=True, check=True).stdout.split()
        runs.append((float(out[0]), int(out[1]), float(out[2])))
    assert all(r[1] == n for r in runs)
    row('logs', f'load_log of {MINUTES:g} min at 1 kHz [s] (median of 3)',
        f'{statistics.median(r[0] for r in runs):.1f}', '<= 6 s for 60 min')
    row('logs', f'load_log of {MINUTES:g} min: peak RSS of the process [MB]',
        f'{statistics.median(r[2] for r in runs):.0f}', '<= 400 MB for 60 min')

    js = JointState(name=['mass'], position=[0.1], velocity=[0.2], effort=[0.3])
    from rclpy.serialization import serialize_message
    raw = serialize_message(js)
    decoder = DecoderFactory().decoder_for('cdr', type('S', (), {
        'name': 'sensor_msgs/msg/JointState', 'encoding': 'ros2msg',
        'data': __import__('friction_osc_ros.ros.msgdefs', fromlist=['x'])
        .message_definition('sensor_msgs/msg/JointState').encode(), 'id': 1})())
    for label, fn in (('hand-written CDR reader', lambda: parse_joint_state(raw)),
                      ('rclpy deserialize_message', lambda: deserialize_message(raw, JointState)),
                      ('mcap-ros2-support decoder', lambda: decoder(raw))):
        row('logs', f'decode one JointState, {label} [us]', f'{per_call_us(fn):.2f}')
    # What the plant does per state message: build and serialise (rclpy) or pack (cdr.py).
    from friction_osc_ros.ros.messages import Clock, time_of, WrenchStamped
    from friction_osc_ros.wire import cdr
    ns = 123_456_789

    def joint_state():
        msg = JointState(name=['mass'], position=[0.1], velocity=[0.2], effort=[0.3])
        msg.header.stamp = time_of(ns)
        return serialize_message(msg)

    def wrench():
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = time_of(ns), 'mass'
        msg.wrench.force.x = 0.1
        return serialize_message(msg)

    for name, ours, theirs in (
            ('JointState', lambda: cdr.joint_state(ns, 'mass', 0.1, 0.2, 0.3), joint_state),
            ('WrenchStamped', lambda: cdr.wrench_x(ns, 'mass', 0.1), wrench),
            ('Clock', lambda: cdr.clock(ns),
             lambda: serialize_message(Clock(clock=time_of(ns))))):
        row('logs', f'encode one {name}: cdr.py template / rclpy message + serialize [us]',
            f'{per_call_us(ours):.2f} / {per_call_us(theirs):.2f}')
    write_rows()
    os.remove(path)


def write_rows() -> None:
    """The recorder's writer against the mcap library's, per message (medians of 5)."""
    import io

    from common import median_time

    from friction_osc_ros.wire.mcapwriter import FastMcapWriter
    n, states = 100_000, [bytes(range(i % 7, i % 7 + 100)) for i in range(7)]

    def run(make) -> None:
        writer = make(io.BytesIO())
        writer.start(profile='ros2', library='bench')
        schema = writer.register_schema(name='sensor_msgs/msg/JointState', encoding='ros2msg',
                                        data=b'')
        channel = writer.register_channel(topic='/joint_states', message_encoding='cdr',
                                          schema_id=schema, metadata={})
        for i in range(n):
            writer.add_message(channel_id=channel, log_time=i, data=states[i % 7],
                               publish_time=i, sequence=i)
        writer.finish()
    fast = median_time(lambda: run(lambda f: FastMcapWriter(f, chunk_size=1 << 20)))
    library = median_time(lambda: run(lambda f: Writer(f, chunk_size=1 << 20,
                                                       compression=CompressionType.ZSTD)))
    row('logs', 'write one 100-byte message, zstd chunks: FastMcapWriter / mcap Writer [us]',
        f'{fast / n * 1e6:.2f} / {library / n * 1e6:.2f}', f'{library / fast:.1f}x')
    # The recorder's hand-over between the loop and the writer thread, per message.
    import collections
    import queue
    pending: collections.deque = collections.deque()
    bounded: queue.Queue = queue.Queue(maxsize=n)
    item = ('/joint_states', states[0], 0)

    def hand_over_deque() -> None:
        for _ in range(n):
            pending.append(item)
        while pending:
            pending.popleft()

    def hand_over_queue() -> None:
        for _ in range(n):
            bounded.put_nowait(item)
        while not bounded.empty():
            bounded.get(timeout=0.1)
    ours = median_time(hand_over_deque)
    peer = median_time(hand_over_queue)
    row('logs', 'hand one message to the writer thread and take it: deque / queue.Queue [us]',
        f'{ours / n * 1e6:.2f} / {peer / n * 1e6:.2f}', f'{peer / ours:.0f}x')


if __name__ == '__main__':
    main()
