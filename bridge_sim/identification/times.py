"""Times in messages: a record's seconds as seconds, a clock's epoch seconds as a time.

Stamps from a live bridge or a logger are seconds since 1970 (1.8e9 s), which ``:g``
prints as '1.79811e+09'; they are shown as UTC date and time instead. Seconds from the
start of a record (or of a simulation) stay seconds.
"""
from __future__ import annotations

import datetime as dt
import math

#: seconds above this are read as epoch seconds (1973-03-03): no record runs so long
EPOCH_S = 1e8


def is_epoch(t_s: float) -> bool:
    return math.isfinite(t_s) and t_s >= EPOCH_S


def when(t_s: float) -> str:
    """One time: '2026-12-24 16:30:12.5 UTC' for epoch seconds, '3600 s' otherwise."""
    if not is_epoch(t_s):
        return f'{t_s:.6g} s'
    return _utc(t_s).strftime('%Y-%m-%d %H:%M:%S.%f')[:-5] + ' UTC'


def span(t0_s: float, t1_s: float, decimals: int | None = None) -> str:
    """An interval: '1200-1500 s', or '2026-12-24 16:30:12.5-16:35:12.5 UTC' (the end's
    date shown only when it differs). ``decimals``: of the seconds (None: 6 significant
    digits of plain seconds, tenths of a clock's)."""
    if not (is_epoch(t0_s) and is_epoch(t1_s)):
        if decimals is None:
            return f'{t0_s:.6g}-{t1_s:.6g} s'
        return f'{t0_s:.{decimals}f}-{t1_s:.{decimals}f} s'
    cut = -5 if decimals is None or decimals > 0 else -7
    a, b = _utc(t0_s), _utc(t1_s)
    end = b.strftime('%H:%M:%S.%f' if a.date() == b.date() else '%Y-%m-%d %H:%M:%S.%f')
    return f'{a.strftime("%Y-%m-%d %H:%M:%S.%f")[:cut]}-{end[:cut]} UTC'


def _utc(t_s: float) -> dt.datetime:
    return dt.datetime.fromtimestamp(round(t_s, 1), dt.UTC)
