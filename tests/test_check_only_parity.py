"""BRIDGE_SIM_CHECK_ONLY runs the checks the real run runs (issue 31.7): a command line the
real run refuses before its work is refused the same way, with the same line, under the
dry check; and checks that used to come after the work (symlinked sweep outputs) come
before it. A sweep cache chunk that is a symbolic link, FIFO or directory is set aside and
the rerun succeeds. Commands run in this process (tests/support/cli.py); `run` builds a
real rclpy node on the test's own domain."""
from __future__ import annotations

import os

import pytest

from bridge_sim.io.work import CHECK_ONLY_ENV
from support.cli import run_cli

pytestmark = pytest.mark.slow  # real nodes, sweeps, the real run beside the dry check


def _error(res) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ': error: ' in ln]
    assert len(lines) == 1 and 'Traceback' not in res.stderr, res.stderr[-2000:]
    return lines[0]


def _same_refusal(monkeypatch, *argv, real: bool = True) -> str:
    """The error line of ``argv`` under BRIDGE_SIM_CHECK_ONLY (exit 2), equal to the real
    run's (when ``real``: the real run refuses before any work, so it is quick)."""
    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    dry = run_cli(*argv, timeout=120)
    assert dry.returncode == 2, (dry.returncode, dry.stderr[-2000:])
    line = _error(dry)
    if real:
        monkeypatch.delenv(CHECK_ONLY_ENV)
        wet = run_cli(*argv, timeout=120)
        assert wet.returncode == 2, (wet.returncode, wet.stderr[-2000:])
        assert _error(wet) == line
    return line


@pytest.fixture
def bad_yaml(tmp_path):
    p = tmp_path / 'bad.yaml'
    p.write_text('bridge:\n  span: [1\n')
    return p


@pytest.mark.ros
@pytest.mark.parametrize('param, want', [
    ('config_file:={bad}', 'not valid YAML'),
    ('config_file:={missing}', 'does not exist'),
    ('record_path:={existing}', 'already exists'),
    ('sensor_stations:=[0.5, 1.5]', 'strictly between 0 and 1'),  # dormant: sensors off
])
def test_run_refuses_under_check_only_what_the_node_refuses(domain_id, monkeypatch, tmp_path,
                                                            bad_yaml, param, want):
    (tmp_path / 'existing').mkdir()
    p = param.format(bad=bad_yaml, missing=tmp_path / 'missing.yaml',
                     existing=tmp_path / 'existing')
    line = _same_refusal(monkeypatch, 'run', '--ros-args', '-p', p)
    assert line.startswith('bridge-sim run: error: ') and want in line, line


