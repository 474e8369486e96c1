"""The scenario file's schema from the parser's own tables: JSON Schema and docs reference.

`config/scenario.schema.json` (installed under share/friction_osc_ros/config/) is what
`json_schema()` returns (a test holds the two equal); `python -m friction_osc_ros.scenario.schema`
prints it. The docs' scenario reference is `reference_markdown()`.
"""
from dataclasses import fields
import json
import math
from typing import Any

from ..dynamics import EngineMethod
from ..dynamics.params import FIELD_NAMES, FRICTION_LAWS, UNITS
from ..realism import ActuatorSpec, NoiseSpec, SensorSpec
from .kinds import ASSESSMENTS, NON_NEGATIVE_KEYS
from .spec import MAX_DEPTH, PLANT_EXTRAS, PRESETS, SIGNALS, TIMINGS

NUMBER = {'type': 'number'}
#: Every key of a scenario outside the assessments: (dotted key, type, unit, default, meaning).
KEYS: tuple[tuple[str, str, str, str, str], ...] = (
    ('name', 'text', '', 'the file name', "the test's name (JUnit suite, reports)"),
    ('description', 'text', '', "''", 'free text'),
    ('plant.preset', 'one of ' + ', '.join(sorted(PRESETS)), '', 'moving_base_coulomb',
     'the parameter set the plant starts from'),
    ('plant.params.<field>', 'number (friction_law: a law, engine: switch or event)',
     "SI (the field's)", "the preset's", 'any OscillatorParams field, initial_position [m], '
     'initial_velocity [m/s] or engine'),
    ('duration', 'number in (0, 1e6]', 's', 'required', 'simulated time of the run'),
    ('step_size', 'number in [1e-6, 1]', 's', '0.001', "the plant's step (it must resolve "
     'the fastest oscillation: two steps a period)'),
    ('controller.period', 'a multiple of step_size', 's', 'step_size',
     'the controller samples and answers once per period'),
    ('controller.command_wait_timeout', 'number in (0, 60]', 's (wall time)', "sim_node's",
     "how long a ROS run's plant waits for each answer"),
    ('controller.timing', 'lockstep or realtime', '', 'lockstep', "lockstep: a ROS run's "
     'plant waits for each answer; realtime: it steps on the wall clock (1 / step_size) and '
     'holds the latest answer, its steps timed (`deadline_misses`)'),
    ('controller.answer_timeout', 'number > 0', 's (simulated)', '10 controller periods',
     'realtime: a run whose command in effect grows older than this (the controller never '
     'answered, or stopped) ends as 3'),
    ('inputs.base_velocity', 'profile', 'm/s', 'plant.params.base_velocity',
     'the belt speed v0 over time'),
    ('inputs.disturbance_force', 'profile', 'N', '0', 'a force on the mass beside the '
     "actuator's"),
    ('inputs.reference_position', 'profile, or {file: CSV of t, position[, velocity]}', 'm',
     'none', "the controller's position reference (signal `reference`); a CSV (UTF-8, a "
     'byte-order mark allowed, an optional header of names, # comments) is interpolated '
     'linearly between its rows and held before the first and after the last'),
    ('inputs.reference_velocity', 'profile, or {file: CSV}', 'm/s',
     "the CSV's velocity column, or none", 'the velocity reference'),
    ('inputs.parameters', 'list of {at, set: {field: value}}', 's; SI', 'none',
     'physics changes at times'),
    ('inputs.from_log', '{path, topics: [base_velocity, reference]}', '', 'none',
     'the belt speed and/or the reference recorded in a log (a reference replayed)'),
    ('sensors.position, sensors.velocity', '{noise: {type, ...}, delay, dropout}',
     'm, m/s; s; 1', 'exact', "Gazebo's <noise>, a transport delay and a dropout "
     'probability'),
    ('actuator.force', '{min, max, rate_limit, time_constant, delay, deadband}',
     'N, N/s, s', 'ideal', 'the actuator model between command and force'),
    ('seed', 'integer >= 0', '', '0', 'seeds every random stream'),
    ('assessments', 'non-empty list of {kind, name, ...}', '', 'required', 'the verdicts'),
)


def _strict(properties: dict[str, Any], required: tuple[str, ...] = ()) -> dict[str, Any]:
    out: dict[str, Any] = {'type': 'object', 'properties': properties,
                           'additionalProperties': False}
    if required:
        out['required'] = list(required)
    return out


def _numbers_of(cls: type, **special: Any) -> dict[str, Any]:
    return {f.name: special.get(f.name, NUMBER) for f in fields(cls)}


def _profile() -> dict[str, Any]:
    number = NUMBER
    segment = _strict({'at': {'type': 'number', 'minimum': 0}, 'value': number, 'step': number,
                       'ramp_to': number, 'over': {'type': 'number', 'minimum': 0},
                       'sine': _strict({'offset': number, 'amplitude': number,
                                        'frequency': {'type': 'number', 'minimum': 0}})},
                      ('at',))
    segment['oneOf'] = [{'required': [key]} for key in ('value', 'step', 'ramp_to', 'sine')]
    return {'type': 'array', 'items': segment}


def _reference() -> dict[str, Any]:
    return {'oneOf': [_profile(), _strict({'file': {'type': 'string'}}, ('file',))]}


