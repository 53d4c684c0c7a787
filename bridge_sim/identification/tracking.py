"""Modes followed across windows by frequency, shape and damping: the tracks a forecast
fits.

A mode's frequency, shape and damping are continuous functions of the mean wind, so the
windows are taken in order of wind (then of start time): neighbours in wind are the most
alike. Each window's modes are then assigned to the tracks found so far by a minimum-cost
assignment (``scipy.optimize.linear_sum_assignment``): a track takes at most one mode of
a window and a mode joins at most one track. A mode may join a track when

- its frequency is within ``FREQ_MATCH`` (3 %) of the track's last member's, and
- its shape's MAC against the track's shape (its last member's, on the channels both
  have) is at least ``MAC_MATCH`` (0.7: the same mode in two windows of a simulated
  bridge or of a synthetic record gives MAC > 0.95; modes whose shapes differ enough to
  be told apart, MAC <= 0.5, never join one track);

its cost is |df| / f / FREQ_MATCH + (1 - MAC) / (1 - MAC_MATCH) + DAMPING_WEIGHT x
min(|dzeta| / (3 sigma), 1) (sigma: the two dampings' stds combined), so the nearest in
frequency and shape wins and, between two that are alike, the one whose damping
continues the track's. Leaving a track without this window's mode and starting a new
track cost ``LEAVE`` each, so two poor pairs are not preferred to one good one. A mode
that joins no track starts one; a track missing from a
window carries on from its last member. With one channel (or fewer than two channels in
common) MAC says nothing and the frequency and damping decide.

Physics-free: numpy and scipy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FREQ_MATCH = 0.03   # relative frequency difference of one mode between two windows
MAC_MATCH = 0.7     # the lowest MAC of one mode between two windows
DAMPING_WEIGHT = 0.5
_NO = 1e9           # the cost of a pair the gates refuse
LEAVE = 1.25        # a track missing a window, or a mode starting a track (half the
                    # highest cost a pair within the gates can have, 2.5)


@dataclass(frozen=True)
class Member:
    """One window's mode in a track: the window's index in the list given, its wind
    [m/s], its span (start_s, end_s), the mode, and its MAC against the track when it
    joined (None: the first member, or no two channels in common)."""

    window: int
    wind_m_per_s: float
    span: tuple
    mode: object
    mac: float | None


@dataclass(frozen=True)
class Track:
    """One mode followed across windows (members in order of wind)."""

    members: tuple

    @property
    def frequency_hz(self) -> float:
        return float(np.median([m.mode.frequency_hz for m in self.members]))

    @property
    def mac_min(self) -> float | None:
        """The lowest MAC of a member against the track when it joined (None: no two
        members with two channels in common)."""
        macs = [m.mac for m in self.members if m.mac is not None]
        return float(min(macs)) if macs else None


def mac(mode_a, mode_b) -> float | None:
    """MAC of two modes' real shapes on the channels both have (None: fewer than two)."""
    sa = dict(zip(mode_a.channels, mode_a.shape))
    sb = dict(zip(mode_b.channels, mode_b.shape))
    common = [c for c in sa if c in sb]
    if len(common) < 2:
        return None
    a = np.array([sa[c] for c in common], float)
    b = np.array([sb[c] for c in common], float)
    den = float(a @ a) * float(b @ b)
    if not den > 0:
        return None
    return float((a @ b) ** 2 / den)


def _cost(last, mode, freq_match: float, mac_match: float) -> tuple[float, float | None]:
    f0 = last.frequency_hz
    df = abs(mode.frequency_hz - f0) / f0
    if not df <= freq_match:
        return _NO, None
    m = mac(last, mode)
    if m is not None and m < mac_match:
        return _NO, m
    cost = df / freq_match + (0.0 if m is None else (1 - m) / (1 - mac_match))
    sig = math.hypot(last.damping_ratio_std, mode.damping_ratio_std)
    dz = abs(mode.damping_ratio - last.damping_ratio)
    if math.isfinite(sig) and sig > 0 and math.isfinite(dz):
        cost += DAMPING_WEIGHT * min(dz / (3 * sig), 1.0)
    return cost, m


def track_modes(windows, *, freq_match: float = FREQ_MATCH,
                mac_match: float = MAC_MATCH) -> list[Track]:
    """The tracks of the modes of ``windows`` (``WindowResult``s; those without a wind are
    left out), by the assignment of the module's docstring; sorted by frequency."""
    from scipy.optimize import linear_sum_assignment

    order = sorted((i for i, w in enumerate(windows) if w.wind_m_per_s is not None),
                   key=lambda i: (windows[i].wind_m_per_s, windows[i].start_s, i))
    tracks: list[list[Member]] = []
    for i in order:
        w = windows[i]
        modes = list(w.modes)
        if not modes:
            continue
        span = (float(w.start_s), float(w.end_s))
        joined = [False] * len(modes)
        if tracks:
            nt, nm = len(tracks), len(modes)
            # augmented for "leave unassigned": a track may miss the window (LEAVE) and a
            # mode may start a track (LEAVE), so a poor pair is never forced to make a
            # good one possible
            cost = np.full((nt + nm, nm + nt), _NO)
            cost[nt:, nm:] = 0.0
            cost[np.arange(nt), nm + np.arange(nt)] = LEAVE
            cost[nt + np.arange(nm), np.arange(nm)] = LEAVE
            macs = {}
            for t, tr in enumerate(tracks):
                for j, m in enumerate(modes):
                    cost[t, j], macs[t, j] = _cost(tr[-1].mode, m, freq_match, mac_match)
            rows, cols = linear_sum_assignment(cost)
            for t, j in zip(rows, cols):
                if t < nt and j < nm and cost[t, j] < _NO:
                    tracks[t].append(Member(i, float(w.wind_m_per_s), span, modes[j],
                                            macs[t, j]))
                    joined[j] = True
        for j, m in enumerate(modes):
            if not joined[j]:
                tracks.append([Member(i, float(w.wind_m_per_s), span, m, None)])
    out = [Track(tuple(t)) for t in tracks]
    return sorted(out, key=lambda t: t.frequency_hz)
