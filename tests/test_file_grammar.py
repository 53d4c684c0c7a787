"""The file-content tier (issue 31.10): hostile file contents generated from a small grammar
of each format bridge-sim reads (tests/support/file_grammar.py), each given to every
command that reads that format, one case per class that can behave differently (a class:
a production rule x the consumer reading it).

Formats and consumers:
- a logger's CSV (header, cells, time column, line ends, BOM): identify, spectrum;
- a wind CSV: wind csv --dry-run;
- a bag's metadata.yaml (types, depth, huge lists, custom_data): info, identify, spectrum,
  replay, view, recover;
- MCAP chunks (declared and actual sizes, CRC, compression, truncation; bounded by
  msgs_adapter/mcap/reader.py): info, identify, spectrum, replay, view, recover;
- CDR payloads (Imu, wind/speed, bridge/description: garbage, lengths, NaN, 1e308, JSON
  nested 50 000 deep): identify, spectrum, view;
- bridge YAML numbers (the classes tests/hostile/crafted.py does not hold: 1e308, -0.0,
  int64 + 1, subnormal, hex, numeric strings, missing fields): analyze, continue, sweep,
  identify, spectrum, view.
Live peers (garbage CDR on ROS topics, a hostile WebSocket client) are
tests/test_peer_garbage.py and tests/test_foxglove*.py.

The oracle, for every case: no traceback, no hang, exit 0, 1 or 2 (docs/hardening.md),
no raw control character printed; a failure is exactly one error line naming what is
wrong (and exit 2 for bad input); a success is a correct result: the good file's printed
modes where the rule keeps every sample (``same``), else the truth's modes with a note
that names what was dropped. Commands run in this process (their main(argv)).
"""
from __future__ import annotations

import re
import shutil

import pytest

from bridge_sim.io.work import CHECK_ONLY_ENV
from support import file_grammar as G
from tests.hostile.harness import _is_refusal, run_in_process

pytestmark = pytest.mark.slow  # a whole identification per case, and a bag to write

TIMEOUT_S = 60
RAW_CONTROLS = re.compile('[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\x80-\x9f\u2028\u2029\u202a-\u202e'
                          '\u2066-\u2069]')


@pytest.fixture(scope='module')
def place(tmp_path_factory):
    d = tmp_path_factory.mktemp('grammar')
    y = G.synthetic_accelerations()
    good_csv = G.good_csv(y)
    (d / 'good.csv').write_bytes(good_csv.render())
    G.write_imu_bag(d / 'good', y)
    G.write_imu_bag(d / 'good_none', y, compression='none')
    (d / 'wind_good.csv').write_bytes(G._wind(G.WIND_GOOD))
    return {'dir': d, 'csv': good_csv, 'base': {}}


# --- reading the results -------------------------------------------------------------------
def _mode_lines(out: str) -> list[str]:
    """The printed modes: identify's and spectrum's lines holding a damping in %, without
    names (a renamed channel prints the same numbers)."""
    return [' '.join(re.findall(r'-?\d+\.\d+', ln)) for ln in out.splitlines() if '%' in ln]


def _frequencies(out: str) -> list[float]:
    return [float(x) for ln in _mode_lines(out) for x in ln.split()]


def _has_truth(out: str) -> bool:
    fs = _frequencies(out)
    return all(any(abs(f - t) <= 0.03 * t for f in fs) for t in G.TRUTH_HZ)


def _error_line(err: str) -> str:
    return next(ln for ln in err.splitlines() if ': error: ' in ln)


def _run(argv, monkeypatch, tmp_path, check_only=False):
    if check_only:
        monkeypatch.setenv(CHECK_ONLY_ENV, '1')
    monkeypatch.chdir(tmp_path)
    return run_in_process([str(a) for a in argv], timeout=TIMEOUT_S)


def _base(place, key, argv, monkeypatch, tmp_path, check_only=False):
    """The good file's result for ``key`` (command and format), computed once."""
    if key not in place['base']:
        rc, out, err = _run(argv, monkeypatch, tmp_path, check_only)
        assert rc == 0, (argv, rc, err[-2000:])
        place['base'][key] = out
    return place['base'][key]


