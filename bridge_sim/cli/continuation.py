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
--png then hold those curves.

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
import os
import re
import sys
import time
from pathlib import Path

from bridge_sim.errors import CliError

MAX_N = 1024  # the dense monodromy is (4N)^2: 4096^2 doubles = 134 MB at N = 1024


class ContinueError(CliError, ValueError):
    """Bad options for the continuation."""


def _echo(text, limit=40):
    """A user's text for an error message, bounded (hostile input must not flood)."""
    text = str(text)
    return repr(text if len(text) <= limit else text[:limit] + '...')


def _int_in(lo, hi, name):
    def conv(text):
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected an integer, got {_echo(text)}') from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f'{name} must be in {lo} ... {hi}, got {n}')
        return n
    return conv


def _float_in(lo, hi, name, open_lo=True):
    def conv(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected a number, got {_echo(text)}') from None
        ok = math.isfinite(x) and (x > lo if open_lo else x >= lo) and x <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f'{name} must be in {"(" if open_lo else "["}'
                                             f'{lo:g}, {hi:g}], got {_echo(text)}')
        return x
    return conv


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--n-intervals', metavar='N', type=_int_in(8, MAX_N, '--n-intervals'),
                        default=128, help='FD subintervals along the span (default 128)')
    parser.add_argument('--dt', metavar='DT', type=_float_in(0, 0.1, '--dt'), default=None,
                        help="target FD time step, dimensionless (default: validate's, "
                        'omega dt = 0.088; 0.01 for the case study); steps per period M = '
                        'the odd integer nearest T / DT, the orbit has dt = T / M')
    parser.add_argument('--mode', metavar='MODE', default=None,
                        help="start from this mode's Hopf point: A1, S1, A2, ... or "
                        "'antisymmetric 1' (default: the critical mode)")
    parser.add_argument('--u-min', metavar='U', type=_float_in(0, 100, '--u-min', False),
                        default=0.0, help='stop below this dimensionless wind (default 0)')
    parser.add_argument('--u-max', metavar='U', type=_float_in(0, 100, '--u-max'),
                        default=None, help="stop above this dimensionless wind (default: 1 %% "
                        "past the next mode's critical wind)")
    parser.add_argument('--ds', metavar='DS', type=_float_in(0, 1, '--ds'), default=0.05,
                        help='initial arclength step in the scaled (u/u_H, q/a_ref) plane')
    parser.add_argument('--ds-min', metavar='DS', type=_float_in(0, 1, '--ds-min'),
                        default=1e-4, help='smallest step before giving up (default 1e-4)')
    parser.add_argument('--ds-max', metavar='DS', type=_float_in(0, 1, '--ds-max'),
                        default=0.2, help='largest step (default 0.2)')
    parser.add_argument('--max-points', metavar='K', type=_int_in(2, 100000, '--max-points'),
                        default=400, help='stop after K points (default 400)')
    parser.add_argument('--bautin', action='store_true',
                        help='two-parameter continuation in (u, A3): Hopf and fold curves '
                        'and their meeting point (Bautin)')
    parser.add_argument('--vary', metavar='NAME=START:STOP:COUNT', default=None,
                        help='two-parameter continuation: the Hopf and fold-of-cycles curves '
                        'against this bridge parameter (the names of sweep --vary, SI units)')
    parser.add_argument('--target-wind', metavar='U', type=_float_in(0, 200, '--target-wind'),
                        default=None, help='with --vary: the value of the parameter at which '
                        'the fold wind U* (the lowest wind where galloping can persist) is '
                        'U [m/s]')
    parser.add_argument('--json', metavar='PATH', default=None, help='write the branch (JSON)')
    parser.add_argument('--csv', metavar='PATH', default=None, help='write the points (CSV)')
    parser.add_argument('--png', metavar='PATH', default=None,
                        help='plot the FD branches over the MSM curves (PNG)')


def parse_mode(params, text):
    """Mode from 'A1', 'S2', 'antisymmetric 1', 'symmetric-2' (case-insensitive)."""
    from bridge_sim.physics.model.modes import get_mode

    m = re.fullmatch(r'\s*(a|s|antisymmetric|symmetric)[\s_-]*([1-9][0-9]?)\s*', text.lower())
    if not m:
        raise ContinueError(f"--mode {_echo(text)}: expected A1, S1, A2, ... or 'symmetric 1'")
    kind = 'antisymmetric' if m.group(1).startswith('a') else 'symmetric'
    return get_mode(params.rho2, params.Lambda2, kind, int(m.group(2)))


