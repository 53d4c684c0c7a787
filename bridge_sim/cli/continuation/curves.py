"""``bridge-sim continue --vary NAME=START:STOP:COUNT [--target-wind U]``: the Hopf and
fold-of-cycles curves against one bridge parameter (physics/continuation/two_parameter.py).

Everything is checked before any work (``plan``): the parameter name, every value of the
range (through the bridge's own validation), that some mode can gallop at each value, and
that the MSM's U* reaches the target wind somewhere in the range.

Exit code 0: every value has its Hopf point (and fold, where the bifurcation is
subcritical) and the target, if asked, was found; 1: some point or the target failed (the
curves so far are still written, the message says where); 2: bad input.
"""
from __future__ import annotations

import json
import math
import sys

from bridge_sim.cli.continuation.outputs import write_outputs
from bridge_sim.cli.continuation.plan import ContinueError, _echo

JSON_FORMAT = 1


def plan(args, params):
    """(name, unit, values, TwoParameter) validated; no FD work done yet."""
    from bridge_sim.ensemble.grid import SweepError, parse_vary
    from bridge_sim.physics.continuation.two_parameter import TwoParameter
    from bridge_sim.physics.model.params import BridgeParams, ParameterError

    if args.bautin:
        raise ContinueError('--vary and --bautin are two different studies: give one')
    try:
        name, values = parse_vary(args.vary, params)
    except SweepError as exc:
        raise ContinueError(str(exc).replace('--vary', 'continue --vary', 1)) from None
    if values.size < 2:
        raise ContinueError(f'--vary {_echo(args.vary)}: give a range START:STOP:COUNT with '
                            'COUNT >= 2 (a curve needs two values)')
    unit = BridgeParams.field_units().get(name, '(dimensionless)')
    mode = None
    if args.mode is not None:
        from bridge_sim.cli.continuation.plan import parse_mode
        mode = parse_mode(params, args.mode)
    tp = TwoParameter(params, name, args.n_intervals, 0.01, mode)
    persist = []
    for v in values:
        try:
            tp.bridge(v)
        except ParameterError as exc:
            raise ContinueError(f'--vary {name}={v:g} [{unit}]: {exc}') from None
        U = tp.msm_persist_U(v)
        if not math.isfinite(U):
            raise ContinueError(f'--vary {name}={v:g} [{unit}]: no mode of this bridge can '
                                'gallop there (no Hopf point); narrow the range')
        persist.append(U)
    if args.target_wind is not None:
        U = args.target_wind
        ok = any((a - U) * (b - U) <= 0 for a, b in zip(persist, persist[1:]))
        if not ok:
            raise ContinueError(
                f'--target-wind {U:g} m/s: no value of {name} in {values[0]:g} ... '
                f'{values[-1]:g} {unit} reaches it (the MSM U* goes from {min(persist):.2f} '
                f'to {max(persist):.2f} m/s); widen the --vary range')
    return name, unit, values, tp


def curves_main(args, params, dt_target, planned=None) -> int:
    """The curves; ``planned``: ``plan(args, params)`` if the caller checked it already."""
    from bridge_sim.physics.continuation.two_parameter import TwoParameterError

    name, unit, values, tp = plan(args, params) if planned is None else planned
    tp.dt_target = float(dt_target)
    print(f'continue: Hopf and fold curves against {name} = {values[0]:g} ... '
          f'{values[-1]:g} {unit} ({values.size} values); N = {args.n_intervals}',
          file=sys.stderr, flush=True)
    print(f'{name:>12} {"mode":>16} {"U_Hopf":>9} {"U_fold":>9} {"a_fold [m]":>10} '
          f'{"MSM Uc":>9} {"MSM U*":>9}')

    def row(p):
        pa = tp.bridge(p.value)
        msm_us = pa.U_from_u(p.msm_u_star) if math.isfinite(p.msm_u_star) else math.nan
        print(f'{p.value:12.6g} {p.mode:>16} {p.hopf_U:9.4f} {p.fold_U:9.4f} '
              f'{p.fold_amplitude_m:10.4f} {pa.U_from_u(p.msm_uc):9.4f} {msm_us:9.4f}'
              f'{"  " + p.note if p.note else ""}', flush=True)

    import time
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        cv = tp.run(values, args.target_wind, row)
    except TwoParameterError as exc:
        print(f'bridge-sim continue: {exc}', file=sys.stderr)
        return 1
    cv.meta.update({'time_s': time.perf_counter() - t0, 'cpu_s': time.process_time() - c0,
                    'bridge': args.config or 'case study', 'unit': unit})
    for s in cv.special:
        print(f'{s.kind}: {name} = {s.value:.6g} {unit} (MSM {s.msm_value:.6g}), U = '
              f'{s.U_m_per_s:.3f} m/s: {s.note}')
    if cv.target is not None:
        t = cv.target
        print(f'target: U* = {t["wind_m_per_s"]:g} m/s at {name} = {t["value"]:.6g} {unit} '
              f'(MSM {t["msm_value"]:.6g}, {100 * (t["value"] / t["msm_value"] - 1):+.3f} %)')
    print(f'{len(cv.points)} values, {cv.meta["orbit_corrections"]} fold corrections; '
          f'{cv.meta["time_s"]:.1f} s wall, {cv.meta["cpu_s"]:.1f} s CPU')
    # written through the one output path (atomic; a failure is one line naming the file)
    write_outputs(args, lambda f: write_json(cv, tp, f), lambda f: write_csv(cv, tp, f),
                  (lambda f: plot_curves(cv, tp, f, args.target_wind)) if cv.points else None)
    failed = [p for p in cv.points if p.note]
    if cv.message or len(cv.points) < values.size or (args.target_wind is not None
                                                         and cv.target is None):
        print(f'bridge-sim continue: {cv.message or "the curves stopped early"}',
              file=sys.stderr)
        return 1
    if failed:
        print(f'bridge-sim continue: {name} = {failed[0].value:g}: {failed[0].note}',
              file=sys.stderr)
        return 1
    return 0


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def document(cv, tp) -> dict:
    """The JSON document (keys in docs/continuation.md)."""
    curves = []
    for p in cv.points:
        pa = tp.bridge(p.value)
        fold = None
        if p.has_fold:
            fold = {'u': p.fold_u, 'U_m_per_s': p.fold_U, 'amplitude_m': p.fold_amplitude_m,
                    'amplitude': p.fold_amplitude, 'msm_u': _num(p.msm_u_star),
                    'msm_U_m_per_s': _num(pa.U_from_u(p.msm_u_star))}
        curves.append({cv.name: p.value, 'mode': p.mode, 'kind': p.kind,
                       'hopf': {'u': p.hopf_u, 'U_m_per_s': p.hopf_U, 'omega': p.hopf_omega,
                                'msm_u': p.msm_uc,
                                'msm_U_m_per_s': float(pa.U_from_u(p.msm_uc))},
                       'fold': fold, 'note': p.note or None})
    special = [{'kind': s.kind, 'value': _num(s.value), 'msm_value': _num(s.msm_value),
                'U_m_per_s': _num(s.U_m_per_s), 'note': s.note} for s in cv.special]
    target = None
    if cv.target is not None:
        target = {k: (_num(v) if isinstance(v, float) else v) for k, v in cv.target.items()}
    return {'format': JSON_FORMAT, 'name': cv.name, 'unit': cv.meta.get('unit'),
            'curves': curves, 'target': target, 'special': special,
            'message': cv.message or None, 'meta': cv.meta}


