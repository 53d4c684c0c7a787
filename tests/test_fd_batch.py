"""The batched FD kernel against the single-run kernel, and its members' independence.

No tolerance: the batched kernel computes every value of a step with the scheme's own
node functions (physics/fd/scheme.py), the operands in the same order as the single-run
kernel, only laid out in SIMD lanes (issue 28.4), so a member's state is the single
run's bit for bit, stiff steps and turbulence input included. Independence is exact too:
a member's arithmetic never involves another member.
"""
from __future__ import annotations

import numpy as np
import pytest

from bridge_sim.physics.fd import simulation as fd
from bridge_sim.physics.fd.batch import LANES, FDBatch
from bridge_sim.physics.model.msm import critical_mode
from bridge_sim.physics.model.params import BridgeParams

P = BridgeParams()
CRIT = critical_mode(P)


def _single(u, x0, v0, steps, n_int, dt=0.01):
    s = fd.FDSimulation(P, n_int, dt)
    s.set_state(x0, v0)
    s.set_wind(u)
    s.advance(steps)
    return s.x.copy(), s.v.copy()


def _starts(n_int, amps, vel_amps):
    phi = CRIT.mode.on_grid(n_int)[1:-1]
    x0 = phi[:, None] * np.asarray(amps)[None, :]
    v0 = phi[:, None] * (CRIT.omega * np.asarray(vel_amps))[None, :]
    return x0, v0


def test_batch_matches_single_run_kernel_including_stiff_steps():
    n_int, steps, dt = 64, 1500, 0.01
    winds = np.array([0.3, 0.55, 0.7, 0.85, 0.6])
    amps = np.array([0.0, 0.012, 0.004, 0.01, 0.016])
    vels = np.array([0.02, 0.0, 0.0, 0.003, 0.0])
    x0, v0 = _starts(n_int, amps, vels)
    # member 0 starts stiff: (dt/2) max|f'(v)| well above the split, so the batch takes
    # the refactoring path for it while the other members take the constant-matrix one
    _, c3, c5 = fd.aero_coefficients(fd.build_system(P, n_int), winds[0])
    vmax = np.max(np.abs(v0[:, 0]))
    assert 0.5 * dt * (3 * c3 * vmax**2 + 5 * c5 * vmax**4) > 10 * fd.JACOBIAN_SPLIT
    b = FDBatch(P, winds, n_int, dt)
    b.set_state(x0, v0)
    b.advance(steps)
    for m in range(winds.size):
        xs, vs = _single(winds[m], x0[:, m], v0[:, m], steps, n_int, dt)
        assert np.array_equal(b.x[:, m], xs) and np.array_equal(b.v[:, m], vs), m
    assert np.all(b.status == fd.OK)


