"""The hostile tier (issue 12): a seeded fuzz loop over every command and the bag reader.

Each case is a generated hostile input (tests/hostile: wrong types, NaN/inf/1e308/-0.0/
subnormals, empty strings, huge integers, bad ROS names, missing/binary/non-UTF-8/FIFO/
directory/symlink/device files, MCAP bags written by BagWriter and then truncated, flipped,
zeroed or garbled, damaged metadata). Every case must end in one of two ways:

- success (exit 0), with sane output where there is output to check (a wind dry run
  prints only finite speeds in [0, 200] m/s);
- refusal: exit 2, exactly one ``bridge-sim CMD: error: ...`` line (argparse's usage
  lines may precede it), at most 600 characters, and no traceback.

Anything else fails: a traceback, another exit code, or a hang (an in-process case gets
10 s, a subprocess 30 s). Argument cases run in process through
``bridge_sim.cli.main.main(argv)`` (stdout/stderr captured, SystemExit caught) where no
ROS node can start, and so do the node's start-up refusals (run --ros-args: rclpy in this
process, the stderr descriptor read too); the commands that start a node that runs or
publishes (record, replay, wind without --dry-run) run as a handful of subprocesses. A
case that fails because of another owner's module is marked ``xfail(strict=True)`` naming
the owner and the defect.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import random
import re
import signal
import subprocess
import sys
import traceback
from pathlib import Path

import pytest

from tests.hostile import (
    BAD_FILES,
    INVALID_NUMBERS,
    NAMES,
    NUMBERS,
    SEED,
    damaged_bag_names,
    make_damaged_bags,
    make_files,
)
from tests.hostile.harness import (
    INPROC_TIMEOUT_S,
    MAX_ERROR_LINE,
    Hang,
    _is_refusal,
    _on_alarm,
    run_in_process,
)

pytestmark = pytest.mark.slow

EXE = str(Path(sys.prefix) / 'bin' / 'bridge-sim')
N_BAGS = 16
SUBPROC_TIMEOUT_S = 30

# case id -> reason: cases that fail because of a module this tier's owner does not own.
# Empty: the twelve found so far (validate --out symlinks and --dt 1e-300/5e-324, unbounded
# echoes in analyze/validate/view, view --trail 1e308 / --namespace, decode of bad CDR,
# replay of unpublishable CDR, record --progress 1e308 / non-UTF-8 --topics, replay
# --start-offset 1e308) were fixed by their owners (f01adde, 3464828, 2d8a09e).
XFAIL: dict[str, str] = {}


# --- the cases ------------------------------------------------------------------------------
WIND = {  # profile -> (positional values, profile options)
    'constant': (['30'], []),
    'ramp': (['20', '40', '2'], []),
    'steps': (['30', '36'], ['--hold', '1']),
    'triangle': (['20', '40', '1', '1'], []),
    'sine': (['30', '4', '1'], []),
    'gusty': (['36'], ['--intensity', '0.1', '--seed', '7', '--length-scale', '150']),
    'csv': (['{csv_good}'], []),
}
WIND_COMMON = ['--rate', '10', '--duration', '2', '--time-scale', '1', '--namespace', '/']
DEMO_NUMERIC = ['--low', '--high', '--rise', '--fall', '--real-time-factor',
                '--initial-amplitude', '--n-intervals']


def _value_slots(tokens: list[str]) -> list[int]:
    """Indices of the values in ``tokens`` (positionals and each option's value)."""
    return [i for i, t in enumerate(tokens) if not t.startswith('--')]


def wind_cases(rng: random.Random, n: int):
    for k in range(n):
        profile = rng.choice(sorted(WIND))
        pos, opts = WIND[profile]
        tokens = pos + opts + WIND_COMMON
        for _ in range(rng.choice([1, 1, 2])):  # one or two hostile values
            i = rng.choice(_value_slots(tokens))
            before = tokens[i - 1] if i else ''
            if before == '--namespace':
                tokens[i] = rng.choice(NAMES)
            elif profile == 'csv' and i == 0:
                tokens[i] = '{' + rng.choice(BAD_FILES) + '}'
            else:
                tokens[i] = rng.choice(NUMBERS)
        yield f'wind-{k:03d}-{profile}', ['wind', profile, *tokens, '--dry-run'], 'any'
    for f in BAD_FILES:  # a valid CSV under a non-UTF-8 name must simply work
        yield f'wind-csv-{f}', ['wind', 'csv', '{' + f + '}', '--dry-run'], \
            'any' if f == 'nonutf8_name' else 'refuse'


def demo_cases(rng: random.Random, n: int):
    for k in range(n):
        if k % 3 == 2:
            flag = rng.choice(['--out', '--report'])
            bad = {'--out': ['devnull', 'devzero', 'binary', 'dangling', 'loop', 'fifo',
                             'empty'],
                   '--report': ['dir', 'fifo', 'devnull', 'dangling', 'loop', 'binary',
                                'missing_parent']}[flag]
            argv = ['demo', flag, '{' + rng.choice(bad) + '}']
        else:
            argv = ['demo', rng.choice(DEMO_NUMERIC), rng.choice(INVALID_NUMBERS)]
        yield f'demo-{k:03d}', argv, 'refuse'


def analyze_validate_cases(rng: random.Random):
    for k, v in enumerate(rng.sample(NUMBERS, 12)):
        yield f'analyze-modes-{k:02d}', ['analyze', '--modes', v], 'any'
    for f in BAD_FILES:
        yield f'analyze-config-{f}', ['analyze', '--config', '{' + f + '}'], 'refuse'
        yield f'validate-config-{f}', ['validate', '--quick', '--config', '{' + f + '}'], \
            'refuse'
    for flag in ('--n-intervals', '--dt'):
        for k, v in enumerate(rng.sample(INVALID_NUMBERS, 6)):
            yield f'validate{flag[1:]}-{k:02d}', ['validate', '--quick', flag, v], 'refuse'
    for f in ('devnull', 'binary', 'fifo', 'dangling', 'loop'):
        yield f'validate-out-{f}', ['validate', '--quick', '--out', '{' + f + '}'], 'refuse'


def file_command_cases(rng: random.Random):
    for f in BAD_FILES:
        yield f'info-{f}', ['info', '{' + f + '}'], 'refuse'
        yield f'info-check-{f}', ['info', '--check', '{' + f + '}'], 'refuse'
        yield f'view-{f}', ['view', '{' + f + '}', '--save', '{out}/v.rrd', '--force'], 'refuse'
    for k, v in enumerate(rng.sample(NUMBERS, 3)):
        yield f'view-exaggeration-{k}', ['view', '{good_zstd}', '--exaggeration', v, '--save',
                                         f'{{out}}/x{k}.rrd'], 'any'
    for k, v in enumerate(rng.sample(NUMBERS, 2)):
        yield f'view-trail-{k}', ['view', '{good_zstd}', '--trail', v, '--save',
                                  f'{{out}}/t{k}.rrd'], 'any'
    for name, kind in damaged_bag_names(N_BAGS):
        ph = '{' + name + '}'
        yield f'{name}-{kind}-info', ['info', ph], 'any'
        yield f'{name}-{kind}-check', ['info', '--check', ph], 'any'
        yield f'{name}-{kind}-reader', ['@reader', ph], 'any'
        if int(name[3:]) < 4:
            yield f'{name}-{kind}-view', ['view', ph, '--save', f'{{out}}/{name}.rrd'], 'any'


# targeted: values the seeded sampling may miss for options of other owners
TARGETED_CASES = [
    ('validate-dt-5e-324', ['validate', '--quick', '--dt', '5e-324'], 'refuse'),
    ('validate-dt-1e-300', ['validate', '--quick', '--dt', '1e-300'], 'refuse'),
    ('validate-n-intervals-huge', ['validate', '--quick', '--n-intervals', '9' * 5000],
     'refuse'),
    ('analyze-modes-huge', ['analyze', '--modes', '9' * 5000], 'refuse'),
    ('view-port-huge', ['view', '{good_zstd}', '--port', '9' * 5000, '--save', '{out}/p.rrd'],
     'refuse'),
    ('view-namespace-bad-ns', ['view', '{good_zstd}', '--namespace', 'bad ns', '--save',
                               '{out}/n1.rrd'], 'refuse'),
    ('view-namespace-double-slash', ['view', '{good_zstd}', '--namespace', '/a//b', '--save',
                                     '{out}/n2.rrd'], 'refuse'),
    ('reader-garbage-cdr', ['@reader', '{garbage_cdr}'], 'any'),
    ('info-check-garbage-cdr', ['info', '--check', '{garbage_cdr}'], 'any'),
    ('view-garbage-cdr', ['view', '{garbage_cdr}', '--save', '{out}/g.rrd'], 'any'),
    ('wind-gusty-seed-negative', ['wind', 'gusty', '30', '--seed', '-1', '--dry-run'],
     'refuse'),
    ('wind-csv-time-1e308', ['wind', 'csv', '{csv_time_huge}', '--dry-run'], 'refuse'),
    ('wind-namespace-bad-ns', ['wind', 'constant', '30', '--namespace', 'bad ns',
                               '--duration', '1', '--dry-run'], 'refuse'),
]

SUBPROCESS_CASES = [
    ('sub-record-duration-inf', ['record', '--duration', 'inf'], 'refuse'),
    ('sub-record-bad-ns', ['record', '--namespace', 'bad ns', '--duration', '1'], 'refuse'),
    ('sub-record-bad-topic', ['record', '--topics', 'bad topic', '--duration', '1'], 'refuse'),
    ('sub-record-empty-out', ['record', '-o', '', '--duration', '1'], 'refuse'),
    ('sub-record-progress-huge', ['record', '--progress', '1e308', '--duration', '0.5'],
     'any'),
    ('sub-record-topic-non-utf8', ['record', '--topics', '\udcff', '--duration', '0.5'],
     'refuse'),
    ('sub-replay-start-offset-huge', ['replay', '{good_zstd}', '--rate', '100',
                                      '--start-offset', '1e308', '--wait', '0'], 'any'),
    ('sub-replay-rate-tiny', ['replay', '--rate', '1e-300', '{good_zstd}'], 'refuse'),
    ('sub-replay-fifo', ['replay', '{fifo}'], 'refuse'),
    ('sub-replay-damaged', ['replay', '{bag00}', '--rate', '100', '--wait', '0'], 'any'),
    ('sub-replay-garbage-cdr', ['replay', '{garbage_cdr}', '--rate', '100', '--wait', '0'],
     'any'),
    ('sub-wind-bad-ns', ['wind', 'constant', '30', '--namespace', 'bad ns'], 'refuse'),
    ('sub-wind-malformed-ros-args', ['wind', 'constant', '30', '--ros-args', '-p'], 'refuse'),
    ('sub-wind-options-after-ros-args', ['wind', 'constant', '30', '--ros-args', '--quiet'],
     'refuse'),
]

# The node's start-up refusals: rclpy and the node in this process, with what rcl writes
# to the stderr descriptor judged too (capfd); `bridge-sim run` across the process boundary
# is tests/test_ros_interop.py's console-script case.
ROS_INPROC_CASES = [
    ('ros-run-n-intervals', ['run', '--ros-args', '-p', 'n_intervals:=3'], 'refuse'),
    ('ros-run-initial-mode', ['run', '--ros-args', '-p', 'initial_mode:=s100000'], 'refuse'),
    ('ros-run-malformed-ros-args', ['run', '--ros-args', '-p'], 'refuse'),
]


def all_cases():
    rng = random.Random(SEED)
    cases = [(i, a, e, 'inproc') for i, a, e in wind_cases(rng, 100)]
    cases += [(i, a, e, 'inproc') for i, a, e in demo_cases(rng, 30)]
    cases += [(i, a, e, 'inproc') for i, a, e in analyze_validate_cases(rng)]
    cases += [(i, a, e, 'inproc') for i, a, e in file_command_cases(rng)]
    cases += [(i, a, e, 'inproc') for i, a, e in TARGETED_CASES]
    cases += [(i, a, e, 'subproc') for i, a, e in SUBPROCESS_CASES]
    cases += [(i, a, e, 'inproc-ros') for i, a, e in ROS_INPROC_CASES]
    return cases


CASES = all_cases()


def _param(case):
    cid, argv, expect, mode = case
    marks = [pytest.mark.ros] if mode in ('subproc', 'inproc-ros') else []
    if cid in XFAIL:
        marks.append(pytest.mark.xfail(strict=True, reason=XFAIL[cid]))
    return pytest.param(argv, expect, mode, id=cid, marks=marks)


# --- the harness ----------------------------------------------------------------------------
@pytest.fixture(scope='module')
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp('hostile')
    f = make_files(d / 'files')
    f['missing_parent'] = str(d / 'no-such-dir' / 'r.json')
    f.update(make_damaged_bags(d / 'bags', N_BAGS))
    (d / 'out').mkdir()
    f['out'] = str(d / 'out')
    return f


def _fill(argv, files):
    """Replace the ``{placeholder}``s that name generated files (other braces stay)."""
    return [re.sub(r'\{(\w+)\}', lambda m: files.get(m.group(1), m.group(0)), a)
            for a in argv]


def run_reader(path: str):
    """The bag reader API on ``path``: read (and decode) every message, then summarise."""
    from bridge_sim.failures import USER_ERRORS
    from msgs_adapter.mcap import read_messages, summarize

    err = io.StringIO()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, INPROC_TIMEOUT_S)
    try:
        for m in read_messages(path):
            m.decode()  # a corrupt value is data; a crash is not
        summarize(path, scan=True)
        rc = 0
    except USER_ERRORS as exc:
        rc = 2
        err.write(f'bridge-sim reader: error: {exc}\n')
    except Hang:
        rc = 'hang'
    except BaseException:  # noqa: BLE001
        rc = 'traceback'
        traceback.print_exc(file=err)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return rc, '', err.getvalue()


