"""Recorder: raw (CDR) subscriptions that write the bridge topics to a BagWriter.

Used by ``bridge-sim record`` and in-process by tests. Log times are the DDS receive times
(wall clock), or with ``use_sim_time`` the node's ROS time from /clock, as
``ros2 bag record --use-sim-time`` does; the bag says which (``bridge_sim.log_time``).
"""
from __future__ import annotations

import sys
import threading
import time
from collections import deque
from fnmatch import fnmatchcase

from bridge_sim.io.paths import controls_escaped, plain
from bridge_sim.ros.guard import PeerGuard
from bridge_sim.sim import topics as bridge_topics
from msgs_adapter.mcap import BagWriteError, keep_last_qos, message_class, qos_yaml
from msgs_adapter.mcap.errors import MessageTooLargeError, TooManyTopicsError
from msgs_adapter.mcap.limits import MAX_MESSAGE_BYTES
from msgs_adapter.mcap.metadata import NOT_RECORDED_KEY, QUEUE_FULL_KEY, TOPICS_REFUSED_KEY

#: messages received before the first /clock, kept to be stamped with its time: at most
#: this many, and at most PRE_CLOCK_BYTES of them together
PRE_CLOCK_LIMIT = 10_000
PRE_CLOCK_BYTES = 64 * 2**20
#: what the recorder holds of messages received and not yet written [bytes]: its write
#: queue, between the DDS callbacks (which only take a message and queue it) and the
#: writer thread (which compresses and writes). A message that would take the queue past
#: this, or past QUEUE_MESSAGES messages, is not recorded, but counted and warned about:
#: a peer faster than the disk loses messages, it does not grow the recorder.
QUEUE_BYTES = 256 * 2**20
QUEUE_MESSAGES = 100_000
#: once this many bytes have passed through the queue since the last time, the writer
#: thread that finds the queue empty gives the C heap's free memory back to the system
#: (glibc's malloc_trim): DDS frees a long message once it is taken (the shipped
#: profile's DYNAMIC readers), but glibc kept about 240 MB of 100 x 20 MB in its free
#: lists (docs/hardening.md)
TRIM_BYTES = 64 * 2**20


def _types(types) -> str:
    return ', '.join(plain(t) for t in types)


class QueueFullError(RuntimeError):
    """A message that found the recorder's write queue full: not recorded."""


class _Warnings:
    """PeerGuard's logger: its rate-limited warnings as `bridge-sim record` lines."""

    @staticmethod
    def warning(text: str) -> None:
        print(f'bridge-sim record: warning: {text}', file=sys.stderr, flush=True)


