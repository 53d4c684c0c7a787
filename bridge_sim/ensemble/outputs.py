"""The sweep's outputs: members table, brute-force separatrix, basin-map PNG.

Separatrix from the grid, per variant and wind: along the amplitude axis, a- lies
between the largest initial amplitude that ended at rest and the smallest one above it
that ended on a cycle (the bracket is the grid's resolution; its midpoint is reported);
a+ is the median settled amplitude of the members that ended on a cycle. Where every
member rests, or every member gallops, a- is outside the grid (NaN).
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from bridge_sim.ensemble.grid import Plan
from bridge_sim.ensemble.members import CYCLE, OUTCOMES, REST
from bridge_sim.io import atomic_output

COLORS = {'rest': '#4c78a8', 'cycle': '#e45756', 'two-mode': '#b279a2',
          'diverged': '#222222', 'unsettled': '#f2cf5b', 'missing': '#bbbbbb',
          'galloping': '#e45756', 'buffeting': '#4c78a8'}


def member_columns(plan: Plan, cols: dict) -> dict:
    """The members table as named columns (SI units), one row per member."""
    iv, iw, ia = plan.members()
    winds = np.asarray(plan.winds)[iw]
    amps = np.asarray(plan.amplitudes)[ia]
    table = {
        'member': np.arange(plan.size),
        'variant': iv,
        'wind_m_per_s': winds,
        'initial_amplitude_m': amps,
        'mode': [plan.mode] * plan.size,
        'outcome': [OUTCOMES[int(o)] for o in cols['outcome']],
        'amplitude_m': cols['amplitude_m'],
        'settle_time_s': cols['settle_time_s'],
        'other_modes_fraction': cols['other_modes_fraction'],
        'steps': cols['steps'],
        'chunk': cols['chunk'],
        'seed': cols['seed'],
    }
    if plan.turbulent:
        table['turbulence_intensity'] = np.full(plan.size, plan.turbulence)
        table['time_to_gallop_s'] = [None if math.isnan(t) else float(t)  # null: never
                                     for t in cols['time_to_gallop_s']]
        table['max_amplitude_m'] = cols['max_amplitude_m']
    names = sorted({k for v in plan.variants for k in v.changes})
    for name in names:
        vals = [plan.variants[int(v)].changes.get(name) for v in iv]
        table[name] = vals
    return table


def write_members(out: Path, table: dict) -> Path:
    """members.parquet (pyarrow), else members.csv; returns the path written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    path = out / ('members.parquet' if pa is not None else 'members.csv')
    with atomic_output(path, force=True, flag='--out') as tmp:
        if pa is not None:
            pq.write_table(pa.table({k: list(v) if isinstance(v, list) else v
                                     for k, v in table.items()}), tmp)
        else:  # pragma: no cover - pyarrow comes with the pinned environment
            with open(tmp, 'w', newline='') as fh:
                w = csv.writer(fh)
                w.writerow(table)
                for row in zip(*table.values()):
                    w.writerow(row)
    return path


def read_members(path) -> dict:
    """Columns of a members table written by ``write_members`` (parquet or CSV)."""
    path = Path(path)
    if path.suffix == '.parquet':
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pydict()
    with open(path, newline='') as fh:
        rows = list(csv.DictReader(fh))
    return {k: [r[k] for r in rows] for k in rows[0]} if rows else {}


def _branch_at(branch, stable: bool, U: float) -> float:
    """The FD branch's amplitude [m] at U on its stable or unstable part (NaN outside)."""
    if branch is None:
        return math.nan
    bu, ba, bs = branch.wind_m_per_s, branch.amplitude_m, branch.stable
    sel = bs if stable else ~bs
    if sel.sum() < 2:
        return math.nan
    u, a = bu[sel], ba[sel]
    order = np.argsort(u)
    u, a = u[order], a[order]
    if not u[0] <= U <= u[-1]:
        return math.nan
    return float(np.interp(U, u, a))


def separatrix(plan: Plan, cols: dict, branch=None) -> list[dict]:
    """One row per (variant, wind): a-'s bracket and midpoint, a+, the MSM's and (first
    variant, with ``branch`` from ``bridge-sim continue``) the FD branch's."""
    from bridge_sim.physics.model.msm import critical_mode

    nv, nw, na = len(plan.variants), len(plan.winds), len(plan.amplitudes)
    out_c = np.asarray(cols['outcome']).reshape(nv, nw, na)
    amp_c = np.asarray(cols['amplitude_m']).reshape(nv, nw, na)
    a0 = np.asarray(plan.amplitudes)
    rows = []
    for v in range(nv):
        params = plan.variants[v].bridge()
        crit = critical_mode(params)
        for w, U in enumerate(plan.winds):
            oc = out_c[v, w]
            lo = hi = math.nan
            rest = np.flatnonzero(oc == REST)
            if rest.size and np.any(oc == CYCLE):
                above = np.flatnonzero((oc == CYCLE) & (np.arange(na) > rest.max()))
                if above.size:
                    lo, hi = a0[rest.max()], a0[above.min()]
            cyc = amp_c[v, w][oc == CYCLE]
            ap_msm, am_msm = (float(b[0]) * params.span
                              for b in crit.branches(params.u_from_U(U)))
            rows.append({
                'variant': v,
                'wind_m_per_s': float(U),
                'a_minus_lo_m': lo,
                'a_minus_hi_m': hi,
                'a_minus_m': 0.5 * (lo + hi),
                'a_plus_m': float(np.median(cyc)) if cyc.size else math.nan,
                'a_plus_spread_m': float(np.ptp(cyc)) if cyc.size else math.nan,
                'n_rest': int(np.sum(oc == REST)),
                'n_cycle': int(np.sum(oc == CYCLE)),
                'n_other': int(np.sum((oc != REST) & (oc != CYCLE))),
                'msm_a_minus_m': am_msm,
                'msm_a_plus_m': ap_msm,
                'continue_a_minus_m': _branch_at(branch if v == 0 else None, False, U),
                'continue_a_plus_m': _branch_at(branch if v == 0 else None, True, U),
            })
    return rows


