"""validate's verdict on a check: one scale for the model check (validation) and the
discretisation check (convergence). It orders (``max`` of two is the worse); its
display strings appear only where text is written: ``label`` ('ok' | 'warn' | 'fail',
the CSV files' verdict column) and ``name`` (OK | WARN | FAIL, the printed tables).
"""
from __future__ import annotations

from enum import IntEnum


class Verdict(IntEnum):
    OK = 0  # within the tolerance
    WARN = 1  # beyond it, within what is explained (the theory's neglected terms, the
    #           error model's bound)
    FAIL = 2

    @property
    def label(self) -> str:
        """'ok' | 'warn' | 'fail'."""
        return self.name.lower()
