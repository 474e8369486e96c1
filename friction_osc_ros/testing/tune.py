"""Tuning a controller's gains over a campaign: differential evolution on common random numbers.

    from friction_osc_ros.campaign.tuning import TuneSpec
    from friction_osc_ros.testing.tune import run_tune
    result = run_tune(TuneSpec.load('config/tuning/pid_coulomb.yaml'), out='tune.out')
    result.best.gains, result.best.pass_rate, result.held_out.pass_rate

Each candidate is the campaign's runs (its draws, its seeds) against the controller with the
candidate's gains, stepped in batches (`batch_run`) on an executor; scipy's
`differential_evolution` proposes the candidates a generation at a time (`updating='deferred'`,
so a generation's candidates run in parallel). The best candidate is judged again (its rows
must be the same: the tuning is reproducible) and on held-out draws (the campaign's seed + 1):
a tuned pass rate is optimistic, the held-out one is not.

In the output folder: `candidates.jsonl` (the journal, a line per candidate as it is judged;
`resume=True` continues from it: the optimiser, seeded, proposes the same candidates and the
journaled ones are not run again), `candidates.parquet`, `best.yaml`, `campaign.yaml` (the
campaign the re-judging command names).
"""
import concurrent.futures as cf
from dataclasses import asdict, dataclass, field
import json
import math
import os
import shlex
import tempfile
import time
from typing import Any, Callable, Optional, Sequence

import yaml

from ..campaign import Campaign, CampaignError, requirement_met, wilson_interval
from ..campaign.tuning import TuneSpec
from ..scenario import FAILED, INCOMPLETE, PASSED
from .batch_run import DEFAULT_BATCH
from .campaign_run import BatchTask, execute_batch
from .pool import RenewingPool, WORKER_MEMORY
from .specs import parse_controller

#: The journal's format version.
TUNE_FORMAT = 1


@dataclass
class Candidate:
    """One judged controller: its gains, its verdicts over the campaign, its objective."""

    number: int
    gains: dict[str, float]
    controller: str
    passed: int
    judged: int
    incomplete: int
    pass_rate: float
    pass_rate_low: float
    pass_rate_high: float
    objective: float
    tie_break: float
    loss: float
    wall_time: float
    tie_loss: float = 0.0

    @property
    def key(self) -> str:
        """What identifies the candidate in the journal: its gains."""
        return gains_key(self.gains)

    def rank(self) -> tuple[float, float, int]:
        """Sort key: the loss, then the tie-break's loss, then the earliest."""
        return (self.loss, self.tie_loss, self.number)


def gains_key(gains: dict[str, float]) -> str:
    """The journal key of a candidate's gains (exact: floats by repr)."""
    return json.dumps({k: repr(float(v)) for k, v in gains.items()}, sort_keys=True)


class CandidateJournal:
    """candidates.jsonl: a header (what is tuned), then a line per judged candidate."""

    def __init__(self, folder: str, spec: TuneSpec, resume: bool) -> None:
        self.path = os.path.join(folder, 'candidates.jsonl')
        self.candidates: dict[str, Candidate] = {}
        header = {'format': TUNE_FORMAT, 'tune': spec.fingerprint(), 'file': spec.path}
        os.makedirs(folder, exist_ok=True)
        if os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            if not resume:
                raise CampaignError(folder, 'holds a tuning (candidates.jsonl): continue it '
                                    'with --resume, or give another --out')
            self._read(header)
        else:
            with open(self.path, 'w', encoding='utf-8') as f:
                f.write(json.dumps(header) + '\n')
        self.file = open(self.path, 'a', encoding='utf-8')

    def _read(self, header: dict) -> None:
        with open(self.path, encoding='utf-8', errors='replace') as f:
            lines = f.read().splitlines()
        try:
            first = json.loads(lines[0])
        except (json.JSONDecodeError, IndexError):
            first = None
        if not isinstance(first, dict) or first.get('tune') != header['tune']:
            raise CampaignError(self.path, 'is the journal of another tuning (its file, '
                                'campaign, gains, objective or seed differ): give another --out')
        names = {f.name for f in Candidate.__dataclass_fields__.values()}
        for line in lines[1:]:
            try:
                item = json.loads(line)
                candidate = Candidate(**{k: v for k, v in item.items() if k in names})
                candidate.gains = {k: float(v) for k, v in candidate.gains.items()}
            except (json.JSONDecodeError, TypeError, ValueError, AttributeError):
                continue  # a line a kill cut short: judged again
            self.candidates[candidate.key] = candidate

    def add(self, candidate: Candidate) -> None:
        """Journal a judged candidate (flushed at once)."""
        self.candidates[candidate.key] = candidate
        self.file.write(json.dumps(asdict(candidate), default=float) + '\n')
        self.file.flush()

    def close(self) -> None:
        """Close the journal file."""
        self.file.close()


