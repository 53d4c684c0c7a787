"""Identify the bridge's modes from a recorded accelerometer: peaks and damping.

Reads the sensor_msgs/Imu topics (sensors/<name>/imu, linear_acceleration.z) of FILE (a
bag directory or .mcap file), or the columns of a CSV as 'bridge-sim identify' reads it
(same data rules: delimiters, ISO times, --time-column/--wind-column, dead channels
named and dropped, offsets removed, gaps kept as missing), computes the Welch PSD of
each sensor (Hann window, 50 % overlap, segments of --segment seconds), identifies the
most prominent peaks in [--fmin, --fmax] Hz (--fmax by default 0.4 x the sensor's rate,
as identify's: a 2 Hz record is read to 0.8 Hz, a 100 Hz one to 40 Hz), estimates the
damping of every peak by the half-power bandwidth, and prints them against the model's
natural frequencies and damping ratios (as 'bridge-sim analyze'): the structural
damping, and the total with the aerodynamic part at the recording's mean wind
(wind/speed) when the recording has it. The model is
the recording's own bridge description (its bridge/description topic; older bags:
custom_data 'bridge_sim.bridge') or --config; a recording with neither (a real bridge's)
gets its peaks only. A sensor of NaN or constant values is left out with one line naming
it, and so is one whose name carries another quantity's unit ('strain_ue', 'F [kN]');
NaN samples are filled by linear interpolation, with a line.

The frequency resolution is 1/segment: a damping ratio is only meaningful when the
half-power band (2 zeta f) spans several bins; such estimates are marked '(unresolved)'.

examples:
  bridge-sim spectrum recordings/monitoring1
  bridge-sim spectrum recordings/monitoring1 --sensor mid --segment 300
"""
from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

from bridge_sim.cli.identify_input import IMU_TYPE, _is_text, read_csv_sensors, read_sensors
from bridge_sim.errors import CliError
from bridge_sim.failures import USER_ERRORS
from bridge_sim.io.paths import plain

MODEL_MODES = 2  # first K antisymmetric and K symmetric modes


def _positive(text):
    """An argparse type: a finite number > 0 (``cli.common.real``)."""
    from bridge_sim.cli.common import real

    return real(0.0, None, lo_open=True)(text)


def add_arguments(parser) -> None:
    parser.add_argument('file', metavar='FILE',
                        help="bag directory or .mcap file, or a CSV as 'identify' reads it")
    parser.add_argument('--sensor', metavar='NAME', action='append', default=None,
                        help='sensor name (repeatable); default: every recorded sensor')
    parser.add_argument('--segment', metavar='S', type=_positive, default=None,
                        help='Welch segment length [s] (default: min(600, duration/4))')
    parser.add_argument('--fmin', metavar='HZ', type=_positive, default=0.1,
                        help='lowest frequency searched [Hz] (default 0.1)')
    parser.add_argument('--fmax', metavar='HZ', type=_positive, default=None,
                        help='highest frequency searched [Hz] (default: 0.4 x each '
                        "sensor's sampling rate, as identify's)")
    parser.add_argument('--peaks', metavar='K', type=int, default=4,
                        help='peaks reported per sensor (default 4)')
    parser.add_argument('--config', metavar='FILE', default=None,
                        help='bridge YAML file of the recorded bridge, for the model columns '
                        '(default: the bridge description in the recording; a recording '
                        'without one gets no model columns)')
    parser.add_argument('--time-column', metavar='NAME', default='time_s',
                        help='CSV: the time column, seconds or ISO 8601 (default time_s)')
    parser.add_argument('--wind-column', metavar='NAME', default='wind_m_per_s',
                        help='CSV: the anemometer column [m/s] (default wind_m_per_s)')


def _rate(stamps, name):
    if len(stamps) < 64:
        raise CliError(f'sensor {plain(name)}: {len(stamps)} samples; a spectrum needs at '
                             'least 64 (record longer)')
    from bridge_sim.identification.record import step_ns

    dt = np.diff(stamps)
    step = step_ns(stamps) / 1e9  # exact: the median integer-ns step (issue 31.5)
    if not step > 0 or np.max(np.abs(dt - step)) > 0.01 * step:
        raise CliError(f'sensor {plain(name)}: samples are not evenly spaced (median '
                             f'{step:g} s, worst {np.max(dt):g} s): a gap in the recording? '
                             'messages were lost')
    return 1e9 / step_ns(stamps)


