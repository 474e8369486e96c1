"""Controller-test scenarios: one YAML file = one test (the spec and its parser; pure: no ROS).

A scenario names the plant, a timeline of inputs in simulated time, the sensor and actuator
realism, the controller's period and the assessments. Every key is checked: an unknown key, a
wrong type or a bad value is a `ScenarioError` naming the key and the file.
"""
import copy
from dataclasses import dataclass, field, fields
import functools
import math
import os
import reprlib
import stat
import struct
from typing import Any, Callable, Optional, Union

import numpy as np
import yaml

from ..dynamics import OscillatorParams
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
from ..wire.cdr import CdrError, float64_value, parse_joint_state
from .metrics import Step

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


@dataclass(frozen=True)
class AssessmentKind:
    """One kind of assessment: its keys, what its value is and how it passes.

    The docs and the JSON schema are generated from these.
    """

    keys: tuple[str, ...]
    value: str
    passes: str
    optional: tuple[tuple[str, Any], ...] = ()
    choices: tuple[tuple[str, tuple[str, ...]], ...] = ()


_BELOW = 'passes when the value is below `below` (strictly); NaN (an empty window) never passes'
#: Every assessment kind (besides `kind`, each takes an optional `name`).
ASSESSMENTS: dict[str, AssessmentKind] = {
    'no_stick_after': AssessmentKind(('t',), 'time stuck after `t` [s]',
                                     'passes when it is 0; NaN (an empty window) never '
                                     'passes'),
    'stick_fraction': AssessmentKind(('after', 'below'), 'fraction of the steps after `after` '
                                     'that stick [1] (eq. 12-13 give the closed form)', _BELOW),
    'settles': AssessmentKind(('signal', 'target', 'tolerance', 'by', 'hold'),
                              'the first time from which |signal - target| <= tolerance holds '
                              'for `hold` s [s] (inf: never)', 'passes when it is <= `by`'),
    'max_abs': AssessmentKind(('signal', 'limit'), 'max |signal| over the run',
                              'passes when it is <= `limit`'),
    'rms_error': AssessmentKind(('signal', 'reference', 'after', 'below'),
                                'rms(signal - reference) after `after` (a constant reference)',
                                _BELOW),
    'limit_cycle_amplitude': AssessmentKind(
        ('signal', 'after', 'below'), 'half the peak-to-peak of the signal after `after`; '
        'with a reference, the largest |signal - reference| there (a mass stuck off target '
        'fails)', _BELOW),
    'stick_duration': AssessmentKind(('after', 'tolerance'), 'mean stick duration after '
                                     '`after` [s], against eq. 12',
                                     'passes when |value - eq. 12| <= `tolerance`'),
    'overshoot': AssessmentKind(('signal', 'below'), "the worst overshoot over the reference's "
                                'steps [% of the step]', _BELOW),
    'rise_time': AssessmentKind(('signal', 'below'), 'the worst 10-90 % rise time over the '
                                "reference's steps [s] (inf: never)", _BELOW),
    'settling_time': AssessmentKind(('signal', 'tolerance', 'below'), 'the worst settling time '
                                    "into +-tolerance of each step's final value [s] (inf: "
                                    "not settled at the window's end)", _BELOW),
    'steady_state_error': AssessmentKind(('signal', 'after', 'below'), 'mean |reference - '
                                         'signal| after `after`', _BELOW),
    'tracking_error': AssessmentKind(('signal', 'after', 'below'), 'rms (or max) of reference '
                                     '- signal after `after`', _BELOW,
                                     optional=(('measure', 'rms'),),
                                     choices=(('measure', ('rms', 'max')),)),
    'iae': AssessmentKind(('signal', 'after', 'below'), 'integral of |reference - signal| dt '
                          'from `after` on', _BELOW),
    'ise': AssessmentKind(('signal', 'after', 'below'), 'integral of (reference - signal)^2 dt '
                          'from `after` on', _BELOW),
    'itae': AssessmentKind(('signal', 'after', 'below'), 'integral of (t - after) |reference - '
                           'signal| dt from `after` on', _BELOW),
    'control_effort': AssessmentKind(('after', 'below'), 'the applied force from `after` on: '
                                     'energy, the integral of u^2 dt [N^2 s], or its total '
                                     'variation, sum |du| [N]', _BELOW,
                                     optional=(('measure', 'energy'),),
                                     choices=(('measure', ('energy', 'total_variation')),)),
    'stick_count': AssessmentKind(('after', 'below'), 'stick phases that begin in (after, '
                                  'before] [1]', _BELOW, optional=(('before', math.inf),)),
    'stick_time': AssessmentKind(('after', 'below'), 'time stuck in [after, before] [s]',
                                 _BELOW, optional=(('before', math.inf),)),
    'deadline_misses': AssessmentKind(('bound', 'below'), "the fraction of the plant's steps "
                                      'that started more than `bound` [s] after their '
                                      'deadline [1] (a run with `controller.timing: realtime` '
                                      'against a ROS controller; not evaluated, so never '
                                      "passing, without the plant's step timing)", _BELOW),
}
#: How a ROS controller is timed against the plant (`controller.timing`).
TIMINGS = ('lockstep', 'realtime')
#: The kinds that compare a signal with the scenario's reference (they need one).
REFERENCE_KINDS = ('overshoot', 'rise_time', 'settling_time', 'steady_state_error',
                   'tracking_error', 'iae', 'ise', 'itae')
