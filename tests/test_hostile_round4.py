"""Hardening, fourth round (issue 31): what an independent hostile round found past the
tiers, each class once. MCAP files are written record by record here (the mcap library's
writer refuses what a hostile file holds: a channel id given twice, a chunk that lies);
the commands run in this process (their main(argv)); the readers are the product's.

- a channel whose message encoding is not CDR is skipped and counted, not decoded as CDR;
- a channel id defined again as another topic: its later messages are skipped, counted
  (they were read as the other sensor's);
- messages on a channel never defined are one damage entry, counting them (300 000
  entries made 600 000 lines of replay and 500 MB in view);
- the damage list is capped: MAX_DAMAGE_LISTED entries, the rest folded into one that
  counts them (100 000 corrupt chunks printed 100 000 lines in info);
- identify and spectrum say what a damaged recording lost (they said nothing);
- an lz4 chunk that expands to 1 GiB while declaring 1000 bytes is refused in one line;
- a bag's 5000-digit recording format was a traceback in info;
- a CSV time column in ms, us, ns or min (by its name) gives the same rate and modes as
  seconds; a wind CSV is read in bounded memory.
"""
from __future__ import annotations

import struct
import subprocess
import sys
import zlib

import pytest

from support import file_grammar as G
from tests.hostile.harness import run_in_process

MAGIC = b'\x89MCAP0\r\n'


def _s(x) -> bytes:
    x = x.encode() if isinstance(x, str) else x
    return struct.pack('<I', len(x)) + x


def _rec(op: int, body: bytes) -> bytes:
    return bytes([op]) + struct.pack('<Q', len(body)) + body


def _schema(i, name, enc, data):
    return _rec(3, struct.pack('<H', i) + _s(name) + _s(enc) + _s(data))


def _channel(i, sid, topic, enc='cdr'):
    return _rec(4, struct.pack('<HH', i, sid) + _s(topic) + _s(enc) + struct.pack('<I', 0))


def _message(cid, seq, t, data):
    return _rec(5, struct.pack('<HIQQ', cid, seq, t, t) + data)


def _chunk(records: bytes, comp: str = '', data: bytes | None = None,
           usize: int | None = None, crc: int | None = None) -> bytes:
    data = records if data is None else data
    usize = len(records) if usize is None else usize
    crc = zlib.crc32(records) if crc is None else crc
    return _rec(6, struct.pack('<QQQI', 0, 0, usize, crc) + _s(comp)
                + struct.pack('<Q', len(data)) + data)


def _mcap(path, parts) -> str:
    end = _rec(0x0F, struct.pack('<I', 0)) + _rec(2, struct.pack('<QQI', 0, 0, 0)) + MAGIC
    path.write_bytes(MAGIC + _rec(1, _s('ros2') + _s('test')) + b''.join(parts) + end)
    return str(path)


@pytest.fixture(scope='module')
def good(tmp_path_factory):
    """The grammar's good bag: its messages, and the records that define its channels."""
    from msgs_adapter.mcap import MessageReader

    d = tmp_path_factory.mktemp('round4')
    y = G.synthetic_accelerations()
    bag = G.write_imu_bag(d / 'good', y, compression='none')
    msgs = list(MessageReader(bag))
    topics = sorted({m.topic for m in msgs})
    types = sorted({m.type_name for m in msgs})
    tid = {t: i + 1 for i, t in enumerate(topics)}
    sid = {t: i + 1 for i, t in enumerate(types)}
    type_of = {m.topic: m.type_name for m in msgs}

    def defs(enc=lambda topic: 'cdr'):
        return b''.join(_schema(sid[t], t, 'ros2msg', b'') for t in types) + b''.join(
            _channel(tid[t], sid[type_of[t]], t, enc(t)) for t in topics)

    def body(ms):
        return b''.join(_message(tid[m.topic], i, m.log_time_ns, m.data)
                        for i, m in enumerate(ms))
    return {'dir': d, 'msgs': msgs, 'defs': defs, 'body': body, 'tid': tid, 'sid': sid}


def _run(argv):
    return run_in_process([str(a) for a in argv], timeout=120)


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ': error: ' in ln]
    assert len(lines) == 1, err[-2000:]
    return lines[0]


def test_a_channel_that_is_not_cdr_is_skipped_and_counted(good, tmp_path):
    from msgs_adapter.mcap import MessageReader

    f = _mcap(tmp_path / 'json.mcap', [_chunk(
        good['defs'](lambda t: 'json' if t.endswith('/imu') else 'cdr')
        + good['body'](good['msgs']))])
    reader = MessageReader(f)
    got = {m.topic for m in reader}
    assert not any(t.endswith('/imu') for t in got) and '/wind/speed' in got
    imu = sum(m.topic.endswith('/imu') for m in good['msgs'])
    assert reader.skipped_messages == imu, reader.problems
    assert any("message encoding 'json', not CDR" in p for p in reader.problems)
    rc, out, err = _run(['info', f])
    assert rc == 0 and "'json', not CDR" in out, out
    rc, out, err = _run(['identify', f])
    assert rc == 2 and "'json', not CDR" in _one_error_line(err), err[-1500:]


