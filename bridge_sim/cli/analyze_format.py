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
    """analyze's report as text: a section a concern, a blank line between sections; the
    paper's values beside ours where the bridge is its case study."""
    paper = {row['key']: row['paper'] for row in (r['paper'] or [])}
    sections = [_bridge(r), _groups(r, paper), _modes(r, paper), _critical(r, paper),
                _quasi_steady(r['quasi_steady'], paper), _calibration(r, paper)]
    if r['paper'] is None:
        sections.append(["(not the paper's case study: no paper values to compare with)"])
    return '\n\n'.join('\n'.join(lines) for lines in sections)


def _bridge(r: dict) -> list[str]:
    """Where the bridge comes from and its scales."""
    d = r['derived']
    if r['is_dimensionless']:
        scales = (f'  given by its dimensionless groups; span {r["inputs"]["span"]:g} m, Omega = '
                  f'{d["Omega_rad_per_s"]:.6f} rad/s (given), velocity scale Omega l = '
                  f'{d["velocity_scale_m_per_s"]:.4f} m/s')
    else:
        scales = (f'  span {r["inputs"]["span"]:g} m, T0 = {d["T0_N"]:.6g} N, '
                  f'Omega = sqrt(T0/m)/l = {d["Omega_rad_per_s"]:.6f} rad/s, '
                  f'velocity scale Omega l = {d["velocity_scale_m_per_s"]:.4f} m/s')
    return [f'Bridge: {r["source"]}', scales]


_GROUPS = {
    'rho2': 'beam-to-cable stiffness ratio', 'Lambda2': 'Irvine-Caughey parameter',
    'eta_b': 'deck Kelvin-Voigt', 'eta_c': 'cable Kelvin-Voigt',
    'ce': 'external damping ce_b + ce_c', 'b1': 'aerodynamic, linear',
    'b3': 'aerodynamic, cubic', 'b5': 'aerodynamic, quintic',
}


def _groups(r: dict, paper: dict) -> list[str]:
    """The dimensionless groups (eqs. 6-8), with the paper's."""
    lines = ['Dimensionless groups (eqs. 6-8)' + ('          ours         paper     diff'
                                                  if paper else '')]
    for key, label in _GROUPS.items():
        ours = r['dimensionless'][key]
        line = f'  {key:<8}{label:<30}{ours:>12.6g}'
        if key in paper:
            line += f'  {paper[key]:>12.6g}  {_pct(ours, paper[key]):>9}'
        lines.append(line)
    return lines


def _modes(r: dict, paper: dict) -> list[str]:
    """The modes (Table 1), with the paper's rows and what explains their differences."""
    lines = ['Modes (Table 1)     omega   omega     f  damping      uc      Uc      u*      U*',
             '                      [-] [rad/s]  [Hz]      [%]     [-]   [m/s]     [-]   [m/s]']
    add = lines.append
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
    return lines


def _critical(r: dict, paper: dict) -> list[str]:
    """The critical mode: where it gallops, how (the bifurcation), how far the
    single-mode theory holds, and the FD time step it asks for."""
    c = r['critical']
    lines = [f'Critical mode: {c["label"]}, gallops at Uc = {c["Uc_m_per_s"]:.2f} m/s '
             f'(uc = {c["uc"]:.4f})']
    lines += _bifurcation(c)
    if math.isfinite(c['a_plus_past_uc']):
        lines.append(f'  a+ just past uc (u = {c["u_past_uc"]:.4f}): {c["a_plus_past_uc"]:.5f} '
                     f'span = {c["a_plus_past_uc_m"]:.3f} m'
                     + ('  (paper: about 1 % of the span, ~2 m)' if paper else ''))
    lines += _single_mode_limit(r['single_mode_limit'], c['internal_resonance'])
    lines += _time_step(r['time_step'])
    return lines


def _bifurcation(c: dict) -> list[str]:
    """What the states are on each side of Uc, by the kind of Hopf bifurcation."""
    if c['bifurcation'] == 'subcritical':
        return [f'  U < U* = {c["U_star_m_per_s"]:.2f} m/s (u* = {c["u_star"]:.4f}): rest is '
                'the only state',
                '  U* < U < Uc: bistable, rest and the a+ limit cycle are both stable '
                '(hysteresis)',
                '  U > Uc: galloping (subcritical Hopf, hard loss of stability: a jump to the '
                'a+ cycle)']
    if c['bifurcation'] == 'supercritical':
        return ['  supercritical Hopf (d3 < 0): no turning point u*; U < Uc: rest; U > Uc: '
                'galloping, soft:',
                '  the cycle grows from zero']
    if c['bifurcation'] == 'supercritical with fold':
        lines = ['  supercritical Hopf with a fold (d3 < 0 < d5): no turning point u*; U < Uc: '
                 'rest, stable only',
                 '  inside an unstable cycle (a larger start runs away); U > Uc: a small '
                 'stable cycle, also']
        if math.isfinite(c['fold_u']):
            return lines + [f'  bounded by an unstable one; they meet at the fold U = '
                            f'{c["fold_U_m_per_s"]:.2f} m/s (u = {c["fold_u"]:.4f}), past',
                            '  which no cycle is left: unbounded growth within this model']
        return lines + ['  bounded by an unstable one (no fold: d3^2 > 4 d5 d1)']
    return ['  U < Uc: rest (stable only inside an unstable cycle); U > Uc: NO stable limit '
            'cycle (d3, d5 >= 0:',
            '  the amplitude equation does not saturate, the motion grows without bound '
            'within this model)']


