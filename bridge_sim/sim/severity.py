"""How serious something is: one scale for regimes, events, alarms and /diagnostics.

``Severity`` has the numbers of diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1, ERROR 2),
so it orders (``max`` of two is the worse) and converts to the message's level without a
table. Its names are display strings and appear only where text is written: ``label``
('ok' | 'warn' | 'error') in /diagnostics values and the alarm's text, ``log_name``
('info' | 'warn' | 'error') for a log line.
"""
from __future__ import annotations

from enum import IntEnum


class Severity(IntEnum):
    OK = 0  # at (possible) rest; as a log line: info
    WARN = 1
    ERROR = 2

    @property
    def label(self) -> str:
        """'ok' | 'warn' | 'error' (/diagnostics values, alarm records)."""
        return self.name.lower()

    @property
    def log_name(self) -> str:
        """'info' | 'warn' | 'error' (a log line's level)."""
        return 'info' if self is Severity.OK else self.name.lower()

    @classmethod
    def parse(cls, text: str) -> Severity:
        """The member a label or log name names ('ok', 'info', 'warn', 'warning',
        'error'), or ValueError naming the choices."""
        t = str(text).strip().lower()
        for m in cls:
            if t in (m.label, m.log_name) or (m is cls.WARN and t == 'warning'):
                return m
        raise ValueError(f"unknown severity {text!r}; expected 'ok', 'warn' or 'error'")
