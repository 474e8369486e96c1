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


def test_a_helper_waits_for_the_loops_next_sleep_not_for_its_deadline():
    clock = FakeClock()
    seen = []  # (what happened, when)

    def loop_sleeps_too_briefly():  # the loop works 50 ms, then sleeps only 2 ms
        clock.now += 0.05
        window.sleeping_until(clock.now + 0.002)
        seen.append(('loop sleeps 2 ms', clock.now))

    def loop_sleeps_long_enough():
        clock.now += 0.01
        window.sleeping_until(clock.now + 0.1)
        seen.append(('loop sleeps 100 ms', clock.now))

    loop = iter([loop_sleeps_too_briefly, loop_sleeps_long_enough])

    def wait(event, timeout):  # the helper waits for the loop's next sleep: the loop runs on
        if not event.is_set():
            next(loop)()
        return event.is_set()

    def sleep(seconds):  # the helper sleeps past the deadline; the loop wakes there and works
        deadline = clock.now + 0.002
        clock.now += seconds
        assert clock.now >= deadline
        window.working()
        seen.append(('loop woke', deadline))

    window = LoopWindow(clock, sleep, wait)
    window.working()
    assert window.wait_for_slack(0.005, patience=10.0)  # 5 ms of work
    assert [what for what, _ in seen] == ['loop sleeps 2 ms', 'loop woke', 'loop sleeps 100 ms']
    # it went ahead in the long sleep, at its start: not at the short sleep's deadline
    assert clock.now == seen[-1][1]


def test_a_helper_gives_up_waiting_after_its_patience():
    clock = FakeClock()

    def wait(event, timeout):  # a loop that never sleeps: the whole patience passes
        clock.now += timeout
        return event.is_set()

    window = LoopWindow(clock, clock.sleep, wait)
    window.working()
    started = clock.now
    assert not window.wait_for_slack(0.001, patience=0.01)
    assert clock.now == pytest.approx(started + 0.01)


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
