"""Issue 31.5 and 31.2 (time grids): stamps are read exactly (the start subtracted in
integer nanoseconds before any float, the rate from the median integer step), so one
record written with its time in seconds from 0, shifted by -1000 s, as epoch seconds and
as ISO 8601 date-times gives the same identification, bit for bit; a record whose time
grid would be mostly gap is refused before the grid is allocated."""
import datetime as dt
import json

import pytest

from bridge_sim.identification import prepare, read_csv
from bridge_sim.identification.synthetic import beam_shapes, modal_record
from support.cli import run_cli

FS = 20  # Hz: a step of 50 ms, written as exact decimals as loggers write them
EPOCH = 1_798_000_000  # s: 2026-12-23


def _stamp(i: int, form: str) -> str:
    cs = 5 * i  # centiseconds from the start
    if form == 'zero':
        return f'{cs // 100}.{cs % 100:02d}'
    if form == 'shifted':  # t - 1000 s
        v = cs - 100_000
        sign, v = ('-', -v) if v < 0 else ('', v)
        return f'{sign}{v // 100}.{v % 100:02d}'
    if form == 'epoch':
        return f'{EPOCH + cs // 100}.{cs % 100:02d}'
    start = dt.datetime.fromtimestamp(EPOCH, dt.UTC).replace(tzinfo=None)
    return (start + dt.timedelta(milliseconds=10 * cs)).isoformat(timespec='milliseconds')


@pytest.fixture(scope='module')
def copies(tmp_path_factory):
    """One 1200 s record of three modes on four channels, in four time formats."""
    y = modal_record([0.31, 0.57, 0.93], [0.012, 0.009, 0.015],
                     beam_shapes([0.2, 0.4, 0.6, 0.8], 3), FS, 1200, seed=4)
    d = tmp_path_factory.mktemp('origin')
    out = {}
    for form in ('zero', 'shifted', 'epoch', 'iso'):
        rows = ['time_s,a,b,c,d'] + [
            ','.join([_stamp(i, form)] + [repr(float(v)) for v in row])
            for i, row in enumerate(y)]
        out[form] = d / f'{form}.csv'
        out[form].write_text('\n'.join(rows) + '\n')
    return out


@pytest.mark.slow
def test_the_rate_is_exact_whatever_the_origin(copies):
    for form, path in copies.items():
        rec = prepare(read_csv(path))
        assert rec.fs == 20.0, (form, rec.fs)  # exactly: 1e9 / 50_000_000 ns
        assert rec.time_s[0] == 0.0 and len(rec.time_s) == 1200 * FS


@pytest.mark.slow
def test_identify_prints_the_users_times_and_the_same_modes(copies, tmp_path):
    """The same samples give the same modes in every time format, to the last bit (the
    exact tolerance: the same numbers enter the same arithmetic), over 600 s windows,
    through the command: the JSON's modes (frequency, damping, their stds, the shape at
    every channel, the model order: Mode.to_dict, floats written by repr, so equal JSON is
    equal bits) are equal; the window starts are in each file's own time (seconds,
    -1000 s, the epoch). The command runs the library's read_csv, prepare and
    identify_record: a second comparison of their Mode objects in this process was a
    duplicate of this one (issue 28.8)."""
    modes, starts = {}, {}
    for form, path in copies.items():
        js = tmp_path / f'{form}.json'
        r = run_cli('identify', path, '--window', '600', '--json', js)
        assert r.returncode == 0, r.stderr
        doc = json.loads(js.read_text())
        modes[form] = [w['modes'] for w in doc['windows']]
        starts[form] = [w['start_s'] for w in doc['windows']]
    assert len(modes['zero']) == 2 and all(modes['zero'])
    fields = {'frequency_hz', 'damping_ratio', 'frequency_std_hz', 'damping_ratio_std',
              'shape'}
    assert all(fields <= set(m) and m['damping_ratio_std'] is not None
               for w in modes['zero'] for m in w)
    for form in ('shifted', 'epoch', 'iso'):
        assert modes[form] == modes['zero'], form
    assert starts['zero'] == [0.0, 600.0] and starts['shifted'] == [-1000.0, -400.0]
    assert starts['epoch'] == [EPOCH, EPOCH + 600.0]


@pytest.mark.parametrize('far_s', [1e6, 1e9])
@pytest.mark.parametrize('command', ['identify', 'spectrum'])
def test_a_grid_that_is_mostly_gap_is_refused_before_allocation(tmp_path, far_s, command):
    """2000 rows at 20 Hz and one row at t = far_s: a grid of 2e7 or 2e10 samples (447 GiB
    at 1e9 s), 99.99 % gap: refused in one line naming the gap, nothing allocated."""
    y = modal_record([0.5], [0.01], beam_shapes([0.5], 1), FS, 100, seed=1)
    rows = ['time_s,a'] + [f'{i / FS!r},{float(y[i, 0])!r}' for i in range(len(y))]
    rows.append(f'{far_s!r},0.0')
    path = tmp_path / 'far.csv'
    path.write_text('\n'.join(rows) + '\n')
    r = run_cli(command, path)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    err = r.stderr.strip().splitlines()
    assert len(err) >= 1 and 'gap' in err[-1] and 'error' in err[-1], r.stderr
    assert 'filled by linear interpolation' not in r.stderr
