"""A recorded rig as arrays: the state of one joint and the inputs, from any rosbag2 MCAP.

The state is a ``sensor_msgs/JointState`` (the joint picked by name among several); each input
is a ``std_msgs/Float64``, the effort of the picked joint in a JointState, or a field path of
another numeric message given as ``TOPIC:FIELD`` (``/cmd:wrench.force.x``, ``/cmd:data[0]``).
Messages are decoded with mcap-ros2-support from the schemas the bag carries (no ROS needed).
"""
from dataclasses import dataclass, field
import math
import re
from typing import Any, Optional

from mcap.reader import make_reader
from mcap.records import Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np

from ..logs import iter_messages, LogError, params_from_metadata, read_metadata
from ..wire.topics import BASE_VELOCITY, BELT_SPEED, FORCE_COMMAND, JOINT_STATES
from ..wire.topics import role as topic_role

_FIELD = re.compile(r'^([A-Za-z_]\w*)(?:\[(\d+)\])?$')
#: The belt-speed input taken when none is named (the plant's command topic); a log that
#: carries the belt speed in effect (`base_velocity/state`) gives that instead.
DEFAULT_BASE_VELOCITY_TOPIC = BASE_VELOCITY.resolved()
DEFAULT_STATE_TOPIC = JOINT_STATES.resolved()
DEFAULT_COMMAND_TOPIC = FORCE_COMMAND.resolved()
#: Larger positions [m] or speeds [m/s] than this are no rig's (a unit or a decoding error).
MAX_STATE = 1e6


class IdentificationError(Exception):
    """Data that cannot be identified from (one-line message)."""


@dataclass
class Series:
    """A piecewise-constant input: value[j] holds from time[j] [s] on (before time[0]: 0)."""

    time: np.ndarray
    value: np.ndarray

    def at(self, t: np.ndarray) -> np.ndarray:
        """The held value at times `t` (0 before the first message)."""
        return self.delayed(t, 0.0)

    def delayed(self, t: np.ndarray, delay: float) -> np.ndarray:
        """The value reaching the plant at `t` through a delay: the input at t - delay.

        Compared with the shifted stamps time + delay, so that a span starting exactly at a
        shifted stamp (a rollout's breakpoint) takes the new value whatever the rounding.
        """
        index = np.searchsorted(self.time + delay, t, side='right') - 1
        return np.where(index >= 0, self.value[np.maximum(index, 0)], 0.0)

    @property
    def varies(self) -> bool:
        """True if the input takes more than one value."""
        return len(self.value) > 1 and bool(np.ptp(self.value) > 0)


@dataclass
class Recording:
    """One joint's recorded motion and inputs, times [s] from the first state."""

    t: np.ndarray
    x: np.ndarray
    v: Optional[np.ndarray]  # None when the JointState carries no velocity
    force: Series
    base_velocity: Optional[Series]  # None: the belt speed is a parameter (constant)
    joint: str
    topics: dict[str, str]
    metadata: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def period(self) -> float:
        """Median sampling period of the state [s]."""
        return float(np.median(np.diff(self.t)))

    @property
    def uniform(self) -> bool:
        """True if the states lie on the grid k * period from t = 0 (within 1e-6 period)."""
        grid = np.arange(len(self.t)) * self.period + self.t[0]
        return bool(self.t[0] == 0.0 and np.max(np.abs(self.t - grid)) < 1e-6 * self.period)


def _schemas(path: str) -> dict[int, Schema]:
    try:
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        if summary is not None:
            return dict(summary.schemas)
    except Exception:  # no usable summary: the schemas from a scan
        pass
    found: dict[int, Schema] = {}
    try:
        with open(path, 'rb') as f:
            for record in StreamReader(f, validate_crcs=False).records:
                if isinstance(record, Schema):
                    found[record.id] = record
    except Exception:  # damaged: what was read
        pass
    return found


def _split(spec: str) -> tuple[str, list[tuple[str, Optional[int]]]]:
    """'TOPIC[:a.b[0]]' -> (topic, [(a, None), (b, 0)])."""
    topic, _, path = spec.partition(':')
    steps = []
    for part in path.split('.') if path else []:
        match = _FIELD.match(part)
        if match is None:
            raise IdentificationError(f'{spec!r}: {part!r} is not a field name or name[index]')
        steps.append((match.group(1), None if match.group(2) is None else int(match.group(2))))
    return topic, steps


def _stamp(msg: Any, log_time: int) -> int:
    header = getattr(msg, 'header', None)
    if header is not None:
        ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
        if ns > 0:
            return ns
    return log_time


