"""The line between checking and working: each command calls ``inputs_checked()`` once
every argument, file and combination has passed, just before its first piece of work
(computing, starting a node or a cluster, writing).

With the environment variable ``BRIDGE_SIM_CHECK_ONLY=1`` the call raises
``InputsChecked`` instead: the command stops there with exit status 0 and a line saying
its inputs are fine, having written nothing. That is a dry check for a user's command
line, and what lets the hostile tier (tests/test_hostile_generated.py) try every option
of every command with every hostile value in a few minutes: a value the checks let
through stops at this line instead of running an hour-long sweep.
"""
from __future__ import annotations

import os

CHECK_ONLY_ENV = 'BRIDGE_SIM_CHECK_ONLY'


class InputsChecked(Exception):  # noqa: N818 - a state, not an error
    """The inputs passed and BRIDGE_SIM_CHECK_ONLY is set: stop before any work."""


def inputs_checked(what: str = '') -> None:
    """Mark the end of the input checks (see the module docstring)."""
    if os.environ.get(CHECK_ONLY_ENV, '') not in ('', '0'):
        raise InputsChecked(what)
