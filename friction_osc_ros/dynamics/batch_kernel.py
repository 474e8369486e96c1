"""N plants of the compiled switch model advanced together: one compiled call a step.

`PlantBatch` holds the states of N `CompiledSwitchEngine`s as arrays and advances them all to
the next grid time in one call of `_step_batch`, which runs, plant by plant, what
`CompiledSwitchEngine.advance_to` runs (the inputs set, the mode reclassified when they
change, then the same `_advance`), so each plant's state is bit for bit its single engine's
(tests/test_batch.py). `prange` spreads the plants over numba's threads when asked.
"""
from typing import Optional, Sequence

import numpy as np

from . import kernel
from .constants import Mode
from .kernel import CompiledSwitchEngine, EVENT_BUFFER, FINISHED, FULL, NO_BUDGET

try:
    from numba import njit, prange
except ImportError:  # numba is optional
    njit = None  # type: ignore[assignment]
    prange = range  # type: ignore[misc]


def _step_one(i, t, x, y, mode, h, stiffness, models, V, fc, t_end, advance, friction,
              status, events, no_samples):
    """Plant i of `_step_batch` (`events` and `no_samples`: scratch buffers)."""
    m = models[i]
    friction[i] = stiffness[i] * kernel._friction(
        mode[i], t[i], x[i], y[i], m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8])
    status[i] = FINISHED
    if not advance:
        return
    if V[i] != m[0] or fc[i] != m[1]:
        m[0], m[1] = V[i], fc[i]
        mode[i] = kernel._classify(t[i], x[i], y[i], V[i], fc[i], m[2], m[3], m[5], m[9])
    code = FULL
    ti, xi, yi, mi, hi = t[i], x[i], y[i], mode[i], h[i]
    while code == FULL:
        code, ti, xi, yi, mi, hi, _, _, _, _ = kernel._advance(
            ti, xi, yi, mi, hi, t_end[i], NO_BUDGET, m, -1.0, 0, 0, no_samples, events)
    t[i], x[i], y[i], mode[i], h[i] = ti, xi, yi, mi, hi
    status[i] = code


def _step_batch(t, x, y, mode, h, stiffness, models, V, fc, t_end, alive, advance, friction,
                status):
    """Record each alive plant's friction [N], then (if `advance`) set its inputs and advance.

    Per plant i, as `CompiledSwitchEngine`: friction of (mode, t, x, y) under the inputs in
    effect, times k; new inputs (V[i], fc[i]) that differ reclassify the mode; `_advance` to
    t_end[i] without samples. `status[i]` gets the kernel's code (FINISHED when not advanced).
    """
    events = np.empty((EVENT_BUFFER, 4))
    no_samples = np.empty((0, 5))
    for i in range(t.shape[0]):
        if alive[i]:
            _step_one(i, t, x, y, mode, h, stiffness, models, V, fc, t_end, advance, friction,
                      status, events, no_samples)


def _step_parallel(t, x, y, mode, h, stiffness, models, V, fc, t_end, alive, advance, friction,
                   status):
    """`_step_batch` over numba's threads (each plant its own scratch buffers)."""
    for i in prange(t.shape[0]):
        if alive[i]:
            _step_one(i, t, x, y, mode, h, stiffness, models, V, fc, t_end, advance, friction,
                      status, np.empty((EVENT_BUFFER, 4)), np.empty((0, 5)))


if njit is not None:
    _step_one = njit(cache=True, inline='always')(_step_one)
    _STEP_SERIAL = njit(cache=True)(_step_batch)
    _STEP_PARALLEL = njit(cache=True, parallel=True)(_step_parallel)


class PlantBatch:
    """The states of N compiled switch engines as arrays, advanced together.

    Built from the engines (their state, inputs, model and step size are read once); the
    engines are not advanced. `parallel` uses numba's threads over the plants.
    """

    def __init__(self, engines: Sequence[CompiledSwitchEngine], parallel: bool = False) -> None:
        if njit is None:
            raise RuntimeError('numba is not installed: the batched plant needs it')
        self.engines = list(engines)
        e = self.engines
        self.omega = np.array([engine._omega for engine in e])
        self.stiffness = np.array([engine._k for engine in e])
        self.t = np.array([engine._t for engine in e])
        self.x = np.array([engine._x for engine in e])
        self.y = np.array([engine._y for engine in e])
        self.mode = np.array([int(engine._mode) for engine in e], dtype=np.int64)
        self.h = np.array([engine._h for engine in e])
        self.models = np.array([engine._model for engine in e]).reshape(len(e), -1)
        self.models[:, 0] = [engine._inputs.V for engine in e]
        self.models[:, 1] = [engine._inputs.f_c for engine in e]
        self.friction = np.zeros(len(e))
        self.status = np.zeros(len(e), dtype=np.int64)
        self._step = _STEP_PARALLEL if parallel else _STEP_SERIAL

    @property
    def v(self) -> np.ndarray:
        """x' [m/s] of every plant (as `HybridEngine.v`)."""
        return self.y * self.omega

    @property
    def stick(self) -> np.ndarray:
        """True where the plant sticks."""
        return self.mode == int(Mode.STICK)

    def step(self, alive: np.ndarray, t1: Optional[float], base_velocity: np.ndarray,
             force: np.ndarray) -> np.ndarray:
        """Friction [N] of the current states; then (t1 not None) advance the alive plants.

        Each to t1 [s] with the belt speed [m/s] and force [N] held (`advance_to(t1,
        base_velocity, force, samples=False)` of each engine). Returns the failed plants' mask.
        """
        advance = t1 is not None
        if advance:
            V, fc, t_end = base_velocity / self.omega, force / self.stiffness, t1 * self.omega
        else:
            V = fc = t_end = self.t
        self._step(self.t, self.x, self.y, self.mode, self.h, self.stiffness, self.models, V,
                   fc, t_end, alive, advance, self.friction, self.status)
        return alive & (self.status != FINISHED)

    def failure(self, i: int) -> str:
        """The engine's message for plant i's failed advance (its engine takes its state)."""
        engine = self.engines[i]
        engine._t, engine._x, engine._y = float(self.t[i]), float(self.x[i]), float(self.y[i])
        engine._mode = Mode(int(self.mode[i]))
        return engine._outcome(int(self.status[i]), None)[1]


def batchable(engine: object) -> bool:
    """True if `engine` is a compiled switch engine (what `PlantBatch` advances)."""
    return njit is not None and type(engine) is CompiledSwitchEngine


def warm_up() -> None:
    """Compile the batch kernel now (numba caches it on disk)."""
    if njit is not None:
        from .params import OscillatorParams
        engine = CompiledSwitchEngine(OscillatorParams(mu_static=1.0, mu_kinetic=0.8,
                                                       base_velocity=0.5))
        batch = PlantBatch([engine])
        batch.step(np.ones(1, dtype=bool), 0.001, np.zeros(1), np.zeros(1))

