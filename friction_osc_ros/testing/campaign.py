"""Running a campaign: every run on an executor, each row journaled as it finishes.

    from friction_osc_ros.campaign import Campaign
    from friction_osc_ros.testing import run_campaign
    result = run_campaign(Campaign.load('config/campaigns/pid_hunting_robustness.yaml'),
                          'python:friction_osc_ros.testing.controllers:pid(0.8, 3, 4, 6, 0.001)')
    result.met, result.pass_rate, result.interval

Any `concurrent.futures.Executor` runs the runs (a `ProcessPoolExecutor`, dask's
`Client(...).get_executor()`, `SerialExecutor`). A run's row depends only on the campaign, its
index and the controller: the same with every executor and number of workers.

In the output folder: `runs.jsonl` (the journal: one JSON line per finished run, written as it
finishes; `resume=True` continues from it after a crash or SIGKILL), `runs.parquet` (the table,
rewritten atomically from the journal as runs finish, so it is always a complete file),
`scenario.yaml` (the base scenario the reproduce commands name) and `failures/` (the single-run
reports of the worst failed runs, re-run from their index).
"""
import concurrent.futures as cf
from dataclasses import dataclass, field
import math
import os
import shlex
import tempfile
import time
from typing import Any, Callable, Iterator, Optional, Sequence, Union

import numpy as np
import yaml

from ..campaign import Campaign, CampaignError, requirement_met, wilson_interval
from ..campaign.stats import worst_first
from ..dynamics import ExitCode
from ..scenario import (
    BAD_SCENARIO,
    default_guard,
    FAILED,
    INCOMPLETE,
    PASSED,
)
from ..scenario.overrides import format_assignment
from .batch_run import batch_size
from .campaign_run import BatchTask, execute_batch, execute_run, incomplete_row, RunTask
from .journal import assessment_columns, Journal, sorted_rows
from .pool import RenewingPool, WORKER_MEMORY, WorkerDeathError
from .specs import ControllerSpec, parse_controller
from .watchdog import GUARD_CUT

#: A controller for a campaign: what `specs.parse_controller` reads. A `python:` spec or a ROS 2
#: command is constructed or started for every run, a picklable callable copied for every run.
CampaignController = Union[None, str, Sequence[str], Callable[..., float], ControllerSpec]