def model_modes(params, mean_wind: float):
    """[(label, frequency Hz, structural zeta, total zeta at mean_wind)]."""
    from bridge_sim.physics.model.msm import analyse_modes

    rows = []
    for a in analyse_modes(params, MODEL_MODES):
        short = ('A' if a.mode.kind == 'antisymmetric' else 'S') + str(a.mode.n)
        total = math.nan
        if math.isfinite(mean_wind):
            u = params.u_from_U(mean_wind)
            total = -(a.d0 + a.d1 * u) / a.omega
        rows.append((short, a.frequency_hz, a.damping_ratio, total))
    return rows


FMAX_OF_RATE = 0.4  # the default band's top, a fraction of the rate (as identify's)
#: the fewest samples a Welch segment may hold (and its bin must be narrower than the band)
MIN_SEGMENT_SAMPLES = 16


def analyse_sensor(stamps, accel, name, segment=None, fmin=0.1, fmax=None, count=4):
    """(fs, segment_s, peaks) of one sensor; fmax None: FMAX_OF_RATE x its rate."""
    from bridge_sim.physics.observation.spectra import identify_peaks, welch_psd

    fs = _rate(stamps, name)
    if fmax is None:
        fmax = FMAX_OF_RATE * fs
        if not fmin < fmax:
            raise CliError(f'--fmin {fmin:g} Hz is not below {fmax:g} Hz, the default '
                           f'--fmax of sensor {plain(name)} (0.4 x its {fs:g} Hz rate): lower '
                           '--fmin')
    duration = len(stamps) / fs
    seg = min(600.0, duration / 4) if segment is None else segment
    if seg > duration:
        raise CliError(f'--segment {seg:g} s is longer than the record of sensor {plain(name)} '
                             f'({duration:.4g} s)')
    if fmax >= fs / 2:
        raise CliError(f'--fmax {fmax:g} Hz is not below the Nyquist frequency '
                             f'{fs / 2:g} Hz of sensor {plain(name)}')
    if seg * fs < MIN_SEGMENT_SAMPLES or 1 / seg >= fmax - fmin:
        # a segment of one sample or less has bins 10-1000 Hz wide: no peak in the band,
        # and the command exited 0 having analysed nothing
        raise CliError(f'--segment {seg:g} s holds {seg * fs:.3g} sample(s) of sensor '
                       f'{plain(name)} ({fs:g} Hz): its resolution {1 / seg:.3g} Hz does '
                       f'not resolve the band {fmin:g}-{fmax:g} Hz (at least '
                       f'{MIN_SEGMENT_SAMPLES} samples and a bin narrower than the band); '
                       'give a longer --segment')
    f, S = welch_psd(accel, fs, seg)
    return fs, seg, identify_peaks(f, S, fmin, fmax, count)


MATCH = 0.03  # a peak within 3 % of a model frequency is that mode's


def format_table(name, fs, seg, duration, peaks, model) -> str:
    lines = [f'sensor {plain(name)}: {duration:.0f} s at {fs:g} Hz, Welch segments {seg:g} s '
             f'(resolution {1 / seg:.4f} Hz)',
             f'  {"mode":<5} {"model f [Hz]":>12} {"peak f [Hz]":>12} {"diff":>7} '
             f'{"model zeta":>10} {"at wind":>8}  peak zeta']
    used = set()
    for label, fm, zs, zt in model:
        best = min(peaks, key=lambda p: abs(p.frequency - fm), default=None)
        zt_s = f'{100 * zt:.2f}%' if math.isfinite(zt) else '-'
        if best is None or abs(best.frequency - fm) > MATCH * fm:
            lines.append(f'  {label:<5} {fm:>12.4f} {"-":>12} {"":>7} {100 * zs:>9.2f}% '
                         f'{zt_s:>8}  not seen')
            continue
        used.add(id(best))
        zp = _peak_zeta(best)
        lines.append(f'  {label:<5} {fm:>12.4f} {best.frequency:>12.4f} '
                     f'{100 * (best.frequency / fm - 1):>+6.2f}% {100 * zs:>9.2f}% '
                     f'{zt_s:>8}  {zp}')
    for p in peaks:  # peaks no model mode explains: their half-power damping too
        if id(p) not in used:
            lines.append(f'  {"?":<5} {"":>12} {p.frequency:>12.4f} {"":>7} {"":>10} '
                         f'{"":>8}  {_peak_zeta(p)}')
    return '\n'.join(lines)


def _peak_zeta(p) -> str:
    if not math.isfinite(p.damping):
        return '- (no half-power band inside the spectrum)'
    text = f'{100 * p.damping:.2f}%'
    return text if p.resolved else text + ' (unresolved: band < 4 bins, an upper bound)'