def write_separatrix(out: Path, rows: list[dict]) -> Path:
    path = out / 'separatrix.csv'
    with atomic_output(path, force=True, flag='--out') as tmp, open(tmp, 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f'{x:.6g}' if isinstance(x, float) else x) for k, x in r.items()})
    return path


def _edges(values):
    """Cell edges around grid values (half-way between neighbours)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] > 0.5 else np.array([0, 2 * v[0]])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def basin_map(out: Path, plan: Plan, cols: dict, branch=None, max_panels: int = 12) -> Path:
    """basin_map.png: initial amplitude vs wind, coloured by outcome, one panel per
    variant (the first ``max_panels``), with the MSM a+ (solid) and a- (dashed) and the
    FD branch of ``bridge-sim continue`` (``branch``, an io.branch.Branch) over it."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    from bridge_sim.physics.model.msm import critical_mode

    nv, nw, na = len(plan.variants), len(plan.winds), len(plan.amplitudes)
    shown = min(nv, max_panels)
    ncol = min(shown, 3)
    nrow = math.ceil(shown / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.4 * ncol, 4.6 * nrow), squeeze=False)
    oc = np.asarray(cols['outcome']).reshape(nv, nw, na)
    du = (plan.winds[-1] - plan.winds[0]) / max(nw - 1, 1) if nw > 1 else 1.0
    da = (plan.amplitudes[-1] - plan.amplitudes[0]) / max(na - 1, 1) if na > 1 else 0.1
    for k in range(nrow * ncol):
        ax = axes[k // ncol][k % ncol]
        if k >= shown:
            ax.axis('off')
            continue
        present = [c for c in range(len(OUTCOMES)) if np.any(oc[k] == c)]
        cmap = ListedColormap([COLORS[OUTCOMES[c]] for c in present])
        codes = np.searchsorted(present, oc[k]).astype(float)
        ax.pcolormesh(_edges(plan.winds), _edges(plan.amplitudes), codes.T, cmap=cmap,
                      vmin=-0.5, vmax=len(present) - 0.5, shading='flat')
        for c in present:
            ax.add_patch(Rectangle((0, 0), 0, 0, color=COLORS[OUTCOMES[c]],
                                   label=f'{OUTCOMES[c]} ({int(np.sum(oc[k] == c))})'))
        params = plan.variants[k].bridge()
        crit = critical_mode(params)
        U = np.linspace(min(plan.winds) - du / 2, max(plan.winds) + du / 2, 400)
        ap, am = crit.branches(params.u_from_U(U))
        ax.plot(U, ap * params.span, 'k-', lw=1.6, label='MSM a+ (stable)')
        ax.plot(U, am * params.span, 'k--', lw=1.6, label='MSM a- (unstable)')
        if branch is not None and k == 0:
            bu, ba, bs = branch.wind_m_per_s, branch.amplitude_m, branch.stable
            ax.plot(np.where(bs, bu, np.nan), np.where(bs, ba, np.nan), '-', color='#2ca02c',
                    lw=1.2, label='FD branch (continue), stable')
            ax.plot(np.where(~bs, bu, np.nan), np.where(~bs, ba, np.nan), ':',
                    color='#2ca02c', lw=1.2, label='FD branch, unstable')
        ax.set_xlim(min(plan.winds) - du / 2, max(plan.winds) + du / 2)
        ax.set_ylim(max(0.0, min(plan.amplitudes) - da / 2), max(plan.amplitudes) + da / 2)
        ax.set_xlabel('wind speed U [m/s]')
        ax.set_ylabel(f'initial amplitude [m] ({plan.mode} mode)')
        ax.set_title(f'{plan.variants[k].label}: outcome of each start (N = {plan.n_intervals})',
                     fontsize=9)
        ax.legend(fontsize=7, loc='upper left')
    if nv > shown:
        fig.suptitle(f'first {shown} of {nv} bridge variants', fontsize=9)
    fig.tight_layout()
    path = out / 'basin_map.png'
    try:
        with atomic_output(path, force=True, flag='--out') as tmp:
            fig.savefig(tmp, dpi=110, format='png')
    finally:
        plt.close(fig)
    return path
