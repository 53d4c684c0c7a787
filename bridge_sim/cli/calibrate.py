"""first:  bridge-sim demo --early-warning --step-hold 1200 --out /tmp/ew --no-rerun
        bridge-sim calibrate /tmp/ew/early-warning-*/ --config bridge_sim/config/case_study.yaml
        (a bag of five wind steps in about a minute, then the design model calibrated to
        its modes and the forecast bifurcation diagram with 90 % bands)

Calibrate a design bridge file to monitoring records and forecast from it.

RECORDING... are MCAP bags or CSV files, read as `bridge-sim identify` reads them
(accelerometers, the wind, windows at the wind's steps or of --window seconds). Each
window is identified (SSI-cov); every identified mode at every wind then updates the
--free parameters of the design file (--config) at once: a Bayesian fit of their
frequencies through the model's modes and of their damping through the MSM's linear
rate, -(d0 + d1 u) / omega, whose aerodynamic part d1 = -b1 / 2 (A1) is shared by every
mode. Priors: each free parameter log-normal around its design value (relative stds
damping 0.4, stiffness and mass 0.08, A1, A3 and A5 0.2; --prior NAME=REL). A3 and A5
are not fitted (no pre-critical record informs them) but sampled from their priors in
the forecast: the U*, a+ and jump bands hold them (--prior A3=REL,A5=REL: your wind
tunnel's uncertainty).

Printed: each parameter, design -> calibrated +- std, and whether the records inform it
(posterior std below 0.7 of the prior's; one the records do not inform keeps its design
value and prior), each model mode against the modes identified on it, what the model cannot fit
(a mode it does not have: this model is vertical bending only; a mode it misses
systematically), and the forecast of the calibrated model with 90 % bands from its
parameters' posterior (sampled): Uc and the critical mode, the bifurcation's kind, the
fold wind (U*: down to which the deck keeps galloping), a+ at the --winds and the jump at
Uc, and warning lines for what the bands do not hold (a poor fit, which also widens them;
a prior-data conflict; winds far below Uc or past it). --out writes the calibrated
bridge file (every command reads it: `bridge-sim analyze --config OUT`), --json the report
(docs/calibration.md), --png the identified damping against the calibrated model and the
predicted bifurcation diagram with its bands.

Modes are matched by frequency and by MAC at the sensors' stations, from the recording's
bridge/description (a CSV has none: give --stations, or modes are matched by frequency
alone).

examples:
  bridge-sim calibrate day1/ day2/ --config design.yaml --out calibrated.yaml --json r.json
  bridge-sim calibrate logger.csv --config design.yaml --stations mid=97.5,quarter=48.75
  bridge-sim calibrate bag/ --config design.yaml --free eta_b,ce_b,A1,EbIb --prior A1=0.1
"""
from __future__ import annotations

import json
import math
import sys
from datetime import UTC

from bridge_sim.errors import CliError
from bridge_sim.io.paths import about, plain

PROG = 'bridge-sim calibrate'
DEFAULT_FREE = 'eta_b,ce_b,eta_c,EbIb,EcAc,A1'  # calibration.model.DEFAULT_FREE (a test
#                                                 keeps the two equal; --help stays light)
#: --winds: each in this range [m/s] (the node's max_wind_speed is at most 200 m/s), at
#: most this many (each wind costs every posterior sample its MSM amplitudes: 100 000
#: winds took 35 s and printed as many lines)
FORECAST_WIND_RANGE = (0.01, 200.0)
MAX_FORECAST_WINDS = 1000
#: --stations: at most this many positions
MAX_STATIONS = 10000


def _samples(text):
    from bridge_sim.cli.common import integer

    return integer(20, 100000)(text)


def _names(text: str) -> tuple:
    names = tuple(n.strip() for n in str(text).split(',') if n.strip())
    if not names:
        raise ValueError('empty')
    return names