class CandidateJudge:
    """Judges candidates over a campaign on an executor: every candidate on the same draws."""

    def __init__(self, spec: TuneSpec, executor: cf.Executor, workers: int,
                 memory: float) -> None:
        self.spec, self.executor, self.workers, self.memory = spec, executor, workers, memory

    def rows(self, campaign: Campaign, controllers: Sequence[str]) -> list[list[dict[str, Any]]]:
        """Every controller's rows over `campaign`, the batches of all of them in flight."""
        runs = campaign.runs
        chunk = min(DEFAULT_BATCH, runs, max(1, math.ceil(runs * len(controllers)
                                                           / self.workers)))
        futures = []
        for text in controllers:
            control = parse_controller(text)
            futures.append([self.executor.submit(execute_batch, BatchTask(
                campaign, tuple(range(start, min(runs, start + chunk))), control,
                memory=self.memory)) for start in range(0, runs, chunk)])
        return [[row for future in batch for row in future.result()] for batch in futures]

    def candidate(self, number: int, gains: dict[str, float], rows: list[dict[str, Any]],
                  wall_time: float) -> Candidate:
        """The candidate of `rows` (its verdicts and objective)."""
        spec = self.spec
        judged = [r for r in rows if r['exit_code'] != 2]
        passed = sum(r['exit_code'] == PASSED for r in judged)
        low, high = wilson_interval(passed, len(judged), spec.confidence)
        objective = spec.objective.value(rows, spec.confidence)
        tie = spec.tie_break.value(rows, spec.confidence) if spec.tie_break else math.nan
        return Candidate(number, gains, spec.controller(gains), passed, len(judged),
                         sum(r['exit_code'] == INCOMPLETE for r in judged),
                         passed / len(judged) if judged else math.nan, low, high, objective,
                         tie, spec.objective.loss(objective), wall_time,
                         spec.tie_break.loss(tie) if spec.tie_break else 0.0)


@dataclass
class TuneResult:
    """A tuning's candidates, its best, the best's rows again and on held-out draws."""

    spec: TuneSpec
    candidates: list[Candidate]
    out: str
    best: Optional[Candidate] = None
    best_rows: list[dict[str, Any]] = field(default_factory=list)
    held_out: Optional[Candidate] = None
    held_out_rows: list[dict[str, Any]] = field(default_factory=list)
    complete: bool = True
    message: str = ''
    wall_time: float = math.nan

    def meets(self, c: Optional[Candidate]) -> bool:
        """True if candidate c meets the campaign's requirement."""
        campaign = self.spec.campaign
        return c is not None and requirement_met(c.passed, c.judged, campaign.pass_rate,
                                                 campaign.confidence)

    @property
    def exit_code(self) -> int:
        """0 the best candidate meets the campaign's requirement, 1 none does, 3 incomplete."""
        if not self.complete or self.best is None:
            return INCOMPLETE
        return PASSED if self.meets(self.best) else FAILED

    @property
    def held_out_seed(self) -> int:
        """The seed of the held-out draws."""
        return self.spec.held_out().seed

    def rejudge_command(self) -> str:
        """The `friction_osc_campaign` command that judges the best on the held-out draws."""
        assert self.best is not None
        return shlex.join(['friction_osc_campaign', os.path.join(self.out, 'campaign.yaml'),
                           '--controller', self.best.controller, '--seed',
                           str(self.held_out_seed)])

    def summary(self) -> str:
        """The verdict, the best candidate, its held-out judgement, a line each."""
        spec = self.spec
        lines = [f'{spec.name}: {len(self.candidates)} candidates judged over '
                 f'{spec.campaign.runs} runs each ({spec.objective.text}) in '
                 f'{self.wall_time:.1f} s']
        if self.best is not None:
            b, verdict = self.best, ('meets' if self.meets(self.best) else 'does NOT meet')
            lines += [f'  best: {b.controller}',
                      f'  tuned draws: {b.passed} of {b.judged} passed, pass rate '
                      f'{b.pass_rate:.4g} (95 % Wilson [{b.pass_rate_low:.4g}, '
                      f'{b.pass_rate_high:.4g}]), objective {b.objective:.6g}: {verdict} the '
                      f'requirement (pass rate >= {spec.campaign.pass_rate:g})']
        if self.held_out is not None:
            h = self.held_out
            lines.append(f'  held-out draws (seed {self.held_out_seed}): {h.passed} of '
                         f'{h.judged} passed, pass rate {h.pass_rate:.4g} (95 % Wilson '
                         f'[{h.pass_rate_low:.4g}, {h.pass_rate_high:.4g}]), objective '
                         f'{h.objective:.6g}')
            lines.append(f'  re-judge: {self.rejudge_command()}')
        if self.message:
            lines.append(f'  {self.message}')
        return '\n'.join(lines)