@pytest.mark.ros
def test_run_with_good_ros_args_stops_before_creating_anything(domain_id, monkeypatch,
                                                               tmp_path):
    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    bag = tmp_path / 'rec'
    res = run_cli('run', '--ros-args', '-p', 'real_time_factor:=5.0', '-p',
                  f'record_path:={bag}', timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert 'inputs checked, nothing done' in res.stderr
    assert not os.path.lexists(bag)  # the node stopped before its recorder


@pytest.mark.parametrize('vary', ['ce_b=40:80:0', 'ce_b=40:80:1', 'ce_b=40:80:-3',
                                  'nosuch=1:2:3'])
def test_continue_vary_is_checked_before_the_dry_stop(monkeypatch, vary):
    line = _same_refusal(monkeypatch, 'continue', '--vary', vary)
    assert '--vary' in line, line


def test_record_onto_an_existing_directory_is_refused_dry(monkeypatch, tmp_path):
    (tmp_path / 'bag').mkdir()
    line = _same_refusal(monkeypatch, 'record', '-o', str(tmp_path / 'bag'), '--duration',
                         '1', real=False)  # (the real record refuses it the same way:
    assert 'already exists' in line, line    # BagWriter's check_new_bag, before ROS)


@pytest.fixture
def small_bag(tmp_path):
    from std_msgs.msg import Float64

    from support.bags import write_bag

    return write_bag(tmp_path / 'src', [('/wind/speed', 'std_msgs/msg/Float64',
                                         Float64(data=float(i)), i * 10**8, i * 10**8)
                                        for i in range(5)])


@pytest.mark.parametrize('where, want', [('existing', 'already exists'),
                                         ('inside', 'must not be the source or inside it'),
                                         ('dotmcap', 'without .mcap')])
def test_recover_output_is_checked_before_the_dry_stop(monkeypatch, tmp_path, small_bag,
                                                       where, want):
    (tmp_path / 'existing').mkdir()
    out = {'existing': tmp_path / 'existing', 'inside': small_bag / 'copy',
           'dotmcap': tmp_path / 'copy.mcap'}[where]
    line = _same_refusal(monkeypatch, 'recover', '-o', str(out), str(small_bag))
    assert want in line, line
    assert not os.path.lexists(tmp_path / 'copy.mcap') and not os.path.lexists(
        small_bag / 'copy')


SWEEP = ('--wind', '30:40:2', '--amplitude', '0.2:2.5:2', '--n-intervals', '16', '--dt',
         '0.02', '--max-time', '600', '--chunk-size', '2', '--no-progress')


@pytest.mark.parametrize('name', ['sweep.json', 'members.parquet', 'separatrix.csv',
                                  'basin_map.png', 'chunks'])
def test_a_symlinked_sweep_output_is_found_before_any_work(monkeypatch, tmp_path, name):
    out = tmp_path / 'o'
    out.mkdir()
    target = tmp_path / 'elsewhere'
    target.mkdir()
    os.symlink(target / 'x' if name != 'chunks' else target, out / name)
    line = _same_refusal(monkeypatch, 'sweep', '--out', str(out), *SWEEP)
    assert 'symbolic link' in line and name in line, line
    assert os.listdir(target) == [] and sorted(os.listdir(out)) == [name]  # nothing done


@pytest.mark.parametrize('kind', ['symlink', 'fifo', 'directory', 'dangling'])
def test_a_cache_chunk_that_is_not_a_file_is_set_aside_and_the_rerun_succeeds(
        tmp_path, kind):
    from bridge_sim.ensemble import outputs

    out = tmp_path / 'o'
    first = run_cli('sweep', '--out', str(out), *SWEEP, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    want = outputs.read_members(out / 'members.parquet')
    chunk = out / 'chunks' / '00000.npz'
    good = chunk.read_bytes()
    chunk.unlink()
    victim = tmp_path / 'victim.npz'
    victim.write_bytes(b'not a chunk')
    {'symlink': lambda: os.symlink(victim, chunk), 'fifo': lambda: os.mkfifo(chunk),
     'directory': chunk.mkdir, 'dangling': lambda: os.symlink(tmp_path / 'gone', chunk)
     }[kind]()
    again = run_cli('sweep', '--out', str(out), *SWEEP, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert 'cached chunk 00000.npz is' in again.stderr and 'set aside' in again.stderr
    assert outputs.read_members(out / 'members.parquet') == want  # the same results
    assert chunk.is_file() and not chunk.is_symlink() and chunk.read_bytes()[:2] == good[:2]
    assert victim.read_bytes() == b'not a chunk'  # the link's target untouched
    assert os.path.lexists(out / 'chunks' / '00000.npz.set-aside')
    third = run_cli('sweep', '--out', str(out), *SWEEP, timeout=300)  # and it stays clean
    assert third.returncode == 0 and 'set aside' not in third.stderr, third.stderr[-2000:]


@pytest.mark.ros
@pytest.mark.parametrize('argv, want', [
    (['--fmax', '0.05'], '--fmax 0.05 Hz is not above --fmin 0.1 Hz'),
    (['--fmin', '1', '--fmax', '1'], '--fmax 1 Hz is not above --fmin 1 Hz'),
    (['--ros-args', '-p', 'fmax_hz:=0.05'], 'fmax_hz 0.05 Hz is not above fmin_hz 0.1 Hz'),
])
def test_monitor_refuses_an_empty_band_before_any_work(domain_id, monkeypatch, argv, want):
    """A band that holds nothing (fmax at or below fmin, a subnormal fmax) made every
    window identify nothing, for as long as the monitor ran: refused in one line, by the
    command's flags and by the node's parameters, under the dry check too."""
    line = _same_refusal(monkeypatch, 'monitor', '--duration', '1', *argv)
    assert want in line, line


@pytest.mark.parametrize('command', ['identify', 'calibrate'])
@pytest.mark.parametrize('how', ['same path', 'hard link', 'inside the bag'])
def test_an_output_that_is_an_input_is_refused_before_any_work(monkeypatch, tmp_path,
                                                               command, how):
    """identify's and calibrate's outputs against their inputs, even with --force: the
    design file (--config) by its path or a hard link to it (it was overwritten by the
    calibrated or identified output), and a file inside the bag being read (its
    metadata.yaml)."""
    import shutil
    from pathlib import Path

    design = tmp_path / 'design.yaml'
    shutil.copy(Path(__file__).resolve().parents[1] / 'bridge_sim/config/case_study.yaml',
                design)
    os.link(design, tmp_path / 'hard.yaml')
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    out = {'same path': design, 'hard link': tmp_path / 'hard.yaml',
           'inside the bag': bag / 'metadata.yaml'}[how]
    before = design.read_bytes(), (bag / 'metadata.yaml').read_bytes()
    line = _same_refusal(monkeypatch, command, bag, '--config', design, '--json', out,
                         '--force')
    want = 'inside the recording' if how == 'inside the bag' else 'the same file as --config'
    assert want in line, line
    assert (design.read_bytes(), (bag / 'metadata.yaml').read_bytes()) == before


def test_outputs_beside_a_bag_pass_the_checks(monkeypatch, tmp_path):
    """calibrate with a bag directory and two outputs beside it: every check passes (the
    check of the second output against the bag called a name the first had rebound:
    TypeError, a traceback)."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag_0.mcap').write_bytes(b'')
    monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    r = run_cli('calibrate', bag, '--config', 'bridge_sim/config/case_study.yaml', '--json',
                tmp_path / 'r.json', '--out', tmp_path / 'c.yaml', '--png', tmp_path / 'p.png',
                timeout=120)
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stderr[-2000:]
    assert 'inputs checked, nothing done' in r.stderr


def test_a_recording_given_with_its_bag_is_refused_before_any_work(monkeypatch, tmp_path):
    """A bag directory and a file inside it given to calibrate are one recording: its
    windows would be fitted twice (every std too small by sqrt 2, silently)."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'bag_0.mcap').write_bytes(b'')
    line = _same_refusal(monkeypatch, 'calibrate', bag, bag / 'bag_0.mcap', '--config',
                         'bridge_sim/config/case_study.yaml')
    assert 'is given twice (the bag' in line, line


@pytest.mark.parametrize('argv, want', [
    (['--early-warning', '--n-intervals', '64'], '--n-intervals: not used by --early-warning'),
    (['--early-warning', '--low', '10', '--view'], '--low, --view: not used by'),
    (['--step-hold', '1200'], '--step-hold is for --early-warning'),
])
def test_demo_refuses_options_its_run_would_ignore(monkeypatch, tmp_path, argv, want):
    """demo --early-warning runs a fixed plan (the perturbed case study, N = 32, five wind
    steps): the triangle's options given with it were ignored without a word (a run at
    N = 32 for one asked at 64), and --step-hold without it too."""
    line = _same_refusal(monkeypatch, 'demo', '--out', tmp_path, *argv)
    assert want in line, line
