"""The recording format: which version of the bridge topics' content a recording holds
(docs/recordings.md 'Format versions'). The number is stored in the bag by the writers of
bridge recordings (``bridge-sim record``, the node's in-process recorder, so the demo), as
``bridge_sim.recording_format`` in the MCAP ``bridge_sim`` metadata record and in
metadata.yaml's custom_data; ``bridge-sim info`` and ``view`` report it.

The formats:

1. before the typed records (until issue 20): what a viewer needs is in /diagnostics
   only, as text (numbers at 6 digits, the regime by its name); no bridge/description,
   bridge/regime, monitoring/alarm or monitoring/psd. Read, apart from the typed path,
   through ``msgs_adapter/rerun/old_recordings.py`` by every release before
   ``FORMAT_1_DROPPED_IN`` (1.0.0), which no longer reads it.
2. the typed records (bridge/description with its code tables, bridge/regime,
   monitoring/alarm, monitoring/psd; /diagnostics numbers at repr precision). Stated in
   the bag since the number was introduced; recordings of format 2 made before that do
   not say it, and are known by their bridge/description topic.

A recording that does not state its format is inferred from its topics (``infer``): one
with a bridge/description topic is format 2, one without is format 1 (a bag recorded
with ``--topics`` that leaves the description out is named format 1 too, and is read the
same way: the view decodes whatever typed records there are).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from bridge_sim.sim import topics

#: the format this version of bridge-sim writes
RECORDING_FORMAT = 2
#: the release that stops reading format 1 (before the typed records): every release
#: before it reads it
FORMAT_1_DROPPED_IN = '1.0.0'
#: the one line that says so, for info and view
FORMAT_1_NOTE = (f'before the typed records: read through old_recordings.py; bridge-sim '
                 f'{FORMAT_1_DROPPED_IN} drops it')


@dataclass(frozen=True)
class RecordingFormat:
    """A recording's format: ``number`` (None: a value that is not a format number),
    ``stated`` (the bag says it; False: inferred from its topics), ``text`` (the stored
    value, for a line naming a bad one)."""

    number: int | None
    stated: bool
    text: str = ''

    @property
    def known(self) -> bool:
        """A format this version reads (1 up to RECORDING_FORMAT)."""
        return self.number is not None and 1 <= self.number <= RECORDING_FORMAT

    def describe(self) -> str:
        """One line for ``bridge-sim info``."""
        if self.number is None:
            return (f'unreadable ({self.text[:40]!r} is not a format number); read as '
                    f'format {RECORDING_FORMAT}')
        how = 'stated in the bag' if self.stated else (
            'not stated; it has a bridge/description topic' if self.number == 2
            else 'not stated; no bridge/description topic')
        line = f'{self.number} ({how})'
        if self.number == 1:
            line += f'; {FORMAT_1_NOTE}'
        elif self.number > RECORDING_FORMAT:
            line += (f'; newer than this bridge-sim writes ({RECORDING_FORMAT}): what it '
                     'adds is not read; a newer bridge-sim reads all of it')
        return line


def infer(stated: str | None, topic_names: Iterable[str]) -> RecordingFormat:
    """The format of a recording from the value it stores (None: it stores none) and, if
    it stores none, from its topic names."""
    if stated is not None:
        text = str(stated).strip()
        # a hostile bag's 5000-digit number passed Python's int() limit (a traceback in info)
        number = int(text) if text.isascii() and text.isdigit() and len(text) <= 9 and \
            int(text) >= 1 else None
        return RecordingFormat(number, True, text)
    typed = any(t.rstrip('/').endswith(topics.DESCRIPTION) for t in topic_names)
    return RecordingFormat(2 if typed else 1, False)