def _pairs(text: str, flag: str) -> dict:
    """NAME=NUMBER,NAME=NUMBER -> {name: float}; CliError naming the bad item."""
    out = {}
    for item in str(text).split(','):
        if not item.strip():
            continue
        name, sep, value = item.partition('=')
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or not name.strip() or not math.isfinite(number):
            raise CliError(f'{flag} {plain(item.strip(), 40)!r}: expected NAME=NUMBER (e.g. '
                           f'{"A1=0.1" if flag == "--prior" else "mid=97.5"})')
        if name.strip() in out:
            raise CliError(f'{flag} {plain(name.strip(), 40)}: given twice: give each name '
                           'once')
        out[name.strip()] = number
    if not out:
        raise CliError(f'{flag}: give NAME=NUMBER items separated by commas')
    return out


def add_arguments(parser) -> None:
    from bridge_sim.cli.identify_input import add_recording_args

    parser.add_argument('recordings', metavar='RECORDING', nargs='+',
                        help='MCAP bag(s) or CSV file(s) of the bridge at several winds')
    parser.add_argument('--config', metavar='DESIGN.yaml', required=True,
                        help='the design bridge file (SI), the model to calibrate')
    parser.add_argument('--free', metavar='NAME,...', default=DEFAULT_FREE,
                        help=f'bridge-file parameters to calibrate (default {DEFAULT_FREE}; '
                        'any of eta_b, ce_b, eta_c, ce_c, EbIb, EcAc, mb, mc, A1, A3, A5, '
                        'sag, depth, air_density)')
    parser.add_argument('--prior', metavar='NAME=REL,...', default=None,
                        help='prior relative std of a free parameter (ln|value| normal '
                        'around the design value), e.g. A1=0.1,eta_b=0.3; A3 and A5 '
                        'need not be free: their prior is sampled in the forecast (default '
                        '0.2; 1e-6 holds them at their design values)')
    parser.add_argument('--winds', metavar='U,...', default=None,
                        help='winds [m/s] of the forecast a+ (default: a quarter, half and '
                        'three quarters of the way from U* to Uc, and 1, 1.05, 1.1 and 1.2 '
                        'Uc of the calibrated model)')
    parser.add_argument('--samples', metavar='N', default=400, type=_samples,
                        help='posterior samples for the bands (default 400)')
    parser.add_argument('--stations', metavar='NAME=M,...', default=None,
                        help="sensor positions from the left tower [m] (default: the "
                        "recording's bridge/description)")
    add_recording_args(parser)
    parser.add_argument('--json', metavar='OUT', default=None, help='write the JSON report')
    parser.add_argument('--out', metavar='CALIBRATED.yaml', default=None,
                        help='write the calibrated bridge file')
    parser.add_argument('--png', metavar='OUT', default=None,
                        help='plot the identified damping against the calibrated model and '
                        'the predicted bifurcation diagram with its bands')
    parser.add_argument('--force', action='store_true', help='overwrite existing outputs')


def _say(text: str) -> None:
    print(f'{PROG}: {text}', file=sys.stderr, flush=True)


def _progress(stage: str, done: int, total: int) -> None:
    if stage == 'fit':  # a fit takes a few iterations of a fraction of a second
        if done % 10 == 1:
            print(f'  fit iteration {done}', file=sys.stderr, flush=True)
    elif done % 100 == 0 or done == total:
        print(f'  {stage} {done}/{total} samples', file=sys.stderr, flush=True)


