"""Real data rules of the identification: each bad input gets one clear line, and the rest
of the data is still used (issue 21)."""
import numpy as np
import pytest

from bridge_sim.identification import (
    IdentificationError,
    Record,
    identify_record,
    prepare,
    read_csv,
)
from bridge_sim.identification.synthetic import beam_shapes, modal_record

FS = 10.0
F3, Z3 = [0.35, 0.62, 1.10], [0.015, 0.012, 0.02]


def _record(T=1200.0, k=4, seed=0, wind=None):
    y = modal_record(F3, Z3, beam_shapes(np.linspace(0.15, 0.8, k), 3), FS, T, seed=seed)
    t = np.arange(len(y)) / FS
    names = tuple(f's{j}' for j in range(k))
    if wind is None:
        return Record(t, y, names)
    return Record(t, y, names, t.copy(), np.full(len(t), wind))


def _frequencies(rec, **kw):
    windows, notes = identify_record(prepare(rec, **kw), fmin_hz=0.2)
    return [m.frequency_hz for m in windows[0].modes], notes


def _found(freqs):
    return all(min(abs(f / f0 - 1) for f in freqs) < 0.01 for f0 in F3)


def _one_line(notes, *words):
    hits = [n for n in notes if all(w in n for w in words)]
    assert len(hits) == 1 and '\n' not in hits[0], notes
    return hits[0]


def test_a_channel_of_nan_is_dropped_by_name_and_the_rest_used():
    rec = _record()
    acc = rec.acc.copy()
    acc[:, 1] = np.nan
    p = prepare(Record(rec.time_s, acc, rec.channels))
    assert p.channels == ('s0', 's2', 's3')
    _one_line(p.notes, 'channel s1', 'NaN', 'dropped')
    assert _found(_frequencies(Record(rec.time_s, acc, rec.channels))[0])


def test_a_constant_channel_is_dropped_by_name():
    rec = _record()
    acc = rec.acc.copy()
    acc[:, 2] = 9.81  # a stuck sensor reading gravity
    p = prepare(Record(rec.time_s, acc, rec.channels))
    assert 's2' not in p.channels
    _one_line(p.notes, 'channel s2', 'constant', 'dropped')


def test_gaps_are_left_out_not_filled_and_the_modes_still_found():
    """Two gaps (NaN runs of 30 s and 12 s, and 200 dropped stamps): reported once each,
    the correlations skip them, the three modes are found within 1 %."""
    rec = _record()
    acc = rec.acc.copy()
    acc[3000:3300, 0] = np.nan
    acc[6000:6120, :] = np.nan
    keep = np.ones(len(rec.time_s), bool)
    keep[9000:9200] = False
    r2 = Record(rec.time_s[keep], acc[keep], rec.channels)
    p = prepare(r2)
    assert len(p.time_s) == len(rec.time_s)
    _one_line(p.notes, 'missing sample', 'gap')
    _one_line(p.notes, 'channel s0', 'NaN sample')
    freqs, _ = _frequencies(r2)
    assert _found(freqs)


def test_unsorted_and_repeated_times_are_fixed_with_a_note():
    rec = _record()
    rng = np.random.default_rng(0)
    order = rng.permutation(len(rec.time_s))
    t = np.concatenate([rec.time_s[order], rec.time_s[:5]])
    acc = np.concatenate([rec.acc[order], rec.acc[:5]])
    p = prepare(Record(t, acc, rec.channels))
    _one_line(p.notes, 'not sorted')
    _one_line(p.notes, 'repeated time')
    np.testing.assert_allclose(p.acc, rec.acc - rec.acc.mean(axis=0), atol=1e-12)


def test_uneven_samples_are_refused_with_the_reason_or_resampled():
    rec = _record(T=600)
    t = rec.time_s + np.random.default_rng(1).uniform(-0.3, 0.3, len(rec.time_s)) / FS
    t[0] = 0.0
    with pytest.raises(IdentificationError, match='not evenly spaced.*resample=True'):
        prepare(Record(t, rec.acc, rec.channels))
    p = prepare(Record(np.sort(t), rec.acc, rec.channels), resample=True)
    _one_line(p.notes, 'resampled by linear interpolation')
    # small jitter (5 % of a period) is snapped to the grid
    tj = rec.time_s + 0.005 * np.sin(np.arange(len(t)))
    _one_line(prepare(Record(tj, rec.acc, rec.channels)).notes, 'snapped')


