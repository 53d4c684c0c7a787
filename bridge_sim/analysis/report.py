"""analyze's report as data: modes, critical speeds, limit cycles, the quasi-steady
check, the calibration and the paper's values beside ours (``bridge-sim analyze``
prints it; its --json keys are documented in ``bridge_sim/cli/analyze.py``)."""
from __future__ import annotations

import math

from bridge_sim.errors import AnalysisError, BridgeSimError

SCHEMA = 'bridge-sim-analyze/1'

# Past uc the paper evaluates a+ "as far as the critical velocity is passed".
PAST_UC = 1.001

# The paper's printed values (Table 1, Secs. 6.1-6.2, Appendix A): (key, quantity, value).
PAPER_GROUPS = [
    ('rho2', 'rho2', 0.023997),
    ('Lambda2', 'Lambda2', 1161.79),
    ('eta_b', 'eta_b', 0.0011),
    ('eta_c', 'eta_c', 0.000056),
    ('ce', 'ce', 0.223),
    ('b1', 'b1', -0.386264),
    ('b3', 'b3', -54.5443),
    ('b5', 'b5', 4978.17),
]
PAPER_TABLE1 = {
    'antisymmetric 1': {'omega': 8.77, 'uc': 0.70, 'omega_rad_per_s': 2.12,
                        'Uc_m_per_s': 34.13, 'damping_ratio': 0.015},
    'symmetric 1': {'omega': 15.61, 'uc': 1.05, 'omega_rad_per_s': 3.91,
                    'Uc_m_per_s': 51.3, 'damping_ratio': 0.013},
}
PAPER_QUASI_STEADY = {'structural_frequency_hz': 0.33, 'shedding_frequency_hz': 1.02}
PAPER_A_PAST_UC = 0.01  # "about 1 % of the length (i.e. of the order of 2 m)"
PAPER_CALIBRATION = {'eta_b': 0.0011, 'ce_b': 0.20, 'eta_c': 0.000056, 'ce_c': 0.023}
CALIBRATION_TARGETS = {'xi_beam': (0.02, 0.015), 'xi_cable': (0.002, 0.0015)}

MAX_MODES = 20


class AnalyzeError(AnalysisError, ValueError):
    """The analysis cannot be carried out for this bridge."""


# --- the numbers ---------------------------------------------------------------------------
def _mode_record(a) -> dict:
    m = a.mode
    return {
        'label': m.label,
        'kind': m.kind,
        'n': m.n,
        'omega': m.omega,
        'omega_rad_per_s': a.omega_dim,
        'frequency_hz': a.frequency_hz,
        'damping_ratio': a.damping_ratio,
        'uc': a.uc,
        'Uc_m_per_s': a.Uc,
        'u_star': a.u_star,
        'U_star_m_per_s': a.U_star,
        'subcritical': a.subcritical,
        'd0': a.d0,
        'd1': a.d1,
        'd3': a.d3,
        'd5': a.d5,
    }


def bifurcation_kind(a) -> str:
    """``ModalMSM.kind``: 'subcritical', 'supercritical', 'supercritical with fold' or
    'unbounded' (see bridge_sim.physics.model.msm)."""
    return a.kind


# the paper's printed ce and the one its dimensional inputs give (Sec. 6, Appendix A)
PAPER_CE_PRINTED = 0.223
PAPER_CE_FROM_INPUTS = 0.2263
RESONANCE_BAND = 0.05


def internal_resonances(params, crit, everything) -> list[dict]:
    """Modes of the critical mode's symmetry with omega within 5 % of 3 omega_c: the
    cubic aerodynamic force of the cycle (phi^3, third harmonic) drives them near
    resonance and the single-mode MSM misses it (on string-like spans A3 = 3 A1)."""
    import numpy as np

    from bridge_sim.physics.model.modes import _GL_W, _GL_X

    out = []
    pc3 = crit.mode.shape(_GL_X) ** 3
    for a in everything:
        if a.mode.kind != crit.mode.kind or a is crit:
            continue
        ratio = a.omega / (3 * crit.omega)
        if abs(ratio - 1) < RESONANCE_BAND and abs(float(np.dot(_GL_W, pc3 * a.mode.shape(
                _GL_X)))) > 1e-3:
            out.append({'label': a.mode.label, 'ratio': ratio})
    return out


