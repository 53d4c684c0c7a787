"""Accuracy of the FD time step on every bridge, and the fully implicit alternative.

    ./run.sh python benchmarks/bench_accuracy.py              both sections (~1 minute)
    ./run.sh python benchmarks/bench_accuracy.py --bridges    the table only

1. Settled limit-cycle amplitude against omega dt on the five bridges of
   bridge_sim/config (issue 13.2) and the light deck and short stiff span of tests/data
   (issue 30), against omega dt = 0.02, with the ratio to (omega dt)^4 (amplitude: the
   lock-in first-harmonic estimate, the one definition shared with validate and the
   node); then, per bridge, the recommended step, its (dt/2) J_c, the error model's
   bound (bridge_sim.physics.fd.accuracy) and the error measured at it.
2. The scheme's explicit aerodynamic correction against a fully implicit trapezoid
   (Newton on the node-wise force), both in numpy so that the cost per step compares
   like with like; the error at equal omega dt and the Newton iterations per step.

Also run at the end of bench_integrator.py. Exit code 0 (the figures are the output).
"""
from __future__ import annotations

import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS',
             'NUMBA_NUM_THREADS'):
    os.environ.setdefault(_var, '1')  # before numpy/scipy/numba are imported

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from bridge_sim.physics.fd import simulation as fd  # noqa: E402
from bridge_sim.physics.model import msm  # noqa: E402
from bridge_sim.physics.model.params import BridgeParams  # noqa: E402


def say(text: str = '') -> None:
    print(text, flush=True)


BRIDGES = ('case_study', 'long_span', 'stiff_deck', 'symmetric_critical', 'supercritical',
           'tests/data/light_deck', 'tests/data/short_stiff_span')
OMEGA_DTS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7)


def _bridge_settled(p, crit, u, dt, n_intervals=128):
    """Settled lock-in amplitude (envelope.LockInEnvelope, the one definition) at dt."""
    from bridge_sim.physics.model.envelope import LockInEnvelope

    sim = fd.FDSimulation(p, n_intervals, dt)
    ap = crit.steady_amplitude(u)
    sim.set_mode(crit.mode, ap)
    sim.set_wind(u)
    sim.advance_time(15.0 / abs(float(crit.rate_slope(ap, u))))
    phi = crit.mode.on_grid(n_intervals)[1:-1]
    li = LockInEnvelope(crit.omega, dt)
    vals = []
    for _ in range(6 * li.window):
        sim.advance(1)
        vals.append(li.update(sim.x @ phi / (phi @ phi)))
    return float(np.mean(vals[li.window:]))


def implicit_step(sys_, x, v, dt, u, tol=1e-11, max_iter=20):
    """The fully implicit alternative (issue 13.2), for comparison only: the same
    trapezoid with the aerodynamic force (f(v) + f(v + delta))/2 solved by Newton (P +
    dt/2 diag f'(v + delta), refactored each iteration) instead of the explicit
    extrapolated correction. Returns (x, v, Newton iterations)."""
    from scipy.linalg import solveh_banded

    c_lin, c3, c5 = fd.aero_coefficients(sys_, u)

    def f(w):
        return c3 * w**3 + c5 * w**5

    y = x + 0.5 * dt * v
    kyr = fd._band_matvec(sys_.K, y) + sys_.k_rank1 * y.sum()
    cvr = fd._band_matvec(sys_.Cs, v) + sys_.c_rank1 * v.sum()
    r0 = -dt * (cvr + c_lin * v + 0.5 * f(v) + kyr)
    sigma = 0.5 * dt * sys_.c_rank1 + 0.25 * dt * dt * sys_.k_rank1
    ab0 = fd._p_bands(sys_, dt, c_lin)
    band = (ab0[2], ab0[1, 1:], ab0[0, 2:])
    d = np.zeros_like(v)
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        res = fd._band_matvec(band, d) + sigma * d.sum() - r0 + 0.5 * dt * f(v + d)
        ab = ab0.copy()
        ab[2] = ab[2] + 0.5 * dt * (3 * c3 * (v + d) ** 2 + 5 * c5 * (v + d) ** 4)
        zw = solveh_banded(ab, np.column_stack([-res, np.ones(sys_.n)]))
        z, w = zw[:, 0], zw[:, 1]
        step = z - w * (sigma * z.sum() / (1.0 + sigma * w.sum()))
        d = d + step
        if np.max(np.abs(step)) <= tol * max(1e-300, np.max(np.abs(v))):
            break
    return x + dt * v + 0.5 * dt * d, v + d, iterations


