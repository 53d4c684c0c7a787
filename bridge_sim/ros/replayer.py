"""Replayer: republish a recording's messages with their recorded timing, in-process.

Used by ``bridge-sim replay`` and by tests. Works on bags with wall-clock log times and on
bags with sim-time log times (``--use-sim-time`` recordings): pacing uses only differences
of log times. Skipped (corrupt) chunks are collected in ``damage`` and reported through
``on_damage`` as soon as the reader meets them. A recorded message whose CDR the middleware
refuses to publish (an empty or short payload) is skipped and counted in ``unpublishable``.
"""
from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from bridge_sim.errors import RosError
from bridge_sim.io.paths import plain
from bridge_sim.sim.topics import CLOCK

MIN_RATE, MAX_RATE = 1e-3, 1e3


class ReplayError(RosError):
    """A replay that cannot start (bad rate, offset past the end, no topics left)."""


def check_rates(rate: float, start_offset_s: float = 0.0,
                clock_hz: float | None = None, *, cli: bool = False) -> None:
    """ReplayError unless rate is in [MIN_RATE, MAX_RATE], the offset finite >= 0 s, and
    clock_hz (if given) in (0, 1000] Hz."""
    pre, sep = ('--', '-') if cli else ('', ' ')
    if not (math.isfinite(rate) and MIN_RATE <= rate <= MAX_RATE):
        raise ReplayError(
            f'{pre}rate must be between {MIN_RATE:g} and {MAX_RATE:g}, got {rate:g}')
    if not (math.isfinite(start_offset_s) and start_offset_s >= 0):
        raise ReplayError(f'{pre}start{sep}offset must be a finite number of seconds >= 0, '
                          f'got {start_offset_s:g}')
    if clock_hz is not None and not (math.isfinite(clock_hz) and 0 < clock_hz <= 1000):
        raise ReplayError(f'{pre}clock{sep}rate must be in (0, 1000] Hz, got {clock_hz:g}')


def publisher_qos(qos_yaml_text: str, depth: int = 100):
    """Publisher QoS from the recorded offered profiles (reliable, volatile by default;
    ``depth`` for volatile topics; a transient-local one keeps the recorded depth, at most
    ``depth``, 1 where none is recorded, so a late joiner gets the latest state, as from
    the node)."""
    import yaml

    from msgs_adapter.mcap import keep_last_qos

    try:
        profiles = yaml.safe_load(qos_yaml_text) if qos_yaml_text else []
    except yaml.YAMLError:
        profiles = []
    if not isinstance(profiles, list):
        profiles = []
    rel = [str(p.get('reliability', '')).lower() for p in profiles if isinstance(p, dict)]
    dur = [str(p.get('durability', '')).lower() for p in profiles if isinstance(p, dict)]
    best_effort = bool(rel) and all(r == 'best_effort' for r in rel)
    transient = bool(dur) and all(d == 'transient_local' for d in dur)
    if transient:  # a late joiner gets what the recorded publisher kept, not 100 old states
        kept = [p.get('depth') for p in profiles if isinstance(p, dict)]
        kept = [k for k in kept if isinstance(k, int) and not isinstance(k, bool) and k > 0]
        depth = min(min(kept), depth) if kept else 1
    return keep_last_qos(depth, best_effort=best_effort, transient_local=transient)


@dataclass
class ReplayStats:
    """What a replay did. Lateness: publish time minus its scheduled time [s]."""

    published: dict[str, int] = field(default_factory=dict)
    clock_messages: int = 0
    loops: int = 0
    wall_s: float = 0.0
    lateness_max_s: float = 0.0
    lateness_sum_s: float = 0.0

    @property
    def message_count(self) -> int:
        return sum(self.published.values())

    @property
    def lateness_mean_s(self) -> float:
        return self.lateness_sum_s / self.message_count if self.message_count else 0.0


