"""A live Foxglove connection without a ROS install: the bridge's topics on a Foxglove
WebSocket server (the ``foxglove-sdk`` package), bound to 127.0.0.1.

``FoxgloveSink.write(topic, type_name, cdr, log_time_ns)`` takes what the in-process
recorder takes: each message's CDR bytes, the same bytes the node published. A topic's
channel is advertised with its ROS 2 schema (``ros2msg``, the text rosbag2 stores:
``msgs_adapter.mcap.schemas.schema_text``) and ``cdr`` encoding, so Foxglove's app
(``ws://127.0.0.1:8765``) decodes them as it decodes a ROS 2 bag; nothing is handed to
the server for a channel no client subscribes to.

A latched topic (``latch(topic)``: bridge/description, transient local on ROS) keeps its
latest message, and every new subscriber of its channel gets it soon after subscribing,
as a late ROS subscriber gets a transient-local topic's last sample: a client that
connects long after the description was published still learns the run. (The SDK logs to
all of a channel's subscribers at once, so the earlier ones get that message again: it is
state, the same bytes. A storm of subscriptions is answered at most once per
``RESEND_PERIOD_S`` per topic.)

The audience never sets the simulation's pace (issue 31.9). ``write`` runs on the node's
tick, and the SDK copies each message to every subscriber there, so:

- each client has its own bounded queue (the SDK's ``message_backlog_size``,
  ``CLIENT_BACKLOG`` messages): a client that reads slowly or never loses its own oldest
  messages, and holds at most that many in memory;
- the whole audience costs the tick at most ``TICK_SHARE`` of the wall time (measured
  around the SDK's calls), and is handed at most ``FANOUT_PER_S`` client-messages and
  ``FANOUT_BYTES_PER_S`` bytes a second: over that, every topic offered faster than
  ``THIN_FLOOR_HZ`` is thinned by the same factor (never below that rate), so a numerous
  audience gets fewer frames each, and the tick's cost stays bounded (a loaded machine,
  where each call takes longer, thins more);
- when clients leave, the memory their queues held is given back to the system
  (glibc's ``malloc_trim``), so the node's RSS comes back down.

``dropped`` counts the messages thinned away; ``subscriptions`` the live subscriptions.

The audience is capped: at most ``MAX_CLIENTS`` clients at once (``max_clients``,
``--foxglove-clients``). The SDK offers no way to refuse or drop a client, so a watcher
thread (``_Doorman``) looks at the process's own sockets every ``DOOR_PERIOD_S`` (Linux'
``/proc/self/fd``; a duplicate of each new socket, kept only while it is looked at),
admits the connections to the server's port in the order it first sees them, and shuts
down (``shutdown(2)``) each one beyond the cap: the SDK then sees that client go, as if
it had hung up. ``refused`` counts them, with one warning line per ``LOG_PERIOD_S`` at
most. A refused client may be advertised the channels before it is cut (at most one
period); the clients admitted are never touched. Elsewhere than Linux there is no cap.

Shutdown is bounded whatever the clients do (``close``). Two things could hang it, both
seen under load (issue 31): the SDK's Rust threads log through Python's ``logging``
(pyo3-log), which needs the GIL, and some of those records are logged while an SDK lock
is held (a client's subscription to a channel it was never advertised: an error logged
under that client's channel map); ``Channel.close`` and ``Channel.log`` hold the GIL
while they wait for the same locks, so a hostile client's storm of such subscriptions
deadlocked ``close`` (and could ``write``). And the SDK's ``stop`` waits, without a
limit, for every client to take its Close frame, which a client that stopped reading
never does. So:

- the SDK's own log records are switched off (its ``disable_logging``: Rust's log level
  set to off, so no SDK thread ever needs the GIL to log) -- they were about clients'
  misbehaviour (a broken pipe per queued message, a client's bad message echoed);
- the listener's callbacks (the SDK's threads) only note who subscribed, under a lock
  of ours that is never held across a call into the SDK; the latched resend is made on
  the next ``write``, on the writer's thread;
- ``close`` stops the server first, then closes the channels (no client left to
  contend with), both on a thread of their own (the SDK releases the GIL while it
  waits), and returns after at most ``CLOSE_DEADLINE_S``: past that, one warning line,
  counted in ``stop_overruns``, and what is left ends with the process.
"""
from __future__ import annotations

