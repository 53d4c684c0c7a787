"""Wind CSV files (time [s], speed [m/s]): read through the one input path, parsed and
checked row by row by ``bridge_sim.physics.wind.profiles.from_csv_text``."""
from __future__ import annotations

from pathlib import Path

from bridge_sim.io.input import InputError, read_text
from bridge_sim.physics.wind.profiles import Profile, WindProfileError, from_csv_text

MAX_CSV_BYTES = 256 * 1024 * 1024


def from_csv(path: str | Path, flag: str = 'wind file') -> Profile:
    """The wind profile in the CSV file ``path``; WindProfileError (one line) otherwise."""
    if path is None or not str(path) or str(path) == '.':
        raise WindProfileError('no wind file given: pass a CSV file of time, speed rows')
    try:
        text = read_text(path, what='wind file', max_bytes=MAX_CSV_BYTES, flag=flag)
    except InputError as exc:
        raise WindProfileError(f'{exc}; give a CSV file of time, speed rows') from None
    return from_csv_text(text, str(path))
