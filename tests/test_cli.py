"""The bridge-sim command line as a user meets it: help for every command, clear errors."""
import subprocess
import sys
from pathlib import Path

import pytest

from bridge_sim.cli.main import COMMANDS

EXE = str(Path(sys.prefix) / 'bin' / 'bridge-sim')


def run(*args, env=None):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=60, env=env)


def test_top_level_help_lists_every_command():
    out = run('--help')
    assert out.returncode == 0
    for name, (_, helptext) in COMMANDS.items():
        assert name in out.stdout and helptext in out.stdout


@pytest.mark.parametrize('name', list(COMMANDS))
def test_each_command_has_help_with_an_example(name):
    out = run(name, '--help')
    assert out.returncode == 0, out.stderr
    # an indented example line, not argparse's own 'usage: bridge-sim NAME' line
    examples = [ln for ln in out.stdout.splitlines()
                if ln.startswith((' ', '\t')) and ln.strip().startswith(f'bridge-sim {name} ')]
    assert examples, f'no example line in bridge-sim {name} --help:\n{out.stdout}'


def test_no_command_prints_help_and_fails():
    out = run()
    assert out.returncode == 2 and 'COMMAND' in out.stdout


@pytest.mark.parametrize('args, match', [
    (['wind', 'ramp', '20', '-3', '10', '--dry-run'], 'to must be >= 0'),
    (['wind', 'constant', '30', '--rate', '0', '--dry-run'], '--rate must be'),
    (['wind', 'sine', '10', '20', '60', '--duration', '10', '--dry-run'], 'negative speeds'),
    (['wind', 'csv', '/nonexistent.csv', '--dry-run'], 'cannot read wind file'),
    (['run', '--rerun', 'projector'], 'spawn, serve, save PATH or connect URL'),
    (['demo', '--real-time-factor', '0'], '--real-time-factor must be > 0'),
])
def test_bad_arguments_get_a_clear_message(args, match):
    out = run(*args)
    assert out.returncode == 2, out.stdout + out.stderr
    assert match in out.stderr
    assert 'Traceback' not in out.stderr


def test_wind_dry_run_prints_the_profile():
    out = run('wind', 'triangle', '20', '40', '10', '--rate', '1', '--dry-run')
    assert out.returncode == 0
    rows = [tuple(map(float, r.split(','))) for r in out.stdout.split()[1:]]
    assert rows[0] == (0.0, 20.0) and rows[10] == (10.0, 40.0) and rows[-1] == (20.0, 20.0)


def test_wind_csv_profile(tmp_path):
    f = tmp_path / 'w.csv'
    f.write_text('time,speed\n0,10\n10,30\n')
    out = run('wind', 'csv', str(f), '--rate', '1', '--dry-run')
    assert out.returncode == 0 and '5,20' in out.stdout
    f.write_text('0,10\n5,x\n')
    out = run('wind', 'csv', str(f), '--dry-run')
    assert out.returncode == 2 and 'w.csv:2' in out.stderr
