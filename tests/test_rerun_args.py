"""One Rerun argument group for run, demo and view (issue 20), and the old spellings
still accepted: run --rerun MODE [ARG], demo --view / --no-rerun."""
from __future__ import annotations

import pytest

from bridge_sim.cli.main import build_parser
from bridge_sim.cli.rerun_args import choose, from_legacy
from bridge_sim.errors import CliError

GROUP = {'--spawn', '--headless', '--connect', '--serve', '--url', '--save', '--stdout',
         '--no-rerun', '--bind', '--port', '--web-port'}


def _options(command):
    parser = build_parser(command)
    sub = next(a for a in parser._actions if a.dest == 'command').choices[command]
    return sub, {s for a in sub._actions for s in a.option_strings}


@pytest.mark.parametrize('command', ['run', 'demo', 'view'])
def test_the_three_commands_share_one_group(command):
    _, opts = _options(command)
    assert GROUP <= opts, GROUP - opts


def _args(command, argv):
    sub, _ = _options(command)
    return sub.parse_args(argv)


def test_run_keeps_its_first_spelling():
    a = _args('run', ['--rerun', 'save', 'x.rrd'])
    from_legacy(a)
    assert choose(a, 'off') .mode == 'save' and choose(a, 'off').target == 'x.rrd'
    a = _args('run', ['--rerun', 'connect', 'rerun+http://127.0.0.1:9/proxy'])
    from_legacy(a)
    c = choose(a, 'off')
    assert (c.mode, c.target) == ('connect', 'rerun+http://127.0.0.1:9/proxy')
    a = _args('run', ['--rerun', 'spawn'])
    from_legacy(a)
    assert choose(a, 'off').mode == 'spawn'
    a = _args('run', ['--rerun', 'serve', '127.0.0.2'])
    from_legacy(a)
    assert (choose(a, 'off').mode, choose(a, 'off').bind) == ('serve', '127.0.0.2')
    a = _args('run', ['--rerun', 'bogus'])
    with pytest.raises(CliError, match='--rerun mode must be spawn, serve'):
        from_legacy(a)
    assert choose(_args('run', []), 'off') is None  # run's default: no Rerun output


def test_defaults_and_refusals():
    from pathlib import Path

    demo = _args('demo', [])
    c = choose(demo, 'save', Path('out/demo.rrd'))
    assert (c.mode, c.target) == ('save', 'out/demo.rrd')
    assert choose(_args('demo', ['--no-rerun']), 'save', Path('d.rrd')) is None
    c = choose(_args('view', ['f.mcap', '--serve', '--bind', '127.0.0.1', '--port', '9877']),
               'spawn-or-save', Path('f.rrd'))
    assert (c.mode, c.bind, c.port) == ('serve', '127.0.0.1', 9877)
    c = choose(_args('view', ['f.mcap', '--serve', '--save', 'x.rrd']), 'spawn-or-save',
               Path('f.rrd'))
    assert c.mode == 'serve'  # a live stream before the file, as view always did
    with pytest.raises(CliError, match='--no-rerun contradicts --serve'):
        choose(_args('demo', ['--no-rerun', '--serve']), 'save', Path('d.rrd'))
    with pytest.raises(CliError, match='empty file name'):
        choose(_args('view', ['f.mcap', '--save', '']), 'spawn-or-save', Path('f.rrd'))