LOSS_WORDS = ('skip', 'chunk', 'damaged', 'DAMAGED', 'undecodable', 'cannot be decoded',
              'dropped', 'left out', 'missing', 'lost', 'truncated', 'ignored', 'description')


def _result(cmd: str, out: str):
    """What a command's output says about the data, to compare with the good file's:
    the printed modes (identify, spectrum), the messages per topic (recover, info)."""
    if cmd in ('identify', 'spectrum'):
        return _mode_lines(out)
    if cmd in ('recover', 'info'):
        return sorted(re.findall(r'(/\S+)\s.*?(\d+)(?: msgs)?$', out, re.M))
    return None


def judge(rc, out, err, expect: str, base: str | None, cmd: str) -> str | None:
    """None if the outcome meets ``expect`` (see tests/support/file_grammar.py), else
    what is wrong. ``base``: the good file's output of the same command."""
    if rc in ('hang', 'traceback'):
        return f'a {rc}: {err[-1500:]}'
    if rc not in (0, 1, 2):
        return f'exit {rc}'
    if 'Traceback' in err:
        return 'a traceback on stderr'
    bad = RAW_CONTROLS.search(out + err)
    if bad:
        return f'a raw control character {bad.group()!r} was printed'
    kind, _, words = expect.partition(':')
    words = words.split()
    if rc != 0:
        problem = _is_refusal(err, ros_logs=True, reading=True)
        if problem:
            return f'exit {rc}: {problem}: {err[-1500:]}'
        if kind in ('same', 'same_modes', 'note'):
            return f'refused what it must read: {_error_line(err)}'
        line = _error_line(err)
        if rc != 2:
            return f'exit {rc} for a bad input (expected 2): {line}'
        # 'refuse': the error line names it; 'either': it or the notes before it do
        missing = [w for w in words if w not in (line if kind == 'refuse' else err)]
        return f'the refusal does not name {missing}: {err[-800:]}' if missing else None
    errors = [ln for ln in err.splitlines() if ': error: ' in ln]
    if errors:
        return f'exit 0 with an error line: {errors[0][:300]}'
    if kind == 'refuse':
        return f'accepted what it must refuse (exit 0): {err[-800:]}'
    got = _result(cmd, out)
    if got is None:
        return None
    if kind in ('same', 'any', 'skip') and base is not None and got != _result(cmd, base):
        if kind == 'same':
            return f'a different result: {got[:4]} against {_result(cmd, base)[:4]}'
        if not _noted(out + err, LOSS_WORDS):
            return f'a different result, silently: {got[:4]} against {_result(cmd, base)[:4]}'
    if cmd in ('identify', 'spectrum') and not _has_truth(out):
        return f'exit 0 without the truth {G.TRUTH_HZ} Hz: {_mode_lines(out)[:6]}'
    if kind in ('note', 'either') and words and not _noted(err, words, every=True):
        return f'no note naming {words}: {err[-800:]}'
    return None


def _noted(err, words, every=False):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    test = all if every else any
    return any(test(w in ln for w in words) for ln in lines)


# --- CSV ------------------------------------------------------------------------------------
CSV_CASES = [(rule, cmd) for rule in G.CSV_RULES for cmd in ('identify', 'spectrum')]


@pytest.mark.parametrize('rule, cmd', CSV_CASES, ids=[f'csv-{r}-{c}' for r, c in CSV_CASES])
def test_csv_rule(rule, cmd, place, tmp_path, monkeypatch):
    expect = G.CSV_RULES[rule][1]
    base = _base(place, ('csv', cmd), [cmd, place['dir'] / 'good.csv'], monkeypatch, tmp_path)
    f = tmp_path / 'rec.csv'
    f.write_bytes(G.make_csv(rule, place['csv']))
    rc, out, err = _run([cmd, f], monkeypatch, tmp_path)
    problem = judge(rc, out, err, expect, base, cmd)
    assert problem is None, f'{rule} x {cmd}: {problem}'


