"""Identification of one window, and of a whole record window by window."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import IdentificationError
from .record import Record
from .ssi import (
    MAX_REFS,
    MAX_ROWS,
    Diagram,
    Mode,
    check_window,
    correlations,
    default_block_rows,
    default_fmax,
    finite_record_bias,
    jackknife,
    pick_references,
    real_shape,
    select_modes,
    stabilisation_diagram,
)
from .times import span

DEFAULT_FMIN = 0.1  # Hz
DEFAULT_ORDER = 60
#: a channel with fewer samples present than this fraction of a window is left out there
#: (the correlations skip missing samples, so scattered losses only cost pairs)
MIN_PRESENT = 0.1
#: a decimated sample needs this fraction of its filter's weight in present samples,
#: relative to the channel's mean presence (so scattered losses keep every sample)
MIN_WEIGHT = 0.5
#: an under-resolved mode's damping std is at least this times the Cramer-Rao bound
#: sqrt(zeta' / (omega T)) of a damping from T seconds (docs/identification.md, "The
#: floor"), zeta' = max(zeta, UNDER_RESOLVED_DECAYS / (omega T)): measured on such modes
#: (0.108, 0.3 and 0.6 Hz in 1800 and 3600 s windows, 1.5-14 correlation times, 20
#: records each) the error scatters 0.8-1.9x that bound (mostly 1.0-1.6x) and the
#: jackknife's own std understates it (error / std: rms 1.3-2.9), with no mean error
#: beyond 2 standard errors
UNDER_RESOLVED_STD = 1.5
#: ... with the damping taken at least this many correlation times 1/(zeta omega) in the
#: window, so a damping read near zero does not get a std near zero (measured at 1.5
#: correlation times: scatter 1.2-2.4 / (omega T))
UNDER_RESOLVED_DECAYS = 2.0
NEAR_FMIN = 1.1     # a mode below this times fmin gets a note


@dataclass(frozen=True)
class WindowResult:
    """Modes of one window [start_s, end_s) and its mean wind (None: not measured)."""

    start_s: float
    end_s: float
    wind_m_per_s: float | None
    modes: tuple
    notes: tuple = ()
    diagram: Diagram | None = field(default=None, repr=False, compare=False)
    under_resolved: tuple = ()  # frequencies [Hz] of the modes too few periods resolve

    def to_dict(self) -> dict:
        return {'start_s': self.start_s, 'end_s': self.end_s,
                'wind_m_per_s': self.wind_m_per_s,
                'modes': [m.to_dict() for m in self.modes], 'notes': list(self.notes),
                'under_resolved_hz': list(self.under_resolved)}

    def describe(self, detail: bool = True) -> str:
        """The window as text: a heading and a line a mode (frequency, damping, their
        std) with ``detail``, else one line."""
        wind = 'no wind' if self.wind_m_per_s is None else f'{self.wind_m_per_s:.2f} m/s'
        head = f'window {span(self.start_s, self.end_s, 0)}, {wind}:'
        if not detail:
            modes = ', '.join(f'{m.frequency_hz:.4f} Hz zeta {m.damping_ratio:.4f}'
                              for m in self.modes) or 'no stable mode'
            wind = 'no wind' if self.wind_m_per_s is None else f'wind {wind}'
            return f'window {span(self.start_s, self.end_s, 0)}, {wind}: {modes}'
        return '\n'.join([head] + [
            f'  {m.frequency_hz:8.4f} Hz +- {m.frequency_std_hz:.4f}   damping '
            f'{100 * m.damping_ratio:.3f} % +- {100 * m.damping_ratio_std:.3f}'
            for m in self.modes])


def periods_needed(damping_ratio: float, blocks: int = 10) -> float:
    """Periods a window must hold to resolve a mode's damping: blocks / (2 pi zeta), i.e.
    each of the jackknife's blocks at least one correlation time 1/(zeta omega) long
    (the jackknife and the correlation estimate assume blocks nearly independent). The
    Cramer-Rao bound sqrt(zeta / (omega T)) of the damping's relative std is then
    1/sqrt(blocks), 32 % with 10 blocks. Infinite for a damping <= 0."""
    return blocks / (2 * math.pi * damping_ratio) if damping_ratio > 0 else math.inf


def under_resolved_std(damping_ratio: float, std: float, frequency_hz: float,
                       duration_s: float) -> float:
    """An under-resolved mode's damping std: at least UNDER_RESOLVED_STD times the
    Cramer-Rao bound sqrt(zeta' / (omega T)), zeta' = max(zeta, UNDER_RESOLVED_DECAYS /
    (omega T)); the jackknife's ``std`` when larger."""
    wt = 2 * math.pi * frequency_hz * duration_s
    z = max(damping_ratio, UNDER_RESOLVED_DECAYS / wt)
    return max(std, UNDER_RESOLVED_STD * math.sqrt(z / wt))


def _resolve(modes, duration_s: float, blocks: int, start_s: float, end_s: float):
    """(modes, under-resolved frequencies, notes): a mode with fewer periods in the window
    than ``periods_needed`` (at its damping less one jackknife std) gets a note and a
    damping std of at least ``under_resolved_std``."""
    out, under, notes = [], [], []
    for m in modes:
        periods = m.frequency_hz * duration_s
        # judged on the damping one std lower: a damping read too high must not pass for
        # resolved
        need = periods_needed(m.damping_ratio - m.damping_ratio_std, blocks)
        if periods >= need:
            out.append(m)
            continue
        std = under_resolved_std(m.damping_ratio, m.damping_ratio_std, m.frequency_hz,
                                 duration_s)
        out.append(replace(m, damping_ratio_std=float(std)))
        under.append(m.frequency_hz)
        limit = blocks / (2 * math.pi * periods)  # the lowest damping this window resolves
        seen = f'{100 * m.damping_ratio:.2g} +- {100 * m.damping_ratio_std:.2g} %'
        why = (f'its damping {seen} cannot be told from zero, and its {periods:.0f} '
               f'periods here resolve a damping of {100 * limit:.2g} % or more'
               if math.isinf(need) else
               f'{periods:.0f} periods, {need:.0f} needed for its damping {seen}')
        notes.append(f'window {span(start_s, end_s)}: mode {m.frequency_hz:.4g} Hz is '
                     f'under-resolved: {why} (each of the {blocks} blocks shorter than '
                     'its correlation time 1/(zeta omega)); its damping std is '
                     f'{100 * std:.2g} %, at least {UNDER_RESOLVED_STD:g}x the '
                     'Cramer-Rao bound sqrt(zeta / (omega T)) (the scatter measured on '
                     'such modes); a longer window resolves it')
    return tuple(out), tuple(under), notes


def _detrend(acc: np.ndarray) -> np.ndarray:
    """Remove each channel's least-squares line (offset, gravity, a slow drift), NaN-aware."""
    n = acc.shape[0]
    t = np.linspace(-1.0, 1.0, n)
    out = np.empty_like(acc)
    for j in range(acc.shape[1]):
        x = acc[:, j]
        ok = np.isfinite(x)
        tt, xx = t[ok], x[ok]
        slope = np.dot(tt - tt.mean(), xx - xx.mean()) / max(np.dot(tt - tt.mean(),
                                                                    tt - tt.mean()), 1e-300)
        out[:, j] = x - xx.mean() - slope * (t - tt.mean())
    return out


def _decimate(acc: np.ndarray, q: int) -> np.ndarray:
    """Anti-aliased decimation by q (zero-phase FIR), tolerant of gaps.

    Missing samples (NaN), however many, as best-effort messages dropped under load
    are, are filtered by normalised convolution: the zero-filled signal and its mask go
    through the same filter and the first is divided by the second. A decimated sample
    whose filter holds less than MIN_WEIGHT of the channel's mean presence (a gap about
    as long as the filter) stays NaN. The broadband content a lost sample took with it
    is not restored: it comes back as white noise in the band, about (1 - p) / (p q) of
    the signal's variance with a fraction p present (measured: 0.3 of the std at 60 %
    lost, q = 10, on a record as white above its modes as buffeting is)."""
    from scipy.signal import decimate

    bad = ~np.isfinite(acc)
    y = decimate(np.where(bad, 0.0, acc), q, ftype='fir', zero_phase=True, axis=0)
    if bad.any():
        w = decimate((~bad).astype(float), q, ftype='fir', zero_phase=True, axis=0)
        floor = MIN_WEIGHT * (~bad).mean(axis=0)
        with np.errstate(divide='ignore', invalid='ignore'):
            y = np.where((w >= floor) & (w > 0), y / w, np.nan)
    return y


def default_fmin(duration_s: float, fs: float, blocks: int = 10) -> float:
    """The default lowest frequency searched: DEFAULT_FMIN (0.1 Hz), or higher where the
    window is too short for it: the lowest fmin whose lags (spanning a period of fmin)
    fit ``blocks`` blocks of 4 x 2i lags (``ssi.check_window``), 4 blocks / (T - 8
    blocks / fs), about 40 periods of fmin with 10 blocks. Never lower than 0.1 Hz: on
    synthetic records (8 channels, 5 Hz, modes 0.35-1.3 Hz) a lower fmin, as 360 periods
    of a 3 h window (0.033 Hz) or 0.056-0.07 Hz in 1 h, added noise modes (5 in 4
    windows at 3 h, 2-4 in 6 at 1 h; none at 0.1 Hz); a mode below it needs --fmin."""
    room = duration_s - 8 * blocks / fs
    if not room > 0:
        return DEFAULT_FMIN
    return max(DEFAULT_FMIN, 4 * blocks / room)


def identify_window(acc, fs: float, *, channels=None,
                    fmin_hz: float | None = DEFAULT_FMIN,
                    fmax_hz: float | None = None, block_rows: int | None = None,
                    max_order: int = DEFAULT_ORDER, blocks: int = 10,
                    min_fraction: float = 0.25, start_s: float = 0.0,
                    wind_m_per_s: float | None = None,
                    references: int = MAX_REFS, _low_edge: bool = True,
                    _fmin_note: bool = True) -> WindowResult:
    """SSI-cov modes of one window of evenly sampled accelerations.

    Parameters
    ----------
    acc : array, shape (n, k) [m/s^2]; NaN = missing sample. Each channel's linear trend
        (offset, gravity) is removed here.
    fs : sampling rate [Hz].
    channels : k names (default 'ch0', ...).
    fmin_hz, fmax_hz : band searched [Hz]; fmin None: ``default_fmin`` of the window (0.1
        Hz, higher for a window too short for it); fmax default 0.4 fs. Where the lags could not
        span half a period of fmin up to 0.4 fs (``ssi.default_fmax``: 3.96 Hz at fmin
        0.1 Hz with 8 references), the default band is identified in two parts, each
        with lags that fit it: fmin to that top (decimated), and that top to 0.4 fs (at
        the native rate); the modes are merged and a note says so. A record sampled
        above 5 fmax is decimated first (zero-phase FIR), as the lags then span longer.
    block_rows : i of the Toeplitz matrix (default: lags spanning a period of fmin, and
        at least (max_order / 2 + r) / r rows with r references, so a high narrow band
        still reaches half of max_order).
    max_order : highest model order of the stabilisation diagram (even orders from 2).
    blocks : number of blocks for the correlation estimate and the jackknife.
    min_fraction : a mode is stable at this fraction of the orders at least.
    references : with more channels than this, the correlations are taken against this
        many reference channels (``ssi.pick_references``; a note names them).

    A mode the window holds too few periods of for its damping (``periods_needed``) is
    named in WindowResult.under_resolved, with a note, and its damping std is raised to
    ``under_resolved_std`` (1.5x the Cramer-Rao bound, the scatter measured); a mode
    within 10 % above fmin gets a note (poles below fmin are not searched).

    Returns a WindowResult (end_s = start_s + n / fs); raises IdentificationError when the
    window cannot be identified (too short, no channel).
    """
    acc = np.asarray(acc, float)
    if acc.ndim == 1:
        acc = acc[:, None]
    n, k = acc.shape
    if not (math.isfinite(fs) and fs > 0):
        raise IdentificationError(f'fs = {fs!r} Hz: must be a finite number > 0')
    channels = tuple(channels) if channels is not None else tuple(f'ch{j}' for j in range(k))
    notes = []
    if fmin_hz is None:
        fmin_hz = default_fmin(n / fs, fs, blocks)
        if fmin_hz > DEFAULT_FMIN and _fmin_note:  # (identify_record: one note for all)
            notes.append(f'window {span(start_s, start_s + n / fs)}: too short for '
                         f'{DEFAULT_FMIN:g} Hz: the band starts at {fmin_hz:.3g} Hz (give a '
                         'longer window to search lower)')
    if not (isinstance(references, int) and references >= 1):
        raise IdentificationError(f'references = {references!r}: must be an integer >= 1')
    fmax = float(fmax_hz) if fmax_hz is not None else \
        default_fmax(fs, fmin_hz, min(references, k)) if fmin_hz > 0 else 0.4 * fs
    if fmax_hz is None and fmax < 0.4 * fs * (1 - 1e-9) and math.isfinite(fs):
        return _two_bands(acc, fs, fmax, channels=channels, fmin_hz=fmin_hz,
                          block_rows=block_rows, max_order=max_order, blocks=blocks,
                          min_fraction=min_fraction, start_s=start_s,
                          wind_m_per_s=wind_m_per_s, references=references)
    if not 0 < fmin_hz < fmax < fs / 2:
        raise IdentificationError(f'band {fmin_hz:g}-{fmax:g} Hz must lie inside 0 - '
                                  f'{fs / 2:g} Hz (the Nyquist frequency)')
    end_s = start_s + n / fs
    present = np.isfinite(acc).mean(axis=0) if n else np.zeros(k)
    usable = [j for j in range(k) if present[j] >= MIN_PRESENT
              and np.nanstd(acc[:, j]) > 0]
    if len(usable) < k:
        dropped = [channels[j] for j in range(k) if j not in usable]
        notes.append(f'window {span(start_s, end_s)}: channel(s) {", ".join(dropped)} '
                     'mostly missing or constant here: left out')
        acc, channels = acc[:, usable], tuple(channels[j] for j in usable)
        k = len(usable)
    if k == 0:
        raise IdentificationError(
            f'window {span(start_s, end_s)}: no usable channel (each needs at least '
            f'{100 * MIN_PRESENT:g} % of its samples, not constant)')
    lost = [f'{channels[i]} {100 * (1 - present[j]):.0f} %' for i, j in enumerate(usable)
            if present[j] < 0.9]
    if lost:
        notes.append(f'window {span(start_s, end_s)}: samples missing ({", ".join(lost)}): '
                     'the gaps are skipped')
    x = _detrend(acc)
    fs_eff = fs
    q = int(fs // (5 * fmax))
    if q >= 2:
        x = _decimate(x, q)
        fs_eff = fs / q
    refs = pick_references(x, references)
    r = len(refs)
    if r < k:
        notes.append(f'window {span(start_s, end_s)}: {k} channels, correlations '
                     f'against {r} references ({", ".join(channels[j] for j in refs)})')
    # lags spanning a period of fmin, and rows enough for half of max_order at least: a
    # band high above the rate's bottom (--fmin 4 at 100 Hz, one channel: 13 rows, orders
    # to 12) gave too few orders for any mode to be stable (issue 27.10)
    i = block_rows or max(default_block_rows(fs_eff, fmin_hz, r),
                          min(-(-(int(max_order) // 2 + r) // r), MAX_ROWS // r))
    check_window(x.shape[0], fs_eff, fmin_hz, i, blocks)
    corr = correlations(x, 2 * i - 1, blocks, refs)
    top = min(int(max_order), i * r - r)
    orders = range(2, top + 1, 2)
    diagram = stabilisation_diagram(corr.mean(), fs_eff, i, orders, fmin_hz, fmax)
    picks = select_modes(diagram, min_fraction)
    # the data the correlations had [s] (the lag-0 pairs of the reference channels):
    # missing samples shorten it, and with it the finite-record bias grows
    data_s = float(np.median(np.diagonal(corr.counts[:, 0].sum(axis=0)[refs])) / fs_eff)
    stds = jackknife(corr, fs_eff, diagram, picks, data_s)
    modes = tuple(Mode(float(p.frequency_hz),
                       float(p.damping_ratio - finite_record_bias(p.frequency_hz, data_s)),
                       fs_, zs, tuple(float(v) for v in real_shape(p.shape)),
                       channels, int(np.median(p.orders)), int(p.seen))
                  for p, (fs_, zs) in zip(picks, stds))
    if not modes:
        notes.append(f'window {span(start_s, end_s)}: no stable mode in '
                     f'{fmin_hz:g}-{fmax:g} Hz')
    modes, under, more = _resolve(modes, n / fs, blocks, start_s, end_s)
    near = [m.frequency_hz for m in modes if m.frequency_hz < NEAR_FMIN * fmin_hz] \
        if _low_edge else []  # (the upper part of two bands starts at the split)
    if near:
        notes.append(f'window {span(start_s, end_s)}: mode(s) '
                     f'{", ".join(f"{f:.4g}" for f in near)} Hz within '
                     f'{100 * (NEAR_FMIN - 1):.0f} % of the lowest frequency searched '
                     f'({fmin_hz:g} Hz): poles below it are not searched; a lower fmin checks it')
    return WindowResult(float(start_s), float(end_s), wind_m_per_s, modes,
                        tuple(notes + more), diagram, under)


def _two_bands(acc, fs: float, split: float, *, fmin_hz: float, start_s: float, **kw):
    """The default band in two parts (see ``identify_window``): [fmin, split] with lags
    spanning half a period of fmin, and [split, 0.4 fs] at the native rate; a mode found
    in both (within 1 % at the split) is kept once, from the lower band."""
    low = identify_window(acc, fs, fmin_hz=fmin_hz, fmax_hz=split, start_s=start_s, **kw)
    top = 0.4 * fs
    note = (f'window {span(start_s, low.end_s)}: the default band {fmin_hz:g}-'
            f'{top:.3g} Hz identified in two parts, {fmin_hz:g}-{split:.3g} Hz and '
            f'{split:.3g}-{top:.3g} Hz, each with lags that fit it')
    try:
        high = identify_window(acc, fs, fmin_hz=split, fmax_hz=top, start_s=start_s,
                               _low_edge=False, **kw)
    except IdentificationError as exc:  # e.g. too short for the upper band's lags
        return WindowResult(low.start_s, low.end_s, low.wind_m_per_s, low.modes,
                            low.notes + (f'{note}; the upper part failed: {exc}',),
                            low.diagram, low.under_resolved)
    modes = list(low.modes) + [m for m in high.modes if not any(
        abs(m.frequency_hz / n.frequency_hz - 1) < 0.01 for n in low.modes)]
    notes = tuple(dict.fromkeys(low.notes + high.notes + (note,)))
    kept = {m.frequency_hz for m in modes}
    under = tuple(f for f in low.under_resolved + high.under_resolved if f in kept)
    return WindowResult(low.start_s, low.end_s, low.wind_m_per_s,
                        tuple(sorted(modes, key=lambda m: m.frequency_hz)), notes,
                        low.diagram, under)


def identify_record(record: Record, window_s: float | None = None, *,
                    spans=None, progress: Callable[[int, int], None] | None = None,
                    **options) -> tuple[list, list]:
    """Identify a ``prepare``d record in consecutive windows of window_s seconds (default:
    the whole record; a tail shorter than the window is kept or dropped by
    ``plan.fixed_windows``' rule, with a note) or in the given ``spans`` ((first, end)
    sample ranges, e.g. ``plan.wind_windows``). Returns (windows, notes): a window that
    cannot be identified (too short) is left out with one note line; the others are
    used. ``options`` go to ``identify_window``; progress(done, total) is called after
    each window."""
    from .plan import fixed_windows

    if not math.isfinite(record.fs):
        raise IdentificationError('the record is not prepared: call prepare(record) first')
    n = len(record.time_s)
    notes, out = [], []
    if spans is None:
        spans, notes = ([(0, n)], []) if window_s is None else \
            fixed_windows(n, record.fs, window_s,
                          record.origin_s + float(record.time_s[0]) if n else 0.0)
    o = record.origin_s  # the user's time origin: added to what is shown only
    raised = []  # the default fmin of each window too short for DEFAULT_FMIN [Hz]
    own_fmin = options.get('fmin_hz') is None
    blocks = options.get('blocks', 10)
    for w, (a, b) in enumerate(spans):
        t0 = float(record.time_s[a])
        t1 = t0 + (b - a) / record.fs
        wind = record.mean_wind(t0, t1)
        if own_fmin:
            f = default_fmin((b - a) / record.fs, record.fs, blocks)
            if f > DEFAULT_FMIN:
                raised.append(f)
        try:
            res = identify_window(record.acc[a:b], record.fs, channels=record.channels,
                                  start_s=o + t0, wind_m_per_s=wind, _fmin_note=False,
                                  **options)
        except IdentificationError as exc:
            notes.append(f'window {span(o + t0, o + t1)} skipped: {exc}')
        else:
            if record.wind_time_s is not None and wind is None:
                notes.append(f'window {span(o + t0, o + t1)}: no wind reading (its modes are '
                             'kept, it does not enter the forecast)')
            notes.extend(res.notes)
            out.append(res)
        if progress is not None:
            progress(w + 1, len(spans))
    if raised:
        notes.insert(0, fmin_raised_note(raised, len(spans), record.fs, blocks))
    return out, notes


def fmin_raised_note(raised, total: int, fs: float, blocks: int = 10) -> str:
    """One note for the windows too short for DEFAULT_FMIN (their default fmins
    ``raised`` [Hz], of ``total`` windows): how many, where their band starts, and the
    window that searches from DEFAULT_FMIN (``default_fmin`` solved for the duration)."""
    lo, hi = min(raised), max(raised)
    starts = f'{lo:.3g} Hz' if f'{lo:.3g}' == f'{hi:.3g}' else f'{lo:.3g}-{hi:.3g} Hz'
    need = 4 * blocks / DEFAULT_FMIN + 8 * blocks / fs
    which = 'the window is' if total == 1 else \
        f'all {total} windows are' if len(raised) == total else \
        f'{len(raised)} of {total} windows are'
    return (f'{which} too short for {DEFAULT_FMIN:g} Hz: the band starts at {starts} (a '
            f'window of {need:.0f} s or more searches from {DEFAULT_FMIN:g} Hz)')
