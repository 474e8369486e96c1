"""Sphinx extension: the reference tables generated from the package's own tables.

docs/_generated/topics.md (from `wire.topics.TOPICS`) and parameters.md (from
`ros.parameters.SPECS`), which docs/ros_interface.md includes, and scenario_reference.md (from
the scenario parser's tables, `scenario.schema`), which docs/testing.md includes. They are
committed, so that a reader browsing the repository has them; `pages()` is what they must be
(tests/test_package.py holds the committed files to it), and the build writes them anew.

    python docs/_ext/interface_tables.py   # rewrite the committed pages
"""
import os
from typing import Any

from friction_osc_ros.ros.parameters import SPECS
from friction_osc_ros.wire.topics import Direction, TOPICS, When

_WHEN = {When.ALWAYS: 'always', When.LOCKSTEP: '`time_mode: lockstep`',
         When.ACTUATOR: 'with `realism` or a `scenario`', When.BRISTLES: '`friction_law: lugre`',
         When.REFERENCE: 'a `scenario` with a reference', When.REALTIME: '`time_mode: realtime`',
         When.ANSWERED: 'a `scenario` with `controller.timing: realtime`'}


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


def pages() -> dict[str, str]:
    """The generated pages by file name (under docs/_generated/)."""
    from friction_osc_ros.scenario.schema import reference_markdown
    return {'topics.md': topics_table(), 'parameters.md': parameters_table(),
            'scenario_reference.md': reference_markdown()}


def write(folder: str) -> None:
    """Write the pages into `folder` (a page unchanged keeps its time: no needless rebuild)."""
    os.makedirs(folder, exist_ok=True)
    for name, text in pages().items():
        path = os.path.join(folder, name)
        old = open(path).read() if os.path.exists(path) else None
        if old != text:  # unchanged files keep their time: no needless rebuild
            with open(path, 'w') as f:
                f.write(text)


def setup(app: Any) -> dict:
    """Register the generator."""
    app.connect('builder-inited', lambda app: write(os.path.join(app.srcdir, '_generated')))
    return {'parallel_read_safe': True}


if __name__ == '__main__':
    write(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                       '_generated'))
