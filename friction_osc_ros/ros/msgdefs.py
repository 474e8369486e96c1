"""Message definitions and type hashes, read from the installed share/ folders like rosbag2.

`message_definition` reproduces rosbag2_cpp's LocalMessageDefinitionSource (ros2msg encoding):
the type's .msg text, then each dependency once, depth first in sorted order, each under a line
of 80 '=' and 'MSG: pkg/Type'.
"""
from functools import lru_cache
import importlib
import json
import os
import re

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                         'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'})
_DELIMITER = '=' * 80 + '\n'


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f'not a ROS interface type name: {type_name!r}')


@lru_cache(maxsize=None)
def _msg_text(type_name: str) -> str:
    package, namespace, name = _split(type_name)
    path = os.path.join(get_package_share_directory(package), namespace, name + '.msg')
    with open(path, encoding='utf-8') as f:
        return f.read()


def _dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Full ros2msg definition of `type_name` ('pkg/msg/Type'), as rosbag2 stores it."""
    seen: set[str] = set()

    def expand(name: str) -> str:
        text = _msg_text(name)
        out = text
        for dep in _dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + _DELIMITER + 'MSG: ' + dep + '\n' + expand(dep)
        return out

    return expand(type_name)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """RIHS01 type hash of `type_name` from the installed .json type description."""
    package, namespace, name = _split(type_name)
    path = os.path.join(get_package_share_directory(package), namespace, name + '.json')
    with open(path, encoding='utf-8') as f:
        hashes = json.load(f)['type_hashes']
    full = f'{package}/{namespace}/{name}'
    return next(h['hash_string'] for h in hashes if h['type_name'] == full)


def type_name_of(message_class: type) -> str:
    """'pkg/msg/Type' of a generated rclpy message class."""
    module = message_class.__module__.split('.')
    return f'{module[0]}/{module[1]}/{message_class.__name__}'


#: 'pkg/msg/Type' as rosidl names messages (package: lower case, type: CamelCase).
_MESSAGE_TYPE = re.compile(r'^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$')


@lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """The generated class of 'pkg/msg/Type', for a type that rosidl installed.

    The name is validated and must resolve to an interface of an installed ament package
    (share/pkg/msg/Type.msg) before anything is imported: a bag's schema name is untrusted
    text and never becomes a bare import.

    Raises
    ------
    ValueError
        Not a message type name, or not installed.
    """
    match = _MESSAGE_TYPE.match(type_name)
    if match is None:
        raise ValueError(f'{type_name!r} is not a ROS 2 message type name (pkg/msg/Type)')
    package, name = match.groups()
    try:
        share = get_package_share_directory(package)
    except (PackageNotFoundError, ValueError):
        raise ValueError(f'{type_name}: package {package!r} is not installed') from None
    if not os.path.isfile(os.path.join(share, 'msg', name + '.msg')):
        raise ValueError(f'{type_name}: package {package!r} has no message {name!r}')
    cls = getattr(importlib.import_module(f'{package}.msg'), name, None)
    if cls is None or not hasattr(cls, '_TYPE_SUPPORT'):
        raise ValueError(f'{type_name}: no Python type support installed')
    return cls
