"""The loop's pacing without DDS: fake clocks, no waiting."""
import threading

import pytest

from friction_osc_ros.ros.pacing import (
    CommandQueue,
    MAX_CATCH_UP,
    RealtimePacer,
    RecentCounter,
    RequestQueue,
    StepGrid,
)


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        self.now += seconds


def test_recent_counter_forgets_old_events_but_keeps_the_total():
    clock = FakeClock()
    counter = RecentCounter(window=5.0, clock=clock)
    counter.add()
    counter.add(2)
    assert counter.recent() == 3 and counter.total == 3
    clock.now += 5.1
    assert counter.recent() == 0 and counter.total == 3


def test_realtime_pacer_deadlines_overruns_and_resync():
    clock = FakeClock()
    pacer = RealtimePacer(0.001, clock=clock, sleep=clock.sleep)
    assert not pacer.wait()
    assert pacer.elapsed() == pytest.approx(0.001)
    clock.now += 0.01  # a stall of ten periods
    assert pacer.wait()  # counted as an overrun
    assert pacer.elapsed() == pytest.approx(0.010)
    clock.now += 10.0  # a long stall is cut to MAX_CATCH_UP
    pacer.wait()
    assert pacer.elapsed() == MAX_CATCH_UP
    pacer.wait()
    pacer.resync()  # reset / resume: what passed so far is not simulated...
    assert pacer.elapsed() == 0.0  # ...and the next elapsed time is never negative


def test_step_grid_stamps_are_exact_multiples():
    grid = StepGrid(0.001)
    assert [grid.stamp_ns(k) for k in (0, 1, 3, 1_000_003)] == [0, 10**6, 3 * 10**6,
                                                                1_000_003 * 10**6]
    assert grid.time_of(3) == 3 * 10**6 * 1e-9
    with pytest.raises(ValueError):
        StepGrid(1e-12)


def test_command_queue_is_fifo_and_wait_times_out():
    clock = FakeClock()
    queue = CommandQueue()
    assert not queue.wait(0.0, lambda: False, clock=clock)
    queue.put(1.0)
    queue.put(None)
    assert queue.wait(1.0, lambda: False) and queue.pop() == 1.0 and queue.pop() is None
    assert queue.pop() is None


def test_idle_sleeps_even_with_answers_queued_and_wakes_on_request():
    import time
    queue = CommandQueue()
    queue.put(1.0)
    start = time.monotonic()
    queue.idle(0.05)
    assert time.monotonic() - start >= 0.04  # a paused loop does not spin on a queued answer
    threading.Timer(0.05, queue.wake).start()
    start = time.monotonic()
    queue.idle(5.0)
    assert time.monotonic() - start < 2.0


def test_a_timed_out_request_never_runs_later():
    ran = []
    requests = RequestQueue(wake=lambda: None)
    ok, message = requests.submit(lambda: (ran.append(1), (True, 'done'))[1], timeout=0.01)
    assert not ok and 'timed out' in message
    assert requests.serve() == 0 and ran == []


def test_requests_run_on_the_serving_thread_and_errors_become_answers():
    requests = RequestQueue(wake=lambda: None)
    answers = []

    def client():
        answers.append(requests.submit(lambda: (True, threading.current_thread().name), 5.0))
        answers.append(requests.submit(lambda: 1 / 0, 5.0))

    thread = threading.Thread(target=client)
    thread.start()
    while thread.is_alive():
        requests.serve()
    assert answers[0] == (True, threading.current_thread().name)
    assert answers[1][0] is False and 'ZeroDivisionError' in answers[1][1]
