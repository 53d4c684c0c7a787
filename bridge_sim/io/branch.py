"""Branch files of ``bridge-sim continue --json``/``--csv``: written atomically through
the one output path, read through the one input path with their schema checked (a
``"stable": "no"`` is refused, not read as true; a NaN amplitude is refused)."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from bridge_sim.io.input import InputError, read_json
from bridge_sim.io.output import write_file_atomic
from bridge_sim.io.schema import boolean, mapping, number, sequence
from bridge_sim.physics.continuation.branch import (
    Branch,
    BranchFileError,
    branch_to_dict,
    csv_rows,
)

MAX_BRANCH_BYTES = 64 * 2**20
MAX_POINTS = 100_000


def write_json(branch: Branch, params, path, *, force: bool = True, flag: str = '--json'):
    text = json.dumps(branch_to_dict(branch, params), indent=1, allow_nan=False) + '\n'
    return write_file_atomic(path, text, force=force, flag=flag)


def write_csv(branch: Branch, params, path, *, force: bool = True, flag: str = '--csv'):
    buf = io.StringIO(newline='')
    csv.writer(buf).writerows(csv_rows(branch, params))
    return write_file_atomic(path, buf.getvalue(), force=force, flag=flag)


def load_branch(json_path, flag: str = 'branch file'):
    """(U [m/s], amplitude [m], stable [bool]) arrays of a ``continue --json`` file,
    every point checked: finite U in [0, 1000] m/s, finite amplitude in [0, 1e4] m, a
    JSON bool for ``stable``."""
    path = Path(json_path) if json_path is not None else None
    try:
        doc = read_json(path, what='branch file', max_bytes=MAX_BRANCH_BYTES, flag=flag)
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
    return np.array(U, dtype=float), np.array(a, dtype=float), np.array(st, dtype=bool)
