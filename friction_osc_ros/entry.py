"""Console entry points: stop signals are handled from the first instruction.

Importing rclpy, numpy and scipy takes about a second; a SIGINT, SIGTERM or SIGHUP in that time
would print a KeyboardInterrupt traceback (or kill the process without a word). Here the signals
are caught before those imports, and a signal during start-up ends the program quietly with 0.
Each executable's own `main()` then installs the handlers that finalise its work.
"""
import importlib
import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _run(module: str) -> None:
    for sig in _SIGNALS:
        signal.signal(sig, _interrupt)
    try:
        sys.exit(importlib.import_module(f'friction_osc_ros.{module}').main())
    except KeyboardInterrupt:
        sys.exit(0)


def sim_node() -> None:
    """`ros2 run friction_osc_ros sim_node`."""
    _run('ros.sim_node')


def replay_node() -> None:
    """`ros2 run friction_osc_ros replay_node`."""
    _run('ros.replay_node')


def demo_controller() -> None:
    """`ros2 run friction_osc_ros demo_controller`."""
    _run('ros.demo_controller')


def phase_portrait() -> None:
    """The `phase_portrait` plot tool."""
    _run('plotting.cli')


def friction_osc_test() -> None:
    """The `friction_osc_test` scenario runner."""
    _run('testing.cli')


def friction_osc_figures() -> None:
    """The `friction_osc_figures` figure generator."""
    _run('figures')