def _plan(args):
    """Everything validated before work starts: (params, msm, u_min, u_max, next_uc)."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.msm import ModalMSM, analyse_modes, critical_mode

    params = load_params(args.config)
    msm = critical_mode(params) if args.mode is None else ModalMSM(
        params, parse_mode(params, args.mode))
    if not math.isfinite(msm.uc):
        raise ContinueError(f'the {msm.mode.label} mode cannot gallop (b1 = {params.b1:g}, '
                            f'd0 = {msm.d0:.4g}): there is no Hopf point to start from')
    ucs = sorted(a.uc for a in analyse_modes(params, 4) if a.uc > msm.uc * (1 + 1e-9))
    next_uc = ucs[0] if ucs else math.inf
    u_max = args.u_max if args.u_max is not None else (
        1.01 * next_uc if math.isfinite(next_uc) else 2.0 * msm.uc)
    u_min = args.u_min
    if not u_min < u_max:
        raise ContinueError(f'--u-min {u_min:g} must be below --u-max {u_max:g}')
    lo = msm.u_star if msm.subcritical else msm.uc
    if u_max < 0.98 * lo:
        raise ContinueError(
            f'no limit cycle of the {msm.mode.label} mode in u = [{u_min:g}, {u_max:g}]: '
            f'cycles exist only above u = {lo:.4f} ({params.U_from_u(lo):.2f} m/s, MSM '
            f'{"u*" if msm.subcritical else "uc"}); raise --u-max')
    if not args.ds_min <= args.ds <= args.ds_max:
        raise ContinueError(f'need --ds-min <= --ds <= --ds-max, got {args.ds_min:g}, '
                            f'{args.ds:g}, {args.ds_max:g}')
    for name in ('json', 'csv', 'png'):
        path = getattr(args, name)
        if path is None:
            continue
        target = Path(path)
        if not target.resolve().parent.is_dir():
            raise ContinueError(f'--{name} {_echo(path, 200)}: directory '
                                f'{_echo(target.parent, 200)} does not exist')
        if target.is_dir():
            raise ContinueError(f'--{name} {_echo(path, 200)} is a directory; give a file name')
        if not os.access(target.resolve().parent, os.W_OK):
            raise ContinueError(f'--{name} {_echo(path, 200)}: directory is not writable')
    return params, msm, u_min, u_max, next_uc


class Progress:
    """A progress bar on stderr: the a- share up to the fold, then a+ up to u_max."""

    WIDTH = 30

    def __init__(self, oc, u_max, stream=sys.stderr):
        self.u_h, self.u_star, self.u_max = oc.hopf.u, oc.msm.u_star, u_max
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = time.perf_counter()

    def fraction(self, br, p):
        span_m = max(self.u_h - self.u_star, 1e-9)
        if br.fold is None:
            return 0.3 * min(1.0, max(0.0, (self.u_h - p.u) / span_m))
        span_p = max(self.u_max - self.u_star, 1e-9)
        return 0.3 + 0.7 * min(1.0, max(0.0, (p.u - self.u_star) / span_p))

    def __call__(self, br, p):
        f = self.fraction(br, p)
        n = int(round(f * self.WIDTH))
        bar = '#' * n + '.' * (self.WIDTH - n)
        text = (f'[{bar}] {100 * f:3.0f} %  point {len(br.points):3d}  u = {p.u:.4f}  '
                f'a = {p.amplitude:.5f}  {"stable  " if p.stable else "unstable"}  '
                f'{time.perf_counter() - self.t0:5.1f} s')
        print(('\r' + text) if self.tty else text, end='' if self.tty else '\n',
              file=self.stream, flush=True)

    def done(self):
        if self.tty:
            print(file=self.stream)


def _table(br, params, msm, next_uc):
    l = params.span
    U = params.U_from_u
    lines = [f'{"u":>8} {"U [m/s]":>8} {"a (h1)":>10} {"a [m]":>8} {"a (env)":>10} '
             f'{"T [s]":>7} {"stable":>6} {"|mu|max":>8} {"|mu1-1|":>8} {"a+ MSM":>9} '
             f'{"a- MSM":>9}']
    for p in br.points:
        ap, am = (float(b[0]) for b in msm.branches(p.u))
        lines.append(f'{p.u:8.5f} {U(p.u):8.3f} {p.amplitude:10.7f} {p.amplitude * l:8.4f} '
                     f'{p.amplitude_envelope:10.7f} {p.period / params.Omega:7.4f} '
                     f'{"yes" if p.stable else "no":>6} {abs(p.max_multiplier):8.5f} '
                     f'{p.trivial_error:8.1e} {ap:9.6f} {am:9.6f}')
    h = br.hopf
    lines.append('')
    lines.append(f'Hopf (FD)  u = {h["u"]:.6f}  U = {h["U_m_per_s"]:.3f} m/s   MSM uc = '
                 f'{msm.uc:.6f} ({100 * (h["u"] / msm.uc - 1):+.4f} %)')
    f = br.fold
    if f is not None:
        lines.append(f'fold (FD)  u = {f.u:.6f}  U = {U(f.u):.3f} m/s  a = {f.amplitude:.6f} '
                     f'({f.amplitude * l:.3f} m)   MSM u* = {msm.u_star:.6f} '
                     f'({100 * (f.u / msm.u_star - 1):+.4f} %)')
    for s in br.special:
        if s.kind not in ('hopf', 'fold'):
            lines.append(f'{s.kind:<15} u = {s.u:.6f}  U = {U(s.u):.3f} m/s  a = '
                         f'{s.amplitude:.6f}  mu = {s.multiplier:.5f}')
    if math.isfinite(next_uc):
        lines.append(f'next mode to gallop: uc = {next_uc:.5f} ({U(next_uc):.2f} m/s)')
    if br.points:
        worst = max(p.trivial_error for p in br.points)
        lines.append(f'trivial multiplier: max |mu - 1| = {worst:.2e} over '
                     f'{len(br.points)} orbits')
    m = br.meta
    steps = f'{m["steps_per_period"]}'
    for r in m.get('refinements', ()):
        steps += f' -> {r["steps_to"]} (at u = {r["u"]:.4f}, stiffness bound)'
    lines.append(f'N = {m["n_intervals"]}, {steps} steps per period; '
                 f'{m["orbits_corrected"]} orbits corrected with {m["newton_iterations"]} '
                 f'exact Jacobians and {m["chord_iterations"]} chord iterations; '
                 f'{m["time_s"]:.1f} s wall, {m["cpu_s"]:.1f} s CPU')
    lines.append(f'status: {br.status}: {br.message}')
    return '\n'.join(lines)


def plot(br, params, msm, path, next_uc=math.inf):
    """FD branches (points; stable filled) over the MSM a+ (solid) and a- (dashed)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    l = params.span
    us = [p.u for p in br.points]
    hi = max(us + [msm.uc * 1.05])
    lo = min(us + [msm.u_star])
    grid = np.linspace(0.98 * lo, 1.02 * hi, 600)
    ap, am = msm.branches(grid)
    fig, ax = plt.subplots(figsize=(7.5, 4.6), dpi=120)
    Ug = params.U_from_u(grid)
    ax.plot(Ug, ap * l, 'k-', lw=1, label='MSM a+ (stable)')
    ax.plot(Ug, am * l, 'k--', lw=1, label='MSM a- (unstable)')
    st = np.array([p.stable for p in br.points])
    U = params.U_from_u(np.array(us))
    a = np.array([p.amplitude for p in br.points]) * l
    ax.plot(U[st], a[st], 'o', color='tab:blue', ms=4, label='FD stable cycle')
    ax.plot(U[~st], a[~st], 'o', mfc='none', color='tab:red', ms=4, label='FD unstable cycle')
    ax.plot([br.hopf['U_m_per_s']], [0], 'v', color='tab:green', ms=8, label='FD Hopf')
    for s in br.special:
        if s.kind == 'fold':
            ax.plot([params.U_from_u(s.u)], [s.amplitude * l], 's', color='tab:orange',
                    ms=8, label='FD fold of cycles')
        elif s.kind != 'hopf':
            ax.plot([params.U_from_u(s.u)], [s.amplitude * l], 'D', ms=7, label=s.kind)
    if math.isfinite(next_uc) and next_uc <= 1.02 * hi:
        ax.axvline(params.U_from_u(next_uc), color='grey', lw=0.8, ls=':',
                   label='next mode Uc (MSM)')
    ax.set_xlabel('wind speed U [m/s]')
    ax.set_ylabel(f'amplitude [m] ({msm.mode.label})')
    ax.set_title(f'Limit cycles of the FD model (N = {br.meta["n_intervals"]}) and the MSM')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper left')
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(args) -> int:
    from bridge_sim.io.branch import write_csv, write_json
    from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
    from bridge_sim.physics.fd.accuracy import recommended_time_step
    from bridge_sim.physics.fd.linear import HopfError

    params, msm, u_min, u_max, next_uc = _plan(args)
    dt_target = recommended_time_step(params) if args.dt is None else args.dt
    if args.vary is not None:
        from bridge_sim.cli.continuation_curves import curves_main

        return curves_main(args, params, dt_target)
    if args.target_wind is not None:
        raise ContinueError('--target-wind needs --vary NAME=START:STOP:COUNT (the parameter '
                            'to solve for)')
    if args.bautin:
        return bautin_main(args, params, msm, dt_target)
    print(f'continue: {msm.mode.label} mode, MSM uc = {msm.uc:.5f} ({msm.Uc:.2f} m/s), '
          f'u* = {msm.u_star:.5f}; N = {args.n_intervals}; u in [{u_min:g}, {u_max:.4g}]',
          file=sys.stderr, flush=True)
    try:
        oc = OrbitContinuation(params, args.n_intervals, msm.mode, msm, dt_target=dt_target)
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
    try:
        if args.json:
            write_json(br, params, args.json)
        if args.csv:
            write_csv(br, params, args.csv)
        if args.png and br.points:
            plot(br, params, msm, args.png, next_uc)
    except OSError as exc:
        raise ContinueError(f'could not write an output file: {exc.strerror or exc} '
                            f'({_echo(exc.filename, 200)})') from None
    print(_table(br, params, msm, next_uc))
    if br.status != 'complete':
        print(f'bridge-sim continue: {br.message}', file=sys.stderr)
        return 1
    return 0