def _single_mode_limit(s: dict, resonances: list) -> list[str]:
    """How far the single-mode theory holds: the next critical speed, 3:1 resonances."""
    lines = [f'  single-mode theory holds up to the next critical speed, '
             f'{s["next_critical_speed_m_per_s"]:.2f} m/s',
             f'  ({s["next_label"]}, u = {s["next_uc"]:.4f}): past it a second mode gallops too',
             '  (a heuristic: on the case study the S1 cycle is already two-mode at u = 1.08 < '
             'uc(S2) = 1.109,',
             "  the A1 cycle still single-mode at u = 1.2 > uc(S1); the cycle's own Floquet "
             'stability decides)']
    for res in resonances:
        lines += [f'  WARNING: 3:1 internal resonance: {res["label"]} has omega = '
                  f'{res["ratio"]:.4f} x 3 omega_c; the cubic force',
                  '  of the cycle drives it and the single-mode amplitude is off by percent '
                  '(string-like spans: A3 = 3 A1)']
    return lines


def _time_step(t: dict) -> list[str]:
    """The FD time step this bridge asks for and the error expected at it."""
    return [f'  FD time step: recommended {t["recommended"]:g} ({t["recommended_s"]:.4g} s; '
            f'omega dt = {t["omega_dt"]:.3f} on omega {t["omega_ref"]:.3f}, (dt/2) J_c = '
            f'{t["jacobian_dt"]:.3f} of the aerodynamic damping on the cycle), at most '
            f'{t["max"]:.3g} ({t["max_s"]:.3g} s)',
            f'    expected settled-amplitude error at it: within +-'
            f'{100 * t["expected_error_at_recommended"]:.2g} %, converging at order '
            f'{t["expected_order"]} in dt (damping epsilon = {t["damping_epsilon"]:.3f}; '
            'bridge_sim/physics/fd/accuracy.py)']


def _quasi_steady(q: dict, paper: dict) -> list[str]:
    """The quasi-steady check at Uc: structural against vortex-shedding frequency."""
    verdict = 'satisfied' if q['valid'] else 'NOT satisfied'
    lines = [f'Quasi-steady check at Uc = {q["U_m_per_s"]:.2f} m/s: structural '
             f'{q["structural_frequency_hz"]:.3f} Hz, vortex shedding St U / b = '
             f'{q["shedding_frequency_hz"]:.3f} Hz,',
             f'  ratio {q["ratio"]:.2f} (needs >= {q["min_ratio"]:g}: {verdict})']
    if paper:
        lines.append(f'  paper: n0 = 0.33 Hz, ns = 1.02 Hz (ratio {1.02 / 0.33:.2f}), "valid"; '
                     'its n0 comes from the 2.12 rad/s above')
    return lines


_CALIBRATION_UNITS = {'eta_b': 's', 'ce_b': 'N s/m^2', 'eta_c': 's', 'ce_c': 'N s/m^2'}


def _calibration(r: dict, paper: dict) -> list[str]:
    """The damping calibration (Appendix A): the groups, in SI, against the inputs and
    the paper's, and the assembled bridge's damping ratios."""
    cal = r['calibration']
    if 'error' in cal:
        return [f'Damping calibration (Appendix A): not available ({cal["error"]})']
    lines = ['Damping calibration (Appendix A; beam 2 % / 1.5 %, cable 0.2 % / 0.15 % in '
             'modes A1 / S1),',
             '  dimensionless = SI:']
    for key, unit in _CALIBRATION_UNITS.items():
        given = r['inputs'].get(key)
        line = f'  {key:<6}{cal[key]:>11.5g}'
        if math.isfinite(cal[key + '_si']):
            line += f' = {cal[key + "_si"]:.5g} {unit}'
        if given is not None:
            line += f' (input {given:g})'
        if key in R.PAPER_CALIBRATION and paper:
            ref = R.PAPER_CALIBRATION[key]
            line += f'  paper {ref:g} ({_pct(cal[key], ref)})'
        lines.append(line)
    br = cal['bridge_ratios']
    lines.append(f'  assembled bridge damping ratios: A1 {100 * br[0]:.3f} %, S1 '
                 f'{100 * br[1]:.3f} %' + ('   (paper 1.5 %, 1.3 %)' if paper else ''))
    return lines
