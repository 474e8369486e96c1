"""The campaign's own process pool, hardened against the controllers it runs.

Spawned workers end with their parent (a SIGKILL of the campaign leaves none behind), each is
replaced after `WORKER_TASKS` runs (a controller that leaks is bounded), each run is bounded in
memory (`memory_bounded`: a run whose worker grows past the limit is its row, exit 3), and a
worker that dies (a segfault, `os._exit`) takes only the run it was running: the campaign
finds it by running the lost runs alone, journals it as exit 3, and goes on with a new pool.
"""
import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import threading
import time
from typing import Any, Callable, Iterator, Optional
import warnings

from .watchdog import interrupt

#: Runs a worker does before it is replaced.
WORKER_TASKS = 200
#: Local workers at most, per core.
MAX_WORKERS_PER_CORE = 4
#: A run's worker may grow to this resident size [bytes] (default of `--worker-memory`).
WORKER_MEMORY = 4 << 30
#: How often a worker checks its parent and its memory [s].
POLL = 0.2


class MemoryExceeded(BaseException):
    """A run's worker grew past its memory limit (raised in the run's thread)."""


def capped(workers: Optional[int]) -> int:
    """The worker count for this machine: `workers` (default the cores), at most 4 a core."""
    cores = os.cpu_count() or 1
    most = MAX_WORKERS_PER_CORE * cores
    if workers is not None and workers > most:
        warnings.warn(f'workers={workers} on {cores} cores: capped at {most}', stacklevel=3)
        return most
    return workers or cores


def process_pool(workers: Optional[int]) -> cf.ProcessPoolExecutor:
    """A spawn pool of `capped(workers)` workers that end with this process."""
    return cf.ProcessPoolExecutor(max_workers=capped(workers),
                                  mp_context=multiprocessing.get_context('spawn'),
                                  initializer=end_with_parent, initargs=(os.getpid(),),
                                  max_tasks_per_child=WORKER_TASKS)


def end_with_parent(parent: int) -> None:
    """In a worker: exit at once when the process that started it is gone."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(POLL)
        os._exit(1)

    threading.Thread(target=watch, name='end-with-parent', daemon=True).start()


def resident_bytes() -> int:
    """The resident set size of this process [bytes]."""
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


@contextlib.contextmanager
def memory_bounded(limit: float) -> Iterator[None]:
    """Raise `MemoryExceeded` in this thread if the process grows past `limit` bytes."""
    if not limit > 0:
        yield
        return
    target, done = threading.get_ident(), threading.Event()

    def watch() -> None:
        while not done.wait(POLL):
            if resident_bytes() > limit:
                interrupt(target, MemoryExceeded, done)
                return

    thread = threading.Thread(target=watch, name='memory-bound', daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        interrupt(target, None)


def death(exits: list[Optional[int]]) -> str:
    """What a worker's death says of it: the signal or the exit code."""
    code = next((c for c in exits if c not in (None, 0)), None)
    if code is None:
        return 'its worker died'
    return f'its worker died: signal {-code}' if code < 0 else f'its worker exited with {code}'


class WorkerDeathError(Exception):
    """The worker running a task died (the message says how)."""


class RenewingPool(cf.Executor):
    """The campaign's own pool: `process_pool`, renewed when a worker death breaks it.

    `isolated(fn, *args)` runs one task alone in a pool of its own: its result, or WorkerDeathError
    saying how the worker died.
    """

    def __init__(self, workers: Optional[int]) -> None:
        self.workers = capped(workers)
        self._pool = process_pool(self.workers)
        self._max_workers = self.workers  # (what `_in_flight` reads of a pool)

    def submit(self, fn: Callable[..., Any], /, *args: Any,  # noqa: D102
               **kwargs: Any) -> cf.Future:
        return self._pool.submit(fn, *args, **kwargs)

    def renew(self) -> None:
        """A new pool in place of a broken one."""
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = process_pool(self.workers)

    def isolated(self, fn: Callable[..., Any], /, *args: Any, timeout: float) -> Any:
        """fn(*args) alone in a spawned process of its own, within `timeout` [s].

        WorkerDeathError if the process dies, or does not answer in time (it is killed).
        """
        context = multiprocessing.get_context('spawn')
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=_send_result, args=(send, os.getpid(), fn, args),
                                  name='isolated-run', daemon=True)
        process.start()
        send.close()
        try:
            if not receive.poll(timeout):  # (the run's own guard has ended it by then)
                process.kill()
                process.join()
                raise WorkerDeathError(f'its worker did not answer within {timeout:g} s')
            outcome = receive.recv()  # the result, or EOF: the process died first
        except EOFError:
            process.join()
            raise WorkerDeathError(death([process.exitcode])) from None
        finally:
            receive.close()
        process.join()
        if isinstance(outcome, _Raised):
            raise outcome.error
        return outcome

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:  # noqa: D102
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


class _Raised:
    """An exception the isolated task raised, carried back to the campaign."""

    def __init__(self, error: BaseException) -> None:
        self.error = error


def _send_result(send: Any, parent: int, fn: Callable[..., Any], args: tuple) -> None:
    """In an isolated run's process: run fn(*args) and send its result (or its exception)."""
    end_with_parent(parent)
    try:
        outcome: Any = fn(*args)
    except Exception as error:  # handed back, as a pool would
        outcome = _Raised(error)
    send.send(outcome)
    send.close()
