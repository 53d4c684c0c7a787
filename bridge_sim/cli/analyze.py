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
  time_step       recommended (dimensionless and s: omega dt <= 0.088, (dt/2) J_c <= 0.05,
                  error bound <= 1e-4), max (omega dt = 0.5), omega_ref, omega_dt,
                  jacobian_dt, expected_error_at_recommended (the bound), expected_order
                  (2 or 4), damping_epsilon (bridge_sim.physics.fd.accuracy)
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
import os
import sys

from bridge_sim.analysis import report as R
from bridge_sim.cli import common as C
from bridge_sim.cli.analyze_format import format_report

MAX_MODES = 20  # analysis.report.MAX_MODES (not imported: --help stays light)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (keys listed above) instead of tables')
    parser.add_argument('--modes', metavar='K', type=C.integer(1, MAX_MODES), default=2,
                        help='analyse the first K antisymmetric and K symmetric modes '
                        '(default 2; Table 1 is K = 1)')


def main(args) -> int:
    from bridge_sim.io.bridge import load_params

    try:
        params = load_params(args.config)
    except RecursionError:
        raise R.AnalyzeError(f'{args.config}: nested too deeply to be a bridge file') from None
    from bridge_sim.io import finite_or_none, inputs_checked

    inputs_checked('analyze')
    report = R.analyse(params, args.modes)
    if args.json:
        text = json.dumps(finite_or_none(report), indent=2, allow_nan=False)
    else:
        text = format_report(report)
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # piped into head: stop quietly, as cat does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
