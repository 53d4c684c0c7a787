"""Type and value checks of a document read from a file, before it is used: each check
names the field (``where``) and says what it must be. A JSON/YAML ``"no"`` is not a
bool, a NaN is not an amplitude, a list of lists is not a list of numbers."""
from __future__ import annotations

import math

from bridge_sim.io.input import InputError
from bridge_sim.io.paths import shown


def mapping(doc, where: str, keys: tuple[str, ...] = ()) -> dict:
    """``doc`` if it is a mapping holding every key in ``keys``."""
    if not isinstance(doc, dict):
        raise InputError(f'{where}: expected a mapping, got {type(doc).__name__}')
    missing = [k for k in keys if k not in doc]
    if missing:
        raise InputError(f'{where}: missing {", ".join(missing)}')
    return doc


def sequence(doc, where: str, *, min_len: int = 0, max_len: int = 10**7) -> list:
    if not isinstance(doc, list):
        raise InputError(f'{where}: expected a list, got {type(doc).__name__}')
    if not min_len <= len(doc) <= max_len:
        raise InputError(f'{where}: expected {min_len} to {max_len} entries, got {len(doc)}')
    return doc


def number(x, where: str, lo: float = -math.inf, hi: float = math.inf, *,
           allow_none: bool = False) -> float | None:
    """A finite real number in [lo, hi] (bools are not numbers)."""
    if x is None and allow_none:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise InputError(f'{where}: expected a number, got {shown(x)}')
    v = float(x)
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InputError(f'{where}: expected a finite number in [{lo:g}, {hi:g}], got {v!r}')
    return v


def boolean(x, where: str) -> bool:
    """``true`` or ``false`` only: "no", 0 or "false" are refused, not read as truthy."""
    if not isinstance(x, bool):
        raise InputError(f'{where}: expected true or false, got {shown(x)}')
    return x
