"""Controller-test scenarios: one YAML file = one test (the spec and its parser; pure: no ROS).

A scenario names the plant, a timeline of inputs in simulated time, the sensor and actuator
realism, the controller's period and the assessments. Every key is checked: an unknown key, a
wrong type or a bad value is a `ScenarioError` naming the key and the file.
"""
import copy
from dataclasses import dataclass, field
import functools
import hashlib
import json
import math
import os
from typing import Any, Optional

from ..dynamics import EngineMethod, OscillatorParams
from ..dynamics.params import FIELD_NAMES, step_resolution_violation
from ..presets import (
    FIG10,
    FIG78,
    MOVING_BASE_COULOMB,
    MOVING_BASE_EXPONENTIAL,
    MOVING_BASE_LUGRE,
    MOVING_BASE_STRIBECK,
)
from ..realism import ActuatorSpec, NoiseSpec, SensorSpec
from ..yamlfile import FileError, MAX_DEPTH, read_yaml, show
from .inputs import Input, InputsParser, Profile, Segment, Table
from .kinds import Assessment, ASSESSMENTS, NON_NEGATIVE_KEYS

__all__ = ['Assessment', 'default_guard', 'Input', 'load_realism', 'MAX_DEPTH', 'Profile',
           'Realism', 'Scenario', 'ScenarioError', 'Segment', 'SIGNALS', 'Table', 'TIMINGS']

#: Plant presets by name (the config/*.yaml files of the same names).
PRESETS = {'moving_base_coulomb': MOVING_BASE_COULOMB,
           'moving_base_exponential': MOVING_BASE_EXPONENTIAL,
           'moving_base_stribeck': MOVING_BASE_STRIBECK,
           'moving_base_lugre': MOVING_BASE_LUGRE,
           'forced_fixed_base_fig7': FIG78,
           'forced_moving_base_fig9_11': FIG10.replace(drive_frequency=1.25)}
#: sim_node parameters a scenario's `plant.params` may set besides the model's fields.
PLANT_EXTRAS = ('initial_position', 'initial_velocity', 'engine')
#: The signals of a run on its step grid (what an assessment's `signal` may name).
SIGNALS = ('x', 'v', 'friction', 'force_command', 'force_applied', 'x_measured', 'v_measured',
           'stick', 'base_velocity', 'reference', 'reference_velocity', 'error',
           'velocity_error')
#: How a ROS controller is timed against the plant (`controller.timing`).
TIMINGS = ('lockstep', 'realtime')
_TOP = ('name', 'description', 'plant', 'duration', 'step_size', 'controller', 'inputs',
        'sensors', 'actuator', 'seed', 'assessments')
#: The longest scenario name [characters] (it heads every verdict line, report and log).
MAX_NAME = 200
#: What the signals of one run may take [bytes] (11 float64 columns on the step grid).
MAX_SIGNAL_BYTES = 2 << 30
SIGNAL_BYTES_PER_STEP = 11 * 8


class ScenarioError(FileError):
    """A scenario that is wrong: the file, the key and its line are fields."""