class SerialExecutor(cf.Executor):
    """Runs every task at once in this process (an `Executor` without workers)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        """Run `fn(*args, **kwargs)` now; its result (or exception) in a done Future."""
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # handed to the caller, as a pool would
            future.set_exception(error)
        return future


@dataclass
class CampaignResult:
    """A campaign's rows and verdict (see `run_campaign`)."""

    campaign: Campaign
    rows: list[dict[str, Any]]
    out: str
    controller: str
    complete: bool = True
    message: str = ''
    #: Runs re-run for their reports whose verdict differed from their row (should be none).
    unreproducible: list[str] = field(default_factory=list)
    #: Worst runs cut by the wall-clock guard (incomplete: not judged for reproducibility).
    guard_cut: list[int] = field(default_factory=list)
    #: What the summary says besides the verdict (dropped journal rows, what was written).
    notes: list[str] = field(default_factory=list)
    #: Rows runs.parquet holds as last written (None: not written), and the journal's path.
    table_rows: Optional[int] = None
    journal_path: str = ''
    #: Single-run reports of the worst failed runs, by run index.
    failure_reports: dict[int, str] = field(default_factory=dict)
    wall_time: float = math.nan
    #: True if the controller was given as a spec or command (`reproduce_command` names it).
    spec_given: bool = True

    @property
    def judged(self) -> list[dict[str, Any]]:
        """The runs whose plant was valid (exit 0, 1 or 3): the pass rate's denominator."""
        return [r for r in self.rows if r['exit_code'] != BAD_SCENARIO]

    @property
    def passed(self) -> int:
        """Number of runs that passed."""
        return sum(r['exit_code'] == PASSED for r in self.rows)

    @property
    def invalid(self) -> int:
        """Number of draws the scenario refused (no valid plant): not in the pass rate."""
        return sum(r['exit_code'] == BAD_SCENARIO for r in self.rows)

    @property
    def pass_rate(self) -> float:
        """Passed over judged runs (nan without any)."""
        return self.passed / len(self.judged) if self.judged else math.nan

    def interval(self, confidence: float = 0.95) -> tuple[float, float]:
        """The Wilson interval of the pass rate."""
        return wilson_interval(self.passed, len(self.judged), confidence)

    @property
    def met(self) -> bool:
        """The requirement holds (never for an incomplete campaign)."""
        return self.complete and not self.unreproducible and requirement_met(
            self.passed, len(self.judged), self.campaign.pass_rate, self.campaign.confidence)

    @property
    def exit_code(self) -> int:
        """0 requirement met, 1 not met, 3 the campaign could not complete."""
        if not self.complete or self.unreproducible:
            return INCOMPLETE
        return PASSED if self.met else FAILED

    def assessment_rates(self) -> dict[str, tuple[int, int]]:
        """(passed, evaluated) of every assessment over the judged runs."""
        out = {}
        for a in self.campaign.scenario.assessments:
            column = assessment_columns(a.name)[3]
            verdicts = [r.get(column) for r in self.judged]
            out[a.name] = (sum(v is True for v in verdicts), sum(v is not None for v in verdicts))
        return out

    def reproduce_command(self, index: int) -> str:
        """The `friction_osc_test` command that runs run `index` alone, with its verdict."""
        row = self.rows_by_index[index]
        words = ['friction_osc_test', os.path.join(self.out, 'scenario.yaml'), '--seed',
                 str(row['seed'])]
        if self.controller != 'none':  # a callable object: its python:MODULE:FACTORY spec
            words += ['--controller', self.controller if self.spec_given else
                      f'python:MODULE:FACTORY  # {self.controller}']
        for path in self.campaign.paths:
            words += ['--set', format_assignment(path, row[path])]
        return shlex.join(words)

    @property
    def rows_by_index(self) -> dict[int, dict[str, Any]]:
        """The rows by run index."""
        return {r['index']: r for r in self.rows}

    def worst(self, count: int) -> list[dict[str, Any]]:
        """The `count` worst runs that did not pass: incomplete first, then by margin."""
        if not self.rows:
            return []
        margins = np.array([[_relative(r, a.name) for a in self.campaign.scenario.assessments]
                            for r in self.rows]).reshape(len(self.rows), -1)
        order = worst_first([r['exit_code'] for r in self.rows], margins)
        return [self.rows[i] for i in order if self.rows[i]['exit_code'] in (FAILED,
                                                                             INCOMPLETE)][:count]

    def summary(self) -> str:
        """The verdict and the pass rates, a line each."""
        low, high = self.interval()
        need = (f'>= {self.campaign.pass_rate:g}' if self.campaign.confidence is None else
                f'>= {self.campaign.pass_rate:g} at {self.campaign.confidence:g} confidence')
        verdict = {PASSED: 'requirement met', FAILED: 'requirement NOT met',
                   INCOMPLETE: 'incomplete'}[ExitCode(self.exit_code)]
        lines = [f'{self.campaign.name}: {verdict}: {self.passed} of {len(self.judged)} runs '
                 f'passed, pass rate {self.pass_rate:.4g} (95 % Wilson [{low:.4g}, {high:.4g}]), '
                 f'required {need}; {len(self.rows)} of {self.campaign.runs} runs in '
                 f'{self.wall_time:.1f} s']
        if self.invalid:
            example = next(r for r in self.rows if r['exit_code'] == BAD_SCENARIO)['message']
            lines.append(f'  {self.invalid} draws were no valid plant (exit 2, not counted): '
                         f'e.g. {example}')
        for name, (ok, n) in self.assessment_rates().items():
            lines.append(f'  {name}: {ok} of {n} passed')
        lines += [f'  NOT REPRODUCIBLE: {text}' for text in self.unreproducible]
        if self.guard_cut:
            runs = ', '.join(str(i) for i in self.guard_cut[:10])
            lines.append(f'  incomplete (guard): run(s) {runs} were cut by the wall-clock guard '
                         '(raise --wall-timeout to judge them)')
        lines += [f'  {note}' for note in self.notes]
        if self.message:
            lines.append(f'  {self.message}')
        table = os.path.join(self.out, 'runs.parquet')
        if self.table_rows == len(self.rows):
            lines.append(f'  table: {table}')
        else:  # a write failed (a full disk): say what the files hold
            held = ('was not written' if self.table_rows is None
                    else f'holds only {self.table_rows} of the {len(self.rows)} rows')
            lines.append(f'  table: {table} {held}; the journal {self.journal_path} holds '
                         f'all {len(self.rows)} (--resume rewrites the table)')
        return '\n'.join(lines)

    def __repr__(self) -> str:
        return f'<CampaignResult {self.summary()}>'


