"""A scenario's inputs over simulated time: profiles of segments, CSV tables, recorded logs.

`InputsParser` reads them from a scenario file (the scenario's parser builds on it).
"""
from dataclasses import dataclass
import io
import math
import os
import re
import struct
from typing import Any, Optional, Union

import numpy as np

from ..wire.cdr import CdrError, float64_value, parse_joint_state
from ..yamlfile import KeyedParser, MAX_FILE_SIZE, regular_file, show
from .metrics import Move, Step

#: The largest CSV trajectory read [bytes].
MAX_TABLE_SIZE = 64 * MAX_FILE_SIZE
#: A CSV header: names (a letter or _ first), separated by commas.
_HEADER = re.compile(r'^\s*[A-Za-z_][\w\[\]/ .()-]*(\s*,\s*[A-Za-z_][\w\[\]/ .()-]*)*\s*$')


@dataclass(frozen=True)
class Segment:
    """One piece of an input profile from `at` [s]: a value, a ramp or a sine."""

    at: float
    value: Optional[float] = None
    ramp_to: Optional[float] = None
    over: float = 0.0
    sine: Optional[tuple[float, float, float]] = None  # offset, amplitude, frequency [Hz]

    def evaluate(self, start: float, t: float) -> float:
        """The value at time `t`, starting from `start` (the profile's value at `at`)."""
        if self.value is not None:
            return self.value
        if self.ramp_to is not None:
            fraction = 1.0 if self.over <= 0 else min((t - self.at) / self.over, 1.0)
            return start + (self.ramp_to - start) * fraction
        assert self.sine is not None
        offset, amplitude, frequency = self.sine
        return offset + amplitude * math.sin(2 * math.pi * frequency * (t - self.at))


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
            value = segment.evaluate(value, min(t, nxt))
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
        ends = [at for at, _, _ in jumps[1:]] + [end] if jumps else []
        return [Step(at, r0, r1, until) for (at, r0, r1), until in zip(jumps, ends, strict=True)]

    def moves(self, end: float) -> list[Move]:
        """The ramps of the profile that change its value, cut at the next segment.

        Each is judged until the next segment or `end` [s].
        """
        out = []
        starts = [s.at for s in self.segments[1:]] + [end]
        for segment, following in zip(self.segments, starts, strict=True):
            if segment.ramp_to is None or segment.over <= 0:
                continue
            stop = min(segment.at + segment.over, following)
            r0, r1 = self.value_at(segment.at), self.value_at(stop)
            if stop > segment.at and r0 != r1:
                out.append(Move(segment.at, stop, r0, r1, max(following, stop)))
        return out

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

    def steps(self, end: float) -> list[Step]:
        """None: a table has no steps."""
        return []

    def moves(self, end: float) -> list[Move]:
        """The runs of rows whose values change, each judged until the next run or `end`."""
        changing = np.diff(self.values) != 0
        edges = np.diff(np.concatenate(([0], changing.astype(np.int8), [0])))
        firsts, lasts = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        until = [float(self.times[i]) for i in firsts[1:]] + [end]
        return [Move(float(self.times[a]), float(self.times[b]), float(self.values[a]),
                     float(self.values[b]), max(u, float(self.times[b])))
                for a, b, u in zip(firsts, lasts, until, strict=True)]


#: An input over simulated time: a profile of segments or a table.
Input = Union[Profile, Table]