def _check_before_work(args):
    """Everything refusable before reading a recording: outputs, the design, --free,
    --prior, --winds, --stations. Returns (outs, design, free, priors, winds, stations)."""
    from bridge_sim.calibration import CalibrationError
    from bridge_sim.calibration.fit import NONLINEAR_ONLY
    from bridge_sim.calibration.model import check_free, default_free
    from bridge_sim.calibration.observations import check_stations
    from bridge_sim.cli.common import file_identity, inside
    from bridge_sim.cli.identify_input import check_band
    from bridge_sim.io import check_name, check_output_file
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.params import BridgeParams

    outs = {k: None if getattr(args, k) is None else check_output_file(
        getattr(args, k), f'--{k}', force=args.force,
        suffixes={'out': ('.yaml', '.yml'), 'png': ('.png',)}.get(k))
        for k in ('json', 'out', 'png')}
    paths = []
    for text in args.recordings:
        p = check_name(text, 'RECORDING', utf8=False)
        if not p.exists():
            raise CliError(f'{plain(p)}: no such file or directory')
        paths.append(p)
    seen = {}
    for p in paths:
        key = file_identity(p)
        holder = next((r for r in paths if r is not p and r.is_dir() and inside(p, r)), None)
        if key in seen or holder is not None:  # its windows would be fitted twice
            also = '' if holder is None else f' (the bag {plain(holder)} holds it)'
            raise CliError(f'{plain(p)} is given twice{also}: give each recording once')
        seen[key] = 'RECORDING'
    config = check_name(args.config, '--config', utf8=False)
    seen.setdefault(file_identity(config), '--config')
    for flag, p in outs.items():
        if p is not None:
            key = file_identity(p)
            if key in seen:
                raise CliError(f'--{flag} {plain(p)} is the same file as {seen[key]}: '
                               'give each output its own path')
            bag = next((r for r in paths if r.is_dir() and inside(p, r)), None)
            if bag is not None:
                raise CliError(f'--{flag} {plain(p)} is inside the recording {plain(bag)}: '
                               'write outputs beside a bag, not into it')
            seen[key] = f'--{flag}'
    check_band(args)
    if args.window is not None:
        from bridge_sim.identification.ssi import MIN_PERIODS
        from bridge_sim.identification.window import DEFAULT_FMIN

        fmin = args.fmin if args.fmin is not None else DEFAULT_FMIN
        if args.window * fmin < MIN_PERIODS * (1 - 1e-9):
            raise CliError(f'--window {args.window:g} s holds {args.window * fmin:.3g} periods '
                           f'of the lowest frequency searched ({fmin:g} Hz); give --window '
                           f'{MIN_PERIODS / fmin:g} s at least (an hour a wind resolves the '
                           'damping), or a higher --fmin')
    design = load_params(config)
    try:
        free = _names(args.free)
    except ValueError:
        raise CliError('--free: give parameter names separated by commas') from None
    priors = _pairs(args.prior, '--prior') if args.prior else {}
    if free == tuple(DEFAULT_FREE.split(',')) and isinstance(design, BridgeParams):
        free, notes = default_free(design)  # a design's zero (eta_c = 0) is left fixed
        for note in notes:
            _say(f'note: {note}')
    try:
        free, _ = check_free(design, free, priors)
    except CalibrationError as exc:
        raise CliError(str(exc)) from None
    unfree = sorted(set(priors) - set(free) - set(NONLINEAR_ONLY))
    if unfree:
        raise CliError(f'--prior {", ".join(unfree)}: not in --free ({", ".join(free)}); a '
                       'prior is for a parameter that is fitted (or A3, A5: sampled in '
                       'the forecast)')
    winds = None
    if args.winds:
        try:
            winds = [float(u) for u in args.winds.split(',') if u.strip()]
        except ValueError:
            winds = []
        lo, hi = FORECAST_WIND_RANGE
        if not winds or not all(math.isfinite(u) and lo <= u <= hi for u in winds):
            raise CliError(f'--winds {plain(args.winds[:40])}: give winds in [{lo:g}, {hi:g}] '
                           'm/s separated by commas (the node refuses winds past '
                           f'{hi:g} m/s)')
        if len(winds) > MAX_FORECAST_WINDS:
            raise CliError(f'--winds: {len(winds)} winds, more than the '
                           f'{MAX_FORECAST_WINDS} a forecast takes (each costs every posterior '
                           'sample); give fewer')
    stations = _pairs(args.stations, '--stations') if args.stations else None
    if stations is not None:
        if len(stations) > MAX_STATIONS:
            raise CliError(f'--stations: {len(stations)} positions, more than the '
                           f'{MAX_STATIONS} channels a recording may have')
        try:
            stations = check_stations(stations, design.span, '--stations')
        except CalibrationError as exc:
            raise CliError(str(exc)) from None
    return paths, outs, design, free, priors, winds, stations


