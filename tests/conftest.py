"""Shared fixtures: an isolated ROS graph per run, node subprocesses that are always stopped."""
import os
import signal
import subprocess
import sys
import time
from typing import Callable

import pytest

pytest_plugins = ['pytester']  # the friction_plant fixture is tested in a pytester run

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# One ROS domain per test run, discovery on this host only. Set before rclpy is imported.
os.environ['ROS_DOMAIN_ID'] = os.environ.get('FRICTION_OSC_TEST_DOMAIN',
                                             str(100 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ['PYTHONUNBUFFERED'] = '1'


def wait_for(condition: Callable[[], bool], timeout: float, spin=None, period=0.01) -> bool:
    """Wait until `condition()` is true (spinning `spin` meanwhile); False on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if spin is not None:
            spin(period)
        else:
            time.sleep(period)
        if condition():
            return True
    return condition()


class NodeProcess:
    """A package executable in its own process group; `stop()` always reaps it."""

    def __init__(self, module: str, params: dict, args=(), log_path=None) -> None:
        cmd = [sys.executable, '-m', module, *args, '--ros-args']
        for name, value in params.items():
            if isinstance(value, bool):
                value = 'true' if value else 'false'
            cmd += ['-p', f'{name}:={value}']
        self.log_path = log_path
        self._log = open(log_path, 'w') if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True, cwd=REPO)

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout: float = 5.0) -> int:
        self.signal(signal.SIGINT)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            rc = self.proc.wait()
        if self._log is not subprocess.DEVNULL:
            self._log.close()
        return rc

    def output(self) -> str:
        if not self.log_path:
            return ''
        with open(self.log_path) as f:
            return f.read()


@pytest.fixture
def launch(tmp_path):
    """launch(module, **params) starts a node process; all are stopped at teardown."""
    started = []

    def start(module='friction_osc_ros.ros.sim_node', args=(), **params):
        if module.endswith('sim_node') and params.get('time_mode') == 'lockstep':
            # Alone on this run's domain: skip the 3.5 s single-clock check (its own test
            # sets it).
            params.setdefault('clock_check_timeout', 0.0)
        node = NodeProcess(module, params, args, tmp_path / f'node{len(started)}.log')
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture(scope='session')
def rclpy_context():
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()


def make_probe():
    """A probe node in this process with a helper to spin it; `close(node)` destroys it."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node(f'probe_{os.getpid()}_{time.monotonic_ns()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.spin = lambda timeout=0.01: executor.spin_once(timeout_sec=timeout)
    node.executor_ = executor
    return node


def close(node) -> None:
    node.executor_.remove_node(node)
    node.destroy_node()


@pytest.fixture
def probe(rclpy_context):
    """A probe node in this process (see make_probe), destroyed at teardown."""
    node = make_probe()
    yield node
    close(node)
