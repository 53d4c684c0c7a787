"""Natural modes, critical wind speeds and limit cycles of the bridge (closed form, MSM).

Prints the paper's Table 1 for the first antisymmetric and symmetric modes (omega
dimensionless and in rad/s, frequency, structural damping ratio, critical wind uc / Uc,
turning point u* / U*), the critical (first galloping) mode, the limit-cycle amplitude
a+ just past uc in span fraction and metres, the wind up to which single-mode theory
applies (the next mode's critical speed), the quasi-steady check (vortex shedding
against the structural frequency at Uc), the dimensionless groups and the Appendix A
damping calibration. For the paper's case study the paper's printed values are shown
beside ours with the relative difference. Nothing is integrated in time: this takes
well under a second.

Examples:
  bridge-sim analyze                      the case study of Di Nino & Luongo (2020)
  bridge-sim analyze --config my.yaml     another bridge (YAML, SI units, see
                                          bridge_sim/config/case_study.yaml)
  bridge-sim analyze --config bridge_sim/config/paper_dimensionless.yaml
                                          the paper's printed dimensionless groups
  bridge-sim analyze --json | jq .critical.Uc_m_per_s

--json prints one JSON object instead of the tables. Its keys are stable:
  schema          'bridge-sim-analyze/1'
  source          where the bridge came from (file path or the case study)
  is_case_study   true when the inputs are the paper's case study
  inputs          the dimensional inputs, keyed as in the YAML file [SI]
  derived         m_kg_per_m, T0_N, k_per_m, Omega_rad_per_s, velocity_scale_m_per_s
  dimensionless   rho2, Lambda2, eta_b, eta_c, ce_b, ce_c, ce, b1, b3, b5
  modes           list (sorted by omega) of the first K antisymmetric and K symmetric
                  modes, each: label, kind, n, omega, omega_rad_per_s, frequency_hz,
                  damping_ratio (fraction, 0.015 = 1.5 %), uc, Uc_m_per_s, u_star,
                  U_star_m_per_s, subcritical, d0, d1, d3, d5 (normal-form coefficients)
  critical        the first mode to gallop: label, kind, n, uc, Uc_m_per_s, u_star,
                  U_star_m_per_s (null unless subcritical), bifurcation ('subcritical':
                  hard, with hysteresis between u* and uc, as the case study;
                  'supercritical': soft, no u*; 'supercritical with fold': soft, the
                  cycle ends at fold_u > uc and every basin is bounded by an unstable
                  cycle; 'unbounded': no stable cycle past uc), fold_u, fold_U_m_per_s
                  (null if none), u_past_uc (= 1.001 uc), a_plus_past_uc (stable cycle
                  there, span fraction; null if none), a_plus_past_uc_m [m],
                  internal_resonance (list of {label, ratio}: modes of the same symmetry
                  within 5 % of 3 omega_c, which the cubic force of the cycle drives)
  single_mode_limit
                  next_label, next_critical_speed_m_per_s, next_uc: past this wind a
                  second mode gallops too and one-mode theory no longer applies (a
                  heuristic with a known error of a few percent, see msm's docstring)
  time_step       recommended (dimensionless and s, omega dt = 0.088), max (omega dt =
                  0.5), omega_ref, expected_error_at_recommended (bridge_sim.physics.fd.accuracy)
  quasi_steady    U_m_per_s (= Uc), structural_frequency_hz, shedding_frequency_hz,
                  ratio, min_ratio, valid
  calibration     Appendix A fit (targets xi_beam, xi_cable; eta_b, ce_b, eta_c, ce_c
                  dimensionless and *_si in SI; bridge_ratios), or {"error": message}
  paper           case study (or the paper's printed groups,
                  config/paper_dimensionless.yaml), else null: list of {key, quantity,
                  ours, paper, rel_diff} with rel_diff = (ours - paper) / |paper|
  ce_variants     paper's groups only: Table 1's uc / Uc with the printed ce = 0.223 and
                  with the ce = 0.2263 implied by the paper's dimensional inputs
Non-finite numbers (e.g. uc of a mode that cannot gallop) are written as null.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from bridge_sim.cli import common as C
from bridge_sim.errors import BridgeSimError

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


class AnalyzeError(BridgeSimError, ValueError):
    """The analysis cannot be carried out for this bridge."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (keys listed above) instead of tables')
    parser.add_argument('--modes', metavar='K', type=C.integer(1, MAX_MODES), default=2,
                        help='analyse the first K antisymmetric and K symmetric modes '
                        '(default 2; Table 1 is K = 1)')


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
    si = not getattr(p, 'is_dimensionless', False)
    return {
        'xi_beam': list(CALIBRATION_TARGETS['xi_beam']),
        'xi_cable': list(CALIBRATION_TARGETS['xi_cable']),
        'eta_b': fit.eta_b,
        'ce_b': fit.ce_b,
        'eta_c': fit.eta_c,
        'ce_c': fit.ce_c,
        'eta_b_si': p.eta_b if si else math.nan,
        'ce_b_si': p.ce_b if si else math.nan,
        'eta_c_si': p.eta_c if si else math.nan,
        'ce_c_si': p.ce_c if si else math.nan,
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
    if not getattr(params, 'is_dimensionless', False):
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
    is_case = (not params.is_dimensionless and params == BridgeParams()) or is_paper_groups
    cal = _calibration(params)
    dt_rec = accuracy.recommended_time_step(params)
    out = {
        'schema': SCHEMA,
        'source': params.source,
        'is_case_study': is_case,
        'is_dimensionless': bool(params.is_dimensionless),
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
            'max': accuracy.max_time_step(params),
            'max_s': accuracy.max_time_step(params) / params.Omega,
        },
        'calibration': cal,
        'paper': _paper_rows(params, shown, a_past, qs, cal) if is_case else None,
        'ce_variants': _ce_variants(params) if is_paper_groups else None,
    }
    return out


