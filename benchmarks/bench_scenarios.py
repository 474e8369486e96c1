"""Controller-test runs of a 60 s scenario at 1 kHz: the plant alone, a Python callable
in-process, and a Python ROS 2 controller over DDS (demo_controller), timed the same way."""
import os
import statistics
import tempfile
import time

from common import row
import yaml

from friction_osc_ros.testing import controllers, run_scenario, Scenario
from friction_osc_ros.testing.ros_run import run_ros_scenario

SCENARIO = {'name': 'bench60', 'plant': {'preset': 'moving_base_coulomb'}, 'duration': 60.0,
            'step_size': 0.001,
            'assessments': [{'kind': 'max_abs', 'signal': 'x', 'limit': 100.0}]}


def timed(fn, repeat: int) -> float:
    """Median wall time of `repeat` runs [s]."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    directory = tempfile.mkdtemp(prefix='bench_scenarios_')
    path = os.path.join(directory, 'bench60.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(SCENARIO, f)
    s = Scenario.load(path)
    alone = timed(lambda: run_scenario(s), 3)
    row('scenario', 'plant alone, in-process, 60 s [s wall]', f'{alone:.2f}')
    row('scenario', 'plant alone [x real time]', f'{60.0 / alone:.0f}')
    callable_ = timed(lambda: run_scenario(s, controllers.damping(0.8)), 3)
    row('scenario', 'Python callable controller, in-process [s wall]', f'{callable_:.2f}')
    row('scenario', 'Python callable controller [x real time]', f'{60.0 / callable_:.0f}',
        '>= 50x')
    ros = timed(lambda: run_ros_scenario(s, 'demo_controller', verbose=False,
                                         log_path=os.path.join(directory, 'ros', 'run.mcap')), 1)
    row('scenario', 'Python ROS controller over DDS, 60 s [s wall]', f'{ros:.1f}', '<= 20 s')
    row('scenario', 'Python ROS controller [x real time]', f'{60.0 / ros:.2f}', '>= 3x')