def _assessment(kind: str) -> dict[str, Any]:
    spec = ASSESSMENTS[kind]
    choices = dict(spec.choices)
    properties: dict[str, Any] = {'kind': {'const': kind}, 'name': {'type': 'string'}}
    for key in spec.keys + tuple(k for k, _ in spec.optional):
        if key == 'signal':
            properties[key] = {'enum': list(SIGNALS)}
        elif key in choices:
            properties[key] = {'enum': list(choices[key])}
        elif key in NON_NEGATIVE_KEYS:
            properties[key] = {'type': 'number', 'minimum': 0}
            if key in spec.percent_keys:  # or a percentage of the step, '2 %'
                properties[key] = {'oneOf': [properties[key], {
                    'type': 'string', 'pattern': r'^\s*[0-9]*\.?[0-9]+\s*%\s*$'}]}
        else:
            properties[key] = NUMBER
    out = _strict(properties, ('kind',) + spec.keys)
    out['description'] = f'{spec.value}; {spec.passes}'
    return out


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a scenario file."""
    params: dict[str, Any] = {name: NUMBER for name in FIELD_NAMES}
    params['friction_law'] = {'enum': list(FRICTION_LAWS)}
    params.update({name: NUMBER for name in PLANT_EXTRAS})
    params['engine'] = {'enum': [str(m) for m in EngineMethod]}
    noise = _strict(_numbers_of(NoiseSpec, type={
        'enum': ['none', 'gaussian', 'gaussian_quantized']}), ('type',))
    sensor = _strict(dict(_numbers_of(SensorSpec), noise=noise))
    return {
        '$schema': 'https://json-schema.org/draft/2020-12/schema',
        'title': 'friction_osc_ros controller-test scenario',
        'description': f'One YAML file = one test. Nesting is limited to {MAX_DEPTH} levels '
                       "and YAML aliases are refused. Generated from the parser's tables "
                       '(friction_osc_ros/scenario/schema.py).',
        **_strict({
            'name': {'type': ['string', 'number']},
            'description': {'type': ['string', 'number']},
            'plant': _strict({'preset': {'enum': sorted(PRESETS)},
                              'params': _strict(params)}),
            'duration': {'type': 'number', 'exclusiveMinimum': 0, 'maximum': 1e6},
            'step_size': {'type': 'number', 'minimum': 1e-6, 'maximum': 1},
            'controller': _strict({'period': {'type': 'number', 'exclusiveMinimum': 0},
                                   'command_wait_timeout': {'type': 'number',
                                                            'exclusiveMinimum': 0,
                                                            'maximum': 60},
                                   'timing': {'enum': list(TIMINGS)},
                                   'answer_timeout': {'type': 'number',
                                                      'exclusiveMinimum': 0}}),
            'inputs': _strict({
                'base_velocity': _profile(), 'disturbance_force': _profile(),
                'reference_position': _reference(), 'reference_velocity': _reference(),
                'parameters': {'type': 'array', 'items': _strict(
                    {'at': {'type': 'number', 'minimum': 0},
                     'set': _strict({name: params[name] for name in FIELD_NAMES})},
                    ('at', 'set'))},
                'from_log': _strict({'path': {'type': 'string'},
                                     'topics': {'type': 'array', 'items': {
                                         'enum': ['base_velocity', 'reference']}}},
                                    ('path',))}),
            'sensors': _strict({'position': sensor, 'velocity': sensor}),
            'actuator': _strict({'force': _strict(_numbers_of(ActuatorSpec))}),
            'seed': {'type': 'integer', 'minimum': 0},
            'assessments': {'type': 'array', 'minItems': 1,
                            'items': {'oneOf': [_assessment(k) for k in ASSESSMENTS]}},
        }, ('plant', 'duration', 'assessments')),
    }


def reference_markdown() -> str:
    """The scenario reference of the docs: every key, then every assessment kind."""
    rows = ['| key | type | unit | default | meaning |', '|---|---|---|---|---|']
    rows += [f'| `{key}` | {kind} | {unit or "–"} | {default} | {meaning} |'
             for key, kind, unit, default, meaning in KEYS]
    rows += ['', 'A profile is a list of segments, each `{at: s, ...}` with exactly one of '
             '`value` (or `step`: held from `at`), `ramp_to` with `over` [s] (linear from the '
             'value at `at`), `sine: {offset, amplitude, frequency [Hz]}`; segments apply '
             'exactly at their `at` (a step is split there).', '',
             f'Signals an assessment may name: {", ".join(f"`{s}`" for s in SIGNALS)}. '
             'Physics fields and their units: ' + ', '.join(
                 f'`{n}` [{UNITS[n]}]' if UNITS[n] else f'`{n}`' for n in FIELD_NAMES) + '.',
             '', '| assessment | keys (optional = default) | value | passes |',
             '|---|---|---|---|']
    for kind, spec in ASSESSMENTS.items():
        optional = [f'`{k}` = {"inf" if isinstance(v, float) and math.isinf(v) else v}'
                    for k, v in spec.optional]
        keys = ', '.join([f'`{k}`' for k in spec.keys] + optional)
        choices = ''.join(f' (`{k}`: {", ".join(v)})' for k, v in spec.choices)
        rows.append(f'| `{kind}` | {keys}{choices} | {spec.value} | {spec.passes} |')
    return '\n'.join(rows) + '\n'


if __name__ == '__main__':
    print(json.dumps(json_schema(), indent=1))
