"""Running a scenario against a controller: in-process, or over DDS for a ROS command.

A Python callable runs in this process as a loop around the scenario stepper
(`scenario.ScenarioStepper`); a ROS command runs against sim_node (`ros_run`), whose scenario
mode paces the same stepper. Both judge with the same verdicts: the same scenario, seed and
controller give identical arrays.
"""
import inspect
import math
import numbers
import os
import time
from typing import Any, Callable, Optional, Sequence, Union

from ..dynamics import Trajectory
from ..scenario import (
    ControllerError,
    default_guard,
    INCOMPLETE,
    judge,
    not_evaluated,
    Observation,
    Scenario,
    ScenarioPlant,
    ScenarioResult,
    ScenarioStepper,
    transitions,
)
from ..scenario.stepper import StepView, Trace
from ..yamlfile import show
from .ros_run import run_ros_scenario
from .specs import ControlKind, ControllerSpec, parse_controller
from .watchdog import bounded, exits_raise, GUARD_CUT, Overrun

Controller = Callable[..., float]

__all__ = ['CallablePort', 'Controller', 'force_of', 'Observation', 'run_scenario']


def with_observation(controller: Controller) -> Callable[[float, float, float, Observation],
                                                           float]:
    """`controller` as a four-argument callable: (t, x, v) ones are called without `obs`."""
    try:
        parameters = inspect.signature(controller).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: the three-argument form
        return lambda t, x, v, obs: controller(t, x, v)
    positional = [p for p in parameters if p.kind in (p.POSITIONAL_ONLY,
                                                      p.POSITIONAL_OR_KEYWORD)]
    if len(positional) >= 4 or any(p.kind is p.VAR_POSITIONAL for p in parameters):
        return controller
    return lambda t, x, v, obs: controller(t, x, v)


def force_of(answer: Any, t: float) -> float:
    """A controller's answer as a force [N]: a finite real number (not a bool, not text)."""
    if type(answer) is float and answer - answer == 0.0:  # the common case: finite float
        return answer
    if isinstance(answer, bool) or not isinstance(answer, numbers.Real):
        raise ControllerError(f'controller returned {type(answer).__name__} {show(answer)} '
                              f'at t = {t:.6g} s: a force is a real number [N]')
    force = float(answer)
    if not math.isfinite(force):
        raise ControllerError(f'controller returned a non-finite force {force!r} at '
                              f't = {t:.6g} s')
    return force


class CallablePort:
    """The controller port of an in-process run: a Python callable asked at its period.

    `calling` is True while the callable runs (what a wall-clock guard that runs out says).
    """

    def __init__(self, controller: Optional[Controller]) -> None:
        self._control = None if controller is None else with_observation(controller)
        self.calling = False

    def __call__(self, view: StepView) -> Optional[float]:
        """The callable's force for a step it is asked at (None: hold, or no control)."""
        if self._control is None or not view.asked or view.sampled is None:
            return None
        self.calling = True  # (still True if the guard's Overrun leaves the call)
        try:
            answer = self._control(view.t, view.sampled[0], view.sampled[1], view.observation)
        except (Exception, SystemExit) as error:  # the controller under test failed: it stops
            raise ControllerError(f'controller raised {error.__class__.__name__} at '
                                  f't = {view.t:.6g} s: {error}') from None
        self.calling = False
        return force_of(answer, view.t)


def run_scenario(scenario: Scenario,
                 controller: Union[None, Controller, Sequence[str], str, ControllerSpec] = None,
                 seed: Optional[int] = None, log_path: Optional[str] = None,
                 guard: Optional[float] = None,
                 command_wait_timeout: Optional[float] = None) -> ScenarioResult:
    """Run `scenario` against a controller: a Python callable in-process, or a ROS 2 command.

    Parameters
    ----------
    scenario : Scenario
        The test.
    controller : callable, str, list of str or ControllerSpec, optional
        Anything `specs.parse_controller` reads: a callable `(t, x_measured, v_measured) ->
        force [N]`, or `(t, x, v, obs)` where `obs` (an `Observation`) has the reference and
        the belt speed, called every controller period at which a measurement is delivered,
        its command held until the next call; `python:MODULE:FACTORY(ARGS)`; the command (argv
        list, or one string) of a ROS 2 controller node, run over DDS against sim_node in
        scenario mode (`testing.ros_run`); None or 'none': no control (zero command).
    guard : float, optional
        Wall-clock guard [s] (default: 60 s + 5 s per simulated second): a run that takes
        longer ends as incomplete (3).
    command_wait_timeout : float, optional
        A ROS run: wall time [s] the plant waits for each answer (default: the scenario's
        `controller.command_wait_timeout`, else sim_node's).
    seed : int, optional
        Overrides the scenario's seed.
    log_path : str, optional
        Also write the run as an MCAP log in rosbag2's layout (needs rclpy's serializer).

    Returns
    -------
    ScenarioResult
        `exit_code` 0 (every assessment passed), 1 (one failed), 3 (the run could not
        complete: the controller raised, returned no finite force, crashed or did not
        answer, the plant failed, or the guard ran out; the arrays hold what ran).
    """
    spec = parse_controller(controller)
    if spec.kind is ControlKind.ROS_COMMAND:
        return run_ros_scenario(scenario, spec.command, seed=seed, log_path=log_path,
                                guard=guard, verbose=False,
                                command_wait_timeout=command_wait_timeout)
    if log_path is not None and os.path.lexists(log_path):  # before the run, not after it
        raise FileExistsError(f'{log_path}: exists (a log is never overwritten)')
    began = time.monotonic()
    guard = default_guard(scenario) if guard is None else guard
    seed = scenario.seed if seed is None else seed
    port = CallablePort(spec.instance())
    stepper = ScenarioStepper(ScenarioPlant(scenario, seed), port)
    trace, text = Trace(scenario), ''
    try:
        with bounded(guard), exits_raise():  # a call that never returns is cut too
            while not stepper.done:
                record = stepper.step()
                if record.failure is not None:
                    text = record.failure
                    break
                trace.add(record)
    except Overrun:
        at = stepper.k * scenario.step_size
        text = (f'the controller did not return within {GUARD_CUT} {guard:g} s (asked at '
                f't = {at:.6g} s simulated)' if port.calling else
                f'{GUARD_CUT} {guard:g} s ran out at t = {at:.6g} s simulated')
    result = result_of(scenario, seed, trace.signals(), text, spec, time.monotonic() - began)
    if log_path is not None:
        from .record import write_log
        write_log(result, log_path, trace)
        result.log_path = log_path
    return result


def result_of(scenario: Scenario, seed: int, signals: dict[str, Any], text: str,
              spec: ControllerSpec, wall_time: float) -> ScenarioResult:
    """The result of a run's signals: judged, or not evaluated when `text` says why it ended."""
    log = Trajectory(signals['t'], signals['x'], signals['v'], signals['friction'],
                     signals['stick'], transitions(signals), scenario.params)
    if not text:
        results, code = judge(signals, log, scenario)
    else:
        results, code = [not_evaluated(a, text) for a in scenario.assessments], INCOMPLETE
    return ScenarioResult(scenario, seed, results, log, signals, code, text,
                          controller=spec.describe(), wall_time=wall_time)