def _numpy_settled(stepper, p, crit, u, dt, n_intervals=128):
    from bridge_sim.physics.model.envelope import LockInEnvelope

    sys_ = fd.build_system(p, n_intervals)
    ap = crit.steady_amplitude(u)
    phi = crit.mode.on_grid(n_intervals)[1:-1]
    x, v = ap * phi, np.zeros_like(phi)
    n = int(15.0 / abs(float(crit.rate_slope(ap, u))) / dt)
    li = LockInEnvelope(crit.omega, dt)
    total = n + 6 * li.window
    dp = (np.zeros_like(x), np.zeros_like(x))
    iters, vals = 0, []
    t0 = time.perf_counter()
    for k in range(total):
        if stepper == 'implicit':
            x, v, it = implicit_step(sys_, x, v, dt, u)
            iters += it
        else:
            x, v, dp = fd.step_reference(sys_, x, v, dt, u, dp)
            iters += 1
        if k >= n:
            vals.append(li.update(x @ phi / (phi @ phi)))
    wall = (time.perf_counter() - t0) / total
    return float(np.mean(vals[li.window:])), iters / total, wall


def section_implicit() -> None:
    """Explicit aerodynamic correction (the scheme) against a fully implicit trapezoid,
    both in numpy (same footing), case study at u = uc + 0.3 (uc - u*)."""
    p = BridgeParams()
    crit = msm.critical_mode(p)
    u = crit.uc + 0.3 * (crit.uc - crit.u_star)
    ref, _, _ = _numpy_settled('explicit', p, crit, u, 0.02 / crit.omega)
    say('Fully implicit aerodynamic force (Newton) against the explicit correction '
        '(numpy, N = 128, case study):')
    say('  omega dt   explicit error  us/step   implicit error  Newton it  us/step  '
        'error ratio')
    for x in (0.1, 0.2, 0.3, 0.5):
        ae, _, te = _numpy_settled('explicit', p, crit, u, x / crit.omega)
        ai, ii, ti = _numpy_settled('implicit', p, crit, u, x / crit.omega)
        ee, ei = ae / ref - 1, ai / ref - 1
        say(f'  {x:8.2f}   {ee:+13.2e}  {1e6 * te:7.0f}   {ei:+13.2e}  {ii:9.2f}  '
            f'{1e6 * ti:7.0f}  {ee / ei:10.1f}')
    say('  at a 0.1 % target the explicit step may be omega dt = 0.18, the implicit one'
        ' about 0.5;')
    say('  with ~4 Newton iterations (each a refactorisation) per implicit step the'
        ' explicit scheme stays cheaper')
    say()


def section_bridges() -> None:
    """Accuracy against omega dt on the five bridges of bridge_sim/config (issue 13.2):
    the settled amplitude at omega dt against omega dt = 0.02, with the ratio to the
    bound (omega dt)^4 that bridge_sim.physics.fd.accuracy states."""
    from pathlib import Path

    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.fd import accuracy

    root = Path(__file__).resolve().parent.parent
    cfg = root / 'bridge_sim' / 'config'
    say('Accuracy against omega dt on each bridge (error of the settled amplitude; '
        'ratio to (omega dt)^4)')
    say('  bridge              mode            omega  dt_rec  ' + ''.join(
        f'{x:>17.2f}' for x in OMEGA_DTS))
    rows = []
    for name in BRIDGES:
        p = load_params((root / f'{name}.yaml') if '/' in name else cfg / f'{name}.yaml')
        name = name.rsplit('/', 1)[-1]
        crit = msm.critical_mode(p)
        u = (crit.uc + 0.3 * (crit.uc - crit.u_star)) if crit.subcritical else 1.15 * crit.uc
        ref = _bridge_settled(p, crit, u, 0.02 / crit.omega)
        cells = []
        for x in OMEGA_DTS:
            try:
                e = _bridge_settled(p, crit, u, x / crit.omega) / ref - 1
                cells.append(f'{e:+10.2e} ({e / x**4:+.2f})')
            except fd.IntegrationError:
                cells.append(f'{"diverged":>17}')
        say(f'  {name:<20}{crit.mode.label:<16}{crit.omega:6.2f}  '
            f'{accuracy.recommended_time_step(p):<6g}  ' + ''.join(f'{c:>17}' for c in cells))
        dt = accuracy.recommended_time_step(p)
        e = accuracy.step_error(p, dt)
        rows.append((name, dt, e, _bridge_settled(p, crit, u, dt) / ref - 1))
    say()
    say('At the recommended step (same wind; error against omega dt = 0.02, so it carries')
    say("that reference's own error, <= the bound at 0.02):")
    say('  bridge              dt        omega dt  (dt/2) J_c  bound      measured   order')
    for name, dt, e, err in rows:
        say(f'  {name:<20}{dt:<10g}{e.omega_dt:8.3f}  {e.jacobian_dt:10.3f}  '
            f'{e.bound:9.2e}  {err:+9.2e}  {e.order}')
    say()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--bridges', action='store_true', help='only the table on the bridges')
    args = ap.parse_args(argv)
    section_bridges()
    if not args.bridges:
        section_implicit()
    return 0


if __name__ == '__main__':
    sys.exit(main())
