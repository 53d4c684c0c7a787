"""The generated hostile tier (issue 22): every option and positional of every command
(tests/hostile/generate.py reads them from the argparse definitions) with every hostile
value class (empty, huge, negative, NaN, infinite, non-UTF-8, overlong name and path,
FIFO, device, symlink, symlinked directory, directory, existing file, read-only
directory, full disk: a tmpfs where the machine allows mounting) that can behave
differently there (issue 28: values that an argument's converter refuses alike, or turns
into the same value, are one case; generate.py says how).

Each case runs the command in this process with BRIDGE_SIM_CHECK_ONLY=1, so a command
line that passes every check stops before any work (exit 0). Each case must show: no
traceback, no hang (10 s), an exit status of 0, 1, 2 or 130, exactly one error line of
at most 600 characters when it fails (none when it passes), and every existing file of
the hostile tree untouched (nothing created, changed or removed there either: checking
writes nothing). No expected failures: ``XFAIL`` is empty and must stay so.
"""
from __future__ import annotations

import contextlib
import re

import pytest

from bridge_sim.io.work import CHECK_ONLY_ENV
from tests.hostile.generate import (
    ABSENT,
    FILE_METAVARS,
    INPUTS,
    OUTPUT_NAMES,
    OUTPUTS,
    REFUSED,
    SAME_TEXT,
    VALUE_CLASSES,
    all_cases,
    argument_kind,
    census,
    class_key,
    conversion,
    generated_cases,
    make_hostile_tree,
    must_refuse,
    snapshot,
)
from tests.hostile.harness import MAX_ERROR_LINE, judge, run_in_process

pytestmark = pytest.mark.slow

CASES = generated_cases()
XFAIL: dict[str, str] = {}


@pytest.fixture(scope='module')
def tree(tmp_path_factory):
    base = tmp_path_factory.mktemp('hostile_generated')
    with contextlib.ExitStack() as stack:
        files, mounted = make_hostile_tree(base, stack)
        yield files, base, mounted


def _fill(argv, files):
    return [re.sub(r'\{(\w+)\}', lambda m: files.get(m.group(1), m.group(0)), a)
            for a in argv]


@pytest.mark.parametrize('cid, cmd, label, cls, argv',
                         [pytest.param(*c, id=c[0], marks=[pytest.mark.xfail(
                             strict=True, reason=XFAIL[c[0]])] if c[0] in XFAIL else [])
                          for c in CASES])
def test_generated_case(cid, cmd, label, cls, argv, tree, tmp_path, monkeypatch):
    files, base, _ = tree
    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    monkeypatch.chdir(tmp_path)  # a relative hostile name lands in the case's scratch dir
    argv = _fill(argv, dict(files, scratch=str(tmp_path)))
    before = snapshot(base)
    rc, out, err = run_in_process(argv)
    problem = judge(rc, err)
    shown = ' '.join(a if len(a) <= 60 else f'{a[:20]}...{a[-20:]}' for a in argv)[:300]
    assert problem is None, f'{shown}: {problem}\n{err[-2000:]}'
    forged = [ln for ln in (out + err).splitlines() if ln.startswith('bridge-sim: error: forged')
              or '\x1b' in ln or '\u202e' in ln]
    assert not forged, f'{shown}: a name printed raw: {forged[:2]}'
    if must_refuse(cmd, label, cls):  # an output path that breaks the file rules
        assert rc == 2, f'{shown}: an output of class {cls} was accepted (exit {rc})'
    after = snapshot(base)
    changed = sorted(set(before) ^ set(after) | {k for k in before if after.get(k) != before[k]})
    assert not changed, f'{shown}: touched {changed[:3]}'


def test_the_generated_tier_covers_every_command_argument_and_class():
    """Every command, every argument and every value class has its cases; a case left out
    has a kept twin (same argument, and a converter that treats both values alike); what
    an argument without a converter receives is never merged."""
    from bridge_sim.cli.main import COMMANDS

    full = all_cases()
    by_cmd, by_cls = census(CASES)
    assert set(by_cmd) == set(COMMANDS)  # a new command is in the tier without a case
    assert set(by_cls) == set(VALUE_CLASSES)
    assert len({c[0] for c in CASES}) == len(CASES)
    kept = {c[0] for c in CASES}
    slot = {}  # (command, argv[1] for wind, label) -> {class key: kept case ids}
    for cid, cmd, label, cls, argv, action in full:
        key = (cmd, argv[1] if cmd == 'wind' else '', label)
        slot.setdefault(key, {}).setdefault(class_key(action, cls, (cmd, label)),
                                            set()).add(cid)
    for key, groups in slot.items():
        for group in groups.values():
            assert len(group & kept) == 1, (key, group)  # one representative each
    # what stays apart for an argument without a converter: every class but the merged
    for cid, cmd, label, cls, _, action in full:
        kind = argument_kind(action, (cmd, label))
        merged = set(ABSENT.get(kind, ())) | (
            {c for alike in SAME_TEXT for c in alike} if kind == 'text' else set())
        if kind != 'converted' and cls not in merged:
            assert cid in kept, cid
    assert len(CASES) < len(full) and not XFAIL