def _population_size(spec: TuneSpec) -> tuple[int, int]:
    """(popsize multiplier, generations after the first) that keep within the budget."""
    dims = len(spec.gains)
    multiplier = max(2, min(15, spec.candidates // (10 * dims)))
    population = max(5, multiplier * dims)  # (scipy's floor)
    return multiplier, max(0, spec.candidates // population - 1)


class _Generations:
    """The map DE calls for each generation: the candidates judged (or read from the journal)."""

    def __init__(self, spec: TuneSpec, judge: CandidateJudge, journal: CandidateJournal,
                 progress: Optional[Callable[[int, int], None]]) -> None:
        self.spec, self.judge, self.journal, self.progress = spec, judge, journal, progress
        self.seen: dict[str, Candidate] = {}

    def __call__(self, function: Any, population: Any) -> list[float]:
        gains = [self.spec.gains_at([float(x) for x in u]) for u in population]
        fresh = {gains_key(g): g for g in gains if gains_key(g) not in self.journal.candidates}
        began = time.monotonic()
        all_rows = self.judge.rows(self.spec.campaign, [self.spec.controller(g)
                                                        for g in fresh.values()])
        share = (time.monotonic() - began) / max(1, len(fresh))
        for g, rows in zip(fresh.values(), all_rows, strict=True):
            self.journal.add(self.judge.candidate(len(self.journal.candidates), g, rows, share))
        for g in gains:
            self.seen[gains_key(g)] = self.journal.candidates[gains_key(g)]
        if self.progress is not None:
            self.progress(len(self.seen), self.spec.candidates)
        return [self._energy(self.journal.candidates[gains_key(g)]) for g in gains]

    def _energy(self, c: Candidate) -> float:
        """What DE minimises: the loss; a pass-rate plateau ordered by the tie-break."""
        energy = c.loss if math.isfinite(c.loss) else 1e300
        if self.spec.tie_break is not None and self.spec.objective.measure.startswith('pass'):
            tie = c.tie_loss
            squash = 0.5 + math.atan(tie) / math.pi if math.isfinite(tie) else 1.0
            energy += 0.1 / max(1, c.judged) * squash  # (under a pass-rate step)
        return energy


def run_tune(spec: TuneSpec, executor: Optional[cf.Executor] = None, *,
             out: Optional[str] = None, resume: bool = False, workers: Optional[int] = None,
             progress: Optional[Callable[[int, int], None]] = None,
             worker_memory: float = WORKER_MEMORY) -> TuneResult:
    """Tune `spec`'s gains: the candidates, the best, its re-judging and held-out judgement.

    `executor`: where the batches run (default: the campaign's own pool of `workers`
    processes). Raises CampaignError for an `out` that holds another tuning.
    """
    from scipy.optimize import differential_evolution
    began = time.monotonic()
    out = out or tempfile.mkdtemp(prefix=f'tune-{spec.name}-')
    journal = CandidateJournal(out, spec, resume)
    _write_campaign(spec, out)
    owned = executor is None
    executor = RenewingPool(workers) if executor is None else executor
    count = getattr(executor, 'workers', None) or workers or os.cpu_count() or 1
    judge = CandidateJudge(spec, executor, count, worker_memory if owned else 0.0)
    generations = _Generations(spec, judge, journal, progress)
    result = TuneResult(spec, [], out)
    try:
        multiplier, iterations = _population_size(spec)
        differential_evolution(_unused, [(0.0, 1.0)] * len(spec.gains), maxiter=iterations,
                               popsize=multiplier, tol=0.0, rng=spec.seed, polish=False,
                               updating='deferred', workers=generations)
        _judge_best(result, judge, generations)
    except KeyboardInterrupt:
        result.complete, result.message = False, 'interrupted: --resume continues'
    except Exception as error:  # an executor or worker failure
        result.complete, result.message = False, (
            f'the tuning could not complete ({error.__class__.__name__}: {error}); '
            f'{len(journal.candidates)} candidates are journaled: --resume continues')
    finally:
        journal.close()
        if owned:
            executor.shutdown(wait=True, cancel_futures=True)
    result.candidates = sorted(generations.seen.values(), key=lambda c: c.number)
    result.wall_time = time.monotonic() - began
    _write_outputs(result)
    return result


def _unused(u: Any) -> float:
    raise AssertionError('candidates are judged by the generation map')  # pragma: no cover


def _judge_best(result: TuneResult, judge: CandidateJudge, generations: _Generations) -> None:
    """The best candidate judged again (it must reproduce) and on the held-out draws."""
    spec = result.spec
    best = min(generations.seen.values(), key=Candidate.rank)
    again, held = judge.rows(spec.campaign, [best.controller])[0], None
    held = judge.rows(spec.held_out(), [best.controller])[0]
    repeat = judge.candidate(best.number, best.gains, again, best.wall_time)
    result.best, result.best_rows = best, again
    result.held_out = judge.candidate(best.number, best.gains, held, math.nan)
    result.held_out_rows = held
    if (repeat.passed, repeat.objective) != (best.passed, best.objective) and not (
            math.isnan(repeat.objective) and math.isnan(best.objective)):
        result.complete, result.message = False, (
            f'NOT REPRODUCIBLE: the best candidate judged again gave {repeat.passed} passed, '
            f'objective {repeat.objective!r} (journaled: {best.passed}, {best.objective!r}): '
            'the controller is not deterministic from its arguments')


def _write_campaign(spec: TuneSpec, out: str) -> None:
    """The campaign as one file (its scenario inline): what the re-judging command names."""
    source = dict(spec.campaign.source)
    source['scenario'] = spec.campaign.scenario.portable_source()
    fit = source.get('from_fit')
    base = os.path.dirname(os.path.abspath(spec.campaign.path))
    if isinstance(fit, str):
        source['from_fit'] = os.path.join(base, fit)
    elif isinstance(fit, dict) and isinstance(fit.get('file'), str):
        source['from_fit'] = {**fit, 'file': os.path.join(base, fit['file'])}
    path = os.path.join(out, 'campaign.yaml')
    with open(path + '.tmp', 'w', encoding='utf-8') as f:
        f.write(f'# The campaign tuning {spec.name} ({spec.path}) judges its candidates on.\n')
        yaml.safe_dump(source, f, sort_keys=False)
    os.replace(path + '.tmp', path)


def _write_outputs(result: TuneResult) -> None:
    """candidates.parquet (a row per candidate) and best.yaml."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    spec = result.spec
    rows = []
    for c in result.candidates:
        row = {'number': c.number, **{f'gain.{k}': v for k, v in c.gains.items()},
               **{k: v for k, v in asdict(c).items() if k not in ('gains', 'number')}}
        rows.append(row)
    path = os.path.join(result.out, 'candidates.parquet')
    pq.write_table(pa.Table.from_pylist(rows), path + '.tmp')
    os.replace(path + '.tmp', path)
    if result.best is None:
        return
    b, h = result.best, result.held_out
    best = {'tune': spec.name, 'objective': spec.objective.text, 'value': b.objective,
            'gains': b.gains, 'controller': b.controller,
            'tuned': _verdict(result, b, spec.campaign.seed)}
    if h is not None:
        best['held_out'] = _verdict(result, h, result.held_out_seed)
        best['rejudge'] = result.rejudge_command()
    with open(os.path.join(result.out, 'best.yaml'), 'w', encoding='utf-8') as f:
        yaml.safe_dump(best, f, sort_keys=False)


def _verdict(result: TuneResult, c: Candidate, seed: int) -> dict[str, Any]:
    return {'seed': seed, 'passed': c.passed, 'runs': c.judged, 'pass_rate': c.pass_rate,
            'interval': [c.pass_rate_low, c.pass_rate_high], 'objective': c.objective,
            'meets_requirement': result.meets(c)}
