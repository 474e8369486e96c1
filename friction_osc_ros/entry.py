"""Console entry points: stop signals are handled from the first instruction.

Importing rclpy, numpy and scipy takes about a second; a SIGINT, SIGTERM or SIGHUP in that time
would print a KeyboardInterrupt traceback (or kill the process without a word). Here the signals
are caught before those imports, and a signal during start-up ends the program quietly with 0.
Each executable's own `main()` then installs the handlers that finalise its work.
"""
import importlib
import os
import signal
import sys
from typing import Callable

from . import startup

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _interrupt(signum: int, frame: object) -> None:
    # Kept as well as raised (`startup.stop_signal`): an import may swallow the raise.
    startup.stop_signal = signum
    raise KeyboardInterrupt


def _run(module: str) -> None:
    for sig in _SIGNALS:
        signal.signal(sig, _interrupt)
    try:
        main = importlib.import_module(f'friction_osc_ros.{module}').main
        if startup.stop_signal is None:  # else the import swallowed the KeyboardInterrupt
            sys.exit(main())
    except KeyboardInterrupt:
        pass
    except BrokenPipeError:  # the reader of our output went away (`| head`): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(1)
    sys.exit(0)


def _entry(module: str, what: str) -> Callable[[], None]:
    """The console-script function that runs `friction_osc_ros.<module>.main()`."""

    def run() -> None:
        _run(module)

    run.__doc__ = what
    return run


sim_node = _entry('ros.sim_node', '`ros2 run friction_osc_ros sim_node`.')
replay_node = _entry('ros.replay_node', '`ros2 run friction_osc_ros replay_node`.')
demo_controller = _entry('ros.demo_controller', '`ros2 run friction_osc_ros demo_controller`.')
phase_portrait = _entry('plotting.cli', 'The `phase_portrait` plot tool.')
friction_osc_test = _entry('testing.cli', 'The `friction_osc_test` scenario runner.')
friction_osc_figures = _entry('figures', 'The `friction_osc_figures` figure generator.')
friction_osc_identify = _entry('identification.cli', 'The `friction_osc_identify` tool.')
friction_osc_campaign = _entry('testing.campaign_cli', 'The `friction_osc_campaign` runner.')
friction_osc_tune = _entry('testing.tune_cli', 'The `friction_osc_tune` tuner.')
controller_node = _entry('testing.controller_node',
                         '`ros2 run friction_osc_ros controller_node` (a python: controller).')
