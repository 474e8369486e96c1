"""Hostile-proof YAML files with keyed errors (the ground floor: no other module of the package).

`read_yaml` refuses aliases, deep nesting, oversized and non-UTF-8 files and anything that is no
regular file; `KeyedParser` checks a parsed file and reports each error as a `FileError`
carrying the file, the offending key and its line as fields. Scenario, campaign and fit-file
errors are its subclasses.
"""
import math
import os
import reprlib
import stat
from typing import Any, Callable, Optional

import yaml

#: The largest YAML file read [bytes] (a scenario or campaign is a page of YAML).
MAX_FILE_SIZE = 1 << 20
#: The deepest nesting of mappings and lists a file may have.
MAX_DEPTH = 32
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml's, where PyYAML has it
_SHOW = reprlib.Repr(maxstring=60, maxother=60, maxlist=4, maxdict=4, maxlevel=2)


def show(value: Any) -> str:
    """A repr of a value from a file or a command line, bounded (huge or deep values)."""
    return _SHOW.repr(value)


class FieldError(ValueError):
    """A value refused by a spec's own checks: the field it names and why."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f'`{field}` {reason}')
        self.field, self.reason = field, reason


class FileError(ValueError):
    """A file that is wrong: `path`, the offending `key` ('' for the whole file), its `line`.

    `str()` is one line `path:line: `key` reason` (several, a line each, when `errors` holds
    more than one).
    """

    def __init__(self, path: str, reason: str, key: str = '', line: Optional[int] = None,
                 errors: Optional[list['FileError']] = None) -> None:
        self.path, self.reason, self.key, self.line = path, reason, key, line
        self.errors = errors or [self]
        super().__init__('\n'.join(dict.fromkeys(e.line_text() for e in self.errors)))

    def line_text(self) -> str:
        """The error as one line."""
        where = f'{self.path}:{self.line}' if self.line is not None else self.path
        return f'{where}: `{self.key}` {self.reason}' if self.key else f'{where}: {self.reason}'

    @classmethod
    def together(cls, errors: list['FileError']) -> 'FileError':
        """One error of this class holding every error of a file (a line each)."""
        first = errors[0]
        return cls(first.path, first.reason, first.key, first.line, errors)


def beside(base: str, name: str) -> str:
    """The path of the file `name` that the file `base` names.

    Beside `base` if it is there (or absolute), else as given (the working folder's).
    """
    here = os.path.join(os.path.dirname(os.path.abspath(base)), name)
    return here if os.path.exists(here) or os.path.isabs(name) or not os.path.exists(name) \
        else name


def regular_file(path: str, what: str, error: type[FileError] = FileError) -> None:
    """Refuse what is no regular file, naming `what` (a FIFO or a device would block)."""
    try:
        info = os.stat(path)
    except OSError as failure:
        raise error(what, str(failure.strerror)) from None
    if not stat.S_ISREG(info.st_mode):
        raise error(what, 'not a regular file')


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


def read_yaml(path: str, error: type[FileError] = FileError) -> tuple[Any, dict[str, int]]:
    """The YAML document of `path` and the line of every key (by its dotted path).

    Refused with `error`: aliases (an alias bomb expands exponentially), nesting deeper than
    MAX_DEPTH, files over MAX_FILE_SIZE, text that is not UTF-8, what is no regular file.
    """
    regular_file(path, path, error)
    try:
        with open(path, 'rb') as f:
            raw = f.read(MAX_FILE_SIZE + 1)
    except OSError as failure:
        raise error(path, str(failure.strerror)) from None
    if len(raw) > MAX_FILE_SIZE:
        raise error(path, f'larger than {MAX_FILE_SIZE >> 20} MiB (a page of YAML is expected)')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as failure:
        raise error(path, f'not UTF-8 text (byte {failure.start})') from None
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_LOADER):
            if isinstance(event, yaml.AliasEvent):
                raise error(path, 'YAML aliases (*name) are not accepted',
                            line=event.start_mark.line + 1)
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise error(path, f'nested deeper than {MAX_DEPTH} levels',
                                line=event.start_mark.line + 1)
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        return yaml.load(text, Loader=_LOADER), _key_lines(yaml.compose(text, Loader=_LOADER))
    except yaml.YAMLError as failure:
        raise error(path, f'not YAML ({getattr(failure, "problem", failure)})') from None


class KeyedParser:
    """Checks of a parsed YAML file whose errors name the key, its line and the file.

    `error` is the FileError subclass raised (ScenarioError, CampaignError, ...).
    """

    error: type[FileError] = FileError

    def __init__(self, path: str, lines: Optional[dict[str, int]] = None) -> None:
        self.path = path
        self.base = os.path.dirname(os.path.abspath(path))
        self.lines = lines or {}
        self.errors: list[FileError] = []

    def fail(self, key: str, message: str) -> FileError:
        """The error of `key`, at the line of the key or of the nearest enclosing one."""
        where = key.split(' ')[0]
        while where and where not in self.lines:
            cut = max(where.rfind('.'), where.rfind('['))
            where = where[:cut] if cut > 0 else ''
        return self.error(self.path, message, key, self.lines[where] if where else None)

    def attempt(self, parse: Callable[[], Any], default: Any = None) -> Any:
        """`parse()`, or `default` with its error kept: a file's errors are reported together."""
        try:
            return parse()
        except FileError as error:
            self.errors += error.errors
            return default

    def raise_errors(self) -> None:
        """Raise every error kept by `attempt`, together, if there is one."""
        if self.errors:
            raise self.error.together(self.errors)

    def mapping(self, value: Any, key: str, allowed: tuple[str, ...]) -> dict:
        """`value` if it is a mapping of names among `allowed`."""
        if not isinstance(value, dict):
            raise self.fail(key, f'must be a mapping, got {show(value)}')
        odd = [k for k in value if not isinstance(k, str)]
        if odd:
            raise self.fail(key or '(top level)', f'has a key that is not a name: {show(odd[0])}')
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
            raise self.fail(key, f'must be a finite number, got {show(value)}')
        if value < low or value > high or (strict_low and value == low):
            bound = f'> {low:g}' if strict_low else f'in [{low:g}, {high:g}]'
            raise self.fail(key, f'must be {bound}, got {show(value)}')
        return float(value)

    def spec(self, cls: type, value: Any, key: str) -> Any:
        """`cls(**value)` for a dataclass spec whose checks raise FieldError."""
        from dataclasses import fields
        value = self.mapping(value, key, tuple(f.name for f in fields(cls)))
        try:
            return cls(**value)
        except FieldError as error:
            raise self.fail(f'{key}.{error.field}', error.reason) from None
        except (ValueError, TypeError) as error:
            raise self.fail(key, str(error)) from None