def _usable(stamps, accel, name):
    """None, or why sensor ``name`` is left out (one line): NaN, constant."""
    finite = np.isfinite(accel)
    if not finite.any():
        return f'sensor {plain(name)}: no finite sample (all NaN): left out'
    if not finite.all():
        return None  # handled by the caller: NaN samples removed
    if np.std(accel) <= 1e-9 * max(1.0, abs(float(np.mean(accel)))):
        return (f'sensor {plain(name)}: constant at {np.mean(accel):.6g} m/s^2 '
                '(a dead sensor): left out')
    return None


def _recording_params(path, config, csv=False):
    """The model for the comparison: --config, else the recording's bridge/description
    (older bags: custom_data 'bridge_sim.bridge'), else None (a CSV has none)."""
    from bridge_sim.io.bridge import load_params

    if config:
        return load_params(config)
    if csv:
        return None
    from bridge_sim.cli.identify_input import recorded_description, recorded_params
    from msgs_adapter.mcap import MessageReader

    try:
        doc = recorded_description(pathlib.Path(path), prog='bridge-sim spectrum',
                                   fallback='no model columns')
        reader = MessageReader(path)
        custom = dict(reader.custom_data)
        next(reader, None)  # the metadata record of the bag's first file is read first
        for st in reader.states:
            custom.update({k: v for k, v in st.custom.items() if k not in custom})
    except USER_ERRORS:
        return None
    return recorded_params(doc, custom, 'bridge-sim spectrum')


def main(args) -> int:
    if args.fmax is not None and not args.fmin < args.fmax:
        raise CliError(f'--fmin {args.fmin:g} Hz must be below --fmax {args.fmax:g} Hz')
    if args.peaks < 1:
        raise CliError(f'--peaks {args.peaks}: must be >= 1')

    from bridge_sim.io import check_name, inputs_checked
    from msgs_adapter.mcap import read_messages

    csv = _is_text(check_name(args.file, 'FILE', utf8=False))  # length, NUL: first
    if not csv:
        read_messages(args.file)  # a missing, special or non-MCAP file fails before work
    if args.config:  # a bad bridge file fails now, not after reading the whole recording
        from bridge_sim.io.bridge import load_params

        load_params(args.config)
    inputs_checked('spectrum')

    def progress(n):
        print(f'  read {n} sensor messages', file=sys.stderr, flush=True)

    if csv:  # the data rules of identify (bridge_sim.identification.prepare)
        sensors, mean_wind = read_csv_sensors(args.file, args.sensor,
                                              time_column=args.time_column,
                                              wind_column=args.wind_column)
    else:
        sensors, mean_wind = read_sensors(args.file, args.sensor, progress)
    if not sensors:
        which = f' named {", ".join(args.sensor)}' if args.sensor else ''
        raise CliError(
            f'{args.file}: no {IMU_TYPE} sensor topics{which} (sensors/<name>/imu); the '
            'node publishes them when its sensors are on')
    params = _recording_params(args.file, args.config, csv)
    if params is None:
        print('no bridge description in the recording and no --config: peaks only, no '
              'model columns', file=sys.stderr)
        model = []
    else:
        model = model_modes(params, mean_wind)
    if math.isfinite(mean_wind):
        print(f'mean wind {mean_wind:.2f} m/s (wind/speed); "at wind" = structural + '
              'aerodynamic damping')
    from bridge_sim.identification.record import MAX_ABS_SAMPLE

    shown = 0
    for name in sorted(sensors):
        stamps, accel = sensors[name]
        huge = np.abs(np.where(np.isfinite(accel), accel, 0.0)) > MAX_ABS_SAMPLE
        if huge.any():  # not a reading in any unit: missing, before the Welch PSD
            print(f'sensor {plain(name)}: {int(huge.sum())} sample(s) beyond '
                  f'+-{MAX_ABS_SAMPLE:g}: not a reading in any unit, treated as missing',
                  file=sys.stderr)
            accel = np.where(huge, np.nan, accel)
        why = _usable(stamps, accel, name)
        if why is not None:
            print(why, file=sys.stderr)
            continue
        bad = ~np.isfinite(accel)
        if bad.any():
            print(f'sensor {plain(name)}: {int(bad.sum())} NaN sample(s) filled by linear '
                  'interpolation for the Welch PSD', file=sys.stderr)
            accel = np.interp(stamps, stamps[~bad], accel[~bad])
        try:
            fs, seg, peaks = analyse_sensor(stamps, accel, name, args.segment, args.fmin,
                                            args.fmax, args.peaks)
        except USER_ERRORS as exc:
            print(f'{exc}: left out', file=sys.stderr)
            continue
        shown += 1
        print(format_table(name, fs, seg, len(stamps) / fs, peaks, model))
    if not shown:
        raise CliError(f'{args.file}: no sensor could be analysed (see above)')
    return 0
