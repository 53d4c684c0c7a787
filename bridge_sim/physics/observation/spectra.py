"""Output-only modal identification: Welch PSD, spectral peaks, half-power damping.

``welch_psd`` is scipy.signal.welch (Hann window, 50 % overlap, mean detrending) with
the segment length given in seconds, since the frequency resolution 1/segment decides
what can be resolved: the half-power band of a mode is 2 zeta f wide (0.01 Hz for the
case study's A1 at 1.5 %), so a damping estimate needs segments of several hundred
seconds, and a recording several times that long.

``identify_peaks`` finds local maxima with ``scipy.signal.find_peaks`` (prominence in
decades of PSD), refines each frequency by a parabola through log S at the three bins
around it, and estimates the damping ratio by the half-power bandwidth
zeta = (f2 - f1) / (2 f0), with f1, f2 interpolated where S falls to S(f0)/2 (Clough &
Penzien, Dynamics of Structures, Sec. 3-6; valid for light damping and well separated
modes). The Hann window widens a peak by about 1.5 bins: the damping reported is flagged
unresolved when the measured half-power band is narrower than 4 bins.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks, welch

from bridge_sim.errors import PhysicsError

#: a half-power band narrower than this many frequency bins is window-limited (the Hann
#: window alone gives 1.44 bins): its damping estimate is flagged as unresolved
RESOLVED_BINS = 4


class SpectrumError(PhysicsError, ValueError):
    """A record too short or parameters that cannot give a spectrum."""


@dataclass(frozen=True)
class Peak:
    frequency: float  # Hz
    damping: float  # ratio (nan if the half-power points were not found)
    psd: float  # PSD at the peak [unit^2/Hz]
    resolved: bool  # half-power band wider than 4 frequency bins


def welch_psd(x, fs: float, segment_s: float | None = None, overlap: float = 0.5):
    """One-sided PSD of ``x`` (shape (m,) or (m, k), time along axis 0) sampled at ``fs``
    [Hz]. Returns (f [Hz], S [unit^2/Hz] of shape (nf,) or (nf, k))."""
    x = np.asarray(x, dtype=float)
    if not (fs > 0 and math.isfinite(fs)):
        raise SpectrumError(f'sample rate {fs!r} Hz must be > 0')
    m = x.shape[0]
    if m < 16:
        raise SpectrumError(f'{m} samples: a spectrum needs at least 16')
    nper = m // 8 if segment_s is None else int(round(segment_s * fs))
    if nper > m:
        raise SpectrumError(
            f'segment of {segment_s:g} s is longer than the record ({m / fs:.4g} s): '
            'give a shorter segment or a longer recording')
    nper = max(nper, 16)
    return welch(x, fs=fs, nperseg=nper, noverlap=int(overlap * nper), axis=0)


def _half_power(f, S, i):
    half = 0.5 * S[i]
    lo = i
    while lo > 0 and S[lo] > half:
        lo -= 1
    hi = i
    while hi < len(S) - 1 and S[hi] > half:
        hi += 1
    if S[lo] > half or S[hi] > half:
        return math.nan
    f1 = f[lo] + (half - S[lo]) * (f[lo + 1] - f[lo]) / (S[lo + 1] - S[lo])
    f2 = f[hi - 1] + (half - S[hi - 1]) * (f[hi] - f[hi - 1]) / (S[hi] - S[hi - 1])
    return f2 - f1


def identify_peaks(f, S, fmin: float = 0.0, fmax: float = math.inf, count: int = 4,
                   prominence: float = 0.5) -> list[Peak]:
    """The ``count`` most prominent PSD peaks in [fmin, fmax], sorted by frequency.

    prominence : minimum prominence in decades of log10 S.
    """
    f = np.asarray(f, dtype=float)
    S = np.asarray(S, dtype=float)
    band = (f >= fmin) & (f <= fmax) & (S > 0)
    idx = np.flatnonzero(band)
    if idx.size < 5:
        raise SpectrumError(f'fewer than 5 frequency bins in [{fmin:g}, {fmax:g}] Hz')
    logS = np.log10(S[idx])
    pk, props = find_peaks(logS, prominence=prominence)
    order = np.argsort(props['prominences'])[::-1][:count]
    peaks = []
    df = f[1] - f[0]
    for j in sorted(pk[order]):
        i = idx[j]
        f0 = f[i]
        if 0 < i < len(S) - 1 and S[i - 1] > 0 and S[i + 1] > 0:
            a, b, c = np.log(S[i - 1:i + 2])
            den = a - 2 * b + c
            if den < 0:
                f0 = f[i] + 0.5 * df * (a - c) / den
        bw = _half_power(f, S, i)
        peaks.append(Peak(float(f0), float(bw / (2 * f0)) if f0 > 0 else math.nan,
                          float(S[i]), bool(bw >= RESOLVED_BINS * df)))
    return peaks


def match(peaks: list[Peak], model: dict[str, float]) -> list[tuple[str, float, Peak | None]]:
    """For each model frequency (label -> Hz) the nearest identified peak (or None)."""
    out = []
    for label, fm in model.items():
        best = min(peaks, key=lambda p: abs(p.frequency - fm), default=None)
        out.append((label, fm, best))
    return out