def test_every_argument_that_names_a_file_is_a_path_to_the_tier():
    """An argument without a converter whose metavar or name says it is a file is in
    INPUTS or OUTPUTS (so a new one is never taken for text by mistake, nor text for a
    path: each entry exists and has no converter)."""
    slots = {}
    for _, cmd, label, _, _, action in all_cases():
        slots[(cmd, label)] = action
    for (cmd, label), a in slots.items():
        if argument_kind(a, (cmd, label)) != 'text':
            continue
        meta = a.metavar if isinstance(a.metavar, str) else ''
        named = meta.split('.')[0] in FILE_METAVARS or re.search(
            r'\.(ya?ml|json|rrd|csv|png|mcap)$', meta) is not None or a.dest in (
            'file', 'bag', 'recording', 'recordings', 'out', 'output', 'save')
        assert not named, f'{cmd} {label} ({meta or a.dest}): put it in INPUTS or OUTPUTS'
    for s in INPUTS | set(OUTPUTS):
        assert s in slots and argument_kind(slots[s], s) in ('input', 'output'), s


def test_the_converter_grouping_tells_outcomes_apart():
    """The rule that merges cases: the same converted value or refused by the same branch
    of the converter, with the echo classes apart; without a converter, a path's absent
    names and a text's alike spellings."""
    import argparse

    from bridge_sim.cli.common import integer, real

    num = argparse.Action(['--x'], 'x', type=real(0, 10))
    assert conversion(num, '') == conversion(num, '{fifo}')  # not a number: one branch
    assert conversion(num, '1e308') == conversion(num, 'inf')  # out of range: another
    assert conversion(num, '') != conversion(num, 'inf')
    assert {conversion(num, v)[0] for v in ('', '{fifo}', '1e308', 'inf')} == {REFUSED}
    assert conversion(num, '3') == ('accepted', '3.0') != conversion(num, '4')
    assert class_key(num, 'non_utf8') == 'non_utf8' and class_key(num, 'fifo')[0] == REFUSED
    big = argparse.Action(['--n'], 'n', type=int)
    assert conversion(big, '9' * 400) == ('accepted', '9' * 400)
    pick = argparse.Action(['--c'], 'c', choices=['a', 'b'])
    assert conversion(pick, 'a') != conversion(pick, 'z') and conversion(pick, 'z')[0] == REFUSED
    free = argparse.Action(['--f'], 'f')
    assert conversion(free, '{fifo}') is None and class_key(free, 'fifo') == 'fifo'
    # a path: what names nothing is one class; an input and an output differ on the rest
    inp, out = ('analyze', '--config'), ('validate', '--out')
    assert class_key(free, 'nan', inp) == class_key(free, 'readonly_dir', inp)
    assert class_key(free, 'nan', out) != class_key(free, 'readonly_dir', out)
    assert class_key(free, 'fifo', inp) != class_key(free, 'directory', inp)
    # text: the tree's paths spelled alike are one class, a name and a number are not
    assert class_key(free, 'fifo') == class_key(free, 'directory') != class_key(free, 'device')
    assert class_key(free, 'nan') != class_key(free, 'negative')
    assert integer(0, 5)('3') == 3  # the converters the tier relies on are the CLI's own


def test_every_output_option_is_held_to_the_file_rules():
    """An option with an output's name in any command is in OUTPUTS (so the stricter
    expectation covers a new one), and each entry of OUTPUTS exists."""
    labels = {(c[1], c[2]) for c in CASES}
    named = {(cmd, lab) for cmd, lab in labels if lab in OUTPUT_NAMES}
    assert named - set(OUTPUTS) == set(), named - set(OUTPUTS)
    assert set(OUTPUTS) <= labels, set(OUTPUTS) - labels


def test_the_judge_rejects_what_it_must():
    good = 'usage: bridge-sim x\nbridge-sim x: error: --y: bad\n'
    assert judge(2, good) is None and judge(0, '') is None
    for rc, err in ((-15, ''), ('hang', ''), ('traceback', ''), (3, good),
                    (2, 'Traceback (most recent call last):\n'), (0, good),
                    (2, 'bridge-sim x: error: ' + 'e' * MAX_ERROR_LINE),
                    (2, good + good), (1, 'no error line\n')):
        assert judge(rc, err) is not None, (rc, err)


def test_the_tree_has_real_hostile_files(tree):
    import os
    import stat

    files, _, mounted = tree
    assert stat.S_ISFIFO(os.lstat(files['fifo']).st_mode)
    assert os.path.islink(files['link_to_existing']) and os.path.islink(files['linkdir'])
    if mounted:  # root: a read-only mount and a full one, as the classes promise
        with pytest.raises(OSError):
            open(os.path.join(files['rodir'], 'x'), 'w').close()
        with pytest.raises(OSError), open(os.path.join(files['full'], 'x'), 'wb') as fh:
            fh.write(b'\0' * 65536)
            fh.flush()
