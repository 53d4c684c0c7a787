"""Deprecated: the old module path. Import from ``msgs_adapter.mcap`` instead.

Kept as a thin re-export until every user has moved.
"""
from msgs_adapter.mcap import *  # noqa: F403
from msgs_adapter.mcap import __all__  # noqa: F401
from msgs_adapter.mcap.reader import MAGIC  # noqa: F401
