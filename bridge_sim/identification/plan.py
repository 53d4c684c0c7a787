"""How a record is cut into identification windows: fixed lengths, or at the wind's steps.

``fixed_windows(n, fs, window_s)``: consecutive windows of window_s; a tail shorter than
the window is kept when it holds at least ``MIN_TAIL`` (half) of a window (its damping
then counts in the forecast by its length: the weights' stds grow as 1/sqrt(T),
``forecast.smoothed_stds``) and dropped otherwise; either way a note says so. A short
tail's damping is the least certain of all (the issue saw +576 % on a 570 s tail).

``wind_windows(record)``: the default of ``bridge-sim identify`` when the record has a
wind and no ``--window`` is given, so that a newcomer gets a forecast:

1. the wind held between readings is averaged over blocks of ``BLOCK_S`` (300 s); the
   wind changes at a block where the mean of the 2 blocks after it differs from the
   mean of the 2 before by more than ``STEP_TOL`` (5 %, at least 0.5 m/s: 2.4 times the
   scatter of the difference of two 600 s means of turbulent wind, 0.42 m/s at 20 m/s
   with I_u 0.1 and L_u 150 m; a false change only splits a window), at the largest
   such difference within 2 blocks; the change is put at the best split of the four
   blocks around it (least squares on the held wind), so a step lands on its reading;
2. a piece shorter than ``MIN_PIECE_S`` (600 s) joins the one before it (the first, the
   one after); after each change the first ``SETTLE_S`` (600 s, at most a sixth of the
   piece) is left out: the response settling to the new wind (the early-warning demo's
   monitor leaves out the same 10 of 60 minutes);
3. a piece longer than ``MAX_WINDOW_S`` (3600 s) is cut into equal windows no longer;
4. while there are fewer than 3 windows (a trend needs 3) at two winds or more, the
   longest is halved, if the halves hold ``MIN_PIECE_S`` each.

A record whose wind never steps gets windows of ``DEFAULT_WINDOW_S`` (1800 s) by the
same cut. Every window is a (first, end) sample range; notes say what was done.
"""
from __future__ import annotations

import math

import numpy as np

MIN_TAIL = 0.5          # of a window: a shorter tail is dropped
BLOCK_S = 300.0
SIDE = 2                # blocks each side of a change compared
STEP_TOL = 0.05         # relative change of the mean wind that starts a new piece
STEP_TOL_MIN = 0.5      # m/s
MIN_PIECE_S = 600.0
SETTLE_S = 600.0
MAX_WINDOW_S = 3600.0
DEFAULT_WINDOW_S = 1800.0
MIN_WINDOWS = 3
#: the fewest samples a window is cut to: fewer never identify (``ssi.check_window``: 10
#: blocks of 4 x 2 lags at least), so a plan of shorter windows would only skip each one
#: with a note: a record stamped 1e6 s apart (or in microseconds read as seconds) made a
#: plan of 1.3 million windows of one sample each (a hang, a million lines)
MIN_WINDOW_SAMPLES = 80


def fixed_windows(n: int, fs: float, window_s: float,
                  t0: float = 0.0) -> tuple[list, list]:
    """([(a, b)] sample ranges of consecutive windows of window_s, notes): the tail rule
    of the module's docstring (t0 [s]: the first sample's time, for the notes)."""
    per = int(round(window_s * fs))
    if per < MIN_WINDOW_SAMPLES and n > per:
        from .errors import IdentificationError

        raise IdentificationError(
            f'a window of {window_s:g} s holds {per} sample(s) at {fs:.6g} Hz; a window '
            f'needs at least {MIN_WINDOW_SAMPLES} ({MIN_WINDOW_SAMPLES / fs:.6g} s): give '
            'a longer --window')
    spans = [(a, min(a + per, n)) for a in range(0, n, per)]
    notes = []
    if len(spans) > 1 and spans[-1][1] - spans[-1][0] < per:
        a, b = spans[-1]
        frac = (b - a) / per
        where = f'window {t0 + a / fs:.6g}-{t0 + b / fs:.6g} s'
        if frac < MIN_TAIL:
            spans.pop()
            notes.append(f'{where} left out: a tail of {100 * frac:.0f} % of a window '
                         f'(under {100 * MIN_TAIL:.0f} %) gives the least certain damping')
        else:
            notes.append(f'{where}: a tail of {100 * frac:.0f} % of a window, kept; it '
                         'counts in the forecast by its length')
    return spans, notes


def _held_wind(record) -> np.ndarray:
    """The wind at each sample stamp (each reading held until the next; NaN before the
    first)."""
    u = np.full(len(record.time_s), np.nan)
    if record.wind_time_s is None or record.wind_time_s.size == 0:
        return u
    i = np.searchsorted(record.wind_time_s, record.time_s, side='right') - 1
    ok = i >= 0
    u[ok] = record.wind_m_per_s[i[ok]]
    return u


