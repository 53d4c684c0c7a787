"""The Rerun view: a live run and a converted recording, as real .rrd files.

No mocks: the FD model and the MSM amplitude equation produce the frames, RerunSink writes
real .rrd files, the `rerun` CLI from this environment verifies them (`rerun rrd verify`)
and Rerun's own reader (rerun.chunk.RrdReader) reads them back. Recordings are real MCAP
bags written by msgs_adapter.mcap_io.BagWriter from real rclpy messages.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bridge_sim.cli import main as cli
from bridge_sim.physics.msm import critical_mode
from bridge_sim.physics.params import BridgeParams
from bridge_sim.sim.frame import Event, Frame
from bridge_sim.sim.runtime import BridgeRuntime, RuntimeConfig

rr = pytest.importorskip('rerun')
from rerun.chunk import RrdReader  # noqa: E402

from msgs_adapter.rerun import view as rv  # noqa: E402
from msgs_adapter.rerun.view import (  # noqa: E402
    RerunSink,
    ViewerError,
    frames_from_messages,
    start_viewer,
    stop_viewer,
)

RERUN = Path(sys.prefix) / 'bin' / 'rerun'
T0 = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z, an epoch anchor like the node's
PER_FRAME_ENTITIES = ('/bridge/deck', '/bridge/cable', '/series/wind', '/series/amplitude',
                      '/series/displacement', '/bifurcation/operating_point')
STATIC_ENTITIES = ('/bridge', '/bridge/towers', '/bridge/rest', '/bifurcation/axes',
                   '/bifurcation/branches/stable', '/bifurcation/branches/unstable',
                   '/bifurcation/markers')


@pytest.fixture(scope='module')
def bridge():
    p = BridgeParams.case_study()
    return p, critical_mode(p)


def simulate(params, msm, n_frames: int, *, steps_per_frame: int = 2, U0=33.0, U1=36.0,
             a0_m: float = 0.5):
    """Frames and events as the node builds them (SI, epoch-anchored stamps).

    The wind ramps from U0 to U1 [m/s] (crossing Uc = 34.2 m/s with the defaults, so
    there is a regime change); the FD model (N = 128, dt = 0.01) and the MSM amplitude
    equation advance side by side from a0_m on the critical mode.
    """
    rt = BridgeRuntime(params, RuntimeConfig(n_intervals=128, time_step=0.01 / params.Omega,
                                             initial_amplitude=a0_m, initial_wind_speed=U0))
    assert rt.msm.mode.label == msm.mode.label
    items, regime = [], None
    for k in range(n_frames):
        U = U0 + (U1 - U0) * k / max(n_frames - 1, 1)
        rt.set_wind(U)
        rt.advance_steps(steps_per_frame)
        f = rt.frame(T0 + int(round(rt.sim_time_s * 1e9)))
        if f.regime != regime:
            items.append(Event(f.stamp_ns, 'warn' if f.regime == 'galloping' else 'info',
                               f'regime {regime} -> {f.regime} at wind {U:.2f} m/s'))
            regime = f.regime
        items.append(f)
    return items


def feed(sink, items):
    for it in items:
        (sink.frame if isinstance(it, Frame) else sink.event)(it)


def verify(path: Path) -> None:
    out = subprocess.run([str(RERUN), 'rrd', 'verify', str(path)], capture_output=True,
                         text=True, timeout=60, env=dict(os.environ, RERUN_ANALYTICS='0'))
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'verified without error' in out.stdout + out.stderr


def read_rrd(path: Path) -> dict:
    """{entity: {'rows': temporal rows, 'static': bool, 'sim_time': [ns], 'cols': {...}}}."""
    out: dict = {}
    for c in RrdReader(path).store().stream():
        e = out.setdefault(str(c.entity_path),
                           {'rows': 0, 'static': False, 'sim_time': [], 'cols': {}})
        rb = c.to_record_batch()
        if c.is_static:
            e['static'] = True
            for name in rb.schema.names:
                e['cols'].setdefault('static:' + name, []).extend(rb.column(name).to_pylist())
            continue
        e['rows'] += c.num_rows
        if 'sim_time' in rb.schema.names:
            col = rb.column('sim_time')
            e['sim_time'] += [int(v) for v in col.cast('int64').to_pylist()]
        for name in rb.schema.names:
            if ':' in name:
                e['cols'].setdefault(name, []).extend(rb.column(name).to_pylist())
    for e in out.values():  # chunks need not come in time order
        if e['sim_time']:
            order = np.argsort(e['sim_time'], kind='stable')
            e['sim_time'] = [e['sim_time'][i] for i in order]
            e['cols'] = {k: ([v[i] for i in order] if len(v) == len(order) else v)
                         for k, v in e['cols'].items()}
    return out


# --- live run ---------------------------------------------------------------------------
def test_live_run_to_rrd_verifies_and_reads_back(tmp_path, bridge):
    params, msm = bridge
    items = simulate(params, msm, 400)
    frames = [f for f in items if isinstance(f, Frame)]
    events = [e for e in items if isinstance(e, Event)]
    assert len(frames) == 400 and len(events) == 2  # bistable -> galloping on the way
    path = tmp_path / 'live.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=lambda s: None), params, msm)
    feed(sink, items)
    sink.close()
    sink.close()  # idempotent
    assert sink.frames == 400 and sink.events == 2
    verify(path)

    data = read_rrd(path)
    stamps = [f.stamp_ns for f in frames]
    for ent in PER_FRAME_ENTITIES:
        assert data[ent]['rows'] == len(frames), ent
        assert data[ent]['sim_time'] == stamps, ent  # same ticks, same absolute stamps
    for ent in STATIC_ENTITIES:
        assert data[ent]['static'], ent
    assert data['/log/events']['rows'] == 2
    assert data['/log/events']['sim_time'] == [e.stamp_ns for e in events]
    assert data['/log/events']['cols']['TextLog:level'] == [['INFO'], ['WARN']]
    # the sim_time range is the stamps' range, to the nanosecond
    all_times = [t for e in data.values() for t in e['sim_time']]
    assert (min(all_times), max(all_times)) == (min(stamps), max(stamps))
    # the trail is logged when it changes only, never more often than the frames
    assert 1 <= data['/bifurcation/trail']['rows'] <= len(frames)

    # values: deck at true scale (x, 0, z) in metres; the series in SI
    deck = data['/bridge/deck']['cols']['LineStrips3D:strips']
    for k in (0, 199, 399):
        pts = np.array(deck[k][0])
        np.testing.assert_allclose(pts[:, 0], frames[k].x_m, rtol=1e-6)
        np.testing.assert_array_equal(pts[:, 1], 0.0)
        np.testing.assert_allclose(pts[:, 2], frames[k].z_m, rtol=1e-6, atol=1e-6)
    amp = np.array(data['/series/amplitude']['cols']['Scalars:scalars'])
    np.testing.assert_allclose(amp[:, 0], [f.modal_amplitude_m for f in frames])
    np.testing.assert_allclose(amp[:, 1], [f.msm_amplitude_m for f in frames])
    np.testing.assert_allclose(amp[:, 2], [f.steady_amplitude_m for f in frames])
    wind = np.array(data['/series/wind']['cols']['Scalars:scalars'])[:, 0]
    np.testing.assert_allclose(wind, [f.wind_speed for f in frames])
    disp = np.array(data['/series/displacement']['cols']['Scalars:scalars'])
    np.testing.assert_allclose(disp[:, 0], [np.interp(97.5, f.x_m, f.z_m) for f in frames],
                               atol=1e-12)
    np.testing.assert_allclose(disp[:, 1], [np.interp(48.75, f.x_m, f.z_m) for f in frames],
                               atol=1e-12)
    names = data['/series/amplitude']['cols']['static:SeriesLines:names'][0]
    assert names == ['FD modal amplitude [m]', 'MSM amplitude [m]',
                     'steady a+ at this wind [m]']
    # the operating point sits on the diagram's canvas at (U, a)
    d = rv.BifurcationDiagram(params, msm)
    op = np.array(data['/bifurcation/operating_point']['cols']['Points2D:positions'][-1])
    np.testing.assert_allclose(op[0], d.to_plot(frames[-1].wind_speed,
                                                frames[-1].modal_amplitude_m), rtol=1e-5)
    # the blueprint went into the file too
    assert RrdReader(path).blueprints()


def test_per_frame_cost_is_a_small_part_of_a_50hz_tick(tmp_path, bridge):
    """The node calls frame() at its publish rate; 50 Hz leaves 20 ms per tick.

    Measured here: the wall time inside frame() and the process CPU (all threads, so
    Rerun's encoder and file writer too) of a run with the sink minus one without.
    Must stay under 10 % of a 50 Hz tick (2 ms); measured about 0.4-0.6 ms.
    """
    params, msm = bridge
    items = [f for f in simulate(params, msm, 300) if isinstance(f, Frame)]
    sink = RerunSink(start_viewer('save', str(tmp_path / 'cost.rrd'), announce=print),
                     params, msm)
    feed(sink, items[:50])  # warm-up: first-call costs
    wall = []
    cpu0 = time.process_time()
    for f in items[50:]:
        t0 = time.perf_counter()
        sink.frame(f)
        wall.append(time.perf_counter() - t0)
    sink.close()  # includes flushing everything queued to the file
    cpu = (time.process_time() - cpu0) / len(wall)
    mean, p99 = float(np.mean(wall)), float(np.percentile(wall, 99))
    print(f'RerunSink.frame: mean {mean * 1e6:.0f} us, p99 {p99 * 1e6:.0f} us wall; '
          f'{cpu * 1e6:.0f} us CPU per frame (all threads, with flush); '
          f'{100 * mean / 0.02:.1f} % of a 50 Hz tick')
    assert mean < 0.002, f'{mean * 1e3:.2f} ms per frame'
    assert cpu < 0.004, f'{cpu * 1e3:.2f} ms CPU per frame'


def test_exaggeration_scales_the_3d_view_only(tmp_path, bridge):
    params, msm = bridge
    frames = [f for f in simulate(params, msm, 20) if isinstance(f, Frame)]
    path = tmp_path / 'x10.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=lambda s: None), params, msm,
                     exaggeration=10.0, trail_s=30.0)
    feed(sink, frames)
    sink.close()
    verify(path)
    data = read_rrd(path)
    assert data['/bridge/deck']['cols']['static:LineStrips3D:labels'] == [
        ['deck (displacement x10)']]
    pts = np.array(data['/bridge/deck']['cols']['LineStrips3D:strips'][-1][0])
    np.testing.assert_allclose(pts[:, 2], 10.0 * frames[-1].z_m, rtol=1e-6, atol=1e-5)
    # the series stay in true metres
    disp = np.array(data['/series/displacement']['cols']['Scalars:scalars'])
    f = frames[-1]
    assert disp[-1, 1] == pytest.approx(np.interp(0.25 * params.span, f.x_m, f.z_m))
    assert disp[-1, 1] == pytest.approx(np.interp(0.25 * params.span, pts[:, 0], pts[:, 2])
                                        / 10.0, rel=1e-5)
    # the cable hangs from the tower tops with sag params.sag, moved with the deck
    # (the hangers are dips of the cable strip down to the deck: offsets of 0)
    cable = np.array(data['/bridge/cable']['cols']['LineStrips3D:strips'][-1][0])
    above = cable[:, 2] - np.interp(cable[:, 0], pts[:, 0], pts[:, 2])
    hung = above[above > 1e-3]
    assert hung[0] - hung.min() == pytest.approx(params.sag, rel=1e-4)
    assert np.sum(above < 1e-3) == rv.N_HANGERS  # one dip per hanger


def test_diagram_branches_and_markers(bridge):
    params, msm = bridge
    d = rv.BifurcationDiagram(params, msm)
    assert d.Uc == pytest.approx(34.19, abs=0.05) and d.U_star == pytest.approx(26.03, abs=0.05)
    # the upper branch is stable and exists from U*, the lower one unstable up to Uc
    up = np.isfinite(d.upper)
    lo = np.isfinite(d.lower)
    assert d.U[up].min() == pytest.approx(d.U_star, rel=1e-6)
    assert d.U[lo].max() < d.Uc and d.upper_stable[up].all() and not d.lower_stable[lo].any()
    # a+ ~ 1 % of the span past Uc (the paper's ~2 m)
    assert 1.5 < d._a_plus_at(d.Uc) < 2.5
    X, Y = d.to_plot(d.Uc, 0.0)
    assert X == pytest.approx(d.Uc * rv.PLOT_W / d.U_max) and Y == 0.0


@pytest.mark.parametrize('kwargs, match', [
    ({'exaggeration': 0.0}, 'exaggeration'),
    ({'exaggeration': float('nan')}, 'exaggeration'),
    ({'trail_s': -1.0}, 'trail_s'),
])
def test_sink_rejects_bad_options(bridge, kwargs, match):
    params, msm = bridge
    rec = rr.RecordingStream('bridge_sim_test')
    with pytest.raises(ViewerError, match=match):
        RerunSink(rec, params, msm, **kwargs)


def test_sink_needs_a_recording_stream(bridge):
    with pytest.raises(ViewerError, match='RecordingStream'):
        RerunSink('out.rrd', *bridge)


# --- start_viewer -------------------------------------------------------------------------
@pytest.mark.parametrize('args, match', [
    (('show',), 'viewer mode must be one of'),
    (('save',), 'needs a file path'),
    (('save', 'out.txt'), r'must end in \.rrd'),
    (('save', '/no/such/dir/out.rrd'), 'does not exist'),
    (('connect', 'http://localhost:9876'), 'rerun\\+http://HOST:PORT/proxy'),
])
def test_start_viewer_rejects_bad_requests(args, match):
    with pytest.raises(ViewerError, match=match):
        start_viewer(*args, announce=lambda s: None)


def test_spawn_without_display_says_what_to_do(monkeypatch):
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    with pytest.raises(ViewerError, match="no display.*'save PATH.rrd'"):
        start_viewer('spawn')


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _listening(port: int) -> set[str]:
    """Local addresses listening on TCP ``port`` (from /proc/net/tcp and tcp6)."""
    found = set()
    for name in ('/proc/net/tcp', '/proc/net/tcp6'):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(':')
            if state == '0A' and int(p, 16) == port:  # 0A = LISTEN
                found.add(addr)
    return found


def test_serve_binds_localhost_only_and_stops(bridge):
    grpc, web = _free_port(), _free_port()
    lines = []
    rec = start_viewer('serve', grpc_port=grpc, web_port=web, announce=lines.append)
    proc = rv.viewer_process(rec)
    sink = None
    try:
        assert proc is not None and proc.poll() is None
        assert _listening(grpc) == {'0100007F'}  # 127.0.0.1, nothing else
        assert lines and f'http://127.0.0.1:{web}/' in lines[0]
        with pytest.raises(ViewerError, match=f'port {grpc} on 127.0.0.1 is in use'):
            start_viewer('serve', grpc_port=grpc, web_port=_free_port(),
                         announce=lines.append)
        sink = RerunSink(rec, *bridge)
        feed(sink, simulate(*bridge, 5))
    finally:
        if sink is not None:
            sink.close()  # flushes, disconnects and stops the server it started
        else:
            stop_viewer(rec)
    assert proc.wait(timeout=10) is not None
    assert rv.viewer_process(rec) is None
    assert _listening(grpc) == set() and _listening(web) == set()  # no server left behind


# --- recordings -----------------------------------------------------------------------------
def node_messages(items, *, ns='/', order='node', wind_topic=False, diag_every=10,
                  offset=0.0, level_of=lambda f: 'ok'):
    """The node's messages for ``items`` as RecordedMessage objects (real CDR bytes).

    order 'node': displacement, points, modal, msm, steady, clock, then diagnostics every
    ``diag_every`` ticks and on regime changes (as bridge_sim.node publishes them);
    'reversed': the scalars and clock first, then the deck. ``offset`` adds to values.
    """
    from rclpy.serialization import serialize_message

    from bridge_sim.sim import topics
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap.io import RecordedMessage

    def rec(topic, msg, t):
        name = topics.resolve(topic, ns)
        return RecordedMessage(name, topics.TYPES[topic], t, t, serialize_message(msg))

    out, k, regime = [], 0, None
    wall = T0 + 5_000_000_000
    for it in items:
        if isinstance(it, Event):
            continue
        f = it
        wall += 20_000_000
        deck = [rec(topics.DISPLACEMENT, rm.displacement_msg(f.z_m + offset), wall),
                rec(topics.POINTS, rm.points_msg(f.x_m, f.z_m + offset, f.stamp_ns, 'deck'),
                    wall + 1)]
        scal = [rec(topics.MODAL_AMPLITUDE, rm.float64(f.modal_amplitude_m + offset), wall + 2),
                rec(topics.MSM_AMPLITUDE, rm.float64(f.msm_amplitude_m + offset), wall + 3),
                rec(topics.MSM_STEADY, rm.float64(f.steady_amplitude_m + offset), wall + 4),
                rec(topics.CLOCK, rm.clock_msg(f.stamp_ns), wall + 5)]
        if wind_topic:
            scal.insert(0, rec(topics.WIND, rm.float64(f.wind_speed + offset), wall - 7))
        out += deck + scal if order == 'node' else scal + deck
        if k % diag_every == 0 or f.regime != regime:
            level = level_of(f)
            vals = {'regime': f.regime, 'wind_speed [m/s]': f.wind_speed + offset,
                    'sim_time [s]': f.sim_time_s, 'Uc [m/s]': 34.1907}
            name = f'bridge_sim: {ns.rstrip("/")}/bridge_sim'
            out.append(rec(topics.DIAGNOSTICS,
                           rm.diagnostics_msg(f.stamp_ns, name, name, level,
                                              f'{f.regime} at {f.wind_speed:.2f} m/s', vals),
                           wall + 6))
            regime = f.regime
        k += 1
    return out


@pytest.mark.parametrize('order', ['node', 'reversed'])
def test_frames_from_messages_rebuilds_the_ticks(bridge, order):
    params, msm = bridge
    frames = [f for f in simulate(params, msm, 60) if isinstance(f, Frame)]
    msgs = node_messages(frames, order=order)
    got = list(frames_from_messages(msgs, params))
    rebuilt = [g for g in got if isinstance(g, Frame)]
    events = [g for g in got if isinstance(g, Event)]
    assert len(rebuilt) == len(frames)
    for a, b in zip(rebuilt, frames):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_array_equal(a.z_m, b.z_m)  # float64 from deck/displacement
        np.testing.assert_allclose(a.x_m, b.x_m, rtol=1e-6)  # float32 from deck/points
        assert a.modal_amplitude_m == b.modal_amplitude_m
        assert a.msm_amplitude_m == b.msm_amplitude_m
        assert a.steady_amplitude_m == b.steady_amplitude_m
        assert a.regime == b.regime
        assert a.sim_time_s == pytest.approx(b.sim_time_s, abs=1e-4)
    # the wind, sampled only by /diagnostics here (the node's own recorder: every 10th
    # tick and at the regime change), is interpolated between the samples: the ramp is
    # linear, so that is exact (to the 6 digits of the status values); after the last
    # sample (tick 50) it is held
    wind = np.array([a.wind_speed for a in rebuilt])
    np.testing.assert_allclose(wind[:51], [b.wind_speed for b in frames[:51]], rtol=1e-5)
    np.testing.assert_allclose(wind[51:], frames[50].wind_speed, rtol=1e-5)
    assert rebuilt[25].extra['wind'] == 'interpolated'
    assert [e.level for e in events] == ['info', 'warn']
    assert events[0].text.startswith('regime bistable at wind 33.00')
    assert 'bistable -> galloping' in events[1].text


def test_frames_from_messages_namespace_and_wind_topic(bridge):
    params, msm = bridge
    frames = [f for f in simulate(params, msm, 30) if isinstance(f, Frame)]
    b1 = node_messages(frames, ns='/b1', wind_topic=True, diag_every=1000)
    b2 = node_messages(frames, ns='/b2', wind_topic=True, offset=1.0)
    mixed = [m for pair in zip(b1, b2) for m in pair] + b1[len(b2):] + b2[len(b1):]
    for ns, want_offset in ((None, 0.0), ('/b1', 0.0), ('b2', 1.0)):
        got = [g for g in frames_from_messages(mixed, params, namespace=ns)
               if isinstance(g, Frame)]
        assert len(got) == len(frames), ns
        np.testing.assert_allclose([g.wind_speed for g in got],
                                   [f.wind_speed + want_offset for f in frames])
        np.testing.assert_allclose(got[-1].z_m, frames[-1].z_m + want_offset)


def test_frames_from_messages_warn_and_error_statuses_once_per_change(bridge):
    params, msm = bridge
    frames = [f for f in simulate(params, msm, 40, U0=30.0, U1=31.0) if isinstance(f, Frame)]
    levels = ['ok'] * 10 + ['warn'] * 20 + ['error'] * 10
    by_stamp = {f.stamp_ns: lv for f, lv in zip(frames, levels)}
    got = list(frames_from_messages(
        node_messages(frames, diag_every=5, level_of=lambda f: by_stamp[f.stamp_ns]), params))
    events = [(g.level, g.text.split(': ', 1)[0]) for g in got if isinstance(g, Event)]
    assert events == [('info', 'regime bistable at wind 30.00 m/s'),
                      ('warn', 'bridge_sim'), ('error', 'bridge_sim')]


def test_frames_from_messages_flags_another_bridge(bridge):
    params, msm = bridge
    frames = [f for f in simulate(params, msm, 5) if isinstance(f, Frame)]
    other = params.replace(A1=-4.0)  # another deck section: Uc = 29.7 m/s
    got = list(frames_from_messages(node_messages(frames), other))
    warn = [g for g in got if isinstance(g, Event) and 'another bridge' in g.text]
    assert len(warn) == 1 and warn[0].level == 'warn'


def write_bag(path: Path, msgs) -> Path:
    from msgs_adapter.mcap.io import BagWriter

    with BagWriter(path) as bag:
        for m in msgs:
            bag.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
    return path


def test_recording_converted_by_the_cli(tmp_path, bridge, capsys):
    params, msm = bridge
    items = simulate(params, msm, 200)
    frames = [f for f in items if isinstance(f, Frame)]
    bag = write_bag(tmp_path / 'run1', node_messages(frames))
    out = tmp_path / 'run1-view.rrd'
    assert cli.main(['view', str(bag), '--save', str(out), '--exaggeration', '5']) == 0
    err = capsys.readouterr().err
    assert f'wrote {out} (200 frames)' in err and 'messages (100 %)' in err
    verify(out)
    data = read_rrd(out)
    stamps = [f.stamp_ns for f in frames]
    for ent in PER_FRAME_ENTITIES:
        assert data[ent]['rows'] == len(frames), ent
        assert data[ent]['sim_time'] == stamps, ent
    assert data['/log/events']['rows'] == 2
    deck = np.array(data['/bridge/deck']['cols']['LineStrips3D:strips'][-1][0])
    np.testing.assert_allclose(deck[:, 2], 5.0 * frames[-1].z_m, rtol=1e-6, atol=1e-5)
    amp = np.array(data['/series/amplitude']['cols']['Scalars:scalars'])
    np.testing.assert_allclose(amp[:, 0], [f.modal_amplitude_m for f in frames])
    # no display and no --save: the view goes next to the recording, never over a file
    assert cli.main(['view', str(bag), '--headless']) == 0
    verify(tmp_path / 'run1.rrd')
    assert cli.main(['view', str(bag), '--headless']) == 2
    assert 'already exists: pass --force' in capsys.readouterr().err


def _file(d: Path, name: str, data: bytes) -> Path:
    (d / name).write_bytes(data)
    return d / name


def _dir(d: Path, name: str) -> Path:
    (d / name).mkdir()
    return d / name


@pytest.mark.parametrize('make, match', [
    (lambda d: d / 'missing', 'no such file or directory'),
    (lambda d: _file(d, 'x.rrd', b''), 'already a Rerun file'),
    (lambda d: _dir(d, 'empty'), 'no .mcap file'),
    (lambda d: _file(d, 'bad.mcap', b'not mcap at all'), 'not an MCAP file'),
])
def test_view_cli_bad_inputs(tmp_path, capsys, make, match):
    path = make(tmp_path)
    assert cli.main(['view', str(path), '--save', str(tmp_path / 'o.rrd')]) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / 'o.rrd').exists()


def test_view_cli_recording_without_bridge_topics(tmp_path, capsys):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from msgs_adapter.mcap.io import RecordedMessage

    msgs = [RecordedMessage('/other', 'std_msgs/msg/Float64', T0 + k, T0 + k,
                            serialize_message(Float64(data=1.0))) for k in range(3)]
    bag = write_bag(tmp_path / 'other', msgs)
    assert cli.main(['view', str(bag), '--save', str(tmp_path / 'o.rrd')]) == 2
    assert 'no bridge frames' in capsys.readouterr().err
    assert not (tmp_path / 'o.rrd').exists()


def test_view_cli_rejects_bad_numbers(tmp_path, capsys):
    bag = tmp_path / 'b'
    bag.mkdir()
    assert cli.main(['view', str(bag), '--exaggeration', '0']) == 2
    assert '--exaggeration must be a positive number' in capsys.readouterr().err


@pytest.mark.ros
def test_live_node_run_to_rrd(tmp_path, ros_context):
    """The real node with a RerunSink (what `bridge-sim run --rerun save` does)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import PointCloud2

    from bridge_sim.ros.node import make_node
    from conftest import spin_until
    from msgs_adapter.rerun.view import RerunSink, start_viewer
    from msgs_adapter.ros_msgs import ns_from_time

    node = make_node(ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=100.0),
        Parameter('initial_wind_speed', value=38.0)])
    path = tmp_path / 'live.rrd'
    sink = RerunSink(start_viewer('save', str(path)), node.rt.params, node.rt.msm)
    node.sinks.append(sink)
    lis = Node('listener', context=ros_context)
    stamps = []
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)), 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(lis)
    assert spin_until(ex, lambda: len(stamps) > 40, timeout=20)
    node.timer.cancel()
    spin_until(ex, lambda: False, timeout=0.2)
    n_frames = sink.frames
    node.close()
    verify(path)
    data = read_rrd(path)
    deck = data['/bridge/deck']
    assert deck['rows'] == n_frames
    assert set(stamps) <= set(deck['sim_time'])  # the same epoch-anchored stamps
    assert deck['sim_time'][-1] - deck['sim_time'][0] == pytest.approx(
        (n_frames - 1) * 100.0 / 50.0 * 1e9, rel=0.1)
    for ent in PER_FRAME_ENTITIES:
        assert data[ent]['rows'] == n_frames, ent
