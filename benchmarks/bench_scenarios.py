"""Controller-test runs of a 60 s scenario at 1 kHz: the plant alone, a Python callable
in-process, and Python ROS 2 controllers over DDS - demo_controller (EventsExecutor, raw CDR)
and a textbook rclpy controller (message objects, rclpy.spin) - timed the same way."""
import os
import re
import statistics
import subprocess
import sys
import tempfile

from common import median_time, row
import yaml

from friction_osc_ros.testing import controllers, run_scenario, Scenario
from friction_osc_ros.testing.ros_run import run_ros_scenario

SCENARIO = {'name': 'bench60', 'plant': {'preset': 'moving_base_coulomb'}, 'duration': 60.0,
            'step_size': 0.001,
            'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 100.0}]}


def main() -> None:
    directory = tempfile.mkdtemp(prefix='bench_scenarios_')
    path = os.path.join(directory, 'bench60.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(SCENARIO, f)
    s = Scenario.load(path)
    alone = median_time(lambda: run_scenario(s), 3)
    row('scenario', 'plant alone, in-process, 60 s [s wall]', f'{alone:.2f}')
    row('scenario', 'plant alone [x real time]', f'{60.0 / alone:.0f}')
    callable_ = median_time(lambda: run_scenario(s, controllers.damping(0.8)), 3)
    row('scenario', 'Python callable controller, in-process [s wall]', f'{callable_:.2f}')
    row('scenario', 'Python callable controller [x real time]', f'{60.0 / callable_:.0f}',
        '>= 50x')
    textbook = f'{sys.executable} ' + os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                   'textbook_controller.py')
    for name, command in (('textbook rclpy controller (rclpy.spin, message objects)',
                           textbook),):
        walls = []
        for k in range(3):
            log = os.path.join(directory, f'textbook{k}', 'run.mcap')
            result = run_ros_scenario(s, command, verbose=False, log_path=log)
            if result.exit_code != 0:
                raise RuntimeError(f'the textbook run did not complete: {result.message}')
            walls.append(result.wall_time)
        wall = statistics.median(walls)
        row('scenario', f'{name}, 60 s [s wall] (median of 3)', f'{wall:.1f}')
        row('scenario', f'{name} [x real time]', f'{60.0 / wall:.2f}')
    runs = iter(range(3))
    loop_walls: list[float] = []

    def over_dds() -> None:
        log = os.path.join(directory, f'ros{next(runs)}', 'run.mcap')  # a log is never replaced
        result = run_ros_scenario(s, 'demo_controller', verbose=False, log_path=log)
        if result.exit_code != 0 or len(result.log.t) != 60001:
            raise RuntimeError(f'the ROS run did not complete: {result.message}')
        with open(os.path.join(os.path.dirname(log), 'plant.log'), encoding='utf-8') as f:
            done = re.search(r'simulated in ([0-9.]+) s of wall time', f.read())
        if done is None:
            raise RuntimeError('the plant did not report its loop time')
        loop_walls.append(float(done.group(1)))

    ros = median_time(over_dds, 3)
    row('scenario', 'Python ROS controller over DDS, 60 s [s wall] (median of 3)', f'{ros:.1f}',
        '<= 20 s')
    row('scenario', 'Python ROS controller [x real time]', f'{60.0 / ros:.2f}', '>= 3x')
    # The same runs without the start-up of the two processes, DDS discovery and the shut-down:
    # the plant's loop from state 0 to the last state, as its log line reports it.
    loop = statistics.median(loop_walls)
    row('scenario', "Python ROS controller, the plant's loop alone [s wall] (median of 3)",
        f'{loop:.1f}')
    row('scenario', "Python ROS controller, the plant's loop alone [x real time]",
        f'{60.0 / loop:.2f}')
    # The floor: the same round trip between two bare rclpy nodes (no physics, no recording):
    # SingleThreadedExecutor, EventsExecutor (demo_controller's) or wait sets on both sides.
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'roundtrip.py')
    for mode in ('executor', 'events', 'waitset'):
        out = subprocess.run([sys.executable, script, mode, '5000'], check=True, text=True,
                             capture_output=True, timeout=300).stdout
        seconds = float(out.split()[-1])
        row('scenario', f'floor: round trip of two bare rclpy nodes, {mode} on both sides [ms]',
            f'{seconds * 1e3:.3f}')
        row('scenario', f'floor {mode}: most a 1 ms-step lockstep loop can do [x real time]',
            f'{1e-3 / seconds:.2f}')
