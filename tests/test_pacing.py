"""The loop's pacing without DDS: fake clocks, no waiting."""
import threading
import time

import pytest

from friction_osc_ros.ros.pacing import (
    CommandQueue,
    LoopWindow,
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
    clock.now += 0.0003  # work before the loop reads the elapsed time
    pacer.resync()  # reset / resume: what passed so far is not simulated...
    assert pacer.elapsed() == 0.0  # ...and the next elapsed time is never negative
    pacer.wait()  # the next tick counts from the resync
    assert pacer.elapsed() == pytest.approx(0.0007)
    assert pacer.wait() is False
    clock.now += 0.0004  # work before the loop reads the elapsed time: not in its time base
    assert pacer.elapsed() == pytest.approx(0.001)  # wake-up to wake-up


def test_the_pacer_opens_the_loop_window_only_while_it_sleeps():
    clock = FakeClock()
    window = LoopWindow(clock)
    assert window.wait_for_slack(1.0, 0.0)  # no paced loop: always open
    seen = []

    def sleep(seconds):
        # While the loop sleeps: room for work shorter than the sleep, none for longer.
        seen.append((window.wait_for_slack(0.9 * seconds, 0.0),
                     window.wait_for_slack(1.1 * seconds, 0.0)))
        clock.sleep(seconds)

    pacer = RealtimePacer(0.001, clock=clock, sleep=sleep, window=window)
    pacer.wait()
    clock.now += 0.0004  # the loop works 0.4 ms
    pacer.wait()
    assert seen == [(True, False), (True, False)]
    assert not window.wait_for_slack(0.0, 0.0)  # awake: the loop needs the GIL
    assert window.work == pytest.approx(0.0004)
    window.release()
    assert window.wait_for_slack(1.0, 0.0)


def _helper(window, need, patience):
    """Call wait_for_slack in a thread; (its answer, when it returned) once it does."""
    result = {}

    def run():
        result['fits'] = window.wait_for_slack(need, patience)
        result['at'] = time.monotonic()

    thread = threading.Thread(target=run)
    thread.start()
    return thread, result


def test_a_helper_waits_for_the_loops_next_sleep_not_for_its_deadline():
    window = LoopWindow()
    window.working()
    thread, result = _helper(window, 0.005, patience=10.0)
    time.sleep(0.05)
    assert 'at' not in result  # the loop works: the helper waits
    # The loop sleeps, but too close to its deadline for the helper's 5 ms of work...
    window.sleeping_until(time.monotonic() + 0.002)
    time.sleep(0.002)
    window.working()  # ...and works after it:
    time.sleep(0.05)
    assert 'at' not in result  # the helper does not take the GIL at the deadline
    slept = time.monotonic()
    window.sleeping_until(slept + 0.1)  # the next sleep has room
    thread.join(5.0)
    assert result['fits'] and slept <= result['at'] < slept + 0.05


def test_a_loop_that_never_leaves_room_delays_a_helper_by_its_patience_only():
    window = LoopWindow()
    window.working()
    started = time.monotonic()
    thread, result = _helper(window, 0.001, patience=0.05)
    thread.join(5.0)
    assert result['fits'] is False and 0.05 <= result['at'] - started < 1.0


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
