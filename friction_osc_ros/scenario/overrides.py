"""A scenario with keys set by dotted path: `plant.params.mu_static`, `assessments[0].by`.

One definition for the two users: a campaign's varied keys and `friction_osc_test --set`, so that
the command a campaign prints for a run reproduces it exactly.
"""
import copy
import json
import re
from typing import Any, Mapping

from ..yamlfile import show
from .spec import Scenario, ScenarioError

_TOKEN = re.compile(r'([A-Za-z_]\w*)|\[(\d+)\]')


def path_tokens(path: str) -> list[str | int]:
    """The keys and list indices of a dotted path; ValueError if it is not one."""
    tokens: list[str | int] = []
    for part in path.split('.'):
        position = 0
        while position < len(part):
            match = _TOKEN.match(part, position)
            if match is None or (match.group(1) is not None and position > 0):
                raise ValueError(f'{show(path)} is not a dotted key path (e.g. plant.params.mass, '
                                 'assessments[0].by)')
            tokens.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
            position = match.end()
        if not part:
            raise ValueError(f'{show(path)} is not a dotted key path (an empty key)')
    if not isinstance(tokens[0], str):
        raise ValueError(f'{show(path)}: must begin with a key')
    return tokens


def set_path(data: dict, path: str, value: Any) -> None:
    """Set `path` in nested `data` to `value`, making the missing mappings on the way."""
    tokens = path_tokens(path)
    node: Any = data
    for i, (token, following) in enumerate(zip(tokens, tokens[1:] + [None], strict=True)):
        where = path_of(tokens[:i + 1])
        if isinstance(token, int):
            if not isinstance(node, list) or token >= len(node):
                raise ValueError(f'{where}: no such list item')
        elif not isinstance(node, dict):
            raise ValueError(f'{where}: {path_of(tokens[:i])} is not a mapping')
        if following is None:
            node[token] = value
            return
        if isinstance(node, dict) and node.get(token) is None:
            node[token] = {} if isinstance(following, str) else []
        node = node[token]


def path_of(tokens: list[str | int]) -> str:
    """The dotted path of `tokens` (the inverse of `path_tokens`)."""
    text = ''
    for token in tokens:
        text += f'[{token}]' if isinstance(token, int) else ('.' if text else '') + token
    return text


def with_overrides(scenario: Scenario, overrides: Mapping[str, Any], where: str = '') -> Scenario:
    """`scenario` with every `path: value` of `overrides` set, parsed and checked again.

    Raises
    ------
    ScenarioError
        A path that is no key, or a value the scenario refuses (the line names the key; `where`,
        e.g. 'the campaign file x.yaml', says where the override came from).
    """
    if not overrides:
        return scenario
    data = copy.deepcopy(scenario.portable_source())
    for path, value in overrides.items():
        try:
            set_path(data, path, value)
        except ValueError as error:
            raise ScenarioError(scenario.path, f'{error}{" (" + where + ")" if where else ""}'
                                ) from None
    try:
        return Scenario.from_dict(data, scenario.path)
    except ScenarioError as error:
        if not where:
            raise
        raise ScenarioError.together([type(e)(e.path, f'{e.reason} ({where})', e.key, e.line)
                                      for e in error.errors]) from None


def parse_assignment(text: str) -> tuple[str, Any]:
    """`KEY=VALUE` of `--set`: VALUE is JSON (numbers exactly, true, null, "text"), else text."""
    key, sep, value = text.partition('=')
    if not sep or not key.strip():
        raise ValueError(f'--set {show(text)}: expected KEY=VALUE (e.g. plant.params.mass=1.2)')
    path_tokens(key.strip())
    try:
        return key.strip(), json.loads(value)
    except ValueError:
        return key.strip(), value


def format_assignment(path: str, value: Any) -> str:
    """`KEY=VALUE` that `parse_assignment` reads back to exactly `value`."""
    if isinstance(value, str):
        try:
            json.loads(value)
        except ValueError:
            return f'{path}={value}'
    return f'{path}={json.dumps(value)}'
