"""Continue the FD model's limit cycles in the wind: the whole bifurcation diagram.

Starts at the FD model's own Hopf point (the eigenvalue crossing of its linearisation
about rest), follows the unstable cycle a- down to the fold of cycles (the FD u*),
passes the fold and follows the stable cycle a+ up to the next mode's critical wind
(or --u-max). Each orbit is a fixed point of M steps of the FD scheme, exactly as
FDSimulation iterates it (dt = period / M, M from --dt), found by Newton on the exact
monodromy with a phase condition; its Floquet multipliers give the stability and the
bifurcations (fold, period doubling, Neimark-Sacker, branch points).

Amplitude: the node's definition, the first-harmonic amplitude of the projection q on
the mode (span fraction; metres in the SI columns), here over one exact period of the
orbit; the period mean of the instantaneous envelope sqrt(q^2 + (q'/omega)^2) is
written too (amplitude_envelope).

Exit code 0: the branch reached the end of the wind range; 1: it stopped early (no
convergence: the partial branch is still written, the message says where and why);
2: bad option or bridge file.

With --vary NAME=START:STOP:COUNT: the FD Hopf and fold-of-cycles curves against that
bridge parameter, continued as codimension-one points (physics/continuation/two_parameter.py);
--target-wind U solves for the value where the fold wind U* equals U; mode changes and
Bautin points are detected (docs/continuation.md).

With --bautin: the two-parameter continuation in (u, A3) instead (physics/continuation/bautin.py):
the Hopf and fold-of-cycles curves as A3 rises from the bridge's value towards 0, and
the Bautin point where they meet (the Hopf bifurcation turns supercritical); --json and
--png then hold those curves. On a dimensionless bridge file the cubic coefficient is
its group b3 (proportional to A3), and the output names b3.

Examples:
  bridge-sim continue                              case study, N = 128 (~12 s CPU)
  bridge-sim continue --bautin --n-intervals 64 --png bautin.png
  bridge-sim continue --json b.json --csv b.csv --png b.png
  bridge-sim continue --n-intervals 64 --u-max 0.9
  bridge-sim continue --mode S1                    from the first symmetric mode's Hopf
  bridge-sim continue --vary ce_b=40:80:10 --target-wind 30 --json c.json --png c.png
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from bridge_sim.cli import common as C
from bridge_sim.cli.continuation.plan import MAX_N, ContinueError, plan


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--n-intervals', metavar='N', type=C.integer(8, MAX_N),
                        default=128, help='FD subintervals along the span (default 128)')
    parser.add_argument('--dt', metavar='DT', type=C.real(0, 0.1, lo_open=True), default=None,
                        help="target FD time step, dimensionless (default: validate's, "
                        "the bridge's recommended step: omega dt <= 0.088 and the "
                        'aerodynamic damping on the fourth-order branch; 0.01 for the case '
                        'study); steps per period M = '
                        'the odd integer nearest T / DT, the orbit has dt = T / M')
    parser.add_argument('--mode', metavar='MODE', default=None,
                        help="start from this mode's Hopf point: A1, S1, A2, ... or "
                        "'antisymmetric 1' (default: the critical mode)")
    parser.add_argument('--u-min', metavar='U', type=C.real(0, 100),
                        default=0.0, help='stop below this dimensionless wind (default 0)')
    parser.add_argument('--u-max', metavar='U', type=C.real(0, 100, lo_open=True),
                        default=None, help="stop above this dimensionless wind (default: 1 %% "
                        "past the next mode's critical wind)")
    parser.add_argument('--ds', metavar='DS', type=C.real(0, 1, lo_open=True), default=0.05,
                        help='initial arclength step in the scaled (u/u_H, q/a_ref) plane')
    parser.add_argument('--ds-min', metavar='DS', type=C.real(0, 1, lo_open=True),
                        default=1e-4, help='smallest step before giving up (default 1e-4)')
    parser.add_argument('--ds-max', metavar='DS', type=C.real(0, 1, lo_open=True),
                        default=0.2, help='largest step (default 0.2)')
    parser.add_argument('--max-points', metavar='K', type=C.integer(2, 100000),
                        default=400, help='stop after K points (default 400)')
    parser.add_argument('--method', choices=('auto', 'dense', 'krylov'), default='auto',
                        help='the shooting Jacobian: dense (the monodromy whole and all its '
                        'eigenvalues), krylov (never formed: Newton-Krylov and Arnoldi, '
                        'the leading Floquet multipliers; much faster at large N) or auto '
                        '(default: dense up to N = 128, krylov above)')
    parser.add_argument('--bautin', action='store_true',
                        help='two-parameter continuation in (u, A3) (b3 on a dimensionless '
                        'bridge): Hopf and fold curves and their meeting point (Bautin)')
    parser.add_argument('--vary', metavar='NAME=START:STOP:COUNT', default=None,
                        help='two-parameter continuation: the Hopf and fold-of-cycles curves '
                        'against this bridge parameter (the names of sweep --vary, SI units)')
    parser.add_argument('--target-wind', metavar='U', type=C.real(0, 200, lo_open=True),
                        default=None, help='with --vary: the value of the parameter at which '
                        'the fold wind U* (the lowest wind where galloping can persist) is '
                        'U [m/s]')
    parser.add_argument('--json', metavar='PATH', default=None, help='write the branch (JSON)')
    parser.add_argument('--csv', metavar='PATH', default=None, help='write the points (CSV)')
    parser.add_argument('--png', metavar='PATH', default=None,
                        help='plot the FD branches over the MSM curves (PNG)')
    parser.add_argument('--force', action='store_true',
                        help='replace existing --json/--csv/--png files')


def main(args) -> int:
    from bridge_sim.io.branch import write_csv, write_json
    from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
    from bridge_sim.physics.fd.accuracy import recommended_time_step
    from bridge_sim.physics.fd.linear import HopfError

    params, msm, u_min, u_max, next_uc = plan(args)
    dt_target = recommended_time_step(params) if args.dt is None else args.dt
    if args.target_wind is not None and args.vary is None:
        raise ContinueError('--target-wind needs --vary NAME=START:STOP:COUNT (the parameter '
                            'to solve for)')
    curves = None
    if args.vary is not None:  # its range and every bridge of it, before any work
        from bridge_sim.cli.continuation.curves import plan as curves_plan

        curves = curves_plan(args, params)
    from bridge_sim.io import inputs_checked

    inputs_checked('continue')
    if curves is not None:
        from bridge_sim.cli.continuation.curves import curves_main

        return curves_main(args, params, dt_target, curves)
    if args.bautin:
        from bridge_sim.cli.continuation.bautin import bautin_main

        return bautin_main(args, params, msm, dt_target)
    print(f'continue: {msm.mode.label} mode, MSM uc = {msm.uc:.5f} ({msm.Uc:.2f} m/s), '
          f'u* = {msm.u_star:.5f}; N = {args.n_intervals}; u in [{u_min:g}, {u_max:.4g}]',
          file=sys.stderr, flush=True)
    try:
        oc = OrbitContinuation(params, args.n_intervals, msm.mode, msm, dt_target=dt_target,
                               method=args.method)
    except HopfError as exc:
        raise ContinueError(str(exc)) from None
    h = oc.hopf
    if not u_min <= h.u <= u_max:
        raise ContinueError(f'the FD Hopf point u = {h.u:.5f} ({params.U_from_u(h.u):.2f} m/s) '
                            f'is outside [--u-min, --u-max] = [{u_min:g}, {u_max:g}]: the '
                            'branch starts there; widen the range')
    if not msm.subcritical:
        print(f'note: the Hopf point at u = {h.u:.5f} is supercritical (MSM d3 = '
              f'{msm.d3:.4g}, d5 = {msm.d5:.4g}): the cycle is born stable, there is no '
              'unstable cycle a- and no fold of cycles; following the stable branch',
              file=sys.stderr)
    from bridge_sim.cli.continuation.outputs import Progress, _table, plot, write_outputs

    bar = Progress(oc, u_max)
    t0 = (time.perf_counter(), time.process_time())  # physics reads no clock: timed here
    br = continue_orbits(oc, u_min, u_max, ds=args.ds, ds_min=args.ds_min, ds_max=args.ds_max,
                         max_points=args.max_points, progress=bar)
    bar.done()
    br.meta.update({'time_s': time.perf_counter() - t0[0],
                    'cpu_s': time.process_time() - t0[1], 'dt_target': dt_target,
                    'msm_u_star': msm.u_star, 'msm_uc': msm.uc,
                    'next_mode_uc': next_uc if math.isfinite(next_uc) else None,
                    'bridge': args.config or 'case study'})
    write_outputs(args, lambda f: write_json(br, params, f, force=args.force),
                  lambda f: write_csv(br, params, f, force=args.force),
                  (lambda f: plot(br, params, msm, f, next_uc, force=args.force))
                  if br.points else None)
    print(_table(br, params, msm, next_uc))
    if br.status != 'complete':
        print(f'bridge-sim continue: {br.message}', file=sys.stderr)
        return 1
    return 0
