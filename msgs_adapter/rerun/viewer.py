"""Where a Rerun stream goes: a file, a running viewer, a web viewer served here, stdout.

``start_viewer(mode, target)`` returns a ``Viewer``: the ``rerun.RecordingStream`` to log
to, plus the server process it started, if any, which it owns. ``Viewer.close()`` (or
leaving its ``with`` block) flushes the stream and stops that process and its process
group; a ``weakref.finalize`` does the same if the Viewer is dropped or the interpreter
exits. No module-level registry of processes.

Servers started here listen on 127.0.0.1 unless asked otherwise (Rerun's own
``serve_grpc``/``serve_web_viewer``/``spawn`` bind 0.0.0.0, so the ``rerun`` CLI is used).
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from collections.abc import Callable
from pathlib import Path
from urllib.parse import quote, urlsplit

import rerun as rr

from .common import ViewerError

MODES = ('spawn', 'save', 'connect', 'serve', 'stdout')
DEFAULT_GRPC_PORT = 9876
GRPC_FLUSH_TIMEOUT_S = 10.0  # what close() waits for a viewer to take the last data


def has_display() -> bool:
    """True if a local viewer window can open here (X11 or Wayland)."""
    return bool(os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY'))


def rerun_executable() -> str:
    """The rerun binary itself (the ``rerun`` console script wraps it in a child process).

    RERUN_CLI_PATH if set, else the binary shipped in rerun-sdk's ``rerun_cli``, else
    ``rerun`` beside this interpreter or on PATH.
    """
    if os.environ.get('RERUN_CLI_PATH'):
        return os.environ['RERUN_CLI_PATH']
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).parent / 'rerun'
        if binary.exists():
            return str(binary)
    except ImportError:
        pass
    here = Path(sys.executable).parent / 'rerun'
    if here.exists():
        return str(here)
    found = shutil.which('rerun')
    if not found:
        raise ViewerError('the rerun executable was not found (pip install rerun-sdk==0.41.0)')
    return found


def port_open(host: str, port: int, timeout: float = 0.2) -> bool:
    """True if something accepts TCP connections on host:port within ``timeout`` s."""
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def _url_host(host: str) -> str:
    if host in ('0.0.0.0', '::'):
        return '127.0.0.1'
    return f'[{host}]' if ':' in host else host


def _shown(value, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters (an error never echoes a flood)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + '...'


def _grpc_address(url: str) -> tuple[str, int]:
    """(host, port) of a rerun+http(s):// or rerun:// URL; ViewerError if it is not one."""
    if not url.startswith(('rerun://', 'rerun+http://', 'rerun+https://')):
        raise ViewerError(f'a Rerun URL looks like rerun+http://HOST:PORT/proxy, got '
                          f'{_shown(url)}')
    try:
        parts = urlsplit(url.split('+', 1)[-1] if url.startswith('rerun+') else url)
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise ViewerError(f'bad Rerun URL {_shown(url)}: {exc}') from None
    if not host:
        raise ViewerError(f'bad Rerun URL {_shown(url)}: no host')
    if port is None:
        port = 443 if url.startswith('rerun+https://') else DEFAULT_GRPC_PORT
    return host, port


# --- a server process we own ----------------------------------------------------------------
try:
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl if sys.platform == 'linux' else None
except (OSError, AttributeError):
    _PRCTL = None
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child, before exec
    # the kernel sends SIGTERM to the server if this process dies, even by SIGKILL
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _stop_group(proc: subprocess.Popen, log, timeout: float = 5.0) -> None:
    """Stop ``proc``'s process group (it leads it: start_new_session), then close its log."""
    def signal_group(sig):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)

    try:
        if proc.poll() is None:
            signal_group(signal.SIGTERM)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                signal_group(signal.SIGKILL)
                proc.wait(timeout=timeout)
        else:
            signal_group(signal.SIGTERM)  # a child may outlive its parent
    finally:
        if log is not None:
            log.close()


