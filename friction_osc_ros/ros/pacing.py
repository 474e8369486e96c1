"""Pacing of the plant loop, without ROS: real-time deadlines, lockstep step grid, command waits.

The node's loop thread owns a pacer; the executor thread hands it commands and requests through
the thread-safe queues here. Everything takes its clock and sleep as arguments so that it is
unit-tested without DDS and without waiting (tests/test_pacing.py).
"""
import array
import collections
import math
import threading
import time
from typing import Callable, Generic, Optional, TypeVar

#: Largest wall-time gap integrated in one realtime step [s]; longer stalls are cut (and counted).
MAX_CATCH_UP = 0.25
#: Window [s] over which overruns and refused steps set the loop's diagnostic level.
STATUS_WINDOW = 5.0

Clock = Callable[[], float]
T = TypeVar('T')


class RecentCounter:
    """A running total and the count of the last `window` seconds (diagnostics judge the latter).

    One VM stall must not leave the status WARN forever: the level follows `recent()`, the
    total stays a value in the report.
    """

    def __init__(self, window: float = STATUS_WINDOW, clock: Clock = time.monotonic) -> None:
        self.total = 0
        self._window, self._clock = window, clock
        self._times: collections.deque = collections.deque()

    def add(self, n: int = 1) -> None:
        """Count `n` events now."""
        self.total += n
        self._times.append((self._clock(), n))

    def recent(self) -> int:
        """Events in the last `window` seconds."""
        horizon = self._clock() - self._window
        while self._times and self._times[0][0] < horizon:
            self._times.popleft()
        return sum(n for _, n in self._times)


class LoopWindow:
    """When the loop thread sleeps to its deadline: the time other threads may hold the GIL.

    A thread holding the GIL when the loop's sleep ends delays the step until it lets go (up to
    Python's switch interval, whatever the loop's priority). A helper with Python work (the
    recorder) does it in pieces, each after `wait_for_slack`: while the loop sleeps and the
    piece ends before the loop's deadline. A helper never wakes at the deadline itself: it waits
    for the loop's next sleep. Without a paced loop (lockstep, after `release`) the window is
    always open.

    Parameters
    ----------
    clock, sleep : callable
        Steady clock [s] (the loop's) and sleep function (time.monotonic and time.sleep by
        default), as `RealtimePacer` takes them.
    wait : callable, optional
        wait(event, timeout [s]) -> bool, how a helper waits for the loop's next sleep (the
        event's own wait by default).
    """

    def __init__(self, clock: Clock = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 wait: Optional[Callable[[threading.Event, float], bool]] = None) -> None:
        self._clock, self._sleep = clock, sleep
        self._wait = wait or (lambda event, timeout: event.wait(timeout))
        self._until = math.inf  # the loop's deadline while it sleeps; -inf while it works
        self._woke: Optional[float] = None
        #: How long the loop worked between its last two sleeps [s].
        self.work = 0.0
        self._asleep = threading.Event()
        self._asleep.set()

    def sleeping_until(self, deadline: float) -> None:
        """The loop thread is about to sleep until `deadline` [s]."""
        if self._woke is not None:
            self.work = self._clock() - self._woke
        self._until = deadline
        self._asleep.set()

    def working(self) -> None:
        """The loop thread woke up: it needs the GIL until its next sleep."""
        self._asleep.clear()
        self._until = -math.inf
        self._woke = self._clock()

    def release(self) -> None:
        """No more deadlines (the loop ended): the window stays open."""
        self._until = math.inf
        self._asleep.set()

    def room(self) -> float:
        """Seconds the loop sleeps on (inf without a paced loop; negative while it works)."""
        return self._until - self._clock()

    def wait_for_slack(self, need: float, patience: float) -> bool:
        """Wait until the loop sleeps for at least `need` s more; False after `patience` s.

        (Then the caller goes ahead anyway: a loop that never sleeps long enough must not
        starve it.)
        """
        give_up = self._clock() + patience
        while True:
            now, until = self._clock(), self._until
            if until - now >= need:
                return True
            if now >= give_up:
                return False
            if until > now:  # asleep, but too close to its deadline: past it, and its work
                self._sleep(min(until + 1.5 * self.work, give_up) - now)
            self._wait(self._asleep, max(give_up - self._clock(), 0.0))


