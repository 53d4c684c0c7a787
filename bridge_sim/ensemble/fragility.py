"""Fragility of a turbulent sweep: the probability of galloping within the duration.

Per variant, initial amplitude and mean wind: n members (one per seed; diverged and
missing ones left out and counted), k of them galloped (``ensemble.turbulent``), the
estimate k/n and its 95 % Wilson score interval

    (k + z^2/2 +- z sqrt(k (n - k)/n + z^2/4)) / (n + z^2),   z = 1.959964

(Wilson 1927; it stays inside [0, 1] and keeps its coverage near 0 and 1, where the
normal approximation collapses to a zero-width interval). Beside it the MSM's Uc and U*
of the variant, which bound the deterministic picture: from rest, galloping needs U > Uc
without turbulence, and is impossible below U* whatever the disturbance.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from bridge_sim.ensemble.grid import Plan
from bridge_sim.ensemble.members import DIVERGED, GALLOPING, MISSING

Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials (NaN, NaN for n = 0).

    Exact at the ends: the lower bound is 0 at k = 0 and the upper bound 1 at k = n (the
    closed form leaves rounding there: 1.4e-17 at k = 0, 1 - 1e-16 at k = n). The
    bounds are clipped into [0, 1] and always contain the estimate k/n.
    """
    if n == 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f'wilson: {k} successes in {n} trials')
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else min(max(0.0, mid - half), p)
    hi = 1.0 if k == n else max(min(1.0, mid + half), p)
    return lo, hi


def fragility(plan: Plan, cols: dict) -> list[dict]:
    """One row per (variant, initial amplitude, wind) of a turbulent plan."""
    from bridge_sim.physics.model.msm import critical_mode

    iv, iw, ia = plan.members()
    out = np.asarray(cols['outcome'])
    rows = []
    for v in range(len(plan.variants)):
        params = plan.variants[v].bridge()
        crit = critical_mode(params)
        u_star = crit.U_star if crit.subcritical else crit.Uc
        for a in range(len(plan.amplitudes)):
            for w, U in enumerate(plan.winds):
                sel = out[(iv == v) & (ia == a) & (iw == w)]
                bad = int(np.sum((sel == DIVERGED) | (sel == MISSING)))
                n = int(sel.size - bad)
                k = int(np.sum(sel == GALLOPING))
                lo, hi = wilson(k, n)
                rows.append({
                    'variant': v,
                    'initial_amplitude_m': float(plan.amplitudes[a]),
                    'wind_m_per_s': float(U),
                    'wind_over_uc': float(U) / crit.Uc,
                    'members': n,
                    'galloped': k,
                    'probability': k / n if n else math.nan,
                    'ci95_low': lo,
                    'ci95_high': hi,
                    'excluded': bad,
                    'duration_s': plan.duration_s,
                    'turbulence_intensity': plan.turbulence,
                    'msm_Uc_m_per_s': crit.Uc,
                    'msm_U_star_m_per_s': u_star,
                })
    return rows


def write_fragility(out: Path, rows: list[dict]) -> Path:
    import io

    from bridge_sim.io.output import write_file_atomic

    with io.StringIO(newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(x) if isinstance(x, float) else x) for k, x in r.items()})
        return write_file_atomic(out / 'fragility.csv', fh.getvalue(), force=True,
                                 flag='--out')


def plot_fragility(out: Path, plan: Plan, rows: list[dict], max_curves: int = 8) -> Path:
    """fragility.png: P(gallop within T) against the mean wind with its 95 % intervals,
    one curve per (variant, initial amplitude), the MSM's Uc and U* marked."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.6), dpi=120)
    keys = sorted({(r['variant'], r['initial_amplitude_m']) for r in rows})[:max_curves]
    for i, (v, a) in enumerate(keys):
        rr = [r for r in rows if r['variant'] == v and r['initial_amplitude_m'] == a]
        U = np.array([r['wind_m_per_s'] for r in rr])
        p = np.array([r['probability'] for r in rr])
        lo = np.array([r['ci95_low'] for r in rr])
        hi = np.array([r['ci95_high'] for r in rr])
        label = plan.variants[v].label + (f', from {a:g} m' if a > 0 else ', from rest')
        color = f'C{i}'
        ax.errorbar(U, p, yerr=[p - lo, hi - p], fmt='o-', ms=4, capsize=3, color=color,
                    label=label)
        if i < 3:
            ax.axvline(rr[0]['msm_Uc_m_per_s'], color=color, ls='-', lw=0.8, alpha=0.6)
            ax.axvline(rr[0]['msm_U_star_m_per_s'], color=color, ls='--', lw=0.8, alpha=0.6)
    ax.plot([], [], 'k-', lw=0.8, label='MSM Uc')
    ax.plot([], [], 'k--', lw=0.8, label='MSM U* (fold)')
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel('mean wind speed U [m/s]')
    ax.set_ylabel(f'P(galloping within {plan.duration_s:g} s)')
    ax.set_title(f'Fragility: turbulence intensity {plan.turbulence:g}, '
                 f'{plan.seeds} seeds per wind, N = {plan.n_intervals}; 95 % Wilson intervals',
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper left')
    fig.tight_layout()
    from bridge_sim.io.output import atomic_output

    path = out / 'fragility.png'
    with atomic_output(path, force=True, flag='--out') as tmp:
        fig.savefig(tmp, format='png')
    plt.close(fig)
    return path