_TOP = ('name', 'description', 'plant', 'duration', 'step_size', 'controller', 'inputs',
        'sensors', 'actuator', 'seed', 'assessments')


class ScenarioError(ValueError):
    """A scenario that is wrong: the message names the key and the file."""


@dataclass(frozen=True)
class Segment:
    """One piece of an input profile from `at` [s]: a value, a ramp or a sine."""

    at: float
    value: Optional[float] = None
    ramp_to: Optional[float] = None
    over: float = 0.0
    sine: Optional[tuple[float, float, float]] = None  # offset, amplitude, frequency [Hz]


@dataclass(frozen=True)
class Profile:
    """A piecewise input in simulated time; before the first segment it is `initial`."""

    segments: tuple[Segment, ...] = ()
    initial: float = 0.0

    def value_at(self, t: float) -> float:
        """The input at time `t` [s] (a segment applies from its `at` on, exactly).

        A ramp starts from the value the profile had at its `at`.
        """
        value = self.initial
        segments = self.segments
        for i, segment in enumerate(segments):
            if segment.at > t:
                break
            nxt = segments[i + 1].at if i + 1 < len(segments) else math.inf
            value = _evaluate(segment, value, min(t, nxt))
        return value

    def steps(self, end: float) -> list[Step]:
        """The jumps of the profile, each judged until the next one or `end` [s].

        Its `value`/`step` segments that change the value.
        """
        jumps = []
        for segment in self.segments:
            if segment.value is None:
                continue
            before = self.value_at(segment.at - 1e-9) if segment.at > 0 else self.initial
            if math.isfinite(before) and before != segment.value:
                jumps.append((segment.at, before, segment.value))
        ends = [at for at, _, _ in jumps[1:]] + [end]
        return [Step(at, r0, r1, until) for (at, r0, r1), until in zip(jumps, ends, strict=True)]

    def breakpoints(self) -> list[float]:
        """The times [s] at which the profile changes its law (applied exactly there)."""
        points = [s.at for s in self.segments]
        points += [s.at + s.over for s in self.segments if s.ramp_to is not None and s.over > 0]
        return sorted(points)


@dataclass(frozen=True)
class Table:
    """An input sampled in a table (a CSV trajectory).

    Linear between its rows, held before the first and after the last.
    """

    times: np.ndarray
    values: np.ndarray

    def value_at(self, t: float) -> float:
        """The input at time `t` [s]."""
        return float(np.interp(t, self.times, self.values))

    def breakpoints(self) -> list[float]:
        """None: a table is sampled on the grid, not split at its rows."""
        return []

    def steps(self, end: float) -> list['Step']:
        """None: a table has no steps."""
        return []


#: An input over simulated time: a profile of segments or a table.
Input = Union[Profile, Table]


def _header_lines(path: str) -> int:
    """1 if the CSV's first line is a header (not numbers), else 0."""
    with open(path, encoding='utf-8') as f:
        first = f.readline()
    try:
        [float(cell) for cell in first.split(',')]
        return 0
    except ValueError:
        return 1


def _evaluate(segment: Segment, start: float, t: float) -> float:
    """Value of `segment` at time `t`, starting from `start` (the value at its `at`)."""
    if segment.value is not None:
        return segment.value
    if segment.ramp_to is not None:
        fraction = 1.0 if segment.over <= 0 else min((t - segment.at) / segment.over, 1.0)
        return start + (segment.ramp_to - start) * fraction
    assert segment.sine is not None
    offset, amplitude, frequency = segment.sine
    return offset + amplitude * math.sin(2 * math.pi * frequency * (t - segment.at))


@dataclass(frozen=True)
class Assessment:
    """One assessment: `kind` and its keys (see ASSESSMENT_KEYS)."""

    kind: str
    name: str
    options: dict


@dataclass
class Scenario:
    """A controller test (see `Scenario.load` and config/scenarios/)."""

    path: str
    name: str
    params: OscillatorParams
    initial_position: float = 0.0
    initial_velocity: float = 0.0
    engine: str = 'switch'
    duration: float = 10.0
    step_size: float = 0.001
    controller_period: float = 0.001
    #: 'lockstep' (the plant waits for each answer) or 'realtime' (a ROS run's plant steps on
    #: the wall clock and holds the latest answer: hardware-in-the-loop timing).
    controller_timing: str = 'lockstep'
    base_velocity: Profile = field(default_factory=Profile)
    disturbance_force: Profile = field(default_factory=Profile)
    #: The controller's reference [m], [m/s] (None: the scenario gives none).
    reference_position: Optional['Input'] = None
    reference_velocity: Optional['Input'] = None
    parameter_changes: tuple[tuple[float, dict], ...] = ()
    sensors: dict[str, SensorSpec] = field(default_factory=dict)
    actuator: ActuatorSpec = field(default_factory=ActuatorSpec)
    seed: int = 0
    assessments: tuple[Assessment, ...] = ()
    description: str = ''
    #: Wall time [s] a ROS run's plant waits for each answer (None: sim_node's default).
    command_wait_timeout: Optional[float] = None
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

    @property
    def has_reference(self) -> bool:
        """True if the scenario gives the controller a reference."""
        return self.reference_position is not None or self.reference_velocity is not None

    @property
    def steps(self) -> int:
        """Number of steps of `step_size` in `duration`."""
        return round(self.duration / self.step_size)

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
        data, lines = read_yaml(path)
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
    data, lines = read_yaml(path)
    parser = _Parser(path, lines)
    data = parser.mapping({} if data is None else data, '', ('sensors', 'actuator', 'seed'))
    return parser.realism(data)


#: The largest scenario or realism file read [bytes] (a scenario is a page of YAML).
MAX_FILE_SIZE = 1 << 20
#: The deepest nesting of mappings and lists a scenario may have.
MAX_DEPTH = 32
#: What the signals of one run may take [bytes] (11 float64 columns on the step grid).
MAX_SIGNAL_BYTES = 2 << 30
SIGNAL_BYTES_PER_STEP = 11 * 8
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml's, where PyYAML has it
_SHOW = reprlib.Repr(maxstring=60, maxother=60, maxlist=4, maxdict=4, maxlevel=2)


def _show(value: Any) -> str:
    """A repr of a value from a file, bounded (hostile files: huge or deep values)."""
    return _SHOW.repr(value)


def regular_file(path: str, what: str) -> None:
    """Refuse what is no regular file, naming `what` (a FIFO or a device would block)."""
    try:
        info = os.stat(path)
    except OSError as error:
        raise ScenarioError(f'{what}: {error.strerror}') from None
    if not stat.S_ISREG(info.st_mode):
        raise ScenarioError(f'{what}: not a regular file')


