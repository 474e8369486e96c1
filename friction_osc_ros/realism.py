"""Sensor and actuator realism in simulated time (pure numpy; the plant and the tests use it).

Sensors follow SDF's `<noise>` element as Gazebo's GaussianNoiseModel applies it: a bias drawn once
from N(bias_mean, bias_stddev) with a random sign, a dynamic bias that is a Gauss-Markov process
(phi = exp(-dt/tau), sigma_d = sqrt(-sigma_b^2 tau / 2 expm1(-2 dt / tau))), white noise
N(mean, stddev), and for `gaussian_quantized` rounding to `precision`. On top: a transport
`delay` (a sample is delivered at the first step at or after its time + delay, never early) and a
`dropout` probability per sample. The actuator takes the controller's force command through a
transport delay, a deadband, saturation, a rate limit and a first-order lag (exact discretisation),
in that order. Every random stream has its own generator, derived from one seed and the stream's
name, so adding a stream never changes another's numbers. The defaults are "no realism".
"""
import collections
from dataclasses import dataclass, fields
import math
from typing import Any, Optional
import zlib

import numpy as np

from .yamlfile import FieldError, show

NOISE_TYPES = ('none', 'gaussian', 'gaussian_quantized')
#: Samples are due when their time + delay is within this of the step time [s] (stamps are ns).
DUE_TOLERANCE = 1e-12