def _best_split(u: np.ndarray) -> int:
    """The index that splits u (no NaN) into two pieces of least squared deviation."""
    n = len(u)
    if n < 2:
        return n
    c1, c2 = np.cumsum(u), np.cumsum(u * u)
    k = np.arange(1, n)
    left = c2[k - 1] - c1[k - 1] ** 2 / k
    right = (c2[-1] - c2[k - 1]) - (c1[-1] - c1[k - 1]) ** 2 / (n - k)
    return int(k[np.argmin(left + right)])


def _mean(v) -> float:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def _pieces(u: np.ndarray, fs: float) -> list:
    """Sample ranges of constant mean wind (step 1 of the module's docstring): a change
    at block k where the mean of the ``SIDE`` blocks after it differs from the mean of
    the SIDE blocks before it by more than the tolerance, the largest such difference
    within SIDE blocks (a step gives one peak; a ramp steep enough, a change every SIDE
    blocks); each change put at the best split of the held wind within SIDE blocks of it."""
    n = len(u)
    blk = max(1, int(round(BLOCK_S * fs)))
    edges = list(range(0, n, blk)) + [n]
    means = [_mean(u[a:b]) for a, b in zip(edges[:-1], edges[1:])]
    K = len(means)
    score = np.zeros(K)
    for k in range(1, K):
        left, right = _mean(means[max(0, k - SIDE):k]), _mean(means[k:k + SIDE])
        if math.isnan(left) or math.isnan(right):
            score[k] = math.inf if math.isnan(left) != math.isnan(right) else 0.0
        else:
            tol = max(STEP_TOL_MIN, STEP_TOL * abs(left))
            score[k] = abs(right - left) / tol
    changes = []
    for k in sorted(range(1, K), key=lambda j: -score[j]):
        if score[k] > 1 and all(abs(k - c) >= SIDE for c in changes):
            changes.append(k)
    cuts = [0]
    for k in sorted(changes):
        a, b = edges[max(k - SIDE, 0)], edges[min(k + SIDE, K)]
        seg = u[a:b]
        cut = a + _best_split(seg) if np.isfinite(seg).all() else edges[k]
        cuts.append(max(cut, cuts[-1] + 1))
    cuts.append(n)
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def wind_windows(record) -> tuple[list, list]:
    """([(a, b)] sample ranges, notes): windows at the wind's steps (the module's
    docstring) of a ``prepare``d record with a wind."""
    fs = record.fs
    u = _held_wind(record)
    pieces = _pieces(u, fs)
    notes = []
    short = int(round(MIN_PIECE_S * fs))
    merged = []
    for a, b in pieces:
        if merged and b - a < short:
            merged[-1] = (merged[-1][0], b)
        elif merged and merged[-1][1] - merged[-1][0] < short:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    if len(merged) < len(pieces):
        notes.append(f'{len(pieces) - len(merged)} stretch(es) of wind shorter than '
                     f'{MIN_PIECE_S:g} s joined to a neighbour')
    if len(merged) > 1:
        settle = [min(int(round(SETTLE_S * fs)), (b - a) // 6) for a, b in merged[1:]]
        merged[1:] = [(a + d, b) for (a, b), d in zip(merged[1:], settle)]
        notes.append(f'the first {max(settle) / fs:.0f} s after each change of the wind '
                     'left out (the response settling)')
    if len(merged) == 1:
        longest = DEFAULT_WINDOW_S
        how = (f'the mean wind does not step: windows of {DEFAULT_WINDOW_S:g} s (give '
               '--window to choose)')
    else:
        longest = MAX_WINDOW_S
        how = (f'windows at the {len(merged) - 1} change(s) of the mean wind (more than '
               f'{STEP_TOL:.0%}, at least {STEP_TOL_MIN:g} m/s, over {BLOCK_S:g} s), none '
               f'longer than {MAX_WINDOW_S:g} s (give --window to choose)')
    spans = []
    for a, b in merged:
        parts = max(1, min(math.ceil((b - a) / fs / longest - 1e-9),
                           (b - a) // MIN_WINDOW_SAMPLES))
        e = np.linspace(a, b, parts + 1).round().astype(int)
        spans += [(int(x), int(y)) for x, y in zip(e[:-1], e[1:])]
    while len(merged) > 1 and len(spans) < MIN_WINDOWS:
        k = max(range(len(spans)), key=lambda j: spans[j][1] - spans[j][0])
        a, b = spans[k]
        if (b - a) < 2 * short:
            break
        spans[k:k + 1] = [(a, (a + b) // 2), ((a + b) // 2, b)]
    notes.append(f'{how}: {len(spans)} window(s) of {min(b - a for a, b in spans) / fs:.0f}-'
                 f'{max(b - a for a, b in spans) / fs:.0f} s')
    return spans, notes