def _relative(row: dict[str, Any], name: str) -> float:
    _, limit, margin, _ = assessment_columns(name)
    scale = abs(row.get(limit, math.nan))
    return row.get(margin, math.nan) / (scale if scale > 0 else 1.0)


def _in_flight(executor: cf.Executor, workers: Optional[int]) -> int:
    """Runs submitted at once: twice the workers (given, the pool's, or a dask cluster's)."""
    known = workers or getattr(executor, '_max_workers', None)
    client = getattr(executor, '_client', None)  # dask's ClientExecutor
    if known is None and client is not None:
        try:
            known = sum(client.nthreads().values())
        except Exception:  # a scheduler that does not answer: the local guess
            known = None
    return 2 * int(known or os.cpu_count() or 1)


def run_campaign(campaign: Union[Campaign, str, dict], controller: CampaignController = None,
                 executor: Optional[cf.Executor] = None, *, out: Optional[str] = None,
                 resume: bool = False, workers: Optional[int] = None,
                 guard: Optional[float] = None, failure_reports: int = 5,
                 progress: Optional[Callable[[int, int], None]] = None,
                 worker_memory: float = WORKER_MEMORY,
                 batch: Optional[int] = None) -> CampaignResult:
    """Run every run of `campaign` against `controller` on `executor`.

    Parameters
    ----------
    campaign : Campaign, str or dict
        The campaign (`Campaign.load`), its file, or its parsed YAML.
    controller : str or callable, optional
        `python:MODULE:FACTORY(ARGS)` (built in the worker for every run), a ROS 2 command (one
        sim_node per run, each on a free ROS domain), or a picklable callable (copied for every
        run); None: no control.
    executor : concurrent.futures.Executor, optional
        Where the runs run. Default: the campaign's own pool (`pool.RenewingPool`: `workers`
        spawned processes, default the cores, at most 4 a core; each replaced after 200 runs,
        ending with this process; a worker that dies is its run's row, exit 3), or this
        process for a callable that does not pickle.
    out : str, optional
        The results folder (default: a new temporary one).
    workers : int, optional
        The default executor's processes, and (2x) how many runs are in flight at once.
    resume : bool
        Continue the campaign journaled in `out` (its finished runs are not run again).
    guard : float, optional
        Each run's wall-clock guard [s] (`run_scenario`).
    failure_reports : int
        Re-run the worst this-many failed runs for their single-run reports (`failures/`); a
        re-run whose verdict differs from its row makes the campaign incomplete (3).
    progress : callable, optional
        Called with (finished, total) as runs finish.
    worker_memory : float
        On the campaign's own pool: a run whose worker grows past this [bytes] is its row
        (exit 3); 0: unbounded.
    batch : int, optional
        Runs stepped together in a task (the same rows): `batch_run.batch_size`; 1: none.

    Returns
    -------
    CampaignResult
        Its `exit_code`: 0 the requirement is met, 1 not, 3 the campaign could not complete
        (an executor failed, or it was interrupted: `resume=True` continues it).
    """
    began = time.monotonic()
    campaign = _as_campaign(campaign)
    out = out or tempfile.mkdtemp(prefix=f'campaign-{campaign.name}-')
    control = parse_controller(controller)
    size = batch_size(control, batch, campaign.runs, workers or os.cpu_count() or 1)
    spec = control.describe()
    journal = _open_journal(out, campaign, spec, resume)
    owned = executor is None
    if executor is None:
        executor = _default_executor(control, workers)
    result = CampaignResult(campaign, [], out, spec, spec_given=control.named)
    if journal.dropped:
        result.notes.append(f'{journal.dropped} journaled row(s) were no run of this campaign '
                            f'and were run again (first: {journal.first_dropped})')
    try:
        _run_pending(campaign, control, executor, journal, guard, workers, progress,
                     worker_memory, size)
        result.rows = sorted_rows(journal.rows)
        _failure_reports(result, control, executor, guard, failure_reports)
    except KeyboardInterrupt:
        result.complete, result.message = False, (
            f'interrupted; {len(journal.rows)} of {campaign.runs} runs are journaled: --resume '
            'continues')
    except Exception as error:  # the executor failed (a worker died, a task did not pickle)
        result.complete, result.message = False, (
            f'the campaign could not complete ({error.__class__.__name__}: {error}); '
            f'{len(journal.rows)} of {campaign.runs} runs are journaled: --resume continues')
    finally:
        _finish(result, journal, executor if owned else None)
    result.complete = result.complete and len(result.rows) == campaign.runs
    result.wall_time = time.monotonic() - began
    return result


