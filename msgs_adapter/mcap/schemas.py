"""Message types: rosbag2's ros2msg schema text, type hashes, and the rclpy classes.

Every type name that comes from a file is checked against the installed interface packages
(the ament index: ``share/<pkg>/msg/<Type>.msg`` under AMENT_PREFIX_PATH) before anything is
imported: a crafted bag cannot make a reader import an arbitrary module.
"""
from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import cache
from pathlib import Path

from .errors import SchemaNotFoundError, UnsafeTypeError

# As rosbag2_cpp's LocalMessageDefinitionSource: the type token at the start of each line.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'})
_NAME = r'[A-Za-z][A-Za-z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:(msg)/)?({_NAME})$')


def split_type(type_name: str) -> tuple[str, str, str]:
    """'std_msgs/msg/Float64' or 'std_msgs/Float64' -> ('std_msgs', 'msg', 'Float64').

    Only message types (``msg``) of identifier-like names are accepted.
    """
    m = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if not m:
        raise SchemaNotFoundError(
            f'message type {type_name!r} is not of the form pkg/msg/Type or pkg/Type')
    return m.group(1), 'msg', m.group(3)


def share_dirs() -> list[Path]:
    """The ament index share directories: AMENT_PREFIX_PATH, then this environment's."""
    dirs = [Path(p) / 'share' for p in os.environ.get('AMENT_PREFIX_PATH', '').split(':') if p]
    own = Path(sys.prefix) / 'share'
    if own not in dirs:
        dirs.append(own)
    return dirs


def _interface_file(type_name: str, suffix: str) -> Path | None:
    pkg, ns, name = split_type(type_name)
    for share in share_dirs():
        p = share / pkg / ns / f'{name}{suffix}'
        if p.is_file():
            return p
    return None


def is_installed(type_name: str) -> bool:
    """True if ``type_name`` is a well-formed message type with an installed .msg file."""
    try:
        return _interface_file(type_name, '.msg') is not None
    except SchemaNotFoundError:
        return False


@cache
def _msg_text(type_name: str) -> str:
    p = _interface_file(type_name, '.msg')
    if p is None:
        pkg, ns, name = split_type(type_name)
        where = ', '.join(str(d) for d in share_dirs())
        raise SchemaNotFoundError(
            f'no {pkg}/{ns}/{name}.msg for message type {type_name!r} under {where}: '
            'install the message package or set AMENT_PREFIX_PATH')
    return p.read_text(encoding='utf-8')


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)  # rosbag2 keeps them in a std::set


@cache
def schema_text(type_name: str) -> str:
    """rosbag2's ``ros2msg`` schema text for ``type_name`` ('std_msgs/msg/Float64MultiArray').

    The root .msg file as installed, then each dependency once, depth first in sorted order,
    each after ``'\\n' + '=' * 80 + '\\nMSG: pkg/Type\\n'``: rosbag2_cpp's
    LocalMessageDefinitionSource byte for byte. Raises SchemaNotFoundError when a .msg file
    is not installed.
    """
    seen: set[str] = set()

    def text_with_deps(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaNotFoundError(f'message type {type_name!r}: definitions nest too deep')
        text = _msg_text(name)
        out = [text]
        for dep in _msg_dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append('\n' + '=' * 80 + '\nMSG: ' + dep + '\n')
                out.append(text_with_deps(dep, depth - 1))
        return ''.join(out)

    return text_with_deps(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from the installed .json, or '' if not found."""
    try:
        p = _interface_file(type_name, '.json')
    except SchemaNotFoundError:
        return ''
    if p is None:
        return ''
    pkg, ns, name = split_type(type_name)
    full = f'{pkg}/{ns}/{name}'
    try:
        for h in json.loads(p.read_text(encoding='utf-8')).get('type_hashes', []):
            if h.get('type_name') == full:
                return str(h.get('hash_string', ''))
    except (OSError, ValueError, AttributeError):
        pass
    return ''


@cache
def message_class(type_name: str):
    """The rclpy message class for 'pkg/msg/Type', only if it is an installed interface.

    The name must be ``pkg/msg/Type`` (or ``pkg/Type``) with identifier-like parts, and
    ``share/pkg/msg/Type.msg`` must exist in the ament index; only then is ``pkg.msg``
    imported. Raises UnsafeTypeError otherwise: names from a file never reach an import
    unchecked.
    """
    try:
        pkg, ns, name = split_type(type_name)
    except SchemaNotFoundError:
        raise UnsafeTypeError(
            f'message type {type_name!r} is not a ROS message type name (pkg/msg/Type): '
            'refusing to import it') from None
    if not is_installed(type_name):
        raise UnsafeTypeError(
            f'message type {type_name!r} is not an installed ROS interface (no share/{pkg}/'
            f'msg/{name}.msg under AMENT_PREFIX_PATH): install its package; not imported')
    try:
        cls = getattr(importlib.import_module(f'{pkg}.{ns}'), name)
    except (ImportError, AttributeError):
        raise UnsafeTypeError(
            f'message type {type_name} has a .msg file but no Python module {pkg}.{ns} '
            f'with {name}: install its Python bindings') from None
    if not hasattr(cls, 'get_fields_and_field_types'):
        raise UnsafeTypeError(f'{pkg}.{ns}.{name} is not a ROS message class')
    return cls
