"""Run a plan's chunks locally or on Dask, with a per-chunk cache and a progress bar.

Chunks: consecutive members of one bridge variant (variant-major, then wind, then
amplitude), ``chunk_size`` at most. Each chunk's result is saved, as soon as it arrives,
to ``DIR/chunks/NNNNN.npz`` (written to a temporary name, then renamed), next to
``DIR/sweep.json`` (the plan and its digest). A rerun with the same plan loads the
chunks already there and runs only the missing ones; a different plan in the same
directory is refused (use another --out or --overwrite).

Engines:
- ``local`` (default): a thread pool on every core; the batched kernel releases the GIL;
- ``local:N``: a ``distributed.LocalCluster`` of N single-threaded worker processes on
  127.0.0.1 (no dashboard unless --dashboard PORT, then on 127.0.0.1; nothing on other
  interfaces);
- ``tcp://HOST:PORT``: an existing Dask scheduler (workers need only this package).

Retries: a chunk whose worker dies is rescheduled by Dask, and a chunk that raises is
retried ``RETRIES`` times; a chunk that still fails is reported, its members marked
``missing`` in the table, and the other chunks go on.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from bridge_sim import signals
from bridge_sim.ensemble.grid import Plan, SweepError
from bridge_sim.ensemble.members import MISSING, OUTCOMES, run_chunk

RETRIES = 2
CONNECT_TIMEOUT = 5.0  # [s] to reach a scheduler
FORMAT = 1


def chunk_specs(plan: Plan, chunk_size: int) -> list[dict]:
    """The plan's chunks, in order; member i of the plan keeps index i whatever the size.
    A chunk holds members of one variant and (turbulent plans) one seed, so its members
    share one turbulent field."""
    iv, iw, ia = plan.members()
    js = plan.seed_index()
    tseeds = plan.turbulence_seeds()
    specs = []
    index = np.arange(plan.size)
    for v in range(len(plan.variants)):
        for s in range(plan.n_seeds):
            sel = index[(iv == v) & (js == s)]
            for lo in range(0, sel.size, chunk_size):
                ids = sel[lo:lo + chunk_size]
                spec = {
                    'chunk': len(specs),
                    'variant': plan.variants[v].params,
                    'mode': plan.mode,
                    'n_intervals': plan.n_intervals,
                    'dt': plan.dt,
                    'max_time': plan.max_time,
                    'seed': plan.seed,
                    'index': ids,
                    'wind_m_per_s': np.asarray(plan.winds)[iw[ids]],
                    'initial_amplitude_m': np.asarray(plan.amplitudes)[ia[ids]],
                }
                if plan.turbulent:
                    spec.update({'turbulence': plan.turbulence,
                                 'duration_s': plan.duration_s,
                                 'turbulence_seed': tseeds[ids]})
                specs.append(spec)
    return specs


#: what every cached chunk holds: name -> numpy dtype kind ('i' integer, 'f' float)
CHUNK_COLUMNS = {'index': 'i', 'outcome': 'i', 'amplitude_m': 'f', 'settle_time_s': 'f',
                 'other_modes_fraction': 'f', 'steps': 'i', 'seed': 'i'}
MAX_CHUNK_BYTES = 64 * 2**20


class ChunkError(SweepError):
    """A cached chunk that fails its checks (it is recomputed)."""


class Cache:
    """DIR/sweep.json + DIR/chunks/NNNNN.npz (module docstring).

    Construction only checks (a different sweep in ``out`` is refused unless
    ``overwrite``) and writes nothing; ``open()`` creates the directory and the manifest.
    Every chunk read is checked (``check_chunk``): digest, member indices equal to the
    chunk's (in range, complete, in order), each column's shape and dtype; one that fails
    is redone, with a warning naming it.
    """

    def __init__(self, out: Path, plan: Plan, chunk_size: int, overwrite: bool = False):
        from bridge_sim.io import InputError, read_json

        self.out = Path(out)
        self.dir = self.out / 'chunks'
        self.digest = plan.digest(chunk_size)
        self.doc = {'format': FORMAT, 'digest': self.digest, 'chunk_size': chunk_size,
                    'plan': plan.to_json()}
        self.overwrite = self._opened = False
        self.warn = lambda text: print(f'sweep: warning: {text}', file=sys.stderr, flush=True)
        self._specs = {s['chunk']: s for s in chunk_specs(plan, chunk_size)}
        manifest = self.out / 'sweep.json'
        if self.out.exists() and not self.out.is_dir():
            raise SweepError(f'--out {out}: exists and is not a directory')
        if os.path.lexists(manifest):
            try:
                old = read_json(manifest, what='sweep manifest', max_bytes=MAX_CHUNK_BYTES)
                old = old.get('digest') if isinstance(old, dict) else None
            except InputError:
                old = None
            if old != self.digest:
                if not overwrite:
                    raise SweepError(
                        f'--out {out} holds a different sweep (other grid, bridge, N, dt, '
                        'mode, time limit or chunk size); choose another --out, or pass '
                        '--overwrite to discard it')
                self.overwrite = True

    def open(self) -> Cache:
        """Create the directory and write the manifest (after every check has passed);
        idempotent."""
        from bridge_sim.io import check_output_dir

        if self._opened:
            return self
        self._opened = True
        check_output_dir(self.dir, '--out')
        if self.overwrite:
            for f in self.dir.glob('*.npz'):
                f.unlink()
        self.write_manifest()
        return self

    def write_manifest(self, summary: dict | None = None) -> None:
        from bridge_sim.io import write_file_atomic

        doc = dict(self.doc, **({'summary': summary} if summary is not None else {}))
        write_file_atomic(self.out / 'sweep.json', json.dumps(doc, indent=1) + '\n',
                          force=True, flag='--out')

    def path(self, chunk: int) -> Path:
        return self.dir / f'{chunk:05d}.npz'

    def check_chunk(self, chunk: int, z) -> dict:
        """The chunk's columns if ``z`` (an open npz) is the chunk ``chunk`` of this plan;
        ChunkError saying what is wrong otherwise."""
        spec = self._specs.get(chunk)
        if spec is None:
            raise ChunkError(f'chunk {chunk} is not a chunk of this plan')
        if 'digest' not in z.files or str(z['digest']) != self.digest:
            raise ChunkError("its digest is not this plan's")
        missing = [k for k in CHUNK_COLUMNS if k not in z.files]
        if missing:
            raise ChunkError(f'it lacks {", ".join(missing)}')
        want = np.asarray(spec['index'])
        out = {}
        for k in z.files:
            if k == 'digest':
                continue
            a = z[k]
            if a.dtype.kind not in 'iufb' or a.shape != want.shape:
                raise ChunkError(f'{k} has shape {a.shape} and dtype {a.dtype}, expected '
                                 f'{want.shape} numbers')
            if k in CHUNK_COLUMNS and a.dtype.kind not in CHUNK_COLUMNS[k] + (
                    'u' if CHUNK_COLUMNS[k] == 'i' else ''):
                raise ChunkError(f'{k} has dtype {a.dtype}')
            out[k] = a
        if not np.array_equal(out['index'], want):
            raise ChunkError("its member indices are not the chunk's (out of range, "
                             "incomplete or another chunk's)")
        o = out['outcome']  # every code but 'missing' (never cached: it is not a result)
        if np.any((o < 0) | (o >= len(OUTCOMES)) | (o == MISSING)):
            raise ChunkError('an outcome code is out of range')
        return out

    def load(self, chunk: int):
        """The checked result of a cached chunk, or None (absent, or damaged: redone)."""
        import io as _io

        from bridge_sim.io import read_bytes

        p = self.path(chunk)
        if not os.path.lexists(p):
            return None
        if os.path.islink(p) or not os.path.isfile(p):  # a link, FIFO, directory, ...
            self._set_aside(p)
            return None
        try:
            raw = read_bytes(p, what='cache chunk', max_bytes=MAX_CHUNK_BYTES)
            with np.load(_io.BytesIO(raw), allow_pickle=False) as z:
                return self.check_chunk(chunk, z)
        except Exception as exc:  # noqa: BLE001 - any damage (BadZipFile, EOFError, ...)
            self.warn(f'cached chunk {p.name} is damaged ({str(exc)[:160]}): recomputing it')
            return None

    def _set_aside(self, p: Path) -> None:
        """Move a chunk that is not a regular file (a symbolic link, FIFO, directory,
        socket) out of the way, untouched and unfollowed, so the recomputed chunk can be
        saved in its place: <name>.set-aside[.N]."""
        from bridge_sim.io.paths import shown

        what = 'a symbolic link' if os.path.islink(p) else 'not a regular file'
        for k in range(1000):
            dest = p.with_name(f'{p.name}.set-aside' + (f'.{k}' if k else ''))
            if not os.path.lexists(dest):
                break
        try:
            os.rename(p, dest)  # renames the link itself, never its target
        except OSError as exc:
            raise SweepError(f'--out: cached chunk {shown(str(p))} is {what} and cannot be '
                             f'moved aside ({exc.strerror or exc}): remove it and rerun'
                             ) from None
        self.warn(f'cached chunk {p.name} is {what}: set aside as {dest.name}, recomputing it')

    def save(self, chunk: int, result: dict):
        from bridge_sim.io import atomic_output

        with atomic_output(self.path(chunk), force=True, flag='--out') as tmp, \
                open(tmp, 'wb') as fh:
            np.savez(fh, digest=np.array(self.digest), **result)


class Progress:
    """A one-line progress bar on stderr (a line per 10 % when stderr is not a TTY)."""

    def __init__(self, total: int, done: int = 0, stream=None, width: int = 30):
        self.total = max(total, 1)
        self.done = done
        self.stream = stream or sys.stderr
        self.width = width
        self.start = time.monotonic()
        self.tty = getattr(self.stream, 'isatty', lambda: False)()
        self._last_decile = -1
        self.show()

    def advance(self, n: int):
        self.done += n
        self.show()

    def show(self):
        frac = self.done / self.total
        el = time.monotonic() - self.start
        bar = '#' * int(frac * self.width)
        line = (f'sweep [{bar:<{self.width}}] {self.done}/{self.total} members '
                f'{100 * frac:5.1f} % {el:7.1f} s')
        if self.tty:
            self.stream.write('\r' + line)
            if self.done >= self.total:
                self.stream.write('\n')
        elif int(frac * 10) != self._last_decile:
            self._last_decile = int(frac * 10)
            self.stream.write(line + '\n')
        self.stream.flush()


def check_scheduler(text: str | None):
    """Validate --scheduler before any work: None, 'local:N' or 'tcp://HOST:PORT'."""
    if text is None or text == 'local':
        return None
    if text.startswith('local:'):
        try:
            n = int(text.split(':', 1)[1])
        except ValueError:
            n = 0
        if not 1 <= n <= 256:
            raise SweepError(f'--scheduler {text!r}: expected local:N with N = 1 ... 256 '
                             'worker processes')
        return ('local', n)
    if text.startswith('tcp://'):
        host, _, port = text[len('tcp://'):].rpartition(':')
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise SweepError(f'--scheduler {text!r}: expected tcp://HOST:PORT')
        return ('tcp', text)
    raise SweepError(f"--scheduler {text!r}: expected 'local:N' or 'tcp://HOST:PORT'")


def _dask_client(kind, dashboard: int | None = None):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError('--scheduler needs the Dask distributed package: '
                         'pip install distributed') from None
    if kind[0] == 'local':
        # The dashboard only when asked (--dashboard PORT), and then on loopback only.
        # dashboard_address=None does not disable it (dask/distributed#8136, #7207: the
        # scheduler's HTTP server then takes :8787): ask for no dashboard explicitly and
        # put the remaining HTTP routes (health, metrics) on a free loopback port.
        address = '127.0.0.1:0' if dashboard is None else f'127.0.0.1:{int(dashboard)}'
        return _started(lambda: LocalCluster(
            n_workers=kind[1], threads_per_worker=1, processes=True, host='127.0.0.1',
            dashboard_address=address, scheduler_kwargs={'dashboard': dashboard is not None},
            preload=['bridge_sim.ensemble.quiet_worker']), Client)
    _probe_scheduler(kind[1])
    import logging

    # a scheduler that goes away mid-sweep: distributed's client logged each failed
    # reconnection as an ERROR with its traceback; the sweep says it in one line (the
    # chunks 'cancelled for reason: scheduler-connection-lost', exit 1)
    logging.getLogger('distributed.client').setLevel(logging.CRITICAL)
    try:
        client = Client(kind[1], timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise SweepError(f'cannot reach the Dask scheduler at {kind[1]} within '
                         f'{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one with '
                         "'dask scheduler' or use --scheduler local:N") from None
    except Exception as exc:  # noqa: BLE001 - a service that speaks something else
        raise SweepError(f'{kind[1]} is not a Dask scheduler ({type(exc).__name__}: '
                         f"{str(exc)[:120]}); start one with 'dask scheduler' or use "
                         '--scheduler local:N') from None
    return client, None


def _started(make_cluster, make_client):
    """(client, cluster) of a local cluster started whole, whatever signal comes.

    A terminal's Ctrl-C is SIGINT to the whole process group, the workers included. A
    worker is a fresh interpreter (multiprocessing's spawn) that reaches its quiet_worker
    preload only after seconds of imports on a loaded machine: signalled before, it
    printed a KeyboardInterrupt traceback from its imports, and the sweep, interrupted
    inside LocalCluster's start, left a half-started nanny ('Task exception was never
    retrieved ... Nanny failed to start'). So the cluster starts with SIGINT blocked in
    this thread: its event-loop thread, created here, inherits the mask, and so does
    every worker process started from it (through fork and exec), for its whole life,
    restarts included: a worker never sees the terminal's Ctrl-C; the sweep closes it.
    Blocked, not ignored (SIG_IGN is process-wide): a Ctrl-C or SIGTERM during the start
    is held (signals.deferred) and stops the sweep as soon as the cluster is up, which
    is then closed like any other.
    """
    client = cluster = None
    held = signals.deferred_count()
    try:
        with signals.deferred():
            blocked = _block_sigint()
            try:
                cluster = make_cluster()
                client = make_client(cluster)
            finally:
                _restore_mask(blocked)  # a Ctrl-C held meanwhile is noted here
        if signals.deferred_count() != held:
            raise KeyboardInterrupt
    except BaseException:
        close(client, cluster, stopping=True)
        raise
    return client, cluster


def _block_sigint():
    """SIGINT blocked in this thread; the mask before (None where there are no masks).

    multiprocessing's resource tracker is started first: starting it (at the first
    process or semaphore of the spawn context: inside the cluster's start, from its
    event-loop thread) ends with SIG_UNBLOCK of SIGINT and SIGTERM in the thread that
    started it, not a restore, which unblocked the event-loop thread and every worker
    started after it (seen in /proc/PID/status: SigBlk 0 in the workers)."""
    if not hasattr(signal, 'pthread_sigmask'):  # not POSIX: nothing to inherit
        return None
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _restore_mask(old) -> None:
    if old is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def close(client, cluster, stopping: bool = False) -> None:
    """Close the client, then the cluster (either may be None).

    ``stopping``: the sweep ends early (a signal, or an error on its way out) with work
    in flight. Closing the scheduler then cancels the handlers still running (an
    update_graph of chunks just submitted: distributed logged 'ERROR' with a
    CancelledError traceback, 8 runs of 15 at load 20-27), and a nanny kills a worker
    still inside a chunk after 4 s ('Worker process still alive ... killing'); both are
    the stop the user asked for, not news, so distributed's log in this process (the
    scheduler's and the nannies') is silenced first. A normal end closes an idle
    cluster, whose log stays as it is.
    """
    if stopping or signals.seen():
        quiet_distributed_log()
    try:
        if client is not None:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def quiet_distributed_log() -> None:
    """distributed's loggers in this process say nothing more (each has its own level:
    the config sets some, e.g. distributed.client)."""
    import logging

    off = logging.CRITICAL + 1
    logging.getLogger('distributed').setLevel(off)
    for name in list(logging.root.manager.loggerDict):
        if name.startswith('distributed.'):
            logging.getLogger(name).setLevel(off)


#: the most a Dask scheduler's first message (its handshake: versions, compression, a
#: few hundred bytes) may declare; distributed allocates what a peer declares, so a
#: service that is not Dask ('HTTP/1.1' read as a length) asked for 3 EiB (a traceback),
#: and a smaller lie would have been allocated
MAX_HANDSHAKE_BYTES = 1 << 20


def _probe_scheduler(address: str) -> None:
    """SweepError unless the service at tcp://HOST:PORT opens as a Dask scheduler does: it
    sends its handshake first, a message of at most MAX_HANDSHAKE_BYTES (distributed's
    frame: its length as a little-endian uint64). Checked before distributed reads it."""
    import socket
    import struct

    host, _, port = address[len('tcp://'):].rpartition(':')
    host = host.strip('[]')
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT) as sock:
            head = b''
            while len(head) < 8:
                part = sock.recv(8 - len(head))
                if not part:
                    break
                head += part
    except (OSError, TimeoutError) as exc:
        raise SweepError(f'cannot reach the Dask scheduler at {address} within '
                         f'{CONNECT_TIMEOUT:g} s ({type(exc).__name__}); start one with '
                         "'dask scheduler' or use --scheduler local:N") from None
    n = struct.unpack('<Q', head)[0] if len(head) == 8 else None
    if n is None or not 0 < n <= MAX_HANDSHAKE_BYTES:
        what = ('closed the connection' if n is None else
                f"opened with a message of {n} bytes, where a scheduler's handshake has at "
                f'most {MAX_HANDSHAKE_BYTES}')
        raise SweepError(f'{address} is not a Dask scheduler (it {what}); start one with '
                         "'dask scheduler' or use --scheduler local:N")


def connect(kind, dashboard: int | None = None):
    """(client, cluster) for a checked scheduler, or (None, None) for the thread pool."""
    if kind is None:
        return None, None
    return _dask_client(kind, dashboard)


def run_plan(plan: Plan, chunk_size: int, cache: Cache, kind=None, client=None,
             jobs: int | None = None, progress: bool = True, on_chunk=None,
             retries: int = RETRIES):
    """Run every chunk not in ``cache``; returns (results by chunk, failed chunk ids).

    ``client``: a connected Dask client (from ``connect``); else the thread pool of
    ``jobs`` threads (default: every core). ``on_chunk(chunk_id)`` is called as each
    chunk's result is saved (tests use it).
    """
    cache.open()
    specs = chunk_specs(plan, chunk_size)
    results, todo = {}, []
    for s in specs:
        r = cache.load(s['chunk'])
        if r is None:
            todo.append(s)
        else:
            results[s['chunk']] = r
    bar = Progress(plan.size, sum(len(r['index']) for r in results.values())) if progress \
        else None
    failed = {}

    def finish(spec, result):
        cache.save(spec['chunk'], result)
        results[spec['chunk']] = result
        if bar:
            bar.advance(len(spec['index']))
        if on_chunk:
            on_chunk(spec['chunk'])

    if not todo:
        return results, failed
    _run_todo(todo, finish, failed, cache, client, jobs, retries)
    lost = sorted(set(s['chunk'] for s in specs) - set(results) - set(failed))
    for c in lost:  # never silently missing: a chunk with no result is a failed chunk
        failed[c] = 'no result came back for it'
    return results, failed


def _run_todo(todo, finish, failed, cache, client, jobs, retries):
    if client is None:
        jobs = jobs or os.cpu_count() or 1
        with ThreadPoolExecutor(max_workers=min(jobs, len(todo))) as pool:
            futs = {pool.submit(_with_retries, s, retries): s for s in todo}
            try:
                for f in as_completed(futs):
                    spec = futs[f]
                    try:
                        finish(spec, f.result())
                    except Exception as exc:  # noqa: BLE001 - reported, the others go on
                        failed[spec['chunk']] = f'{type(exc).__name__}: {exc}'
            except BaseException:  # a signal: start nothing more (running chunks finish)
                pool.shutdown(wait=False, cancel_futures=True)
                raise
    else:
        from distributed import as_completed as dask_completed

        futs = {}
        for s in todo:
            f = client.submit(run_chunk, s, key=f'bridge-sweep-{cache.digest}-{s["chunk"]}',
                              retries=retries, pure=False)
            futs[f.key] = (f, s)
        for f in dask_completed([f for f, _ in futs.values()]):
            spec = futs[f.key][1]
            try:
                finish(spec, f.result())
            except Exception as exc:  # noqa: BLE001 - includes KilledWorker
                failed[spec['chunk']] = f'{type(exc).__name__}: {exc}'
            f.release()


def _with_retries(spec, retries):
    for attempt in range(retries + 1):
        try:
            return run_chunk(spec)
        except Exception:
            if attempt == retries:
                raise
    raise AssertionError('unreachable')


def assemble(plan: Plan, chunk_size: int, results: dict) -> dict:
    """Per-member columns of the whole plan; members of missing chunks are 'missing'."""
    n = plan.size
    cols = {
        'outcome': np.full(n, MISSING, dtype=np.int8),
        'amplitude_m': np.full(n, np.nan),
        'settle_time_s': np.full(n, np.nan),
        'other_modes_fraction': np.full(n, np.nan),
        'steps': np.zeros(n, dtype=np.int64),
        'seed': np.zeros(n, dtype=np.int64),
        'chunk': np.full(n, -1, dtype=np.int64),
    }
    extra = ('time_to_gallop_s', 'max_amplitude_m') if plan.turbulent else ()
    for k in extra:
        cols[k] = np.full(n, np.nan)
    for s in chunk_specs(plan, chunk_size):
        cols['chunk'][s['index']] = s['chunk']
    for r in results.values():
        idx = r['index']
        for k in ('outcome', 'amplitude_m', 'settle_time_s', 'other_modes_fraction', 'steps',
                  'seed') + extra:
            cols[k][idx] = r[k]
    return cols