def check_outcome(argv, expect, rc, out, err, *, ros_logs=False, reading=False):
    shown = ' '.join(a if len(a) <= 60 else f'{a[:20]}...{a[-30:]}' for a in argv)[:400]
    if rc == 0 and expect == 'any':
        assert 'Traceback' not in err, f'{shown}: exit 0 with a traceback\n{err[-2000:]}'
        if argv[0] == 'wind':
            rows = out.split()[1:]
            speeds = [float(r.split(',')[1]) for r in rows]
            assert rows and all(math.isfinite(u) and 0.0 <= u <= 200.0 for u in speeds), \
                f'{shown}: the dry run printed a bad speed'
        return
    assert rc == 2, f'{shown}: ended with {rc!r} (expected {"0 or " if expect == "any" else ""}' \
                    f'2)\n{err[-3000:]}'
    problem = _is_refusal(err, ros_logs=ros_logs, reading=reading)
    assert problem is None, f'{shown}: refusal with {problem}\n{err[-3000:]}'


def _demo_precheck(argv):
    """A demo case must be refused by check_args, before anything starts: if the options
    pass, fail here rather than start a demo inside the test process."""
    from bridge_sim.cli import demo
    from bridge_sim.cli.main import build_parser
    from bridge_sim.errors import BridgeSimError

    with contextlib.redirect_stderr(io.StringIO()):
        try:
            args = build_parser('demo').parse_args(argv)
        except SystemExit:
            return
    try:
        demo.check_args(args)
    except BridgeSimError:
        return
    pytest.fail(f'demo accepted {argv}: it would start a whole demo')


