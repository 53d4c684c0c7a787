"""The main job: `bridge-sim demo` in its short form, as a user runs it."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros


def test_demo_quick_hysteresis_loop(tmp_path, subprocess_env):
    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    report = tmp_path / 'report.json'
    out = subprocess.run([str(exe), 'demo', '--quick', '--out', str(tmp_path / 'rec'),
                          '--report', str(report)], env=subprocess_env, capture_output=True,
                         text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'jump up' in out.stdout and 'jump down' in out.stdout
    r = json.loads(report.read_text())
    up, mup = r['fd_jump_up_m_per_s'], r['msm_jump_up_m_per_s']
    down = r['fd_jump_down_m_per_s']
    # Issue 7: the jump up at or above Uc and within 3 % of the amplitude equation's jump
    # under the same wind (measured: 0.0-0.1 %); the jump down within 3 % of U* (measured
    # -2.5 %: the slow passage through the fold delays it, in proportion to rate^(2/3)).
    assert up >= r['Uc_m_per_s']
    assert up == pytest.approx(mup, rel=0.03)
    assert down == pytest.approx(r['U_star_m_per_s'], rel=0.03)
    # the amplitude reached is the galloping branch (a+ ~ 1 % of the span and more)
    assert r['peak_amplitude_m'] == pytest.approx(r['a_plus_at_peak_m'], rel=0.03)

    # The files named exist and open: the bag with the independent rosbags reader...
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = Path(r['bag'])
    assert bag.is_dir() and (bag / 'metadata.yaml').is_file()
    counts = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/deck/displacement':
                assert len(msg.data) == 129
    assert counts['/deck/displacement'] == r['frames']
    assert counts['/deck/modal_amplitude'] == r['frames']
    assert counts['/clock'] == r['frames'] and counts['/diagnostics'] >= 3
    assert counts['/wind/speed'] > 10  # the wind input is part of the recording
    # ... and the .rrd with rerun's own verifier
    rrd = Path(r['rrd'])
    v = subprocess.run([str(Path(sys.prefix) / 'bin' / 'rerun'), 'rrd', 'verify', str(rrd)],
                       capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr


def test_curated_sample_recording_opens():
    """recordings/samples/demo-hysteresis: the demo's run, kept in git for users."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from msgs_adapter.mcap.io import summarize

    bag = Path(__file__).resolve().parent.parent / 'recordings' / 'samples' / 'demo-hysteresis'
    info = summarize(bag)
    assert info.finalized and info.message_count > 10000
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        amps = [reader.deserialize(raw, c.msgtype).data
                for c, _, raw in reader.messages()
                if c.topic == '/deck/modal_amplitude']
    # it shows the loop: from rest-ish to galloping (~3 m) and back
    assert max(amps) > 2.5 and amps[-1] < 0.5 and min(amps) < 1e-3