def _read(path, args, span):
    """(prepared Record, stations {name: m} or None) of one recording, as identify reads
    it; notes on stderr."""
    from bridge_sim.cli.identify import _progress as read_progress
    from bridge_sim.cli.identify_input import read_record

    rec, _custom, description = read_record(path, args, read_progress('read sensor messages'))
    stations = _recorded_stations(description, span)
    for note in rec.notes:
        _say(f'{plain(path)}: {note}')
    return rec, stations


def _recorded_stations(description, span: float) -> dict | None:
    """{sensor name: position [m]} from a recording's bridge/description, or None (a
    warning says why: unreadable, or a position outside the span: check_stations)."""
    if description is None:
        return None
    from bridge_sim.calibration.observations import CalibrationError, check_stations
    from bridge_sim.sim import description as D

    try:
        doc = D.parse(description)
    except D.DescriptionError as exc:
        _say(f'warning: {exc}; sensor positions unknown')
        return None
    out = {}
    for s in doc.get('sensors') or []:
        if isinstance(s, dict) and isinstance(s.get('name'), str) and \
                isinstance(s.get('position_m'), (int, float)) and \
                not isinstance(s.get('position_m'), bool):
            out[s['name']] = s['position_m']
    try:
        return check_stations(out, span, 'bridge/description') or None
    except CalibrationError as exc:
        _say(f'warning: {exc}; sensor positions unknown')
        return None


def _identify(path, rec, args):
    from bridge_sim.cli.identify import _progress as id_progress
    from bridge_sim.cli.identify_input import check_band, collapse_notes
    from bridge_sim.identification import identify_record
    from bridge_sim.identification.plan import wind_windows

    if rec.wind_time_s is None or not rec.wind_time_s.size:
        raise CliError(f'{plain(path)}: no wind record (a wind/speed topic or a '
                       f'{plain(args.wind_column)} column): calibrating needs the wind of each '
                       'window; give a recording with its wind')
    check_band(args, rec.fs, path)
    spans = None
    if args.window is None:
        spans, notes = wind_windows(rec)
        for note in notes:
            _say(f'{plain(path)}: {note}')
    total = len(spans) if spans is not None else \
        math.ceil(len(rec.time_s) / rec.fs / args.window)
    windows, notes = identify_record(rec, args.window, spans=spans,
                                     progress=id_progress('identified window')
                                     if total > 1 else None,
                                     fmin_hz=args.fmin, fmax_hz=args.fmax)
    for note in collapse_notes(notes):
        _say(f'{plain(path)}: {note}')
    return windows


def _table(cal) -> list:
    lines = ['parameter      design          calibrated +- std          post/prior  informed']
    ratio, informed = cal.information_ratio, cal.informed
    for n, (v, s) in cal.parameters.items():
        d = getattr(cal.design, n)
        verdict = 'yes' if informed[n] else 'no: the design value and its prior' \
            if ratio[n] >= 0.95 else 'weakly: mostly its prior'
        lines.append(f'  {n:<11} {d:<15.6g} {v:<13.6g} +- {s:<10.3g} {ratio[n]:>6.2f}     '
                     f'{verdict}')
    by_mode: dict = {}
    for m in cal.matches:
        by_mode.setdefault(m.mode, []).append(m)
    lines.append('model mode         f model [Hz]   identified windows   f resid   zeta resid'
                 '   MAC')
    for label, ms in by_mode.items():
        fr = sum(m.frequency_residual for m in ms) / len(ms)
        zr = sum(m.damping_residual for m in ms) / len(ms)
        macs = [m.mac for m in ms if m.mac is not None]
        mac = f'{min(macs):.2f}-{max(macs):.2f}' if macs else 'n/a'
        lines.append(f'  {label:<16} {ms[0].frequency_hz:<14.4f} {len(ms):<20d} '
                     f'{fr:+7.2f}   {zr:+7.2f}      {mac}')
    return lines


