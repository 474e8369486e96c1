"""The sensors and actuators of N plants on arrays, each drawn exactly as its single run draws.

`StateSensorBank` and `ActuatorBank` give, step by step, what N `realism.StateSensors` and
N `realism.Actuator`s give on a common grid (k dt), bit for bit (tests/test_batch.py): each
plant keeps its own generators (`realism.Sensor`'s), whose draws are taken in blocks (a
generator's block is its sequence of single draws), and every operation is the scalar one
element-wise. A sensor whose dynamic bias needs its per-step recursion is the scalar `Sensor`.
"""
import math
from typing import Optional, Sequence

import numpy as np

from .realism import ActuatorSpec, DUE_TOLERANCE, Sensor, StateSensors

#: Steps of random draws taken at once per plant.
BLOCK = 1024


class SensorBank:
    """One sensor (position or velocity) of N plants: `measure(k, values)` per grid step.

    Returns (delivered value [N], delivered mask [N]) as the N `Sensor.measure(k dt, value)`
    would, drawing from those sensors' own generators (which it takes over).
    """

    def __init__(self, sensors: Sequence[Sensor], step_size: float) -> None:
        self.sensors = list(sensors)  # (their generators and biases; their `measure` for
        self.dt = step_size           # a dynamic bias)
        n = len(self.sensors)
        scalar = [s.spec.noise.type != 'none' and s.spec.noise.dynamic_bias_stddev > 0
                  and s.spec.noise.dynamic_bias_correlation_time > 0 for s in self.sensors]
        self._scalar = np.flatnonzero(scalar)
        noise = [s.spec.noise for s in self.sensors]
        self._noisy = np.array([m.type != 'none' for m in noise]) & ~np.array(scalar, bool)
        self._bias = np.array([s.bias for s in self.sensors])
        self._draw = [i for i in range(n) if self._noisy[i] and noise[i].stddev > 0]
        self._mean = np.array([m.mean for m in noise])
        self._precision = np.array([m.precision if m.type == 'gaussian_quantized' else 0.0
                                    for m in noise])
        self._quantized = np.flatnonzero(self._noisy & (self._precision > 0))
        self._dropout = np.array([0.0 if scalar[i] else s.spec.dropout
                                  for i, s in enumerate(self.sensors)])
        self._drops = [i for i in range(n) if self._dropout[i] > 0]
        self._delay = np.array([s.spec.delay for s in self.sensors])
        self._delay[self._scalar] = 0.0
        self._delayed = bool(self._delay.any())
        self._all_noisy = bool(self._noisy.all())
        self._ideal = not (self._noisy.any() or self._drops or self._delayed
                           or len(self._scalar))
        depth = int(math.ceil(self._delay.max(initial=0.0) / step_size)) + 3
        self._ring_value = np.zeros((depth, n))
        self._ring_due = np.full((depth, n), math.inf)
        self._ring_step = np.full((depth, n), -1, dtype=np.int64)
        self._block = -1
        self._white = np.zeros((BLOCK, n))
        self._uniform = np.ones((BLOCK, n))

    def _refill(self, block: int) -> None:
        self._block = block
        self._white[:] = self._mean
        for i in self._draw:
            m = self.sensors[i].spec.noise
            self._white[:, i] = self.sensors[i]._noise.normal(m.mean, m.stddev, BLOCK)
        for i in self._drops:
            self._uniform[:, i] = self.sensors[i]._dropout.uniform(size=BLOCK)

    def measure(self, k: int, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The values delivered at step k for the true `values`, and where one is delivered."""
        n = len(values)
        if self._ideal:
            return values, np.ones(n, dtype=bool)
        if k // BLOCK != self._block:
            self._refill(k // BLOCK)
        row = k % BLOCK
        noisy = (values + self._bias) + self._white[row]
        samples = noisy if self._all_noisy else np.where(self._noisy, noisy, values)
        q = self._quantized
        if len(q):
            samples[q] = np.round(samples[q] / self._precision[q]) * self._precision[q]
        kept = ~(self._uniform[row] < self._dropout) if self._drops else np.ones(n, dtype=bool)
        t = k * self.dt
        if not self._delayed:
            out, delivered = samples, kept
        else:
            out, delivered = self._due(k, t, samples, kept)
        for i in self._scalar:
            value = self.sensors[i].measure(t, float(values[i]))
            delivered[i] = value is not None
            out[i] = math.nan if value is None else value
        return out, delivered

    def _due(self, k: int, t: float, samples: np.ndarray,
             kept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The newest kept samples due at step k (a sample is due at its time + delay)."""
        n = len(samples)
        slot = k % len(self._ring_step)
        self._ring_value[slot], self._ring_step[slot] = samples, np.where(kept, k, -1)
        self._ring_due[slot] = t + self._delay
        before = -math.inf if k == 0 else (k - 1) * self.dt + DUE_TOLERANCE
        due = ((self._ring_step >= 0) & (self._ring_due > before)
               & (self._ring_due <= t + DUE_TOLERANCE))
        newest = np.where(due, self._ring_step, -1).max(axis=0)
        return self._ring_value[newest % len(self._ring_step), np.arange(n)], newest >= 0


class StateSensorBank:
    """The position and velocity sensors of N plants (N `realism.StateSensors`, taken over).

    `measure(k, x, v)` -> (position [N], velocity [N], message mask [N]): a message goes out
    where the position sensor delivers and the velocity sensor has delivered (its latest).
    """

    def __init__(self, sensors: Sequence[StateSensors], step_size: float) -> None:
        self.position = SensorBank([s.position for s in sensors], step_size)
        self.velocity = SensorBank([s.velocity for s in sensors], step_size)
        self._velocity = np.full(len(sensors), math.nan)
        self._has_velocity = np.zeros(len(sensors), dtype=bool)

    def measure(self, k: int, x: np.ndarray,
                v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state messages of step k for the true (x [m], x' [m/s])."""
        position, has_position = self.position.measure(k, x)
        velocity, has_velocity = self.velocity.measure(k, v)
        self._velocity = np.where(has_velocity, velocity, self._velocity)
        self._has_velocity |= has_velocity
        return position, self._velocity, has_position & self._has_velocity


class ActuatorBank:
    """The force actuators of N plants (as N `realism.Actuator`s) on a grid of step `dt`.

    `apply(k, command[N])` -> force [N] acting over [k dt, (k + 1) dt].
    """

    def __init__(self, specs: Sequence[ActuatorSpec], step_size: float, steps: int) -> None:
        self.dt = step_size
        n = len(specs)
        self._ideal = all(s.ideal for s in specs)
        self.force = np.zeros(n)
        self._limited = np.zeros(n)
        self._min = np.array([s.min for s in specs])
        self._max = np.array([s.max for s in specs])
        self._deadband = np.array([s.deadband for s in specs])
        rates = [s.rate_limit for s in specs]
        self._limits = np.flatnonzero(np.isfinite(rates)) if step_size > 0 else np.empty(0, int)
        self._rate_step = np.array([r * step_size if math.isfinite(r) else math.inf
                                    for r in rates])
        lags = [s.time_constant > 0 and step_size > 0 for s in specs]
        self._lag = np.array(lags)
        self._gain = np.array([-math.expm1(-step_size / s.time_constant) if lag else 1.0
                               for s, lag in zip(specs, lags, strict=True)])
        delays = np.array([s.delay for s in specs])
        self._delayed = np.flatnonzero(delays > 0)
        #: Every plant delayed alike: one source step for all (the common case, no gathers).
        self._one_delay = len(self._delayed) == n and bool(np.all(delays == delays[0]))
        self._deadbands = bool(np.any(self._deadband > 0))
        self._saturates = bool(np.isfinite(self._min).any() or np.isfinite(self._max).any())
        self._all_lag = bool(self._lag.all())
        self._held = np.zeros(n)
        self._commands: Optional[np.ndarray] = None
        if len(self._delayed):
            times = np.arange(steps + 1) * step_size
            self._commands = np.zeros((steps + 1, n if self._one_delay else len(self._delayed)))
            # The newest command whose time + delay is due at each step (-1: none yet).
            self._source = np.stack([np.searchsorted(times + d, times + DUE_TOLERANCE,
                                                     side='right') - 1
                                     for d in delays[self._delayed]], axis=1)

    def apply(self, k: int, command: np.ndarray) -> np.ndarray:
        """The forces [N] over step k for the commands [N] in effect at k dt."""
        if self._ideal:
            self.force = command.copy()
            return self.force
        d = self._delayed
        if self._one_delay and self._commands is not None:
            self._commands[k] = command
            source = int(self._source[k, 0])
            u = self._commands[source].copy() if source >= 0 else self._held.copy()
        else:
            u = command.copy()
            if self._commands is not None:
                self._commands[k] = command[d]
                source = self._source[k]
                fresh = source >= 0
                self._held[d[fresh]] = self._commands[source[fresh], fresh.nonzero()[0]]
                u[d] = self._held[d]
        if self._deadbands:
            u[np.abs(u) < self._deadband] = 0.0
        if self._saturates:
            u = np.minimum(np.maximum(u, self._min), self._max)
        r = self._limits
        if len(r):
            u[r] = np.minimum(np.maximum(u[r], self._limited[r] - self._rate_step[r]),
                              self._limited[r] + self._rate_step[r])
        self._limited = u
        if self._all_lag:
            self.force = self.force + self._gain * (u - self.force)
        else:
            self.force = np.where(self._lag, self.force + self._gain * (u - self.force), u)
        return self.force