def _calibration(params) -> dict:
    try:
        from bridge_sim.physics.model import calibration
    except ModuleNotFoundError as exc:  # not in every checkout
        if exc.name != 'bridge_sim.calibration':
            raise
        return {'error': 'bridge_sim.calibration is not available'}
    try:
        fit = calibration.calibrate_damping(params, **CALIBRATION_TARGETS)
    except BridgeSimError as exc:
        return {'error': str(exc)}
    p = fit.params
    si = p.damping_si()
    return {
        'xi_beam': list(CALIBRATION_TARGETS['xi_beam']),
        'xi_cable': list(CALIBRATION_TARGETS['xi_cable']),
        'eta_b': fit.eta_b,
        'ce_b': fit.ce_b,
        'eta_c': fit.eta_c,
        'ce_c': fit.ce_c,
        'eta_b_si': si['eta_b'],
        'ce_b_si': si['ce_b'],
        'eta_c_si': si['eta_c'],
        'ce_c_si': si['ce_c'],
        'bridge_ratios': list(fit.bridge_ratios),
    }


def analyse(params, k: int = 2) -> dict:
    """Everything ``analyze`` reports, as plain Python numbers (see the module doc)."""

    count = max(k, 4)  # enough modes to find the first two to gallop
    try:
        return _analyse(params, k, count)
    except (ArithmeticError, ValueError) as exc:
        if isinstance(exc, BridgeSimError):
            raise
        raise AnalyzeError(f'{params.source}: the analysis failed numerically for this bridge '
                           f'({type(exc).__name__}: {str(exc)[:120]}); check its inputs'
                           ) from None


def _is_paper_groups(params) -> bool:
    from bridge_sim.physics.model.dimensionless import DimensionlessParams

    if not isinstance(params, DimensionlessParams):
        return False
    g = params.dimensionless()
    return all(math.isclose(g[key], value, rel_tol=1e-9) for key, _, value in PAPER_GROUPS
               if key != 'ce') and (math.isclose(g['ce'], PAPER_CE_PRINTED, rel_tol=1e-9)
                                    or math.isclose(g['ce'], PAPER_CE_FROM_INPUTS,
                                                    rel_tol=1e-9))


def _ce_variants(params) -> list[dict]:
    from bridge_sim.physics.model.msm import analyse_modes

    rows = []
    for ce, why in ((PAPER_CE_PRINTED, 'printed in the paper'),
                    (PAPER_CE_FROM_INPUTS, "from the paper's dimensional inputs")):
        p = params.replace(ce_nd=ce)
        recs = {a.mode.label: a for a in analyse_modes(p, 1)}
        rows.append({'ce': ce, 'why': why, **{
            f'{lab.replace(" ", "_")}.{key}': getattr(recs[lab], attr)
            for lab in ('antisymmetric 1', 'symmetric 1')
            for key, attr in (('uc', 'uc'), ('Uc_m_per_s', 'Uc'),
                              ('damping_ratio', 'damping_ratio'))}})
    return rows