class ServerProcess:
    """``rerun ARGS`` started here and stopped with ``stop()`` (or when garbage collected
    or at interpreter exit). Its output goes to a temporary file (a pipe nobody reads
    could fill and stall it); ``tail()`` returns the end of it for error messages."""

    def __init__(self, args: list[str], host: str, ports: list[int], timeout: float):
        probe = _url_host(host).strip('[]')
        for port in ports:
            if port_open(probe, port):
                raise ViewerError(f'port {port} on {probe} is in use (another Rerun viewer or '
                                  'server?): choose other ports')
        env = dict(os.environ)
        env.setdefault('RERUN_ANALYTICS', '0')
        self.log = tempfile.TemporaryFile()
        # its own process group: stopping it stops any child it has, and a Ctrl-C in the
        # terminal reaches only us (we stop it, after the last data is delivered)
        self.proc = subprocess.Popen(
            [rerun_executable(), *args], stdin=subprocess.DEVNULL, stdout=self.log,
            stderr=subprocess.STDOUT, env=env, start_new_session=True,
            preexec_fn=_die_with_parent if _PRCTL is not None else None)
        self._finalizer = weakref.finalize(self, _stop_group, self.proc, self.log, 2.0)
        try:
            self._wait_for_port(probe, ports[0], timeout)
        except ViewerError:
            self.stop()
            raise

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def _wait_for_port(self, host: str, port: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise ViewerError(f'the rerun server exited (code {self.proc.returncode}) '
                                  f'before listening on {host}:{port}: {self.tail()}'.rstrip(': '))
            if port_open(host, port):
                return
            time.sleep(0.05)
        raise ViewerError(f'the rerun server did not listen on {host}:{port} within '
                          f'{timeout:g} s')

    def tail(self, n: int = 800) -> str:
        if self.log.closed:
            return ''
        self.log.seek(0)
        return self.log.read().decode(errors='replace').strip()[-n:]

    def stop(self) -> None:
        """Stop the server and its process group; idempotent."""
        self._finalizer()


# --- the Viewer -----------------------------------------------------------------------------
class Viewer:
    """A RecordingStream and where it goes; owns the server process started for it.

    Attributes: ``rec`` (log to this), ``mode``, ``url`` (gRPC URL for connect/serve/
    spawn), ``web_url`` (serve), ``path`` (save: the final file), ``server``
    (``ServerProcess`` or None).
    """

    def __init__(self, rec: rr.RecordingStream, mode: str, *, url: str | None = None,
                 web_url: str | None = None, path: Path | None = None,
                 part: Path | None = None, server: ServerProcess | None = None):
        self.rec, self.mode = rec, mode
        self.url, self.web_url = url, web_url
        self.path, self._part = path, part
        self.server = server
        self.closed = False

    @property
    def process(self) -> subprocess.Popen | None:
        return None if self.server is None else self.server.proc

    def flush(self) -> None:
        """Hand everything logged so far to the sink (bounded wait for a remote viewer)."""
        if self.mode in ('connect', 'serve', 'spawn'):
            try:
                self.rec.flush(timeout_sec=GRPC_FLUSH_TIMEOUT_S)
            except RuntimeError as exc:
                raise ViewerError(f'the Rerun viewer at {self.url} did not take the data: '
                                  f'{exc}') from None
        else:
            self.rec.flush()

    def serve_until_stopped(self, stop: Callable[[], bool], poll_s: float = 0.2) -> None:
        """Keep a served web viewer up until ``stop()`` is true or the server exits."""
        if self.server is None:
            return
        while not stop() and self.server.running():
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.server.proc.wait(timeout=poll_s)

    def close(self, *, success: bool = True) -> None:
        """Flush and disconnect; a save with ``atomic`` is renamed to its path only on
        success (else removed); stop the server started here. Idempotent."""
        if self.closed:
            return
        self.closed = True
        problem = None
        try:
            if success:
                try:
                    self.flush()
                except ViewerError as exc:
                    problem = exc
            self.rec.disconnect()
            if self._part is not None:
                if success and problem is None:
                    os.replace(self._part, self.path)
                else:
                    self._part.unlink(missing_ok=True)
        finally:
            if self.server is not None:
                self.server.stop()
        if problem is not None:
            raise problem

    def abort(self) -> None:
        """Close without keeping a partial file (``close(success=False)``)."""
        self.close(success=False)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(success=exc_type is None)


def _save_path(target: str | None, atomic: bool) -> tuple[Path, Path | None]:
    """(path, temporary path or None) for mode 'save', checked."""
    if not target:
        raise ViewerError("viewer mode 'save' needs a file path (e.g. run.rrd)")
    path = Path(target)
    if path.suffix != '.rrd':
        raise ViewerError(f'the Rerun file must end in .rrd, got {str(path)!r}')
    if path.is_symlink():
        raise ViewerError(f'{path} is a symbolic link: refusing to write through it '
                          '(give the real path, or remove the link)')
    if path.exists() and not path.is_file():
        raise ViewerError(f'cannot save to {path}: it exists and is not a regular file')
    if not path.parent.is_dir():
        raise ViewerError(f'cannot save {path}: directory {path.parent} does not exist')
    if not os.access(path.parent, os.W_OK):
        raise ViewerError(f'cannot save {path}: directory {path.parent} is not writable')
    if not atomic:
        return path, None
    # like mkstemp, but with the permissions any new file gets (0666 & ~umask)
    for _ in range(100):
        part = path.parent / f'.{path.stem}.{secrets.token_hex(4)}.rrd.part'
        try:
            os.close(os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        except OSError as exc:
            raise ViewerError(f'cannot save {path}: {exc.strerror}') from None
        return path, part
    raise ViewerError(f'cannot save {path}: no free temporary name in {path.parent}')


def start_viewer(mode: str, target: str | None = None, *, application_id: str = 'bridge_sim',
                 recording_id: str | None = None, bind: str = '127.0.0.1',
                 grpc_port: int = DEFAULT_GRPC_PORT, web_port: int = 9090, blueprint=None,
                 announce: Callable[[str], None] | None = None,
                 log_time: bool = False, timeout: float = 15.0,
                 connect_timeout: float = 2.0, atomic: bool = False) -> Viewer:
    """A new RecordingStream sending to a Rerun viewer or file (never the global one).

    Parameters
    ----------
    mode : 'spawn' | 'save' | 'connect' | 'serve' | 'stdout'
        spawn: start a native viewer on this machine (needs a display) listening on
        ``bind``:``grpc_port`` and stream to it (the window outlives this process).
        save: write the .rrd file ``target`` (never through a symbolic link).
        connect: stream to the viewer/proxy at URL ``target`` (default
        rerun+http://127.0.0.1:9876/proxy), which must accept a connection within
        ``connect_timeout`` s. serve: start ``rerun --serve-web`` bound to ``bind``
        (127.0.0.1 unless asked; ``target`` may give the address too) with the gRPC
        proxy on ``grpc_port`` and the web viewer on ``web_port``, and stream to it.
        stdout: write the stream to standard output (pipe into ``rerun -``).
    blueprint : rrb.Blueprint, optional
        Default blueprint for the viewer; ``RerunSink`` also sends its own.
    announce : callable, optional
        Receives one line saying where to look (default: printed on stderr).
    log_time : bool
        Also record Rerun's wall-clock 'log_time' timeline. Off by default: 'sim_time'
        is the timeline that means something (and for a converted recording log_time
        would be the conversion's clock), and it costs about 10 us per log call.
    timeout : float
        Seconds to wait for a viewer or server started here to listen [s].
    atomic : bool
        save: write to a hidden temporary file in the same directory, renamed to
        ``target`` by ``Viewer.close()`` only on success (an existing file survives a
        failed run).

    Returns a ``Viewer``; close it (``RerunSink.close`` does) to flush and stop the
    server started here.
    """
    say = announce or (lambda text: print(text, file=sys.stderr, flush=True))
    if mode not in MODES:
        raise ViewerError(f'viewer mode must be one of {", ".join(MODES)}, got {_shown(mode)}')
    for name, port in (('grpc_port', grpc_port), ('web_port', web_port)):
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise ViewerError(f'{name} must be a TCP port number 1-65535, got {_shown(port)}')
    # checks that need no stream first
    if mode == 'save':
        path, part = _save_path(target, atomic)
    elif mode == 'connect':
        url = target or f'rerun+http://127.0.0.1:{grpc_port}/proxy'
        host, port = _grpc_address(url)
        if not port_open(host, port, timeout=connect_timeout):
            raise ViewerError(f'no Rerun viewer is listening at {url} (nothing accepted a '
                              f'connection to {host}:{port} within {connect_timeout:g} s): '
                              'start one with: rerun, or use --save/--serve instead')
    elif mode == 'spawn' and not has_display():
        raise ViewerError("no display for a local viewer (DISPLAY is not set): use "
                          "'save PATH.rrd' and open the file elsewhere, or 'serve'")

    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    if not log_time:
        rec.set_log_time_enabled(False)
    if mode == 'save':
        rec.save(str(part or path), default_blueprint=blueprint)
        say(f'rerun: saving to {path} (open it with: rerun {path})')
        return Viewer(rec, mode, path=path, part=part)
    if mode == 'connect':
        rec.connect_grpc(url, default_blueprint=blueprint)
        say(f'rerun: streaming to {url}')
        return Viewer(rec, mode, url=url)
    if mode == 'stdout':
        rec.stdout(default_blueprint=blueprint)
        return Viewer(rec, mode)
    host = target or bind
    url = f'rerun+http://{_url_host(host)}:{grpc_port}/proxy'
    if mode == 'spawn':
        if port_open(_url_host(host).strip('[]'), grpc_port):
            # like rr.spawn: a viewer already listening there gets the data
            rec.connect_grpc(url, default_blueprint=blueprint)
            say(f'rerun: streaming to the viewer already listening at {url}')
            return Viewer(rec, mode, url=url)
        pid = _spawn_window(host, grpc_port, timeout)
        rec.connect_grpc(url, default_blueprint=blueprint)
        say(f'rerun: viewer started (pid {pid}), listening on {host}:{grpc_port}')
        return Viewer(rec, mode, url=url)
    # serve
    server = ServerProcess(['--serve-web', '--bind', host, '--port', str(grpc_port),
                            '--web-viewer-port', str(web_port)], host, [grpc_port, web_port],
                           timeout)
    rec.connect_grpc(url, default_blueprint=blueprint)
    web_url = f'http://{_url_host(host)}:{web_port}/?url={quote(url, safe="")}'
    say(f'rerun: web viewer at {web_url}  (server pid {server.pid})'
        + ('' if host in ('127.0.0.1', 'localhost', '::1') else
           f'  (listening on {host}: reachable from other machines)'))
    return Viewer(rec, mode, url=url, web_url=web_url, server=server)


def _spawn_window(host: str, port: int, timeout: float) -> int:
    """Start a native viewer window that outlives this process (like rr.spawn, but bound
    to ``host``: rr.spawn's listens on 0.0.0.0); its pid once it listens."""
    env = dict(os.environ)
    env.setdefault('RERUN_ANALYTICS', '0')
    proc = subprocess.Popen([rerun_executable(), '--bind', host, '--port', str(port),
                             '--expect-data-soon'], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    probe = _url_host(host).strip('[]')
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise ViewerError(f'the rerun viewer exited (code {proc.returncode}) before '
                              f'listening on {probe}:{port}')
        if port_open(probe, port):
            return proc.pid
        time.sleep(0.05)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    raise ViewerError(f'the rerun viewer did not listen on {probe}:{port} within {timeout:g} s')


def viewer_process(viewer: Viewer) -> subprocess.Popen | None:
    """The server process ``start_viewer`` started for ``viewer``, if any (or None)."""
    return viewer.process if isinstance(viewer, Viewer) else None


def stop_viewer(viewer) -> None:
    """Close a ``Viewer`` (flush, disconnect, stop its server), or flush and disconnect a
    bare RecordingStream."""
    if isinstance(viewer, Viewer):
        viewer.close()
    else:
        viewer.flush()
        viewer.disconnect()
