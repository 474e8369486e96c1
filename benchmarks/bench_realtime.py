"""sim_node's deadlines at 1 kHz with recording: no load and a CPU hog on every core, each
without options, with the loop's real-time options (SCHED_FIFO, a core, locked memory, the
deadline GC), with those and the GIL measures (the other threads at a lower SCHED_FIFO
priority, a 0.2 ms switch interval), and with those and a Foxglove client subscribed to every
channel the plant serves, beside the floor under the same conditions - a plain
Python sleep-to-deadline loop with the same options, and cyclictest (Debian's rt-tests) as the
OS's own floor.

Figures from the plant's own log (`~/timing`: every step's lateness; the states' stamps: the
period): |period error| p50/p99/p99.9/max, overruns (steps later than a period), rate; and the
command-to-state latency a probe node measures meanwhile (a force command to the first state
whose friction answers it: the mass sticks, v0 = 0). BENCH_RT_SECONDS sets each window
(default 60).
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from common import row
import numpy as np

from friction_osc_ros.testing.processes import isolate_ros_graph, NodeProcess

isolate_ros_graph()

SECONDS = float(os.environ.get('BENCH_RT_SECONDS', '60'))
RATE = 1000.0
PRIORITY = 80
CORE = max(os.sched_getaffinity(0))
OPTIONS = {'thread_priority': PRIORITY, 'cpu_affinity': str(CORE), 'lock_memory': True,
           'gc_policy': 'deadline'}
GIL_MEASURES = {**OPTIONS, 'helper_priority': PRIORITY - 10, 'gil_switch_interval': 2e-4}
#: The GIL measures with a Foxglove client subscribed to every channel (the Foxglove server
#: and its relay run in the plant's process group; their threads at the helpers' priority).
WITH_VIEWER = {**GIL_MEASURES, 'foxglove_port': 18765}
CONFIGURATIONS = (('without options', {}), ('with the real-time options', OPTIONS),
                  ('with the options and the GIL measures', GIL_MEASURES),
                  ('with the GIL measures and a Foxglove client', WITH_VIEWER))
FLOOR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'floor.py')


def figures(lateness: np.ndarray, periods: np.ndarray) -> tuple[str, float]:
    """'p50/p99/p99.9/max' of |period error| [ms], overruns [% of steps], rate [/nominal];
    and the p99 [ms]."""
    error = np.abs(periods - 1.0 / RATE) * 1e3
    p = np.percentile(error, (50, 99, 99.9))
    overruns = float(np.mean(lateness > 1.0 / RATE)) * 100
    rate = (len(periods) / periods.sum()) / RATE if periods.sum() > 0 else float('nan')
    return (f'{p[0]:.3f}/{p[1]:.3f}/{p[2]:.3f}/{error.max():.2f} ms; overruns {overruns:.3f} %; '
            f'rate {rate:.4f}'), float(p[1])


class LatencyProbe:
    """A node that sends force commands and times the first state whose friction answers."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from friction_osc_ros.ros.qos import topic_qos
        from friction_osc_ros.wire.cdr import parse_joint_state
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node('bench_latency_probe')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.efforts: list[tuple[float, float]] = []
        self.node.create_subscription(
            JointState, 'joint_states', lambda data: self.efforts.append(
                (time.monotonic(), parse_joint_state(data)[3])), topic_qos(1000), raw=True)
        self.force = self.node.create_publisher(Float64, 'force_command', topic_qos())
        self.message = Float64

    def measure(self, seconds: float) -> str:
        """Commands every 50 ms for `seconds`; 'p50/p99 ms (n)' of their latencies."""
        latencies, end, i = [], time.monotonic() + seconds, 0
        while time.monotonic() < end:
            i += 1
            value = 0.1 + 1e-4 * (i % 4000)
            self.efforts.clear()
            sent = time.monotonic()
            self.force.publish(self.message(data=value))
            while time.monotonic() - sent < 0.05:
                self.executor.spin_once(timeout_sec=0.001)
                hit = [t for t, effort in self.efforts if abs(effort + value) < 1e-12]
                if hit:
                    latencies.append(hit[0] - sent)
                    break
            while time.monotonic() - sent < 0.05:
                self.executor.spin_once(timeout_sec=0.005)
        if not latencies:
            return 'no answer'
        lat = np.array(latencies) * 1e3
        return f'{np.percentile(lat, 50):.2f}/{np.percentile(lat, 99):.2f} ms ({len(lat)})'


def plant(options: dict, folder: str, probe: LatencyProbe) -> tuple[tuple[str, float], str]:
    """(period figures and p99, command-to-state latency) of a 1 kHz plant with `options`."""
    from friction_osc_ros.logs import load_log, step_lateness
    path = os.path.join(folder, f'rt_{len(options)}_{time.monotonic_ns()}.mcap')
    params = {'rate': RATE, 'record': True, 'record_path': path, 'command_timeout': 0.0,
              'base_velocity': 0.0, **options}
    node = NodeProcess('friction_osc_ros.ros.sim_node', params)
    viewer = FoxgloveViewer(params['foxglove_port']) if 'foxglove_port' in params else None
    time.sleep(3.0)
    latency = probe.measure(SECONDS)
    if viewer is not None:
        latency += f'; the Foxglove client read {viewer.close()}'
    node.stop()
    lateness = step_lateness(path)[1000:]  # (the first second: start-up)
    stamps = load_log(path, ground_truth=True).t[1000:]
    return figures(lateness, np.diff(stamps)), latency