import logging
import sys
import threading
import time

from bridge_sim.errors import RosError

DEFAULT_PORT = 8765
HOST = '127.0.0.1'
#: messages the SDK queues per client before it drops that client's oldest
CLIENT_BACKLOG = 256
#: the share of the wall time the SDK's calls may take on the tick
TICK_SHARE = 0.1
#: client-messages a second handed to the server for the whole audience (2-9 us each on
#: the tick, measured on a loaded 2-core machine), and bytes a second
FANOUT_PER_S = 50_000
FANOUT_BYTES_PER_S = 50e6
#: a topic offered at most this often [Hz] is never thinned (/diagnostics, markers, ...)
THIN_FLOOR_HZ = 5.0
#: the window over which the offered rates are measured [s]
WINDOW_S = 0.5
#: a latched topic's latest is sent to new subscribers at most this often [s]
RESEND_PERIOD_S = 0.2
#: after the last subscription of a client goes, its memory is returned this late [s]
TRIM_DELAY_S = 1.0
#: ``close`` waits at most this long for the server to stop [s] (module doc)
CLOSE_DEADLINE_S = 5.0
#: the most clients served at once (module doc; --foxglove-clients)
MAX_CLIENTS = 64
#: how often the watcher looks for new connections [s]
DOOR_PERIOD_S = 0.25
#: one warning line about refused clients at most this often [s]
LOG_PERIOD_S = 5.0


class FoxgloveError(RosError):
    """The Foxglove server could not start (port in use, package missing)."""


def check_max_clients(n: int) -> None:
    """``--foxglove-clients``: 1..100000 (checked before any work)."""
    if not 1 <= int(n) <= 100_000:
        raise FoxgloveError(f'--foxglove-clients {n} must be 1..100000 (the most clients '
                            f'served at once; default {MAX_CLIENTS})')


