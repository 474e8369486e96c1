"""The package's layers, read from every module's imports (ast, nothing is executed).

Each layer imports only the layers before it (and its own package's modules); no modules import
in a circle; nothing before the ROS layer imports rclpy or a ROS message package.
"""
import ast
from pathlib import Path
import subprocess
import sys

from conftest import REPO
import pytest

PACKAGE = 'friction_osc_ros'
ROOT = Path(REPO) / PACKAGE
#: The layers, bottom first; a unit is a subpackage or a top-level module.
LAYERS: tuple[tuple[str, ...], ...] = (
    ('__init__', 'startup', 'yamlfile', 'dynamics'),
    ('analysis', 'realism', 'presets', 'wire'),
    ('realism_batch',),
    ('logs',),
    ('scenario',),
    ('identification', 'plotting'),
    ('campaign',),
    ('ros',),
    ('testing',),
    ('entry', 'figures'),
)
RANK = {unit: rank for rank, units in enumerate(LAYERS) for unit in units}
#: The ROS room: what the layers before it must not import.
ROS_IMPORTS = ('rclpy', 'rcl_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
               'std_srvs', 'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces',
               'ament_index_python')


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob('*.py'))}


def _unit(module: str) -> str:
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else '__init__'


def _imports(module: str, source: str = '') -> list[tuple[str, int]]:
    """(imported module, line) of every import in `module` (or `source`), lazy ones included.

    `from .pkg import name` is the submodule pkg.name where there is one, else pkg.
    """
    path = MODULES.get(module, ROOT / 'x.py')
    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    found = []
    for node in ast.walk(ast.parse(source or path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')
                base = base[:len(base) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ''
            for alias in node.names:
                submodule = f'{target}.{alias.name}'
                found.append((submodule if submodule in MODULES else target, node.lineno))
    return found


def test_every_module_is_in_a_layer():
    assert {_unit(m) for m in MODULES} == set(RANK)


def _violations(module: str, source: str = '') -> list[str]:
    unit, errors = _unit(module), []
    for imported, line in _imports(module, source):
        if imported.split('.')[0] in ROS_IMPORTS and RANK[unit] < RANK['ros']:
            errors.append(f'line {line}: {imported} (ROS) below the ros layer')
        if not imported.startswith(PACKAGE + '.') and imported != PACKAGE:
            continue
        other = _unit(imported)
        if other != unit and other != '__init__' and RANK[other] >= RANK[unit]:
            errors.append(f'line {line}: {imported} (layer {RANK[other]}) from layer '
                          f'{RANK[unit]}')
    return errors


@pytest.mark.parametrize('module', sorted(MODULES))
def test_a_module_imports_only_the_layers_before_its_own(module):
    errors = _violations(module)
    assert not errors, f'{module}: ' + '; '.join(errors)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every import circle a depth-first walk of `graph` meets."""
    state: dict[str, int] = {}
    cycles = []

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for nxt in sorted(graph[module]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt] if nxt in path else [module, nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    return cycles


def test_no_modules_import_in_a_circle():
    graph = {m: {i for i, _ in _imports(m) if i in MODULES and i != m} for m in MODULES}
    cycles = _cycles(graph)
    assert not cycles, ' ; '.join(' -> '.join(c) for c in cycles)


def test_the_layers_before_ros_import_no_rclpy_when_run():
    """The same, executed: importing every module below the ros layer loads no rclpy."""
    below = [m for m in MODULES if RANK[_unit(m)] < RANK['ros']
             and not m.endswith('.cli') and not m.endswith('__main__')]
    code = ('import importlib, sys\n'
            f'for name in {below!r}:\n'
            '    importlib.import_module(name)\n'
            'leaked = sorted(m for m in sys.modules if m.split(".")[0] in '
            f'{ROS_IMPORTS!r})\n'
            'assert not leaked, leaked\n')
    subprocess.run([sys.executable, '-c', code], check=True, timeout=180)


def test_the_checks_can_fail():
    """An upward import, rclpy below the ros layer and a circle are each found."""
    engine = 'friction_osc_ros.dynamics.engine'
    assert _violations(engine, 'from ..ros import sim_node\n')
    assert _violations(engine, 'def f():\n    import rclpy.node\n')
    assert _violations('friction_osc_ros.analysis.maps', 'from ..wire import cdr\n')
    assert not _violations('friction_osc_ros.ros.outputs', 'from ..wire import cdr\n')
    assert _cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == [['a', 'b', 'c', 'a']]
    assert not _cycles({'a': {'b'}, 'b': {'c'}, 'c': set()})


#: The compiled (numba) kernels: one long function each is what numba compiles best.
KERNELS = ('friction_osc_ros.dynamics.kernel', 'friction_osc_ros.dynamics.lugre_kernel')
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 500, 80


def test_no_module_over_500_lines_and_no_function_over_80():
    too_long = []
    for module, path in MODULES.items():
        if module in KERNELS:
            continue
        source = path.read_text()
        if len(source.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f'{module}: {len(source.splitlines())} lines')
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    too_long.append(f'{module}.{node.name}: {length} lines')
    assert not too_long, too_long
