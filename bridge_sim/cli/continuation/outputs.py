"""continue's progress bar, table, bifurcation-diagram PNG and the writing of its files."""
from __future__ import annotations

import math
import sys
import time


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
    if m.get('method') == 'krylov':
        work = (f'{m["newton_iterations"]} Newton-Krylov iterations and '
                f'{m["tangent_products"]} Jacobian-vector products (no monodromy formed)')
    else:
        work = (f'{m["newton_iterations"]} exact Jacobians and {m["chord_iterations"]} '
                'chord iterations')
    lines.append(f'N = {m["n_intervals"]}, {steps} steps per period; '
                 f'{m["orbits_corrected"]} orbits corrected with {work}; '
                 f'{m["time_s"]:.1f} s wall, {m["cpu_s"]:.1f} s CPU')
    lines.append(f'status: {br.status}: {br.message}')
    return '\n'.join(lines)


def plot(br, params, msm, path, next_uc=math.inf, force=True):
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
    from bridge_sim.io import atomic_output

    with atomic_output(path, force=force, flag='--png') as tmp:
        fig.savefig(tmp, format='png')
    plt.close(fig)


def write_outputs(args, json_out, csv_out, png_out) -> None:
    """Write --json, --csv and --png with the given writers (callables of the path; None:
    nothing to draw), each through the one output path (bridge_sim.io: atomic, and a
    failure is one line naming the file, exit 1)."""
    for path, write in ((args.json, json_out), (args.csv, csv_out), (args.png, png_out)):
        if path and write is not None:
            write(path)
