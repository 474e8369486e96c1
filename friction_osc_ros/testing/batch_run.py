"""Running N variants of a scenario together against one in-process controller.

A controller object with `vectorized = True` is asked once a controller period for every plant
asked (`scenario.batch.BatchObservation`); any other callable is called per plant (one fresh
instance each: correct, slower). The results are the per-run results: a vectorised call that
raises, answers something that is not forces[M] or outlasts the wall-clock guard says nothing
about which plant caused it, so the batch's variants are run again one by one
(`run_scenario`), whose rows are then the batch's.
"""
import math
import time
from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..scenario import ControllerError, default_guard, Observation, Scenario, ScenarioResult
from ..scenario.batch import BatchObservation, BatchStepper
from ..scenario.stepper import StepView
from ..yamlfile import show
from .run import CallablePort, result_of, run_scenario, with_observation
from .specs import ControlKind, ControllerSpec, parse_controller, UsageError
from .watchdog import bounded, exits_raise, Overrun


class BatchCallError(Exception):
    """A vectorised call failed as a whole: the batch is run again run by run."""


def vectorized(controller: Any) -> bool:
    """True if `controller` declares `vectorized = True` (called with arrays)."""
    return getattr(controller, 'vectorized', False) is True


class VectorPort:
    """The port of a vectorised controller: one call a period for the plants asked."""

    def __init__(self, controller: Callable[..., Any]) -> None:
        self._control: Callable[..., Any] = with_observation(controller)

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray,
                 obs: BatchObservation) -> tuple[np.ndarray, dict[int, str]]:
        """Forces of the plants asked; a non-finite entry fails its plant alone."""
        try:
            answer = self._control(t, x, v, obs)
        except (Exception, SystemExit) as error:
            raise BatchCallError(f'{error.__class__.__name__}: {error}') from None
        if (not isinstance(answer, np.ndarray) or answer.shape != x.shape
                or answer.dtype.kind not in 'fiu'):
            raise BatchCallError(f'answered {type(answer).__name__}, not {len(x)} forces')
        forces = answer.astype(float)  # (a copy: the stepper keeps it)
        finite = np.isfinite(forces)
        bad = () if finite.all() else np.flatnonzero(~finite)
        failures = {int(obs.plants[j]): f'controller returned a non-finite force '
                                        f'{float(forces[j])!r} at t = {t:.6g} s'
                    for j in bad}
        return forces, failures


class PerPlantPort:
    """The port of a scalar callable in a batch: one instance per plant, called per plant."""

    def __init__(self, instances: Sequence[Any]) -> None:
        self._ports = [CallablePort(c) for c in instances]

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray,
                 obs: BatchObservation) -> tuple[np.ndarray, dict[int, str]]:
        """Each asked plant's force, as its own run's `CallablePort` answers."""
        forces, failures = np.zeros(len(x)), {}
        for j, i in enumerate(obs.plants.tolist()):
            view = StepView(0, t, (float(x[j]), float(v[j])), True, Observation(
                float(obs.reference_position[j]), float(obs.reference_velocity[j]),
                float(obs.base_velocity[j])), [], False)
            try:
                forces[j] = self._ports[i](view)
            except ControllerError as error:
                failures[i] = str(error)
        return forces, failures


#: Fewer variants than this run on the scalar stepper (`ScenarioStepper`): the arrays'
#: per-step cost (tens of microseconds a step) is paid back only over several plants
#: (bench_campaign's `batch` rows measure one run each way).
SCALAR_BELOW = 2


def run_batch(scenarios: Sequence[Scenario], controller: Any, seeds: Sequence[int],
              guard: Optional[float] = None, parallel: bool = False,
              scalar_below: int = SCALAR_BELOW) -> list[ScenarioResult]:
    """Run every scenario (one grid) against its own copy of `controller`: their results.

    The same results as `run_scenario(s, controller, seed)` for each (tests/test_batch.py).
    `guard` bounds the batch's wall time [s] (default: the sum of the runs' guards);
    `parallel` spreads the plants over numba's threads. Fewer than `scalar_below` scenarios
    run one by one on the scalar stepper, as a ROS command always does.
    """
    spec = parse_controller(controller)
    if spec.kind is ControlKind.ROS_COMMAND or len(scenarios) < scalar_below:
        return [_alone(s, spec, seed) for s, seed in zip(scenarios, seeds, strict=True)]
    began = time.monotonic()
    port = _port(spec, len(scenarios))
    stepper = BatchStepper(scenarios, seeds, port, parallel)
    guard = sum(default_guard(s) for s in scenarios) if guard is None else guard
    try:
        with bounded(guard), exits_raise():
            while not stepper.done:
                stepper.step()
    except (BatchCallError, Overrun):
        return [_alone(s, spec, seed) for s, seed in zip(scenarios, seeds, strict=True)]
    share = (time.monotonic() - began) / len(scenarios)
    return [result_of(s, seed, stepper.signals(i), stepper.failures.get(i, ''), spec, share)
            for i, (s, seed) in enumerate(zip(scenarios, seeds, strict=True))]


def _alone(scenario: Scenario, spec: ControllerSpec, seed: int) -> ScenarioResult:
    """One run with a fresh controller (an object copied), named as the batch names it."""
    control = spec if spec.kind is ControlKind.ROS_COMMAND else spec.fresh()
    result = run_scenario(scenario, control, seed=seed)
    result.controller = spec.describe()
    return result


def _port(spec: ControllerSpec, n: int) -> Any:
    if spec.kind is ControlKind.NONE:
        return None
    first = spec.fresh()
    if first is not None and vectorized(first):
        return VectorPort(first)
    return PerPlantPort([first] + [spec.fresh() for _ in range(n - 1)])


#: The most runs a batch holds by default (their signals are kept until they are judged:
#: about 0.8 MB a run of 10 000 steps).
DEFAULT_BATCH = 256


def batch_size(controller: ControllerSpec, batch: Optional[int], runs: int, workers: int) -> int:
    """How many runs a task steps together.

    `batch` if given; else the runs of a vectorised controller (or of none) spread over the
    workers (at most `DEFAULT_BATCH`), 1 for any other controller. A ROS controller never batches
    (UsageError for a `batch` above 1).
    """
    if batch is not None:
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise UsageError(f'--batch must be a whole number >= 1, got {show(batch)}')
        if batch > 1 and controller.kind is ControlKind.ROS_COMMAND:
            raise UsageError('--batch: a ROS controller never batches (each run has its own '
                             'plant and node); use --batch 1')
        return batch
    if controller.kind is ControlKind.ROS_COMMAND or (
            controller.kind is ControlKind.IN_PROCESS and not vectorized(controller.fresh())):
        return 1
    return max(1, min(DEFAULT_BATCH, math.ceil(runs / max(1, workers))))