class FoxgloveViewer:
    """A Foxglove client subscribed to every channel the plant serves, reading all it gets
    (as Foxglove or Lichtblick with the shipped layout open), in a thread of its own."""

    def __init__(self, port: int) -> None:
        import threading
        self.port, self.messages, self.error = port, 0, ''
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import asyncio
        try:
            asyncio.run(self._session())
        except Exception as error:  # reported beside the figures, not raised in the thread
            self.error = f'{type(error).__name__}: {error}'

    async def _session(self) -> None:
        import asyncio
        import json

        import websockets
        deadline = time.monotonic() + 60.0
        while True:  # the server starts with the plant
            try:
                ws = await websockets.connect(f'ws://127.0.0.1:{self.port}', max_size=None,
                                              subprotocols=['foxglove.websocket.v1'])
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.2)
        async with ws:
            subscribed: set[int] = set()
            while not self._stop.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                if isinstance(raw, bytes):
                    self.messages += raw[0] == 0x01
                    continue
                msg = json.loads(raw)
                if msg.get('op') == 'advertise':
                    new = [c['id'] for c in msg['channels'] if c['id'] not in subscribed]
                    subscribed.update(new)
                    await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                        {'id': channel, 'channelId': channel} for channel in new]}))

    def close(self) -> str:
        """Stop reading; what it read."""
        self._stop.set()
        self._thread.join(10.0)
        return self.error or f'{self.messages} messages'


def floor(options: bool) -> tuple[str, float]:
    extra = [str(CORE), str(PRIORITY)] if options else []
    out = subprocess.run([sys.executable, FLOOR, str(SECONDS), str(RATE), *extra],
                         capture_output=True, text=True, check=True, timeout=SECONDS + 60)
    lateness = np.array([float(x) for x in out.stdout.split()])
    return figures(np.maximum(lateness, 0.0), 1.0 / RATE + np.diff(lateness))


def cyclictest() -> str:
    if shutil.which('cyclictest') is None:
        return 'cyclictest not installed (apt install rt-tests)'
    out = subprocess.run(['cyclictest', '-m', '-q', '-t1', f'-p{PRIORITY}', f'-a{CORE}',
                          '-i1000', f'-D{int(SECONDS)}', '-h20000'], capture_output=True,
                         text=True, timeout=SECONDS + 60).stdout
    histogram = [(int(a), int(b)) for a, b in re.findall(r'^(\d{6}) (\d+)', out, re.M)]
    counts = np.array([c for _, c in histogram], dtype=float)
    if not counts.sum():
        return 'no samples'
    cumulative = np.cumsum(counts) / counts.sum()
    us = [histogram[int(np.searchsorted(cumulative, q))][0] for q in (0.5, 0.99, 0.999)]
    peak = re.search(r'Max Latencies:\s+(\d+)', out)
    return (f'latency p50/p99/p99.9 {us[0]}/{us[1]}/{us[2]} us, max '
            f'{peak.group(1) if peak else "?"} us')


def hog() -> list[subprocess.Popen]:
    """A busy process per core (stress-ng's cpu stressor where installed)."""
    if shutil.which('stress-ng'):  # its own process group: its workers are stopped with it
        return [subprocess.Popen(['stress-ng', '--cpu', str(os.cpu_count()), '--timeout',
                                  f'{int(SECONDS * 10)}'], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True)]
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'], start_new_session=True)
            for _ in range(os.cpu_count() or 1)]


def main() -> None:
    folder = tempfile.mkdtemp(prefix='bench_realtime_')
    probe = LatencyProbe()
    row('realtime', 'window of each configuration (BENCH_RT_SECONDS) [s]', f'{SECONDS:g}')
    for load in ('no load', 'CPU hog on every core'):
        hogs = hog() if load != 'no load' else []
        try:
            floors = {False: floor(False), True: floor(True)}
            p99s = {}
            for what, options in CONFIGURATIONS:
                (periods, p99), latency = plant(options, folder, probe)
                p99s[what] = p99
                row('realtime', f'{load}, sim_node {what}: |period error| p50/p99/p99.9/max',
                    periods, '<= 0.25 ms p99, <= 0.1 % overruns, >= 0.999'
                    if options is GIL_MEASURES and hogs else '')
                row('realtime', f'{load}, sim_node {what}: command-to-state latency p50/p99',
                    latency)
                if options:  # beside the floor under the same options and load
                    row('realtime', f"{load}, sim_node {what}: p99 against the floor's",
                        f'{p99 / floors[True][1]:.2f}x ({p99:.3f} / {floors[True][1]:.3f} ms)',
                        '<= 2x' if options is GIL_MEASURES and hogs else '')
                if options is WITH_VIEWER:  # beside the same options without a client
                    alone = p99s['with the options and the GIL measures']
                    row('realtime', f'{load}, sim_node {what}: p99 against no client',
                        f'{p99 / alone:.2f}x ({p99:.3f} / {alone:.3f} ms)')
            for options, (text, _) in floors.items():
                what = 'with the real-time options' if options else 'without options'
                row('realtime', f'{load}, floor: Python sleep loop {what}', text)
            row('realtime', f'{load}, floor: cyclictest (SCHED_FIFO {PRIORITY}, core {CORE})',
                cyclictest())
        finally:
            for process in hogs:  # the whole group: stress-ng's workers outlive a killed parent
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


if __name__ == '__main__':
    main()
