"""A tuning file: which controller gains to tune over which campaign, towards what (pure).

One YAML file::

    name: pid_coulomb_on_the_rig
    campaign: rig_uncertainty.yaml          # the uncertainty: a campaign file or a mapping
    controller: python:friction_osc_ros.testing.controllers:pid_coulomb
    fixed: {period: 0.001, coulomb: 0.6}    # keyword arguments not tuned
    gains:                                  # keyword arguments tuned, each over a range
      kp: {range: [1.0, 100.0], scale: log}
      ki: {range: [0.0, 50.0]}
      kd: {range: [0.1, 30.0], scale: log}
    objective: {maximize: pass_rate}        # pass_rate | pass_rate_lower, or
                                            # {minimize: iae.mean} (ASSESSMENT.STATISTIC)
    tie_break: {minimize: control_effort.mean}
    candidates: 200                         # the budget: controllers judged
    optimizer: differential_evolution       # scipy.optimize.differential_evolution
    seed: 1

Every candidate is judged over the campaign's own draws and seeds (common random numbers), so
candidates are compared on the same rigs. `pass_rate_lower` is the lower end of the 95 % (or
the campaign's `require.confidence`) Wilson interval of the pass rate.
"""
from dataclasses import dataclass
import hashlib
import json
import math
import os
from typing import Any, Optional, Sequence

import numpy as np

from ..yamlfile import beside, FileError, KeyedParser, read_yaml, show
from .spec import Campaign, CampaignError
from .stats import wilson_interval

KEYS = ('name', 'description', 'campaign', 'controller', 'fixed', 'gains', 'objective',
        'tie_break', 'candidates', 'optimizer', 'seed')
RATES = ('pass_rate', 'pass_rate_lower')
STATISTICS = ('mean', 'median', 'max', 'min', 'std', 'p90', 'p95', 'p99')
OPTIMIZERS = ('differential_evolution',)
#: At most this many candidates.
MAX_CANDIDATES = 100_000


class TuneError(FileError):
    """A bad tuning file: one line per problem, naming the key and the file (exit 2)."""


@dataclass(frozen=True)
class Gain:
    """One tuned keyword argument: its range, linear or logarithmic."""

    name: str
    low: float
    high: float
    log: bool = False

    def value(self, u: float) -> float:
        """The gain at u in [0, 1] of its range (geometric on a log scale)."""
        if self.log:
            return float(10 ** (math.log10(self.low) + u * (math.log10(self.high)
                                                            - math.log10(self.low))))
        return float(self.low + u * (self.high - self.low))


@dataclass(frozen=True)
class Objective:
    """What is optimised: a pass rate (maximised) or an assessment's statistic."""

    sense: str  # 'maximize' or 'minimize'
    measure: str  # 'pass_rate', 'pass_rate_lower', or 'ASSESSMENT.STATISTIC'
    assessment: str = ''  # the assessment's name, for a statistic
    statistic: str = ''

    @property
    def text(self) -> str:
        """How the file says it: 'maximize pass_rate'."""
        return f'{self.sense} {self.measure}'

    def value(self, rows: Sequence[dict[str, Any]], confidence: float) -> float:
        """The objective over a candidate's rows (draws that are no valid plant not counted).

        A statistic counts a run that did not complete (exit 3) as +inf when minimised and
        -inf when maximised: a candidate is never better for crashing.
        """
        judged = [r for r in rows if r['exit_code'] != 2]
        if self.measure in RATES:
            passed = sum(r['exit_code'] == 0 for r in judged)
            if not judged:
                return math.nan
            if self.measure == 'pass_rate':
                return passed / len(judged)
            return wilson_interval(passed, len(judged), confidence)[0]
        worst = math.inf if self.sense == 'minimize' else -math.inf
        values = np.array([worst if r['exit_code'] == 3 else r[f'{self.assessment}.value']
                           for r in judged], dtype=float)
        values = np.where(np.isnan(values), worst, values)
        return statistic(values, self.statistic)

    def loss(self, value: float) -> float:
        """The value as a loss to minimise (nan and the wrong infinity are the worst)."""
        loss = -value if self.sense == 'maximize' else value
        return math.inf if math.isnan(loss) else loss