def _rel(ours, paper):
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
    return [{'key': k, 'quantity': q, 'ours': o, 'paper': p, 'rel_diff': _rel(o, p)}
            for k, q, o, p in rows]


def _finite_or_none(obj):
    """JSON has no inf/nan: write them as null."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


# --- the text report ------------------------------------------------------------------------
def _pct(ours, paper) -> str:
    return f'{100 * _rel(ours, paper):+.2f} %'


def _g(x, fmt='.4f') -> str:
    return format(x, fmt) if math.isfinite(x) else 'none'


def format_report(r: dict) -> str:
    lines = []
    add = lines.append
    paper = {row['key']: row['paper'] for row in (r['paper'] or [])}
    d = r['derived']
    add(f'Bridge: {r["source"]}')
    if r['is_dimensionless']:
        add(f'  given by its dimensionless groups; span {r["inputs"]["span"]:g} m, Omega = '
            f'{d["Omega_rad_per_s"]:.6f} rad/s (given), velocity scale Omega l = '
            f'{d["velocity_scale_m_per_s"]:.4f} m/s')
    else:
        add(f'  span {r["inputs"]["span"]:g} m, T0 = {d["T0_N"]:.6g} N, '
            f'Omega = sqrt(T0/m)/l = {d["Omega_rad_per_s"]:.6f} rad/s, '
            f'velocity scale Omega l = {d["velocity_scale_m_per_s"]:.4f} m/s')
    add('')
    add('Dimensionless groups (eqs. 6-8)' + ('          ours         paper     diff'
                                              if paper else ''))
    names = {
        'rho2': 'beam-to-cable stiffness ratio', 'Lambda2': 'Irvine-Caughey parameter',
        'eta_b': 'deck Kelvin-Voigt', 'eta_c': 'cable Kelvin-Voigt',
        'ce': 'external damping ce_b + ce_c', 'b1': 'aerodynamic, linear',
        'b3': 'aerodynamic, cubic', 'b5': 'aerodynamic, quintic',
    }
    for key, label in names.items():
        ours = r['dimensionless'][key]
        line = f'  {key:<8}{label:<30}{ours:>12.6g}'
        if key in paper:
            line += f'  {paper[key]:>12.6g}  {_pct(ours, paper[key]):>9}'
        add(line)
    add('')
    add('Modes (Table 1)     omega   omega     f  damping      uc      Uc      u*      U*')
    add('                      [-] [rad/s]  [Hz]      [%]     [-]   [m/s]     [-]   [m/s]')
    for m in r['modes']:
        add(f'  {m["label"]:<16}{m["omega"]:>8.3f}{m["omega_rad_per_s"]:>8.3f}'
            f'{m["frequency_hz"]:>6.3f}{100 * m["damping_ratio"]:>9.3f}{_g(m["uc"]):>8}'
            f'{_g(m["Uc_m_per_s"], ".2f"):>8}{_g(m["u_star"]):>8}'
            f'{_g(m["U_star_m_per_s"], ".2f"):>8}')
        t = PAPER_TABLE1.get(m['label']) if paper else None
        if t:
            add(f'  {"  paper":<16}{t["omega"]:>8.2f}{t["omega_rad_per_s"]:>8.2f}{"":>6}'
                f'{100 * t["damping_ratio"]:>9.1f}{t["uc"]:>8.2f}{t["Uc_m_per_s"]:>8.2f}')
            add(f'  {"  diff [%]":<16}{100 * _rel(m["omega"], t["omega"]):>+8.2f}'
                f'{100 * _rel(m["omega_rad_per_s"], t["omega_rad_per_s"]):>+8.2f}{"":>6}'
                f'{100 * _rel(m["damping_ratio"], t["damping_ratio"]):>+9.2f}'
                f'{100 * _rel(m["uc"], t["uc"]):>+8.2f}'
                f'{100 * _rel(m["Uc_m_per_s"], t["Uc_m_per_s"]):>+8.2f}')
    if paper:
        add("  note: the paper's 2.12 rad/s is not omega * Omega of its own inputs "
            '(8.77 * 0.2508 = 2.20);')
        add('        its ce = 0.223 is the sum of rounded Appendix values (inputs give '
            '0.226), which moves uc.')
    if r.get('ce_variants'):
        add('')
        add("  The paper's printed ce against the one its inputs give (Table 1: A1 uc 0.70, "
            'Uc 34.13 m/s; S1 uc 1.05, Uc 51.3 m/s):')
        for v in r['ce_variants']:
            add(f'    ce = {v["ce"]:<7g}({v["why"]}): A1 uc {v["antisymmetric_1.uc"]:.4f}, Uc '
                f'{v["antisymmetric_1.Uc_m_per_s"]:.2f} m/s; S1 uc {v["symmetric_1.uc"]:.4f}, '
                f'Uc {v["symmetric_1.Uc_m_per_s"]:.2f} m/s')
        add('    Table 1 follows from ce = 0.2263: the printed 0.223 is the inconsistency.')
    add('')
    c = r['critical']
    add(f'Critical mode: {c["label"]}, gallops at Uc = {c["Uc_m_per_s"]:.2f} m/s '
        f'(uc = {c["uc"]:.4f})')
    if c['bifurcation'] == 'subcritical':
        add(f'  U < U* = {c["U_star_m_per_s"]:.2f} m/s (u* = {c["u_star"]:.4f}): rest is the '
            'only state')
        add('  U* < U < Uc: bistable, rest and the a+ limit cycle are both stable '
            '(hysteresis)')
        add('  U > Uc: galloping (subcritical Hopf, hard loss of stability: a jump to the a+ '
            'cycle)')
    elif c['bifurcation'] == 'supercritical':
        add('  supercritical Hopf (d3 < 0): no turning point u*; U < Uc: rest; U > Uc: '
            'galloping, soft:')
        add('  the cycle grows from zero')
    elif c['bifurcation'] == 'supercritical with fold':
        add('  supercritical Hopf with a fold (d3 < 0 < d5): no turning point u*; U < Uc: '
            'rest, stable only')
        add('  inside an unstable cycle (a larger start runs away); U > Uc: a small stable '
            'cycle, also')
        if math.isfinite(c['fold_u']):
            add(f'  bounded by an unstable one; they meet at the fold U = '
                f'{c["fold_U_m_per_s"]:.2f} m/s (u = {c["fold_u"]:.4f}), past')
            add('  which no cycle is left: unbounded growth within this model')
        else:
            add('  bounded by an unstable one (no fold: d3^2 > 4 d5 d1)')
    else:
        add('  U < Uc: rest (stable only inside an unstable cycle); U > Uc: NO stable limit '
            'cycle (d3, d5 >= 0:')
        add('  the amplitude equation does not saturate, the motion grows without bound '
            'within this model)')
    if math.isfinite(c['a_plus_past_uc']):
        add(f'  a+ just past uc (u = {c["u_past_uc"]:.4f}): {c["a_plus_past_uc"]:.5f} span '
            f'= {c["a_plus_past_uc_m"]:.3f} m' + ('  (paper: about 1 % of the span, ~2 m)'
                                                 if paper else ''))
    s = r['single_mode_limit']
    add(f'  single-mode theory holds up to the next critical speed, '
        f'{s["next_critical_speed_m_per_s"]:.2f} m/s')
    add(f'  ({s["next_label"]}, u = {s["next_uc"]:.4f}): past it a second mode gallops too')
    add('  (a heuristic: on the case study the S1 cycle is already two-mode at u = 1.08 < '
        'uc(S2) = 1.109,')
    add("  the A1 cycle still single-mode at u = 1.2 > uc(S1); the cycle's own Floquet "
        'stability decides)')
    for res in c['internal_resonance']:
        add(f'  WARNING: 3:1 internal resonance: {res["label"]} has omega = '
            f'{res["ratio"]:.4f} x 3 omega_c; the cubic force')
        add('  of the cycle drives it and the single-mode amplitude is off by percent '
            '(string-like spans: A3 = 3 A1)')
    t = r['time_step']
    add(f'  FD time step: recommended {t["recommended"]:g} ({t["recommended_s"]:.4g} s, '
        f'omega dt = 0.088 on omega {t["omega_ref"]:.3f}: amplitude error <= '
        f'{100 * t["expected_error_at_recommended"]:.1g} %), at most {t["max"]:.3g} '
        f'({t["max_s"]:.3g} s)')
    add('')
    q = r['quasi_steady']
    verdict = 'satisfied' if q['valid'] else 'NOT satisfied'
    add(f'Quasi-steady check at Uc = {q["U_m_per_s"]:.2f} m/s: structural '
        f'{q["structural_frequency_hz"]:.3f} Hz, vortex shedding St U / b = '
        f'{q["shedding_frequency_hz"]:.3f} Hz,')
    add(f'  ratio {q["ratio"]:.2f} (needs >= {q["min_ratio"]:g}: {verdict})')
    if paper:
        add(f'  paper: n0 = 0.33 Hz, ns = 1.02 Hz (ratio {1.02 / 0.33:.2f}), "valid"; its '
            'n0 comes from the 2.12 rad/s above')
    add('')
    cal = r['calibration']
    if 'error' in cal:
        add(f'Damping calibration (Appendix A): not available ({cal["error"]})')
    else:
        add('Damping calibration (Appendix A; beam 2 % / 1.5 %, cable 0.2 % / 0.15 % in '
            'modes A1 / S1),')
        add('  dimensionless = SI:')
        units = {'eta_b': 's', 'ce_b': 'N s/m^2', 'eta_c': 's', 'ce_c': 'N s/m^2'}
        for key, unit in units.items():
            given = r['inputs'].get(key)
            line = f'  {key:<6}{cal[key]:>11.5g}'
            if math.isfinite(cal[key + '_si']):
                line += f' = {cal[key + "_si"]:.5g} {unit}'
            if given is not None:
                line += f' (input {given:g})'
            if key in PAPER_CALIBRATION and paper:
                ref = PAPER_CALIBRATION[key]
                line += f'  paper {ref:g} ({_pct(cal[key], ref)})'
            add(line)
        br = cal['bridge_ratios']
        add(f'  assembled bridge damping ratios: A1 {100 * br[0]:.3f} %, S1 {100 * br[1]:.3f} %'
            + ('   (paper 1.5 %, 1.3 %)' if paper else ''))
    if r['paper'] is None:
        add('')
        add("(not the paper's case study: no paper values to compare with)")
    return '\n'.join(lines)


def main(args) -> int:
    from bridge_sim.io.bridge import load_params

    try:
        params = load_params(args.config)
    except RecursionError:
        raise AnalyzeError(f'{args.config}: nested too deeply to be a bridge file') from None
    from bridge_sim.io import inputs_checked

    inputs_checked('analyze')
    report = analyse(params, args.modes)
    if args.json:
        text = json.dumps(_finite_or_none(report), indent=2, allow_nan=False)
    else:
        text = format_report(report)
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # piped into head: stop quietly, as cat does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
