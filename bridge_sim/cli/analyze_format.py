"""The tables of ``bridge-sim analyze``: its report (``analysis.report.analyse``) as text,
the paper's values beside ours where the bridge is the paper's case study."""
from __future__ import annotations

import math

from bridge_sim.analysis import report as R


def _pct(ours, paper) -> str:
    return f'{100 * R.rel(ours, paper):+.2f} %'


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
        t = R.PAPER_TABLE1.get(m['label']) if paper else None
        if t:
            add(f'  {"  paper":<16}{t["omega"]:>8.2f}{t["omega_rad_per_s"]:>8.2f}{"":>6}'
                f'{100 * t["damping_ratio"]:>9.1f}{t["uc"]:>8.2f}{t["Uc_m_per_s"]:>8.2f}')
            add(f'  {"  diff [%]":<16}{100 * R.rel(m["omega"], t["omega"]):>+8.2f}'
                f'{100 * R.rel(m["omega_rad_per_s"], t["omega_rad_per_s"]):>+8.2f}{"":>6}'
                f'{100 * R.rel(m["damping_ratio"], t["damping_ratio"]):>+9.2f}'
                f'{100 * R.rel(m["uc"], t["uc"]):>+8.2f}'
                f'{100 * R.rel(m["Uc_m_per_s"], t["Uc_m_per_s"]):>+8.2f}')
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
    add(f'  FD time step: recommended {t["recommended"]:g} ({t["recommended_s"]:.4g} s; '
        f'omega dt = {t["omega_dt"]:.3f} on omega {t["omega_ref"]:.3f}, (dt/2) J_c = '
        f'{t["jacobian_dt"]:.3f} of the aerodynamic damping on the cycle), at most '
        f'{t["max"]:.3g} ({t["max_s"]:.3g} s)')
    add(f'    expected settled-amplitude error at it: within +-'
        f'{100 * t["expected_error_at_recommended"]:.2g} %, converging at order '
        f'{t["expected_order"]} in dt (damping epsilon = {t["damping_epsilon"]:.3f}; '
        'bridge_sim/physics/fd/accuracy.py)')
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
            if key in R.PAPER_CALIBRATION and paper:
                ref = R.PAPER_CALIBRATION[key]
                line += f'  paper {ref:g} ({_pct(cal[key], ref)})'
            add(line)
        br = cal['bridge_ratios']
        add(f'  assembled bridge damping ratios: A1 {100 * br[0]:.3f} %, S1 {100 * br[1]:.3f} %'
            + ('   (paper 1.5 %, 1.3 %)' if paper else ''))
    if r['paper'] is None:
        add('')
        add("(not the paper's case study: no paper values to compare with)")
    return '\n'.join(lines)
