"""A wall-clock bound on a block that runs user code (a controller, its factory).

The guard between steps cannot end a call that never returns; this can. In the main thread a
SIGALRM timer raises `Overrun` wherever the block is (a Python loop, `time.sleep`, a blocking
read that Python retries); in another thread the exception is set asynchronously and raised at
the thread's next bytecode (a Python loop; a C call that blocks is not interrupted there).
`Overrun` is a BaseException: a controller's `except Exception` does not swallow it.
"""
import contextlib
import ctypes
import math
import os
import signal
import threading
import time
from typing import Any, Iterator, NoReturn, Optional

#: What the message of a run cut by its wall-clock guard says (the campaign reads it).
GUARD_CUT = 'the wall-clock guard of'


class Overrun(BaseException):
    """The wall-clock bound of a block ran out."""


@contextlib.contextmanager
def bounded(seconds: float) -> Iterator[None]:
    """Raise `Overrun` in this thread once the block has run `seconds` of wall time.

    A bound that is not finite and positive bounds nothing. Blocks may nest in the main
    thread only if the inner one is shorter (the outer timer is restored after it).
    """
    if not (math.isfinite(seconds) and seconds > 0):
        yield
        return
    if threading.current_thread() is threading.main_thread():
        with _alarm(seconds):
            yield
    else:
        with _async(seconds):
            yield


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    def ring(signum: int, frame: Any) -> None:
        raise Overrun()

    previous = signal.signal(signal.SIGALRM, ring)
    began, outer = time.monotonic(), 0.0
    try:  # (the alarm may ring at any point from here: the handler is restored whatever)
        outer, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
    finally:
        signal.signal(signal.SIGALRM, previous)
        if outer:  # an enclosing bound (pytest-timeout's, say) goes on with what it has left
            signal.setitimer(signal.ITIMER_REAL,
                             max(outer - (time.monotonic() - began), 1e-3))


def interrupt(thread: int, exception: Optional[type[BaseException]],
              unless: Optional[threading.Event] = None) -> None:
    """Raise `exception` in `thread` at its next bytecode (None: clear one not yet raised).

    Not when `unless` is set (the block it was meant for has ended).
    """
    if unless is not None and unless.is_set():
        return
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(thread), None if exception is None else ctypes.py_object(exception))


@contextlib.contextmanager
def _async(seconds: float) -> Iterator[None]:
    target = threading.get_ident()
    done = threading.Event()
    timer = threading.Timer(seconds, interrupt, (target, Overrun, done))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        done.set()
        timer.cancel()
        timer.join()
        interrupt(target, None)  # one set between the block's end and `done`: never raised


_REAL_EXIT = os._exit
_EXIT_RAISES: set[int] = set()  # the threads in which os._exit raises (`exits_raise`)


def _exit(status: int) -> NoReturn:
    if threading.get_ident() in _EXIT_RAISES:
        raise SystemExit(status)
    _REAL_EXIT(status)


@contextlib.contextmanager
def exits_raise() -> Iterator[None]:
    """In this thread, `os._exit(code)` raises SystemExit(code) for the block.

    A controller under test that calls it fails its run instead of ending the tool (a serial
    campaign, friction_osc_test); every other thread exits as it always does.
    """
    os._exit = _exit  # (once installed, it is the real one for every thread not in a block)
    thread = threading.get_ident()
    try:
        _EXIT_RAISES.add(thread)
        yield
    finally:
        _EXIT_RAISES.discard(thread)
