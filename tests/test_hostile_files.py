"""Crafted files for every format that is read (issue 22): bridge files, wind CSVs,
branch JSONs and bridge lists given to every command that reads them (tests/hostile/
crafted.py; recordings: tests/test_hostile.py), and damaged sweep cache chunks given to
the cache. A crafted file is refused in one line (exit 2) before any work; a damaged
chunk is recomputed, and no member is ever missing."""
from __future__ import annotations

import io
import os
import re
import zipfile

import numpy as np
import pytest

from bridge_sim.io.work import CHECK_ONLY_ENV
from tests.hostile.crafted import crafted_cases
from tests.hostile.harness import judge, run_in_process

pytestmark = pytest.mark.slow

CASES = crafted_cases()


@pytest.fixture(scope='module')
def place(tmp_path_factory):
    from tests.hostile import write_good_bag

    d = tmp_path_factory.mktemp('crafted')
    os.mkfifo(d / 'fifo')
    (d / 'bad.yaml').write_text('span: -1\n')
    return d, str(write_good_bag(d / 'good_bag', n=30))


@pytest.mark.parametrize('cid, fmt, name, argv, data', [pytest.param(*c, id=c[0])
                                                        for c in CASES])
def test_crafted_file_is_refused_in_one_line(cid, fmt, name, argv, data, place, tmp_path,
                                             monkeypatch):
    d, bag = place
    f = d / f'{fmt}-{name}'
    if not f.exists():
        f.write_bytes(data)
    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    monkeypatch.chdir(tmp_path)
    subst = {'f': str(f), 'scratch': str(tmp_path), 'good_bag': bag}
    argv = [re.sub(r'\{(\w+)\}', lambda m: subst.get(m.group(1), m.group(0)), a) for a in argv]
    rc, out, err = run_in_process(argv)
    problem = judge(rc, err)
    assert problem is None, f'{cid}: {problem}\n{err[-2000:]}'
    assert rc == 2, f'{cid}: the crafted {fmt} file {name!r} was accepted (exit {rc})'


def test_every_crafted_format_reaches_every_reader():
    fmts = {c[1] for c in CASES}
    assert fmts == {'bridge', 'wind_csv', 'branch', 'bridge_list'}
    assert len(CASES) >= 150


# --- sweep cache chunks ---------------------------------------------------------------------
def _tiny_plan():
    from bridge_sim.ensemble.grid import Plan, variants_from_vary
    from bridge_sim.physics.model.params import BridgeParams

    return Plan((30.0, 40.0), (0.2, 1.0), tuple(variants_from_vary(BridgeParams(), [])),
                'critical', 8, 0.05, 60.0)


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _damaged_chunks(good: bytes, digest: str):
    z = np.load(io.BytesIO(good))
    cols = {k: z[k] for k in z.files}
    idx = cols['index']
    yield 'empty', b''
    yield 'truncated', good[: len(good) // 2]
    yield 'random', bytes(range(256)) * 8
    yield 'not_zip', b'PK\x03\x04' + b'\0' * 100
    yield 'wrong_digest', _npz(**dict(cols, digest=np.array('0' * 16)))
    yield 'index_out_of_range', _npz(**dict(cols, index=idx + 10**6))
    yield 'index_of_another_chunk', _npz(**dict(cols, index=idx[::-1].copy()))
    yield 'index_incomplete', _npz(**dict(cols, index=idx[:-1]))
    yield 'shape_2d', _npz(**dict(cols, amplitude_m=np.zeros((idx.size, 2))))
    yield 'float_index', _npz(**dict(cols, index=idx.astype(float)))
    yield 'string_outcome', _npz(**dict(cols, outcome=np.array(['rest'] * idx.size)))
    yield 'outcome_out_of_range', _npz(**dict(cols, outcome=np.full(idx.size, 99)))
    yield 'outcome_missing', _npz(**dict(cols, outcome=np.full(idx.size, 5)))  # MISSING
    yield 'column_missing', _npz(**{k: v for k, v in cols.items() if k != 'steps'})
    buf = io.BytesIO()
    np.savez(buf, **dict(cols, amplitude_m=np.array([{'x': 1}] * idx.size, dtype=object)))
    yield 'pickled_objects', buf.getvalue()
    yield 'huge_member', _zip_bomb_header(good)
    yield 'fifo', None


def _zip_bomb_header(good: bytes) -> bytes:
    """An npz whose member claims far more data than it holds (a truncated big array)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, 'w') as zf:
        hdr = b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (" \
            + str(10**9).encode() + b',), }'
        zf.writestr('amplitude_m.npy', hdr.ljust(128, b' ')[:127] + b'\n')
        zf.writestr('digest.npy', np.lib.format.header_data_from_array_1_0(np.array('x'))
                    .__repr__().encode())
    return buf.getvalue()


def test_damaged_cache_chunks_are_recomputed_and_no_member_is_missing(tmp_path, capsys):
    from bridge_sim.ensemble import execute
    from bridge_sim.ensemble.members import MISSING

    plan = _tiny_plan()
    ref = tmp_path / 'ref'
    cache = execute.Cache(ref, plan, 2)
    results, failed = execute.run_plan(plan, 2, cache, progress=False)
    assert not failed
    want = execute.assemble(plan, 2, results)
    good = cache.path(0).read_bytes()
    for name, data in _damaged_chunks(good, cache.digest):
        out = tmp_path / name
        c = execute.Cache(out, plan, 2).open()
        for k in range(1, 2):  # the other chunk is good
            c.path(k).write_bytes(cache.path(k).read_bytes())
        if data is None:
            os.mkfifo(c.path(0))
        else:
            c.path(0).write_bytes(data)
        assert c.load(0) is None, name  # refused (no hang on the FIFO), with a warning
        said = 'is not a regular file: set aside' if data is None else 'is damaged'
        assert f'cached chunk 00000.npz {said}' in capsys.readouterr().err, name
        res, failed = execute.run_plan(plan, 2, c, progress=False)
        cols = execute.assemble(plan, 2, res)
        assert not failed and not np.any(cols['outcome'] == MISSING), name
        for k in ('outcome', 'steps'):
            assert np.array_equal(cols[k], want[k]), (name, k)
        assert execute.Cache(out, plan, 2).load(0) is not None, name  # rewritten whole
