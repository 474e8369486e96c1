"""Sphinx extension: the ROS interface tables generated from the package's own tables.

At `builder-inited` it writes docs/_generated/topics.md (from `wire.topics.TOPICS`) and
docs/_generated/parameters.md (from `ros.parameters.SPECS`), which docs/ros_interface.md
includes, and docs/_generated/scenario_reference.md (from the scenario parser's tables,
`scenario.schema`), which docs/testing.md includes: the docs cannot drift from the code.
"""
import os
from typing import Any

from friction_osc_ros.ros.parameters import SPECS
from friction_osc_ros.wire.topics import Direction, TOPICS, When

_WHEN = {When.ALWAYS: 'always', When.LOCKSTEP: '`time_mode: lockstep`',
         When.ACTUATOR: 'with `realism` or a `scenario`', When.BRISTLES: '`friction_law: lugre`',
         When.REFERENCE: 'a `scenario` with a reference', When.REALTIME: '`time_mode: realtime`'}


def _cell(text: str) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def topics_table() -> str:
    """The topic table as a Markdown table."""
    rows = ['| topic | direction | type | unit | published / meaning | exists | recorded |',
            '|---|---|---|---|---|---|---|']
    for t in TOPICS:
        direction = 'pub' if t.direction is Direction.OUT else 'sub'
        qos = ' (QoS depth 1)' if t.qos == 'clock' else ''
        rows.append(f'| `{t.name}` | {direction} | {t.type} | {_cell(t.unit) or "–"} | '
                    f'{_cell(t.published)}{qos} | {_WHEN[t.when]} | '
                    f'{"yes" if t.recorded else "no"} |')
    return '\n'.join(rows) + '\n'


def parameters_table() -> str:
    """The declared parameters as a Markdown table."""
    rows = ['| parameter | default | unit | range or choices | read-only | meaning |',
            '|---|---|---|---|---|---|']
    for s in SPECS:
        if s.choices:
            bounds = ', '.join(f'`{c}`' for c in s.choices)
        elif s.low is not None:
            bounds = f'[{s.low:g}, {s.high:g}]'
        else:
            bounds = '–'
        default = f'`{s.default!r}`' if not isinstance(s.default, str) else f"`'{s.default}'`"
        rows.append(f'| `{s.name}` | {default} | {_cell(s.unit) or "–"} | {bounds} | '
                    f'{"yes" if s.read_only else ""} | {_cell(s.description)} |')
    return '\n'.join(rows) + '\n'


def _write(app: Any) -> None:
    folder = os.path.join(app.srcdir, '_generated')
    os.makedirs(folder, exist_ok=True)
    from friction_osc_ros.scenario.schema import reference_markdown
    for name, text in (('topics.md', topics_table()), ('parameters.md', parameters_table()),
                       ('scenario_reference.md', reference_markdown())):
        path = os.path.join(folder, name)
        old = open(path).read() if os.path.exists(path) else None
        if old != text:  # unchanged files keep their time: no needless rebuild
            with open(path, 'w') as f:
                f.write(text)


def setup(app: Any) -> dict:
    """Register the generator."""
    app.connect('builder-inited', _write)
    return {'parallel_read_safe': True}