class RealtimePacer:
    """Deadlines every `period` seconds on a steady clock; elapsed wall time per tick.

    Parameters
    ----------
    period : float
        Loop period [s].
    clock, sleep : callable
        Steady clock [s] and sleep function (time.monotonic and time.sleep by default).
    window : LoopWindow, optional
        Told when the loop sleeps to its deadline and when it works (for the helper threads).
    """

    def __init__(self, period: float, clock: Clock = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 window: Optional[LoopWindow] = None) -> None:
        if not period > 0:
            raise ValueError(f'`period` must be positive, got {period!r}.')
        self.period = period
        self._clock, self._sleep, self._window = clock, sleep, window
        self._deadline = self._last = self._started = clock()
        #: How late the tick last started [s]: its start against its deadline (>= 0).
        self.lateness = 0.0

    def wait(self) -> bool:
        """Sleep to the next deadline; True if this tick overran (late by more than a period).

        A stall longer than `MAX_CATCH_UP` moves the deadline to now instead of bursting.
        """
        self._deadline += self.period
        delay = self._deadline - self._clock()
        if delay > 0:
            if self._window is not None:
                self._window.sleeping_until(self._deadline)
            self._sleep(delay)
        self._started = self._clock()
        late = self._started - self._deadline
        if self._window is not None:
            self._window.working()
        self.lateness = max(late, 0.0)
        if late > MAX_CATCH_UP:
            self._deadline = self._clock()
        return late > self.period

    def slack(self) -> float:
        """Time left [s] until the next deadline (negative: behind)."""
        return self._deadline + self.period - self._clock()

    def elapsed(self) -> float:
        """Wall time [s] from the last tick's start (or `resync`) to this one's.

        At most `MAX_CATCH_UP`, never < 0. Taken at the wake-up, not when the loop gets to it:
        the steps' time base does not jitter with the work done before them.
        """
        elapsed = self._started - self._last
        self._last = max(self._started, self._last)  # (a resync after the wake-up counts)
        return min(max(elapsed, 0.0), MAX_CATCH_UP)

    def resync(self) -> None:
        """Forget the wall time spent so far (after a reset or a resume): it is not simulated."""
        self._last = self._clock()


class LatenessLog:
    """Every step's lateness [s], for the recent window and the whole run.

    Parameters
    ----------
    window : int
        Steps in the recent window (STATUS_WINDOW seconds at the loop's rate).
    """

    def __init__(self, window: int) -> None:
        self._window = window
        self._values = array.array('d')

    def add(self, lateness: float) -> None:
        """One step's lateness [s]."""
        self._values.append(lateness)

    def __len__(self) -> int:
        return len(self._values)

    def summary(self, recent: bool = True, bound: float = math.inf) -> dict[str, float]:
        """p50, p99, p99.9 and max [ms] of the recent window (or the whole run).

        And the fraction of steps later than `bound` [s].
        """
        import numpy as np
        values = np.frombuffer(self._values, dtype=float)
        if recent:
            values = values[-self._window:]
        if not len(values):
            return {}
        p50, p99, p999 = np.percentile(values, (50.0, 99.0, 99.9)) * 1e3
        return {'lateness_p50_ms': float(p50), 'lateness_p99_ms': float(p99),
                'lateness_p99.9_ms': float(p999), 'lateness_max_ms': float(values.max() * 1e3),
                'late_fraction': float(np.mean(values > bound)), 'steps': float(len(values))}