def test_a_channel_id_defined_twice_has_its_later_messages_skipped(good, tmp_path):
    """Channel 'mid' redefined as 'quarter' halfway: the second half of mid's data was
    identified as quarter's, without a word (another result, exit 0)."""
    from msgs_adapter.mcap import MessageReader

    msgs, tid = good['msgs'], good['tid']
    half = 120 * 10**9
    first = [m for m in msgs if m.log_time_ns < half]
    second = [m for m in msgs if m.log_time_ns >= half and not m.topic.endswith('quarter/imu')]
    again = _channel(tid['/sensors/mid/imu'], good['sid']['sensor_msgs/msg/Imu'],
                     '/sensors/quarter/imu')
    f = _mcap(tmp_path / 'twice.mcap', [_chunk(good['defs']() + good['body'](first)),
                                        _chunk(again + good['body'](second))])
    reader = MessageReader(f)
    quarter = [m for m in reader if m.topic == '/sensors/quarter/imu']
    assert all(m.log_time_ns < half for m in quarter)  # none of mid's taken as quarter's
    lost = sum(m.topic == '/sensors/mid/imu' for m in second)
    assert reader.skipped_messages == lost
    assert any('defined as /sensors/mid/imu' in p for p in reader.problems), reader.problems


def test_damage_is_listed_once_per_part_and_capped(good, tmp_path):
    """400 corrupt chunks and 30 000 messages on a channel never defined: at most
    MAX_DAMAGE_LISTED + 1 entries, whose counts add up; info prints that many problem
    lines; identify and spectrum say the recording is damaged."""
    from msgs_adapter.mcap import MessageReader
    from msgs_adapter.mcap.reader import MAX_DAMAGE_LISTED

    bad = _chunk(good['body'](good['msgs'][1:2]), crc=1)
    stray = b''.join(_message(777, i, i, b'\x00\x01\x00\x00') for i in range(30_000))
    f = _mcap(tmp_path / 'damaged.mcap', [_chunk(good['defs']() + good['body'](good['msgs'])),
                                          _chunk(stray)] + [bad] * 400)
    reader = MessageReader(f)
    reader.read_all()
    assert len(reader.damage) <= MAX_DAMAGE_LISTED + 2  # + 'not finalised' if any
    lost = [d for d in reader.damage if d.lost_data]
    assert sum(d.parts for d in lost) == 401
    assert lost[0].messages == 30_000  # one entry for the channel, counting its messages
    rc, out, err = _run(['info', f])
    assert rc == 0 and len(out.splitlines()) < 60, out[-2000:]
    assert '381 more damaged parts' in out, out[-1500:]
    for cmd in ('identify', 'spectrum'):
        rc, out, err = _run([cmd, f])
        assert rc == 0 and 'the recording is damaged: 401 part(s) skipped' in err, \
            (cmd, err[-1500:])


def test_an_lz4_chunk_that_expands_past_its_declared_size_is_refused(good, tmp_path):
    import lz4.frame

    c = lz4.frame.LZ4FrameCompressor()
    bomb = c.begin() + b''.join(c.compress(b'\0' * (1 << 24)) for _ in range(5)) + c.flush()
    f = _mcap(tmp_path / 'bomb.mcap', [_chunk(good['defs']() + good['body'](good['msgs'][:50])),
                                       _chunk(b'', comp='lz4', data=bomb, usize=1000)])
    for cmd in ('info', 'identify'):
        rc, out, err = _run([cmd, f])
        assert rc == 2 and 'more than the 67108864 bytes a chunk may hold' in \
            _one_error_line(err), (cmd, err[-1500:])


def test_a_huge_recording_format_number_is_shown_not_a_traceback(good, tmp_path):
    pairs = _s('bridge_sim.recording_format') + _s('9' * 5000)
    meta = _rec(0x0C, _s('bridge_sim') + struct.pack('<I', len(pairs)) + pairs)
    f = _mcap(tmp_path / 'format.mcap', [_chunk(good['defs']() + good['body'](good['msgs'])),
                                         meta])
    rc, out, err = _run(['info', f])
    assert rc == 0 and 'Traceback' not in err and 'not a format number' in out, \
        (out[-800:], err[-800:])


@pytest.mark.parametrize('unit, per_s', [('ms', 1000), ('us', 10**6), ('ns', 10**9),
                                         ('min', 1 / 60)])
