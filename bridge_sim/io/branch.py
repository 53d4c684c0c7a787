"""Branch files of ``bridge-sim continue --json``/``--csv``: written atomically through
the one output path, read through the one input path with their schema checked (a
``"stable": "no"`` is refused, not read as true; a NaN amplitude is refused)."""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bridge_sim.errors import IoError
from bridge_sim.io.input import InputError, read_json
from bridge_sim.io.output import write_file_atomic
from bridge_sim.io.schema import boolean, mapping, number, sequence

MAX_BRANCH_BYTES = 64 * 2**20


class BranchFileError(IoError, ValueError):
    """A branch file is missing or not in the expected shape. (Reading one imports no
    physics: the view and the node read branches too.)"""

MAX_POINTS = 100_000


@dataclass(frozen=True)
class Branch:
    """The FD limit cycles of a ``continue --json`` file, in branch order from the Hopf
    point: winds [m/s], amplitudes [m] and stability, arrays of one length."""

    wind_m_per_s: np.ndarray
    amplitude_m: np.ndarray
    stable: np.ndarray

    def points(self) -> list[tuple[float, float, bool]]:
        """(U [m/s], amplitude [m], stable) per point, as the Rerun diagram takes them."""
        return list(zip(self.wind_m_per_s.tolist(), self.amplitude_m.tolist(),
                        self.stable.tolist()))


def write_json(branch, params, path, *, force: bool = True, flag: str = '--json'):
    from bridge_sim.physics.continuation.branch import branch_to_dict

    text = json.dumps(branch_to_dict(branch, params), indent=1, allow_nan=False) + '\n'
    return write_file_atomic(path, text, force=force, flag=flag)


def write_csv(branch, params, path, *, force: bool = True, flag: str = '--csv'):
    from bridge_sim.physics.continuation.branch import csv_rows

    buf = io.StringIO(newline='')
    csv.writer(buf).writerows(csv_rows(branch, params))
    return write_file_atomic(path, buf.getvalue(), force=force, flag=flag)


def load_branch(json_path, flag: str = 'branch file', what: str = 'branch file') -> Branch:
    """The ``Branch`` of a ``continue --json`` file,
    every point checked: finite U in [0, 1000] m/s, finite amplitude in [0, 1e4] m, a
    JSON bool for ``stable``."""
    path = Path(json_path) if json_path is not None else None
    try:
        doc = read_json(path, what=what, max_bytes=MAX_BRANCH_BYTES, flag=flag)
        pts = sequence(mapping(doc, f'{flag} {path}', ('branch',))['branch'],
                       f'{flag} {path}: branch', max_len=MAX_POINTS)
        U, a, st = [], [], []
        for i, p in enumerate(pts):
            where = f'{flag} {path}: branch[{i}]'
            mapping(p, where, ('U_m_per_s', 'amplitude_m', 'stable'))
            U.append(number(p['U_m_per_s'], f'{where}.U_m_per_s', 0.0, 1000.0))
            a.append(number(p['amplitude_m'], f'{where}.amplitude_m', 0.0, 1e4))
            st.append(boolean(p['stable'], f'{where}.stable'))
    except InputError as exc:
        raise BranchFileError(f'{exc}: not a branch file of bridge-sim continue --json'
                              ) from None
    return Branch(np.array(U, dtype=float), np.array(a, dtype=float), np.array(st, dtype=bool))