@pytest.mark.parametrize('rule', list(G.CSV_RULES), ids=[f'csv-{r}-engines' for r in G.CSV_RULES])
def test_csv_rule_reads_the_same_by_both_engines(rule, place, tmp_path):
    """The CSV reader's second consumer: without pyarrow (engine='python', the csv
    module) every rule is read cell for cell as pyarrow reads it, or refused alike in one
    line."""
    import numpy as np

    from bridge_sim.identification.csvfile import read_csv
    from bridge_sim.identification.errors import IdentificationError

    f = tmp_path / 'rec.csv'
    f.write_bytes(G.make_csv(rule, place['csv']))
    got = {}
    for engine in ('python', 'pyarrow'):
        try:
            got[engine] = read_csv(f, engine=engine)
        except IdentificationError as exc:
            assert '\n' not in str(exc), (engine, str(exc)[:300])
            got[engine] = None
    a, b = got['python'], got['pyarrow']
    assert (a is None) == (b is None), (rule, a, b)
    if a is not None:
        assert a.channels == b.channels and a.notes == b.notes, (a.notes, b.notes)
        assert np.array_equal(a.time_s, b.time_s, equal_nan=True)
        assert np.array_equal(a.acc, b.acc, equal_nan=True)


WIND_CASES = list(G.WIND_RULES)


@pytest.mark.parametrize('rule', WIND_CASES, ids=[f'wind_csv-{r}' for r in WIND_CASES])
def test_wind_csv_rule(rule, place, tmp_path, monkeypatch):
    data, expect = G.WIND_RULES[rule]
    base = _base(place, ('wind',), ['wind', 'csv', place['dir'] / 'wind_good.csv',
                                    '--dry-run'], monkeypatch, tmp_path)
    f = tmp_path / 'wind.csv'
    f.write_bytes(data)
    rc, out, err = _run(['wind', 'csv', f, '--dry-run'], monkeypatch, tmp_path)
    problem = judge(rc, out, err, expect, None, 'wind')
    assert problem is None, f'{rule}: {problem}'
    if rc == 0 and expect == 'same':
        assert out == base, (out[-500:], base[-500:])


# --- bags: metadata.yaml, MCAP chunks, CDR payloads ---------------------------------------
BAG_COMMANDS = {
    'info': (['info', '{bag}'], False),
    'identify': (['identify', '{bag}'], False),
    'spectrum': (['spectrum', '{bag}', '--sensor', 'mid'], False),
    'view': (['view', '{bag}', '--save', '{scratch}/v.rrd'], False),
    'recover': (['recover', '{bag}', '-o', '{scratch}/copy'], False),
    'replay': (['replay', '{bag}', '--rate', '1000', '--wait', '0'], True),
}


def _bag_argv(cmd, bag, tmp_path):
    argv, ros = BAG_COMMANDS[cmd]
    return [a.format(bag=bag, scratch=tmp_path) for a in argv], ros


def _bag_base(place, cmd, monkeypatch, tmp_path, good='good'):
    argv, _ = _bag_argv(cmd, place['dir'] / good, tmp_path)
    out = _base(place, ('bag', cmd, good), argv, monkeypatch, tmp_path)
    for p in ('v.rrd', 'copy'):  # the base run's outputs: the case writes its own
        q = tmp_path / p
        if q.is_dir():
            shutil.rmtree(q)
        elif q.exists():
            q.unlink()
    return out


def _bag_case(place, cmd, bag, expect, monkeypatch, tmp_path, request, good='good'):
    argv, ros = _bag_argv(cmd, bag, tmp_path)
    if ros:  # its own domain; SingleThreadedExecutor (rclpy's EventsExecutor enables
        # faulthandler, which needs a real stderr: in process, stderr is captured)
        request.getfixturevalue('domain_id')
        monkeypatch.setenv('BRIDGE_SIM_EXECUTOR', 'single')
    base = _bag_base(place, cmd, monkeypatch, tmp_path, good)
    rc, out, err = _run(argv, monkeypatch, tmp_path)
    problem = judge(rc, out, err, expect, base, cmd)
    if problem is None and rc == 0 and cmd in ('view', 'recover'):
        problem = _written(cmd, tmp_path)
    return problem, rc, err