def test_no_accelerometer_at_all_is_one_clear_error():
    rec = _record(T=100)
    with pytest.raises(IdentificationError, match='no usable accelerometer channel'):
        prepare(Record(rec.time_s, np.full_like(rec.acc, np.nan), rec.channels))
    with pytest.raises(IdentificationError, match='no accelerometer channel'):
        prepare(rec, channels=['nope'])


def test_a_short_tail_window_is_skipped_with_one_line_the_others_used():
    """A 30 s tail of 600 s windows is left out (issue 27 item 5), in one line."""
    rec = _record(T=1230.0)
    windows, notes = identify_record(prepare(rec), 600.0, fmin_hz=0.2)
    assert len(windows) == 2
    _one_line(notes, 'window 1200-1230 s', 'left out', 'tail of 5 % of a window')


def test_wind_missing_or_nan_is_said_and_windows_kept():
    rec = _record(T=1200.0, wind=20.0)
    wv = rec.wind_m_per_s.copy()
    wv[: len(wv) // 2 + 10] = np.nan  # the first window has no valid reading
    r = Record(rec.time_s, rec.acc, rec.channels, rec.wind_time_s, wv)
    p = prepare(r)
    _one_line(p.notes, 'wind', 'NaN')
    windows, notes = identify_record(p, 600.0, fmin_hz=0.2)
    assert [w.wind_m_per_s for w in windows] == [None, 20.0]
    _one_line(notes, 'window 0-600 s', 'no wind reading')
    assert windows[0].modes  # still identified


def test_csv_with_a_text_column_and_bad_cells(tmp_path):
    rec = _record(T=700.0, k=3, wind=18.0)
    path = tmp_path / 'bridge.csv'
    lines = ['time_s,wind_m_per_s,s0,s1,label,s2']
    for i, t in enumerate(rec.time_s):
        a = [float(v) for v in rec.acc[i]]
        s1 = 'ERR' if i == 50 else repr(a[1])
        lines.append(f'{float(t)!r},18.0,{a[0]!r},{s1},north,{a[2]!r},nan')
    lines[0] += ',dead'
    path.write_text('\n'.join(lines) + '\n')
    r = read_csv(path)
    assert r.channels == ('s0', 's1', 's2')
    _one_line(r.notes, 'column label', 'not numeric')
    _one_line(r.notes, 'column dead', 'no finite value')  # a channel of NaN, said as such
    _one_line(r.notes, 'column s1', "'ERR'")
    assert np.isnan(r.acc[50, 1])
    p = prepare(r)
    assert p.fs == pytest.approx(FS)
    assert p.mean_wind(0, 700) == pytest.approx(18.0)
    bad = tmp_path / 'notime.csv'
    bad.write_text('t,a\n0,1\n')
    with pytest.raises(IdentificationError, match="no 'time_s' column"):
        read_csv(bad)


def _logger_export(rec, path, delim=';'):
    """The record as a data logger exports it: metadata comment lines, ISO date-times in
    a 'Timestamp' column, the anemometer as 'U10', milli-g with an offset, NA cells, a
    truncated line mid-file and a duplicated column name."""
    import datetime as dt

    t0 = dt.datetime(2024, 5, 1, 12, 0, 0)
    lines = ['# logger: bridge north span', '# units: mg', '',
             delim.join(['Timestamp', 'U10', 'acc', 'acc', 'acc2', 'acc3'])]
    mg = rec.acc / 9.80665e-3 + 1000.0  # 1 g offset, milli-g
    for i, t in enumerate(rec.time_s):
        stamp = (t0 + dt.timedelta(seconds=float(t))).isoformat(sep=' ')
        cells = [stamp, '17.5'] + [repr(float(v)) for v in mg[i]]
        if i == 100:
            cells[3] = 'NA'
        lines.append(delim.join(cells))
        if i == 200:
            lines.append(delim.join(cells[:3]))  # a truncated line
    path.write_text('\n'.join(lines) + '\n')


@pytest.mark.parametrize('engine', ['pyarrow', 'python'])
def test_a_loggers_export_is_read_as_it_is(tmp_path, engine):
    """Semicolons, comments before the header, ISO date-times, other column names, a
    duplicated name, NA, a truncated line, milli-g with an offset: each said in one line,
    and the modes are those of the m/s^2 record (the identification is linear: within
    1 %); pyarrow and the csv module read the same numbers."""
    rec = _record(T=800.0, k=4)
    path = tmp_path / 'logger.txt'
    _logger_export(rec, path)
    r = read_csv(path, time_column='Timestamp', wind_column='U10', engine=engine)
    assert r.channels == ('acc', 'acc.2', 'acc2', 'acc3')
    _one_line(r.notes, 'Timestamp', 'ISO date-times', '2024-05-01T12:00:00')
    _one_line(r.notes, "'acc' appears 2 times")
    _one_line(r.notes, '1 row(s)', 'skipped')
    np.testing.assert_allclose(r.time_s, rec.time_s, atol=1e-6)
    assert np.isnan(r.acc[100, 1]) and np.isfinite(r.acc[99, 1])
    assert r.wind_m_per_s[0] == 17.5
    freqs, _ = _frequencies(r)
    assert _found(freqs), freqs
    other = read_csv(path, time_column='Timestamp', wind_column='U10',
                     engine='python' if engine == 'pyarrow' else 'pyarrow')
    np.testing.assert_array_equal(other.acc, r.acc)  # NaN where NaN, equal elsewhere
    with pytest.raises(IdentificationError, match='--time-column NAME'):
        read_csv(path)  # no time_s: the error says how to name it


def test_a_tab_delimited_file_with_a_text_time_is_refused_with_the_reason(tmp_path):
    path = tmp_path / 'x.tsv'
    path.write_text('time_s\ta\nnoon\t1\nlater\t2\n')
    with pytest.raises(IdentificationError, match="no number and no ISO date-time.*'noon'"):
        read_csv(path)


@pytest.mark.parametrize('engine', ['pyarrow', 'python'])
def test_iso_times_with_a_bad_stamp_keep_the_rest(tmp_path, engine):
    path = tmp_path / 'x.csv'
    rows = [f'2024-05-01T00:00:{k:02d}Z,{(-1) ** k}' for k in range(40)]
    rows[7] = 'garbled,1'
    path.write_text('time_s,a\n' + '\n'.join(rows) + '\n')
    r = read_csv(path, engine=engine)
    assert np.isnan(r.time_s[7]) and r.time_s[8] == pytest.approx(8.0)
    assert any('ISO date-times' in n for n in r.notes)


@pytest.mark.parametrize('engine', ['pyarrow', 'python'])
def test_decimal_commas_crlf_bom_and_quotes_are_read(tmp_path, engine):
    """A European export (';' with decimal commas) reads as the same numbers as the
    point-decimal file, with one note naming the columns; a Windows one (BOM, CRLF,
    quoted header) reads as it is, without a note."""
    t = np.arange(400) / 20
    y = np.sin(2 * np.pi * 0.5 * t)
    eu = tmp_path / 'eu.csv'
    eu.write_text('time_s;a;b\n' + ''.join(
        f'{a:.3f};{b:.6f};{-b:.6f}\n'.replace('.', ',') for a, b in zip(t, y)))
    win = tmp_path / 'win.csv'
    win.write_bytes(('\ufeff"time_s","a","b"\r\n' + ''.join(
        f'{a:.3f},{b:.6f},{-b:.6f}\r\n' for a, b in zip(t, y))).encode('utf-8'))
    r_eu, r_win = (read_csv(p, engine=engine) for p in (eu, win))
    np.testing.assert_array_equal(r_eu.acc, r_win.acc)
    np.testing.assert_array_equal(r_eu.time_s, r_win.time_s)
    _one_line(r_eu.notes, 'time_s, a, b', 'decimal commas')
    assert r_win.notes == () and r_win.channels == ('a', 'b')


@pytest.mark.parametrize('engine', ['pyarrow', 'python'])
def test_a_second_date_column_is_not_an_accelerometer(tmp_path, engine):
    path = tmp_path / 'x.csv'
    rows = [f'{k * 0.05!r},2024-05-01T00:00:{k % 60:02d},{(-1) ** k}' for k in range(200)]
    path.write_text('time_s,logged_at,a\n' + '\n'.join(rows) + '\n')
    r = read_csv(path, engine=engine)
    assert r.channels == ('a',)
    assert any('logged_at' in n and 'dropped' in n for n in r.notes)
