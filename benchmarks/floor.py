"""The floor of a periodic loop: a plain Python sleep-to-deadline loop, the peer of the plant's.

`python floor.py SECONDS RATE [CORE PRIORITY]` runs it with the real-time options (its core and
SCHED_FIFO priority, the collector frozen and off) and prints each tick's lateness [s].
"""
import gc
import os
import sys
import time


def floor_loop(rate: float, seconds: float) -> list[float]:
    """Each tick's lateness [s]: its start against its deadline."""
    period, late = 1.0 / rate, []
    deadline = time.monotonic()
    end = deadline + seconds
    while deadline < end:
        deadline += period
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        late.append(time.monotonic() - deadline)
    return late


if __name__ == '__main__':
    seconds, rate = float(sys.argv[1]), float(sys.argv[2])
    if len(sys.argv) > 3:
        os.sched_setaffinity(0, {int(sys.argv[3])})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(sys.argv[4])))
        gc.freeze()
        gc.disable()
    print(' '.join(f'{x:.9f}' for x in floor_loop(rate, seconds)))