def _written(cmd, tmp_path) -> str | None:
    """What a successful view or recover wrote is there and readable: an .rrd starting
    with Rerun's magic; a finalised MCAP copy that the mcap library reads."""
    if cmd == 'view':
        rrd = tmp_path / 'v.rrd'
        ok = rrd.is_file() and rrd.read_bytes()[:4] in (b'RRF2', b'RRF0', b'RRIS')
        return None if ok else f'view exited 0 without a Rerun file: {rrd}'
    from mcap.reader import make_reader

    files = list((tmp_path / 'copy').glob('*.mcap'))
    if not files:
        return 'recover exited 0 without a copy'
    with open(files[0], 'rb') as fh:
        return None if make_reader(fh).get_summary() is not None else 'copy not finalised'


# every command opens a bag through one reader (msgs_adapter.mcap.MessageReader, which
# reads metadata.yaml once); they differ in what they take from it: info shows it,
# replay publishes with its QoS profiles, recover copies it, and identify, spectrum and
# view take their model from custom_data. So a rule on custom_data is a class for each
# of those, and any other rule for info, identify (the reader), replay and recover.
META_CASES = [(rule, cmd) for rule in G.META_RULES for cmd in BAG_COMMANDS
              if cmd in (('info', 'identify', 'spectrum', 'view', 'recover')
                         if rule.startswith('custom_data') else
                         ('info', 'identify', 'replay', 'recover'))]


@pytest.mark.parametrize('rule, cmd', META_CASES, ids=[f'meta-{r}-{c}' for r, c in META_CASES])
def test_metadata_rule(rule, cmd, place, tmp_path, monkeypatch, request):
    make, expect = G.META_RULES[rule]
    bag = G.copy_bag(place['dir'] / 'good', tmp_path / 'bag')
    meta = bag / 'metadata.yaml'
    meta.write_text(make(meta.read_text()))
    problem, rc, err = _bag_case(place, cmd, bag, expect, monkeypatch, tmp_path, request)
    assert problem is None, f'{rule} x {cmd}: {problem}'


# info reads a finalised bag's summary and metadata, not its chunks: it reads a chunk's
# records only where the summary is gone (a truncated file, a record length past the end)
MCAP_CASES = [(rule, cmd) for rule in G.MCAP_RULES for cmd in BAG_COMMANDS
              if cmd != 'info' or rule in ('truncated_in_chunk', 'chunk_record_length_2_62')]


@pytest.mark.parametrize('rule, cmd', MCAP_CASES, ids=[f'mcap-{r}-{c}' for r, c in MCAP_CASES])
def test_mcap_rule(rule, cmd, place, tmp_path, monkeypatch, request):
    make, expect = G.MCAP_RULES[rule]
    good = 'good' if rule.startswith('zstd') else 'good_none'
    bag = G.copy_bag(place['dir'] / good, tmp_path / 'bag')
    f = G.mcap_file(bag)
    f.write_bytes(bytes(make(bytearray(f.read_bytes()))))
    problem, rc, err = _bag_case(place, cmd, bag, expect, monkeypatch, tmp_path, request,
                                 good)
    assert problem is None, f'{rule} x {cmd}: {problem}'


CDR_CONSUMERS = ('identify', 'spectrum', 'view')
CDR_CASES = [(rule, cmd) for rule in G.CDR_RULES for cmd in CDR_CONSUMERS]
CDR_EXPECT = {'imu_nan_accel': 'either:', 'imu_1e308_accel': 'either:',
              'imu_trailing_bytes': 'any'}