class StepGrid:
    """Lockstep time: step k is at exactly k * step (stamps on the grid, no accumulated rounding).

    Parameters
    ----------
    step : float
        Step [s]; it is rounded to whole nanoseconds, the resolution of ROS stamps.
    """

    def __init__(self, step: float) -> None:
        self.step_ns = round(step * 1e9)
        if self.step_ns < 1:
            raise ValueError(f'`step` must be at least 1 ns, got {step!r}.')
        self.index = 0

    def time_of(self, index: int) -> float:
        """Time [s] of step `index`."""
        return index * self.step_ns * 1e-9

    def stamp_ns(self, index: int) -> int:
        """Stamp [ns] of step `index`."""
        return index * self.step_ns


class CommandQueue(Generic[T]):
    """FIFO of commands answering states one by one (wait_for_command lockstep, PX4-style)."""

    def __init__(self) -> None:
        self._items: collections.deque = collections.deque()
        self.condition = threading.Condition()

    def put(self, item: T) -> None:
        """Append an answer and wake the loop."""
        with self.condition:
            self._items.append(item)
            self.condition.notify_all()

    def pending(self) -> bool:
        """True if an answer is queued."""
        with self.condition:
            return bool(self._items)

    def pop(self) -> Optional[T]:
        """The oldest answer, or None if there is none."""
        with self.condition:
            return self._items.popleft() if self._items else None

    def clear(self) -> None:
        """Drop every queued answer (reset)."""
        with self.condition:
            self._items.clear()

    def wait(self, timeout: float, interrupted: Callable[[], bool],
             clock: Clock = time.monotonic) -> bool:
        """Wait up to `timeout` s for an answer; False on time-out or when `interrupted()`."""
        deadline = clock() + timeout
        with self.condition:
            while not self._items:
                remaining = deadline - clock()
                if remaining <= 0 or interrupted():
                    return False
                self._block(remaining)
            return True

    def idle(self, timeout: float) -> None:
        """Sleep up to `timeout` s, or until woken (queued answers do not end it: paused)."""
        with self.condition:
            self._block(timeout)

    def _block(self, timeout: float) -> None:
        """Wait up to `timeout` s for a put or a wake (the condition is held)."""
        self.condition.wait(timeout)

    def wake(self) -> None:
        """Wake a waiting loop (a request or a stop arrived)."""
        with self.condition:
            self.condition.notify_all()


class _Request:
    __slots__ = ('action', 'answer', 'done', 'cancelled', 'lock')

    def __init__(self, action: Callable[[], tuple[bool, str]]) -> None:
        self.action = action
        self.answer = (False, 'timed out waiting for the plant loop')
        self.done = threading.Event()
        self.cancelled = False
        self.lock = threading.Lock()


class RequestQueue:
    """Requests (reset, pause, step) run on the loop thread between steps.

    A request that times out is cancelled: it never runs later, when nobody waits for it.
    """

    def __init__(self, wake: Callable[[], None]) -> None:
        self._queue: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._wake = wake

    def submit(self, action: Callable[[], tuple[bool, str]], timeout: float
               ) -> tuple[bool, str]:
        """Queue `action`; wait up to `timeout` s for the loop to run it; (success, message)."""
        request = _Request(action)
        with self._lock:
            self._queue.append(request)
        self._wake()
        if not request.done.wait(timeout):
            with request.lock:
                if not request.done.is_set():
                    request.cancelled = True
                    return False, f'timed out after {timeout:g} s waiting for the plant loop'
        return request.answer

    def pending(self) -> bool:
        """True if a request waits."""
        return bool(self._queue)

    def serve(self) -> int:
        """Run every queued request that was not cancelled; how many ran."""
        if not self._queue:  # the loop's every turn: no lock when nothing waits
            return 0
        ran = 0
        while True:
            with self._lock:
                if not self._queue:
                    return ran
                request = self._queue.popleft()
            with request.lock:
                if request.cancelled:
                    continue
                try:
                    request.answer = request.action()
                except Exception as error:  # a request never kills the loop
                    request.answer = (False, f'{error.__class__.__name__}: {error}')
                request.done.set()
                ran += 1