@dataclass
class Scenario:
    """A controller test (see `Scenario.load` and config/scenarios/)."""

    path: str
    name: str
    params: OscillatorParams
    initial_position: float = 0.0
    initial_velocity: float = 0.0
    engine: str = EngineMethod.SWITCH
    duration: float = 10.0
    step_size: float = 0.001
    controller_period: float = 0.001
    #: 'lockstep' (the plant waits for each answer) or 'realtime' (a ROS run's plant steps on
    #: the wall clock and holds the latest answer: hardware-in-the-loop timing).
    controller_timing: str = 'lockstep'
    base_velocity: Profile = field(default_factory=Profile)
    disturbance_force: Profile = field(default_factory=Profile)
    #: The controller's reference [m], [m/s] (None: the scenario gives none).
    reference_position: Optional[Input] = None
    reference_velocity: Optional[Input] = None
    parameter_changes: tuple[tuple[float, dict], ...] = ()
    sensors: dict[str, SensorSpec] = field(default_factory=dict)
    actuator: ActuatorSpec = field(default_factory=ActuatorSpec)
    seed: int = 0
    assessments: tuple[Assessment, ...] = ()
    description: str = ''
    #: Wall time [s] a ROS run's plant waits for each answer (None: sim_node's default).
    command_wait_timeout: Optional[float] = None
    #: Realtime timing: the oldest the command in effect may grow [s] (None: 10 periods).
    answer_timeout: Optional[float] = None
    #: The parsed file (what `portable_source` writes out again).
    source: dict = field(default_factory=dict, repr=False, compare=False)

    def portable_source(self) -> dict:
        """The scenario's data with its file references made absolute.

        To be written elsewhere: the ROS runner hands a dict's scenario to sim_node as a file.
        """
        data = copy.deepcopy(self.source)
        base = os.path.dirname(os.path.abspath(self.path))
        inputs = data.get('inputs') or {}
        for key, name in (('from_log', 'path'), ('reference_position', 'file'),
                          ('reference_velocity', 'file')):
            item = inputs.get(key)
            if isinstance(item, dict) and isinstance(item.get(name), str):
                item[name] = os.path.join(base, item[name])
        return data

    def fingerprint(self) -> str:
        """A hash of the scenario as run (its data, files made absolute): in its logs' metadata."""
        text = json.dumps(self.portable_source(), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def has_reference(self) -> bool:
        """True if the scenario gives the controller a reference."""
        return self.reference_position is not None or self.reference_velocity is not None

    @property
    def steps(self) -> int:
        """Number of steps of `step_size` in `duration`."""
        return round(self.duration / self.step_size)

    @property
    def answer_bound(self) -> float:
        """Realtime timing: the oldest the command in effect may grow [s] before the run ends."""
        return 10 * self.controller_period if self.answer_timeout is None else self.answer_timeout

    @property
    def steps_per_command(self) -> int:
        """Steps between two controller commands."""
        return round(self.controller_period / self.step_size)

    @classmethod
    def load(cls, path: str) -> 'Scenario':
        """Read and check a scenario file.

        Raises
        ------
        ScenarioError
            One line naming the key and the file.
        """
        data, lines = read_yaml(path, ScenarioError)
        return _Parser(path, lines).scenario(data)

    @classmethod
    def from_dict(cls, data: Any, path: str = '<scenario>') -> 'Scenario':
        """Build and check a scenario from its parsed YAML (`path` names it in errors)."""
        return _Parser(path).scenario(data)


def default_guard(scenario: Scenario) -> float:
    """The default wall-clock guard of a run [s]: 60 s plus 5 s per simulated second."""
    return 60.0 + 5.0 * scenario.duration


@dataclass(frozen=True)
class Realism:
    """Sensor specs by name ('position', 'velocity'), the actuator spec and the seed."""

    sensors: dict[str, SensorSpec]
    actuator: ActuatorSpec
    seed: int


def load_realism(path: str) -> Realism:
    """Read a realism file: the `sensors`, `actuator` and `seed` keys of a scenario.

    Raises
    ------
    ScenarioError
        One line naming the key and the file.
    """
    data, lines = read_yaml(path, ScenarioError)
    parser = _Parser(path, lines)
    data = parser.mapping({} if data is None else data, '', ('sensors', 'actuator', 'seed'))
    return parser.realism(data)


class _Parser(InputsParser):
    """The scenario file's parser."""

    error = ScenarioError

    def scenario(self, data: Any) -> Scenario:
        """The scenario of a parsed file.

        Every error of the file in one ScenarioError, a line each.
        """
        data = self.mapping(data, '', _TOP)
        original = copy.deepcopy(data)  # the source as given (the checks below may pop keys)
        for required in ('plant', 'duration', 'assessments'):
            if required not in data:
                self.errors.append((self.fail(required, 'is required')))
        params, extras = self.attempt(lambda: self.plant(data.get('plant', {})),
                                      (MOVING_BASE_COULOMB, {}))
        duration = self.attempt(lambda: self.number(data['duration'], 'duration', 0.0, 1e6,
                                                    strict_low=True), None) \
            if 'duration' in data else None
        step = self.attempt(lambda: self.number(data.get('step_size', 0.001), 'step_size',
                                                1e-6, 1.0), 0.001)
        period, wait, timing, answers = self.attempt(
            lambda: self.controller(data, step, duration), (step, None, 'lockstep', None))
        if duration is not None:
            self.attempt(lambda: self.sized(duration, step))
        self.attempt(lambda: self.resolved(params, step, 'plant.params'))
        for text in ('name', 'description'):
            if text in data and not isinstance(data[text], (str, int, float)):
                self.errors.append((self.fail(text, f'must be text, got '
                                                       f'{show(data[text])}')))
        if len(str(data.get('name', ''))) > MAX_NAME:  # every verdict line and report says it
            self.errors.append(self.fail('name', f'must be at most {MAX_NAME} characters, got '
                                         f'{len(str(data["name"]))}: {show(data["name"])}'))
        inputs = self.attempt(lambda: self.inputs(data.get('inputs', {}), params), {
            'base_velocity': Profile((), params.base_velocity), 'parameter_changes': ()})
        for at, updates in inputs['parameter_changes']:
            self.attempt(functools.partial(self.resolved, params.replace(**updates), step,
                                           f'inputs.parameters (at {at:g} s)'))
        realism = self.attempt(lambda: self.realism(data), Realism({}, ActuatorSpec(), 0))
        assessments = data.get('assessments')
        if 'assessments' in data and (not isinstance(assessments, list) or not assessments):
            self.errors.append((self.fail('assessments', 'must be a non-empty list')))
            assessments = []
        given: dict = data['inputs'] if isinstance(data.get('inputs'), dict) else {}
        from_log: dict = given['from_log'] if isinstance(given.get('from_log'), dict) else {}
        # What the file gives, even where its input has an error of its own (reported once):
        has_reference = ('reference_position' in inputs or 'reference_velocity' in inputs
                         or 'reference_position' in given or 'reference_velocity' in given
                         or 'reference' in (from_log.get('topics') or []))
        judged = [self.attempt(functools.partial(self.assessment, a, f'assessments[{i}]',
                                                 has_reference))
                  for i, a in enumerate(assessments or [])]
        self.raise_errors()
        assert duration is not None
        return Scenario(
            path=self.path, name=str(data.get('name', os.path.splitext(
                os.path.basename(self.path))[0])), params=params, duration=duration,
            step_size=step, controller_period=period, controller_timing=timing,
            seed=realism.seed,
            sensors=realism.sensors, actuator=realism.actuator,
            assessments=tuple(judged),
            description=str(data.get('description', '')), command_wait_timeout=wait,
            answer_timeout=answers, source=original, **extras, **inputs)

    def controller(self, data: dict, step: float, duration: Optional[float]
                   ) -> tuple[float, Optional[float], str, Optional[float]]:
        """(period [s], command_wait_timeout [s], timing, answer_timeout [s]) of `controller`."""
        controller = self.mapping(data.get('controller', {}), 'controller',
                                  ('period', 'command_wait_timeout', 'timing', 'answer_timeout'))
        timing = controller.get('timing', 'lockstep')
        if timing not in TIMINGS:
            raise self.fail('controller.timing', f'must be one of {", ".join(TIMINGS)}, got '
                            f'{show(timing)}')
        wait = controller.get('command_wait_timeout')
        if wait is not None:
            wait = self.number(wait, 'controller.command_wait_timeout', 0.0, 60.0,
                               strict_low=True)
        period = self.number(controller.get('period', step), 'controller.period', step,
                             math.inf if duration is None else duration)
        if abs(period / step - round(period / step)) > 1e-9:
            raise self.fail('controller.period', f'must be a multiple of step_size ({step:g} s), '
                            f'got {show(period)}')
        answers = controller.get('answer_timeout')
        if answers is not None:
            answers = self.number(answers, 'controller.answer_timeout', 0.0, strict_low=True)
        return period, wait, timing, answers

    def sized(self, duration: float, step: float) -> None:
        """Refuse a run whose signals would not fit in MAX_SIGNAL_BYTES."""
        steps = duration / step
        if steps * SIGNAL_BYTES_PER_STEP > MAX_SIGNAL_BYTES:
            raise self.fail('duration', f"/ step_size = {steps:.3g} steps: the run's signals "
                            f'would take {steps * SIGNAL_BYTES_PER_STEP / 2**30:.3g} GiB (at most '
                            f'{MAX_SIGNAL_BYTES / 2**30:g} GiB: shorten the run or take larger '
                            'steps)')

    def resolved(self, params: OscillatorParams, step: float, key: str) -> None:
        """Refuse a plant the step cannot resolve (the check sim_node makes)."""
        reason = step_resolution_violation(params, step, f'step_size ({step:g} s)')
        if reason is not None:
            raise self.fail(key, reason)

    def realism(self, data: dict) -> Realism:
        """The `sensors`, `actuator` and `seed` keys of a scenario or a realism file."""
        sensors = self.mapping(data.get('sensors', {}), 'sensors', ('position', 'velocity'))
        actuator = self.mapping(data.get('actuator', {}), 'actuator', ('force',))
        return Realism({name: self.sensor(spec, f'sensors.{name}')
                        for name, spec in sensors.items()},
                       self.spec(ActuatorSpec, actuator.get('force', {}), 'actuator.force'),
                       self.seed(data.get('seed', 0)))

    def seed(self, seed: Any) -> int:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise self.fail('seed', f'must be a non-negative integer, got {show(seed)}')
        return seed

    def plant(self, value: Any) -> tuple[OscillatorParams, dict]:
        value = self.mapping(value, 'plant', ('preset', 'params'))
        params = MOVING_BASE_COULOMB
        if 'preset' in value:
            if value['preset'] not in PRESETS:
                raise self.fail('plant.preset', f'must be one of {sorted(PRESETS)}, got '
                                f'{show(value["preset"])}')
            params = PRESETS[value['preset']]
        overrides = self.mapping(value.get('params', {}), 'plant.params',
                                 FIELD_NAMES + PLANT_EXTRAS)
        extras = {k: overrides.pop(k) for k in PLANT_EXTRAS if k in overrides}
        try:
            params = params.replace(**overrides)
        except (ValueError, TypeError) as error:
            raise self.fail('plant.params', str(error)) from None
        for key in ('initial_position', 'initial_velocity'):
            if key in extras:
                extras[key] = self.number(extras[key], f'plant.params.{key}')
        if extras.get('engine', EngineMethod.SWITCH) not in tuple(EngineMethod):
            raise self.fail('plant.params.engine', f'must be one of '
                            f'{", ".join(EngineMethod)}, got {show(extras["engine"])}')
        return params, extras

    def inputs(self, value: Any, params: OscillatorParams) -> dict:
        value = self.mapping(value, 'inputs', ('base_velocity', 'disturbance_force',
                                               'parameters', 'from_log', 'reference_position',
                                               'reference_velocity'))
        out: dict[str, Any] = {}
        if 'base_velocity' in value:
            out['base_velocity'] = self.profile(value['base_velocity'], 'inputs.base_velocity',
                                                params.base_velocity)
        else:
            out['base_velocity'] = Profile((), params.base_velocity)
        if 'disturbance_force' in value:
            out['disturbance_force'] = self.profile(value['disturbance_force'],
                                                    'inputs.disturbance_force', 0.0)
        changes = []
        for i, item in enumerate(value.get('parameters', []) or []):
            k = f'inputs.parameters[{i}]'
            item = self.mapping(item, k, ('at', 'set'))
            at = self.number(item.get('at'), f'{k}.at', 0.0)
            updates = self.mapping(item.get('set'), f'{k}.set', FIELD_NAMES)
            try:
                params.replace(**updates)
            except (ValueError, TypeError) as error:
                raise self.fail(f'{k}.set', str(error)) from None
            changes.append((at, dict(updates)))
        out['parameter_changes'] = tuple(sorted(changes, key=lambda c: c[0]))
        if 'from_log' in value:
            out.update(self.from_log(value['from_log'], out['base_velocity']))
        for name in ('reference_position', 'reference_velocity'):
            if name not in value:
                continue
            item = value[name]
            if isinstance(item, dict):
                positions, velocities = self.trajectory(item, f'inputs.{name}')
                out[name] = positions if name == 'reference_position' else velocities
                if name == 'reference_position' and velocities is not None \
                        and 'reference_velocity' not in value:
                    out['reference_velocity'] = velocities
                if out[name] is None:
                    raise self.fail(f'inputs.{name}.file', 'has no velocity column')
            else:
                out[name] = self.profile(item, f'inputs.{name}', math.nan)
        return out

    def percentage(self, value: str, key: str) -> float:
        """'2 %' as the fraction 0.02 (a finite, positive percentage)."""
        text = value.strip()
        try:
            percent = float(text.removesuffix('%').strip()) if text.endswith('%') else math.nan
        except ValueError:
            percent = math.nan
        if not (math.isfinite(percent) and percent > 0):
            raise self.fail(key, f"must be a number or a positive percentage such as '2 %', "
                            f'got {show(value)}')
        return percent / 100.0

    def sensor(self, value: Any, key: str) -> SensorSpec:
        value = self.mapping(value, key, ('noise', 'delay', 'dropout'))
        noise = self.spec(NoiseSpec, value.get('noise', {}), f'{key}.noise')
        if 'noise' in value and 'type' not in value['noise']:
            raise self.fail(f'{key}.noise.type', 'is required (one of gaussian, '
                            'gaussian_quantized, none)')
        rest = {k: v for k, v in value.items() if k != 'noise'}
        spec = self.spec(SensorSpec, rest, key)
        return SensorSpec(noise=noise, delay=spec.delay, dropout=spec.dropout)

    def assessment(self, value: Any, key: str, has_reference: bool = False) -> Assessment:
        if not isinstance(value, dict) or 'kind' not in value:
            raise self.fail(key, 'must be a mapping with a `kind`')
        kind = value['kind']
        if not isinstance(kind, str) or kind not in ASSESSMENTS:
            raise self.fail(f'{key}.kind', f'must be one of {sorted(ASSESSMENTS)}, '
                            f'got {show(kind)}')
        spec = ASSESSMENTS[kind]
        optional = dict(spec.optional)
        choices = dict(spec.choices)
        keys = spec.keys
        value = self.mapping(value, key, ('kind', 'name') + keys + tuple(optional))
        if spec.needs_reference and not has_reference:
            raise self.fail(f'{key}.kind', f'{kind} compares with the reference: the scenario '
                            'needs inputs.reference_position (or reference_velocity)')
        options: dict[str, Any] = {}
        for name in keys + tuple(optional):
            if name not in value:
                if name in optional:
                    options[name] = optional[name]
                    continue
                raise self.fail(f'{key}.{name}', f'is required by {kind}')
            if name == 'signal':
                if value[name] not in SIGNALS:
                    raise self.fail(f'{key}.signal', f'must be one of {SIGNALS}, got '
                                    f'{show(value[name])}')
                options[name] = value[name]
            elif name in choices:
                if value[name] not in choices[name]:
                    raise self.fail(f'{key}.{name}', f'must be one of {choices[name]}, got '
                                    f'{show(value[name])}')
                options[name] = value[name]
            elif name in spec.percent_keys and isinstance(value[name], str):
                options[name] = self.percentage(value[name], f'{key}.{name}')
                options[f'{name}_relative'] = True
            else:
                low = 0.0 if name in NON_NEGATIVE_KEYS else -math.inf
                options[name] = self.number(value[name], f'{key}.{name}', low)
        label = value.get('name') or kind + ''.join(
            f' {k}={options[k]}' for k in keys if k in ('signal', 't', 'after', 'by'))
        return Assessment(kind, str(label), options)
