"""Issue 31.7 (identify): every check before the work (--config, an empty band, one path
given to two outputs or an output that is the recording), and a run that identified
nothing is not a success (exit 2 in one line). Through the real command, in process."""
import pytest

from bridge_sim.identification.synthetic import beam_shapes, modal_record
from support.cli import run_cli

READ_NOTE = 'column dead'  # the note the CSV reader prints: proof that the work began


@pytest.fixture(scope='module')
def record(tmp_path_factory):
    """600 s at 20 Hz, two modes on two channels and a dead one (a reader's note)."""
    y = modal_record([0.45, 0.8], [0.01, 0.012], beam_shapes([0.3, 0.7], 2), 20.0, 600,
                     seed=2)
    p = tmp_path_factory.mktemp('rec') / 'log.csv'
    p.write_text('time_s,north,south,dead\n' + ''.join(
        f'{i / 20!r},{float(a)!r},{float(b)!r},nan\n' for i, (a, b) in enumerate(y)))
    return p


def _refused(r, *words):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith('bridge-sim identify: error: ') and all(w in last for w in words), \
        r.stderr
    return r.stderr


def test_the_record_is_identified(record):
    r = run_cli('identify', record)
    assert r.returncode == 0 and ' Hz' in r.stdout, r.stderr


def test_a_bad_config_is_refused_before_the_record_is_read(record, tmp_path):
    bad = tmp_path / 'bridge.yaml'
    bad.write_text('bridge:\n  span: -5\n')
    err = _refused(run_cli('identify', record, '--config', bad), 'bridge.yaml')
    assert READ_NOTE not in err


def test_an_empty_band_is_refused_before_the_work(record):
    err = _refused(run_cli('identify', record, '--fmin', '2', '--fmax', '1'), '--fmin 2',
                   '--fmax 1')
    assert READ_NOTE not in err


def test_a_band_beyond_nyquist_is_refused(record):
    _refused(run_cli('identify', record, '--fmin', '10'), 'Nyquist', '10 Hz')


def test_a_window_too_short_to_identify_anything_exits_2(record):
    """--window 60 on 600 s: every window is too short; the notes say why, exit 2."""
    _refused(run_cli('identify', record, '--window', '60'), 'nothing identified')


@pytest.mark.parametrize('second', ['--csv', '--png'])
def test_one_path_for_two_outputs_is_refused_before_the_work(record, tmp_path, second):
    out = tmp_path / ('same.png' if second == '--png' else 'same.out')
    err = _refused(run_cli('identify', record, '--json', out, second, out, '--force'),
                   'same file')
    assert READ_NOTE not in err and not out.exists()


def test_an_output_that_is_the_recording_is_refused(record):
    before = record.read_bytes()
    _refused(run_cli('identify', record, '--csv', record, '--force'), 'same file',
             'RECORDING')
    assert record.read_bytes() == before


def test_a_window_too_short_for_the_default_fmin_is_one_note_with_a_count(record):
    """--window 200 on 600 s at 20 Hz: each window's default band starts above 0.1 Hz
    (identification.window.default_fmin: 40 / (200 - 8 x 10 / 20) = 0.204 Hz), and the
    record says so once, counting the windows, with the window that would search from
    0.1 Hz (4 x 10 / 0.1 + 8 x 10 / 20 = 404 s); the modes are still identified."""
    from bridge_sim.identification.window import default_fmin

    r = run_cli('identify', record, '--window', '200')
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if 'too short for 0.1 Hz' in ln]
    assert len(lines) == 1, r.stderr
    assert 'all 3 windows are' in lines[0]
    assert f'starts at {default_fmin(200.0, 20.0):.3g} Hz' in lines[0]
    assert default_fmin(200.0, 20.0) > 0.1 and default_fmin(404.0, 20.0) == 0.1 \
        and default_fmin(403.0, 20.0) > 0.1  # the window the note names, to the second
    assert 'a window of 404 s or more' in lines[0]
    assert r.stdout.count(' Hz +- ') >= 3
