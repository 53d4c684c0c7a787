"""The recording format (issue 28.5, bridge_sim.sim.recording_format): a bridge recording
states its format number in the MCAP ``bridge_sim`` metadata record and metadata.yaml;
one that does not is known by its topics; ``bridge-sim info`` and ``view`` say which, and
recover keeps what the source states.

The old format is the real one: recordings/samples/demo-hysteresis, made by the demo
before the typed records (kept in git), read by the mcap library's own reader. The
writers of today's format (``bridge-sim record``, the node's recorder that the demo uses)
are checked in test_bag_hardening and test_typed_records, on what they really write.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64, String

from bridge_sim.cli import main as cli
from bridge_sim.sim import recording_format as F
from msgs_adapter.mcap import BagWriter, recover, summarize
from msgs_adapter.mcap.metadata import FORMAT_KEY

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / 'recordings' / 'samples' / 'demo-hysteresis'
T0 = 1_797_000_000_000_000_000


def _records(mcap: Path) -> dict:
    """{name: metadata} of every MCAP metadata record, by the mcap library's reader."""
    from mcap.reader import make_reader

    with open(mcap, 'rb') as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def _info(path: Path, capsys) -> str:
    assert cli.main(['info', str(path)]) == 0
    (line,) = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith('Format:')]
    return line


def _bag(path: Path, *, described: bool, **kw) -> Path:
    with BagWriter(path, log_time='sim', **kw) as bag:
        if described:
            bag.write('/bridge/description', 'std_msgs/msg/String',
                      serialize_message(String(data='{}')), T0)
        for k in range(10):
            bag.write('/wind/speed', 'std_msgs/msg/Float64',
                      serialize_message(Float64(data=float(k))), T0 + k * 10**9)
    return path


def test_the_old_sample_states_no_format_and_is_named_format_1(capsys):
    """The demo's recording from before the typed records: the mcap reader finds a
    bridge_sim record without a format number and no bridge/description channel; info
    names it format 1 and says how it is read and until when."""
    from mcap.reader import make_reader

    (mcap,) = SAMPLE.glob('*.mcap')
    records = _records(mcap)
    assert 'bridge_sim' in records and FORMAT_KEY not in records['bridge_sim']
    with open(mcap, 'rb') as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert '/bridge/description' not in topics and '/deck/displacement' in topics
    assert summarize(SAMPLE).recording_format is None
    line = _info(SAMPLE, capsys)
    assert line.split()[1] == '1' and 'not stated' in line
    assert 'old_recordings.py' in line and F.FORMAT_1_DROPPED_IN in line


def test_the_view_of_the_old_sample_says_its_format(tmp_path):
    """bridge-sim view reads the format-1 sample and says, on one line, what it is."""
    import subprocess
    import sys

    out = tmp_path / 'sample.rrd'
    res = subprocess.run([str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'view', str(SAMPLE),
                          '--save', str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if 'recording format' in ln]
    assert len(lines) == 1 and 'recording format 1 (' in lines[0], res.stderr[-2000:]
    assert out.stat().st_size > 0


def test_a_stated_format_is_in_both_places_and_info_shows_it(tmp_path, capsys):
    path = _bag(tmp_path / 'now', described=False, recording_format=F.RECORDING_FORMAT)
    want = str(F.RECORDING_FORMAT)
    assert _records(path / 'now_0.mcap')['bridge_sim'][FORMAT_KEY] == want
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data'][FORMAT_KEY] == want
    # stated wins over the topics (this bag has no bridge/description)
    assert _info(path, capsys) == f'Format:      {want} (stated in the bag)'


def test_rosbags_still_opens_a_bag_that_states_its_format(tmp_path):
    """Adding the key is compatible: rosbags' reader opens the bag, messages intact."""
    from rosbags.highlevel import AnyReader

    path = _bag(tmp_path / 'compat', described=True, recording_format=F.RECORDING_FORMAT)
    with AnyReader([path]) as r:
        assert sum(1 for _ in r.messages()) == 11


def test_an_unstated_bag_is_inferred_from_its_topics(tmp_path, capsys):
    """A typed recording made before the number was stored (bridge/description, no
    number) is format 2; a bag of bridge topics without the description is format 1."""
    typed = _bag(tmp_path / 'typed', described=True)
    assert summarize(typed).recording_format is None
    assert _info(typed, capsys).split()[1] == '2'
    old = _bag(tmp_path / 'old', described=False)
    assert _info(old, capsys).split()[1] == '1'


@pytest.mark.parametrize('stored, number', [('7', 7), ('two', None), ('0', None), ('', None)])
def test_a_stored_value_is_named_as_it_is(tmp_path, capsys, stored, number):
    """A newer format is named newer (what it adds is not read); a value that is not a
    format number is named unreadable, with the value."""
    path = _bag(tmp_path / 'x', described=True, custom_data={FORMAT_KEY: stored})
    fmt = F.infer(summarize(path).recording_format, ['/bridge/description'])
    assert fmt.stated and fmt.number == number
    line = _info(path, capsys)
    if number is None:
        assert 'unreadable' in line and repr(stored) in line
    else:
        assert line.split()[1] == stored and 'newer than this bridge-sim writes' in line


def test_recover_keeps_what_the_source_states(tmp_path):
    """A killed format-2 bag (its .mcap copied after a flush, as a SIGKILL leaves it)
    recovers stating 2; the old sample recovers stating nothing (a copy is not made
    newer than it is)."""
    live = BagWriter(tmp_path / 'live', log_time='sim', recording_format=F.RECORDING_FORMAT)
    for k in range(5):
        live.write('/wind/speed', 'std_msgs/msg/Float64',
                   serialize_message(Float64(data=float(k))), T0 + k)
    live.flush()
    killed = tmp_path / 'killed'
    killed.mkdir()
    shutil.copyfile(live.mcap_path, killed / 'killed_0.mcap')
    live.close()
    recover(killed, tmp_path / 'fixed')
    (fixed,) = (tmp_path / 'fixed').glob('*.mcap')
    assert _records(fixed)['bridge_sim'][FORMAT_KEY] == str(F.RECORDING_FORMAT)
    recover(SAMPLE, tmp_path / 'sample-copy')
    (copy,) = (tmp_path / 'sample-copy').glob('*.mcap')
    assert FORMAT_KEY not in _records(copy)['bridge_sim']