def _key_lines(node: Any, prefix: str = '') -> dict[str, int]:
    """The line (1-based) of every key of a composed YAML document, by its dotted path."""
    out: dict[str, int] = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = f'{prefix}.{key_node.value}' if prefix else str(key_node.value)
            out[key] = key_node.start_mark.line + 1
            out.update(_key_lines(value_node, key))
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            key = f'{prefix}[{i}]'
            out[key] = item.start_mark.line + 1
            out.update(_key_lines(item, key))
    return out


def read_yaml(path: str) -> tuple[Any, dict[str, int]]:
    """The YAML document of `path`.

    Refused: aliases (an alias bomb expands exponentially), deep nesting, files over
    MAX_FILE_SIZE, text that is not UTF-8.
    """
    regular_file(path, path)
    try:
        with open(path, 'rb') as f:
            raw = f.read(MAX_FILE_SIZE + 1)
    except OSError as error:
        raise ScenarioError(f'{path}: {error.strerror}') from None
    if len(raw) > MAX_FILE_SIZE:
        raise ScenarioError(f'{path}: larger than {MAX_FILE_SIZE >> 20} MiB (a scenario is a '
                            'page of YAML)')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ScenarioError(f'{path}: not UTF-8 text (byte {error.start})') from None
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_LOADER):
            if isinstance(event, yaml.AliasEvent):
                raise ScenarioError(f'{path}: line {event.start_mark.line + 1}: YAML aliases '
                                    '(*name) are not accepted in a scenario')
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise ScenarioError(f'{path}: line {event.start_mark.line + 1}: nested '
                                        f'deeper than {MAX_DEPTH} levels')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        return yaml.load(text, Loader=_LOADER), _key_lines(yaml.compose(text, Loader=_LOADER))
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path}: not YAML ({getattr(error, "problem", error)})') from None


