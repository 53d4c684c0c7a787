"""RerunSink and the bifurcation diagram: a live run into real .rrd files, read back."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bridge_sim.sim.frame import Event, Psd
from bridge_sim.sim.severity import Severity

rr = pytest.importorskip('rerun')
from rerun.chunk import RrdReader  # noqa: E402

from msgs_adapter import rerun as rv  # noqa: E402
from msgs_adapter.rerun import RerunSink, ViewerError, start_viewer  # noqa: E402
from msgs_adapter.rerun.sink import N_HANGERS  # noqa: E402
from support.rerun import (  # noqa: E402
    PER_FRAME_ENTITIES,
    STATIC_ENTITIES,
    feed,
    frames_of,
    read_rrd,
    simulate,
    verify,
)


def quiet(_):
    pass


@pytest.mark.slow
def test_live_run_to_rrd_verifies_and_reads_back(tmp_path, bridge):  # noqa: F811
    params, msm = bridge
    items = simulate(params, msm, 400)
    frames = frames_of(items)
    events = [e for e in items if isinstance(e, Event)]
    assert len(frames) == 400 and len(events) == 2  # bistable -> galloping on the way
    path = tmp_path / 'live.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=quiet), params, msm)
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
    # the trail is logged when it changes only: at least once, at most once per frame,
    # and (the FD point moves by less than TRAIL_STEP on most frames) fewer than the frames
    assert 1 <= data['/bifurcation/trail']['rows'] < len(frames)
    # no sensor data in these frames: no monitoring entities
    assert not any(e.startswith(('/sensors', '/spectrum')) for e in data)

    # values: deck at true scale (x, 0, z) in metres (float32 in Rerun: rtol 1e-6 is
    # float32's 2^-23 = 1.2e-7 with margin, atol 1e-6 m for z near 0); the series in SI
    deck = data['/bridge/deck']['cols']['LineStrips3D:strips']
    for k in (0, 199, 399):
        pts = np.array(deck[k][0])
        np.testing.assert_allclose(pts[:, 0], frames[k].x_m, rtol=1e-6)
        np.testing.assert_array_equal(pts[:, 1], 0.0)
        np.testing.assert_allclose(pts[:, 2], frames[k].z_m, rtol=1e-6, atol=1e-6)
    # Scalars are float64 in Rerun: exact
    amp = np.array(data['/series/amplitude']['cols']['Scalars:scalars'])
    np.testing.assert_array_equal(amp[:, 0], [f.modal_amplitude_m for f in frames])
    np.testing.assert_array_equal(amp[:, 1], [f.msm_amplitude_m for f in frames])
    np.testing.assert_array_equal(amp[:, 2], [f.steady_amplitude_m for f in frames])
    wind = np.array(data['/series/wind']['cols']['Scalars:scalars'])[:, 0]
    np.testing.assert_array_equal(wind, [f.wind_speed for f in frames])
    # linear interpolation at midspan and quarter span, against numpy's (1e-12 m: rounding)
    disp = np.array(data['/series/displacement']['cols']['Scalars:scalars'])
    np.testing.assert_allclose(disp[:, 0], [np.interp(0.5 * params.span, f.x_m, f.z_m)
                                            for f in frames], rtol=0, atol=1e-12)
    np.testing.assert_allclose(disp[:, 1], [np.interp(0.25 * params.span, f.x_m, f.z_m)
                                            for f in frames], rtol=0, atol=1e-12)
    names = data['/series/amplitude']['cols']['static:SeriesLines:names'][0]
    assert names == ['FD modal amplitude [m]', 'MSM amplitude [m]',
                     'steady a+ at this wind [m]']
    # the operating point sits on the diagram's canvas at (U, a) (float32: rtol 1e-6)
    d = rv.BifurcationDiagram(params, msm)
    op = np.array(data['/bifurcation/operating_point']['cols']['Points2D:positions'][-1])
    np.testing.assert_allclose(op[0], d.to_plot(frames[-1].wind_speed,
                                                frames[-1].modal_amplitude_m), rtol=1e-6)
    # the blueprint went into the file too
    assert RrdReader(path).blueprints()


def test_exaggeration_scales_the_3d_view_only(tmp_path, bridge):  # noqa: F811
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 20))
    path = tmp_path / 'x10.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=quiet), params, msm,
                     exaggeration=10.0, trail_s=30.0)
    feed(sink, frames)
    sink.close()
    verify(path)
    data = read_rrd(path)
    assert data['/bridge/deck']['cols']['static:LineStrips3D:labels'] == [
        ['deck (displacement x10)']]
    pts = np.array(data['/bridge/deck']['cols']['LineStrips3D:strips'][-1][0])
    # float32 points: 2^-24 relative, ~1e-6 m absolute at 10 x a few metres
    np.testing.assert_allclose(pts[:, 2], 10.0 * frames[-1].z_m, rtol=1e-6, atol=1e-5)
    # the series stay in true metres (float64: 1e-12 is rounding)
    disp = np.array(data['/series/displacement']['cols']['Scalars:scalars'])
    f = frames[-1]
    assert disp[-1, 1] == pytest.approx(np.interp(0.25 * params.span, f.x_m, f.z_m),
                                        rel=0, abs=1e-12)
    # the cable hangs from the tower tops with sag params.sag, moved with the deck
    # (the hangers are dips of the cable strip down to the deck: offsets of 0); float32
    # coordinates of ~40 m: rel 1e-4 of the sag
    cable = np.array(data['/bridge/cable']['cols']['LineStrips3D:strips'][-1][0])
    above = cable[:, 2] - np.interp(cable[:, 0], pts[:, 0], pts[:, 2])
    hung = above[above > 1e-3]
    assert hung[0] - hung.min() == pytest.approx(params.sag, rel=1e-4)
    assert np.sum(above < 1e-3) == N_HANGERS  # one dip per hanger


def test_diagram_branches_and_markers(bridge):  # noqa: F811
    params, msm = bridge
    d = rv.BifurcationDiagram(params, msm)
    # the diagram's markers are the MSM's own Uc and U* (no copy of their values)
    assert (d.Uc, d.U_star) == (msm.Uc, msm.U_star)
    # the upper branch is stable and exists from U* (sampled at U* (1 + 1e-9)), the lower
    # one unstable up to Uc
    up = np.isfinite(d.upper)
    lo = np.isfinite(d.lower)
    assert d.U[up].min() == pytest.approx(d.U_star, rel=2e-9)
    assert d.U[lo].max() < d.Uc and d.upper_stable[up].all() and not d.lower_stable[lo].any()
    # a+ ~ 1 % of the span past Uc (the paper's ~2 m)
    assert 0.005 * params.span < d.a_plus_at(d.Uc) < 0.0125 * params.span
    X, Y = d.to_plot(d.Uc, 0.0)
    assert X == pytest.approx(d.Uc * rv.diagram.PLOT_W / d.U_max, rel=1e-12) and Y == 0.0


@pytest.mark.parametrize('kwargs, match', [
    ({'exaggeration': 0.0}, 'exaggeration'),
    ({'exaggeration': float('nan')}, 'exaggeration'),
    ({'trail_s': -1.0}, 'trail_s'),
    ({'trail_s': 1e308}, 'trail_s must be a positive number up to 1e\\+09'),
    ({'exaggeration': 1e308}, 'exaggeration must be a positive number up to 1e\\+06'),
    ({'fd_branch': [(30.0, 1.0)]}, 'FD branch point 0'),
    ({'fd_branch': [(30.0, float('inf'), True)]}, 'finite'),
    ({'fd_branch': [(30.0, 1.0, 'yes')]}, 'stable must be true or false'),
])
def test_sink_rejects_bad_options(bridge, kwargs, match):  # noqa: F811
    params, msm = bridge
    rec = rr.RecordingStream('bridge_sim_test')
    with pytest.raises(ViewerError, match=match):
        RerunSink(rec, params, msm, **kwargs)


def test_sink_needs_a_recording_stream(bridge):  # noqa: F811
    with pytest.raises(ViewerError, match='RecordingStream'):
        RerunSink('out.rrd', *bridge)


# --- FD branch overlay (issue 14) -------------------------------------------------------
def test_fd_branch_overlay_points_on_the_canvas(tmp_path, bridge):  # noqa: F811
    """Points built here from the MSM branches (a stand-in for bridge-sim continue's) land
    where to_plot puts them: stable ones filled, unstable ones as rings around them."""
    params, msm = bridge
    d0 = rv.BifurcationDiagram(params, msm)
    Us = np.linspace(msm.U_star * 1.01, msm.Uc * 0.99, 5)
    branch = [(U, d0.a_plus_at(U), True) for U in Us]
    branch += [(U, msm.cycles(float(params.u_from_U(U)))[1].amplitude * params.span, False)
               for U in Us]
    # a point past the MSM's canvas (a+ beyond 1.5 Uc): the canvas grows to hold it
    a_far = 1.5 * d0.a_max
    branch.append((1.7 * msm.Uc, a_far, True))
    path = tmp_path / 'branch.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=quiet), params, msm,
                     fd_branch=branch)
    feed(sink, simulate(params, msm, 3))
    sink.close()
    verify(path)
    d = sink.diagram
    assert d.U_max >= 1.7 * msm.Uc and d.a_max >= a_far
    data = read_rrd(path)
    st = np.array(data['/bifurcation/fd_branch/stable']['cols']['static:Points2D:positions'][0])
    want = np.array([d.to_plot(U, a) for U, a, s in branch if s])
    np.testing.assert_allclose(st, want, rtol=1e-6, atol=1e-6)  # float32 positions
    rings = data['/bifurcation/fd_branch/unstable']['cols']['static:LineStrips2D:strips']
    rings = rings[0]
    assert len(rings) == 5
    for ring, (U, a, _) in zip(rings, [b for b in branch if not b[2]]):
        ring = np.array(ring)
        centre = np.array(d.to_plot(U, a))
        r = np.linalg.norm(ring - centre, axis=1)  # a circle around the point
        np.testing.assert_allclose(r, rv.diagram.RING_RADIUS, rtol=1e-5)


def test_load_fd_branch_reads_continue_json(tmp_path):
    import json

    doc = {'hopf': {'u': 0.7, 'U_m_per_s': 34.2},
           'fold': {'u': 0.53, 'U_m_per_s': 26.0, 'amplitude': 0.006, 'amplitude_m': 1.2},
           'bifurcations': [{'kind': 'fold', 'u': 0.53}],
           'branch': [{'u': 0.6, 'U_m_per_s': 29.3, 'amplitude': 0.004, 'amplitude_m': 0.8,
                       'period_s': 2.9, 'stable': False, 'floquet': [1.0, 1.3]},
                      {'u': 0.6, 'U_m_per_s': 29.3, 'amplitude': 0.008, 'amplitude_m': 1.6,
                       'period_s': 2.9, 'stable': True, 'floquet': [1.0, 0.2]}]}
    p = tmp_path / 'c.json'
    p.write_text(json.dumps(doc))
    assert rv.load_fd_branch(p) == [(29.3, 0.8, False), (29.3, 1.6, True)]
    bad = tmp_path / 'bad.json'
    # the messages of the one input path and the branch schema (bridge_sim.io.branch)
    for text, match in (('{', 'not valid JSON'), ('[]', 'expected a mapping'),
                        ('{"branch": [{"U_m_per_s": 1}]}',
                         r'branch\[0\]: missing amplitude_m, stable'),
                        ('{"branch": [{"U_m_per_s": -1, "amplitude_m": 1, "stable": true}]}',
                         r'U_m_per_s: expected a finite number in \[0')):
        bad.write_text(text)
        with pytest.raises(ViewerError, match=match):
            rv.load_fd_branch(bad)
    with pytest.raises(ViewerError, match='does not exist'):
        rv.load_fd_branch(tmp_path / 'missing.json')


# --- monitoring (issue 16) -----------------------------------------------------------------
def test_monitoring_entities_from_frames_with_sensor_data(tmp_path, bridge):  # noqa: F811
    """Frames built here carry acceleration, thresholds, alarm levels and a PSD: they
    become the acceleration series with its bands, a state timeline and a PSD line on a
    log10 axis with the natural frequencies marked."""
    params, msm = bridge
    frames = frames_of(simulate(params, msm, 30))
    f_hz = np.linspace(0.01, 2.0, 200)
    n0 = msm.frequency_hz
    psd = 1e-3 / (1.0 + ((f_hz - n0) / 0.02) ** 2) + 1e-7  # a peak at the critical mode
    levels = ['ok'] * 10 + ['warn'] * 10 + ['error'] * 5 + ['warn'] * 5
    for k, f in enumerate(frames):
        if k < 5:
            continue  # the first frames carry no sensor data
        f.extra = dataclasses.replace(f.extra, accel_mid_mps2=0.01 * k, accel_warn_mps2=0.5,
                                      accel_error_mps2=1.0, alarm_level=Severity.parse(levels[k]))
        if k % 10 == 0:
            f.extra.psd = Psd(f_hz, psd * k)
    path = tmp_path / 'mon.rrd'
    modes = {m: v for m, v in [('antisymmetric 1', n0), ('symmetric 1', 0.62),
                               ('antisymmetric 5', 9.0)]}
    sink = RerunSink(start_viewer('save', str(path), announce=quiet), params, msm,
                     natural_frequencies=modes)
    feed(sink, frames)
    sink.close()
    verify(path)
    data = read_rrd(path)
    acc = data['/sensors/acceleration']
    assert acc['rows'] == 25 and acc['sim_time'] == [f.stamp_ns for f in frames[5:]]
    vals = np.array(acc['cols']['Scalars:scalars'])
    np.testing.assert_array_equal(vals[:, 0], [0.01 * k for k in range(5, 30)])
    np.testing.assert_array_equal(vals[0, 1:], [0.5, -0.5, 1.0, -1.0])
    # the alarm: one state change per change of level, at that frame
    alarm = data['/sensors/alarm']
    assert alarm['rows'] == 4
    assert alarm['sim_time'] == [frames[k].stamp_ns for k in (5, 10, 20, 25)]
    assert [s[0] for s in alarm['cols']['StateChange:state']] == ['ok', 'warn', 'error', 'warn']
    # the PSD: logged when a new one comes (k = 10, 20), x = f scaled, y = log10 PSD
    line = data['/spectrum/line']
    assert line['rows'] == 2
    xy = np.array(line['cols']['LineStrips2D:strips'][-1][0])
    fmax, top, dec = sink.monitoring._canvas
    assert fmax == f_hz[-1] and top == np.ceil(np.log10((psd * 20).max()))
    i_peak = int(np.argmin(xy[:, 1]))  # the highest point (y points down)
    assert f_hz[i_peak] == pytest.approx(n0, abs=f_hz[1] - f_hz[0])
    np.testing.assert_allclose(-xy[:, 1] * dec / 60.0 + (top - dec),
                               np.clip(np.log10(psd * 20), top - dec, top), atol=1e-5)
    # natural frequencies inside the band marked, the one outside (9 Hz) not
    labels = data['/spectrum/modes']['cols']['static:Points2D:labels'][0]
    assert labels == [f'A1 {n0:.3g} Hz', 'S1 0.62 Hz']


def origins(container) -> set[str]:
    """Origins of the views in a blueprint container (recursively)."""
    out = set()
    for c in getattr(container, 'contents', []):
        if hasattr(c, 'origin'):
            out.add(str(c.origin))
        else:
            out |= origins(c)
    return out


def test_monitoring_row_only_once_sensor_data_came(tmp_path, bridge):  # noqa: F811
    from msgs_adapter.rerun.monitoring import ACCEL, ALARM, PSD

    assert {ACCEL, ALARM, PSD} <= origins(rv.default_blueprint(monitoring=True).root_container)
    assert not {ACCEL, ALARM, PSD} & origins(rv.default_blueprint().root_container)
    frames = frames_of(simulate(*bridge, 4))
    sink = RerunSink(start_viewer('save', str(tmp_path / 'b.rrd'), announce=quiet), *bridge)
    feed(sink, frames[:2])
    assert ACCEL not in origins(sink.blueprint().root_container)
    frames[2].extra.alarm_level = Severity.OK
    feed(sink, frames[2:])
    sink.close()
    assert ACCEL in origins(sink.blueprint().root_container)


def test_a_malformed_psd_is_skipped_and_said_once(tmp_path, bridge):  # noqa: F811
    """A sink must not stop the node: bad sensor data is not drawn, one warning says so."""
    frames = frames_of(simulate(*bridge, 3))
    for f in frames:
        f.extra.psd = Psd(np.arange(5.0), np.ones(4))
    path = tmp_path / 'bad.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=quiet), *bridge)
    feed(sink, frames)
    sink.close()
    data = read_rrd(path)
    assert '/spectrum/line' not in data and sink.frames == 3
    assert data['/log/events']['rows'] == 1
    assert 'shapes (5,) and (4,): not drawn' in data['/log/events']['cols']['TextLog:text'][0][0]
