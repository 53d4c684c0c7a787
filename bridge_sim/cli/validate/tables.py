"""validate's two printed tables."""
from __future__ import annotations

import math

from bridge_sim.analysis import validation as V


def format_sweep(params, crit, sim, rows) -> str:
    l, Om = params.span, params.Omega
    out = [f'FD settled amplitude vs MSM a+ (Fig. 5d): {crit.mode.label} mode, FD N = '
           f'{sim.n_intervals}, dt = {sim.dt:g}; tolerance {100 * V.TOLERANCE:g} % (or '
           f"{V.MSM_EPS2:g} eps^2, the first-order MSM's neglected terms)",
           '      u  U [m/s]  start     MSM a+      FD a       diff  dt->0 diff    eps  '
           'a+ [m]  FD [m]  settled [s]   drift  verdict']
    for r in rows:
        run = r.run
        ex_txt = (f'{100 * r.model_rel:+8.3f} %' if math.isfinite(r.dt_error)
                  else f'{"":>10}')
        out.append(f'  {run.u:.4f}  {params.U_from_u(run.u):6.2f}  {run.name:<8}'
                   f'{r.a_plus:>9.6f}{run.amplitude:>10.6f}  {100 * r.rel:+7.3f} %  {ex_txt}'
                   f'{r.eps:>7.3f}{r.a_plus * l:>8.4f}{run.amplitude * l:>8.4f}'
                   f'{run.t_end / Om:>12.0f}{run.drift:>9.1e}  {r.verdict.name}')
    if any(math.isfinite(r.dt_error) for r in rows):
        out.append('  dt->0: the FD amplitude corrected by its own step error (the '
                   'discretisation check below), against the MSM a+')
    return '\n'.join(out)


def format_convergence(params, checks, n_intervals: int) -> str:
    """The discretisation check: the FD against its own dt -> 0 limit."""
    from bridge_sim.analysis.convergence import check_grid

    n = check_grid(n_intervals)
    grid = f'N = {n}' + ('' if n == n_intervals else f', the run has {n_intervals}')
    out = ['Discretisation check: the FD model against its own dt -> 0 limit (exact FD '
           f'orbits at dt, dt/2, dt/4 on {grid}; analysis/convergence.py)']
    for c in checks:
        out.append(f'  {c.verdict.name:<5} {c.describe(params.U_from_u(c.u))}')
    return '\n'.join(out)


def format_regimes(params, crit, reg_runs) -> str:
    l, Om = params.span, params.Omega
    out = ['Regimes (Fig. 5a-c): FD from the mode shape at rest vs the MSM prediction',
           '  case     u       U [m/s]  regime      a0 [m]  expected  FD       '
           'final a [m]  MSM [m]  t [s]  ok',
           ]
    for g in reg_runs:
        run = g.run
        out.append(f'  {g.key:<8}{run.u:.4f}  {params.U_from_u(run.u):6.2f}    '
                   f'{crit.regime(run.u):<10}{run.a0 * l:>8.3f}  {g.expected:<9} '
                   f'{run.outcome:<9}{run.amplitude * l:>10.5f}{g.target * l:>9.4f}'
                   f'{run.t_end / Om:>7.0f}  {"ok" if g.ok else "FAIL"}')
    for i in range(0, len(reg_runs), 2):
        out.append(('  cases: ' if i == 0 else '         ')
                   + '; '.join(f'{g.key}: {g.description}' for g in reg_runs[i:i + 2]))
    return '\n'.join(out)
