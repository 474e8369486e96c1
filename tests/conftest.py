"""Shared fixtures: an isolated ROS graph per run, node subprocesses that are always stopped."""
import os
import time
from typing import Callable

import pytest

from friction_osc_ros.testing.processes import isolate_ros_graph, NodeProcess

pytest_plugins = ['pytester']  # the friction_plant fixture is tested in a pytester run

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# One ROS domain per test run, discovery on this host only. Set before rclpy is imported.
_domain = os.environ.get('FRICTION_OSC_TEST_DOMAIN')
isolate_ros_graph(int(_domain) if _domain else None)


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


@pytest.fixture
def launch(tmp_path):
    """launch(module, **params) starts a node process; all are stopped at teardown."""
    started = []

    def start(module='friction_osc_ros.ros.sim_node', args=(), **params):
        if module.endswith('sim_node') and params.get('time_mode') == 'lockstep':
            # Alone on this run's domain: skip the 3.5 s single-clock check (its own test
            # sets it).
            params.setdefault('clock_check_timeout', 0.0)
        node = NodeProcess(module, params, args, tmp_path / f'node{len(started)}.log', cwd=REPO)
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


def chromium():
    """Debian's chromium, or None (the headless-browser tests are skipped without it)."""
    import shutil
    return shutil.which('chromium') or shutil.which('chromium-browser')


def needs_chromium(test):
    """A headless-browser test: marked `browser`, skipped without Debian's chromium."""
    skip = pytest.mark.skipif(chromium() is None, reason='Debian chromium is not installed')
    return pytest.mark.browser(skip(test))


def browser_dom(path):
    """The DOM headless chromium builds from an HTML file (after its load handlers ran)."""
    import subprocess
    return subprocess.run([chromium(), '--headless', '--no-sandbox', '--disable-gpu',
                           '--virtual-time-budget=5000', '--dump-dom', path.as_uri()],
                          capture_output=True, text=True, timeout=120)