def statistic(values: np.ndarray, name: str) -> float:
    """One of `STATISTICS` of the values (nan for none)."""
    if not len(values):
        return math.nan
    if name.startswith('p'):
        return float(np.percentile(values, float(name[1:]), method='higher'))
    with np.errstate(invalid='ignore'):
        return float(getattr(np, name)(values))


@dataclass(frozen=True)
class TuneSpec:
    """A parsed tuning file (see the module's docstring)."""

    path: str
    name: str
    campaign: Campaign
    factory: str  # python:MODULE:FACTORY
    fixed: dict
    gains: tuple[Gain, ...]
    objective: Objective
    tie_break: Optional[Objective]
    candidates: int
    optimizer: str
    seed: int
    description: str = ''

    @property
    def confidence(self) -> float:
        """The Wilson interval's confidence: the campaign's `require.confidence`, else 0.95."""
        return self.campaign.confidence or 0.95

    def gains_at(self, u: Sequence[float]) -> dict[str, float]:
        """The gains at a point u of the unit cube (one coordinate per gain, file order)."""
        return {g.name: g.value(float(x)) for g, x in zip(self.gains, u, strict=True)}

    def controller(self, gains: dict[str, float]) -> str:
        """The `python:` spec of the controller with `gains` (and the fixed arguments)."""
        arguments = {**self.fixed, **gains}
        listed = ', '.join(f'{name}={value!r}' for name, value in arguments.items())
        return f'{self.factory}({listed})'

    def fingerprint(self) -> str:
        """A hash of everything that decides the candidates' results (what --resume checks)."""
        body = {'campaign': self.campaign.fingerprint(), 'factory': self.factory,
                'fixed': self.fixed, 'gains': [(g.name, g.low, g.high, g.log) for g in self.gains],
                'objective': self.objective.text, 'seed': self.seed,
                'tie_break': self.tie_break.text if self.tie_break else None,
                'optimizer': self.optimizer}
        text = json.dumps(body, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def held_out(self) -> Campaign:
        """The campaign with fresh draws and seeds (seed + 1): the tuned gains' held-out test."""
        return self.campaign.with_seed(self.campaign.seed + 1)

    @classmethod
    def load(cls, path: str) -> 'TuneSpec':
        """Read and check a tuning file (TuneError: one line per problem)."""
        data, lines = read_yaml(path, TuneError)
        return _TuneParser(path, lines).tune(data)

    @classmethod
    def from_dict(cls, data: Any, path: str = '<tune>') -> 'TuneSpec':
        """Build and check a tuning spec from its parsed YAML (`path` anchors files)."""
        return _TuneParser(path).tune(data)


class _TuneParser(KeyedParser):
    """The tuning file's parser."""

    error = TuneError

    def tune(self, data: Any) -> TuneSpec:
        data = self.mapping(data, '', KEYS)
        for key in ('campaign', 'controller', 'gains', 'objective'):
            if key not in data:
                raise self.fail(key, 'is required')
        campaign = self.campaign(data['campaign'])
        factory = data['controller']
        if not isinstance(factory, str) or not factory.startswith('python:') or '(' in factory:
            raise self.fail('controller', 'must be python:MODULE:FACTORY (its arguments are '
                            f'`fixed` and `gains`), got {show(factory)}')
        fixed = self.mapping(data.get('fixed', {}) or {}, 'fixed', tuple(data.get('fixed')
                                                                        or ()))
        for name, value in fixed.items():
            if not isinstance(value, (int, float, str, bool)) or (
                    isinstance(value, float) and not math.isfinite(value)):
                raise self.fail(f'fixed.{name}', f'must be a finite number, text or a boolean, '
                                f'got {show(value)}')
        gains = self.gains(data['gains'], set(fixed))
        objective = self.objective(data['objective'], 'objective', campaign)
        tie = (self.objective(data['tie_break'], 'tie_break', campaign)
               if data.get('tie_break') is not None else None)
        candidates = data.get('candidates', 100)
        if isinstance(candidates, bool) or not isinstance(candidates, int) or not (
                2 <= candidates <= MAX_CANDIDATES):
            raise self.fail('candidates', f'must be a whole number in [2, {MAX_CANDIDATES}], '
                            f'got {show(candidates)}')
        optimizer = data.get('optimizer', OPTIMIZERS[0])
        if optimizer not in OPTIMIZERS:
            raise self.fail('optimizer', f'must be {" or ".join(OPTIMIZERS)}, got '
                            f'{show(optimizer)}')
        seed = data.get('seed', 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail('seed', f'must be a non-negative integer, got {show(seed)}')
        name = str(data.get('name', os.path.splitext(os.path.basename(self.path))[0]))
        return TuneSpec(self.path, name, campaign, factory, fixed, gains, objective, tie,
                        candidates, optimizer, seed, str(data.get('description', '')))

    def campaign(self, value: Any) -> Campaign:
        try:
            if isinstance(value, dict):
                return Campaign.from_dict(value, self.path)
            if not isinstance(value, str):
                raise self.fail('campaign', f'must be a file name or a mapping, got '
                                f'{show(value)}')
            return Campaign.load(beside(self.path, value))
        except CampaignError as error:
            raise self.fail('campaign', f'is not a valid campaign: {error}') from None

    def gains(self, value: Any, fixed: set[str]) -> tuple[Gain, ...]:
        gains = self.mapping(value, 'gains', tuple(value) if isinstance(value, dict) else ())
        if not gains:
            raise self.fail('gains', 'must name at least one keyword argument to tune')
        out = []
        for name, item in gains.items():
            key = f'gains.{name}'
            if name in fixed:
                raise self.fail(key, 'is also fixed: a keyword argument is fixed or tuned')
            item = self.mapping(item, key, ('range', 'scale'))
            bounds = item.get('range')
            if not (isinstance(bounds, list) and len(bounds) == 2):
                raise self.fail(f'{key}.range', f'must be [low, high], got {show(bounds)}')
            low = self.number(bounds[0], f'{key}.range')
            high = self.number(bounds[1], f'{key}.range')
            if not low < high:
                raise self.fail(f'{key}.range', f'low must be below high, got {show(bounds)}')
            scale = item.get('scale', 'linear')
            if scale not in ('linear', 'log'):
                raise self.fail(f'{key}.scale', f'must be linear or log, got {show(scale)}')
            if scale == 'log' and low <= 0:
                raise self.fail(f'{key}.range', f'must be positive on a log scale, got '
                                f'{show(bounds)}')
            out.append(Gain(str(name), float(low), float(high), scale == 'log'))
        return tuple(out)

    def objective(self, value: Any, key: str, campaign: Campaign) -> Objective:
        item = self.mapping(value, key, ('maximize', 'minimize'))
        if len(item) != 1:
            raise self.fail(key, 'needs exactly one of maximize, minimize')
        sense, measure = next(iter(item.items()))
        if not isinstance(measure, str):
            raise self.fail(f'{key}.{sense}', f'must name what, got {show(measure)}')
        if measure in RATES:
            if sense != 'maximize':
                raise self.fail(f'{key}.{sense}', f'{measure} is maximised')
            return Objective(sense, measure)
        name, _, stat = measure.rpartition('.')
        if stat not in STATISTICS or not name:
            raise self.fail(f'{key}.{sense}', f'must be {" or ".join(RATES)}, or ASSESSMENT.'
                            f'STATISTIC with a statistic of {", ".join(STATISTICS)}; got '
                            f'{show(measure)}')
        return Objective(sense, measure, self.assessment(name, f'{key}.{sense}', campaign),
                         stat)

    def assessment(self, name: str, key: str, campaign: Campaign) -> str:
        """The assessment `name` names: its full name, or its kind when only one has it."""
        assessments = campaign.scenario.assessments
        if any(a.name == name for a in assessments):
            return name
        kinds = [a.name for a in assessments if a.kind == name]
        if len(kinds) == 1:
            return kinds[0]
        known = ', '.join(a.name for a in assessments)
        raise self.fail(key, f'{name!r} is {"more than one" if kinds else "no"} assessment of '
                        f"the campaign's scenario (its assessments: {known})")
