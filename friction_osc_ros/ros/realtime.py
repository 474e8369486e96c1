"""Real-time options of the plant's loop thread: priority, cores, locked memory, GC policy.

As ros2_control's controller_manager gives its loop: a SCHED_FIFO priority, CPU affinity,
locked memory, and a garbage-collector policy that keeps collections off the deadline path.

Each option is applied where it belongs (the affinity of the other threads from the main thread
before they start, the loop thread's own priority and cores from that thread) and degrades to
normal scheduling with one line when the privilege is missing (no CAP_SYS_NICE, RLIMIT_RTPRIO 0,
a memlock limit); `in_effect` says what holds, for the diagnostics.
"""
import array
import collections.abc
import ctypes
import ctypes.util
import gc
import os
import sys
import threading
from typing import Any, Optional

#: mlockall's flags (linux/mman.h): the pages mapped now and those mapped later.
MCL_CURRENT, MCL_FUTURE = 1, 2
#: The GC policies: Python's own, or `deadline` (start-up heap frozen out of collections,
#: automatic collections off, young collections run by the loop when a tick has slack).
GC_POLICIES = ('default', 'deadline')


#: What `cpu_affinity` accepts (said in every refusal).
CORE_FORMS = ("a core 1, a list '0,2', a range '0-1' (text), or an integer array [0, 1] as "
              "ros2_control's controller_manager takes it")


