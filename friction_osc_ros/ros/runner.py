"""The `main()` every executable of the package shares (ros2/demos' talker shape).

SIGINT, SIGTERM and SIGHUP (a closed terminal) are handled here rather than by rclpy's default
handlers, which shut the context down at once: the node first stops its loop (finishing the step
in progress, so every topic has the same messages) and finalises its recording, then the context
goes down. A bad start-up (a parameter out of range or of the wrong type, a params file that is
missing or not YAML, a node that refuses its configuration) prints one line and exits 1.
"""
import signal
import sys
import threading
from typing import Callable, Optional, Protocol, runtime_checkable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
import yaml

from .. import startup

#: Longest wait of the executor between checks of the stop request and the node's `fatal`
#: [s]: how late a stop is noticed. Each pass of the executor over an idle node costs CPU
#: (a rebuild of its wait set in Python): 4 passes a second, not 20.
SPIN_PERIOD = 0.25
#: The signals that stop an executable cleanly.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def startup_message(error: BaseException) -> str:
    """One line for an error raised while rclpy starts or a node is built."""
    text = ' '.join(str(error).split())  # rcl's multi-line messages on one line
    if isinstance(error, ParameterException) and ': ' in text:
        message, name = text.rsplit(': ', 1)  # rclpy appends the parameter's name
        return f'parameter `{name}`: {message}'
    return text.split(', at ')[0]  # rcl's errors end with their C source location


def ros_arguments_error(args: list[str]) -> Optional[str]:
    """Why the --ros-args in `args` would make rcl fail, in one line (rcl prints several)."""
    in_ros_args = False
    tokens = iter(args)
    for token in tokens:
        if token == '--ros-args':
            in_ros_args = True
        elif token == '--':
            in_ros_args = False
        elif in_ros_args and token in ('-p', '--param'):
            rule = next(tokens, '')
            name, sep, value = rule.partition(':=')
            if not sep or not name:
                return f'`{token} {rule}`: expected NAME:=VALUE'
            if not value.strip():
                return f"parameter `{name}`: no value after ':=' (quote an empty string: " \
                       f"{name}:=\"''\")"
            try:
                yaml.safe_load(value)
            except yaml.YAMLError as error:
                return f'parameter `{name}`: {value!r} is not a YAML value ({error.problem})'
        elif in_ros_args and token == '--params-file':
            path = next(tokens, '')
            try:
                with open(path, encoding='utf-8') as f:
                    content = yaml.safe_load(f)
            except OSError as error:
                return f'params file {path!r}: {error.strerror}'
            except (yaml.YAMLError, UnicodeDecodeError) as error:
                problem = getattr(error, 'problem', None) or error.__class__.__name__
                return f'params file {path!r} is not YAML ({problem})'
            if not isinstance(content, dict):
                return (f'params file {path!r} is not a ROS parameters file (expected '
                        'NODE: {ros__parameters: {...}})')
    return None


@runtime_checkable
class Supervised(Protocol):
    """A node that ends its executable itself.

    `done` true: exit 0; `fatal` a reason: that line and exit 1; `shutdown()` finishes its work
    before the node is destroyed.
    """

    @property
    def done(self) -> bool:  # noqa: D102
        ...

    @property
    def fatal(self) -> Optional[str]:  # noqa: D102
        ...

    def shutdown(self) -> None:  # noqa: D102
        ...


def spin(make_node: Callable[[], Node], args: Optional[list[str]], program: str,
         fatal: tuple[type[BaseException], ...] = (), exit_code: int = 1,
         executor: Callable[[], Executor] = SingleThreadedExecutor) -> None:
    """Init, build the node, spin until a stop signal, clean up; bad start-up -> one line.

    `executor` makes the executor (rclpy's EventsExecutor, too: it is always spun with a
    timeout, the only way it runs callbacks in these wheels).

    `fatal` are the node's own start-up errors (exit `exit_code`); rclpy's parameter and
    argument errors exit 1. A `Supervised` node whose `fatal` becomes a reason (found by one of
    its threads) stops the executable with that line and exit code 1; one whose `done` becomes
    true ends it with 0; its `shutdown()` runs before it is destroyed.
    """
    stop = threading.Event()
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, frame: stop.set())
    if startup.stop_signal is not None:  # it came before these handlers and was not raised
        stop.set()
    node = None
    code = 0
    bad_arguments = ros_arguments_error(sys.argv if args is None else args)
    if bad_arguments:
        print(f'{program}: {bad_arguments}', flush=True)
        raise SystemExit(1)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        spinner = executor()
        spinner.add_node(node)
        supervised = node if isinstance(node, Supervised) else None
        while not stop.is_set() and rclpy.ok():
            spinner.spin_once(timeout_sec=SPIN_PERIOD)
            if supervised is None:
                continue
            if supervised.done:
                break  # the node finished its work (replay_node at the end of the bag)
            reason = supervised.fatal
            if reason:
                print(f'{program}: {reason}', flush=True)
                code = 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except fatal as error:
        print(f'{program}: {error}', flush=True)
        code = exit_code
    except ParameterException as error:
        print(f'{program}: {startup_message(error)}', flush=True)
        code = 1
    except Exception as error:
        if error.__class__.__name__ != 'RCLError':
            raise
        print(f'{program}: {startup_message(error)}', flush=True)
        code = 1
    finally:
        if node is not None:
            if isinstance(node, Supervised):
                node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        raise SystemExit(code)