BAUTIN_FACTORS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.06, 0.03, 0.015)


def bautin_main(args, params, msm, dt_target) -> int:
    """``--bautin``: the fold curve in (u, A3) up to the Bautin point (physics/bautin)."""
    import json

    from bridge_sim.physics.continuation.bautin import BautinError, bautin_fit, fold_curve

    if not msm.subcritical:
        raise ContinueError(f'the {msm.mode.label} Hopf point is already supercritical (MSM '
                            f'd3 = {msm.d3:.4g}): no fold of cycles to follow towards a '
                            'Bautin point')
    A3s = [params.A3 * f for f in BAUTIN_FACTORS]
    U = params.U_from_u
    print(f'{"A3":>9} {"U_fold":>8} {"u_fold FD":>10} {"u* MSM":>10} {"rel":>9} '
          f'{"a_fold [m]":>10} {"a MSM [m]":>10} {"u_H FD":>10} {"uc MSM":>10}')

    def row(f):
        print(f'{f.A3:9.3f} {U(f.u_fold):8.3f} {f.u_fold:10.6f} {f.msm_u_star:10.6f} '
              f'{100 * (f.u_fold / f.msm_u_star - 1):+8.4f}% {f.amplitude * params.span:10.4f} '
              f'{f.msm_a_fold * params.span:10.4f} {f.u_hopf:10.6f} {f.msm_uc:10.6f}',
              flush=True)

    pts, message = fold_curve(params, args.n_intervals, msm.mode, A3s, dt_target, row)
    try:
        fit = bautin_fit(pts)
    except BautinError as exc:
        fit = None
        message = message or str(exc)
    if fit is not None:
        print(f'Bautin point (FD): A3 = {fit["A3_bautin"]:.3g} (MSM: 0), u = '
              f'{fit["u_bautin"]:.6f} ({U(fit["u_bautin"]):.3f} m/s); u_H - u_fold = '
              f'{fit["c_u"]:.3g} A3^2 (worst residual {100 * fit["rel_residual_u"]:.2f} %)')
    if args.json:
        doc = {'bautin': fit, 'message': message,
               'hopf_curve': [{'A3': f.A3, 'u': f.u_hopf, 'U_m_per_s': U(f.u_hopf)}
                              for f in pts],
               'fold_curve': [{'A3': f.A3, 'u': f.u_fold, 'U_m_per_s': U(f.u_fold),
                               'amplitude': f.amplitude,
                               'amplitude_m': f.amplitude * params.span,
                               'msm_u': f.msm_u_star, 'msm_amplitude': f.msm_a_fold}
                              for f in pts]}
        with open(args.json, 'w') as fh:
            json.dump(doc, fh, indent=1)
    if args.png and pts:
        plot_bautin(pts, fit, params, args.png)
    if message or fit is None:
        print(f'bridge-sim continue: {message}', file=sys.stderr)
        return 1
    return 0


def plot_bautin(pts, fit, params, path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    U = params.U_from_u
    A3 = np.array([f.A3 for f in pts])
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    ax.plot(U(np.array([f.u_hopf for f in pts])), A3, 'g-', label='FD Hopf curve')
    ax.plot(U(np.array([f.msm_uc for f in pts])), A3, 'k:', lw=1, label='MSM uc')
    ax.plot(U(np.array([f.u_fold for f in pts])), A3, 'o-', color='tab:orange', ms=4,
            label='FD fold of cycles')
    ax.plot(U(np.array([f.msm_u_star for f in pts])), A3, 'k--', lw=1, label='MSM u*')
    if fit is not None:
        ax.plot([U(fit['u_bautin'])], [fit['A3_bautin']], '*', color='tab:red', ms=12,
                label='Bautin point (FD)')
    ax.set_xlabel('wind speed U [m/s]')
    ax.set_ylabel('aerodynamic coefficient A3')
    ax.set_title('Hopf and fold-of-cycles curves meeting at the Bautin point')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
