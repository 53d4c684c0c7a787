"""validate --out DIR: checked before any work, then the CSV tables (and, via plots,
the PNG plots). Imports nothing heavy at module level: ``validate --help`` loads it."""
from __future__ import annotations

import csv
from pathlib import Path

#: the files --out DIR receives (issue 12.9: never overwritten without --force)
OUTPUT_FILES = ('fd_vs_msm.csv', 'regimes.csv', 'regime_histories.csv', 'bifurcation.png',
                'regimes.png')


def check_out_dir(out, force: bool = False) -> Path | None:
    """--out DIR, checked before any work by the one output path (bridge_sim.io): a
    directory, or creatable as one, reached through no symbolic link, whose output files
    do not exist yet (unless ``force``) and are regular files if they do."""
    from bridge_sim.io import check_output_dir, check_output_file

    if out is None:
        return None
    path = check_output_dir(out, '--out', create=False)
    if path.is_dir():
        for f in OUTPUT_FILES:
            check_output_file(path / f, f'--out {f}:', force=force)
    return path


def write_outputs(out: Path, params, crit, sim, rows, reg_runs) -> list[Path]:
    """The CSV tables and the two PNG plots; returns the paths written."""
    from bridge_sim.io import atomic_output, check_output_dir

    check_output_dir(out, '--out')
    l, Om = params.span, params.Omega
    paths = []

    p = out / 'fd_vs_msm.csv'
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['u', 'U_m_per_s', 'start', 'a0', 'msm_a_plus', 'fd_a', 'rel_diff',
                    'msm_a_plus_m', 'fd_a_m', 'outcome', 'settled_t_s', 'drift',
                    'n_intervals', 'dt', 'dt_error', 'fd_a_converged', 'model_rel_diff',
                    'msm_eps', 'verdict', 'ok'])
        for r in rows:
            run, ap = r.run, r.a_plus
            w.writerow([f'{run.u:.6f}', f'{params.U_from_u(run.u):.4f}', run.name,
                        f'{run.a0:.8e}', f'{ap:.8e}', f'{run.amplitude:.8e}', f'{r.rel:.6e}',
                        f'{ap * l:.6f}', f'{run.amplitude * l:.6f}', run.outcome,
                        f'{run.t_end / Om:.2f}', f'{run.drift:.3e}', sim.n_intervals,
                        sim.dt, f'{r.dt_error:.6e}', f'{r.converged:.8e}',
                        f'{r.model_rel:.6e}', f'{r.eps:.6f}', r.verdict.label, int(r.ok)])
    paths.append(p)

    p = out / 'regimes.csv'
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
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
    with atomic_output(p, force=True, flag='--out') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['case', 't_s', 'q_m', 'fd_envelope_m', 'msm_a_m'])
        for g in reg_runs:
            key, run = g.key, g.run
            for t, q, e, a in zip(run.t / Om, run.q * l, run.env * l, run.msm_a * l):
                w.writerow([key, f'{t:.3f}', f'{q:.6e}', f'{e:.6e}', f'{a:.6e}'])
    paths.append(p)

    from bridge_sim.cli.validate.plots import plots

    paths += plots(out, params, crit, sim, rows, reg_runs)
    return paths