class Replayer:
    """Replays a recording through ``node``'s publishers; usable in-process.

    Parameters
    ----------
    node : rclpy.node.Node
    path : bag directory or .mcap file
    rate : float
        Speed factor (> 0): recorded spacing dt is replayed as dt / rate.
    loop : bool
        Start again after the last message (until ``stop()``).
    start_offset_s : float [s]
        Skip messages logged less than this after the recording's first message.
    topics : names to replay (None: all; a missing leading '/' is added)
    clock : bool
        Publish /clock from the recorded time at ``clock_hz`` [Hz] of wall time.
    executor : rclpy executor or None
        If given, it is spun while waiting (so in-process subscribers run on the same
        thread); otherwise the replay sleeps.
    on_progress : callable(Replayer) called about every ``progress_s`` [s] of wall time.

    Pacing: message k is published at wall0 + (t_k - t_0) / rate on ``time.monotonic()``,
    with wall0 the start of the pass, so a late message does not delay later ones.
    """

    def __init__(self, node, path, *, rate: float = 1.0, loop: bool = False,
                 start_offset_s: float = 0.0, topics=None, clock: bool = False,
                 clock_hz: float = 50.0, executor=None, on_progress=None,
                 progress_s: float = 5.0, on_damage=None, taps=()) -> None:
        from msgs_adapter.mcap import message_class, summarize

        check_rates(rate, start_offset_s, clock_hz if clock else None)
        self.node = node
        self.path = Path(path)
        self.rate = float(rate)
        self.loop = bool(loop)
        self.clock = bool(clock)
        self.clock_period_s = 1.0 / float(clock_hz)
        self.executor = executor
        self.on_progress = on_progress
        self.progress_s = float(progress_s)
        self.on_damage = on_damage
        self.taps = list(taps)  # also given each published message (a FoxgloveSink)
        self.damage: list = []  # Damage met while replaying (first pass), in file order
        # topic -> [count, first log time ns]: messages the middleware refused (first pass)
        self.unpublishable: dict[str, list[int]] = {}
        self.info = summarize(self.path)
        self.log_time = self.info.log_time or 'wall'
        if self.info.start_ns is None:
            raise ReplayError(f'{self.path}: the recording has no messages')
        # compared as floats first: 1e308 s would overflow int(); past the end is refused
        if start_offset_s * 1e9 > self.info.end_ns - self.info.start_ns:
            raise ReplayError(
                f'start offset {start_offset_s:g} s is past the end of the recording '
                f'({self.info.duration_ns / 1e9:.3f} s): give at most that')
        self.t0_ns = self.info.start_ns + int(round(start_offset_s * 1e9))
        if self.t0_ns > self.info.end_ns:
            raise ReplayError(
                f'start offset {start_offset_s} s is past the end of the recording '
                f'({self.info.duration_ns / 1e9:.3f} s)')
        chosen = {t.topic: t for t in self.info.topics if t.message_count}
        if topics:
            want = {t if t.startswith('/') else '/' + t for t in topics}
            unknown = sorted(want - set(chosen))
            if unknown:
                raise ReplayError(
                    f'{plain(self.path)}: no such topic(s) in the recording: '
                    f'{", ".join(plain(t) for t in unknown)} (it has '
                    f'{", ".join(plain(t) for t in sorted(chosen)) or "none"})')
            chosen = {k: v for k, v in chosen.items() if k in want}
        self.skipped_clock = self.clock and CLOCK in chosen
        if self.clock:
            chosen.pop(CLOCK, None)
        # a recorded name ROS refuses (a newline, an ESC, a space: any file may hold one)
        # is not replayed: topic -> why, for the caller to say (names shown escaped)
        self.refused_topics: dict[str, str] = {}
        for name in list(chosen):
            why = _invalid_topic_name(name)
            if why is not None:
                self.refused_topics[name] = why
                del chosen[name]
        if not chosen:
            raise ReplayError(f'{self.path}: no topics left to replay'
                              + (f' ({len(self.refused_topics)} recorded under names ROS '
                                 'refuses)' if self.refused_topics else ''))
        self.topics = chosen
        self.publishers = {
            name: node.create_publisher(message_class(t.type_name), name,
                                        publisher_qos(t.qos_yaml))
            for name, t in chosen.items()}
        from rclpy.qos import DurabilityPolicy

        for name, pub in self.publishers.items():  # state topics: a later client gets them
            if pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                for tap in self.taps:
                    if hasattr(tap, 'latch'):
                        tap.latch(name)
        self._clock_pub = None
        if self.clock:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = node.create_publisher(Clock, CLOCK, 10)
        self.stats = ReplayStats(published={name: 0 for name in chosen})
        self._stop = threading.Event()
        self._recorded_now_ns = self.t0_ns

    @property
    def span_s(self) -> float:
        """Recorded time replayed per pass [s] (from the start offset to the end)."""
        return (self.info.end_ns - self.t0_ns) / 1e9

    @property
    def position_s(self) -> float:
        """Recorded time reached in the current pass, from the start offset [s]."""
        return (self._recorded_now_ns - self.t0_ns) / 1e9

    def stop(self) -> None:
        """Ask a running replay to return (thread-safe)."""
        self._stop.set()

    def _ok(self) -> bool:
        return not self._stop.is_set() and self.node.context.ok()

    def wait_for_subscribers(self, timeout_s: float = 2.0, settle_s: float = 1.0,
                             grace_s: float = 0.25) -> bool:
        """Wait until some publisher has a subscriber, then up to ``settle_s`` for the
        others, then ``grace_s`` more: a publisher sees a subscriber before that
        subscriber has matched the publisher, and samples sent in between are lost."""
        pubs = list(self.publishers.values()) + [p for p in (self._clock_pub,) if p]
        deadline = time.monotonic() + timeout_s
        while self._ok() and time.monotonic() < deadline:
            if any(p.get_subscription_count() > 0 for p in pubs):
                settle = min(deadline, time.monotonic() + settle_s)
                while self._ok() and time.monotonic() < settle:
                    if all(p.get_subscription_count() > 0 for p in pubs):
                        break
                    self._sleep(0.01)
                grace = time.monotonic() + grace_s
                while self._ok() and time.monotonic() < grace:
                    self._sleep(0.01)
                return True
            self._sleep(0.01)
        return False

    def run(self) -> ReplayStats:
        """Replay (every pass if looping) until the end, ``stop()`` or context shutdown."""
        start = time.monotonic()
        self._next_progress = start + self.progress_s
        try:
            while self._ok():
                self._play_once()
                self.stats.loops += 1
                if not self.loop:
                    break
        finally:
            self.stats.wall_s = time.monotonic() - start
        return self.stats

    def _play_once(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation

        from msgs_adapter.mcap import read_messages
        from msgs_adapter.ros_msgs import clock_msg

        rcl_error = rclpy_implementation.RCLError
        scale = 1e-9 / self.rate
        self._recorded_now_ns = self.t0_ns
        reader = read_messages(self.path, topics=list(self.publishers))
        try:
            # the first message in hand (file opened, first chunk decompressed) before the
            # clock starts, or the first message would be late by that
            messages = (m for m in reader if m.log_time_ns >= self.t0_ns)
            first = next(messages, None)
            if first is None:
                return
            wall0 = time.monotonic()
            self._next_tick = wall0
            seen_damage = 0
            for m in itertools.chain([first], messages):
                if len(reader.damage) > seen_damage:
                    seen_damage = self._note_damage(reader, seen_damage)
                target = wall0 + (m.log_time_ns - self.t0_ns) * scale
                # wait, publishing /clock ticks that fall due meanwhile
                while True:
                    if not self._ok():
                        return
                    now = time.monotonic()
                    if self._clock_pub is not None and self._next_tick <= now:
                        rec = self.t0_ns + int((self._next_tick - wall0) * self.rate * 1e9)
                        self._clock_pub.publish(clock_msg(rec))
                        self.stats.clock_messages += 1
                        self._next_tick += self.clock_period_s
                        if self._next_tick < now:  # fell behind: no burst of stale ticks
                            self._next_tick = now + self.clock_period_s
                        continue
                    if now >= target:
                        break
                    wake = target
                    if self._clock_pub is not None:
                        wake = min(wake, self._next_tick)
                    self._sleep(min(wake - now, 0.05))
                try:
                    self.publishers[m.topic].publish(m.data)
                except rcl_error:  # CDR the middleware cannot publish: skip and count it
                    if not self._ok():  # no: a signal shut the context down meanwhile
                        return
                    self._note_unpublishable(m)
                    continue
                for tap in self.taps:
                    tap.write(m.topic, m.type_name, m.data, m.log_time_ns)
                late = time.monotonic() - target
                st = self.stats
                st.published[m.topic] += 1
                st.lateness_sum_s += late
                if late > st.lateness_max_s:
                    st.lateness_max_s = late
                self._recorded_now_ns = m.log_time_ns
                if self.on_progress is not None and now >= self._next_progress:
                    self._next_progress = now + self.progress_s
                    self.on_progress(self)
            self._note_damage(reader, seen_damage, drain=True)
        finally:
            reader.close()

    def _note_damage(self, reader, seen: int, drain: bool = False) -> int:
        """Report damage the reader has met since ``seen``; returns the new count. With
        ``drain``, reads the rest of the file first (messages past the last one replayed)."""
        if drain:
            try:
                reader.read_all()
            except Exception:  # noqa: BLE001 (reported through the reader's damage)
                pass
        new = [d for d in reader.damage[seen:] if d.lost_data]
        if self.stats.loops == 0:
            self.damage.extend(new)
            if self.on_damage is not None:
                for d in new:
                    self.on_damage(d)
        return len(reader.damage)

    def _note_unpublishable(self, m) -> None:
        if self.stats.loops == 0:
            entry = self.unpublishable.setdefault(m.topic, [0, m.log_time_ns])
            entry[0] += 1

    @property
    def unpublishable_count(self) -> int:
        """Recorded messages skipped because their CDR could not be published (first pass)."""
        return sum(n for n, _ in self.unpublishable.values())

    def unpublishable_text(self) -> str:
        """'/topic: N (first at log time T s)', per topic, for a warning."""
        return '; '.join(f'{t}: {n} (first at log time {t0 / 1e9:.3f} s)'
                         for t, (n, t0) in sorted(self.unpublishable.items()))

    @property
    def skipped_messages(self) -> int:
        """Messages in skipped chunks (as their message indexes say), first pass."""
        return sum(d.messages or 0 for d in self.damage)

    def _sleep(self, dt: float) -> None:
        if dt <= 0:
            return
        if self.executor is not None:
            from bridge_sim.ros.lifecycle import spin_once

            spin_once(self.executor, dt)  # a signal's shutdown: _ok() sees it next
        else:
            time.sleep(dt)

    def destroy(self, ack_timeout_s: float = 2.0) -> None:
        """Destroy the publishers, after (up to ``ack_timeout_s``) every reliable sample
        was acknowledged: a writer destroyed right after its last publish drops it."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + ack_timeout_s
        for p in list(self.publishers.values()) + [self._clock_pub]:
            if p is not None and self.node.context.ok():
                left = max(0.0, deadline - time.monotonic())
                try:
                    p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
                except Exception:  # noqa: BLE001 (a signal shut the context down meanwhile)
                    break
        for p in self.publishers.values():
            self.node.destroy_publisher(p)
        if self._clock_pub is not None:
            self.node.destroy_publisher(self._clock_pub)
        self.publishers = {}
        self._clock_pub = None


def _invalid_topic_name(name: str) -> str | None:
    """Why ROS refuses ``name`` as a topic name, or None (rclpy's own rule)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException as exc:
        return str(exc).split(':', 2)[1].strip() if str(exc).count(':') >= 2 else \
            'not a valid ROS topic name'
    except Exception:  # noqa: BLE001 - a name the validator cannot even take
        return 'not a valid ROS topic name'
    return None
