"""sim_node in real time and lockstep, beside a plain Python sleep-to-deadline loop (the floor).

Figures: achieved rate and period jitter at 500 Hz and 1 kHz, sim-time drift against wall time,
CPU of the node process, command-to-state latency, lockstep speed with every topic at 1 ms.
"""
import os
import signal
import subprocess
import sys
import time

from common import row
from floor import floor_loop
import numpy as np

from friction_osc_ros.testing.processes import isolate_ros_graph, NodeProcess

isolate_ros_graph()  # before rclpy is imported

WINDOW = float(os.environ.get('BENCH_WINDOW', '20'))
DRIFT_WINDOW = float(os.environ.get('BENCH_DRIFT_WINDOW', '60'))
#: The CPU rows: the median of this many consecutive windows of WINDOW / CPU_WINDOWS seconds.
CPU_WINDOWS = 5


def floor_periods(rate: float, seconds: float) -> np.ndarray:
    """Periods of a plain sleep-to-deadline loop [s]."""
    return 1.0 / rate + np.diff(floor_loop(rate, seconds))


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_windows(pid: int, spin) -> list[float]:
    """CPU of process `pid` [fraction of a core] in CPU_WINDOWS consecutive windows."""
    fractions = []
    for _ in range(CPU_WINDOWS):
        cpu0, wall0 = cpu_seconds(pid), time.monotonic()
        spin(WINDOW / CPU_WINDOWS)
        fractions.append((cpu_seconds(pid) - cpu0) / (time.monotonic() - wall0))
    return fractions


def spread(fractions: list[float]) -> str:
    return f'{100 * min(fractions):.1f}-{100 * max(fractions):.1f}'


def jitter(periods: np.ndarray, rate: float) -> str:
    err = np.abs(periods - 1.0 / rate) * 1e3
    return f'{np.percentile(err, 50):.3f}/{np.percentile(err, 99):.3f}/{err.max():.1f}'


def publish_rows(node) -> None:
    """Publishing CDR bytes: rclpy's Publisher.publish against the rcl handle the plant uses."""
    from common import per_call_us
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    publisher = node.create_publisher(JointState, 'bench_publish', 10)
    data = serialize_message(JointState(name=['mass'], position=[0.0], velocity=[0.0],
                                        effort=[0.0]))
    handle = publisher.handle
    peer = per_call_us(lambda: publisher.publish(data), 50_000)
    ours = per_call_us(lambda: handle.publish_raw(data), 50_000)
    row('node', 'publish one JointState as CDR bytes: rcl handle / Publisher.publish [us]',
        f'{ours:.2f} / {peer:.2f}')
    node.destroy_publisher(publisher)


