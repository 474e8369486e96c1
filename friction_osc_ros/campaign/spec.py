"""A robustness campaign: one scenario, the keys it varies, the draws, the requirement (pure).

One YAML file = one campaign (strict keys, errors name the key, its line and the file)::

    scenario: ../scenarios/pid_hunting.yaml   # or an inline mapping
    vary:
      plant.params.mu_static: {uniform: [0.8, 1.2]}
      plant.params.mass: {normal: {mean: 1.0, stddev: 0.05}, bounds: [0.8, 1.2]}
      sensors.position.noise.stddev: {grid: [1.0e-5, 1.0e-4]}
    from_fit: fitted.yaml        # a multivariate normal over friction_osc_identify's fit
                                 # ({file, parameters: [...], scale: 4} to choose, inflate)
    samples: 512
    sampling: sobol              # sobol | lhs | random
    seeds: {per_run: true}
    seed: 7
    require: {pass_rate: 0.95}

Run `index` is sample `index % samples` of grid point `index // samples`: its values and seed
depend only on the campaign and the index.
"""
import copy
from dataclasses import dataclass, field
import hashlib
import itertools
import json
import math
import os
from typing import Any, Optional
import warnings

import numpy as np
from scipy import stats
from scipy.stats import qmc

from ..identification.uncertainty import FitFileError, read_uncertainty
from ..scenario import Scenario, ScenarioError
from ..scenario.overrides import path_tokens, with_overrides
from ..yamlfile import beside, FileError, KeyedParser, read_yaml

#: Top-level keys of a campaign file.
KEYS = ('name', 'description', 'scenario', 'vary', 'from_fit', 'samples', 'sampling', 'seeds',
        'seed', 'require', 'report')
SAMPLINGS = ('sobol', 'lhs', 'random')
DISTRIBUTIONS = ('uniform', 'loguniform', 'normal', 'grid')
#: At most this many runs in one campaign.
MAX_RUNS = 1_000_000
#: Where a fitted name goes in a scenario (the rest are `plant.params.<name>`).
FIT_PATHS = {'delay': 'actuator.force.delay'}


class CampaignError(FileError):
    """A bad campaign file: one line per problem, naming the key and the file (exit 2)."""


@dataclass(frozen=True)
class Variation:
    """One varied key: its dotted path and distribution."""

    path: str
    kind: str  # one of DISTRIBUTIONS
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    stddev: float = math.nan
    values: tuple = ()

    @property
    def random(self) -> bool:
        """True if drawn (not a grid)."""
        return self.kind != 'grid'

    @property
    def nominal(self) -> Any:
        """The value the campaign checks the scenario with at load."""
        if self.kind == 'grid':
            return self.values[0]
        if self.kind == 'normal':
            return float(np.clip(self.mean, self.low, self.high))
        if self.kind == 'loguniform':
            return math.sqrt(self.low * self.high)
        return 0.5 * (self.low + self.high)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Values of the distribution at probabilities `u` in (0, 1) (the inverse CDF)."""
        if self.kind == 'uniform':
            return self.low + u * (self.high - self.low)
        if self.kind == 'loguniform':
            return np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low)))
        a, b = (self.low - self.mean) / self.stddev, (self.high - self.mean) / self.stddev
        return stats.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.stddev)


@dataclass(frozen=True)
class FitPrior:
    """A multivariate normal over fitted parameters (`from_fit`), by scenario path."""

    file: str
    paths: tuple[str, ...]
    mean: np.ndarray
    covariance: np.ndarray  # the file's, times `scale`

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Draws at probabilities `u` (n x k): mean + A z with A A^T = covariance, z = Phi^-1(u).

        A is the symmetric square root (eigh), defined for a singular covariance too. A delay
        drawn below 0 is 0 (no delay; a plant cannot answer early).
        """
        w, vectors = np.linalg.eigh(self.covariance)
        root = vectors * np.sqrt(np.clip(w, 0.0, None))
        draws = self.mean + stats.norm.ppf(u) @ root.T
        for i, path in enumerate(self.paths):
            if path == FIT_PATHS['delay']:
                draws[:, i] = np.maximum(draws[:, i], 0.0)
        return draws


