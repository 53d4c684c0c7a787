"""The generated hostile tier (issue 22): cases built from each command's own argparse
definition (``bridge_sim.cli.main.build_parser(command)``), never listed by hand.

Every option that takes a value and every positional argument of every command (and of
every sub-command, e.g. each ``wind`` profile) is tried with every hostile value class in
``VALUE_CLASSES``; a new command or option is covered the day it is added. A command
whose required arguments need real values gets them from ``BASE`` (the arguments that
make the rest of the command line valid; a command missing there starts from nothing and
its required arguments are filled from ``FALLBACK``).

Cases run in process with ``BRIDGE_SIM_CHECK_ONLY=1`` (bridge_sim.io.work): a command
line whose inputs all pass stops at ``inputs_checked()`` with exit status 0, before any
work, so the whole tier runs in minutes. ``{name}`` placeholders name files that
``make_hostile_tree`` creates at run time.

One case per argument and class of value that can behave differently
(``distinct_cases``, ``class_key``):

- an argument with an argparse ``type`` or ``choices`` hands the command only the
  converted value, so two classes whose conversion gives the same value, or that the same
  branch of it refuses (the same message, what it quotes left out), take the same path
  through the command. Of a refused group the tier keeps the class that comes first,
  and always the non-UTF-8 and the longest value (what the refusal echoes: its encoding
  and its length);
- an argument without a converter that names a file the command reads (``INPUTS``) or
  writes (``OUTPUTS``) is a path to the file rules: the values that name nothing on disk
  (``ABSENT``) are one class there, the rest (empty, overlong, non-UTF-8, each kind of
  file) keep a case each;
- any other argument without a converter (a name, a pattern, a list, an address) parses
  the text itself: only values that are the same text to a parser are one class there
  (``SAME_TEXT``: paths in the hostile tree spelled alike, which no parser of text can
  tell apart without opening them).

``python -m tests.hostile.census`` prints the counts; ``--verify`` runs the whole product
and checks that the cases merged into one give one outcome (exit status and error line,
the value itself left out).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import re
from pathlib import Path

# class -> value (placeholders in braces; '{scratch}' is the case's own empty directory)
VALUE_CLASSES = {
    'empty': '',
    'huge': '9' * 400,
    'huge_float': '1e308',
    'negative': '-1',
    'nan': 'nan',
    'inf': 'inf',
    'subnormal': '5e-324',
    'non_utf8': os.fsdecode(b'caf\xe9-\xff\xfe'),
    'long_name': '{scratch}/' + 'n' * 300,
    'long_path': '{scratch}/' + 'd/' * 2100 + 'f',
    'fifo': '{fifo}',
    'device': '/dev/zero',
    'symlink': '{link_to_existing}',
    'symlinked_dir': '{linkdir}/new.out',
    'directory': '{dir}',
    'existing': '{existing}',
    'readonly_dir': '{rodir}/new.out',
    'full_disk': '{full}/new.out',
    # a name that would forge a line and recolour the terminal if printed raw (issue 31.3):
    # refused as a name to create, escaped wherever a name to read is shown
    'control_name': '{scratch}/a\nbridge-sim: error: forged\x1b[31m\u202e.out',
}

GOOD_BAG = '{good_bag}'
DESIGN = str(Path(__file__).resolve().parents[2] / 'bridge_sim' / 'config' / 'case_study.yaml')
# command (or 'command profile') -> (positional values, options) that make a valid line
BASE: dict[str, tuple[list[str], list[str]]] = {
    'info': ([GOOD_BAG], []),
    'replay': ([GOOD_BAG], []),
    'spectrum': ([GOOD_BAG], []),
    'view': ([GOOD_BAG], ['--save', '{scratch}/v.rrd']),
    'recover': ([GOOD_BAG], ['-o', '{scratch}/rec']),
    'record': ([], ['-o', '{scratch}/bag', '--duration', '1']),
    'sweep': ([], ['--out', '{scratch}/sweep']),
    'validate': ([], ['--quick']),
    'demo': ([], ['--out', '{scratch}/demo']),
    'calibrate': ([GOOD_BAG], ['--config', DESIGN]),
    'wind constant': (['30'], ['--dry-run', '--duration', '2']),
    'wind ramp': (['20', '40', '2'], ['--dry-run']),
    'wind steps': (['30', '36'], ['--dry-run', '--hold', '1']),
    'wind triangle': (['20', '40', '1', '1'], ['--dry-run']),
    'wind sine': (['30', '4', '1'], ['--dry-run', '--duration', '2']),
    'wind gusty': (['36'], ['--dry-run', '--duration', '2']),
    'wind csv': (['{wind_csv}'], ['--dry-run']),
}
FALLBACK = GOOD_BAG  # a required positional of a command missing from BASE


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _values(action: argparse.Action, value: str) -> list[str]:
    n = action.nargs
    if isinstance(n, int):
        return [value] * n
    if n in ('+', '*', '?', None, argparse.REMAINDER):
        return [value]
    return [value]


def _lines(prefix: list[str], p: argparse.ArgumentParser, key: str):
    """(option or positional label, action, argv builder) for every value-taking argument
    of the parser ``p`` (recursing into sub-commands)."""
    subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    if subs:
        for name, sp in subs[0].choices.items():
            yield from _lines(prefix + [name], sp, f'{key} {name}')
        return
    pos_base, opt_base = BASE.get(key, (None, []))
    positionals = [a for a in p._actions if not a.option_strings]
    if pos_base is None:
        pos_base = [FALLBACK for a in positionals if a.required or a.nargs is None]
    for k, a in enumerate(positionals):
        def build(v, k=k, a=a):
            pos = list(pos_base)
            if k < len(pos):
                pos[k] = v
            else:
                pos.append(v)
            return prefix + pos + opt_base
        yield a.dest, a, build
    for a in p._actions:
        if not a.option_strings or a.nargs == 0 or isinstance(a, argparse._HelpAction):
            continue
        flag = max(a.option_strings, key=len)

        def build(v, a=a, flag=flag):
            opts = list(opt_base)
            if flag in opts:  # the hostile value replaces the base's value
                i = opts.index(flag)
                del opts[i:i + 2]
            return prefix + pos_base + opts + [flag, *_values(a, v)]
        yield flag, a, build


def all_cases():
    """[(case id, command, argument label, class, argv, argparse action)]: every argument
    of every command times every value class (the full product)."""
    from bridge_sim.cli.main import COMMANDS, build_parser

    cases = []
    for cmd in COMMANDS:
        sp = _subparser(build_parser(cmd), cmd)
        for label, action, build in _lines([cmd], sp, cmd):
            for cls, value in VALUE_CLASSES.items():
                argv = build(value)
                cid = f'{"-".join(argv[:1])}-{label.lstrip("-")}-{cls}'
                if argv[0] == 'wind':
                    cid = f'wind-{argv[1]}-{label.lstrip("-")}-{cls}'
                cases.append((cid, cmd, label, cls, argv, action))
    return cases


#: what a placeholder looks like when a converter reads it (a path under pytest's tmp)
_PLACEHOLDER_SHAPE = '/tmp/pytest-of-root/pytest-0/hostile_generated0/'
REFUSED = 'refused'


def conversion(action: argparse.Action, value: str):
    """What the command receives for ``value`` through ``action``'s converter: the
    converted value, or (REFUSED, the exception's type, its message's pattern): values
    refused by the same branch of the converter are one class; None for an argument
    without a converter (every value reaches the command as it is)."""
    if action.type is None and action.choices is None:
        return None
    text = re.sub(r'\{(\w+)\}', lambda m: _PLACEHOLDER_SHAPE + m.group(1), value)
    try:
        v = action.type(text) if action.type is not None else text
    except Exception as exc:  # noqa: BLE001 - argparse refuses on any of them
        return (REFUSED, type(exc).__name__, refusal_pattern(str(exc)))
    if action.choices is not None and v not in action.choices:
        return (REFUSED, 'choices', '')
    return ('accepted', repr(v))


def refusal_pattern(message: str) -> str:
    """A refusal's message with what it quotes (the value, whole or cut) left out: which
    branch of the check refused ('expected a number' or 'must be in [0, 10]'), not the
    value it refused."""
    return re.sub(r"'[^']*'|\"[^\"]*\"", "'...'", message)


#: refused classes kept apart from their group: what the refusal echoes differs
ECHO_CLASSES = ('non_utf8', 'long_path')

#: (command, argument) -> the arguments without a converter that name a file or directory
#: the command reads (the files it writes are OUTPUTS); a test holds every argument whose
#: metavar names a file to one of the two tables
INPUTS = {(cmd, '--config') for cmd in ('analyze', 'validate', 'view', 'continue', 'spectrum',
                                        'identify', 'calibrate', 'monitor', 'sweep')} | {
    ('wind', 'file'), ('info', 'file'), ('replay', 'file'), ('view', 'file'),
    ('spectrum', 'file'), ('recover', 'bag'), ('identify', 'recording'),
    ('calibrate', 'recordings'), ('view', '--branch'), ('sweep', '--branch'),
    ('sweep', '--bridges')}
#: the classes that name nothing on disk (short relative names in the case's empty
#: directory, or a new name in an existing directory): one class for a path. What
#: differs for an output (a directory that is a link, read-only or full) is kept there.
ABSENT = {'input': ('huge_float', 'negative', 'nan', 'inf', 'subnormal', 'symlinked_dir',
                    'readonly_dir', 'full_disk', 'control_name'),
          'output': ('huge_float', 'negative', 'nan', 'inf', 'subnormal')}
#: for an argument that parses its text (a name, a pattern, a list): the hostile tree's
#: paths that are spelled alike (TREE/word, TREE/word/new.out)
SAME_TEXT = (('fifo', 'directory'), ('symlinked_dir', 'readonly_dir', 'full_disk'))
#: metavars that name a file: such an argument must be in INPUTS or OUTPUTS
FILE_METAVARS = ('FILE', 'DIR', 'PATH', 'OUT', 'BAG', 'RECORDING', 'JSON')


def argument_kind(action: argparse.Action, slot: tuple[str, str] | None) -> str:
    """'converted' (argparse converts the value), 'input', 'output' or 'text'."""
    if action.type is not None or action.choices is not None:
        return 'converted'
    if slot in INPUTS:
        return 'input'
    if slot in OUTPUTS:
        return 'output'
    return 'text'


def class_key(action: argparse.Action, cls: str, slot: tuple[str, str] | None = None):
    """Two classes with the same key take the same path for this argument (``slot``:
    (command, argument label), which says whether it is a file the command reads or
    writes)."""
    kind = argument_kind(action, slot)
    if kind == 'converted':
        outcome = conversion(action, VALUE_CLASSES[cls])
        return cls if outcome[0] == REFUSED and cls in ECHO_CLASSES else outcome
    if kind in ABSENT and cls in ABSENT[kind]:
        return 'names nothing on disk'
    if kind == 'text':
        for alike in SAME_TEXT:
            if cls in alike:
                return alike[0]
    return cls


def distinct_cases(cases):
    """The first case of each (command, argument slot, class key)."""
    kept, seen = [], set()
    for c in cases:
        cid, cmd, label, cls, argv, action = c
        key = (cmd, argv[1] if cmd == 'wind' else '', label,
               class_key(action, cls, (cmd, label)))
        if key not in seen:
            seen.add(key)
            kept.append(c)
    return kept


def generated_cases():
    """[(case id, command, argument label, class, argv)]: one case per argument and
    class of value that can behave differently."""
    return [c[:5] for c in distinct_cases(all_cases())]


def census(cases) -> tuple[dict[str, int], dict[str, int]]:
    by_cmd: dict[str, int] = {}
    by_cls: dict[str, int] = {}
    for _, cmd, _, cls, _ in cases:
        by_cmd[cmd] = by_cmd.get(cmd, 0) + 1
        by_cls[cls] = by_cls.get(cls, 0) + 1
    return by_cmd, by_cls


# --- the files the placeholders name ------------------------------------------------------
def make_hostile_tree(d: Path, stack: contextlib.ExitStack) -> tuple[dict[str, str], bool]:
    """The files of the placeholders in ``d``: (placeholder -> path, whether the read-only
    and full directories are real tmpfs mounts). The mounts are undone by ``stack``."""
    d.mkdir(parents=True, exist_ok=True)
    return _make_tree(d, stack)


def _make_tree(d: Path, stack: contextlib.ExitStack) -> tuple[dict[str, str], bool]:
    from support.disk import fill, small_disk
    from tests.hostile import write_good_bag

    f: dict[str, str] = {}
    os.mkfifo(d / 'fifo')
    f['fifo'] = str(d / 'fifo')
    (d / 'dir').mkdir()
    f['dir'] = str(d / 'dir')
    (d / 'existing.txt').write_text('an existing file: must stay as it is\n')
    f['existing'] = str(d / 'existing.txt')
    os.symlink(d / 'existing.txt', d / 'link_to_existing')
    f['link_to_existing'] = str(d / 'link_to_existing')
    (d / 'real').mkdir()
    os.symlink(d / 'real', d / 'linkdir')
    f['linkdir'] = str(d / 'linkdir')
    ro = d / 'rodir'
    # root ignores permission bits: a read-only mount where allowed, else mode 555
    mounted = stack.enter_context(small_disk(ro, '64k', read_only=True)) == 'tmpfs'
    if not mounted:
        ro.chmod(0o555)
    f['rodir'] = str(ro)
    full = d / 'full'
    if stack.enter_context(small_disk(full, '16k')) == 'tmpfs':
        fill(full)  # every later write there fails with ENOSPC
    f['full'] = str(full)
    (d / 'wind.csv').write_text('time,speed\n0,20\n1,30\n2,25\n')
    f['wind_csv'] = str(d / 'wind.csv')
    f['good_bag'] = str(write_good_bag(d / 'good_bag', n=30))
    return f, mounted


def snapshot(d: Path) -> dict[str, tuple]:
    """What 'existing files untouched' compares: every entry under ``d`` (links not
    followed; the bag's and the sentinels' contents by size and mtime and bytes)."""
    out = {}
    for root, dirs, files in os.walk(d):
        for name in dirs + files:
            p = Path(root) / name
            st = os.lstat(p)
            data = b''
            if p.is_file() and not p.is_symlink() and st.st_size < 1 << 16 \
                    and name != 'filler':
                data = p.read_bytes()
            out[str(p)] = (st.st_mode, st.st_size, st.st_mtime_ns, data)
        dirs[:] = [x for x in dirs if not os.path.islink(Path(root) / x)]
    return out


# --- what an output option must refuse ------------------------------------------------------
#: (command, option) -> 'file' or 'dir': the arguments a command writes to. The general
#: checks hold for every case; these must also be refused (exit 2) for the classes below.
OUTPUTS = {
    ('continue', '--json'): 'file', ('continue', '--csv'): 'file',
    ('continue', '--png'): 'file', ('view', '--save'): 'file', ('demo', '--report'): 'file',
    ('sweep', '--out'): 'dir', ('validate', '--out'): 'dir', ('demo', '--out'): 'dir',
    ('record', '--output'): 'dir', ('recover', '--output'): 'dir',
    ('demo', '--save'): 'file', ('run', '--save'): 'file', ('identify', '--json'): 'file',
    ('identify', '--csv'): 'file', ('identify', '--png'): 'file',
    ('monitor', '--json'): 'file', ('monitor', '--save'): 'file',
    ('calibrate', '--json'): 'file', ('calibrate', '--out'): 'file',
    ('calibrate', '--png'): 'file',
}
REFUSED_FOR_OUTPUT = {
    'file': {'empty', 'non_utf8', 'long_name', 'long_path', 'fifo', 'device', 'symlink',
             'symlinked_dir', 'directory', 'existing', 'control_name'},
    'dir': {'empty', 'non_utf8', 'long_name', 'long_path', 'fifo', 'device', 'symlink',
            'symlinked_dir', 'existing', 'control_name'},
}
OUTPUT_NAMES = ('--out', '--output', '--save', '--json', '--csv', '--png', '--report')


def must_refuse(cmd: str, label: str, cls: str) -> bool:
    kind = OUTPUTS.get((cmd, label))
    return kind is not None and cls in REFUSED_FOR_OUTPUT[kind]