@pytest.mark.parametrize('rule, cmd', CDR_CASES, ids=[f'cdr-{r}-{c}' for r, c in CDR_CASES])
def test_cdr_rule(rule, cmd, place, tmp_path, monkeypatch, request):
    make, kind = G.CDR_RULES[rule]
    bag = G.write_bag_with_payload(tmp_path / 'bag', place['dir'] / 'good_none', kind,
                                   make())
    expect = CDR_EXPECT.get(rule, 'skip')
    problem, rc, err = _bag_case(place, cmd, bag, expect, monkeypatch, tmp_path, request,
                                 'good_none')
    assert problem is None, f'{rule} x {cmd}: {problem}'
    if rc == 0 and kind != 'description' and expect == 'skip' and cmd != 'view':
        # one message of 5061 is lost: said (the printed result may be the same)
        assert _noted(err, LOSS_WORDS), f'{rule} x {cmd}: silent: {err[-800:]}'


# --- bridge YAML numbers --------------------------------------------------------------------
BRIDGE_COMMANDS = {
    'analyze': ['analyze', '--config', '{f}'],
    'continue': ['continue', '--config', '{f}'],
    'sweep': ['sweep', '--out', '{scratch}/s', '--config', '{f}'],
    'identify': ['identify', '{csv}', '--config', '{f}'],
    'spectrum': ['spectrum', '{bag}', '--config', '{f}'],
    'view': ['view', '{bag}', '--save', '{scratch}/v.rrd', '--config', '{f}'],
    # (calibrate reads its recordings as identify does, read_csv/read_bag and prepare: its
    # design file is its own consumer of the bridge rules)
    'calibrate': ['calibrate', '{csv}', '--config', '{f}'],
    # (the monitor's twin reads its design through load_twin: the bridge rules, then the
    # twin's own check of what it frees)
    'monitor': ['monitor', '--config', '{f}'],
}
#: a rule whose expectation differs for one consumer
BRIDGE_EXPECT = {('eta_c_zero', 'calibrate'): 'note:eta_c fixed'}
BRIDGE_CASES = [(rule, cmd) for rule in G.BRIDGE_RULES for cmd in BRIDGE_COMMANDS]


@pytest.mark.parametrize('rule, cmd', BRIDGE_CASES,
                         ids=[f'bridge-{r}-{c}' for r, c in BRIDGE_CASES])
def test_bridge_yaml_rule(rule, cmd, place, tmp_path, monkeypatch):
    data, expect = G.BRIDGE_RULES[rule]
    expect = BRIDGE_EXPECT.get((rule, cmd), expect)
    f = tmp_path / 'b.yaml'
    f.write_bytes(data)
    argv = [a.format(f=f, scratch=tmp_path, csv=place['dir'] / 'good.csv',
                     bag=place['dir'] / 'good') for a in BRIDGE_COMMANDS[cmd]]
    rc, out, err = _run(argv, monkeypatch, tmp_path, check_only=True)  # checks only
    problem = judge(rc, out, err, expect, None, f'{cmd} (checks only)')
    assert problem is None, f'{rule} x {cmd}: {problem}'


@pytest.mark.ros
def test_run_reads_a_bridge_file_through_the_same_rule(place, tmp_path, monkeypatch,
                                                       domain_id):
    """`run -p config_file:=` (the node's load_params, checked under CHECK_ONLY too)."""
    f = tmp_path / 'b.yaml'
    f.write_bytes(G.BRIDGE_RULES['span_1e308'][0])
    rc, out, err = _run(['run', '--ros-args', '-p', f'config_file:={f}'], monkeypatch,
                        tmp_path, check_only=True)
    assert judge(rc, out, err, 'refuse:span', None, 'run') is None, err[-2000:]


def test_the_tier_holds_every_format_and_consumer():
    assert {c for _, c in CSV_CASES} == {'identify', 'spectrum'}  # and both engines
    assert {c for _, c in META_CASES} == set(BAG_COMMANDS)
    assert len(CSV_CASES) + len(WIND_CASES) + len(META_CASES) + len(MCAP_CASES) + len(
        CDR_CASES) + len(BRIDGE_CASES) >= 300


# --- calibrate: its options' lists, its outputs, a description's positions ----------------
CALIBRATE_BASE = ['--window', '1200', '--samples', '20']
#: refused once the recording is read (what it names is looked for in the file)
REFUSED_ONCE_READ = {'wind_column_forging_a_line'}
DESIGN_FILE = 'bridge_sim/config/case_study.yaml'