def stream(seed: int, name: str) -> np.random.Generator:
    """The random generator of stream `name` under `seed` (independent of every other stream)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [seed & 0xFFFFFFFF, zlib.crc32(name.encode())])))


def _check(condition: bool, name: str, message: str, value: Any) -> None:
    if not condition:
        raise FieldError(name, f'{message}, got {show(value)}')


@dataclass(frozen=True)
class NoiseSpec:
    """SDF `<noise>`: type, mean, stddev, bias_mean, bias_stddev, dynamic bias, precision."""

    type: str = 'none'
    mean: float = 0.0
    stddev: float = 0.0
    bias_mean: float = 0.0
    bias_stddev: float = 0.0
    dynamic_bias_stddev: float = 0.0
    dynamic_bias_correlation_time: float = 0.0
    precision: float = 0.0

    def __post_init__(self) -> None:
        _check(self.type in NOISE_TYPES, 'type', f'must be one of {NOISE_TYPES}', self.type)
        for f in fields(self):
            if f.name != 'type':
                value = getattr(self, f.name)
                _check(isinstance(value, (int, float)) and not isinstance(value, bool)
                       and math.isfinite(value), f.name, 'must be a finite number', value)
                object.__setattr__(self, f.name, float(value))
        for name in ('stddev', 'bias_stddev', 'dynamic_bias_stddev',
                     'dynamic_bias_correlation_time', 'precision'):
            _check(getattr(self, name) >= 0, name, 'must be >= 0', getattr(self, name))
        if self.type == 'gaussian_quantized':
            _check(self.precision > 0, 'precision', 'must be positive for gaussian_quantized',
                   self.precision)


@dataclass(frozen=True)
class SensorSpec:
    """One sensor: its noise, transport delay [s] and dropout probability [0, 1)."""

    noise: NoiseSpec = NoiseSpec()
    delay: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        _check(math.isfinite(self.delay) and self.delay >= 0, 'delay', 'must be >= 0 s',
               self.delay)
        _check(0.0 <= self.dropout < 1.0, 'dropout', 'must be in [0, 1)', self.dropout)


@dataclass(frozen=True)
class ActuatorSpec:
    """Force actuator: saturation [N], rate limit [N/s], lag [s], delay [s], deadband [N].

    Infinite limits and zero lag, delay and deadband (the defaults) pass the command through.
    """

    min: float = -math.inf
    max: float = math.inf
    rate_limit: float = math.inf
    time_constant: float = 0.0
    delay: float = 0.0
    deadband: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            _check(isinstance(value, (int, float)) and not isinstance(value, bool)
                   and not math.isnan(value), f.name, 'must be a number', value)
            object.__setattr__(self, f.name, float(value))
        _check(self.min <= self.max, 'min', f'must not exceed `max` ({self.max})', self.min)
        _check(self.rate_limit > 0, 'rate_limit', 'must be positive', self.rate_limit)
        for name in ('time_constant', 'delay', 'deadband'):
            value = getattr(self, name)
            _check(math.isfinite(value) and value >= 0, name, 'must be finite and >= 0', value)

    @property
    def ideal(self) -> bool:
        """True if the actuator passes the command through unchanged."""
        return self == ActuatorSpec()


class Sensor:
    """A sensor in simulated time: `measure(t, true_value)` per step -> the delivered value.

    Returns None at a step where nothing is delivered (a dropout, or nothing due yet because of
    the delay).
    """

    def __init__(self, spec: SensorSpec, seed: int, name: str) -> None:
        self.spec = spec
        self._noise = stream(seed, f'{name}/noise')
        self._dropout = stream(seed, f'{name}/dropout')
        n = spec.noise
        bias_rng = stream(seed, f'{name}/bias')
        bias = bias_rng.normal(n.bias_mean, n.bias_stddev) if n.bias_stddev > 0 else n.bias_mean
        self.bias = -bias if bias_rng.uniform() < 0.5 and n.bias_stddev > 0 else bias
        self._last_t: Optional[float] = None
        self._pending: collections.deque = collections.deque()
        self._ideal = spec == SensorSpec()

    def _noisy(self, t: float, value: float) -> float:
        n = self.spec.noise
        if n.type == 'none':
            return value
        dt = 0.0 if self._last_t is None else t - self._last_t
        if n.dynamic_bias_stddev > 0 and n.dynamic_bias_correlation_time > 0 and dt > 0:
            tau, sigma = n.dynamic_bias_correlation_time, n.dynamic_bias_stddev
            sigma_d = math.sqrt(-sigma * sigma * tau / 2 * math.expm1(-2 * dt / tau))
            self.bias = math.exp(-dt / tau) * self.bias + self._noise.normal(0.0, sigma_d)
        white = self._noise.normal(n.mean, n.stddev) if n.stddev > 0 else n.mean
        out = value + self.bias + white
        if n.type == 'gaussian_quantized':
            out = round(out / n.precision) * n.precision
        return out

    def measure(self, t: float, value: float) -> Optional[float]:
        """Sample the true `value` at time `t` [s]; the value delivered at `t`, or None."""
        if self._ideal:
            return value
        sample = self._noisy(t, value)
        self._last_t = t
        dropped = self.spec.dropout > 0 and self._dropout.uniform() < self.spec.dropout
        if self.spec.delay == 0.0:
            return None if dropped else sample
        if not dropped:
            self._pending.append((t + self.spec.delay, sample))
        delivered = None
        while self._pending and self._pending[0][0] <= t + DUE_TOLERANCE:
            delivered = self._pending.popleft()[1]  # the newest sample that is due
        return delivered


class StateSensors:
    """The position and velocity sensors of the plant, and when a state message goes out.

    A message goes out when the position sensor delivers a sample and the velocity sensor has
    delivered one (its latest is used); otherwise nothing is sent at that step (and a
    controller is not asked). Shared by the in-process runner and sim_node.
    """

    def __init__(self, specs: dict[str, SensorSpec], seed: int) -> None:
        self.position = Sensor(specs.get('position', SensorSpec()), seed, 'position')
        self.velocity = Sensor(specs.get('velocity', SensorSpec()), seed, 'velocity')
        self._velocity: Optional[float] = None

    def measure(self, t: float, x: float, v: float) -> Optional[tuple[float, float]]:
        """The (position [m], velocity [m/s]) message of time `t` [s], or None."""
        position = self.position.measure(t, x)
        velocity = self.velocity.measure(t, v)
        if velocity is not None:
            self._velocity = velocity
        if position is None or self._velocity is None:
            return None
        return position, self._velocity


class Actuator:
    """The force actuator in simulated time: `apply(t, dt, command)` -> force over the step."""

    def __init__(self, spec: ActuatorSpec) -> None:
        self.spec = spec
        self._ideal = spec.ideal
        self.force = 0.0
        self._limited = 0.0
        self._pending: collections.deque = collections.deque()
        self._delayed = 0.0

    def apply(self, t: float, dt: float, command: float) -> float:
        """Force [N] acting over [t, t + dt] for the `command` [N] given at `t`."""
        if self._ideal:
            self.force = command
            return command
        s = self.spec
        if s.delay > 0:
            self._pending.append((t + s.delay, command))
            while self._pending and self._pending[0][0] <= t + DUE_TOLERANCE:
                self._delayed = self._pending.popleft()[1]
            u = self._delayed
        else:
            u = command
        if abs(u) < s.deadband:
            u = 0.0
        u = min(max(u, s.min), s.max)
        if math.isfinite(s.rate_limit) and dt > 0:
            step = s.rate_limit * dt
            u = min(max(u, self._limited - step), self._limited + step)
        self._limited = u
        if s.time_constant > 0 and dt > 0:
            self.force += -math.expm1(-dt / s.time_constant) * (u - self.force)
        else:
            self.force = u
        return self.force
