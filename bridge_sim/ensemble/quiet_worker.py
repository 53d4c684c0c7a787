"""Preloaded into every worker process of a ``sweep --scheduler local:N`` cluster.

A terminal's Ctrl-C sends SIGINT to the whole process group: the sweep itself handles it
(it closes the cluster, which stops the workers, and exits 130). A worker ignores it:
the sweep starts its cluster with SIGINT blocked (execute._started), so a worker has it
blocked from its first instruction (its imports, before this preload, included), and
this preload ignores it too (a worker started some other way, e.g. ``dask worker
--preload bridge_sim.ensemble.quiet_worker``, from here on). SIGTERM (what the nanny
sends when it closes a worker) keeps its default.

A worker's own distributed log says only CRITICAL: what fails in a chunk reaches the
sweep through its future (retried, then reported by the sweep), and when the sweep stops
(a signal, or the end) the scheduler closes before its workers, whose heartbeats then
logged 'Failed to communicate with scheduler' with a traceback: expected, not an error.
"""
from __future__ import annotations

import logging
import signal
import threading


def _install() -> None:
    logging.getLogger('distributed').setLevel(logging.CRITICAL)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


_install()  # at import: as early as the worker loads its preloads


def dask_setup(worker) -> None:
    """distributed's preload hook (the worker's main thread): SIGINT ignored again, in
    case an event loop installed its own handler after the import."""
    _install()