def _as_campaign(campaign: Union[Campaign, str, dict]) -> Campaign:
    """The campaign itself, from its file or from its parsed YAML."""
    if isinstance(campaign, str):
        return Campaign.load(campaign)
    return Campaign.from_dict(campaign) if isinstance(campaign, dict) else campaign


def _finish(result: CampaignResult, journal: Journal, owned: Optional[cf.Executor]) -> None:
    """The rows journaled, the journal closed (a full disk is said), an owned executor shut."""
    result.rows = sorted_rows(journal.rows)
    result.journal_path = journal.path
    try:
        journal.close()
    except OSError as error:  # a full disk: the journal has what was flushed before
        result.complete, result.message = False, (
            f'writing the results failed ({error}); the journal keeps the runs written '
            'before: --resume continues')
    result.table_rows = journal.table_rows
    if owned is not None:
        owned.shutdown(wait=True, cancel_futures=True)


def _open_journal(out: str, campaign: Campaign, controller: str, resume: bool) -> Journal:
    """The results folder's journal, with the base scenario written beside it."""
    try:
        journal = Journal(out, campaign, controller, resume)
        _write_scenario(campaign, out)
    except OSError as error:
        raise CampaignError(out, f'cannot write the results there ({error.strerror or error})'
                            ) from None
    return journal


def _default_executor(controller: ControllerSpec, workers: Optional[int]) -> cf.Executor:
    import pickle
    try:
        pickle.dumps(controller)
    except Exception:  # a lambda or a local function: run here
        return SerialExecutor()
    return RenewingPool(workers)


def _write_scenario(campaign: Campaign, out: str) -> None:
    path = os.path.join(out, 'scenario.yaml')
    with open(path + '.tmp', 'w', encoding='utf-8') as f:
        f.write(f'# The base scenario of campaign {campaign.name} ({campaign.path}); a run is '
                'this with its --set values and --seed.\n')
        yaml.safe_dump(campaign.scenario.portable_source(), f, sort_keys=False)
    os.replace(path + '.tmp', path)