def main(args) -> int:
    from bridge_sim.calibration import CalibrationError, calibrate, observations_from_windows
    from bridge_sim.calibration.observations import MIN_SHAPE_CHANNELS, unit_scales
    from bridge_sim.identification import IdentificationError
    from bridge_sim.io import inputs_checked

    paths, outs, design, free, priors, winds, stations = _check_before_work(args)
    inputs_checked('calibrate')
    observations, used, rates = [], [], []
    for path in paths:
        try:
            rec, recorded = _read(path, args, design.span)
            windows = _identify(path, rec, args)
        except IdentificationError as exc:
            raise CliError(about(path, exc)) from None
        where = stations or recorded
        if stations is not None:
            stray = sorted(set(stations) - set(rec.channels))
            if stray:
                _say(f'{plain(path)}: --stations {", ".join(map(plain, stray))}: no such '
                     f'channel here (its channels: {", ".join(map(plain, rec.channels))}): '
                     'ignored')
        if where is None:
            _say(f'{plain(path)}: sensor positions unknown (none usable in a '
                 'bridge/description; --stations gives them): modes matched by frequency '
                 'alone')
        else:
            missing = [c for c in rec.channels if c not in where]
            placed = len(rec.channels) - len(missing)
            if missing:
                _say(f'{plain(path)}: no position for sensor(s) '
                     f'{", ".join(map(plain, missing))}: ' + (
                         f'left out of the mode shapes (MAC on the {placed} placed; their '
                         'data still identify the modes)' if placed >= MIN_SHAPE_CHANNELS
                         else 'modes matched by frequency alone'))
        scales = unit_scales(rec.channels)
        if scales:
            _say(f'{plain(path)}: shapes compared in m/s^2: ' + ', '.join(
                f'{plain(c)} x {k:.4g}' for c, k in scales.items())
                 + ' (the units in their names)')
        try:
            obs = observations_from_windows(windows, where)
        except CalibrationError as exc:  # a NaN wind, a NaN damping: name the recording
            raise CliError(f'{plain(path)}: {exc}; check its wind and sensors') from None
        if not obs:
            raise CliError(f'{plain(path)}: no identified mode with a wind in '
                           f'{len(windows)} window(s): nothing to calibrate on (see the '
                           'notes above)')
        print(f'{plain(path)}: {len(rec.channels)} channel(s) at {rec.fs:g} Hz, '
              f'{len(windows)} window(s), {len(obs)} identified mode(s) at winds '
              + ', '.join(f'{u:.1f}' for u in sorted({o.wind_m_per_s for o in obs}))
              + ' m/s')
        observations += obs
        used.append(str(path))
        rates.append(rec.fs)
    try:
        cal = calibrate(design, observations, free=free, priors=priors, progress=_progress)
        fc = cal.forecast(winds, samples=args.samples, progress=_progress)
    except CalibrationError as exc:
        raise CliError(str(exc)) from None
    print('\n'.join(_table(cal)))
    for m in cal.misfits:
        print(f'model misfit: {m.message}')
    for note in alias_notes(cal, rates):
        print(f'note: {note}')
    for note in cal.notes:
        print(f'note: {note}')
    print(fc.describe())
    from datetime import datetime

    stamp = datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')
    _write_outputs(outs, args, cal, fc, free, used, observations, stamp)
    return 0


