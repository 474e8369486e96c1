"""Controller-test runs of a 60 s scenario at 1 kHz: the plant alone, a Python callable
in-process, and a Python ROS 2 controller over DDS (demo_controller), timed the same way."""
import os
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
    runs = iter(range(3))

    def over_dds() -> None:
        log = os.path.join(directory, f'ros{next(runs)}', 'run.mcap')  # a log is never replaced
        result = run_ros_scenario(s, 'demo_controller', verbose=False, log_path=log)
        if result.exit_code != 0 or len(result.log.t) != 60001:
            raise RuntimeError(f'the ROS run did not complete: {result.message}')

    ros = median_time(over_dds, 3)
    row('scenario', 'Python ROS controller over DDS, 60 s [s wall] (median of 3)', f'{ros:.1f}',
        '<= 20 s')
    row('scenario', 'Python ROS controller [x real time]', f'{60.0 / ros:.2f}', '>= 3x')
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
