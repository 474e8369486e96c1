"""Running a scenario against a controller: in-process, or over DDS for a ROS command.

A Python callable runs in this process, a ROS command against sim_node (`ros_run`); both step
the same plant (`scenario.plant`) and judge with the same verdicts (`scenario.verdicts`). The
same scenario, seed and controller give identical arrays.
"""
import inspect
import math
import shlex
import time
from typing import Any, Callable, NamedTuple, Optional, Sequence, Union

import numpy as np

from ..dynamics import Trajectory
from ..scenario import (
    default_guard,
    INCOMPLETE,
    judge,
    not_evaluated,
    PASSED,
    reference_signals,
    RunRecord,
    Scenario,
    ScenarioPlant,
    ScenarioResult,
    transitions,
)
from .ros_run import run_ros_scenario

Controller = Callable[..., float]


def describe(controller: Any) -> str:
    """A controller's name for reports: a callable's qualified name, 'none'."""
    if controller is None:
        return 'none'
    name = getattr(controller, '__qualname__', None) or type(controller).__name__
    module = getattr(controller, '__module__', '') or ''
    return f'{module}.{name}'.lstrip('.') + ' (in-process)'


class Observation(NamedTuple):
    """What a controller with a fourth parameter sees besides (t, x, v)."""

    reference_position: float  # [m], NaN if the scenario gives none
    reference_velocity: float  # [m/s], NaN if the scenario gives none
    base_velocity: float  # [m/s], the belt speed in effect


def _with_observation(controller: Controller) -> Callable[[float, float, float, Observation],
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


def run_scenario(scenario: Scenario,
                 controller: Union[None, Controller, Sequence[str], str] = None,
                 seed: Optional[int] = None, log_path: Optional[str] = None,
                 guard: Optional[float] = None,
                 command_wait_timeout: Optional[float] = None) -> ScenarioResult:
    """Run `scenario` against a controller: a Python callable in-process, or a ROS 2 command.

    Parameters
    ----------
    scenario : Scenario
        The test.
    controller : callable, list of str or str, optional
        A callable `(t, x_measured, v_measured) -> force [N]`, or `(t, x, v, obs)` where `obs`
        (an `Observation`) has the reference and the belt speed, called every controller
        period at which a measurement is delivered, its command held until the next call; or the
        command (argv list, or one string) of a ROS 2 controller node, run over DDS against
        sim_node in scenario mode (`testing.ros_run`); None: no control (zero command).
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
        complete: the controller raised, returned a non-finite force, crashed or did not
        answer, the plant failed, or the guard ran out; the arrays hold what ran).
    """
    if isinstance(controller, (str, list, tuple)):
        line = controller if isinstance(controller, str) else shlex.join(controller)
        return run_ros_scenario(scenario, line, seed=seed, log_path=log_path, guard=guard,
                                verbose=False, command_wait_timeout=command_wait_timeout)
    control = _with_observation(controller) if callable(controller) else None
    began = time.monotonic()
    guard = default_guard(scenario) if guard is None else guard
    deadline = time.monotonic() + guard
    seed = scenario.seed if seed is None else seed
    plant = ScenarioPlant(scenario, seed)
    text = ''

    n, dt, every = scenario.steps, scenario.step_size, scenario.steps_per_command
    names = ('t', 'x', 'v', 'friction', 'stick', 'force_command', 'force_applied',
             'x_measured', 'v_measured', 'base_velocity', 'bristle')
    rows = {name: np.full(n + 1, np.nan) for name in names}
    rows['stick'] = np.zeros(n + 1, dtype=bool)
    record = RunRecord()
    command, measured = 0.0, [math.nan, math.nan]
    code, k = PASSED, 0
    for k in range(n + 1):
        t = k * dt
        engine = plant.engine
        sample = plant.measure(t)  # (every step: the sensors' streams advance alike)
        sampled = sample if k % every == 0 else None  # the controller samples its period
        if sampled is not None:
            measured = list(sampled)
        asked = control is not None and sampled is not None and k < n
        record.delivered.append(sampled is not None)
        record.asked.append(asked)
        if asked and control is not None:
            try:
                reference = plant.reference(t)
                command = float(control(t, measured[0], measured[1], Observation(
                    reference[0], reference[1], plant.belt_speed(t))))
            except Exception as error:  # the controller under test failed: the run stops
                text, code = (f'controller raised {error.__class__.__name__} at t = {t:.6g} s: '
                              f'{error}', INCOMPLETE)
                break
            if not math.isfinite(command):
                text, code = (f'controller returned a non-finite force {command!r} at '
                              f't = {t:.6g} s', INCOMPLETE)
                break
        applied = plant.actuator.apply(t, dt, command)
        for name, value in (('t', t), ('x', engine.x), ('v', engine.v),
                            ('friction', engine.friction), ('force_command', command),
                            ('force_applied', applied), ('x_measured', measured[0]),
                            ('v_measured', measured[1]), ('base_velocity', plant.belt_speed(t)),
                            ('bristle', math.nan if engine.bristle is None else engine.bristle)):
            rows[name][k] = value
        rows['stick'][k] = engine.stick
        if k == n:
            break
        if time.monotonic() > deadline:  # every step: one slow step must not outlast it
            text, code = (f'the wall-clock guard of {guard:g} s ran out at t = {t:.6g} s '
                          'simulated', INCOMPLETE)
            break
        events, failure = plant.advance(t, (k + 1) * dt, applied)
        record.events += events
        if failure is not None:
            text, code = f'plant failed: {failure}', INCOMPLETE
            break
    completed = code == PASSED
    end = k + 1 if completed else k
    signals = {name: values[:end] for name, values in rows.items()}
    signals.update(reference_signals(scenario, signals['t'], signals['x'], signals['v']))
    log = Trajectory(signals['t'], signals['x'], signals['v'], signals['friction'],
                     signals['stick'], transitions(signals), scenario.params)
    if completed:
        results, code = judge(signals, log, scenario)
    else:
        results = [not_evaluated(a, text) for a in scenario.assessments]
    result = ScenarioResult(scenario, seed, results, log, signals, code, text,
                            controller=describe(controller),
                            wall_time=time.monotonic() - began)
    if log_path is not None:
        from .record import write_log
        write_log(result, log_path, record)
        result.log_path = log_path
    return result