@pytest.fixture(scope='module')
def twin_place(tmp_path_factory):
    """A logger's CSV at two winds (support.twin: the case study perturbed, 4 stations,
    5 Hz, 2 x 1200 s), a copy of the design with a hard link to it, and a bag directory."""
    import os
    from pathlib import Path

    from support.twin import write_csv

    d = tmp_path_factory.mktemp('twin')
    csv = write_csv(d / 'logger.csv', fractions=(0.5, 0.8), hold_s=1200.0)
    design = d / 'design.yaml'
    shutil.copy(Path(__file__).resolve().parents[1] / DESIGN_FILE, design)
    os.link(design, d / 'hard.yaml')
    bag = d / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    return {'csv': csv, 'design': design, 'hard': d / 'hard.yaml', 'bag': bag}


def _digests(*paths):
    import hashlib

    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths]


@pytest.mark.parametrize('rule', list(G.CALIBRATE_RULES),
                         ids=[f'calibrate-{r}' for r in G.CALIBRATE_RULES])
def test_calibrate_rule(rule, twin_place, tmp_path, monkeypatch):
    """Each class once under BRIDGE_SIM_CHECK_ONLY and once for real: a refusal is the
    same one line in both (the checks run before any work, and the dry check runs them
    all), never a traceback after the work; what passes gives exit 0 in both, the real
    run with its result and the note; no raw control character and no forged line is
    printed; the design and the recording are untouched (an output that is an input is
    refused even with --force)."""
    extra, expect = G.CALIBRATE_RULES[rule]
    where = {k: str(v) for k, v in twin_place.items()}
    recording = where['csv']
    if extra[0] == '{bag}':
        recording, extra = where['bag'], extra[1:]
    argv = ['calibrate', recording, '--config', where['design'], *CALIBRATE_BASE,
            *(a.format(d=tmp_path, **where) for a in extra)]
    before = _digests(twin_place['design'], twin_place['csv'])
    runs = {}
    for dry in (True, False):
        if not dry:
            monkeypatch.delenv(CHECK_ONLY_ENV, raising=False)
        rc, out, err = _run(argv, monkeypatch, tmp_path, check_only=dry)
        if dry and rc == 0:
            assert 'inputs checked, nothing done' in err, err[-500:]
        else:
            problem = judge(rc, out, err, expect, None, 'calibrate')
            assert problem is None, f'{rule} ({"dry" if dry else "real"}): {problem}'
        assert not [ln for ln in (out + err).splitlines() if 'warning: forged' in ln
                    and ln.startswith('bridge-sim calibrate: warning: forged')], err[-800:]
        runs[dry] = rc, err
    if rule in REFUSED_ONCE_READ:
        assert runs[True][0] == 0 and runs[False][0] == 2, runs
    elif expect.startswith('refuse'):
        assert _error_line(runs[True][1]) == _error_line(runs[False][1]), runs
    else:
        assert runs[True][0] == 0, runs[True]
    assert _digests(twin_place['design'], twin_place['csv']) == before, 'an input changed'


@pytest.mark.parametrize('rule', list(G.DESCRIPTION_RULES),
                         ids=[f'description-{r}-calibrate' for r in G.DESCRIPTION_RULES])
def test_description_rule_leaves_calibrates_positions_unknown(rule, capsys):
    """A bag's bridge/description with a sensor off the deck or absurd (calibrate's bag
    reader; the monitor's twin reads the same rule live: tests/test_peer_garbage.py):
    the positions are unknown (modes matched by frequency alone) and a warning names
    why, escaped; before, 1e308 was a traceback in the matching and a position off the
    span called every mode one the model lacks."""
    import json

    from bridge_sim.cli.calibrate import _recorded_stations
    from bridge_sim.physics.model.params import BridgeParams
    from support.sensors import description_text

    def text(**first):
        doc = json.loads(description_text(BridgeParams.case_study()))
        doc['sensors'] = [{'name': f's{k}', 'position_m': x} for k, x in
                          enumerate((39.0, 68.25, 97.5, 136.5))]
        doc['sensors'][0].update(first)
        return json.dumps(doc)

    span = BridgeParams.case_study().span
    assert _recorded_stations(text(), span) == {'s0': 39.0, 's1': 68.25, 's2': 97.5,
                                                's3': 136.5}
    fields, words = G.DESCRIPTION_RULES[rule]
    assert _recorded_stations(text(**fields), span) is None
    err = capsys.readouterr().err
    assert words in err and 'sensor positions unknown' in err, err
    assert not RAW_CONTROLS.search(err) and 'forged' not in err.split('\n', 1)[-1], err


