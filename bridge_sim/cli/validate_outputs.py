"""validate --out DIR: the CSV tables (and, via validate_plots, the PNG plots)."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from bridge_sim.analysis import validation as V


def write_outputs(out: Path, params, crit, sim, rows, reg_runs) -> list[Path]:
    """The CSV tables and the two PNG plots; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    l, Om = params.span, params.Omega
    paths = []

    p = out / 'fd_vs_msm.csv'
    with p.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['u', 'U_m_per_s', 'start', 'a0', 'msm_a_plus', 'fd_a', 'rel_diff',
                    'msm_a_plus_m', 'fd_a_m', 'outcome', 'settled_t_s', 'drift',
                    'n_intervals', 'dt', 'fd_a_half_dt', 'fd_a_extrapolated',
                    'rel_diff_extrapolated', 'ok'])
        for r in rows:
            run, ap = r.run, r.a_plus
            half = r.half.amplitude if r.half is not None else math.nan
            ex = r.extrapolated
            w.writerow([f'{run.u:.6f}', f'{params.U_from_u(run.u):.4f}', run.name,
                        f'{run.a0:.8e}', f'{ap:.8e}', f'{run.amplitude:.8e}', f'{r.rel:.6e}',
                        f'{ap * l:.6f}', f'{run.amplitude * l:.6f}', run.outcome,
                        f'{run.t_end / Om:.2f}', f'{run.drift:.3e}', sim.n_intervals,
                        sim.dt, f'{half:.8e}', f'{ex:.8e}', f'{V.rel(ex, ap):.6e}',
                        int(r.ok)])
    paths.append(p)

    p = out / 'regimes.csv'
    with p.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['case', 'description', 'u', 'U_m_per_s', 'msm_regime', 'a0_m',
                    'expected', 'outcome', 'fd_final_a_m', 'msm_steady_a_m', 'end_t_s', 'ok'])
        for g in reg_runs:
            key, desc, expected, target, run, ok = (g.key, g.description, g.expected,
                                                    g.target, g.run, g.ok)
            w.writerow([key, desc, f'{run.u:.6f}', f'{params.U_from_u(run.u):.4f}',
                        crit.regime(run.u), f'{run.a0 * l:.6f}', expected, run.outcome,
                        f'{run.amplitude * l:.6f}', f'{target * l:.6f}',
                        f'{run.t_end / Om:.2f}', int(ok)])
    paths.append(p)

    p = out / 'regime_histories.csv'
    with p.open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['case', 't_s', 'q_m', 'fd_envelope_m', 'msm_a_m'])
        for g in reg_runs:
            key, run = g.key, g.run
            for t, q, e, a in zip(run.t / Om, run.q * l, run.env * l, run.msm_a * l):
                w.writerow([key, f'{t:.3f}', f'{q:.6e}', f'{e:.6e}', f'{a:.6e}'])
    paths.append(p)

    from bridge_sim.cli.validate_plots import plots

    paths += plots(out, params, crit, sim, rows, reg_runs)
    return paths
