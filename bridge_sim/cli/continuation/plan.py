"""``bridge-sim continue``: its options checked before any work (the bridge, the mode, the
wind range, the arclength steps, the output files), and the error they raise."""
from __future__ import annotations

import math

from bridge_sim.errors import CliError

MAX_N = 1024  # the dense monodromy is (4N)^2: 4096^2 doubles = 134 MB at N = 1024
MAX_STEPS = 20000  # steps per period of an orbit (the shooting integrates them per Newton step)
MAX_MODE_INDEX = 99  # --mode's highest index


class ContinueError(CliError, ValueError):
    """Bad options for the continuation."""


def _echo(text, limit=40):
    """A user's text for an error message, bounded (hostile input must not flood)."""
    text = str(text)
    return repr(text if len(text) <= limit else text[:limit] + '...')


def parse_mode(params, text):
    """The mode --mode names (``physics.model.modes.parse_mode_name``, the one grammar:
    'A1', 'S2', 'antisymmetric 1', 'symmetric-2', case-insensitive), or None for
    'critical'; its index 1..99."""
    from bridge_sim.physics.model.modes import ModeError, get_mode, parse_mode_name

    try:
        name = parse_mode_name(text)
    except ModeError:
        raise ContinueError(f"--mode {_echo(text)}: expected A1, S1, A2, ... or "
                            "'symmetric 1'") from None
    if name is None:
        return None
    kind, num = name
    if not 1 <= num <= MAX_MODE_INDEX:
        raise ContinueError(f'--mode {_echo(text)}: the mode index must be 1..{MAX_MODE_INDEX}')
    return get_mode(params.rho2, params.Lambda2, kind, num)


def plan(args):
    """Everything validated before work starts: (params, msm, u_min, u_max, next_uc)."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.msm import ModalMSM, analyse_modes, critical_mode

    params = load_params(args.config)
    mode = None if args.mode is None else parse_mode(params, args.mode)
    msm = critical_mode(params) if mode is None else ModalMSM(params, mode)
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
    from bridge_sim.io import check_output_file

    for name in ('json', 'csv', 'png'):
        if getattr(args, name) is not None:
            check_output_file(getattr(args, name), f'--{name}', force=args.force,
                              suffixes=('.png',) if name == 'png' else None)
    dt = args.dt if args.dt is not None else 0.0
    if dt and 2 * math.pi / msm.omega / dt > MAX_STEPS:
        raise ContinueError(f'--dt {dt:g} gives {2 * math.pi / msm.omega / dt:.3g} steps per '
                            f'period, more than {MAX_STEPS}: use a larger --dt')
    # the FD Hopf point lies within 2 % of the MSM's (tests/test_continuation.py): a range
    # that misses it by more is refused now, not after computing it
    if not args.bautin and not u_min / 1.02 <= msm.uc <= 1.02 * u_max:
        raise ContinueError(f'the Hopf point u = {msm.uc:.5f} (MSM; {msm.Uc:.2f} m/s) is '
                            f'outside [--u-min, --u-max] = [{u_min:g}, {u_max:g}]: the branch '
                            'starts there; widen the range')
    return params, msm, u_min, u_max, next_uc