def test_the_calibrated_file_reads_back_and_names_its_design_escaped(twin_place, tmp_path,
                                                                    monkeypatch):
    """What calibrate --out writes is a bridge file analyze reads (the file rules: its
    values through the bridge-number rules above); a design whose name holds a newline
    and an ESC is named in the file's header escaped, on one comment line."""
    odd = tmp_path / 'de\nsign\x1b[31m.yaml'
    shutil.copy(twin_place['design'], odd)
    rc, out, err = _run(['calibrate', twin_place['csv'], '--config', odd, *CALIBRATE_BASE,
                         '--stations', G.TWIN_STATIONS, '--out', tmp_path / 'cal.yaml'],
                        monkeypatch, tmp_path)
    assert rc == 0, err[-1500:]
    lines = (tmp_path / 'cal.yaml').read_text().splitlines()
    assert lines[0].startswith('# Calibrated') and 'de\\nsign\\x1b[31m.yaml' in lines[0]
    assert not RAW_CONTROLS.search('\n'.join(lines))
    uc = float(re.search(r'critical \S+ \d+ at ([\d.]+)', out).group(1))
    rc, out, err = _run(['analyze', '--config', tmp_path / 'cal.yaml'], monkeypatch, tmp_path)
    assert rc == 0, err[-1500:]
    assert f'{uc:.2f}' in out, (uc, out[-1500:])  # the forecast's central Uc, to 0.01 m/s


#: the logger's wind column changed: name -> (row index, wind) -> new cell, expectation
CALIBRATE_WIND_RULES = {
    'wind_in_other_units': (lambda i, u: f'{25 * u:.6g}', 'refuse:wind'),
    'wind_spikes_1e300': (lambda i, u: '1e300' if i % 1000 == 0 else f'{u:.6g}',
                          'note:not a wind'),
}


@pytest.mark.parametrize('rule', list(CALIBRATE_WIND_RULES),
                         ids=[f'calibrate-{r}' for r in CALIBRATE_WIND_RULES])
def test_calibrate_wind_column_rule(rule, twin_place, tmp_path, monkeypatch):
    """Winds that are no wind (above 200 m/s: identification.record.MAX_WIND_M_PER_S)
    reach the physics in calibrate (the windows' winds are the fit's abscissa): a column
    25x too large (km/h-like) was calibrated to a Uc of 540 m/s with exit 0, and one
    1e300 reading in 1000 made its window's mean wind 1e297 m/s ('too few winds'). Now
    such readings are ignored with a note: no wind left is one line, a few are dropped."""
    change, expect = CALIBRATE_WIND_RULES[rule]
    rows = twin_place['csv'].read_text().splitlines()
    out = [rows[0]]
    for i, row in enumerate(rows[1:]):
        v = row.split(',')
        v[1] = change(i, float(v[1]))
        out.append(','.join(v))
    f = tmp_path / 'logger.csv'
    f.write_text('\n'.join(out) + '\n')
    rc, out_, err = _run(['calibrate', f, '--config', twin_place['design'], *CALIBRATE_BASE,
                          '--stations', G.TWIN_STATIONS], monkeypatch, tmp_path)
    problem = judge(rc, out_, err, expect, None, 'calibrate')
    assert problem is None, f'{rule}: {problem}'
    if rc == 0:
        assert not re.search(r'at winds [\d.]{6,}', out_), out_  # winds of a bridge
