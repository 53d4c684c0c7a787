"""The two PNG plots of ``bridge-sim validate --out``.

bifurcation.png: a+ and a- in metres against U in m/s (stable solid, unstable dashed)
with the FD points; regimes.png: the modal displacement of each regime run against
time, with the MSM amplitude equation's envelope.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bridge_sim.io import atomic_output


def plots(out: Path, params, crit, sim, rows, reg_runs) -> list[Path]:
    """bifurcation.png and regimes.png into ``out``; returns their paths."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    l, Om = params.span, params.Omega
    paths = []
    u_hi = 1.1 * max(r.run.u for r in rows)
    u = np.linspace(1e-3, u_hi, 1500)
    ap, am = crit.branches(u)
    ap_stable = np.array([crit.rate_slope(a, x) < 0 if np.isfinite(a) else False
                          for a, x in zip(ap, u)])
    U = params.U_from_u(u)
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    ax.plot(U, np.where(ap_stable, ap * l, np.nan), 'k-', lw=1.6, label='MSM a+ (stable)')
    ax.plot(U, am * l, 'k--', lw=1.2, label='MSM a- (unstable)')
    ax.plot(U[u < crit.uc], 0 * U[u < crit.uc], 'k-', lw=1.6)
    ax.plot(U[u >= crit.uc], 0 * U[u >= crit.uc], 'k--', lw=1.2)
    above = [r.run for r in rows if r.run.a0 > r.a_plus]
    below = [r.run for r in rows if r.run.a0 <= r.a_plus]
    for sel, marker, size, label in ((below, 's', 10, 'FD, start below a+'),
                                     (above, 'o', 5, 'FD, start above a+')):
        if sel:
            ax.plot([params.U_from_u(r.u) for r in sel], [r.amplitude * l for r in sel],
                    marker, color='tab:red', mfc='none' if marker == 's' else 'tab:red',
                    ms=size, ls='none', label=label)
    for x, name in ((crit.U_star, 'U*'), (crit.Uc, 'Uc')):
        ax.axvline(x, color='0.6', ls=':', lw=1)
        ax.text(x, ax.get_ylim()[1] * 0.97, f' {name} = {x:.1f} m/s', va='top', fontsize=8,
                color='0.3')
    ax.set_xlabel('wind speed U [m/s]')
    ax.set_ylabel(f'limit-cycle amplitude a [m] ({crit.mode.label})')
    ax.set_title(f'Bifurcation diagram: MSM vs FD (N = {sim.n_intervals}, dt = {sim.dt:g})')
    sec = ax.secondary_xaxis('top', functions=(params.u_from_U, params.U_from_u))
    sec.set_xlabel('dimensionless wind u')
    ax.legend(loc='center right', fontsize=8)
    ax.grid(alpha=0.3)
    p = out / 'bifurcation.png'
    with atomic_output(p, force=True, flag='--out') as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    paths.append(p)

    panels = {}
    for item in reg_runs:
        panels.setdefault(item.key[0], []).append(item)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.8 * len(panels)),
                             constrained_layout=True, squeeze=False)
    colours = ['tab:blue', 'tab:red']
    for ax, (letter, items) in zip(axes[:, 0], sorted(panels.items())):
        for i, item in enumerate(items):
            desc, run = item.description, item.run
            t = run.t / Om
            ax.plot(t, run.q * l, color=colours[i % 2], lw=0.5, alpha=0.8,
                    label=f'FD modal displacement ({desc})')
            ax.plot(t, run.msm_a * l, 'k-', lw=1.0)
            ax.plot(t, -run.msm_a * l, 'k-', lw=1.0,
                    label='MSM amplitude equation (eq. 27)' if i == len(items) - 1 else None)
        run = items[0].run
        ax.set_title(f'({letter}) u = {run.u:.3f} (U = {params.U_from_u(run.u):.1f} m/s): '
                     f'{crit.regime(run.u)}', fontsize=10)
        ax.set_ylabel('q [m]')
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=7)
    axes[-1, 0].set_xlabel('time [s]')
    p = out / 'regimes.png'
    with atomic_output(p, force=True, flag='--out') as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths
