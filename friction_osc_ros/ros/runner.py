"""The `main()` every executable of the package shares (ros2/demos' talker shape).

SIGINT, SIGTERM and SIGHUP (a closed terminal) are handled here rather than by rclpy's default
handlers, which shut the context down at once: the node first stops its loop (finishing the step
in progress, so every topic has the same messages) and finalises its recording, then the context
goes down. The executor sleeps until it has work: a signal wakes it through a guard condition
(`signal.set_wakeup_fd`), and a supervised node's threads trigger their own when they end; each
idle pass of the executor would hold the GIL at a random instant of the plant's deadlines. A bad
start-up (a parameter out of range or of the wrong type, a params file that is
missing or not YAML, a node that refuses its configuration) prints one line and exits 1.
"""
import signal
import socket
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

#: Longest wait of the executor between two checks of the stop request and the node's `fatal`
#: [s]: a safety net, the stop signals and the node's threads wake it. Each pass over an idle
#: node rebuilds its wait set in Python, holding the GIL: 4 passes a second made some of a
#: 1 kHz plant's steps late (measured in-process: docs/hil.md).
SPIN_PERIOD = 5.0
#: The same for an executor without guard conditions (rclpy's C++ EventsExecutor): it polls.
POLL_PERIOD = 0.25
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


class SignalWake:
    """Wakes the executor when a stop signal arrives: it may be waiting in rcl (in C).

    Python runs a signal's handler only once the main thread is back in Python; the signal's
    byte on a wake-up socket (`signal.set_wakeup_fd`, written by the C-level handler) wakes a
    thread, which sets `stop` and triggers a guard condition of the node.
    """

    def __init__(self, node: Node, stop: threading.Event) -> None:
        self._stop = stop
        self._guard = node.create_guard_condition(lambda: None)
        self._reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._writer = writer
        self._previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._run, name='signal-wake', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                data = self._reader.recv(64)
            except OSError:
                return
            if not data:  # closed
                return
            if any(signum in STOP_SIGNALS for signum in data):
                self._stop.set()
                self._guard.trigger()

    def close(self) -> None:
        """Restore the previous wake-up fd; end the thread."""
        signal.set_wakeup_fd(self._previous)
        self._writer.close()  # the reader gets its end of file
        self._thread.join(timeout=1.0)
        self._reader.close()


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
    node, spinner, wake_on_signals = None, None, None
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
        if isinstance(spinner, Executor):  # rclpy's Python executors (not EventsExecutor)
            wake_on_signals = SignalWake(node, stop)
        period = POLL_PERIOD if wake_on_signals is None else SPIN_PERIOD
        while not stop.is_set() and rclpy.ok():
            spinner.spin_once(timeout_sec=period)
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
        if wake_on_signals is not None:
            wake_on_signals.close()
        if spinner is not None:
            spinner.shutdown()  # its guard conditions go before the context
        if node is not None:
            if isinstance(node, Supervised):
                node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        raise SystemExit(code)