def test_members_are_independent_of_batch_size_lane_and_neighbours():
    n_int, steps = 32, 800
    rng = np.random.default_rng(1)
    winds = rng.uniform(0.4, 0.9, 11)
    amps = rng.uniform(0.001, 0.015, 11)
    x0, v0 = _starts(n_int, amps, np.zeros(11))
    ref = FDBatch(P, winds, n_int)
    ref.set_state(x0, v0)
    ref.advance(steps)
    # other batch sizes, lanes and groups: alone, two of them, all reversed, and behind
    # LANES + 3 other members (so in the second group, at another lane)
    others = rng.uniform(0.2, 1.0, LANES + 3)
    xo, vo = _starts(n_int, rng.uniform(0.0, 0.02, LANES + 3), rng.uniform(0, 0.01, LANES + 3))
    for pick, pad in (([3, 7], 0), ([5], 0), (list(range(11))[::-1], 0), ([2, 9, 4], 1)):
        w, x, v = winds[pick], x0[:, pick], v0[:, pick]
        if pad:
            w = np.concatenate([others, w])
            x, v = np.hstack([xo, x]), np.hstack([vo, v])
        b = FDBatch(P, w, n_int)
        b.set_state(x, v)
        b.advance(steps // 2)
        b.advance(steps - steps // 2)
        k = len(pick)
        assert np.array_equal(b.x[:, -k:], ref.x[:, pick])
        assert np.array_equal(b.v[:, -k:], ref.v[:, pick])


def test_keep_drops_members_without_changing_the_others():
    n_int = 32
    winds = np.array([0.5, 0.7, 0.9, 0.6])
    x0, v0 = _starts(n_int, [0.01, 0.002, 0.005, 0.012], np.zeros(4))
    a = FDBatch(P, winds, n_int)
    a.set_state(x0, v0)
    a.advance(300)
    a.keep(np.array([True, False, True, True]))
    a.advance(300)
    b = FDBatch(P, winds[[0, 2, 3]], n_int)
    b.set_state(x0[:, [0, 2, 3]], v0[:, [0, 2, 3]])
    b.advance(600)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)


def test_a_failing_member_stops_alone():
    n_int = 32
    winds = np.array([0.8, 0.8])
    # member 1 starts beyond the runaway limit (1 span), member 0 at a sane amplitude
    x0, v0 = _starts(n_int, [0.01, 1.5], np.zeros(2))
    b = FDBatch(P, winds, n_int)
    b.set_state(x0, v0)
    _, fail = b.advance(200)
    assert list(b.status) == [fd.OK, fd.RUNAWAY]
    assert fail[1] == 1 and fail[0] == 0
    assert np.all(b.x[:, 1] == 0.0)
    xs, _ = _single(0.8, x0[:, 0], v0[:, 0], 200, n_int)
    assert np.array_equal(b.x[:, 0], xs)


def test_samples_are_the_modal_projections_of_the_state():
    n_int = 32
    phi = CRIT.mode.on_grid(n_int)[1:-1]
    b = FDBatch(P, [0.8, 0.6], n_int)
    b.set_mode(CRIT.mode.on_grid(n_int), [0.01, 0.005])
    samples, _ = b.advance(40, 8, phi)
    assert samples.shape == (4, 5, 2)
    x, v = b.x, b.v
    # the last sample is after the last step: the same sums as numpy's, to round-off
    # (1e-13 relative: sums of 31 terms of one sign pattern, different order)
    np.testing.assert_allclose(samples[:, -1, :], [x.T @ phi, v.T @ phi,
                                                   (x * x).sum(0), (v * v).sum(0)],
                               rtol=1e-13, atol=1e-300)


@pytest.mark.slow
def test_python_backend_runs_the_same_kernel():
    n_int = 12
    x0, v0 = _starts(n_int, [0.01, 0.004], [0.0, 0.01])
    out = []
    for backend in ('numba', 'python'):
        b = FDBatch(P, [0.7, 0.3], n_int, backend=backend)
        b.set_state(x0, v0)
        b.advance(30)
        out.append(b.x)
    # the same IEEE operations compiled or interpreted: identical
    assert np.array_equal(out[0], out[1])


def test_a_bridge_given_by_its_groups_runs_batched_as_single():
    from pathlib import Path

    from bridge_sim.io.bridge import load_params

    dimless = load_params(Path(__file__).resolve().parents[1]
                          / 'bridge_sim/config/paper_dimensionless.yaml')
    n_int, steps = 32, 400
    crit = critical_mode(dimless)
    phi = crit.mode.on_grid(n_int)[1:-1]
    winds = np.array([0.6, 0.9])
    x0 = phi[:, None] * np.array([0.01, 0.004])[None, :]
    b = FDBatch(dimless, winds, n_int)
    b.set_state(x0, np.zeros_like(x0))
    b.advance(steps)
    for m in range(2):
        s = fd.FDSimulation(dimless, n_int, 0.01)
        s.set_state(x0[:, m], np.zeros(n_int - 1))
        s.set_wind(winds[m])
        s.advance(steps)
        assert np.array_equal(b.x[:, m], s.x), m


def test_retire_returns_the_labels_left():
    b = FDBatch(P, [0.5, 0.6, 0.7], 16)
    ids = np.array([10, 11, 12])
    assert b.retire([False, False, False], ids) is ids and b.size == 3
    left = b.retire([False, True, False], ids)
    assert left.tolist() == [10, 12] and b.size == 2
    assert np.allclose(b.winds, [0.5, 0.7])
    assert b.retire([True, True], left) is None


def test_turbulence_input_is_the_single_run_kernels_bit_for_bit():
    """buffeting_input gives the monitor's rows for the same seed: a single-run
    simulation fed them directly ends bit for bit where the monitor's run ends."""
    from bridge_sim.physics.wind.buffeting import buffeting_input
    from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulentWind
    from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

    n_int, dt, steps = 32, 0.01, 300
    u = P.u_from_U(30.0)
    phi = CRIT.mode.on_grid(n_int)[1:-1]
    runs = []
    for via_monitor in (True, False):
        s = fd.FDSimulation(P, n_int, dt)
        s.set_state(2e-3 * phi)
        s.set_wind(u)
        if via_monitor:
            cfg = MonitoringConfig(turbulence_intensity=0.15, turbulence_seed=7,
                                   sensor_rate=0)
            Monitor(P, n_int, dt / P.Omega, cfg).advance(s, steps)
        else:
            wind = TurbulentWind(TurbulenceParams(intensity=0.15, seed=7), n_int, P.span)
            load, damp = buffeting_input(wind, u, 0.0, steps, dt / P.Omega,
                                         P.velocity_scale, P.b1)
            s.advance(steps, load=load, damp=damp)
        runs.append((s.x.copy(), s.v.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][0], _single(u, 2e-3 * phi, 0 * phi, steps, n_int)[0])


def test_batch_with_turbulence_matches_single_run_kernel():
    """Each member with its own seed's input, against the single-run kernel with the
    same input, and independent of its neighbours, bit for bit; a low-wind member with a
    large start velocity among them."""
    from bridge_sim.physics.wind.buffeting import buffeting_input
    from bridge_sim.physics.wind.turbulence import TurbulenceParams, TurbulentWind

    n_int, dt, steps = 32, 0.01, 600
    phi = CRIT.mode.on_grid(n_int)[1:-1]
    winds = np.array([P.u_from_U(U) for U in (8.0, 28.0, 36.0)])
    amps = np.array([2e-2, 4e-3, 1e-3])
    vels = np.array([0.3, 0.0, 0.0])
    seeds = (1, 2, 3)
    loads, damps = [], []
    for u, seed in zip(winds, seeds):
        wind = TurbulentWind(TurbulenceParams(intensity=0.2, seed=seed), n_int, P.span)
        ld, dm = buffeting_input(wind, u, 0.0, steps, dt / P.Omega, P.velocity_scale, P.b1)
        loads.append(ld)
        damps.append(dm)
    b = FDBatch(P, winds, n_int, dt)
    b.set_state(phi[:, None] * amps[None, :], phi[:, None] * vels[None, :])
    b.advance(steps, load=np.stack(loads, axis=2), damp=np.stack(damps, axis=2))
    xb = b.x
    for j, u in enumerate(winds):
        s = fd.FDSimulation(P, n_int, dt)
        s.set_state(phi * amps[j], phi * vels[j])
        s.set_wind(u)
        s.advance(steps, load=loads[j], damp=damps[j])
        assert np.array_equal(xb[:, j], s.x)
        quiet = _single(u, phi * amps[j], phi * vels[j], steps, n_int)[0]
        assert np.max(np.abs(s.x - quiet)) > 1e-6 * np.max(np.abs(s.x))  # it acts
    # the middle member alone gives the same bits
    one = FDBatch(P, winds[1:2], n_int, dt)
    one.set_state(phi[:, None] * amps[1:2], phi[:, None] * vels[1:2])
    one.advance(steps, load=loads[1][:, :, None], damp=damps[1][:, :, None])
    assert np.array_equal(one.x[:, 0], xb[:, 1])


def test_batch_refuses_turbulence_input_of_the_wrong_shape():
    b = FDBatch(P, [0.6, 0.7], 16, 0.01)
    with pytest.raises(ValueError, match='load must have shape'):
        b.advance(10, load=np.zeros((10, 15, 2)))
    with pytest.raises(ValueError, match='damp needs load'):
        b.advance(10, damp=np.zeros((11, 15, 2)))
