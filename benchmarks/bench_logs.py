"""Reading a 1 h log at 1 kHz (3.6 M state messages) with the offline loader.

The log is synthesised with the same layout the recorder writes in realtime mode
(joint_states, friction, stick at every step); BENCH_LOG_MINUTES shortens it.
"""
import os
import tempfile
import time

from common import row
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
            writer.add_message(channels['/joint_states'], ns, serialize_message(js), ns)
            wrench.wrench.force.x = 0.8
            writer.add_message(channels['/friction'], ns, serialize_message(wrench), ns)
            stick = serialize_message(Bool(data=i % 7000 < 800))
            writer.add_message(channels['/stick'], ns, stick, ns)
        writer.finish()


def main() -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from friction_osc_ros.logs import load_log, parse_joint_state
    n = int(MINUTES * 60 * 1000)
    path = os.path.join(tempfile.mkdtemp(), 'hour.mcap')
    start = time.perf_counter()
    synthesise(path, n)
    row('logs', f'synthesise {n / 1e6:.2f} M-state log [s] ({os.path.getsize(path) / 1e6:.0f} MB)',
        f'{time.perf_counter() - start:.1f}')
    start = time.perf_counter()
    data = load_log(path)
    elapsed = time.perf_counter() - start
    assert len(data.t) == n
    row('logs', f'load_log of {MINUTES:g} min at 1 kHz [s]', f'{elapsed:.1f}',
        '<= 30 s for 60 min')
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
        m = 100_000
        start = time.perf_counter()
        for _ in range(m):
            fn()
        row('logs', f'decode one JointState, {label} [us]',
            f'{(time.perf_counter() - start) / m * 1e6:.2f}')
    os.remove(path)


if __name__ == '__main__':
    main()
