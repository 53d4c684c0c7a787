"""first:  bridge-sim demo --early-warning --step-hold 1200 --out /tmp/ew --no-rerun
        bridge-sim identify /tmp/ew/early-warning-*/
        (a bag of five wind steps in about 40 s, then its modes, the damping against the
        wind and the forecast critical wind: no option needed)

Identify the modes of a recording window by window and forecast the galloping wind.

RECORDING is an MCAP bag (directory or .mcap) with sensor_msgs/Imu topics
sensors/<name>/imu (linear_acceleration.z [m/s^2]) and optionally wind/speed
(std_msgs/Float64 [m/s]), or a CSV (any other file: ',', ';' or tab delimited, '#'
lines before the header skipped) with a time_s column [s, or ISO 8601 date-times], an
optional wind_m_per_s column [m/s] and one acceleration column per sensor [m/s^2; any
unit gives the same modes]; --time-column / --wind-column name other columns.

Windows: --window seconds each (a tail under half a window is left out), or, by default
with a recorded wind, one window per step of the mean wind (a change of more than 5 %
over 10 min; the first 10 min after a step, at most a sixth of it, left out; none
longer than 3600 s), or 1800 s windows where the wind does not step; without a wind,
the whole record.

Each window is identified by covariance-driven stochastic subspace
identification (SSI-cov, bridge_sim.identification): frequency, damping ratio and their
jackknife stds, shape at the sensors. Each window's mean wind comes from the recorded
wind. Modes are tracked across windows by frequency and shape (MAC); each track's
damping is fitted against the wind and extrapolated to zero: the forecast critical
wind with its 90 % band, the mode that gallops first and the margin from the highest
wind seen, or the reason why there is no forecast; and the warning: the lowest wind at
which any mode may reach zero damping at 90 % (a falling trend not yet significant
included), the mode it is on and why. A mode a window holds too few periods of for its
damping is named under-resolved (its std raised to the floor).

Data rules: NaN or constant channels are dropped (named), offsets and gravity removed,
gaps left out of the correlations, unsorted or repeated stamps fixed, uneven stamps
refused (or --resample'd); each is one line on stderr, and the rest of the data is used.

examples:
  bridge-sim identify recordings/hour --window 1200   # windows of 20 min
  bridge-sim identify bridge.csv --window 3600 --json out.json --png damping.png
  bridge-sim identify logger.txt --time-column Timestamp --wind-column U10 --fmax 5
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from bridge_sim.cli.identify_input import (
    add_recording_args,
    check_band,
    collapse_notes,
    read_record,
    recorded_params,
)
from bridge_sim.errors import CliError
from bridge_sim.io.output import json_text
from bridge_sim.io.paths import about, plain


def add_arguments(parser) -> None:
    parser.add_argument('recording', metavar='RECORDING', help='MCAP bag or CSV file')
    add_recording_args(parser)
    parser.add_argument('--json', metavar='OUT', default=None, help='write the JSON result')
    parser.add_argument('--csv', metavar='OUT', default=None,
                        help='write one row per window and mode')
    parser.add_argument('--png', metavar='OUT', default=None,
                        help='plot damping against wind with the fit and the forecast')
    parser.add_argument('--config', metavar='FILE', default=None,
                        help='bridge YAML of the recorded bridge, for the model line in the '
                        'PNG (default: the bridge description in the recording, if any)')
    parser.add_argument('--force', action='store_true', help='overwrite existing outputs')


def _progress(label, every_s: float = 0.5):
    """A progress report: at most one line per ``every_s`` seconds, and the last one (a
    plan of 100 000 short windows printed 100 000 lines)."""
    import time

    last = [-math.inf]

    def report(done, total=None):
        now = time.monotonic()
        if now - last[0] < every_s and not (total and done >= total):
            return
        last[0] = now
        tail = f'/{total}' if total else ''
        print(f'  {label} {done}{tail}', file=sys.stderr, flush=True)
    return report


def _model_lines(params):
    """[(label, zeta0, Uc)] of the model's first modes: zeta(U) = zeta0 (1 - U/Uc)."""
    from bridge_sim.physics.model.msm import analyse_modes

    rows = []
    for a in analyse_modes(params, 2):
        short = ('A' if a.mode.kind == 'antisymmetric' else 'S') + str(a.mode.n)
        uc = params.U_from_u(-a.d0 / a.d1) if a.d1 > 0 else math.inf
        rows.append((short, a.frequency_hz, a.damping_ratio, float(uc)))
    return rows


def _finite(x):
    return float(x) if math.isfinite(x) else None


def _params(args, custom, description, config=None):
    if config is not None:  # --config, loaded before the work
        return config
    return recorded_params(description, custom, 'bridge-sim identify')


def _check_before_work(args, outs, path):
    """What can be refused before any work (issue 31.7): one output path given twice, an
    output that is the recording, an empty band; --config is loaded here."""
    import os

    check_band(args)
    from bridge_sim.cli.common import file_identity, inside

    seen = {file_identity(path): 'RECORDING'}
    if args.config:
        seen.setdefault(file_identity(args.config), '--config')
    for flag, p in outs.items():
        if p is None:
            continue
        key = file_identity(p)
        if key in seen:
            raise CliError(f'--{flag} {plain(p)} is the same file as {seen[key]}: give '
                           'each output its own path')
        if os.path.isdir(path) and inside(p, path):
            raise CliError(f'--{flag} {plain(p)} is inside the recording {plain(path)}: '
                           'write outputs beside a bag, not into it')
        seen[key] = f'--{flag}'
    if args.config:
        from bridge_sim.io.bridge import load_params

        return load_params(args.config)
    return None


