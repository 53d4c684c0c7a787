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
import re
import sys
from pathlib import Path

from bridge_sim.errors import IoError
from bridge_sim.io.paths import check_name, kind, plain, shown

MAX_DEPTH = 32  # nesting of mappings and lists in any document read
MAX_INT = 2**63 - 1  # a whole number read from a document fits in int64 (stamps, seeds)
MIN_NORMAL = sys.float_info.min  # a nonzero float below this is subnormal (2.2e-308)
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


_WIDE_BOMS = ((b'\xff\xfe\x00\x00', 'utf-32-le'), (b'\x00\x00\xfe\xff', 'utf-32-be'),
              (b'\xff\xfe', 'utf-16-le'), (b'\xfe\xff', 'utf-16-be'))


def read_text(path, *, what: str = 'file', max_bytes: int = 16 * MiB, flag: str = '') -> str:
    """UTF-8 text (a BOM is dropped) of a regular file without NUL bytes; UTF-16 and
    UTF-32 text with its BOM (a spreadsheet's 'Unicode text' export) is read too."""
    data = read_bytes(path, what=what, max_bytes=max_bytes, flag=flag)
    name = _where(path, what)
    for bom, codec in _WIDE_BOMS:  # (UTF-32 first: its LE BOM begins with UTF-16's)
        if data.startswith(bom):
            try:
                text = data[len(bom):].decode(codec)
            except UnicodeDecodeError as exc:
                raise InputError(f'{name}: not {codec.upper()} text past byte '
                                 f'{exc.start + len(bom)}, though it starts with its BOM'
                                 ) from None
            if '\0' in text:
                raise InputError(f'{name} holds a NUL character: not text')
            return text
    if b'\0' in data:
        half = data[1::2] if data[:1] != b'\0' else data[0::2]
        if len(data) > 3 and half.count(0) > 0.9 * len(half):  # ASCII in UTF-16, no BOM
            raise InputError(f'{name} looks like UTF-16 text without a byte order mark: '
                             'save it as UTF-8 (or UTF-16 with its BOM)')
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


def _field(path: tuple) -> str:
    return ''.join(f'[{k}]' if isinstance(k, int) else (f'.{k}' if i else str(k))
                   for i, k in enumerate(path)) or '(the document)'


def check_numbers(doc, name: str = 'document') -> None:
    """InputError naming the field if ``doc`` holds a whole number beyond int64 (a
    400-digit integer overflows every float conversion) or a subnormal float (nonzero
    and below 2.2e-308: no physical value, and it loses its digits in any arithmetic).
    Huge but normal floats are left to the fields' own range checks."""
    stack = [(doc, ())]
    while stack:
        x, path = stack.pop()
        if isinstance(x, bool):
            continue
        if isinstance(x, int):
            if abs(x) > MAX_INT:
                digits = len(str(abs(x))) if abs(x) < 10**4000 else 'thousands of'
                raise InputError(f'{name}: {shown(_field(path), 80)} is a {digits}-digit '
                                 f'integer, beyond the {MAX_INT} a number here may be; '
                                 'give a physical value')
        elif isinstance(x, float):
            if x != 0.0 and abs(x) < MIN_NORMAL:
                raise InputError(f'{name}: {shown(_field(path), 80)} = {x!r} is subnormal '
                                 f'(nonzero and below {MIN_NORMAL:.3g}); give 0 or a '
                                 'physical value')
        elif isinstance(x, dict):
            stack.extend((v, path + (k if isinstance(k, (str, int)) else repr(k),))
                         for k, v in x.items())
        elif isinstance(x, (list, tuple)):
            stack.extend((v, path + (i,)) for i, v in enumerate(x))


def _loader():
    """libyaml's safe loader when present (about 10x faster than the pure-Python one, the
    same resolution of scalars), else PyYAML's."""
    import yaml

    return getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def parse_yaml(text: str, name: str):
    """A YAML document from text: safe loader, no aliases, bounded depth, no key twice,
    numbers checked (``check_numbers``). The text is scanned once for its events (aliases
    and depth, before any node is built), then composed once and constructed from that
    composition."""
    import yaml

    loader = _loader()
    try:
        depth = 0
        for event in yaml.parse(text, Loader=loader):
            if isinstance(event, yaml.AliasEvent):
                raise InputError(f'{name}: YAML aliases (*name) are not allowed; write the '
                                 'values out')
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    raise InputError(f'{name}: nested more than {MAX_DEPTH} levels deep')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        node = yaml.compose(text, Loader=loader)
        _no_duplicate_keys(node, name)
        doc = None if node is None else loader('').construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or type(exc).__name__
        if 'nesting depth' in str(problem):  # libyaml's own bound (1000) is passed first
            raise InputError(f'{name}: nested more than {MAX_DEPTH} levels deep') from None
        raise InputError(f'{name}: not valid YAML{where} ({shown(str(problem), 80)})'
                         ) from None
    except RecursionError:
        raise InputError(f'{name}: nested too deeply') from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        if isinstance(exc, InputError):
            raise
        raise InputError(f'{name}: a value cannot be read ({shown(str(exc), 80)})') from None
    check_numbers(doc, name)
    return doc


