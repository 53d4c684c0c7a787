"""bridge-sim recover: a finalised copy of a killed or damaged recording that rosbags and
mcap's seeking reader open, holding every message the source holds; the source untouched.

Killed recordings are made by a real BagWriter: the file is copied while the writer is
open, after a flush, which is exactly what a SIGKILL at that moment leaves on disk (a real
SIGKILL of 'bridge-sim record' is in test_record_replay). Independent readers check the
copies: rosbags' AnyReader and the mcap library's seeking reader.
"""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from bridge_sim.cli import main as cli
from msgs_adapter import ros_msgs
from msgs_adapter.mcap import BagExistsError, BagWriter, McapFileError, read_messages, recover

T0 = 1_750_000_000_000_000_000


def _write(bag: BagWriter, n: int, start: int = 0) -> None:
    for k in range(start, start + n):
        t = T0 + k * 10_000_000
        bag.write('/wind/speed', 'std_msgs/msg/Float64',
                  serialize_message(Float64(data=float(k))), t, t - 5)
        if k % 5 == 0:
            bag.write('/clock', 'rosgraph_msgs/msg/Clock',
                      serialize_message(ros_msgs.clock_msg(t)), t + 1)


def killed_bag(tmp_path: Path, n: int = 300, extra: int = 0) -> Path:
    """A bag as a SIGKILL leaves it: the .mcap after its last flush, no metadata.yaml.
    ``extra`` messages are written after the snapshot's flush (lost by the 'kill')."""
    live = tmp_path / 'live'
    src = tmp_path / 'killed'
    src.mkdir()
    bag = BagWriter(live, chunk_size=2048)
    _write(bag, n)
    bag.flush()
    shutil.copyfile(bag.mcap_path, src / 'killed_0.mcap')
    _write(bag, extra, start=n)
    bag.close()
    return src


def _digest(d: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())}


def _rosbags_messages(path: Path) -> list[tuple[str, int, bytes]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        return [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]


def test_recovered_copy_opens_everywhere_with_every_message(tmp_path):
    from mcap.reader import make_reader

    src = killed_bag(tmp_path, extra=7)
    before = _digest(src)
    from rosbags.highlevel import AnyReaderError

    # the problem: rosbags refuses the killed bag, as a folder and as a bare file
    with pytest.raises(FileNotFoundError, match='metadata'):
        _rosbags_messages(src)
    with pytest.raises(AnyReaderError, match='magic'):
        _rosbags_messages(src / 'killed_0.mcap')
    ours = [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in read_messages(src)]
    assert len(ours) == 300 + 60  # every flushed message is in the killed file

    report = recover(src, tmp_path / 'fixed')
    assert _digest(src) == before  # source never modified, nothing added next to it
    assert report.message_count == len(ours) and not report.was_finalized
    assert report.counts == {'/wind/speed': 300, '/clock': 60}
    assert [d.kind for d in report.damage] == ['not finalised'] and report.lost_bytes == 0

    out = tmp_path / 'fixed'
    assert (out / 'metadata.yaml').is_file()
    got = read_messages(out)
    assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in got] == ours
    assert got.finalized and got.damage == []
    # rosbags (bag folder, through metadata.yaml) and mcap's seeking reader agree
    assert _rosbags_messages(out) == [(t, log, d) for t, log, _, d in ours]
    with open(out / 'fixed_0.mcap', 'rb') as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        assert stats.message_count == len(ours)
        assert len(reader.get_summary().chunk_indexes) >= 1
        seek = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages()]
    assert seek == [(t, log, d) for t, log, _, d in ours]


def test_cut_off_tail_is_reported_as_lost(tmp_path):
    src = killed_bag(tmp_path)
    f = src / 'killed_0.mcap'
    data = f.read_bytes()
    full = len(list(read_messages(src)))
    cut = len(data) * 3 // 4
    f.write_bytes(data[:cut])  # killed in the middle of writing a chunk (2 KB chunks)
    readable = len(list(read_messages(src)))
    assert 0 < readable < full
    report = recover(src, tmp_path / 'fixed')
    assert report.message_count == readable
    assert [d.kind for d in report.damage] == ['truncated']
    assert report.lost_bytes > 0 and report.readable_bytes + report.lost_bytes == cut
    assert len(_rosbags_messages(tmp_path / 'fixed')) == readable


def test_corrupt_chunk_is_skipped_and_counted(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / 'ok'
    with BagWriter(path, chunk_size=2048) as bag:
        _write(bag, 300)
    f = path / 'ok_0.mcap'
    with open(f, 'rb') as fh:
        victim = make_reader(fh).get_summary().chunk_indexes[3]
    data = bytearray(f.read_bytes())
    mid = victim.chunk_start_offset + victim.chunk_length - 30  # inside compressed data
    data[mid:mid + 8] = b'\xff' * 8
    f.write_bytes(bytes(data))
    report = recover(path, tmp_path / 'fixed')
    assert report.was_finalized
    [d] = report.damage
    assert d.kind == 'corrupt chunk' and d.offset == victim.chunk_start_offset
    assert (d.start_ns, d.end_ns) == (victim.message_start_time, victim.message_end_time)
    # the skipped count (from the chunk's message indexes) is exactly what is missing
    assert d.messages == 360 - report.message_count > 0


def test_refusals(tmp_path):
    src = killed_bag(tmp_path)
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagExistsError, match='already exists'):
        recover(src, tmp_path / 'taken')
    with pytest.raises(BagExistsError, match='inside'):
        recover(src, src / 'sub')
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(McapFileError, match='not an MCAP file'):
        recover(junk, tmp_path / 'x')
    assert not (tmp_path / 'x').exists()


def test_cli(tmp_path, capsys):
    src = killed_bag(tmp_path)
    assert cli.main(['recover', str(src)]) == 0
    out = capsys.readouterr().out
    fixed = tmp_path / 'killed-recovered'
    assert f'recovered 360 messages from {src} (was not finalised) into {fixed}' in out
    assert '/wind/speed: 300' in out and 'lost: nothing readable was lost' in out
    assert read_messages(fixed).finalized
    assert cli.main(['recover', str(src), '-o', str(fixed)]) == 2  # never overwrites
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'already exists' in err
    assert cli.main(['recover', str(src), '-o', '']) == 2
    assert 'empty' in capsys.readouterr().err
