"""The plant's health: counters, throttled warnings and /diagnostics (diagnostic_updater's form).

The loop publishes diagnostics every `DIAGNOSTICS_PERIOD` of wall time; the level follows the
last `pacing.STATUS_WINDOW` seconds, the totals stay in the report.
"""
import math
import time
from typing import Any, Iterator, Optional

from ..analysis.cycles import CycleTracker
from ..dynamics import HybridEngine
from ..wire.topics import CLOCK, DIAGNOSTICS
from . import messages, parameters
from .outputs import PlantOutputs
from .pacing import LatenessLog, RecentCounter
from .parameters import Settings

#: Throttle period of repeated warnings [s].
WARN_PERIOD = 2.0
#: Wall time between diagnostics [s] (published from the loop, on the steady clock, so that a
#: paused lockstep plant or a use_sim_time plant still reports).
DIAGNOSTICS_PERIOD = 1.0


class Health:
    """What went wrong and how often, for the loop's status and the diagnostics.

    Parameters
    ----------
    logger : rclpy logger
        Where warnings go (each key at most once every `WARN_PERIOD`).
    name : str
        The node's fully qualified name (the diagnostics' status names).
    count_clocks : callable
        The number of /clock publishers on the domain (a second lockstep clock is an error).
    """

    def __init__(self, logger: Any, name: str, count_clocks: Any) -> None:
        self._logger, self._prefix, self._count_clocks = logger, name.lstrip('/'), count_clocks
        self.stats = {'steps': 0, 'rejected_commands': 0, 'lost_commands': 0,
                      'dropped_commands': 0,
                      'command_waits': 0, 'ignored_joint_commands': 0}
        self.overruns = RecentCounter()
        self.engine_errors = RecentCounter()
        self.lagging = RecentCounter()
        self.wait_timeouts = RecentCounter()
        self._last_warning: dict[str, float] = {}
        #: What is wrong with the accepted model (`parameters.model_warning`), or None.
        self.model_warning: Optional[str] = None
        #: Every realtime step's lateness (the realtime loop's), and the real-time options in
        #: effect (`realtime.RealtimeSetup.in_effect`).
        self.lateness: Optional[LatenessLog] = None
        self.realtime: dict[str, str] = {}
        self._recording_error_reported = False
        self._window = (time.monotonic(), 0, 0.0)
        self._next = time.monotonic() + DIAGNOSTICS_PERIOD

    def warn(self, key: str, text: str) -> None:
        """Log a warning, at most once every WARN_PERIOD per `key`."""
        now = time.monotonic()
        if now - self._last_warning.get(key, -math.inf) >= WARN_PERIOD:
            self._last_warning[key] = now
            self._logger.warning(text)

    def check_model(self, s: Settings) -> None:
        """Note (and log once per change) what is wrong with the model `s` accepts."""
        warning = parameters.model_warning(s)
        if warning and warning != self.model_warning:
            self._logger.warning(warning)
        self.model_warning = warning

    def due(self) -> bool:
        """True when the next diagnostics are due (and counts them as published)."""
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + DIAGNOSTICS_PERIOD
        return True

    def status(self, halted: Optional[str], paused: bool,
               outputs: PlantOutputs) -> tuple[bytes, str]:
        """Level and message of the loop, judged on the last STATUS_WINDOW seconds."""
        recorder = outputs.recorder
        if halted:
            return messages.ERROR, f'halted: {halted} (call ~/reset)'
        if recorder is not None and recorder.error:
            return messages.ERROR, f'recording stopped: {recorder.error}'
        if outputs.has(CLOCK) and self._count_clocks() > 1:
            return messages.ERROR, 'another node publishes /clock: simulated time is ambiguous'
        if self.lagging.recent():
            return messages.ERROR, 'the engine cannot keep up with real time'
        recent = [f'{counter.recent()} {what}' for counter, what in (
            (self.overruns, 'overruns'), (self.engine_errors, 'refused steps'),
            (self.wait_timeouts, 'command wait time-outs')) if counter.recent()]
        if recent:
            return messages.WARN, ', '.join(recent) + ' in the last 5 s'
        if self.model_warning:
            return messages.WARN, self.model_warning
        return messages.OK, 'paused' if paused else 'running'

    def diagnostics(self, outputs: PlantOutputs, engine: HybridEngine, tracker: CycleTracker,
                    stamp_ns: int, halted: Optional[str], paused: bool) -> Iterator[None]:
        """Publish /diagnostics (the loop's status and rates, the cycle analytics) in stages.

        Each stage is a fraction of a period; the message goes out after the last.

        A realtime loop runs one stage a tick: together they would overrun a 1 ms period. The
        values are those of the first stage's instant.
        """
        now, steps, sim_t = time.monotonic(), self.stats['steps'], engine.t
        x, v = engine.x, engine.v
        t0, steps0, sim0 = self._window
        self._window = (now, steps, sim_t)
        wall = max(now - t0, 1e-9)
        level, text = self.status(halted, paused, outputs)
        loop = {'achieved_rate_hz': (steps - steps0) / wall,
                'real_time_factor': (sim_t - sim0) / wall, 'sim_time_s': sim_t,
                'paused': float(paused), 'halted': halted or '', **self.stats,
                'overruns': self.overruns.total, 'engine_errors': self.engine_errors.total,
                'lagging_steps': self.lagging.total,
                'command_wait_timeouts': self.wait_timeouts.total,
                'model_warning': self.model_warning or '', **self.realtime}
        recorder = outputs.recorder
        if recorder is not None:
            loop['record_dropped'] = recorder.dropped
            loop['record_error'] = recorder.error or ''
            if recorder.error and not self._recording_error_reported:
                self._recording_error_reported = True
                self._logger.error(f'recording stopped: {recorder.error}; the plant keeps '
                                   'running, messages are counted as dropped')
        if self.lateness is not None:  # over the last STATUS_WINDOW seconds
            yield
            loop.update(self.lateness.summary(recent=True))
        yield
        analytics = tracker.report(x, v)
        yield
        msg = messages.diagnostics(stamp_ns, [
            messages.status(f'{self._prefix}: loop', level, text, loop),
            messages.status(f'{self._prefix}: cycle analytics', messages.OK,
                            'periodic' if analytics.get('periodic') else 'not periodic yet',
                            analytics)])
        outputs.publish(DIAGNOSTICS, msg, stamp_ns)
