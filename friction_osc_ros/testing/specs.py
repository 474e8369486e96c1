"""Controller specs: `python:MODULE:NAME` or `python:MODULE:FACTORY(ARGS)` made callables.

ARGS are Python literals; MODULE an importable module or the path of a .py file. Used by
friction_osc_test, friction_osc_campaign and the campaign's workers (built there per run).
"""
import ast
import importlib
import importlib.util
import os
import re
from typing import Any

#: python:MODULE:NAME, python:MODULE:FACTORY(ARGS) or python:path/to/file.py:FACTORY(ARGS).
_PYTHON = re.compile(r'^python:(.+?\.py|[A-Za-z_][\w.]*):([A-Za-z_]\w*)(\((.*)\))?$',
                     re.DOTALL)


class UsageError(ValueError):
    """A bad command line (exit 2)."""


def python_controller(spec: str):
    """The callable named by `python:MODULE:NAME` or `python:MODULE:FACTORY(literal args)`."""
    match = _PYTHON.match(spec)
    if match is None:
        raise UsageError(f'--controller {spec!r}: expected python:MODULE:NAME or '
                         'python:MODULE:FACTORY(ARGS)')
    module_name, name, call, args = match.groups()
    try:
        target = getattr(_module(module_name), name)
    except (ImportError, AttributeError, OSError, SyntaxError) as error:
        raise UsageError(f'--controller {spec!r}: {error}') from None
    if call is not None:
        values, keywords = _arguments(spec, args)
        if not callable(target):
            raise UsageError(f'--controller {spec!r}: {module_name}.{name} is not callable')
        try:
            target = target(*values, **keywords)
        except Exception as error:  # the user's factory: any error is a bad command line
            raise UsageError(f'--controller {spec!r}: {error.__class__.__name__}: {error}'
                             ) from None
    if not callable(target):
        what = 'returned' if call is not None else 'is'
        raise UsageError(f'--controller {spec!r}: {module_name}.{name} {what} '
                         f'{type(target).__name__} {target!r:.60}, not a callable '
                         '(t, x, v) -> force')
    return target


def _module(name: str) -> Any:
    """An importable module by name, or a Python file by its path."""
    if not name.endswith('.py'):
        return importlib.import_module(name)
    path = os.path.abspath(name)
    if not os.path.isfile(path):
        raise ImportError(f'no file {name}')
    spec = importlib.util.spec_from_file_location(os.path.splitext(os.path.basename(path))[0],
                                                  path)
    if spec is None or spec.loader is None:
        raise ImportError(f'{name} is not a Python module')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _arguments(spec: str, text: str) -> tuple[list[Any], dict[str, Any]]:
    """The positional and keyword arguments of `FACTORY(...)`: Python literals only."""
    try:
        call = ast.parse(f'f({text})', mode='eval').body
        assert isinstance(call, ast.Call)
        return ([ast.literal_eval(a) for a in call.args],
                {k.arg: ast.literal_eval(k.value) for k in call.keywords if k.arg})
    except (ValueError, SyntaxError, AssertionError, TypeError):
        raise UsageError(f'--controller {spec!r}: the arguments must be Python literals '
                         '(numbers, strings, lists), positional or name=value') from None
