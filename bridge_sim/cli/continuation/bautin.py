"""continue --bautin: the fold curve in (u, A3) up to the Bautin point, its table, JSON and PNG.

The cubic coefficient is the bridge's own field (``Bridge.cubic_coefficient``): A3 on an
SI bridge, the group b3 on a dimensionless one; the table, the JSON keys and the plot
name it."""
from __future__ import annotations

import sys

from bridge_sim.cli.continuation.plan import ContinueError

BAUTIN_FACTORS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.06, 0.03, 0.015)


def bautin_main(args, params, msm, dt_target) -> int:
    """``--bautin``: the fold curve in (u, A3) up to the Bautin point (physics/bautin)."""
    import json

    from bridge_sim.physics.continuation.bautin import BautinError, bautin_fit, fold_curve

    if not msm.subcritical:
        raise ContinueError(f'the {msm.mode.label} Hopf point is already supercritical (MSM '
                            f'd3 = {msm.d3:.4g}): no fold of cycles to follow towards a '
                            'Bautin point')
    name, own = params.cubic_coefficient()
    A3s = [own * f for f in BAUTIN_FACTORS]
    U = params.U_from_u
    print(f'{name:>9} {"U_fold":>8} {"u_fold FD":>10} {"u* MSM":>10} {"rel":>9} '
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
    if fit is not None:  # keyed by the bridge's own coefficient: A3_bautin or b3_bautin
        fit = {(f'{name}_bautin' if k == 'A3_bautin' else k): v for k, v in fit.items()}
        print(f'Bautin point (FD): {name} = {fit[f"{name}_bautin"]:.3g} (MSM: 0), u = '
              f'{fit["u_bautin"]:.6f} ({U(fit["u_bautin"]):.3f} m/s); u_H - u_fold = '
              f'{fit["c_u"]:.3g} {name}^2 (worst residual '
              f'{100 * fit["rel_residual_u"]:.2f} %)')
    if args.json:
        doc = {'coefficient': name, 'bautin': fit, 'message': message,
               'hopf_curve': [{name: f.A3, 'u': f.u_hopf, 'U_m_per_s': U(f.u_hopf)}
                              for f in pts],
               'fold_curve': [{name: f.A3, 'u': f.u_fold, 'U_m_per_s': U(f.u_fold),
                               'amplitude': f.amplitude,
                               'amplitude_m': f.amplitude * params.span,
                               'msm_u': f.msm_u_star, 'msm_amplitude': f.msm_a_fold}
                              for f in pts]}
        from bridge_sim.io import write_file_atomic

        write_file_atomic(args.json, json.dumps(doc, indent=1) + '\n', force=args.force,
                          flag='--json')
    if args.png and pts:
        point = None if fit is None else (fit['u_bautin'], fit[f'{name}_bautin'])
        plot_bautin(pts, point, params, args.png, force=args.force)
    if message or fit is None:
        print(f'bridge-sim continue: {message}', file=sys.stderr)
        return 1
    return 0


def plot_bautin(pts, bautin, params, path, force=True):
    """The curves in (U, cubic coefficient); ``bautin`` the fitted (u, value) or None."""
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
    if bautin is not None:
        ax.plot([U(bautin[0])], [bautin[1]], '*', color='tab:red', ms=12,
                label='Bautin point (FD)')
    name = params.cubic_coefficient()[0]
    ax.set_xlabel('wind speed U [m/s]')
    ax.set_ylabel(f'cubic aerodynamic coefficient {name}')
    ax.set_title('Hopf and fold-of-cycles curves meeting at the Bautin point')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from bridge_sim.io import atomic_output

    with atomic_output(path, force=force, flag='--png') as tmp:
        fig.savefig(tmp, format='png')
    plt.close(fig)