def test_a_time_column_in_the_unit_its_name_carries(unit, per_s, tmp_path):
    """The same samples stamped in ms, us, ns or minutes ('time_<unit>', given with
    --time-column) give the rate and times of seconds, exactly; ms were read as seconds
    (a rate of 0.01 Hz), us planned 133 334 windows."""
    from fractions import Fraction

    from bridge_sim.identification import prepare, read_csv

    y = G.synthetic_accelerations()[:1200]
    rows = []
    for i, (a, b) in enumerate(y):
        t = Fraction(i, int(G.FS)) * Fraction(per_s)
        cell = str(t.numerator) if t.denominator == 1 else f'{float(t):.12f}'
        rows.append(f'{cell},{float(a)!r},{float(b)!r}')
    f = tmp_path / f'{unit}.csv'
    f.write_text(f'time_{unit},mid,quarter\n' + '\n'.join(rows) + '\n')
    rec = prepare(read_csv(f, time_column=f'time_{unit}'))
    assert rec.fs == pytest.approx(G.FS, rel=1e-9) and rec.time_s[-1] == pytest.approx(119.9)
    assert any(f'column time_{unit}: read in' in n for n in rec.notes), rec.notes


def test_a_wind_csv_is_read_in_bounded_memory(tmp_path):
    """1 million rows (13 MB): the reader's peak stays near the text's size (it listed
    every row's cells, then Python floats: about 400 bytes a row, 3.4 GB for 8 million)."""
    f = tmp_path / 'wind.csv'
    with open(f, 'w') as fh:
        fh.write('time,speed\n')
        fh.writelines(f'{i / 1000:.3f},{20 + i % 7}\n' for i in range(1_000_000))
    code = ('import resource, sys; from bridge_sim.io.wind import from_csv; '
            'base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss; '
            f'p = from_csv({str(f)!r}); '
            'print(len(p.times), '
            '(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) // 1024)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split()
    # 13 MB of text: its bytes and str (26 MB), two arrays of doubles (16 MB), numpy's
    # copies (16 MB); the old reader grew by about 400 MB
    assert int(out[1]) < 150, out


@pytest.mark.parametrize('banner', [b'HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello',
                                    struct.pack('<Q', 8) + struct.pack('<Q', 2**62)])
def test_sweep_refuses_a_service_that_is_not_a_dask_scheduler(banner, tmp_path):
    """A TCP service that is not Dask: one line, exit 2 (distributed allocated what the
    first 8 bytes declared: 'HTTP/1.1' as a length is 3 EiB, a traceback; a small first
    frame then a lying one failed inside distributed)."""
    import socket
    import threading

    srv = socket.create_server(('127.0.0.1', 0))
    port = srv.getsockname()[1]
    stop = threading.Event()

    def serve():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            with c:
                c.sendall(banner)
                c.settimeout(2)
                try:
                    c.recv(4096)
                except OSError:
                    pass
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        rc, out, err = _run(['sweep', '--out', tmp_path / 'sw', '--scheduler',
                             f'tcp://127.0.0.1:{port}', '--wind', '20:21:2',
                             '--amplitude', '0.01:0.02:2'])
    finally:
        stop.set()
        t.join(5)
        srv.close()
    assert rc == 2 and 'is not a Dask scheduler' in _one_error_line(err), err[-1500:]
    assert 'Traceback' not in err


@pytest.mark.parametrize('extra, words', [(['--fmax', '0.05'], '--fmax 0.05 Hz is not above'),
                                          (['--fmin', '4.5'], '--fmin 4.5 Hz is not below')])
def test_an_empty_default_band_is_refused_before_the_identification(extra, words, tmp_path):
    """--fmax under the default fmin (0.1 Hz), or --fmin over the default fmax (0.4 fs),
    left every window skipped after the whole identification."""
    y = G.synthetic_accelerations()
    f = tmp_path / 'rec.csv'
    f.write_bytes(G.good_csv(y).render())
    rc, out, err = _run(['identify', f, *extra])
    assert rc == 2 and words in _one_error_line(err) and 'window' not in err, err[-1500:]


@pytest.mark.skipif(not __import__('os').path.exists('/dev/full'), reason='no /dev/full')
@pytest.mark.parametrize('big', [False, True])
def test_a_full_disk_under_standard_output_is_one_line_and_exit_1(big, good, tmp_path):
    """`bridge-sim ... > /dev/full`: a large output was an OSError traceback from print,
    a small one (written only by the exit's flush) exit 0 with nothing written."""
    f = tmp_path / 'wind.csv'
    f.write_text('time,speed\n' + ''.join(f'{i},{20 + i % 3}\n'
                                         for i in range(3000 if big else 3)))
    with open('/dev/full', 'w') as full:
        p = subprocess.run(['bridge-sim', 'wind', 'csv', str(f), '--dry-run'], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    assert p.returncode == 1 and 'Traceback' not in p.stderr, p.stderr[-1500:]
    assert 'cannot write the standard output: No space left on device' in \
        _one_error_line(p.stderr)


def test_info_does_not_take_a_summary_that_lies_about_its_counts(good, tmp_path):
    """A finalised file whose Statistics record says 10^12 messages a channel: info
    showed them; now its counts are checked against the message indexes, and a summary
    that disagrees is set aside for a read of the chunks (the true 5061)."""
    from mcap.writer import CompressionType, Writer

    f = tmp_path / 'lies.mcap'
    with open(f, 'wb') as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start('ros2', 'test')
        ids = {}
        for m in good['msgs']:
            if m.topic not in ids:
                sid = w.register_schema(m.type_name, 'ros2msg', b'')
                ids[m.topic] = w.register_channel(m.topic, 'cdr', sid)
            w.add_message(ids[m.topic], m.log_time_ns, m.data, m.publish_time_ns)
        w.finish()
    d = bytearray(f.read_bytes())
    pos = 8
    while pos + 9 <= len(d):
        op, n = d[pos], struct.unpack_from('<Q', d, pos + 1)[0]
        if op == 0x0B:  # Statistics: message_count, then the per-channel counts
            body = pos + 9
            struct.pack_into('<Q', d, body, 10**12 * len(ids))
            at = body + 8 + 2 + 4 * 4 + 8 + 8
            for k in range(struct.unpack_from('<I', d, at)[0] // 10):
                struct.pack_into('<Q', d, at + 4 + 10 * k + 2, 10**12)
        if op == 0x02:  # the footer: a summary CRC of 0 is not checked
            struct.pack_into('<I', d, pos + 9 + 16, 0)
            break
        pos += 9 + n
    f.write_bytes(bytes(d))
    rc, out, err = _run(['info', f])
    assert rc == 0 and f'Messages:    {len(good["msgs"])}' in out, out
    assert str(10**12) not in out


def test_info_lists_at_most_max_topics(good, tmp_path):
    """A file of 2600 channels (a hostile one had 60 000: as many lines) lists
    MAX_TOPICS_LISTED and counts the rest."""
    from bridge_sim.cli.info import MAX_TOPICS_LISTED

    imu = good['sid']['sensor_msgs/msg/Imu']
    chans = b''.join(_channel(100 + i, imu, f'/sensors/s{i}/imu') for i in range(2600))
    f = _mcap(tmp_path / 'channels.mcap', [_chunk(good['defs']() + chans
                                                  + good['body'](good['msgs']))])
    rc, out, err = _run(['info', f])
    assert rc == 0 and f'... and {2605 - MAX_TOPICS_LISTED} more topics' in out, out[-500:]
    assert len(out.splitlines()) < MAX_TOPICS_LISTED + 40


def test_a_live_window_grid_is_bounded_by_its_samples():
    """The monitor's windows (identification.live): a peer's 6000 Imu stamps 1 us apart
    on one sensor made a 420 s window a grid of 420 million rows (6.4 GB; 1 ns apart, a
    MemoryError in the monitor's timer). Now the window is skipped with the reason; a
    stream that lost 60 % of its samples is still gridded."""
    import numpy as np

    from bridge_sim.identification.live import MAX_GRID_PER_SAMPLE, SlidingWindows

    rng = np.random.default_rng(31)
    w = SlidingWindows(window_s=420, hop_s=60)
    t = np.arange(0, 500, 0.1)
    w.add('a', t, rng.standard_normal(t.size))
    w.add('b', 100 + np.arange(6000) * 1e-6, rng.standard_normal(6000))
    assert w.next_window() is None
    assert f'more than {MAX_GRID_PER_SAMPLE} a sample' in w.notes[-1], w.notes
    lossy = SlidingWindows(window_s=420, hop_s=60)
    keep = rng.random(t.size) > 0.6
    lossy.add('a', t[keep], rng.standard_normal(int(keep.sum())))
    win = lossy.next_window()
    assert win is not None and win.fs == pytest.approx(10.0) and win.acc.shape[0] == 4200


@pytest.mark.parametrize('segment', ['0.001', '0.1', '1'])
def test_spectrum_refuses_a_segment_that_resolves_nothing(segment, tmp_path):
    """--segment of a hundredth of a sample, one sample or ten (bins 1000, 10, 1 Hz wide
    for a 0.1-4 Hz band at 10 Hz): exit 0 with no peak at all, before."""
    f = tmp_path / 'rec.csv'
    f.write_bytes(G.good_csv(G.synthetic_accelerations()).render())
    rc, out, err = _run(['spectrum', f, '--segment', segment])
    assert rc == 2 and 'does not resolve the band' in err, (rc, err[-1500:])
    assert 'no sensor could be analysed' in _one_error_line(err)
