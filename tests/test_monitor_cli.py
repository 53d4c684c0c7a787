"""'bridge-sim monitor': bad input refused in one line, and the installed command as a
process beside 'bridge-sim run' and 'bridge-sim wind' (real DDS, a real .rrd)."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from bridge_sim.cli.main import main as cli_main

BIN = Path(sys.prefix) / 'bin'


@pytest.mark.parametrize('argv, what', [
    (['--window', '0'], '--window'),
    (['--hop', 'x'], '--hop'),
    (['--margin-warn', '-1'], '--margin-warn'),
    (['--no-rerun', '--save', 'x.rrd'], '--no-rerun'),
])
def test_bad_options_are_refused_before_any_work(argv, what, capsys):
    try:
        rc = cli_main(['monitor', *argv])
    except SystemExit as e:  # argparse: usage, then its one error line
        rc = e.code
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and what in err[-1] and 'error' in err[-1], err


def test_an_existing_json_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / 'f.json'
    out.write_text('keep')
    assert cli_main(['monitor', '--json', str(out), '--duration', '1']) == 2
    assert out.read_text() == 'keep' and '--force' in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.ros
def test_monitor_process_beside_run_and_wind(tmp_path, subprocess_env):
    from rerun.chunk import RrdReader

    env = subprocess_env
    node = subprocess.Popen(
        [str(BIN / 'bridge-sim'), 'run', '--ros-args', '-p', 'real_time_factor:=50.0',
         '-p', 'sensors:=true', '-p', 'sensor_rate:=5.0', '-p', 'n_intervals:=32',
         '-p', 'time_step:=0.04', '-p', 'turbulence_intensity:=0.1',
         '-p', 'initial_amplitude:=0.0', '-p', 'initial_wind_speed:=20.0'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wind = subprocess.Popen([str(BIN / 'bridge-sim'), 'wind', 'constant', '20', '--rate',
                             '10', '--quiet'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    out, rrd = tmp_path / 'forecast.json', tmp_path / 'monitor.rrd'
    # stopped by Ctrl-C once it has printed three windows (a bridge-time condition: a
    # --duration in wall seconds failed whenever the loaded machine put the node behind);
    # the deadline only guards against a hang
    mon = subprocess.Popen(
        [str(BIN / 'bridge-sim'), 'monitor', '--window', '300', '--hop', '100',
         '--fmin', '0.2', '--fmax', '2', '--json', str(out), '--save', str(rrd)],
        env=env, stdout=subprocess.PIPE, stderr=(tmp_path / 'err.txt').open('w'),
        text=True)  # stderr to a file: a full pipe nobody reads would block it
    guard = threading.Timer(1200, mon.kill)
    guard.start()
    try:
        shown = []
        for line in mon.stdout:
            shown.append(line)
            if sum(ln.startswith('window ') for ln in shown) >= 3:  # a forecast needs 3
                mon.send_signal(signal.SIGINT)
                break
        rest, _ = mon.communicate(timeout=120)
    finally:
        guard.cancel()
        if mon.poll() is None:
            mon.kill()
        wind.send_signal(signal.SIGINT)
        node.send_signal(signal.SIGTERM)
        node.communicate(timeout=20)
        wind.communicate(timeout=20)
    stdout, err = ''.join(shown) + rest, (tmp_path / 'err.txt').read_text()
    assert mon.returncode == 130, stdout + err  # stopped by the signal, outputs written
    mon = subprocess.CompletedProcess(mon.args, mon.returncode, stdout, err)
    assert 'Traceback' not in mon.stderr
    lines = [ln for ln in mon.stdout.splitlines() if ln.startswith('window ')]
    assert len(lines) >= 2 and all('wind 20.00 m/s' in ln for ln in lines), mon.stdout
    doc = json.loads(out.read_text())
    assert doc['schema'] == 'bridge-sim-forecast/1' and doc['windows'] >= 2
    # one steady wind: no trend to extrapolate, and the reason says so
    assert doc['forecast'] is None and 'winds span only' in doc['reason']
    paths = {c.entity_path for c in RrdReader(rrd).store().stream()}
    assert any(p.startswith('/early_warning/frequency/') for p in paths), paths
    assert '/early_warning/damping/windows' in paths, paths
