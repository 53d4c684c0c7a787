"""Issue 31.6: the readers of identify and spectrum (bags and CSV) merge nothing and make nothing
up silently: repeated Imu header stamps are kept once with a note or, when they are the
rule (20 Hz stamped in pairs), refused; topics that would share a sensor name are kept
apart; a few undecodable messages are skipped and counted, not the bag refused. Real
MCAP bags written by the project's writer, through the real commands."""
import numpy as np
import pytest

from bridge_sim.identification.synthetic import beam_shapes, modal_record
from support.bags import write_bag
from support.cli import run_cli

FS = 20.0
IMU = 'sensor_msgs/msg/Imu'
T0 = 1_798_000_000 * 10**9  # ns: wall-clock stamps


def _msgs(topics, *, pair_stamps=False, garbage_every=0, T=1200.0):
    from bridge_sim.ros.sensors import imu_msg

    y = modal_record([0.31, 0.57], [0.012, 0.009], beam_shapes([0.3, 0.6, 0.7, 0.8], 2),
                     FS, T, seed=5)
    out = []
    for i in range(len(y)):
        t = T0 + round(i * 1e9 / FS)
        stamp = T0 + round((i // 2) * 2e9 / FS) if pair_stamps else t
        for j, topic in enumerate(topics):
            if garbage_every and i % garbage_every == 7 and j == 0:
                out.append((topic, IMU, b'\x00\x01\x00\x00' + b'\xff' * 9, t, t))
                continue
            out.append((topic, IMU, imu_msg(stamp, 'f', float(y[i, j]), 1e-6), t, t))
    return out


@pytest.mark.slow
@pytest.mark.parametrize('command', ['identify', 'spectrum'])
def test_pairs_of_stamps_are_refused_not_read_at_half_the_rate(tmp_path, command):
    bag = write_bag(tmp_path / 'pairs', _msgs(['/sensors/mid/imu'], pair_stamps=True))
    r = run_cli(command, bag)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert 'repeat the header stamp' in r.stderr and '12000 of 24000' in r.stderr, r.stderr


@pytest.mark.slow
def test_one_repeated_stamp_keeps_the_first_with_a_note(tmp_path):
    msgs = _msgs(['/sensors/mid/imu', '/sensors/quarter/imu'])
    msgs.insert(500, msgs[100])  # one message recorded twice
    bag = write_bag(tmp_path / 'twice', msgs)
    r = run_cli('identify', bag)
    assert r.returncode == 0, r.stderr
    assert 'sensor mid: 1 Imu message(s) repeat a header stamp' in r.stderr, r.stderr
    assert 'at 20 Hz' in r.stdout


@pytest.mark.slow
def test_topics_that_would_share_a_name_are_kept_apart(tmp_path):
    topics = ['/sensors//imu', '/imu', '/a/mid/imu', '/b/mid/imu']
    bag = write_bag(tmp_path / 'alike', _msgs(topics))
    r = run_cli('identify', bag)
    assert r.returncode == 0, r.stderr
    assert '4 channel(s)' in r.stdout, r.stdout
    for t in topics:
        assert t in r.stdout
    assert 'kept apart under their topic names' in r.stderr
    r = run_cli('spectrum', bag, '--segment', '200')
    assert r.returncode == 0, r.stderr
    assert sum(line.startswith('sensor ') for line in r.stdout.splitlines()) == 4, r.stdout


@pytest.mark.slow
@pytest.mark.parametrize('command', ['identify', 'spectrum'])
def test_a_few_undecodable_messages_are_skipped_and_counted(tmp_path, command):
    """One garbage Imu message in 1000 (24 of 24000): skipped, counted in one note; the
    sensor keeps its other readings (the gaps they leave are the readers' rule)."""
    bag = write_bag(tmp_path / 'garbage', _msgs(['/sensors/mid/imu', '/sensors/q/imu'],
                                                garbage_every=1000))
    r = run_cli(command, bag, *(['--segment', '200'] if command == 'spectrum' else []))
    assert '24 Imu message(s) that cannot be decoded skipped' in r.stderr, r.stderr
    assert 'Traceback' not in r.stderr
    if command == 'identify':
        assert r.returncode == 0, r.stderr
        assert '2 channel(s)' in r.stdout
    else:  # the spectrum needs even samples: the damaged sensor is left out, the other used
        assert r.returncode == 0, r.stderr
        assert 'sensor q:' in r.stdout


@pytest.mark.parametrize('engine', ['python', 'pyarrow'])
def test_decimal_commas_mixed_with_points_are_read_not_lost(tmp_path, engine):
    """A ';' export with '0,123' on one row in four and '0.123' on the others (the old
    reader made the commas missing cells): every cell is read, equal
    to the same file written with points only (exact: the same decimal digits), and a
    note names the column; a thousands comma ('1,234.5') is not a number and is named."""
    from bridge_sim.identification import read_csv

    rng = np.random.default_rng(3)
    x = [float(v) for v in rng.normal(size=400).round(6)]
    pts = ['time_s;north'] + [f'{i / 20};{v!r}' for i, v in enumerate(x)]
    mixed = ['time_s;north'] + [f'{i / 20};{v!r}'.replace('.', ',') if i % 4 == 1 else
                            f'{i / 20};{v!r}' for i, v in enumerate(x)]
    mixed[5] = mixed[5].split(';')[0] + ';1,234.5'
    (tmp_path / 'p.csv').write_text('\n'.join(pts) + '\n')
    (tmp_path / 'm.csv').write_text('\n'.join(mixed) + '\n')
    a = read_csv(tmp_path / 'p.csv', engine=engine)
    b = read_csv(tmp_path / 'm.csv', engine=engine)
    assert np.array_equal(a.time_s, b.time_s)
    same = np.arange(400) != 4
    assert np.array_equal(a.acc[same, 0], b.acc[same, 0]) and np.isnan(b.acc[4, 0])
    assert any('decimal commas read as decimal points' in n and 'north' in n for n in b.notes)
    assert any("'1,234.5'" in n for n in b.notes), b.notes
