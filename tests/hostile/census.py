"""Print the hostile tiers' case counts: the generated tier per command, per value class
and per kind of argument, the crafted files per format, (the seeded tier,
tests/test_hostile.py, counts its own).

    ./run.sh python -m tests.hostile.census            the counts
    ./run.sh python -m tests.hostile.census --verify   also run the whole product (every
        argument x every class, in process, checking only: about 20 s of a core) and
        check that the cases merged into one (tests/hostile/generate.py, class_key)
        give one outcome: the same exit status and the same error line, the value
        itself (as typed and as the tree's path) left out of the line
"""
from __future__ import annotations

import sys


def _outcomes(full):
    """{case id: (exit status, error line with the value left out)} of every case of the
    full product, run as the tier runs them (in process, BRIDGE_SIM_CHECK_ONLY=1, each in
    an empty directory of its own)."""
    import contextlib
    import os
    import re
    import tempfile
    from pathlib import Path

    from bridge_sim.io.work import CHECK_ONLY_ENV

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/support
    from tests.hostile.generate import VALUE_CLASSES, make_hostile_tree
    from tests.hostile.harness import run_in_process

    os.environ[CHECK_ONLY_ENV] = '1'
    out = {}
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        # a tree under a path shaped as pytest's (its '-' is what a name check refuses)
        files, _ = make_hostile_tree(Path(tmp) / 'pytest-of-census' / 'hostile_generated0',
                                     stack)
        here = os.getcwd()
        for k, (cid, _, _, cls, argv, _) in enumerate(full):
            scratch = Path(tmp) / f'case{k}'
            scratch.mkdir()
            names = dict(files, scratch=str(scratch))

            def fill(a, names=names):
                return re.sub(r'\{(\w+)\}', lambda m: names.get(m.group(1), m.group(0)), a)

            os.chdir(scratch)
            try:
                rc, _, err = run_in_process([fill(a) for a in argv])
            finally:
                os.chdir(here)
            line = ([ln for ln in err.splitlines() if ': error: ' in ln] or [''])[-1]
            out[cid] = (rc, line, (fill(VALUE_CLASSES[cls]), VALUE_CLASSES[cls]))
    return out


def _without_value(line: str, values) -> str:
    """An error line with the value it echoes (as typed or as the tree's path; whole
    words only), what it quotes and what it counts (a name's bytes) left out."""
    import re

    from tests.hostile.generate import refusal_pattern

    for v in sorted(set(values), key=len, reverse=True):
        # as typed, escaped, or as an error line folds it (whitespace joined, controls
        # escaped: a name with a newline and an ESC, the control_name class)
        for form in {repr(v)[1:-1], v, repr(' '.join(v.split()))[1:-1]}:
            if form:
                line = re.sub(r'(?<![\w])' + re.escape(form) + r'(?![\w])', '<value>', line)
    return re.sub(r'\d+', '<n>', refusal_pattern(line))


def verify(full) -> int:
    """The number of merged groups whose cases had more than one outcome (printed)."""
    from tests.hostile.generate import class_key

    outcomes = _outcomes(full)
    groups: dict = {}
    for cid, cmd, label, cls, argv, action in full:
        key = (cmd, argv[1] if cmd == 'wind' else '', label,
               class_key(action, cls, (cmd, label)))
        groups.setdefault(key, []).append(cid)
    bad = 0
    for key, cids in groups.items():
        # the same converted value: the same line (what it prints is the command's own)
        same = isinstance(key[3], tuple) and key[3][0] == 'accepted'
        seen = {(rc, line if same else _without_value(line, values))
                for rc, line, values in (outcomes[c] for c in cids)}
        if len(seen) > 1:
            bad += 1
            print(f'{key}: {len(seen)} outcomes: {sorted(map(str, seen))[:3]}')
    merged = sum(len(c) > 1 for c in groups.values())
    print(f'verify: {len(full)} cases run, {merged} merged groups, {bad} with more than '
          'one outcome')
    return bad


def main(argv=None) -> int:
    from tests.hostile.crafted import crafted_cases
    from tests.hostile.generate import (
        VALUE_CLASSES,
        all_cases,
        argument_kind,
        census,
        generated_cases,
    )

    argv = sys.argv[1:] if argv is None else argv
    cases = generated_cases()
    full = all_cases()
    by_cmd, by_cls = census(cases)
    print(f'generated tier: {len(cases)} distinct cases of {len(full)} = '
          f'{len(full) // len(VALUE_CLASSES)} argument slots (each wind profile counted '
          f'apart) x {len(VALUE_CLASSES)} value classes')
    print('| command | cases |\n| --- | ---: |')
    for k, v in by_cmd.items():
        print(f'| {k} | {v} |')
    print('\n| value class | cases |\n| --- | ---: |')
    for k, v in by_cls.items():
        print(f'| {k} | {v} |')
    kept = {c[0] for c in cases}
    kinds: dict[str, list[int]] = {}
    for cid, cmd, label, _, _, action in full:
        row = kinds.setdefault(argument_kind(action, (cmd, label)), [0, 0])
        row[0] += 1
        row[1] += cid in kept
    print('\n| kind of argument | cases of the product | distinct |\n| --- | ---: | ---: |')
    for k, (n, d) in kinds.items():
        print(f'| {k} | {n} | {d} |')
    crafted = crafted_cases()
    fmts: dict[str, int] = {}
    for c in crafted:
        fmts[c[1]] = fmts.get(c[1], 0) + 1
    print(f'\ncrafted files: {len(crafted)} cases ' + ', '.join(f'{k} {v}' for k, v in
                                                              fmts.items())
          + '; plus 16 damaged sweep cache chunks (tests/test_hostile_files.py)')
    print(f'total generated and crafted: {len(cases) + len(crafted) + 16} (the seeded tier, '
          'tests/test_hostile.py, adds its own)')
    if '--verify' in argv:
        return 1 if verify(full) else 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
