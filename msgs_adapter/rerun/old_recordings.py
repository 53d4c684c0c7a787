"""What a recording says only as /diagnostics text, read in this one module: the view
decodes the typed records (bridge/description, bridge/regime, monitoring/alarm,
monitoring/psd; docs/recordings.md) and reads /diagnostics' key-value pairs, never its
text with regular expressions.

Recordings made before the typed records (issue 20) keep three things there only, and
are converted here, once per status, into what the typed records would have said:

- numbers at the precision they were written with (6 digits then, 17 since the writer
  uses ``repr``): ``parse_number`` gives the value and half a unit of its last digit;
- the regime as its name (``regime_of_status``; bridge/regime's code table since);
- warnings whose wording carries changing numbers ('behind real time: factor 180 of
  200'): ``wording`` is the text without them, so a warning is one event per change of
  level or wording, not one a second.
"""
from __future__ import annotations

import math

from bridge_sim.sim.frame import Regime


def parse_number(text) -> tuple[float, float] | None:
    """(value, resolution) of a number written as text, or None if it is not a finite one.

    ``resolution`` is half a unit in the last digit written: the value is known to
    +-resolution ('34.1907' -> 5e-5; repr's 17 digits -> about one float64 ulp).
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(value):
        return None
    mantissa, _, exponent = str(text).strip().lower().partition('e')
    digits = mantissa.lstrip('+-')
    whole, _, frac = digits.partition('.')
    try:
        exp = int(exponent) if exponent else 0
    except ValueError:
        return value, 0.0
    if not (whole + frac).isdigit():  # not a plain decimal ('0x..', '1_000', 'infinity')
        return value, 0.0
    return value, 0.5 * 10.0 ** (exp - len(frac))


def _is_number(token: str) -> bool:
    return parse_number(token.strip('(),:;%[]')) is not None


def wording(message: str) -> str:
    """The message with each number replaced by '#' (its wording, apart from its values)."""
    return ' '.join('#' if _is_number(t) else t for t in str(message).split())


def regime_of_status(text: str) -> Regime:
    """The regime a status names (ValueError naming it if none)."""
    return Regime.parse(text)