def _wind_precheck(argv):
    from bridge_sim.cli.main import build_parser

    with contextlib.redirect_stderr(io.StringIO()):
        try:
            args = build_parser('wind').parse_args(argv)
        except SystemExit:
            return
    assert args.dry_run, f'unsafe generated case (would publish): {argv}'


@pytest.mark.parametrize('argv, expect, mode', [_param(c) for c in CASES])
def test_hostile(argv, expect, mode, files, subprocess_env, request):
    reading = any(re.fullmatch(r'\{bag\d+\}', a) for a in argv)  # a damaged recording
    argv = _fill(argv, files)
    if mode == 'subproc':
        try:
            p = subprocess.run([EXE, *argv], env=subprocess_env, capture_output=True,
                               text=True, errors='backslashreplace',
                               timeout=SUBPROC_TIMEOUT_S)
            rc, out, err = p.returncode, p.stdout, p.stderr
        except subprocess.TimeoutExpired as exc:
            rc, out, err = 'hang', '', str(exc.stderr or '')
        check_outcome(argv, expect, rc, out, err, ros_logs=True, reading=reading)
        return
    if mode == 'inproc-ros':
        capfd = request.getfixturevalue('capfd')
        rc, out, err = run_in_process(argv)
        check_outcome(argv, expect, rc, out, err + capfd.readouterr().err, ros_logs=True,
                      reading=reading)
        return
    if argv[0] == '@reader':
        rc, out, err = run_reader(argv[1])
    else:
        if argv[0] == 'demo':
            _demo_precheck(argv)
        elif argv[0] == 'wind':
            _wind_precheck(argv)
        rc, out, err = run_in_process(argv)
    check_outcome(argv, expect, rc, out, err, reading=reading)