@dataclass
class Campaign:
    """A campaign file, parsed: see the module's docstring."""

    path: str
    name: str
    scenario: Scenario
    variations: tuple[Variation, ...]
    fit: Optional[FitPrior]
    samples: int
    sampling: str
    seed: int
    per_run_seeds: bool
    pass_rate: float
    confidence: Optional[float] = None
    map_axes: Optional[tuple[str, str]] = None
    description: str = ''
    #: The random draws (samples x random keys, in `random_paths` order).
    draws: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    source: dict = field(default_factory=dict, repr=False)

    @property
    def random_paths(self) -> tuple[str, ...]:
        """The drawn keys: the random variations, then the fitted parameters."""
        return (tuple(v.path for v in self.variations if v.random)
                + (self.fit.paths if self.fit else ()))

    @property
    def grid_paths(self) -> tuple[str, ...]:
        """The gridded keys, in file order (the first varies slowest)."""
        return tuple(v.path for v in self.variations if not v.random)

    @property
    def paths(self) -> tuple[str, ...]:
        """Every varied key, in the results table's column order."""
        return self.grid_paths + self.random_paths

    @property
    def grid_points(self) -> list[tuple]:
        """The crossed grid values."""
        return list(itertools.product(*(v.values for v in self.variations if not v.random)))

    @property
    def runs(self) -> int:
        """Number of runs: samples x grid points."""
        return self.samples * math.prod(len(v.values) for v in self.variations if not v.random)

    def grid_point(self, point: int) -> tuple:
        """Point `point` of the crossed grid, without building the grid (the first key slowest)."""
        values = []
        for v in reversed([v for v in self.variations if not v.random]):
            point, i = divmod(point, len(v.values))
            values.append(v.values[i])
        return tuple(reversed(values))

    def values(self, index: int) -> dict[str, Any]:
        """The varied keys' values of run `index`."""
        if not 0 <= index < self.runs:
            raise IndexError(f'run {index} of a campaign of {self.runs}')
        point, sample = divmod(index, self.samples)
        out = dict(zip(self.grid_paths, self.grid_point(point), strict=True))
        out.update({p: float(x) for p, x in zip(self.random_paths, self.draws[sample],
                                                strict=True)})
        return out

    def seed_of(self, index: int) -> int:
        """The realism seed of run `index`: from (campaign seed, index), or the scenario's."""
        if not self.per_run_seeds:
            return self.scenario.seed
        return int(np.random.SeedSequence([self.seed, index]).generate_state(1)[0])

    def scenario_of(self, index: int) -> Scenario:
        """The scenario of run `index` (ScenarioError if its draw is no valid plant)."""
        return with_overrides(self.scenario, self.values(index), f'run {index} of {self.path}')

    def with_seed(self, seed: int) -> 'Campaign':
        """The same campaign with another seed: fresh draws and per-run seeds."""
        return Campaign.from_dict({**self.source, 'seed': seed}, self.path)

    def fingerprint(self) -> str:
        """A hash of everything that decides the runs (what `--resume` checks)."""
        body = {'scenario': self.scenario.portable_source(), 'paths': self.paths,
                'grid': [list(p) for p in self.grid_points], 'draws': self.draws.tolist(),
                'seeds': [self.per_run_seeds, self.seed, self.scenario.seed]}
        text = json.dumps(body, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @classmethod
    def load(cls, path: str) -> 'Campaign':
        """Read and check a campaign file (CampaignError: one line per problem)."""
        data, lines = read_yaml(path, CampaignError)
        return _CampaignParser(path, lines).campaign(data)

    @classmethod
    def from_dict(cls, data: Any, path: str = '<campaign>') -> 'Campaign':
        """Build and check a campaign from its parsed YAML (`path` names it and anchors files)."""
        return _CampaignParser(path).campaign(copy.deepcopy(data))


class _CampaignParser(KeyedParser):
    """The campaign file's parser."""

    error = CampaignError

    def campaign(self, data: Any) -> Campaign:
        data = self.mapping(data, '', KEYS)
        if 'scenario' not in data:
            raise self.fail('scenario', 'is required (a scenario file or an inline mapping)')
        scenario = self.scenario(data['scenario'])
        vary = self.mapping(data.get('vary', {}) or {}, 'vary', tuple(data.get('vary') or ()))
        variations = tuple(self.variation(path, spec) for path, spec in vary.items())
        fit = self.from_fit(data['from_fit'], set(vary)) if 'from_fit' in data else None
        scenario = self.noisy(scenario, set(vary) | set(fit.paths if fit else ()))
        random_keys = sum(v.random for v in variations) + (len(fit.paths) if fit else 0)
        if 'samples' not in data and random_keys:
            raise self.fail('samples', 'is required when keys are drawn (uniform, normal, '
                            'loguniform, from_fit)')
        samples = data.get('samples', 1)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise self.fail('samples', f'must be a positive integer, got {samples!r:.40}')
        sampling = data.get('sampling', 'sobol')
        if sampling not in SAMPLINGS:
            raise self.fail('sampling', f'must be one of {", ".join(SAMPLINGS)}, got '
                            f'{sampling!r:.40}')
        seed = data.get('seed', 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail('seed', f'must be a non-negative integer, got {seed!r:.40}')
        seeds = self.mapping(data.get('seeds', {}) or {}, 'seeds', ('per_run',))
        per_run = seeds.get('per_run', True)
        if not isinstance(per_run, bool):
            raise self.fail('seeds.per_run', f'must be true or false, got {per_run!r:.40}')
        require = self.mapping(data.get('require', {}) or {}, 'require',
                               ('pass_rate', 'confidence'))
        if 'pass_rate' not in require:
            raise self.fail('require.pass_rate', 'is required (the fraction of runs that must '
                            'pass, e.g. 0.95)')
        pass_rate = self.number(require['pass_rate'], 'require.pass_rate', 0.0, 1.0)
        confidence = None if 'confidence' not in require else self.number(
            require['confidence'], 'require.confidence', 0.5, 1.0)
        if confidence is not None and confidence >= 1.0:
            raise self.fail('require.confidence', 'must be below 1')
        grid_size = math.prod(len(v.values) for v in variations if not v.random)
        if samples * grid_size > MAX_RUNS:
            raise self.fail('samples', f'x the grid = {samples * grid_size} runs: at most '
                            f'{MAX_RUNS}')
        campaign = Campaign(
            path=self.path, name=str(data.get('name', os.path.splitext(os.path.basename(
                self.path))[0])), scenario=scenario, variations=variations, fit=fit,
            samples=samples, sampling=sampling, seed=seed, per_run_seeds=per_run,
            pass_rate=pass_rate, confidence=confidence, description=str(
                data.get('description', '')), source=data,
            map_axes=self.report(data.get('report', {}) or {}, variations, fit))
        campaign.draws = self.draws(campaign, random_keys)
        self.check_nominal(campaign)
        return campaign

    def scenario(self, value: Any) -> Scenario:
        try:
            if isinstance(value, dict):
                return Scenario.from_dict(value, self.path)
            if not isinstance(value, str):
                raise self.fail('scenario', f'must be a file name or a mapping, got '
                                f'{value!r:.40}')
            return Scenario.load(beside(self.path, value))
        except CampaignError:
            raise
        except ScenarioError as error:
            raise self.fail('scenario', f'is not a valid scenario: {error}') from None

    def noisy(self, scenario: Scenario, paths: set[str]) -> Scenario:
        """The base scenario, with gaussian noise on a sensor whose noise is varied untyped.

        `sensors.position.noise.stddev` on a scenario without sensors: noisier encoders.
        """
        implied = {}
        for path in sorted(paths):
            parts = path.split('.')
            if len(parts) == 4 and parts[0] == 'sensors' and parts[2] == 'noise' \
                    and parts[3] != 'type':
                typed = f'sensors.{parts[1]}.noise.type'
                sensor = (scenario.source.get('sensors') or {}).get(parts[1]) or {}
                if typed not in paths and 'type' not in (sensor.get('noise') or {}):
                    implied[typed] = 'gaussian'
        try:
            return with_overrides(scenario, implied)
        except ScenarioError as error:
            raise self.fail('vary', str(error)) from None

    def variation(self, path: str, spec: Any) -> Variation:
        key = f'vary.{path}'
        try:
            path_tokens(path)
        except ValueError as error:
            raise self.fail(key, str(error)) from None
        spec = self.mapping(spec, key, DISTRIBUTIONS + ('bounds',))
        kinds = [k for k in DISTRIBUTIONS if k in spec]
        if len(kinds) != 1:
            raise self.fail(key, f'needs exactly one of {", ".join(DISTRIBUTIONS)}')
        kind, body = kinds[0], spec[kinds[0]]
        if kind != 'normal' and 'bounds' in spec:
            raise self.fail(f'{key}.bounds', 'applies to a normal distribution only')
        if kind == 'grid':
            if not isinstance(body, list) or not body or any(
                    isinstance(v, (dict, list)) for v in body):
                raise self.fail(f'{key}.grid', 'must be a non-empty list of values')
            return Variation(path, kind, values=tuple(body))
        if kind == 'normal':
            body = self.mapping(body, f'{key}.normal', ('mean', 'stddev'))
            for name in ('mean', 'stddev'):
                if name not in body:
                    raise self.fail(f'{key}.normal.{name}', 'is required')
            mean = self.number(body['mean'], f'{key}.normal.mean')
            stddev = self.number(body['stddev'], f'{key}.normal.stddev', 0.0, strict_low=True)
            low, high = self.pair(spec['bounds'], f'{key}.bounds') if 'bounds' in spec \
                else (-math.inf, math.inf)
            if not low <= mean <= high:
                raise self.fail(f'{key}.bounds', f'must contain the mean {mean:g}')
            return Variation(path, kind, low=low, high=high, mean=mean, stddev=stddev)
        low, high = self.pair(body, f'{key}.{kind}')
        if kind == 'loguniform' and low <= 0:
            raise self.fail(f'{key}.loguniform', 'needs a positive lower end')
        return Variation(path, kind, low=low, high=high)

    def pair(self, value: Any, key: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(key, f'must be [low, high], got {value!r:.40}')
        low, high = (self.number(v, key) for v in value)
        if not low < high:
            raise self.fail(key, f'must have low < high, got [{low:g}, {high:g}]')
        return low, high

    def from_fit(self, value: Any, varied: set[str]) -> FitPrior:
        if isinstance(value, str):
            value = {'file': value}
        value = self.mapping(value, 'from_fit', ('file', 'parameters', 'scale'))
        scale = self.number(value.get('scale', 1.0), 'from_fit.scale', 0.0, strict_low=True)
        if not isinstance(value.get('file'), str):
            raise self.fail('from_fit.file', 'is required: the file friction_osc_identify wrote')
        file = os.path.join(os.path.dirname(os.path.abspath(self.path)), value['file'])
        if not os.path.exists(file) and os.path.exists(value['file']):
            file = value['file']  # relative to the working folder
        try:
            fit = read_uncertainty(file)
        except FitFileError as error:
            raise self.fail('from_fit', str(error)) from None
        wanted = value.get('parameters', list(fit.names))  # the fitted delay too
        if not isinstance(wanted, list) or not wanted or any(n not in fit.names
                                                             for n in wanted):
            raise self.fail('from_fit.parameters', f'must be a non-empty list of the fitted '
                            f'parameters ({", ".join(fit.names)}), got {wanted!r:.60}')
        index = [fit.names.index(n) for n in wanted]
        paths = tuple(FIT_PATHS.get(n, f'plant.params.{n}') for n in wanted)
        twice = sorted(set(paths) & varied)
        if twice:
            raise self.fail(f'vary.{twice[0]}', 'is drawn from the fit too (from_fit): once only')
        return FitPrior(file, paths, fit.mean[index],
                        scale * fit.covariance[np.ix_(index, index)])

    def report(self, value: Any, variations: tuple[Variation, ...],
               fit: Optional[FitPrior]) -> Optional[tuple[str, str]]:
        value = self.mapping(value, 'report', ('map',))
        if 'map' not in value:
            return None
        axes = value['map']
        known = [v.path for v in variations] + list(fit.paths if fit else ())
        if not (isinstance(axes, list) and len(axes) == 2 and all(a in known for a in axes)
                and axes[0] != axes[1]):
            raise self.fail('report.map', f'must name two varied keys ({", ".join(known)}), '
                            f'got {axes!r:.60}')
        return axes[0], axes[1]

    def draws(self, campaign: Campaign, dimensions: int) -> np.ndarray:
        """The samples' random values (samples x dimensions), from the campaign's seed."""
        if dimensions == 0:
            return np.zeros((campaign.samples, 0))
        rng = np.random.default_rng(campaign.seed)
        if campaign.sampling == 'random':
            u = rng.random((campaign.samples, dimensions))
        else:
            engine: qmc.QMCEngine = (qmc.Sobol(dimensions, scramble=True, rng=rng)
                                     if campaign.sampling == 'sobol'
                                     else qmc.LatinHypercube(dimensions, rng=rng))
            with warnings.catch_warnings():  # Sobol's balance wants a power of 2 of samples
                warnings.simplefilter('ignore', UserWarning)
                u = engine.random(campaign.samples)
        u = np.clip(u, 1e-12, 1.0 - 1e-12)
        columns = [v.from_unit(u[:, i]) for i, v in enumerate(
            [v for v in campaign.variations if v.random])]
        out = np.column_stack(columns) if columns else np.zeros((campaign.samples, 0))
        if campaign.fit is not None:
            out = np.hstack([out, campaign.fit.from_unit(u[:, len(columns):])])
        return out

    def check_nominal(self, campaign: Campaign) -> None:
        """Every varied key must be one the scenario takes: set them to nominal values."""
        nominal: dict[str, Any] = {v.path: v.nominal for v in campaign.variations}
        if campaign.fit is not None:
            nominal.update(zip(campaign.fit.paths, map(float, campaign.fit.mean), strict=True))
        try:
            with_overrides(campaign.scenario, nominal)
        except ScenarioError as error:
            raise self.fail('vary', f'the scenario refuses the nominal values: {error}'
                            ) from None
