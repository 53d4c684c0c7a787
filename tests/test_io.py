"""bridge_sim.io: the one output path and the one input path (issue 22), on real files:
symlinks, FIFOs, devices, overlong and non-UTF-8 names, size and depth bounds, schema
checks, and atomic writes under a real write failure (a file-size limit, RLIMIT_FSIZE)."""
from __future__ import annotations

import json
import os
import resource
import signal
import threading

import pytest

from bridge_sim.errors import BridgeSimError
from bridge_sim.io import (
    InputError,
    OutputError,
    PathError,
    atomic_output,
    check_output_dir,
    check_output_file,
    read_json,
    read_text,
    read_yaml,
    write_file_atomic,
)


@pytest.fixture
def tree(tmp_path):
    (tmp_path / 'real').mkdir()
    os.symlink(tmp_path / 'real', tmp_path / 'linkdir')
    (tmp_path / 'old.txt').write_text('old')
    os.mkfifo(tmp_path / 'fifo')
    return tmp_path


def test_output_names_are_checked_for_length_and_encoding(tree):
    cases = {
        str(tree / ('a' * 256)): 'a name of 256 bytes',
        str(tree / ('é' * 128)): 'a name of 256 bytes',  # 128 characters, 256 bytes
        str(tree) + '/x' * 2100: 'more than the 4096',
        str(tree / os.fsdecode(b'\xff.json')): 'not UTF-8',
        str(tree / 'a\0b'): 'NUL',
        '   ': 'empty path',
    }
    for path, match in cases.items():
        with pytest.raises(PathError, match=match):
            check_output_file(path, '--json')
        with pytest.raises(PathError, match=match):
            check_output_dir(path, '--out', create=False)
    assert check_output_file(tree / ('a' * 255), '--json') == tree / ('a' * 255)


def test_no_output_through_a_symlinked_directory(tree):
    for path in (tree / 'linkdir' / 'new.json', tree / 'linkdir'):
        with pytest.raises(PathError, match='symbolic link'):
            check_output_file(path, '--json', force=True)
        with pytest.raises(PathError, match='symbolic link'):
            check_output_dir(path / 'sub', '--out')
    assert not any((tree / 'real').iterdir())


def test_output_suffix_is_checked_before_work(tree):
    with pytest.raises(PathError, match=r'must end in \.png'):
        check_output_file(tree / 'plot.pgn', '--png', suffixes=('.png',))
    assert check_output_file(tree / 'plot.PNG', '--png', suffixes=('.png',))


def _with_file_size_limit(limit, fn):
    """Run ``fn`` with RLIMIT_FSIZE = ``limit`` bytes (writes beyond it fail with EFBIG,
    as on a full disk); SIGXFSZ ignored so the failure is an OSError, not a kill."""
    old_lim = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_sig = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, old_lim[1]))
    try:
        return fn()
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, old_lim)
        signal.signal(signal.SIGXFSZ, old_sig)


def test_a_failed_write_leaves_nothing_partial_and_names_the_file(tree):
    target = tree / 'old.txt'
    with pytest.raises(OutputError, match=r'old\.txt.*cannot write.*nothing was written') as e:
        _with_file_size_limit(1000, lambda: write_file_atomic(target, 'x' * 5000, force=True))
    assert e.value.exit_code == 1  # the inputs were fine: a failure, not bad input
    assert len(str(e.value).splitlines()) == 1
    assert target.read_text() == 'old'
    assert sorted(p.name for p in tree.iterdir()) == ['fifo', 'linkdir', 'old.txt', 'real']


def test_an_interrupted_write_leaves_nothing(tree):
    with pytest.raises(KeyboardInterrupt), atomic_output(tree / 'new.png') as tmp:
        tmp.write_bytes(b'half')
        raise KeyboardInterrupt
    assert not (tree / 'new.png').exists()
    assert not [p for p in tree.iterdir() if '.part' in p.name]


def test_atomic_output_keeps_the_suffix_and_refuses_a_file_that_appeared(tree):
    with pytest.raises(OutputError, match='appeared while this command ran'), \
            atomic_output(tree / 'old.txt') as tmp:
        assert tmp.suffix == '.txt' and tmp.parent == tree
        tmp.write_text('new')
    assert (tree / 'old.txt').read_text() == 'old'


def test_inputs_refuse_fifo_device_directory_without_blocking(tree):
    result = {}

    def read_all():
        for p, match in ((tree / 'fifo', 'is a FIFO'), ('/dev/zero', 'is a device'),
                         (tree / 'real', 'is a directory'),
                         (tree / 'missing', 'does not exist')):
            with pytest.raises(InputError, match=match):
                read_text(p)
        result['ok'] = True

    t = threading.Thread(target=read_all, daemon=True)
    t.start()
    t.join(10)  # a blocking open of the FIFO would never return
    assert result.get('ok'), 'reading a FIFO or /dev/zero blocked or failed'


def test_input_size_depth_and_text_bounds(tree):
    f = tree / 'f'
    f.write_bytes(b'x' * 101)
    with pytest.raises(InputError, match='more than the 100 bytes'):
        read_text(f, max_bytes=100)
    f.write_bytes(b'a\0b')
    with pytest.raises(InputError, match='binary'):
        read_text(f)
    f.write_text('[' * 40 + ']' * 40)
    with pytest.raises(InputError, match='nested more than 32'):
        read_json(f)
    f.write_text('a: ' + '[' * 40 + ']' * 40)
    with pytest.raises(InputError, match='nested more than 32'):
        read_yaml(f)
    f.write_text('a: &x [1]\nb: *x\n')
    with pytest.raises(InputError, match='aliases'):
        read_yaml(f)
    f.write_text('{"a": NaN}')
    with pytest.raises(InputError, match='NaN is not a JSON number'):
        read_json(f)
    f.write_text(json.dumps({'a': [[1, 2]] * 3}))
    assert read_json(f) == {'a': [[1, 2]] * 3}


def test_every_io_error_is_a_bridge_sim_error():
    for cls in (InputError, OutputError, PathError):
        assert issubclass(cls, BridgeSimError)


def test_json_text_is_strict_json_whatever_the_numbers():
    """The monitor's topics and --json, identify --json and analyze --json are read by
    strict readers (JavaScript's JSON.parse, jq, our own io.input, which refuses the NaN
    and Infinity tokens): json_text writes every non-finite float as null, walks nested
    dicts, lists and tuples, and leaves finite numbers exact."""
    import json as _json
    import math as _math

    from bridge_sim.io.input import parse_json
    from bridge_sim.io.output import json_text
    doc = {'a': _math.nan, 'b': [1.5, _math.inf, (-_math.inf, 2)], 'c': {'d': 0.1 + 0.2},
           'e': 'nan', 'f': None, 'g': 7}
    text = json_text(doc, indent=1)
    assert 'NaN' not in text and 'Infinity' not in text
    back = _json.loads(text, parse_constant=lambda c: pytest.fail(f'{c} written'))
    assert back == {'a': None, 'b': [1.5, None, [None, 2]], 'c': {'d': 0.1 + 0.2},
                    'e': 'nan', 'f': None, 'g': 7}
    assert parse_json(text, 'doc') == back