#: plain scalars that YAML 1.1 (PyYAML, libyaml) reads as another number than they show:
#: base 60 ('3:15' is 195) and a leading zero's octal ('0250' is 168); YAML 1.2 and every
#: other reader take them as text and as 250
_YAML11_TRAPS = (
    (re.compile(r'[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?'), 'a YAML 1.1 base-60 number'),
    (re.compile(r'[-+]?0[0-9_]+'), 'an octal number in YAML 1.1 (a leading zero)'))


def _no_duplicate_keys(node, name: str) -> None:
    """InputError if a mapping gives a key twice (YAML would keep the last silently), or
    a plain scalar is a number YAML 1.1 reads as another than it shows (``_YAML11_TRAPS``:
    'span: 0250' was a span of 168 m, 'span: 3:15' one of 195 m)."""
    import yaml

    stack = [node] if node is not None else []
    while stack:
        n = stack.pop()
        if isinstance(n, yaml.ScalarNode) and not n.style and n.tag in (
                'tag:yaml.org,2002:int', 'tag:yaml.org,2002:float'):
            for pattern, what in _YAML11_TRAPS:
                if pattern.fullmatch(n.value):
                    raise InputError(f'{name}:{n.start_mark.line + 1}: {shown(n.value)} is '
                                     f'{what}, not the number it shows: write it without '
                                     "the leading zero or the ':' (or quote it as text)")
        if isinstance(n, yaml.MappingNode):
            seen = set()
            for k, v in n.value:
                key = k.value if isinstance(k, yaml.ScalarNode) else None
                if key is not None and key in seen:
                    raise InputError(f'{name}:{k.start_mark.line + 1}: the key '
                                     f'{shown(key)} is given twice; give each key once')
                seen.add(key)
                stack.extend((k, v))
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(n.value)


def read_yaml(path, *, what: str = 'YAML file', max_bytes: int = 1 * MiB, flag: str = ''):
    """The YAML document in ``path`` (see ``parse_yaml``)."""
    return parse_yaml(read_text(path, what=what, max_bytes=max_bytes, flag=flag),
                      _where(path, what))


def parse_json(text: str, name: str):
    """A JSON document from text: strict (NaN/Infinity refused), at most MAX_DEPTH levels
    (checked on the text before the parser recurses), numbers checked."""
    def no_constant(c):
        raise InputError(f'{name}: {c} is not a JSON number')

    _check_json_depth(text, name)
    try:
        doc = json.loads(text, parse_constant=no_constant)
    except RecursionError:
        raise InputError(f'{name}: nested too deeply') from None
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f'{name}: not valid JSON ({shown(str(exc), 80)})') from None
    check_depth(doc, name)
    check_numbers(doc, name)
    return doc


def _check_json_depth(text: str, name: str, limit: int = MAX_DEPTH) -> None:
    """InputError if the brackets of JSON ``text`` (outside strings) nest deeper than
    ``limit``: a 50000-deep text is refused in one linear scan, before any recursion."""
    import re

    if text.count('[') + text.count('{') <= limit:
        return
    depth = 0
    for m in re.finditer(r'"(?:[^"\\]|\\.)*"|[\[{]|[\]}]', text):
        c = m.group()
        if c in '[{':
            depth += 1
            if depth > limit:
                raise InputError(f'{name}: nested more than {limit} levels deep')
        elif c in ']}':
            depth -= 1


def read_json(path, *, what: str = 'JSON file', max_bytes: int = 64 * MiB, flag: str = ''):
    """The JSON document in ``path``: bounded size and depth; NaN/Infinity refused."""
    text = read_text(path, what=what, max_bytes=max_bytes, flag=flag)
    return parse_json(text, _where(path, what))


def exists(path) -> bool:
    """``os.path.lexists`` for a name that passes ``check_name`` (False otherwise)."""
    try:
        return os.path.lexists(Path(path))
    except (OSError, ValueError):
        return False