class FoxgloveSink:
    """A Foxglove WebSocket server on ``host``:``port`` carrying the written messages."""

    def __init__(self, port: int = DEFAULT_PORT, *, host: str = HOST,
                 name: str = 'bridge_sim', backlog: int = CLIENT_BACKLOG,
                 fanout_per_s: float = FANOUT_PER_S,
                 fanout_bytes_per_s: float = FANOUT_BYTES_PER_S,
                 max_clients: int = MAX_CLIENTS):
        try:
            import foxglove
        except ImportError:
            raise FoxgloveError('--foxglove needs the foxglove-sdk package: pip install '
                                '-r requirements.lock (./run.sh does)') from None
        if not 0 <= int(port) <= 65535:
            raise FoxgloveError(f'--foxglove-port {port} must be 0..65535')
        check_max_clients(max_clients)
        quiet_sdk_log()
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels: dict = {}
        self._latched: set[str] = set()
        self._latest: dict[str, tuple[bytes, int]] = {}  # latched topic -> its last message
        self._lock = threading.Lock()  # the listener runs on the server's threads
        self._subs: dict[str, set[tuple[int, int]]] = {}  # topic -> {(client, channel)}
        self._clients: dict[int, int] = {}  # client id -> its subscriptions
        self._resend_due: set[str] = set()
        self._resent_at: dict[str, float] = {}
        self._trim: threading.Timer | None = None
        self.fanout_per_s = float(fanout_per_s)
        self.fanout_bytes_per_s = float(fanout_bytes_per_s)
        self._thin = _Thinning(self)
        try:
            self.server = foxglove.start_server(name=name, host=host, port=int(port),
                                                context=self._context,
                                                server_listener=_Listener(self),
                                                message_backlog_size=int(backlog))
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise FoxgloveError(f'cannot serve Foxglove on {host}:{port}: {exc} (pick '
                                'another --foxglove-port)') from None
        finally:
            quiet_sdk_log()  # again: the SDK's first server installs its logger
        self.host = host
        self.port = self.server.port
        self.messages = 0  # written to the sink
        self.dropped = 0  # thinned away (a numerous audience)
        self.stop_overruns = 0  # closes that gave up waiting for the server (module doc)
        self.max_clients = int(max_clients)
        self._door = _Doorman(self.port, self.max_clients)
        self._door.start()

    @property
    def clients(self) -> int:
        """The connections admitted and still open (module doc)."""
        return len(self._door._admitted)

    @property
    def refused(self) -> int:
        """Clients cut for being beyond ``max_clients`` (module doc)."""
        return self._door.refused

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    @property
    def subscriptions(self) -> int:
        with self._lock:
            return sum(len(s) for s in self._subs.values())

    def _channel(self, topic: str, type_name: str):
        ch = self._channels.get(topic)
        if ch is None:
            from msgs_adapter.mcap.schemas import schema_text

            schema = self._foxglove.Schema(name=type_name, encoding='ros2msg',
                                           data=schema_text(type_name).encode())
            ch = self._channels[topic] = self._foxglove.Channel(
                topic, schema=schema, message_encoding='cdr', context=self._context)
        return ch

    def latch(self, topic: str) -> None:
        """Keep ``topic``'s latest message for every later subscriber (see the module)."""
        self._latched.add(topic)

    def write(self, topic: str, type_name: str, cdr: bytes, log_time_ns: int) -> None:
        if self.server is None:
            return  # closed
        self.messages += 1
        ch = self._channel(topic, type_name)  # advertised from the first message on
        latched = topic in self._latched
        if latched:
            self._latest[topic] = (bytes(cdr), int(log_time_ns))
        if self._resend_due:
            self._resend()
        subs = len(self._subs.get(topic, ()))
        if not subs:
            return
        if latched:
            ch.log(bytes(cdr), log_time=int(log_time_ns))
        elif self._thin.admit(topic, subs, len(cdr)):
            t0 = time.perf_counter()
            ch.log(bytes(cdr), log_time=int(log_time_ns))
            self._thin.spent(subs, time.perf_counter() - t0)
        else:
            self.dropped += 1

    # --- the listener's side (the server's threads) -----------------------------------------
    def _subscribed(self, client_id: int, channel_id: int, topic: str) -> None:
        with self._lock:
            self._subs.setdefault(topic, set()).add((client_id, channel_id))
            self._clients[client_id] = self._clients.get(client_id, 0) + 1
            if topic in self._latched:
                self._resend_due.add(topic)  # sent by the next write (module doc)

    def _unsubscribed(self, client_id: int, channel_id: int, topic: str) -> None:
        with self._lock:
            subs = self._subs.get(topic)
            if subs is None or (client_id, channel_id) not in subs:
                return
            subs.discard((client_id, channel_id))
            left = self._clients[client_id] = self._clients[client_id] - 1
            if left <= 0:
                del self._clients[client_id]
                if self._trim is None:  # its queue goes when the server drops it
                    self._trim = threading.Timer(TRIM_DELAY_S, self._give_back)
                    self._trim.daemon = True
                    self._trim.start()

    def _resend(self) -> None:
        """The latest of each latched topic due, to its subscribers (at most once per
        RESEND_PERIOD_S per topic; the rest wait for a later write)."""
        now = time.monotonic()
        with self._lock:
            due = [t for t in self._resend_due
                   if now - self._resent_at.get(t, -1e9) >= RESEND_PERIOD_S]
            for t in due:
                self._resend_due.discard(t)
                self._resent_at[t] = now
        for t in due:
            latest, ch = self._latest.get(t), self._channels.get(t)
            if latest is not None and ch is not None:
                ch.log(latest[0], log_time=latest[1])

    def _give_back(self) -> None:
        with self._lock:
            self._trim = None
        malloc_trim()

    def close(self, deadline_s: float = CLOSE_DEADLINE_S) -> bool:
        """Stop serving (module doc): the server first, then the channels, on a thread of
        their own; returns after at most ``deadline_s``, True when all was closed, False
        (one warning line, ``stop_overruns``) when the server was still waiting for its
        clients. Idempotent."""
        server, self.server = getattr(self, 'server', None), None
        trim = getattr(self, '_trim', None)
        if trim is not None:
            trim.cancel()
        door = getattr(self, '_door', None)
        if door is not None:
            door.stop()
        if server is None:
            return True
        channels, self._channels = list(self._channels.values()), {}
        done = threading.Event()

        def stop():
            try:
                server.stop()  # the SDK waits for its clients with the GIL released
                for ch in channels:
                    ch.close()  # no client left: nothing holds the SDK's locks
            finally:
                done.set()

        threading.Thread(target=stop, name='foxglove-stop', daemon=True).start()
        if done.wait(deadline_s):
            return True
        self.stop_overruns += 1
        print(f'foxglove: warning: the server did not stop within {deadline_s:g} s (a '
              'client that stopped reading keeps it waiting); it ends with the process',
              file=sys.stderr, flush=True)
        return False