def read_csv_rows(path: str) -> np.ndarray:
    """The numbers of a CSV file as rows (ValueError: one line saying what is wrong).

    A UTF-8 byte-order mark is dropped; the first line is a header only if it is names
    (`t, position, velocity`); '#' starts a comment.
    """
    with open(path, encoding='utf-8-sig') as f:
        text = f.read(MAX_TABLE_SIZE + 1)
    if len(text) > MAX_TABLE_SIZE:
        raise ValueError(f'larger than {MAX_TABLE_SIZE >> 20} MiB')
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines)
                  if line.split('#', 1)[0].strip()), None)
    if first is None:
        raise ValueError('has no rows')
    head = lines[first].split('#', 1)[0]
    try:
        [float(cell) for cell in head.split(',')]
        skip = first
    except ValueError:
        if not _HEADER.match(head):
            raise ValueError(f'line {first + 1} is neither numbers nor a header of names: '
                             f'{show(head.strip())}') from None
        skip = first + 1
    try:
        return np.loadtxt(io.StringIO('\n'.join(lines[skip:])), delimiter=',', ndmin=2,
                          comments='#')
    except ValueError as error:
        raise ValueError(str(error).splitlines()[0].replace('the line', 'a line')) from None


class InputsParser(KeyedParser):
    """The input keys of a scenario file: profiles, CSV trajectories, a recorded log."""

    def profile(self, value: Any, key: str, initial: float) -> Profile:
        """A list of segments `{at, value|step|ramp_to(+over)|sine}`."""
        if not isinstance(value, list):
            raise self.fail(key, f'must be a list of segments, got {show(value)}')
        segments: list[Segment] = []
        for i, item in enumerate(value):
            segment = self.segment(item, f'{key}[{i}]')
            if segments and segment.at < segments[-1].at:
                raise self.fail(f'{key}[{i}].at', 'must not come before the previous segment')
            segments.append(segment)
        return Profile(tuple(segments), initial)

    def segment(self, item: Any, k: str) -> Segment:
        """One segment of a profile."""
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
            return Segment(at, value=self.number(item[kinds[0]], f'{k}.{kinds[0]}'))
        if kinds[0] == 'ramp_to':
            return Segment(at, ramp_to=self.number(item['ramp_to'], f'{k}.ramp_to'),
                           over=self.number(item.get('over', 0.0), f'{k}.over', 0.0))
        sine = self.mapping(item['sine'], f'{k}.sine', ('offset', 'amplitude', 'frequency'))
        return Segment(at, sine=(
            self.number(sine.get('offset', 0.0), f'{k}.sine.offset'),
            self.number(sine.get('amplitude', 0.0), f'{k}.sine.amplitude'),
            self.number(sine.get('frequency', 0.0), f'{k}.sine.frequency', 0.0)))

    def trajectory(self, value: Any, key: str) -> tuple[Table, Optional[Table]]:
        """A CSV trajectory `{file: traj.csv}`: rows t [s], position [m][, velocity [m/s]]."""
        value = self.mapping(value, key, ('file',))
        if not isinstance(value.get('file'), str):
            raise self.fail(f'{key}.file', 'is required: a CSV file of t, position[, velocity]')
        path = os.path.join(self.base, value['file'])
        try:
            regular_file(path, path, self.error)
            rows = read_csv_rows(path)
        except self.error as error:
            raise self.fail(f'{key}.file', error.reason) from None
        except (ValueError, OSError, UnicodeDecodeError) as error:
            raise self.fail(f'{key}.file', f'{path}: {error}') from None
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
        """`inputs.from_log`: the belt speed and/or the reference recorded in an MCAP log."""
        from ..logs import iter_messages, LogError, read_metadata
        value = self.mapping(value, 'inputs.from_log', ('path', 'topics'))
        if 'path' not in value:
            raise self.fail('inputs.from_log.path', 'is required')
        if not isinstance(value['path'], str):
            raise self.fail('inputs.from_log.path', f'must be a path, got {show(value["path"])}')
        path = os.path.join(self.base, value['path'])
        try:
            regular_file(path, path, self.error)
        except self.error as error:
            raise self.fail('inputs.from_log.path', error.reason) from None
        topics = value.get('topics', ['base_velocity'])
        if not isinstance(topics, list) or not set(topics) <= {'base_velocity', 'reference'}:
            raise self.fail('inputs.from_log.topics', "must be a list of 'base_velocity' (the "
                            "recorded belt speed) and 'reference' (a recorded reference), got "
                            f'{show(topics)}')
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