def _decoded(path: str, topics: dict[str, str], warnings: list[str]):
    """Yield (topic, schema name, stamp [ns], message) of `topics` (name -> role)."""
    schemas = _schemas(path)
    by_name = {s.name: s for s in schemas.values()}
    factory = DecoderFactory()
    decoders: dict[str, Any] = {}
    for topic, schema_name, log_time, data in iter_messages(path, list(topics), warnings,
                                                            log_time_order=True):
        decoder = decoders.get(schema_name)
        if decoder is None:
            schema = by_name.get(schema_name)
            decoder = None if schema is None else factory.decoder_for('cdr', schema)
            if decoder is None:
                raise IdentificationError(f'{path}: {topic} has no message definition '
                                          f'({schema_name or "no schema"}) to decode it')
            decoders[schema_name] = decoder
        try:
            msg = decoder(data)
        except Exception:  # a damaged message
            warnings.append(f'{topic}: a message could not be decoded (skipped)')
            continue
        yield topic, schema_name, _stamp(msg, log_time), msg


def _value(msg: Any, schema: str, steps: list, joint: Optional[str], spec: str) -> float:
    if not steps:
        if schema == 'std_msgs/msg/Float64':
            return float(msg.data)
        if schema == 'geometry_msgs/msg/TwistStamped':  # base_velocity/state: the belt speed
            return float(msg.twist.linear.x)
        if schema == 'sensor_msgs/msg/JointState':
            return _joint_field(msg, joint, 'effort')
        raise IdentificationError(f'{spec}: a {schema} is not a number; give a field path '
                                  f'({spec}:FIELD, e.g. {spec}:data)')
    value = msg
    for name, index in steps:
        if not hasattr(value, name):
            raise IdentificationError(f'{spec}: a {schema} has no field {name!r}')
        value = getattr(value, name)
        if index is not None:
            if index >= len(value):
                raise IdentificationError(f'{spec}: {name} has {len(value)} entries, no [{index}]')
            value = value[index]
    try:
        return float(value)
    except (TypeError, ValueError):
        raise IdentificationError(f'{spec}: the field is a {type(value).__name__}, '
                                  'not a number') from None


def _joint_field(msg: Any, joint: Optional[str], name: str) -> float:
    """Field `name` of `joint` in a JointState (nan where it has no such entry)."""
    values = getattr(msg, name)
    index = list(msg.name).index(joint) if joint in msg.name else None
    if index is None or index >= len(values):
        return math.nan
    return float(values[index])


def read_recording(path: str, joint: Optional[str] = None,
                   state_topic: str = DEFAULT_STATE_TOPIC,
                   command_topic: Optional[str] = DEFAULT_COMMAND_TOPIC,
                   base_velocity_topic: Optional[str] = DEFAULT_BASE_VELOCITY_TOPIC,
                   start: Optional[float] = None, end: Optional[float] = None) -> Recording:
    """Read one joint's states and the inputs of a bag.

    Parameters
    ----------
    path : str
        A rosbag2 MCAP (any producer).
    joint : str, optional
        The joint to take; None: the bag's only joint (several: an error naming them).
    state_topic : str
        The ``sensor_msgs/JointState`` topic.
    command_topic, base_velocity_topic : str or None
        Input specs (``TOPIC`` or ``TOPIC:FIELD``): force [N] and belt speed [m/s]; None, or a
        topic absent from the bag: no such input (force 0; belt speed a parameter).
    start, end : float, optional
        Window [s] from the first state.

    Raises
    ------
    IdentificationError
        A missing topic or joint, or unusable data (one line).
    """
    try:
        from ..logs import channels
        available = channels(path, [])
    except LogError as error:
        raise IdentificationError(str(error)) from None
    if state_topic not in available:
        raise IdentificationError(f'{path}: no topic {state_topic} (topics: '
                                  f'{", ".join(sorted(available)) or "none"})')
    if available[state_topic].schema != 'sensor_msgs/msg/JointState':
        raise IdentificationError(f'{path}: {state_topic} is a {available[state_topic].schema}, '
                                  'not a sensor_msgs/msg/JointState')
    warnings: list[str] = []
    inputs = _inputs(available, command_topic, base_velocity_topic, warnings)
    joint, states, series = _messages(path, state_topic, joint, inputs, warnings)
    state = _checked_states(path, joint, states)
    origin = state[0, 0]
    t = (state[:, 0] - origin) * 1e-9
    keep = np.isfinite(state[:, 1])
    if start is not None:
        keep &= t >= start
    if end is not None:
        keep &= t <= end
    if keep.sum() < 20:
        raise IdentificationError(f'{path}: {int(keep.sum())} usable states of joint {joint!r} '
                                  'in the window: too few to identify from')
    velocity = state[keep, 2]
    if np.ptp(state[keep, 1]) == 0 and not (np.isfinite(velocity).all() and np.ptp(velocity)):
        raise IdentificationError(f'{path}: joint {joint!r} does not move in the window: '
                                  'nothing to identify from')
    v = velocity if np.isfinite(velocity).all() else None
    if v is None:
        warnings.append(f'{state_topic}: no velocity for {joint!r}: fitting positions only')

    def held(role: str) -> Optional[Series]:
        rows = [(ns, value) for ns, value in series.get(role, []) if math.isfinite(value)]
        if role not in inputs:
            return None
        if len(rows) < len(series[role]):
            warnings.append(f'{inputs[role][2]}: {len(series[role]) - len(rows)} non-finite '
                            'values skipped')
        if not rows:
            raise IdentificationError(f'{path}: no usable {role} values on {inputs[role][2]}')
        data = np.array(sorted(rows), dtype=float)
        return Series(time=(data[:, 0] - origin) * 1e-9, value=data[:, 1])

    force = held('force') or Series(np.zeros(1), np.zeros(1))
    return Recording(t=t[keep], x=state[keep, 1], v=v, force=force,
                     base_velocity=held('base_velocity'), joint=str(joint),
                     topics={'state': state_topic,
                             **{role: spec for role, (_, _, spec) in inputs.items()}},
                     metadata=read_metadata(path), warnings=warnings)