class _Thinning:
    """The audience's fan-out budget (module doc): per window of WINDOW_S, the offered
    client-messages and bytes, and the time the admitted ones took, set one factor ``k``
    for the next window; a topic offered at ``r`` Hz then passes a share
    ``max(1/k, THIN_FLOOR_HZ/r)`` of its messages, evenly (a per-topic credit)."""

    def __init__(self, sink: FoxgloveSink, clock=time.monotonic):
        self.sink = sink
        self.clock = clock
        self.k = 1.0
        self._start = clock()
        self._offered: dict[str, int] = {}  # topic -> messages this window
        self._units = 0  # client-messages this window
        self._bytes = 0.0
        self._admitted = 0  # client-messages handed over this window
        self._spent_s = 0.0  # and the time they took
        self._rate: dict[str, float] = {}  # topic -> offered Hz, the last window
        self._credit: dict[str, float] = {}

    def admit(self, topic: str, subs: int, size: int) -> bool:
        now = self.clock()
        if now - self._start >= WINDOW_S:
            self._roll(now)
        self._offered[topic] = self._offered.get(topic, 0) + 1
        self._units += subs
        self._bytes += subs * size
        if self.k <= 1.0:
            return True
        rate = self._rate.get(topic, 0.0)
        if rate <= THIN_FLOOR_HZ:
            return True
        share = max(1.0 / self.k, THIN_FLOOR_HZ / rate)
        credit = self._credit.get(topic, 1.0) + share
        if credit >= 1.0:
            self._credit[topic] = credit - 1.0
            return True
        self._credit[topic] = credit
        return False

    def spent(self, subs: int, seconds: float) -> None:
        self._admitted += subs
        self._spent_s += seconds

    def _roll(self, now: float) -> None:
        span = now - self._start
        self._rate = {t: n / span for t, n in self._offered.items()}
        # what handing over everything offered would have cost, at this window's price
        cost = self._spent_s / self._admitted * self._units if self._admitted else 0.0
        self.k = max(1.0, cost / (TICK_SHARE * span),
                     self._units / span / self.sink.fanout_per_s,
                     self._bytes / span / self.sink.fanout_bytes_per_s)
        self._start, self._offered, self._units, self._bytes = now, {}, 0, 0.0
        self._admitted, self._spent_s = 0, 0.0