def write_json(cv, tp, path):
    from bridge_sim.io import write_file_atomic

    write_file_atomic(path, json.dumps(document(cv, tp), indent=1, allow_nan=False),
                      force=True, flag='--json')


def write_csv(cv, tp, path):
    import csv

    from bridge_sim.io import atomic_output

    with atomic_output(path, force=True, flag='--csv') as tmp, \
            open(tmp, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow([cv.name, 'mode', 'hopf_u', 'hopf_U_m_per_s', 'fold_u', 'fold_U_m_per_s',
                    'fold_amplitude_m', 'msm_uc', 'msm_u_star'])
        for p in cv.points:
            w.writerow([repr(p.value), p.mode, repr(p.hopf_u), repr(p.hopf_U),
                        repr(p.fold_u), repr(p.fold_U), repr(p.fold_amplitude_m),
                        repr(p.msm_uc), repr(p.msm_u_star)])


def plot_curves(cv, tp, path, target_wind=None):
    """U_Hopf and U_fold against the parameter (FD points, MSM lines), the target, mode
    changes and Bautin points marked; the fold amplitude below."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    x = np.array([p.value for p in cv.points])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.4), dpi=120, sharex=True,
                                  gridspec_kw={'height_ratios': [3, 1.4]})
    hU = np.array([p.hopf_U for p in cv.points])
    fU = np.array([p.fold_U for p in cv.points])
    msm_h = np.array([tp.bridge(v).U_from_u(p.msm_uc) for v, p in zip(x, cv.points)])
    msm_f = np.array([tp.bridge(v).U_from_u(p.msm_u_star) for v, p in zip(x, cv.points)])
    ax.plot(x, msm_h, 'k-', lw=0.8, label='MSM Uc')
    ax.plot(x, msm_f, 'k--', lw=0.8, label='MSM U*')
    ax.plot(x, hU, 'o', color='tab:green', ms=5, label='FD Hopf (U_c)')
    ax.plot(x, fU, 's', color='tab:orange', ms=5, label='FD fold of cycles (U*)')
    for s in cv.special:
        if not math.isfinite(s.value):
            continue
        ls = ':' if s.kind == 'mode-change' else '-.'
        ax.axvline(s.value, color='tab:purple' if s.kind == 'mode-change' else 'tab:red',
                   lw=1, ls=ls, label=s.kind)
    if cv.target is not None:
        t = cv.target
        ax.axhline(t['wind_m_per_s'], color='tab:blue', lw=0.8, ls=':')
        ax.plot([t['value']], [t['wind_m_per_s']], '*', color='tab:blue', ms=14,
                label=f'target: {cv.name} = {t["value"]:.4g} for U* = '
                f'{t["wind_m_per_s"]:g} m/s')
    elif target_wind is not None:
        ax.axhline(target_wind, color='tab:blue', lw=0.8, ls=':', label='target wind')
    ax.set_ylabel('wind speed U [m/s]')
    ax.set_title(f'Hopf and fold-of-cycles curves (N = {cv.meta["n_intervals"]})')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='best')
    ax2.plot(x, [p.fold_amplitude_m for p in cv.points], 's-', color='tab:orange', ms=4)
    ax2.set_ylabel('fold amplitude [m]')
    ax2.set_xlabel(f'{cv.name} [{cv.meta.get("unit", "")}]')
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    from bridge_sim.io import atomic_output

    with atomic_output(path, force=True, flag='--png') as tmp:
        fig.savefig(tmp, format='png')
    plt.close(fig)