def steady_clock():
    """An rclpy steady clock, for timers that must run whatever the node's time source."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def wanted_topics(namespaces, topics=None) -> dict[str, str | None]:
    """Fully qualified topic -> expected type (None: whatever the graph says)."""
    namespaces = list(namespaces) or ['/']
    if topics:
        return {bridge_topics.resolve(t, ns): None for t in topics for ns in namespaces}
    return {bridge_topics.resolve(t, ns): typ
            for t, typ in bridge_topics.TYPES.items() for ns in namespaces}


def wanted_patterns(namespaces, topics=None) -> dict[str, str]:
    """Fully qualified glob -> type of the bridge topics whose names depend on the node's
    configuration (the sensors' sensors/<name>/imu); none when topics are explicit."""
    if topics:
        return {}
    return {bridge_topics.resolve(p, ns): typ for p, typ in bridge_topics.PATTERNS.items()
            for ns in (list(namespaces) or ['/'])}


def subscription_qos(publisher_profiles, depth: int = 1000):
    """A QoS that matches every offered profile (as rosbag2 adapts its subscriptions).

    Best effort if any publisher is best effort (a reliable reader would not match it);
    transient local only if all publishers are. The depth is large so that a busy
    single-threaded executor does not drop samples at 1 kHz.
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    profiles = list(publisher_profiles)
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in profiles)
    transient = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return keep_last_qos(depth, best_effort=best_effort, transient_local=transient)


class Recorder:
    """Raw (CDR) subscriptions to the topics to record, created as they appear on the graph.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to subscribe with (its context and executor are the caller's). With
        ``use_sim_time`` it must have the ``use_sim_time`` parameter set (its clock follows
        /clock).
    writer : msgs_adapter.mcap.BagWriter
    topics : explicit topic names, or None for the bridge topics (bridge_sim.sim.topics.TYPES
        and the sensors' topics of bridge_sim.sim.topics.PATTERNS)
    all_topics : record every topic that has a publisher
    namespaces : namespaces in which relative names are resolved
    discovery_period_s : how often the graph is polled for new topics [s]
    use_sim_time : log time = the node's ROS time (from /clock) at receipt; messages that
        arrive before the first /clock are stamped with the first /clock time
    on_new_topic : called with (topic, type_name) when a subscription is made

    A write that fails (disk full) sets ``error`` (a BagWriteError) and stops recording;
    the caller checks ``error`` and stops.

    What a peer sends cannot stop it: a message longer than a recording holds
    (``msgs_adapter.mcap.limits.MAX_MESSAGE_BYTES``, checked on its length before anything
    else) is not recorded, counted per topic in ``oversize`` and in the bag's custom_data
    (``NOT_RECORDED_KEY``), and warned about at once, then at most once per 5 s per topic
    (``bridge_sim.ros.guard.PeerGuard``, the topic shown escaped); any other failure of a
    callback is counted and warned about the same way (``guard``). The callbacks only
    take and queue; a thread writes. A message that finds the write queue full
    (QUEUE_BYTES, QUEUE_MESSAGES) is not recorded, counted in ``queue_full`` and the bag's
    custom_data (``QUEUE_FULL_KEY``) and warned about alike. So the recorder holds at most
    QUEUE_BYTES of messages plus the writer's open chunk, whatever the peers send, and a
    callback never waits on the disk. (DDS's own queue, at most ``depth`` samples of any
    length a peer declares, fills only while this process gets less CPU than the peers
    send; under the shipped profile's DYNAMIC readers a sample costs what has arrived of
    it and is freed once taken, and the writer thread trims the C heap after TRIM_BYTES:
    docs/hardening.md.) ``destroy()`` writes what is queued, then stops the thread.
    """

    def __init__(self, node, writer, *, topics=None, all_topics: bool = False,
                 namespaces=('/',), discovery_period_s: float = 0.2, depth: int = 1000,
                 use_sim_time: bool = False, on_new_topic=None,
                 max_message_bytes: int = MAX_MESSAGE_BYTES) -> None:
        self.node = node
        self.writer = writer
        self.all_topics = bool(all_topics)
        self.wanted = {} if all_topics else wanted_topics(namespaces, topics)
        self.patterns = {} if all_topics else wanted_patterns(namespaces, topics)
        self.depth = int(depth)
        self.use_sim_time = bool(use_sim_time)
        self.on_new_topic = on_new_topic
        self.subscriptions: dict[str, object] = {}
        self.error: BagWriteError | None = None
        self.pre_clock_dropped = 0
        self.max_message_bytes = min(int(max_message_bytes), MAX_MESSAGE_BYTES)
        self.oversize: dict[str, int] = {}  # topic -> messages not recorded: too long
        self.queue_full: dict[str, int] = {}  # topic -> not recorded: the queue was full
        self.topics_refused: set[str] = set()  # not recorded: metadata.yaml was full
        self._queue: deque = deque()
        self._queued_bytes = 0
        self._untrimmed = 0  # bytes written since the last malloc_trim
        self._cond = threading.Condition()
        self._closing = False
        self._thread = threading.Thread(target=self._write_loop, name='recorder-write',
                                        daemon=True)
        self.guard = PeerGuard(_Warnings())
        self._thread.start()
        self._pending: list[tuple] = []
        self._pending_bytes = 0
        self._warned: set[str] = set()
        self._clock = node.get_clock()
        self.discover()
        # a steady-time timer: with use_sim_time the node's own clock waits for /clock
        self._timer = node.create_timer(discovery_period_s, self.discover,
                                        clock=steady_clock())

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for name, types in self.node.get_topic_names_and_types():
            if name in self.subscriptions or name in self.topics_refused or not types:
                continue
            expected = self.wanted.get(name)
            if expected is None:
                expected = next((typ for pat, typ in self.patterns.items()
                                 if fnmatchcase(name, pat) and name.count('/') ==
                                 pat.count('/')), None)
            if not self.all_topics and name not in self.wanted and expected is None:
                continue
            type_name = types[0]
            if expected is not None and expected not in types:
                self._warn(name, f'{plain(name)} has type {_types(types)}, not {expected}: '
                           'not recorded')
                continue
            type_name = expected or type_name
            if len(types) > 1:
                self._warn(name, f'{plain(name)} has several types ({_types(types)}); '
                           f'recording {plain(type_name)}')
            pubs = [p for p in self.node.get_publishers_info_by_topic(name)
                    if p.topic_type == type_name]
            if not pubs:
                continue  # only subscribers so far: nothing to record yet
            try:
                cls = message_class(type_name)
            except Exception as exc:  # noqa: BLE001 (an uninstalled type: skip that topic)
                self._warn(name, f'{plain(name)}: {controls_escaped(str(exc))}')
                continue
            profiles = [p.qos_profile for p in pubs]
            try:
                self.writer.add_topic(name, type_name, qos_yaml(profiles))
            except TooManyTopicsError as exc:  # the bag's metadata.yaml is full
                self.topics_refused.add(name)
                self.writer.note(TOPICS_REFUSED_KEY, str(len(self.topics_refused)))
                self._warn(name, str(exc))
                continue
            except BagWriteError as exc:
                self.error = self.error or exc
                return
            self.subscriptions[name] = self.node.create_subscription(
                cls, name, self._callback(name, type_name),
                subscription_qos(profiles, self.depth), raw=True)
            if self.on_new_topic is not None:
                self.on_new_topic(name, type_name)

    def _callback(self, topic: str, type_name: str):
        # takes the MessageInfo (DDS stamps): spin it on a SingleThreadedExecutor, as
        # rclpy 7.1.6's EventsExecutor fails on such callbacks ('SystemError: null
        # argument to internal routine')
        write = self._enqueue

        def on_message(data: bytes, info: dict) -> None:
            if len(data) > self.max_message_bytes:  # before it is kept or written
                self._too_long(topic, MessageTooLargeError(
                    f'a message of {len(data)} bytes, more than the '
                    f'{self.max_message_bytes} a recording holds: not recorded'))
                return
            if self.use_sim_time:
                log = self._clock.now().nanoseconds
                if log == 0:  # no /clock yet
                    if (len(self._pending) < PRE_CLOCK_LIMIT
                            and self._pending_bytes + len(data) <= PRE_CLOCK_BYTES):
                        self._pending.append((topic, type_name, data,
                                              info.get('source_timestamp') or None))
                        self._pending_bytes += len(data)
                    else:
                        self.pre_clock_dropped += 1
                    return
                if self._pending:
                    pending, self._pending = self._pending, []
                    self._pending_bytes = 0
                    for t, typ, d, pub in pending:
                        write(t, typ, d, log, pub)
            else:
                # log time = receive time (DDS's own stamp, same clock as time.time_ns())
                log = info.get('received_timestamp') or time.time_ns()
            write(topic, type_name, data, log, info.get('source_timestamp') or None)

        return self.guard.wrap(plain(topic), on_message)

    def _enqueue(self, topic, type_name, data, log_ns, pub_ns) -> None:
        """Queue one message for the writer thread, or count it as not recorded."""
        with self._cond:
            if self.error is not None or self._closing:
                return
            full = (self._queued_bytes + len(data) > QUEUE_BYTES
                    or len(self._queue) >= QUEUE_MESSAGES)
            if not full:
                self._queue.append((topic, type_name, data, log_ns, pub_ns))
                self._queued_bytes += len(data)
                self._cond.notify()
        if full:
            self.queue_full[topic] = self.queue_full.get(topic, 0) + 1
            self.writer.note(QUEUE_FULL_KEY, str(sum(self.queue_full.values())))
            self.guard.failed(plain(topic), QueueFullError(
                f'the write queue holds {self._queued_bytes} bytes in {len(self._queue)} '
                f'messages (at most {QUEUE_BYTES} bytes, {QUEUE_MESSAGES} messages): the '
                'disk is slower than the peers; not recorded'))

    def _write_loop(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait()
                if not self._queue:
                    return
                item = self._queue[0]
            try:
                self._write(*item)
            except Exception as exc:  # noqa: BLE001 - the thread must go on (counted)
                self.guard.failed(plain(item[0]), exc)
            with self._cond:
                self._queue.popleft()
                self._queued_bytes -= len(item[2])
                self._cond.notify_all()
                drained = not self._queue
            self._untrimmed += len(item[2])
            del item
            if drained and self._untrimmed >= TRIM_BYTES:
                from bridge_sim.ros.foxglove_server import malloc_trim

                self._untrimmed = 0
                malloc_trim()

    def drain(self) -> None:
        """Wait until every queued message is written (or the bag failed)."""
        with self._cond:
            while self._queue and self.error is None:
                self._cond.wait(0.1)

    def _write(self, topic, type_name, data, log_ns, pub_ns) -> None:
        if self.error is not None:
            return
        try:
            self.writer.write(topic, type_name, data, log_ns, pub_ns)
        except MessageTooLargeError as exc:  # the writer's own bound (its chunk's room)
            self._too_long(topic, exc)
        except BagWriteError as exc:
            self.error = exc

    def _too_long(self, topic: str, exc: Exception) -> None:
        """Count a message not recorded for its length; note it in the bag; warn."""
        self.oversize[topic] = self.oversize.get(topic, 0) + 1
        self.writer.note(NOT_RECORDED_KEY, str(self.not_recorded))
        self.guard.failed(plain(topic), exc)

    @property
    def not_recorded(self) -> int:
        """Messages not recorded because they were longer than a recording holds."""
        return sum(self.oversize.values())

    def _warn(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            print(f'bridge-sim record: warning: {text}', file=sys.stderr, flush=True)

    def destroy(self) -> None:
        """Stop subscribing, write what is queued, stop the writer thread."""
        self._timer.cancel()
        self.node.destroy_timer(self._timer)
        for sub in self.subscriptions.values():
            self.node.destroy_subscription(sub)
        self.subscriptions.clear()
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