def parse_cores(value: Any) -> tuple[int, ...]:
    """CPU cores from '1', '0,2', '0-1', an integer, or an integer array ('' or [] = none).

    A range's ends are checked against the cores that exist before it is expanded.

    Raises
    ------
    ValueError
        None of those forms, or a core this process may not use.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        value = str(value)
    elif isinstance(value, collections.abc.Sequence) and not isinstance(value, str) or \
            isinstance(value, array.array):
        if not all(isinstance(c, int) and not isinstance(c, bool) for c in value):
            raise ValueError(f'an array must hold core numbers (integers): {CORE_FORMS}')
        value = ','.join(str(c) for c in value)
    elif not isinstance(value, str):
        raise ValueError(f'expected {CORE_FORMS}')
    available = os.sched_getaffinity(0)
    cores: set[int] = set()
    for part in (p.strip() for p in value.split(',') if p.strip()):
        low, _, high = part.partition('-')
        try:
            first, last = int(low), int(high or low)
        except ValueError:
            raise ValueError(f'{part[:40]!r} is no core or range: {CORE_FORMS}') from None
        if first < 0 or last < first:
            raise ValueError(f'{part[:40]!r} is no core range')
        if last > max(available):  # before expanding: a range of 4e9 cores is never built
            raise ValueError(f'core {last} is not one this process may use '
                             f'({sorted(available)})')
        cores.update(range(first, last + 1))
    missing = sorted(cores - available)
    if missing:
        raise ValueError(f'core {missing[0]} is not one this process may use '
                         f'({sorted(available)})')
    return tuple(sorted(cores))


class RealtimeSetup:
    """Applies the loop's real-time options; `in_effect` is what holds.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority of the loop thread (1-99; 0 = normal scheduling).
    cores : tuple of int
        The loop thread's cores (the other threads are kept off them where others remain).
    lock_memory : bool
        mlockall after start-up (no page faults on the deadline path).
    gc_policy : str
        One of GC_POLICIES.
    helper_priority : int
        SCHED_FIFO priority of every other thread of the process (0 = leave them): a GIL
        holder is never preempted by normal-priority load while the loop waits for the GIL.
    switch_interval : float
        Python's switch interval [s] (0 = leave Python's 5 ms): the longest another running
        thread keeps the GIL once the loop asks for it.
    logger : rclpy logger
        One line for each option that could not be applied.
    """

    def __init__(self, priority: int, cores: tuple[int, ...], lock_memory: bool,
                 gc_policy: str, logger: Any, helper_priority: int = 0,
                 switch_interval: float = 0.0) -> None:
        self.priority, self.cores, self.lock_memory = priority, cores, lock_memory
        self.gc_policy, self._logger = gc_policy, logger
        self.helper_priority, self.switch_interval = helper_priority, switch_interval
        self.in_effect: dict[str, str] = {
            'scheduling': 'SCHED_OTHER', 'loop_cores': 'any', 'memory_locked': 'no',
            'gc_policy': 'default', 'helper_scheduling': 'SCHED_OTHER',
            'gil_switch_interval_ms': f'{sys.getswitchinterval() * 1e3:g}'}

    def keep_others_off(self) -> None:
        """From the main thread, before the other threads start: they inherit other cores.

        (When the process has cores other than the loop's.)
        """
        if not self.cores:
            return
        others = os.sched_getaffinity(0) - set(self.cores)
        if others:
            os.sched_setaffinity(0, others)

    def enter_loop_thread(self) -> None:
        """From the loop thread at its start: its priority and cores, locked memory, the GC."""
        if self.cores:
            try:
                os.sched_setaffinity(0, self.cores)  # (0: this thread, on Linux)
                self.in_effect['loop_cores'] = ','.join(map(str, self.cores))
            except OSError as error:
                self._refused('cpu_affinity', error)
            else:
                self._move_others_off()
        if self.priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
                self.in_effect['scheduling'] = f'SCHED_FIFO {self.priority}'
            except OSError as error:  # EPERM: no CAP_SYS_NICE, RLIMIT_RTPRIO too low
                self._refused('thread_priority', error, 'CAP_SYS_NICE or RLIMIT_RTPRIO')
        if self.helper_priority > 0:
            self._raise_helpers()
        if self.switch_interval > 0:
            sys.setswitchinterval(self.switch_interval)
            self.in_effect['gil_switch_interval_ms'] = f'{self.switch_interval * 1e3:g}'
        if self.lock_memory:
            failure = _mlockall()
            if failure is None:
                self.in_effect['memory_locked'] = 'yes'
            else:
                self._refused('lock_memory', failure, 'CAP_IPC_LOCK or RLIMIT_MEMLOCK')
        if self.gc_policy == 'deadline':
            gc.collect()
            gc.freeze()  # the start-up heap is never scanned again
            gc.disable()
            self.in_effect['gc_policy'] = 'deadline (frozen, collected between steps)'

    def _move_others_off(self) -> None:
        """The threads already running (Fast DDS's start with the node) off the loop's cores.

        (Where they have others; threads they create later inherit theirs.)
        """
        loop = set(self.cores)
        for tid in _other_threads():
            try:
                allowed = os.sched_getaffinity(tid) - loop
                if allowed:
                    os.sched_setaffinity(tid, allowed)
            except OSError:  # the thread ended meanwhile
                continue

    def _raise_helpers(self) -> None:
        """Every other thread of the process to SCHED_FIFO `helper_priority`.

        Threads they create later inherit it.
        """
        refused = None
        for tid in _other_threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(self.helper_priority))
            except ProcessLookupError:  # the thread ended meanwhile
                continue
            except OSError as error:
                refused = error
                break
        if refused is not None:
            self._refused('helper_priority', refused, 'CAP_SYS_NICE or RLIMIT_RTPRIO')
        else:
            self.in_effect['helper_scheduling'] = f'SCHED_FIFO {self.helper_priority}'

    def collect_if(self, slack: float, period: float) -> None:
        """With the deadline policy: a young collection when the tick has half a period left."""
        if self.gc_policy == 'deadline' and slack > 0.5 * period and gc.get_count()[0] > 100:
            gc.collect(0)

    def _refused(self, name: str, error: OSError, needs: str = '') -> None:
        what = f' (it needs {needs})' if needs else ''
        self._logger.warning(f'`{name}` could not be applied: {error.strerror or error}{what}; '
                             'the loop runs without it')


def _other_threads() -> list[int]:
    """The native ids of this process's threads but the calling one."""
    me = threading.get_native_id()
    return [tid for tid in sorted(int(t) for t in os.listdir('/proc/self/task')) if tid != me]


def _mlockall() -> Optional[OSError]:
    """Lock the process's memory; the error, or None."""
    libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return None
    errno = ctypes.get_errno()
    return OSError(errno, os.strerror(errno))
