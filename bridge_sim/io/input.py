"""The one input path: every file a command or the node reads is opened here.

- A FIFO, device, socket or directory is refused without blocking: the file is opened
  with O_NONBLOCK and checked with fstat on the open descriptor (no race with a swap).
- Size is bounded (``max_bytes``), text must be UTF-8 without NUL bytes, YAML may not use
  aliases (a few hundred bytes of them expand to gigabytes), and YAML and JSON documents
  are bounded in nesting depth (``MAX_DEPTH``).
- ``check_depth`` and ``bridge_sim.io.schema`` validate the document's types and values
  before it is used.
Every failure is one ``InputError`` line naming the file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from bridge_sim.errors import IoError
from bridge_sim.io.paths import check_name, kind, plain, shown

MAX_DEPTH = 32  # nesting of mappings and lists in any document read
MiB = 2**20


class InputError(IoError, ValueError):
    """An input file cannot be used: missing, special, too big, not text, malformed."""


def _where(path, what: str) -> str:
    return f'{what} {plain(path)}' if what else plain(path)


def read_bytes(path, *, what: str = 'file', max_bytes: int = 64 * MiB,
               flag: str = '') -> bytes:
    """The bytes of the regular file ``path`` (at most ``max_bytes``)."""
    p = check_name(path, flag or what, utf8=False)
    name = _where(p, what)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_CLOEXEC', 0))
    except FileNotFoundError:
        raise InputError(f'cannot read {name}: it does not exist') from None
    except OSError as exc:
        raise InputError(f'cannot read {name}: {exc.strerror or exc}') from None
    try:
        st = os.fstat(fd)
        k = kind(st)
        if k != 'file':
            raise InputError(f'{name} is a {k}, not a regular file: give a file')
        if st.st_size > max_bytes:
            raise InputError(f'{name} is {st.st_size} bytes, more than the {max_bytes} '
                             f'bytes such a file may have')
        chunks, total = [], 0
        while True:
            b = os.read(fd, min(MiB, max_bytes + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > max_bytes:  # the file grew while read
                raise InputError(f'{name} is more than {max_bytes} bytes')
        return b''.join(chunks)
    except OSError as exc:
        raise InputError(f'cannot read {name}: {exc.strerror or exc}') from None
    finally:
        os.close(fd)


def read_text(path, *, what: str = 'file', max_bytes: int = 16 * MiB, flag: str = '') -> str:
    """UTF-8 text (a BOM is dropped) of a regular file without NUL bytes."""
    data = read_bytes(path, what=what, max_bytes=max_bytes, flag=flag)
    name = _where(path, what)
    if b'\0' in data:
        raise InputError(f'{name} is a binary file (it holds NUL bytes), not text')
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b'\n') + 1
        raise InputError(f'{name}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x})'
                         ) from None


def check_depth(doc, name: str = 'document', limit: int = MAX_DEPTH) -> None:
    """InputError if ``doc`` nests mappings/lists deeper than ``limit`` (iterative)."""
    stack = [(doc, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, (dict, list, tuple)):
            if d > limit:
                raise InputError(f'{name}: nested more than {limit} levels deep')
            stack.extend((v, d + 1) for v in (x.values() if isinstance(x, dict) else x))


def parse_yaml(text: str, name: str):
    """A YAML document from text: safe loader, no aliases, bounded depth."""
    import yaml

    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise InputError(f'{name}: YAML aliases (*name) are not allowed; write the '
                                 'values out')
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise InputError(f'{name}: nested more than {MAX_DEPTH} levels deep')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or type(exc).__name__
        raise InputError(f'{name}: not valid YAML{where} ({shown(str(problem), 80)})'
                         ) from None
    except RecursionError:
        raise InputError(f'{name}: nested too deeply') from None


def read_yaml(path, *, what: str = 'YAML file', max_bytes: int = 1 * MiB, flag: str = ''):
    """The YAML document in ``path`` (see ``parse_yaml``)."""
    return parse_yaml(read_text(path, what=what, max_bytes=max_bytes, flag=flag),
                      _where(path, what))


def read_json(path, *, what: str = 'JSON file', max_bytes: int = 64 * MiB, flag: str = ''):
    """The JSON document in ``path``: bounded size and depth; NaN/Infinity refused."""
    text = read_text(path, what=what, max_bytes=max_bytes, flag=flag)
    name = _where(path, what)

    def no_constant(c):
        raise InputError(f'{name}: {c} is not a JSON number')

    try:
        doc = json.loads(text, parse_constant=no_constant)
    except RecursionError:
        raise InputError(f'{name}: nested too deeply') from None
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f'{name}: not valid JSON ({shown(str(exc), 80)})') from None
    check_depth(doc, name)
    return doc


def exists(path) -> bool:
    """``os.path.lexists`` for a name that passes ``check_name`` (False otherwise)."""
    try:
        return os.path.lexists(Path(path))
    except (OSError, ValueError):
        return False
