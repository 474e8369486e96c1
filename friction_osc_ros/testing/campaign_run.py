"""One run of a campaign, as a worker runs it: its task, its row, its report.

A row depends only on the campaign, the run's index and the controller: the same on every
executor and number of workers.
"""
from dataclasses import dataclass
import math
import os
import tempfile
import time
from typing import Any, Optional

from ..campaign import Campaign
from ..scenario import BAD_SCENARIO, INCOMPLETE, Scenario, ScenarioError, ScenarioResult
from .batch_run import run_batch
from .journal import assessment_columns
from .pool import memory_bounded, MemoryExceeded
from .run import run_scenario
from .specs import ControlKind, ControllerSpec


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one run: no more than the base scenario and the run's values."""

    campaign: Campaign
    index: int
    controller: ControllerSpec
    guard: Optional[float] = None
    #: Its single-run report is made, naming the command that reproduces it ('' for none).
    report: str = ''
    #: The most its worker may grow to [bytes] (0: unbounded; the campaign's own pool only).
    memory: float = 0.0


def _run_one(scenario: Scenario, controller: ControllerSpec, seed: int,
             guard: Optional[float]) -> ScenarioResult:
    """One run with a fresh controller.

    A spec is constructed, an object copied, a ROS command started against its own plant on a
    free ROS domain (never a shared ROS_DOMAIN_ID).
    """
    if controller.kind is ControlKind.ROS_COMMAND:
        from .ros_run import free_domain, run_ros_scenario
        domain, lock = free_domain()
        try:
            return run_ros_scenario(scenario, controller.command, seed=seed, domain=domain,
                                    guard=guard, verbose=False)
        finally:
            lock.close()
    return run_scenario(scenario, controller=controller.fresh(), seed=seed, guard=guard)


def execute_run(task: RunTask) -> tuple[dict[str, Any], Optional[str]]:
    """Run `task.index` of its campaign (in a worker): its row, and its HTML report if asked.

    A draw the scenario refuses is exit 2, a run that raised exit 3; neither raises.
    """
    campaign, index = task.campaign, task.index
    began = time.monotonic()
    row = incomplete_row(task, '')
    html = None
    try:
        scenario = campaign.scenario_of(index)
    except ScenarioError as error:
        row.update(exit_code=BAD_SCENARIO, message=f'not a valid plant: {error}'.splitlines()[0])
    else:
        try:
            with memory_bounded(task.memory):
                result = _run_one(scenario, task.controller, row['seed'], task.guard)
        except MemoryExceeded:
            row['message'] = (f"the run's worker grew past its memory limit of "
                              f'{task.memory / 2**30:.3g} GiB')
        except Exception as error:  # a controller spec that fails in the worker, a ROS start-up
            row['message'] = f'{error.__class__.__name__}: {error}'.splitlines()[0]
        else:
            fill_row(row, campaign, result)
            if task.report:
                html = _report_html(result, {
                    'campaign': f'{campaign.name} ({campaign.path})', 'run': str(index),
                    'seed': str(row['seed']),
                    **{path: repr(value) for path, value in campaign.values(index).items()},
                    'reproduce': task.report})
    row['wall_time'] = time.monotonic() - began
    return row, html


def fill_row(row: dict[str, Any], campaign: Campaign, result: ScenarioResult) -> None:
    """Put a run's exit code, message and assessment columns into its row."""
    row.update(exit_code=result.exit_code, message=result.message)
    for base, verdict in zip(campaign.scenario.assessments, result.assessments, strict=True):
        row.update(dict(zip(assessment_columns(base.name), (
            verdict.value, verdict.limit, verdict.margin, verdict.passed), strict=True)))


@dataclass(frozen=True)
class BatchTask:
    """Runs of a campaign a worker runs together (`batch_run.run_batch`): one task."""

    campaign: Campaign
    indices: tuple[int, ...]
    controller: ControllerSpec
    guard: Optional[float] = None
    memory: float = 0.0

    def runs(self) -> list[RunTask]:
        """The batch's runs as single-run tasks."""
        return [RunTask(self.campaign, i, self.controller, self.guard, memory=self.memory)
                for i in self.indices]


def execute_batch(task: BatchTask) -> list[dict[str, Any]]:
    """The rows of a batch's runs: the rows `execute_run` gives each (in a worker).

    The runs whose draw is a valid plant are stepped together, a batch per grid; a batch that
    raises (its worker's memory bound, a fault of the machinery) is run again run by run.
    """
    began = time.monotonic()
    campaign = task.campaign
    rows: dict[int, dict[str, Any]] = {}
    groups: dict[tuple[int, float, int], list[tuple[int, Scenario]]] = {}
    for run in task.runs():
        rows[run.index] = incomplete_row(run, '')
        try:
            scenario = campaign.scenario_of(run.index)
        except ScenarioError as error:
            rows[run.index].update(exit_code=BAD_SCENARIO,
                                   message=f'not a valid plant: {error}'.splitlines()[0])
            continue
        grid = (scenario.steps, scenario.step_size, scenario.steps_per_command)
        groups.setdefault(grid, []).append((run.index, scenario))
    for members in groups.values():
        indices = [i for i, _ in members]
        try:
            with memory_bounded(task.memory):
                results = run_batch([s for _, s in members], task.controller,
                                    [rows[i]['seed'] for i in indices],
                                    _batch_guard(task, members))
        except Exception:  # (MemoryExceeded too): each run on its own, as a single run
            for run in task.runs():
                if run.index in indices:
                    rows[run.index] = execute_run(run)[0]
            continue
        for i, result in zip(indices, results, strict=True):
            fill_row(rows[i], campaign, result)
    share = (time.monotonic() - began) / max(1, len(rows))
    for row in rows.values():
        if math.isnan(row['wall_time']):
            row['wall_time'] = share
    return [rows[i] for i in task.indices]


def _batch_guard(task: BatchTask, members: list[tuple[int, Scenario]]) -> Optional[float]:
    """The batch's wall-clock guard: the sum of its runs' guards [s]."""
    if task.guard is None:
        return None
    return task.guard * len(members)


def incomplete_row(task: RunTask, message: str) -> dict[str, Any]:
    """The row of a run that did not complete (exit 3), its assessments not evaluated."""
    campaign, index = task.campaign, task.index
    row: dict[str, Any] = {'index': index, 'seed': campaign.seed_of(index),
                           'exit_code': INCOMPLETE, 'message': message,
                           'wall_time': math.nan, **campaign.values(index)}
    for a in campaign.scenario.assessments:
        row.update(dict(zip(assessment_columns(a.name), (math.nan, math.nan, math.nan, None),
                            strict=True)))
    return row


def _report_html(result: ScenarioResult, run: dict[str, str]) -> str:
    from .report import write_report
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'report.html')
        write_report(result, path, run)
        with open(path, encoding='utf-8') as f:
            return f.read()


def worker_peak_memory(_: object = None) -> int:
    """The peak resident memory of the calling process [bytes] (a probe task for workers)."""
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