Inputs = dict[str, tuple[str, list, str]]


def _inputs(available: dict[str, Any], command_topic: Optional[str],
            base_velocity_topic: Optional[str], warnings: list[str]) -> Inputs:
    """The input topics found in the bag: {role: (topic, field steps, spec)}."""
    inputs: Inputs = {}
    belt = [name for name in available if topic_role(name) is BELT_SPEED]
    if base_velocity_topic == DEFAULT_BASE_VELOCITY_TOPIC and belt:
        # Our own logs carry the belt speed in effect every step (the commands on
        # /base_velocity may be absent, or rejected ones)
        base_velocity_topic = belt[0]
    for kind, spec in (('force', command_topic), ('base_velocity', base_velocity_topic)):
        if spec is None:
            continue
        topic, steps = _split(spec)
        if topic not in available:
            warnings.append(f'no {topic} in the bag: {kind} input taken as '
                            + ('0' if kind == 'force' else 'the constant base_velocity '
                               'parameter'))
            continue
        inputs[kind] = (topic, steps, spec)
    return inputs


def _messages(path: str, state_topic: str, joint: Optional[str], inputs: Inputs,
              warnings: list[str]) -> tuple[str, list, dict[str, list[tuple[int, float]]]]:
    """(joint, its (stamp, position, velocity) states, each input's (stamp, value) series).

    A state message that names a joint twice is refused; states without the joint are
    dropped and counted in `warnings`.
    """
    roles = {state_topic: 'state', **{topic: kind for kind, (topic, _, _) in inputs.items()}}
    states: list[tuple[int, float, float]] = []
    series: dict[str, list[tuple[int, float]]] = {role: [] for role in inputs}
    names_seen: set[str] = set()
    without = 0
    try:
        for topic, schema, stamp, msg in _decoded(path, roles, warnings):
            if topic == state_topic:
                names_seen.update(msg.name)
                if joint is None:
                    if len(msg.name) != 1:
                        raise IdentificationError(
                            f'{path}: {state_topic} holds {len(msg.name)} joints '
                            f'({", ".join(msg.name)}): pick one with --joint')
                    joint = msg.name[0]
                if joint not in msg.name:
                    without += 1
                    continue
                if list(msg.name).count(joint) > 1:
                    raise IdentificationError(
                        f'{path}: a {state_topic} message names joint {joint!r} '
                        f'{list(msg.name).count(joint)} times: which one is meant is unknown')
                states.append((stamp, _joint_field(msg, joint, 'position'),
                               _joint_field(msg, joint, 'velocity')))
            for role, (input_topic, steps, spec) in inputs.items():
                if topic == input_topic:
                    series[role].append((stamp, _value(msg, schema, steps, joint, spec)))
    except LogError as error:
        raise IdentificationError(str(error)) from None
    if not states:
        seen = ', '.join(sorted(names_seen)) or 'none'
        raise IdentificationError(f'{path}: no joint {joint!r} in {state_topic} '
                                  f'(joints: {seen})')
    if without:
        warnings.append(f'{state_topic}: {without} of {without + len(states)} messages do not '
                        f'hold joint {joint!r}: those states are missing from the fit')
    assert joint is not None
    return joint, states, series


def _checked_states(path: str, joint: str, states: list) -> np.ndarray:
    """The states as rows (stamp [ns], x, v) in stamp order, refused when they cannot be."""
    state = np.array(states, dtype=float)
    state = state[np.argsort(state[:, 0], kind='stable')]
    repeated = np.flatnonzero(np.diff(state[:, 0]) == 0)
    if len(repeated):
        raise IdentificationError(
            f'{path}: {len(repeated)} state(s) of joint {joint!r} repeat a stamp (first at '
            f'{(state[repeated[0], 0] - state[0, 0]) * 1e-9:.6g} s): one state per stamp')
    finite = state[np.isfinite(state[:, 1])]
    if len(finite) and (np.abs(finite[:, 1:]) > MAX_STATE).any():
        raise IdentificationError(f'{path}: states of joint {joint!r} beyond {MAX_STATE:g} '
                                  '(m, m/s): no rig moves so; a unit or a decoding error')
    return state


def recorded_params(recording: Recording):
    """The OscillatorParams in the bag's friction_osc_ros metadata (our logs), or None."""
    return params_from_metadata(recording.metadata)
