"""Preloaded into every worker process of a ``sweep --scheduler local:N`` cluster.

A terminal's Ctrl-C sends SIGINT to the whole process group: the sweep itself handles it
(it closes the cluster, which stops the workers, and exits 130). A worker takes it as
"the sweep is ending": it raises nothing (no KeyboardInterrupt traceback from its event
loop). SIGTERM (what the nanny sends when it closes a worker) keeps its default.

A worker's own distributed log says only CRITICAL: what fails in a chunk reaches the
sweep through its future (retried, then reported by the sweep), and when the sweep stops
(a signal, or the end) the scheduler closes before its workers, whose heartbeats then
logged 'Failed to communicate with scheduler' with a traceback: expected, not an error.
"""
from __future__ import annotations

import logging
import signal
import threading


def _on_ctrl_c(signum, frame) -> None:
    logging.getLogger('distributed').setLevel(logging.CRITICAL + 1)


def _install() -> None:
    logging.getLogger('distributed').setLevel(logging.CRITICAL)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_ctrl_c)


_install()  # at import: as early as the worker loads its preloads


def dask_setup(worker) -> None:
    """distributed's preload hook (the worker's main thread): install the handler, again
    if an event loop's own came after the import."""
    _install()
