"""The rules every path a command is given must pass, before any work: length, encoding,
no symbolic link anywhere on the way, the right kind of file.

Linux limits: a name (one path component) of at most 255 bytes, a path of at most 4096
bytes (NAME_MAX and PATH_MAX of <limits.h>); names are bytes, but a name that is not
UTF-8 (a surrogate-escaped byte from the command line) is refused too, because the
files it names cannot be shown, logged or published without loss.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

from bridge_sim.errors import IoError

NAME_MAX = 255  # bytes in one path component
PATH_MAX = 4096  # bytes in a whole path
ECHO_LIMIT = 60  # characters of a user's path an error message repeats, at most


class PathError(IoError, ValueError):
    """A path given by the user breaks one of the file rules (exit status 2)."""


def shown(value, limit: int = 2 * ECHO_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters in the middle (the end of a path, its
    file name, stays): an error never echoes a whole input."""
    text = repr(str(value) if isinstance(value, os.PathLike) else value)
    if len(text) <= limit:
        return text
    head = limit // 3
    return text[:head] + '...' + text[-(limit - head - 3):]


def plain(value, limit: int | None = 120) -> str:
    """The one rule for printing a name that comes from outside (a path, a CSV channel, a
    bag topic, a frame id, a type name): every character that is not printable (C0 and C1
    controls such as newline, carriage return and ESC; DEL; Unicode line separators and
    bidirectional controls; undecodable bytes) and the backslash are shown escaped as
    Python writes them (``\\n``, ``\\x1b``, ``\\u202e``), so a name can neither forge a line
    nor recolour the terminal; cut in the middle beyond ``limit`` characters (None: never).
    """
    text = repr(os.fspath(value) if isinstance(value, os.PathLike) else str(value))[1:-1]
    if limit is None or len(text) <= limit:
        return text
    head = limit // 3
    return text[:head] + '...' + text[-(limit - head - 3):]


def about(path, message) -> str:
    """'PATH: MESSAGE' with the path shown by ``plain``, and once: a reader's message that
    already starts with the path ('f.csv: column ...') is not prefixed again (an error
    line read 'f.csv: f.csv: column ...')."""
    text = str(message)
    raw = os.fspath(path) if isinstance(path, os.PathLike) else str(path)
    for head in (raw, plain(path, None)):
        if head and text.startswith(head + ':'):
            return plain(path) + text[len(head):]
    return f'{plain(path)}: {text}'


# every non-printable character below U+0100 (what a terminal acts on), keyed for translate
_CONTROLS = {c: repr(chr(c))[1:-1] for c in (*range(0x20), *range(0x7f, 0xa0))}
for _c in (0x2028, 0x2029, 0x200e, 0x200f, *range(0x202a, 0x202f), *range(0x2066, 0x206a)):
    _CONTROLS[_c] = repr(chr(_c))[1:-1]


def controls_escaped(text: str, keep: str = '') -> str:
    """``text`` with its control characters escaped as ``plain`` shows them, except those in
    ``keep`` (a message's own newlines): the net under ``plain`` for whole messages."""
    table = _CONTROLS if not keep else {k: v for k, v in _CONTROLS.items()
                                        if chr(k) not in keep}
    return text.translate(table)


def check_name(text, flag: str, *, utf8: bool = True) -> Path:
    """``text`` as a Path if it is a usable name: not empty, UTF-8 and without control
    characters (with ``utf8``, the rule for a name to create; names of existing files to
    read may be any bytes, and are printed escaped), no NUL byte, each component at most
    NAME_MAX bytes and the whole at most PATH_MAX bytes."""
    if text is None or not str(os.fspath(text)).strip():
        raise PathError(f'{flag}: empty path: give a file or directory name')
    s = os.fspath(text)
    if isinstance(s, bytes):
        s = os.fsdecode(s)
    if '\0' in s:
        raise PathError(f'{flag} {shown(s)}: a path cannot hold a NUL character')
    try:
        raw = s.encode('utf-8') if utf8 else os.fsencode(s)
    except UnicodeEncodeError:
        raise PathError(f'{flag} {shown(s)}: the name is not UTF-8 text; rename it with '
                        'letters, digits, - _ . only') from None
    if utf8:  # a name to create: one that prints as itself (a newline forged a line)
        bad = next((c for c in s if ord(c) in _CONTROLS), None)
        if bad is not None:
            raise PathError(f'{flag} {shown(s)}: the name holds a control character '
                            f'({plain(bad)}): every line that names the file would show '
                            'it escaped or break there; rename it with letters, digits, '
                            '- _ . only')
    if len(raw) > PATH_MAX:
        raise PathError(f'{flag} {shown(s)}: the path is {len(raw)} bytes, more than the '
                        f'{PATH_MAX} a path may have; choose a shorter one')
    for part in raw.split(b'/'):
        if len(part) > NAME_MAX:
            raise PathError(f'{flag} {shown(s)}: a name of {len(part)} bytes, more than the '
                            f'{NAME_MAX} a file name may have; choose a shorter one')
    return Path(s)


def symlink_on_the_way(p: Path) -> Path | None:
    """The first directory on the way to ``p`` (p excluded) that is a symbolic link."""
    a = Path(os.path.abspath(p))
    for parent in reversed(a.parents):
        if parent != Path('/') and os.path.islink(parent):
            return parent
    return None


def refuse_links(p: Path, flag: str, *, last: bool = True) -> None:
    """PathError if ``p`` (with ``last``) or a directory on the way to it is a symlink."""
    if last and os.path.islink(p):
        raise PathError(f'{flag} {shown(str(p))} is a symbolic link: refusing to write '
                        'through it; give the real path')
    link = symlink_on_the_way(p)
    if link is not None:
        raise PathError(f'{flag} {shown(str(p))}: the directory {shown(str(link))} on the way '
                        'is a symbolic link: refusing to write through it; give the real path')


def kind(st: os.stat_result) -> str:
    """'file', 'directory', 'FIFO', 'device', 'socket' or 'special file'."""
    m = st.st_mode
    if stat.S_ISREG(m):
        return 'file'
    if stat.S_ISDIR(m):
        return 'directory'
    if stat.S_ISFIFO(m):
        return 'FIFO'
    if stat.S_ISCHR(m) or stat.S_ISBLK(m):
        return 'device'
    if stat.S_ISSOCK(m):
        return 'socket'
    return 'special file'