def _write(p: Path, text: str, args, flag: str) -> None:
    from bridge_sim.io import write_file_atomic

    write_file_atomic(p, text, force=args.force, flag=flag)


def main(args) -> int:
    from bridge_sim.identification import (
        IdentificationError,
        forecast,
        identify_record,
    )
    from bridge_sim.identification.plan import wind_windows
    from bridge_sim.io import check_output_file

    # every output checked before any work (bridge_sim.io: no links, no special files,
    # nothing overwritten without --force); written atomically at the end
    outs = {k: None if getattr(args, k) is None else check_output_file(
        getattr(args, k), f'--{k}', force=args.force,
        suffixes=('.png',) if k == 'png' else None) for k in ('json', 'csv', 'png')}
    from bridge_sim.io import check_name, inputs_checked

    path = check_name(args.recording, 'RECORDING', utf8=False)  # length, NUL
    if not path.exists():
        raise CliError(f'{path}: no such file or directory')
    config = _check_before_work(args, outs, path)
    inputs_checked('identify')
    try:
        rec, custom, description = read_record(path, args,
                                               _progress('read sensor messages'))
        for note in rec.notes:
            print(f'bridge-sim identify: {note}', file=sys.stderr)
        if rec.wind_time_s is None:
            print('bridge-sim identify: no wind record (wind/speed topic or wind_m_per_s '
                  'column): modes only, no forecast', file=sys.stderr)
        check_band(args, rec.fs)
        total = len(rec.time_s) / rec.fs
        spans = None
        if args.window is None and rec.wind_time_s is not None and rec.wind_time_s.size:
            spans, plan_notes = wind_windows(rec)  # windows that give a forecast
            for note in plan_notes:
                print(f'bridge-sim identify: {note}', file=sys.stderr)
        nwin = len(spans) if spans is not None else \
            1 if args.window is None else math.ceil(total / args.window)
        prog = _progress('identified window') if nwin > 1 else None
        windows, notes = identify_record(rec, args.window, spans=spans, progress=prog,
                                         fmin_hz=args.fmin, fmax_hz=args.fmax)
    except IdentificationError as exc:
        raise CliError(about(path, exc)) from None
    for note in collapse_notes(notes):
        print(f'bridge-sim identify: {note}', file=sys.stderr)
    if not any(w.modes for w in windows):  # nothing identified: not a success (31.7)
        why = 'every window was skipped' if not windows else \
            f'no mode in {len(windows)} window(s)'
        raise CliError(f'{plain(path)}: nothing identified ({why}; see the notes above): '
                       'give a longer --window, a band below the Nyquist frequency, or '
                       'check the channels')
    outlook = forecast(windows)
    names = ', '.join(map(plain, rec.channels))
    print(f'{plain(path)}: {len(rec.channels)} channel(s) ({names}) at '
          f'{rec.fs:g} Hz, {total:.0f} s, {len(windows)} window(s)')
    for w in windows:
        print(w.describe())
    fc = outlook.forecast
    print(outlook.describe())
    params = _params(args, custom, description, config)
    model = None if params is None else _model_lines(params)
    doc = {'recording': str(path), 'channels': list(rec.channels), 'fs_hz': rec.fs,
           'model': None if model is None else [
               {'mode': lab, 'frequency_hz': f, 'damping_ratio_calm': z0,
                'critical_wind_m_per_s': _finite(uc)} for lab, f, z0, uc in model],
           'windows': [w.to_dict() for w in windows],
           'forecast': None if fc is None else fc.to_dict(),
           'forecast_reason': outlook.reason,
           'cautions': [c.to_dict() for c in outlook.cautions],
           'governing': None if outlook.governing is None else outlook.governing.to_dict(),
           'tracks': [t.to_dict() for t in outlook.tracks],
           'trends': [t.to_dict() for t in outlook.trends],
           'notes': list(rec.notes) + list(notes)}
    if outs['json']:
        _write(outs['json'], json_text(doc, indent=1) + '\n', args, '--json')
    if outs['csv']:
        lines = ['start_s,end_s,wind_m_per_s,frequency_hz,frequency_std_hz,damping_ratio,'
                 'damping_ratio_std']
        for w in windows:
            for m in w.modes:
                u = '' if w.wind_m_per_s is None else repr(w.wind_m_per_s)
                lines.append(f'{w.start_s!r},{w.end_s!r},{u},{m.frequency_hz!r},'
                             f'{m.frequency_std_hz!r},{m.damping_ratio!r},'
                             f'{m.damping_ratio_std!r}')
        _write(outs['csv'], '\n'.join(lines) + '\n', args, '--csv')
    if outs['png']:
        from bridge_sim.cli.identify_plot import plot
        from bridge_sim.io import atomic_output

        with atomic_output(outs['png'], force=args.force, flag='--png') as tmp:
            plot(tmp, outlook, model)
    return 0
