"""Deprecated location: the Rerun view now lives in the modules of ``msgs_adapter.rerun``.

Kept as a re-export until every caller imports from ``msgs_adapter.rerun``.
"""
from . import *  # noqa: F403
from . import __all__  # noqa: F401
