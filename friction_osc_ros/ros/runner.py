"""The Jazzy `main()` every executable of the package shares (ros2/demos' talker shape)."""
import sys
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def spin(make_node: Callable[[], Node], args: Optional[list[str]], program: str,
         fatal: tuple[type, ...] = (), exit_code: int = 1) -> None:
    """Init, build the node, spin until Ctrl-C/SIGTERM, clean up; `fatal` errors -> one line."""
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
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
