"""A sweep member's outcome: its code in the results (int8) and its name in the tables.

Shared by the plain members (``ensemble.members``), the turbulent ones
(``ensemble.turbulent``) and the outputs, so none of them imports another for them.
"""
from __future__ import annotations

OUTCOMES = ('rest', 'cycle', 'two-mode', 'diverged', 'unsettled', 'missing', 'galloping',
            'buffeting')
# galloping / buffeting: a turbulent member that did / did not gallop (ensemble.turbulent)
REST, CYCLE, TWO_MODE, DIVERGED, UNSETTLED, MISSING, GALLOPING, BUFFETING = range(8)