class KeyedParser:
    """Checks of a parsed YAML file whose errors name the key, its line and the file."""

    def __init__(self, path: str, lines: Optional[dict[str, int]] = None) -> None:
        self.path = path
        self.base = os.path.dirname(os.path.abspath(path))
        self.lines = lines or {}
        self.errors: list[str] = []

    def fail(self, key: str, message: str) -> ScenarioError:
        """The error of `key`: `path:line: key message`.

        The line of the key, or of the nearest enclosing key the file has.
        """
        where = key.split(' ')[0]
        while where and where not in self.lines:
            cut = max(where.rfind('.'), where.rfind('['))
            where = where[:cut] if cut > 0 else ''
        line = f':{self.lines[where]}' if where else ''
        return ScenarioError(f'{self.path}{line}: `{key}` {message}')

    def attempt(self, parse: Callable[[], Any], default: Any = None) -> Any:
        """`parse()`, or `default` with its error kept: a file's errors are reported together."""
        try:
            return parse()
        except ScenarioError as error:
            self.errors.append(str(error))
            return default

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict:
        """`value` if it is a mapping of names among `allowed`."""
        if not isinstance(value, dict):
            raise self.fail(key, f'must be a mapping, got {_show(value)}')
        odd = [k for k in value if not isinstance(k, str)]
        if odd:
            raise self.fail(key or '(top level)', f'has a key that is not a name: {_show(odd[0])}')
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            raise self.fail(f'{key}.{unknown[0]}' if key else unknown[0],
                            f'is not a known key (known: {", ".join(allowed)})')
        return value

    def number(self, value: Any, key: str, low: float = -math.inf, high: float = math.inf,
               strict_low: bool = False) -> float:
        """`value` if it is a finite number in [low, high] (or (low, high])."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise self.fail(key, f'must be a finite number, got {_show(value)}')
        if value < low or value > high or (strict_low and value == low):
            bound = f'> {low:g}' if strict_low else f'in [{low:g}, {high:g}]'
            raise self.fail(key, f'must be {bound}, got {_show(value)}')
        return float(value)


class _Parser(KeyedParser):
    """The scenario file's parser."""

    def scenario(self, data: Any) -> Scenario:
        """The scenario of a parsed file.

        Every error of the file in one ScenarioError, a line each.
        """
        data = self.mapping(data, '', _TOP)
        original = copy.deepcopy(data)  # the source as given (the checks below may pop keys)
        for required in ('plant', 'duration', 'assessments'):
            if required not in data:
                self.errors.append(str(self.fail(required, 'is required')))
        params, extras = self.attempt(lambda: self.plant(data.get('plant', {})),
                                      (MOVING_BASE_COULOMB, {}))
        duration = self.attempt(lambda: self.number(data['duration'], 'duration', 0.0, 1e6,
                                                    strict_low=True), None) \
            if 'duration' in data else None
        step = self.attempt(lambda: self.number(data.get('step_size', 0.001), 'step_size',
                                                1e-6, 1.0), 0.001)
        period, wait, timing = self.attempt(lambda: self.controller(data, step, duration),
                                            (step, None, 'lockstep'))
        if duration is not None:
            self.attempt(lambda: self.sized(duration, step))
        self.attempt(lambda: self.resolved(params, step, 'plant.params'))
        for text in ('name', 'description'):
            if text in data and not isinstance(data[text], (str, int, float)):
                self.errors.append(str(self.fail(text, f'must be text, got '
                                                       f'{_show(data[text])}')))
        inputs = self.attempt(lambda: self.inputs(data.get('inputs', {}), params), {
            'base_velocity': Profile((), params.base_velocity), 'parameter_changes': ()})
        for at, updates in inputs['parameter_changes']:
            self.attempt(functools.partial(self.resolved, params.replace(**updates), step,
                                           f'inputs.parameters (at {at:g} s)'))
        realism = self.attempt(lambda: self.realism(data), Realism({}, ActuatorSpec(), 0))
        assessments = data.get('assessments')
        if 'assessments' in data and (not isinstance(assessments, list) or not assessments):
            self.errors.append(str(self.fail('assessments', 'must be a non-empty list')))
            assessments = []
        has_reference = 'reference_position' in inputs or 'reference_velocity' in inputs
        judged = [self.attempt(functools.partial(self.assessment, a, f'assessments[{i}]',
                                                 has_reference))
                  for i, a in enumerate(assessments or [])]
        if self.errors:
            raise ScenarioError('\n'.join(dict.fromkeys(self.errors)))
        assert duration is not None
        return Scenario(
            path=self.path, name=str(data.get('name', os.path.splitext(
                os.path.basename(self.path))[0])), params=params, duration=duration,
            step_size=step, controller_period=period, controller_timing=timing,
            seed=realism.seed,
            sensors=realism.sensors, actuator=realism.actuator,
            assessments=tuple(judged),
            description=str(data.get('description', '')), command_wait_timeout=wait,
            source=original, **extras, **inputs)

    def controller(self, data: dict, step: float,
                   duration: Optional[float]) -> tuple[float, Optional[float], str]:
        """(period [s], command_wait_timeout [s] or None, timing) of the `controller` key."""
        controller = self.mapping(data.get('controller', {}), 'controller',
                                  ('period', 'command_wait_timeout', 'timing'))
        timing = controller.get('timing', 'lockstep')
        if timing not in TIMINGS:
            raise self.fail('controller.timing', f'must be one of {", ".join(TIMINGS)}, got '
                            f'{_show(timing)}')
        wait = controller.get('command_wait_timeout')
        if wait is not None:
            wait = self.number(wait, 'controller.command_wait_timeout', 0.0, 60.0,
                               strict_low=True)
        period = self.number(controller.get('period', step), 'controller.period', step,
                             math.inf if duration is None else duration)
        if abs(period / step - round(period / step)) > 1e-9:
            raise self.fail('controller.period', f'must be a multiple of step_size ({step:g} s), '
                            f'got {_show(period)}')
        return period, wait, timing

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
            raise self.fail('seed', f'must be a non-negative integer, got {_show(seed)}')
        return seed

    def plant(self, value: Any) -> tuple[OscillatorParams, dict]:
        value = self.mapping(value, 'plant', ('preset', 'params'))
        params = MOVING_BASE_COULOMB
        if 'preset' in value:
            if value['preset'] not in PRESETS:
                raise self.fail('plant.preset', f'must be one of {sorted(PRESETS)}, got '
                                f'{_show(value["preset"])}')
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
        if extras.get('engine', 'switch') not in ('switch', 'event'):
            raise self.fail('plant.params.engine', f"must be 'switch' or 'event', got "
                            f"{_show(extras['engine'])}")
        return params, extras

    def profile(self, value: Any, key: str, initial: float) -> Profile:
        if not isinstance(value, list):
            raise self.fail(key, f'must be a list of segments, got {_show(value)}')
        segments: list[Segment] = []
        for i, item in enumerate(value):
            k = f'{key}[{i}]'
            item = self.mapping(item, k, ('at', 'value', 'step', 'ramp_to', 'over', 'sine'))
            if 'at' not in item:
                raise self.fail(f'{k}.at', 'is required')
            at = self.number(item['at'], f'{k}.at', 0.0)
            kinds = [name for name in ('value', 'step', 'ramp_to', 'sine') if name in item]
            if len(kinds) != 1:
                raise self.fail(k, 'needs exactly one of value, step, ramp_to, sine')
            if 'over' in item and kinds[0] != 'ramp_to':
                raise self.fail(f'{k}.over', 'goes with ramp_to')
            if kinds[0] in ('value', 'step'):
                segment = Segment(at, value=self.number(item[kinds[0]], f'{k}.{kinds[0]}'))
            elif kinds[0] == 'ramp_to':
                segment = Segment(at, ramp_to=self.number(item['ramp_to'], f'{k}.ramp_to'),
                                  over=self.number(item.get('over', 0.0), f'{k}.over', 0.0))
            else:
                sine = self.mapping(item['sine'], f'{k}.sine',
                                    ('offset', 'amplitude', 'frequency'))
                segment = Segment(at, sine=(
                    self.number(sine.get('offset', 0.0), f'{k}.sine.offset'),
                    self.number(sine.get('amplitude', 0.0), f'{k}.sine.amplitude'),
                    self.number(sine.get('frequency', 0.0), f'{k}.sine.frequency', 0.0)))
            if segments and at < segments[-1].at:
                raise self.fail(f'{k}.at', 'must not come before the previous segment')
            segments.append(segment)
        return Profile(tuple(segments), initial)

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

    def trajectory(self, value: Any, key: str) -> tuple['Table', Optional['Table']]:
        """A CSV trajectory `{file: traj.csv}`: rows t [s], position [m][, velocity [m/s]]."""
        value = self.mapping(value, key, ('file',))
        if not isinstance(value.get('file'), str):
            raise self.fail(f'{key}.file', 'is required: a CSV file of t, position[, velocity]')
        path = os.path.join(self.base, value['file'])
        try:
            regular_file(path, path)
            if os.path.getsize(path) > 64 * MAX_FILE_SIZE:
                raise ScenarioError(f'{path}: larger than {64 * MAX_FILE_SIZE >> 20} MiB')
            rows = np.loadtxt(path, delimiter=',', ndmin=2, comments='#',
                              skiprows=_header_lines(path))
        except (ScenarioError, ValueError, OSError, UnicodeDecodeError) as error:
            raise self.fail(f'{key}.file', str(error).splitlines()[0]) from None
        if rows.shape[1] not in (2, 3) or len(rows) < 1:
            raise self.fail(f'{key}.file', f'needs columns t, position[, velocity], got '
                            f'{rows.shape[1]} column(s)')
        if not np.isfinite(rows).all():
            raise self.fail(f'{key}.file', 'has values that are not finite')
        if (np.diff(rows[:, 0]) <= 0).any() or rows[0, 0] < 0:
            raise self.fail(f'{key}.file', 'times must start at >= 0 and increase')
        velocity = Table(rows[:, 0], rows[:, 2]) if rows.shape[1] == 3 else None
        return Table(rows[:, 0], rows[:, 1]), velocity

    def from_log(self, value: Any, base: Profile) -> dict:
        from ..logs import iter_messages, LogError, read_metadata
        value = self.mapping(value, 'inputs.from_log', ('path', 'topics'))
        if 'path' not in value:
            raise self.fail('inputs.from_log.path', 'is required')
        if not isinstance(value['path'], str):
            raise self.fail('inputs.from_log.path', f'must be a path, got {_show(value["path"])}')
        path = os.path.join(self.base, value['path'])
        try:
            regular_file(path, path)
        except ScenarioError as error:
            raise self.fail('inputs.from_log.path', str(error)) from None
        topics = value.get('topics', ['base_velocity'])
        if not isinstance(topics, list) or not set(topics) <= {'base_velocity', 'reference'}:
            raise self.fail('inputs.from_log.topics', "must be a list of 'base_velocity' (the "
                            "recorded belt speed) and 'reference' (a recorded reference), got "
                            f'{_show(topics)}')
        segments: list[Segment] = []
        rows: list[tuple[float, float, float]] = []
        try:
            origin = int(read_metadata(path).get('time_origin_ns', 0))
            for topic, _, t, data in iter_messages(path, log_time_order=True, topics=lambda n: (
                    n.rsplit('/', 1)[-1] in ('base_velocity', 'reference'))):
                at = (t - origin) * 1e-9
                if topic.endswith('base_velocity') and 'base_velocity' in topics:
                    segments.append(Segment(at, value=float64_value(data)))
                elif topic.endswith('reference') and 'reference' in topics:
                    _, position, velocity, _ = parse_joint_state(data)
                    rows.append((at, position, velocity))
        except (LogError, CdrError, struct.error) as error:
            raise self.fail('inputs.from_log.path', str(error)) from None
        segments = [s for s in segments if s.at >= 0 and s.value is not None
                    and math.isfinite(s.value)]
        out: dict[str, Any] = {'base_velocity': Profile(tuple(segments), base.initial)
                               if 'base_velocity' in topics else base}
        if 'reference' in topics:
            table = np.array([r for r in rows if r[0] >= 0 and math.isfinite(r[1])]).reshape(-1, 3)
            if not len(table):
                raise self.fail('inputs.from_log.topics', f'{path} has no reference messages')
            out['reference_position'] = Table(table[:, 0], table[:, 1])
            if np.isfinite(table[:, 2]).all():
                out['reference_velocity'] = Table(table[:, 0], table[:, 2])
        return out

    def spec(self, cls: type, value: Any, key: str) -> Any:
        names = tuple(f.name for f in fields(cls))
        value = self.mapping(value, key, names)
        try:
            return cls(**value)
        except (ValueError, TypeError) as error:
            text = str(error)
            name = text.split('`')[1] if text.count('`') >= 2 else ''
            raise self.fail(f'{key}.{name}' if name else key,
                            text.split('` ', 1)[-1].rstrip('.')) from None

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
                            f'got {_show(kind)}')
        spec = ASSESSMENTS[kind]
        optional = dict(spec.optional)
        choices = dict(spec.choices)
        keys = spec.keys
        value = self.mapping(value, key, ('kind', 'name') + keys + tuple(optional))
        if kind in REFERENCE_KINDS and not has_reference:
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
                                    f'{_show(value[name])}')
                options[name] = value[name]
            elif name in choices:
                if value[name] not in choices[name]:
                    raise self.fail(f'{key}.{name}', f'must be one of {choices[name]}, got '
                                    f'{_show(value[name])}')
                options[name] = value[name]
            else:
                low = 0.0 if name in ('tolerance', 'below', 'limit', 'hold', 'bound') \
                    else -math.inf
                options[name] = self.number(value[name], f'{key}.{name}', low)
        label = value.get('name') or kind + ''.join(
            f' {k}={options[k]}' for k in keys if k in ('signal', 't', 'after', 'by'))
        return Assessment(kind, str(label), options)