def _write_outputs(outs, args, cal, fc, free, used, observations, stamp) -> None:
    """Every output's text made first (nothing written if one cannot be), then each
    written atomically, the plot first (the likeliest to fail: matplotlib, the largest
    file); a write that fails (a full disk) names the outputs already written."""
    from bridge_sim.errors import BridgeSimError
    from bridge_sim.io import atomic_output, finite_or_none, write_file_atomic

    texts = {}
    if outs['out']:
        from bridge_sim.io.bridge import bridge_text

        header = [f'Calibrated by bridge-sim calibrate on {stamp} from the design '
                  f'{plain(args.config)}',
                  f'free: {", ".join(free)}; records: ' + ', '.join(map(plain, used)),
                  f'{len(cal.matches)} identified modes in '
                  f'{len({(o.start_s, o.wind_m_per_s) for o in observations})} windows; '
                  'the estimates with their std are in the --json report']
        header += [f'{n} = {v:.6g} +- {s:.3g}' + ('' if cal.informed[n] else
                                                  ' (not informed: mostly its prior)')
                   for n, (v, s) in cal.parameters.items()]
        texts['out'] = bridge_text(cal.params, header)
    if outs['json']:
        doc = {'schema': 'bridge-sim-calibrate/1', 'date': stamp,
               'recordings': used, 'design': str(args.config),
               **fc.to_dict(),
               'calibration': cal.to_dict(),
               'observations': [o.to_dict() for o in observations]}
        texts['json'] = json.dumps(finite_or_none(doc), indent=1, allow_nan=False) + '\n'
    written = []
    for key in ('png', 'out', 'json'):
        if not outs[key]:
            continue
        try:
            if key == 'png':
                from bridge_sim.cli.calibrate_plot import plot

                with atomic_output(outs['png'], force=args.force, flag='--png') as tmp:
                    plot(tmp, cal, fc)
            else:
                write_file_atomic(outs[key], texts[key], force=args.force, flag=f'--{key}')
        except BridgeSimError as exc:
            if written:
                raise CliError(f'{exc}; already written: {", ".join(written)}') from None
            raise
        written.append(f'--{key} {plain(outs[key])}')


#: a folded model mode names an unmodelled one within this relative frequency: the
#: model's own error (0.5 %, FREQUENCY_MODEL_STD) twice; wider, the dense higher modes
#: match by chance (3 % put the case study's A4 folded at 5 Hz on a 0.88 Hz mode)
ALIAS_TOLERANCE = 0.01


def alias_notes(cal, rates) -> list:
    """A note for each mode the model lacks whose frequency is a model mode's between the
    Nyquist frequency of a recording and its rate, folded back (fs - f, within ALIAS_TOLERANCE): a
    logger without an anti-alias filter shows such a mode where the model has none (the
    first fold only: a mode past fs carries little energy, and matches by chance)."""
    from bridge_sim.calibration.model import MAX_MODES, model_modes, short_label
    from bridge_sim.calibration.observations import CalibrationError

    lacking = [m for m in cal.misfits if m.kind == 'unmodelled mode']
    if not lacking or not rates:
        return []
    try:
        modes = model_modes(cal.params, MAX_MODES)
    except CalibrationError:
        return []
    out = []
    for m in lacking:
        for fs in sorted(set(rates)):
            hits = [(k, mm.frequency_hz) for k, mm in modes.items()
                    if fs / 2 < mm.frequency_hz < fs and
                    abs((fs - mm.frequency_hz) / m.frequency_hz - 1) < ALIAS_TOLERANCE]
            if hits:
                k, f = hits[0]
                out.append(f"the mode at {m.frequency_hz:.4g} Hz may be the model's "
                           f'{short_label(k)} at {f:.4g} Hz folded back by the {fs:g} Hz '
                           f'sampling (above its Nyquist frequency {fs / 2:g} Hz): a logger '
                           'without an anti-alias filter; not a mode the model lacks')
                break
    return out