def test_the_tier_is_big_enough_and_covers_every_command():
    from bridge_sim.cli.main import COMMANDS

    assert len(CASES) >= 200
    covered = {a[0] for _, a, _, _ in CASES}
    # every command that reads user input (help-only differences aside)
    for name in ('wind', 'demo', 'analyze', 'validate', 'info', 'view', 'record', 'replay',
                 'run'):
        assert name in COMMANDS and name in covered, name
    assert '@reader' in covered
    assert len({c[0] for c in CASES}) == len(CASES)  # unique ids
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def test_the_checker_itself_rejects_what_it_must():
    """The tier's verdicts can fail: tracebacks, several or long error lines, stray output,
    other exit codes and hangs are all rejected."""
    usage = 'usage: bridge-sim wind [-h]\n'
    good = usage + 'bridge-sim wind: error: argument --rate: must be in [0.01, 10000] Hz\n'
    assert _is_refusal(good, ros_logs=False) is None
    bad = {
        'Traceback (most recent call last):\n  File "x"\nValueError: x\n': 'a traceback',
        usage: '0 error lines',
        good + 'bridge-sim wind: error: again\n': '2 error lines',
        'wind: error: x\n': 'does not start with bridge-sim',
        'bridge-sim wind: error: ' + 'x' * MAX_ERROR_LINE + '\n': 'an error line of',
        good + 'some chatter\n': 'an extra line',
        '[ERROR] [rcl]: x\n' + good: 'an extra line',
    }
    for err, why in bad.items():
        assert why in (_is_refusal(err, ros_logs=False) or ''), err
    assert _is_refusal('[ERROR] [rcl]: x\n' + good, ros_logs=True) is None
    warned = 'bridge-sim view: warning: corrupt chunk at byte 9\n' + good
    assert 'an extra line' in _is_refusal(warned, ros_logs=False)
    assert _is_refusal(warned, ros_logs=False, reading=True) is None
    for rc in (1, 130, 'hang', 'traceback', None):
        with pytest.raises(AssertionError):
            check_outcome(['info', 'x'], 'any', rc, '', good)
    with pytest.raises(AssertionError):  # a refusal where only a refusal is right: fine;
        check_outcome(['info', 'x'], 'refuse', 0, '', '')  # success there is not
    with pytest.raises(AssertionError, match='bad speed'):
        check_outcome(['wind', 'constant'], 'any', 0, 'time_s,speed_m_per_s\n0,nan\n', '')
    # the hang guard interrupts a blocking call (here: opening a FIFO nobody writes)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        fifo = Path(d) / 'f'
        os.mkfifo(fifo)
        old = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        try:
            with pytest.raises(Hang):
                open(fifo).close()
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