def main() -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from friction_osc_ros.ros.qos import topic_qos
    rclpy.init()
    probe = rclpy.create_node('bench_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    received: list = []

    def on_state(msg):
        received.append((time.monotonic(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                         msg.effort[0]))

    probe.create_subscription(JointState, 'joint_states', on_state, topic_qos(1000))
    force = probe.create_publisher(Float64, 'force_command', topic_qos())

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    publish_rows(probe)
    for rate in (500.0, 1000.0):
        floor = floor_periods(rate, WINDOW)
        row('node', f'floor loop {rate:g} Hz: achieved rate [Hz]', f'{1 / floor.mean():.1f}')
        row('node', f'floor loop {rate:g} Hz: |period error| p50/p99/max [ms]',
            jitter(floor, rate))
        record = rate == 1000.0
        node = NodeProcess('friction_osc_ros.ros.sim_node',
                           {'rate': rate, 'base_velocity': 0.0, 'command_timeout': 0.0,
                            'record': record, 'record_path': f'/tmp/bench_{os.getpid()}.mcap'},
                           log_path=None)
        spin(3.0)
        received.clear()
        node_cpu = cpu_windows(node.proc.pid, spin)
        cpu = float(np.median(node_cpu))
        stamps = np.array([r[1] for r in received])
        periods = np.diff(stamps)
        achieved = (len(stamps) - 1) / (stamps[-1] - stamps[0])
        row('node', f'sim_node {rate:g} Hz{" +record" if record else ""}: achieved rate [Hz]',
            f'{achieved:.1f}', f'>= 0.98 x floor ({0.98 / floor.mean():.0f})')
        row('node', f'sim_node {rate:g} Hz: |period error| p50/p99/max [ms]',
            jitter(periods, rate))
        row('node', f'sim_node {rate:g} Hz{" +record" if record else ""}: CPU [% of a core], '
            f'median of {CPU_WINDOWS} windows (range)', f'{100 * cpu:.1f} ({spread(node_cpu)})',
            '<= 20 %' if rate == 1000.0 else '')
        # Command-to-state latency: the stuck mass's friction answers the force at once.
        latencies = []
        for i in range(200):
            value = 0.1 + 0.001 * i
            received.clear()
            sent = time.monotonic()
            force.publish(Float64(data=value))
            while time.monotonic() - sent < 1.0:
                executor.spin_once(timeout_sec=0.001)
                hit = [r for r in received if abs(r[2] + value) < 1e-12]
                if hit:
                    latencies.append(hit[0][0] - sent)
                    break
        lat = np.array(latencies) * 1e3
        row('node', f'sim_node {rate:g} Hz: command-to-state latency p50/p99 [ms]',
            f'{np.percentile(lat, 50):.2f}/{np.percentile(lat, 99):.2f}',
            '<= 1.0 (p50), <= 2 (p99)' if rate == 1000.0 else '')
        if rate == 1000.0 and DRIFT_WINDOW > 0:
            received.clear()
            spin(DRIFT_WINDOW)
            # Wall minus stamp of each state as the probe receives it; the drift is how its
            # median over the last second moved from the first (one late delivery at either
            # end would otherwise count as drift).
            wall = np.array([r[0] for r in received])
            offset = wall - np.array([r[1] for r in received])
            first = np.median(offset[wall < wall[0] + 1.0])
            last = np.median(offset[wall > wall[-1] - 1.0])
            row('node', f'sim-time drift vs wall over {wall[-1] - wall[0]:.0f} s [ms]',
                f'{(first - last) * 1e3:+.2f}', '|drift| <= 1 ms / 60 s')
        node.stop()
        # The peer, same probe, same window: a timer node with no physics (toy_node.py).
        toy = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__),
                                                             'toy_node.py'), str(rate)],
                               start_new_session=True)
        spin(3.0)
        toy_windows = cpu_windows(toy.pid, spin)
        toy_cpu = float(np.median(toy_windows))
        os.killpg(toy.pid, signal.SIGINT)
        toy.wait(10)
        row('node', f'toy rclpy timer node {rate:g} Hz, no physics: CPU [% of a core], median '
            f'of {CPU_WINDOWS} windows (range)', f'{100 * toy_cpu:.1f} ({spread(toy_windows)})',
            f'sim_node / toy: {cpu / toy_cpu:.2f}')
    # The latency's floor: a command waits half a period on average for the next step, then
    # the same two DDS hops as a round trip between two bare rclpy nodes (roundtrip.py).
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'roundtrip.py')
    out = subprocess.run([sys.executable, script, 'executor', '3000'], check=True, text=True,
                         capture_output=True, timeout=300).stdout
    round_trip = float(out.split()[-1]) * 1e3
    row('node', 'latency floor at 1 kHz: half a period + a bare rclpy round trip (executors) [ms]',
        f'{0.5 + round_trip:.2f}', f'round trip {round_trip:.3f}')
    # Lockstep: as fast as it goes, every topic at every 1 ms step (recording too).
    for record in (False, True):
        node = NodeProcess('friction_osc_ros.ros.sim_node',
                           {'time_mode': 'lockstep', 'record': record, 'clock_check_timeout': 0.0,
                            'record_path': f'/tmp/bench_lock_{os.getpid()}.mcap'}, log_path=None)
        spin(3.0)
        received.clear()
        spin(10.0)
        factor = (received[-1][1] - received[0][1]) / (received[-1][0] - received[0][0])
        steps = np.diff([r[1] for r in received])
        row('node', f'lockstep speed{" +record" if record else ""} [x real time]',
            f'{factor:.1f}', '>= 25x')
        if not record:
            factor_alone = factor
        row('node', 'lockstep: states missed by the probe [%]',
            f'{100 * (1 - len(steps) / (round((received[-1][1] - received[0][1]) / 1e-3))):.2f}')
        node.stop()
    # The peer, same probe: the five publications per step alone (toy_node.py lockstep).
    toy = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__),
                                                         'toy_node.py'), 'lockstep'],
                           start_new_session=True)
    spin(3.0)
    received.clear()
    spin(10.0)
    toy_factor = (received[-1][1] - received[0][1]) / (received[-1][0] - received[0][0])
    os.killpg(toy.pid, signal.SIGINT)
    toy.wait(10)
    row('node', 'toy lockstep publisher, same five topics, no physics [x real time]',
        f'{toy_factor:.1f}', f'sim_node / toy: {factor_alone / toy_factor:.2f}')
    for path in (f'/tmp/bench_{os.getpid()}.mcap', f'/tmp/bench_lock_{os.getpid()}.mcap'):
        if os.path.exists(path):
            os.remove(path)
    probe.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