def _analyse(params, k: int, count: int) -> dict:
    from bridge_sim.physics.fd import accuracy
    from bridge_sim.physics.model.msm import analyse_modes, next_critical_speed
    from bridge_sim.physics.model.params import BridgeParams

    everything = analyse_modes(params, count)
    shown = [a for a in everything if a.mode.n <= k]
    by_uc = sorted(everything, key=lambda a: a.uc)
    crit = by_uc[0]
    if not math.isfinite(crit.uc):
        raise AnalyzeError(
            f'b1 = {params.b1:g} >= 0 (A1 = {params.A1:g}): the section has positive '
            'aerodynamic damping and no mode can gallop; A1 must be negative'
        )
    nxt = by_uc[1]
    next_U = next_critical_speed(params, count)
    u_past = PAST_UC * crit.uc
    a_past = crit.steady_amplitude(u_past) or math.nan
    qs = crit.quasi_steady(crit.Uc)
    from bridge_sim.physics.model.msm import QUASI_STEADY_MIN_RATIO

    is_paper_groups = _is_paper_groups(params)
    is_case = params == BridgeParams() or is_paper_groups  # never equal across the classes
    cal = _calibration(params)
    dt_rec = accuracy.recommended_time_step(params)
    err = accuracy.step_error(params, dt_rec)
    out = {
        'schema': SCHEMA,
        'source': params.source,
        'is_case_study': is_case,
        'is_dimensionless': not isinstance(params, BridgeParams),
        'inputs': params.inputs(),
        'derived': params.derived(),
        'dimensionless': params.dimensionless(),
        'modes': [_mode_record(a) for a in shown],
        'critical': {
            'label': crit.mode.label,
            'kind': crit.mode.kind,
            'n': crit.mode.n,
            'uc': crit.uc,
            'Uc_m_per_s': crit.Uc,
            'u_star': crit.u_star,
            'U_star_m_per_s': crit.U_star,
            'bifurcation': bifurcation_kind(crit),
            'fold_u': crit.fold_u,
            'fold_U_m_per_s': crit.fold_U,
            'internal_resonance': internal_resonances(params, crit, everything),
            'u_past_uc': u_past,
            'a_plus_past_uc': a_past,
            'a_plus_past_uc_m': a_past * params.span,
        },
        'single_mode_limit': {
            'next_label': nxt.mode.label,
            'next_uc': nxt.uc,
            'next_critical_speed_m_per_s': next_U,
        },
        'quasi_steady': {'U_m_per_s': crit.Uc, **qs, 'min_ratio': QUASI_STEADY_MIN_RATIO},
        'time_step': {
            'omega_ref': accuracy.reference_omega(params),
            'recommended': dt_rec,
            'recommended_s': dt_rec / params.Omega,
            'expected_error_at_recommended': accuracy.step_accuracy(params, dt_rec),
            'omega_dt': err.omega_dt,
            'jacobian_dt': err.jacobian_dt,
            'expected_order': err.order,
            'damping_epsilon': accuracy.damping_epsilon(params),
            'max': accuracy.max_time_step(params),
            'max_s': accuracy.max_time_step(params) / params.Omega,
        },
        'calibration': cal,
        'paper': _paper_rows(params, shown, a_past, qs, cal) if is_case else None,
        'ce_variants': _ce_variants(params) if is_paper_groups else None,
    }
    return out


def rel(ours, paper):
    return (ours - paper) / abs(paper)


def _paper_rows(params, shown, a_past, qs, cal) -> list[dict]:
    rows = []
    groups = params.dimensionless()
    for key, quantity, value in PAPER_GROUPS:
        rows.append((key, quantity, groups[key], value))
    recs = {a.mode.label: _mode_record(a) for a in shown}
    for label, table in PAPER_TABLE1.items():
        if label not in recs:
            continue
        for key, value in table.items():
            rows.append((f'{label.replace(" ", "_")}.{key}', f'{label} {key}',
                         recs[label][key], value))
    rows.append(('critical.a_plus_past_uc', 'a+ just past uc [span]', a_past, PAPER_A_PAST_UC))
    for key, value in PAPER_QUASI_STEADY.items():
        rows.append((f'quasi_steady.{key}', key, qs[key], value))
    rows.append(('quasi_steady.ratio', 'shedding / structural frequency', qs['ratio'],
                 PAPER_QUASI_STEADY['shedding_frequency_hz']
                 / PAPER_QUASI_STEADY['structural_frequency_hz']))
    if 'error' not in cal:
        for key, value in PAPER_CALIBRATION.items():
            rows.append((f'calibration.{key}', f'calibrated {key}', cal[key], value))
    return [{'key': k, 'quantity': q, 'ours': o, 'paper': p, 'rel_diff': rel(o, p)}
            for k, q, o, p in rows]


# --- the text report ------------------------------------------------------------------------