def _run_pending(campaign: Campaign, controller: ControllerSpec, executor: cf.Executor,
                 journal: Journal, guard: Optional[float], workers: Optional[int],
                 progress: Optional[Callable[[int, int], None]], memory: float,
                 batch: int) -> None:
    pending = [i for i in range(campaign.runs) if i not in journal.rows]
    chunks = iter([tuple(pending[i:i + batch]) for i in range(0, len(pending), batch)])
    running: dict[cf.Future, Union[RunTask, BatchTask]] = {}
    memory = memory if isinstance(executor, RenewingPool) else 0.0

    def submit() -> bool:
        chunk = next(chunks, None)
        if chunk is None:
            return False
        task: Union[RunTask, BatchTask]
        if batch == 1:
            task = RunTask(campaign, chunk[0], controller, guard, memory=memory)
            running[executor.submit(_as_rows, task)] = task
        else:
            task = BatchTask(campaign, chunk, controller, guard, memory=memory)
            running[executor.submit(execute_batch, task)] = task
        return True

    def journal_row(row: dict[str, Any]) -> None:
        journal.add(row)
        if progress is not None:
            progress(len(journal.rows), campaign.runs)

    try:
        while len(running) < _in_flight(executor, workers) and submit():
            pass
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for future in done:
                task = running.pop(future)
                try:
                    rows = future.result()
                except cf.process.BrokenProcessPool:
                    if not isinstance(executor, RenewingPool):
                        raise
                    lost = [run for t in (task, *running.values()) for run in _runs(t)]
                    running.clear()
                    for row in _rerun_alone(executor, lost):  # which one killed its worker
                        journal_row(row)
                    executor.renew()
                    while len(running) < _in_flight(executor, workers) and submit():
                        pass
                    break
                for row in rows:
                    journal_row(row)
                submit()
    finally:
        for future in running:
            future.cancel()


def _as_rows(task: RunTask) -> list[dict[str, Any]]:
    """`execute_run`'s row as a list (a batch's tasks answer lists)."""
    return [execute_run(task)[0]]


def _runs(task: Union[RunTask, BatchTask]) -> list[RunTask]:
    return task.runs() if isinstance(task, BatchTask) else [task]


#: What an isolated re-run may take beyond its run's guard [s] (a process to spawn, imports).
ISOLATED_MARGIN = 120.0


def _rerun_alone(pool: RenewingPool, tasks: list[RunTask]) -> Iterator[dict[str, Any]]:
    """The rows of the runs a worker death lost, each run alone: a death is its run's row."""
    for task in sorted(tasks, key=lambda t: t.index):
        try:
            guard = task.guard if task.guard is not None else default_guard(
                task.campaign.scenario)
            row, _ = pool.isolated(execute_run, task, timeout=guard + ISOLATED_MARGIN)
        except WorkerDeathError as died:
            row = incomplete_row(task, f'the run could not complete: {died}')
        yield row


def _failure_reports(result: CampaignResult, controller: ControllerSpec,
                     executor: cf.Executor, guard: Optional[float], count: int) -> None:
    """Re-run the worst failed runs with their reports; check their verdicts are the rows'."""
    worst = result.worst(count) if count > 0 else []
    futures = {row['index']: executor.submit(execute_run, RunTask(
        result.campaign, row['index'], controller, guard,
        report=result.reproduce_command(row['index']))) for row in worst}
    folder = os.path.join(result.out, 'failures')
    for row in worst:
        again, html = futures[row['index']].result()
        changed = [k for k in again if k != 'wall_time' and not _same(again[k], row.get(k))]
        if cut_by_guard(row) or cut_by_guard(again):  # wall time, not the controller's seed
            result.guard_cut.append(row['index'])
        elif changed:
            result.unreproducible.append(
                f'run {row["index"]} gave another result when run again ({", ".join(changed)}): '
                'the controller is not deterministic from its seed')
        if html is not None:
            os.makedirs(folder, exist_ok=True)
            path = os.path.join(folder, f'run-{row["index"]:06d}.html')
            with open(path, 'w', encoding='utf-8') as f:
                f.write(html)
            result.failure_reports[row['index']] = path


def cut_by_guard(row: dict[str, Any]) -> bool:
    """True if the run of `row` was cut by its wall-clock guard (`run.GUARD_CUT`)."""
    return row.get('exit_code') == INCOMPLETE and GUARD_CUT in str(row.get('message', ''))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
