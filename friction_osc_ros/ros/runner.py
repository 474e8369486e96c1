"""The `main()` every executable of the package shares (ros2/demos' talker shape).

SIGINT and SIGTERM are handled here rather than by rclpy's default handlers, which shut the
context down at once: the node first stops its loop (finishing the step in progress, so every
topic has the same messages) and finalises its recording, then the context goes down.
"""
import signal
import sys
import threading
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

#: Longest wait of the executor between checks of the stop request [s].
SPIN_PERIOD = 0.05


def spin(make_node: Callable[[], Node], args: Optional[list[str]], program: str,
         fatal: tuple[type, ...] = (), exit_code: int = 1) -> None:
    """Init, build the node, spin until SIGINT/SIGTERM, clean up; `fatal` errors -> one line."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())
    node = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except fatal as error:
        print(f'{program}: {error}', file=sys.stdout, flush=True)
        raise SystemExit(exit_code) from None
    finally:
        if node is not None:
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
