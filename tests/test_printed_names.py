"""Issue 31.3: a name from outside (a CSV channel, a bag topic, a file name) is printed
through one rule (``bridge_sim.io.paths.plain``): control characters escaped, so an ESC
sequence cannot recolour the terminal and a newline in a name cannot forge a line such
as ``bridge-sim spectrum: error: ...``. Hostile names through the real commands."""
import numpy as np
import pytest

from bridge_sim.identification.synthetic import beam_shapes, modal_record
from bridge_sim.io.paths import controls_escaped, plain
from support.cli import run_cli

FORGED = 'bridge-sim spectrum: error: forged'
HOSTILE = ('red\x1b[31mX', f'nl\n{FORGED}', 'cr\rsecret', 'bidi\u202eevil')
# a CSV line cannot hold a newline or CR in a header (the reader splits lines first)
IN_CSV = ('red\x1b[31mX', f'nel\x85{FORGED}', 'bs\x08\x08\x08secret', 'bidi\u202eevil')


def _check(out: str, err: str):
    text = out + err
    assert '\x1b' not in text and '\u202e' not in text
    for line in text.splitlines():
        assert not line.startswith(FORGED), line
        assert not line.startswith('secret'), line
    assert '\\r' not in text.replace('\\rsecret', '')  # only the name's own, escaped


def test_plain_is_one_rule_for_any_name():
    for name in HOSTILE:
        shown = plain(name)
        assert shown.isprintable() and shown.startswith(name[:2])
    assert plain('a\\b') == 'a\\\\b'  # a backslash is escaped: an escape cannot be faked
    assert plain('x' * 500, 30) == 'x' * 10 + '...' + 'x' * 17
    assert controls_escaped('a\x1b[0m\nb', keep='\n') == 'a\\x1b[0m\nb'


def _csv(path, names):
    fs = 20.0
    y = modal_record([0.35, 0.62], [0.01, 0.012], beam_shapes([0.3, 0.6], 2), fs, 600,
                     seed=1)
    quoted = ['"' + n.replace('"', '""') + '"' for n in names]
    lines = ['time_s,' + ','.join(quoted)]
    lines += [','.join([repr(i / fs)] + [repr(float(v)) for v in row] + ['nan'] * (
        len(names) - y.shape[1])) for i, row in enumerate(y)]
    path.write_text('\n'.join(lines) + '\n')
    return path


@pytest.mark.parametrize('command', ['identify', 'spectrum'])
def test_hostile_csv_headers_are_printed_escaped(tmp_path, command):
    """Two good channels with hostile names and two dead ones (each named in a note)."""
    path = _csv(tmp_path / 'log.csv', IN_CSV)
    r = run_cli(command, path)
    _check(r.stdout, r.stderr)
    shown = r.stdout + r.stderr
    assert '\x85' not in shown and '\x08' not in shown
    assert 'red\\x1b[31mX' in shown and f'nel\\x85{FORGED}' in shown, shown
    assert 'bs\\x08\\x08\\x08secret' in shown


@pytest.mark.slow
def test_hostile_topic_names_are_printed_escaped(tmp_path):
    """Sensors whose topic names hold ESC, newline, CR and a bidi override: info,
    identify and spectrum show each escaped, and forge no line."""
    from bridge_sim.identification.synthetic import beam_shapes, modal_record
    from bridge_sim.sim.monitoring import SensorBatch
    from support.sensors import write_sensor_bag

    fs = 20.0
    y = modal_record([0.35, 0.62], [0.01, 0.012], beam_shapes([0.2, 0.4, 0.6, 0.8], 2),
                     fs, 600, seed=1)
    t = np.arange(len(y)) / fs
    batch = SensorBatch(t, y, HOSTILE, 1e-6)
    bag = tmp_path / 'bag'
    write_sensor_bag(bag, batch, 20.0)
    for argv in (['info', bag], ['identify', bag], ['spectrum', bag, '--segment', '100']):
        r = run_cli(*argv)
        assert r.returncode == 0, (argv, r.stderr)
        _check(r.stdout, r.stderr)
        assert 'nl\\nbridge-sim' in r.stdout + r.stderr, (argv, r.stdout)


def test_a_hostile_file_name_is_printed_escaped(tmp_path):
    path = _csv(tmp_path / f'x\x1b[2J\n{FORGED}.csv', ('a', 'b'))
    for command in ('identify', 'spectrum'):
        r = run_cli(command, path)
        _check(r.stdout, r.stderr)


