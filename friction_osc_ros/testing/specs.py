"""What a user passes as a controller, made one of three kinds at every door.

`parse_controller` takes a callable or an object, `python:MODULE:NAME`,
`python:MODULE:FACTORY(ARGS)` or `python:path/file.py:FACTORY(ARGS)` (ARGS are Python
literals), a ROS 2 command (one string or an argv list), or `none`/None, and returns a
`ControllerSpec`: in-process, a ROS command, or no control. friction_osc_test, `run_scenario`,
the `friction_plant` fixture, `run_campaign` and friction_osc_campaign all call it; a
campaign's workers build the in-process controller per run from the same spec.
"""
import ast
import copy
from dataclasses import dataclass
import enum
import importlib
import importlib.util
import os
import re
import shlex
from typing import Any, Callable, Optional, Sequence, Union

from ..yamlfile import show
from .watchdog import bounded, exits_raise, Overrun

#: How long importing a controller's module and calling its factory may take [s].
BUILD_TIMEOUT = 60.0

#: python:MODULE:NAME, python:MODULE:FACTORY(ARGS) or python:path/to/file.py:FACTORY(ARGS).
_PYTHON = re.compile(r'^python:(.+?\.py|[A-Za-z_][\w.]*):([A-Za-z_]\w*)(\((.*)\))?$',
                     re.DOTALL)


class UsageError(ValueError):
    """A bad command line (exit 2)."""


class ControllerCrashError(Exception):
    """The controller's code ended its process while being imported or built (exit 3).

    os._exit or sys.exit in a factory: not a bad command line but a crash of the code under test.
    """


class ControlKind(enum.StrEnum):
    """The three kinds of controller a run can have."""

    IN_PROCESS = 'in-process'  # a Python callable, called in the run's process
    ROS_COMMAND = 'ros'  # a ROS 2 node started as a command, over DDS against sim_node
    NONE = 'none'  # no control: the command is 0 N


@dataclass(frozen=True)
class ControllerSpec:
    """A parsed controller: its kind, the text that names it, and what it was made from.

    `source` is what the user passed (picklable when that is: a campaign's workers get it).
    """

    kind: ControlKind
    text: str
    source: Any = None

    @property
    def named(self) -> bool:
        """True if `text` reproduces it on a command line (a spec, a command or none)."""
        return not callable(self.source)

    @property
    def command(self) -> str:
        """The ROS command line (a ROS_COMMAND spec)."""
        return self.text

    def instance(self) -> Optional[Callable[..., Any]]:
        """The in-process controller: a python: spec built now, the object itself; None."""
        if self.kind is not ControlKind.IN_PROCESS:
            return None
        return python_controller(self.text) if isinstance(self.source, str) else self.source

    def fresh(self) -> Optional[Callable[..., Any]]:
        """A new in-process controller for one run (an object is copied), or None."""
        if self.kind is ControlKind.IN_PROCESS and not isinstance(self.source, str):
            return copy.deepcopy(self.source)
        return self.instance()

    def describe(self) -> str:
        """Its name in reports: the spec or command, a callable's qualified name, 'none'."""
        if self.kind is ControlKind.IN_PROCESS and not self.named:
            return self.text + ' (in-process)'
        return self.text


def parse_controller(value: Union[None, str, Sequence[str], Callable[..., Any],
                                  ControllerSpec]) -> ControllerSpec:
    """The one reading of a controller, whichever door it came through (UsageError: exit 2).

    A `python:` spec is checked (its syntax and its arguments) but not built: it is built for
    each run, in the run's process.
    """
    if isinstance(value, ControllerSpec):
        return value
    if value is None or (isinstance(value, str) and value.strip() == 'none'):
        return ControllerSpec(ControlKind.NONE, 'none')
    if isinstance(value, str) and value.startswith('python:'):
        match = _PYTHON.match(value)
        if match is None:
            raise UsageError(f'--controller {show(value)}: expected python:MODULE:NAME or '
                             'python:MODULE:FACTORY(ARGS)')
        if match.group(3) is not None:
            _arguments(value, match.group(4))
        return ControllerSpec(ControlKind.IN_PROCESS, value, value)
    if isinstance(value, (str, list, tuple)):
        words = shlex.split(value) if isinstance(value, str) else list(value)
        if not words or not all(isinstance(w, str) and w for w in words):
            raise UsageError(f'--controller {show(value)}: an empty command (a ROS 2 command, '
                             'python:MODULE:FACTORY(ARGS) or none)')
        line = value if isinstance(value, str) else shlex.join(words)
        return ControllerSpec(ControlKind.ROS_COMMAND, line, line)
    if callable(value):
        # a function by its qualified name; an object by its class's repr if it has one
        # (the shipped controllers: 'damping(gain=0.5)'), else by its class
        own_repr = type(value).__repr__ is not object.__repr__
        name = getattr(value, '__qualname__', None) or (
            repr(value) if own_repr else type(value).__name__)
        module = getattr(value, '__module__', '') or ''
        return ControllerSpec(ControlKind.IN_PROCESS, f'{module}.{name}'.lstrip('.'), value)
    raise UsageError(f'controller {show(value)}: expected a callable (t, x, v) -> force, '
                     'python:MODULE:FACTORY(ARGS), a ROS 2 command or none')


def python_controller(spec: str):
    """The callable named by `python:MODULE:NAME` or `python:MODULE:FACTORY(literal args)`."""
    match = _PYTHON.match(spec)
    if match is None:
        raise UsageError(f'--controller {show(spec)}: expected python:MODULE:NAME or '
                         'python:MODULE:FACTORY(ARGS)')
    module_name, name, call, args = match.groups()
    try:
        with bounded(BUILD_TIMEOUT), exits_raise():
            target = getattr(_module(module_name), name)
            if call is not None:
                values, keywords = _arguments(spec, args)
                if not callable(target):
                    raise UsageError(f'--controller {show(spec)}: {module_name}.{name} is not '
                                     'callable')
                target = _built(spec, target, values, keywords)
    except Overrun:
        raise UsageError(f'--controller {show(spec)}: importing or building it did not return '
                         f'within {BUILD_TIMEOUT:g} s') from None
    except SystemExit as error:
        raise ControllerCrashError(f'--controller {show(spec)}: importing or building it ended '
                                f'its process (exit status {show(error.code)}): the controller '
                                'crashed') from None
    except (ImportError, AttributeError, OSError, SyntaxError) as error:
        raise UsageError(f'--controller {show(spec)}: {error}') from None
    if not callable(target):
        what = 'returned' if call is not None else 'is'
        raise UsageError(f'--controller {show(spec)}: {module_name}.{name} {what} '
                         f'{type(target).__name__} {target!r:.60}, not a callable '
                         '(t, x, v) -> force')
    return target


def _built(spec: str, factory: Callable[..., Any], values: list[Any],
           keywords: dict[str, Any]) -> Any:
    """`factory(*values, **keywords)`: an exception of the user's factory is a bad command line.

    An exit of its process is not (`python_controller` makes it ControllerCrashError).
    """
    try:
        return factory(*values, **keywords)
    except Exception as error:
        raise UsageError(f'--controller {show(spec)}: {error.__class__.__name__}: {error}'
                         ) from None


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
        raise UsageError(f'--controller {show(spec)}: the arguments must be Python literals '
                         '(numbers, strings, lists), positional or name=value') from None