class _Doorman(threading.Thread):
    """The client cap (module doc): every DOOR_PERIOD_S, the process's new sockets that
    are established TCP connections to the server's ``port`` are admitted in the order
    first seen, up to ``cap`` at once; each one beyond it is shut down, through a
    duplicate of its descriptor whose inode is checked (a number reused meanwhile is
    never touched) and closed at once. No other socket is ever duplicated."""

    def __init__(self, port: int, cap: int, fd_dir: str = '/proc/self/fd'):
        super().__init__(name='foxglove-clients', daemon=True)
        self.port, self.cap, self.fd_dir = int(port), int(cap), fd_dir
        self.refused = 0
        self._admitted: set[int] = set()  # socket inodes
        self._seen: set[int] = set()  # inodes looked at (admitted, refused, or not ours)
        self._stop_event = threading.Event()
        self._warned_at = -1e9
        self._held = 0  # refusals not yet reported

    def stop(self) -> None:
        """End the watch; the refusals not yet reported get their line."""
        self._stop_event.set()
        if self.is_alive() and self is not threading.current_thread():
            self.join(timeout=1.0)  # at most one sweep
        self._warned_at = -1e9
        self._warn()

    def run(self) -> None:
        import os

        if not os.path.isdir(self.fd_dir):
            return  # not Linux: no cap (module doc)
        while not self._stop_event.wait(DOOR_PERIOD_S):
            try:
                self.sweep()
            except Exception:  # noqa: BLE001 - the watcher must not end the node
                continue

    def sweep(self) -> int:
        """One look (the thread's loop, and tests): returns the connections refused."""
        import os

        live: dict[int, int] = {}  # inode -> fd, the sockets now
        for name in os.listdir(self.fd_dir):
            try:
                link = os.readlink(f'{self.fd_dir}/{name}')
            except OSError:
                continue  # closed meanwhile
            if link.startswith('socket:['):
                live[int(link[8:-1])] = int(name)
        self._admitted &= live.keys()
        self._seen &= live.keys()
        new = live.keys() - self._seen
        refused = 0
        if new:
            ours = self._connections()
            for inode in sorted(new, key=live.get):
                self._seen.add(inode)
                if inode not in ours:
                    continue  # not a connection to the server (DDS, the clients' ends...)
                if len(self._admitted) < self.cap:
                    self._admitted.add(inode)
                elif self._cut(live[inode], inode):
                    refused += 1
        if refused:
            self.refused += refused
            self._held += refused
        self._warn()
        return refused

    def _connections(self) -> set[int]:
        """The inodes of the established TCP connections whose local port is ours
        (``/proc/net/tcp`` and ``tcp6``: state 01)."""
        inodes: set[int] = set()
        for table in ('/proc/net/tcp', '/proc/net/tcp6'):
            try:
                with open(table) as f:
                    next(f, None)
                    for line in f:
                        parts = line.split()
                        if len(parts) > 9 and parts[3] == '01' and \
                                int(parts[1].rsplit(':', 1)[1], 16) == self.port:
                            inodes.add(int(parts[9]))
            except (OSError, ValueError):
                continue
        return inodes

    @staticmethod
    def _cut(fd: int, inode: int) -> bool:
        """Shut the connection ``fd`` down, through a duplicate whose inode is checked
        (the number may have been reused meanwhile)."""
        import os
        import socket

        try:
            dup = os.dup(fd)
        except OSError:
            return False
        try:
            if os.fstat(dup).st_ino != inode:
                os.close(dup)
                return False
            s = socket.socket(fileno=dup)  # a TCP socket of the server's, non-blocking
        except OSError:
            os.close(dup)
            return False
        try:
            s.shutdown(socket.SHUT_RDWR)
            return True
        except OSError:
            return False
        finally:
            s.close()

    def _warn(self) -> None:
        now = time.monotonic()
        if not self._held or now - self._warned_at < LOG_PERIOD_S:
            return
        self._warned_at = now
        n, self._held = self._held, 0
        print(f'foxglove: warning: {n} client(s) refused: at most {self.cap} are served at '
              f'once ({self.refused} refused in all; --foxglove-clients raises the cap)',
              file=sys.stderr, flush=True)


class _Listener:
    """The server's listener (``foxglove.websocket.ServerListener``): who is subscribed
    to what (the fan-out budget and the latched topics' resend)."""

    def __init__(self, sink: FoxgloveSink):
        self.sink = sink

    def on_subscribe(self, client, channel) -> None:
        self.sink._subscribed(client.id, channel.id, channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        self.sink._unsubscribed(client.id, channel.id, channel.topic)


def malloc_trim() -> bool:
    """Return the C heap's free memory to the system (glibc; False elsewhere)."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6')
        return bool(libc.malloc_trim(0))
    except (OSError, AttributeError):
        return False


def quiet_sdk_log() -> bool:
    """Switch the SDK's own log records off (module doc: an SDK thread that logs needs
    the GIL, sometimes while it holds a lock that a call holding the GIL waits for).
    Its Rust side's level is set to off (``disable_logging``, which the SDK's
    ``set_log_level`` cannot do once a server has started); an SDK without it gets its
    Python loggers set above CRITICAL, so its records are dropped on the Rust side after
    the first of each kind. True when the first way was there."""
    logging.getLogger('foxglove').setLevel(logging.CRITICAL + 1)
    try:
        from foxglove import _foxglove_py
    except ImportError:
        return False
    off = getattr(_foxglove_py, 'disable_logging', None)
    if off is None:
        return False
    off()
    return True