def test_the_readers_messages_escape_topic_names(tmp_path):
    """The error a corrupt recorded message raises (replay and view print it as their
    'skipped' warning) shows its hostile topic and type names escaped."""
    from msgs_adapter.mcap import MessageReader, UndecodableMessageError
    from support.bags import write_bag

    topic = f'/sensors/x\n{FORGED}\x1b[0m/imu'
    bag = write_bag(tmp_path / 'bag', [(topic, 'sensor_msgs/msg/Imu', b'\0\1\0\0\xff', 1, 1)])
    (m,) = list(MessageReader(bag))
    with pytest.raises(UndecodableMessageError) as info:
        m.decode()
    text = str(info.value)
    assert text.isprintable() and f'x\\n{FORGED}\\x1b[0m' in text, text


def test_view_shows_hostile_topics_frame_ids_and_statuses_escaped(tmp_path, bridge):
    """Names that reach the Rerun view by other paths: a recording's sensor topic and
    frame id holding a newline and an ESC, a deck topic of the wrong type with such a name
    in it, and a /diagnostics status whose name and message hold them. `view --save`
    prints nothing raw, and the text log in the .rrd (log/events) holds each escaped."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from bridge_sim.ros.sensors import imu_msg
    from support.bags import write_bag
    from support.rerun import frames_of, node_messages, read_rrd, simulate

    params, msm = bridge
    frames = frames_of(simulate(params, msm, 60))
    msgs = list(node_messages(frames))
    t0 = msgs[0].log_time_ns
    nasty = f'x\n{FORGED}\x1b[31m'
    for k in range(20):
        t = t0 + k * 10**7
        msgs.append((f'/sensors/{nasty}/imu', 'sensor_msgs/msg/Imu',
                     imu_msg(t, f'frame\n{FORGED}\x1b[0m', 9.8, 1e-6), t, t))
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=f'peer {nasty}',
                              message=f'said\n{FORGED}\x1b[2J', hardware_id='/peer',
                              values=[KeyValue(key='k', value='v')])
    msgs.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                 DiagnosticArray(status=[status]), t0 + 5 * 10**7, t0 + 5 * 10**7))
    msgs.append((f'/deck/{nasty}', 'std_msgs/msg/Float64', b'\0\1\0\0' + bytes(8),
                 t0 + 6 * 10**7, t0 + 6 * 10**7))
    bag = write_bag(tmp_path / 'bag', msgs)
    out = tmp_path / 'view.rrd'
    r = run_cli('view', bag, '--save', out)
    assert r.returncode == 0, r.stderr[-2000:]
    _check(r.stdout, r.stderr)
    texts = [t[0] for t in read_rrd(out)['/log/events']['cols']['TextLog:text']]
    for text in texts:
        assert text.isprintable(), text
    joined = '\n'.join(texts)
    assert f'x\\n{FORGED}\\x1b[31m' in joined, texts  # the sensor topic, escaped
    assert f'said\\n{FORGED}\\x1b[2J' in joined, texts  # the peer's status message


@pytest.mark.ros
def test_replay_skips_topics_ros_refuses_and_says_so_escaped(tmp_path, subprocess_env):
    """A recording's topic named with a newline, an ESC or a CR cannot be published (ROS
    refuses the name): `replay` says so once per topic, the name escaped, and replays
    the rest (it was a traceback holding the raw name)."""
    import subprocess

    from std_msgs.msg import Float64

    from support.bags import write_bag

    msgs = [('/wind/speed', 'std_msgs/msg/Float64', Float64(data=20.0), 10**9 + k * 10**7,
             10**9 + k * 10**7) for k in range(10)]
    msgs += [(f'/sensors/{name}/imu', 'std_msgs/msg/Float64', Float64(data=1.0),
              10**9 + k * 10**7, 10**9 + k * 10**7) for k in range(10) for name in HOSTILE]
    bag = write_bag(tmp_path / 'bag', msgs)
    r = subprocess.run(['bridge-sim', 'replay', str(bag), '--rate', '100', '--wait', '0',
                        '--progress', '0'], capture_output=True, text=True,
                       env=subprocess_env, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert 'Traceback' not in r.stderr, r.stderr[-2000:]
    _check(r.stdout, r.stderr)
    refused = [ln for ln in r.stderr.splitlines() if 'not replayed' in ln]
    assert len(refused) == len(HOSTILE), r.stderr
    assert any(f'nl\\n{FORGED}' in ln for ln in refused), refused
    assert 'published 10 messages' in r.stdout, r.stdout
