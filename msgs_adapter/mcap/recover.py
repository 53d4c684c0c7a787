"""Finalise a copy of a killed or damaged recording (``bridge-sim recover``).

The copy holds every message the source still holds, with the source's schemas, QoS and
times, in a normal finalised bag (summary, statistics, message indexes, metadata.yaml), so
rosbags and ``ros2 bag`` open it. The source is only read, never modified.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bridge_sim.io.paths import plain

from . import metadata as md
from .errors import (
    BagExistsError,
    BagWriteError,
    McapFileError,
    MessageTooLargeError,
    TooManyTopicsError,
)
from .limits import MAX_CHUNK_BYTES
from .reader import Damage, MessageReader
from .writer import BagWriter, check_new_bag


@dataclass
class RecoverReport:
    source: Path
    output: Path
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    damage: list[Damage] = field(default_factory=list)
    was_finalized: bool = False
    source_bytes: int = 0
    readable_bytes: int = 0  # source bytes up to the end of the last readable record
    too_long: dict[str, int] = field(default_factory=dict)  # topic -> messages not copied
    # topic -> messages not copied: its entry would take metadata.yaml past its bound
    unlisted: dict[str, int] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def lost_bytes(self) -> int:
        return max(0, self.source_bytes - self.readable_bytes)


def default_output(source: Path) -> Path:
    """``<bag>-recovered`` next to the source bag (``_2``, ``_3``, ... if taken)."""
    base = source.parent / f'{source.stem if source.is_file() else source.name}-recovered'
    p, k = base, 2
    while p.exists():
        p = base.with_name(f'{base.name}_{k}')
        k += 1
    return p


def check_recover(source: str | os.PathLike, output: str | os.PathLike | None = None
                  ) -> tuple[MessageReader, Path]:
    """What ``recover`` checks before it creates anything (`bridge-sim recover` runs it
    before its work too, so BRIDGE_SIM_CHECK_ONLY refuses what the real run refuses): the
    source opens as an MCAP recording, and the output is not the source, not inside it,
    and not there yet. Returns the source's reader and the output path."""
    src = Path(source)
    reader = MessageReader(src)  # validates the source before anything is created
    if reader.storage != 'mcap':
        raise McapFileError(f'{plain(str(src))}: a {reader.storage} bag is not an MCAP '
                            'recording to recover (rosbags reads it as it is)')
    out = Path(output) if output is not None else default_output(src)
    src_dir = src if src.is_dir() else src.parent
    if out.resolve() == src.resolve() or (src.is_dir() and src_dir.resolve()
                                          in out.resolve().parents):
        raise BagExistsError(f'{plain(str(out))}: the output must not be the source or '
                             'inside it')
    if os.path.lexists(out):
        raise BagExistsError(f'{plain(str(out))} already exists: refusing to overwrite; '
                             'choose another output with -o')
    check_new_bag(out)  # the writer's own checks (a name ending in .mcap)
    return reader, out


class RecoverWriteError(BagWriteError):
    """The copy could not be written (a full disk): it was removed; exit status 1."""

    exit_code = 1


def _remove(out: Path) -> None:
    """Remove the copy recover made (it did not exist before: check_recover)."""
    import shutil

    shutil.rmtree(out, ignore_errors=True)


def _give_up(writer: BagWriter | None, out: Path, exc: BagWriteError) -> None:
    """Remove the copy that could not be finished (recover made it: it did not exist
    before) and raise one error naming the output."""
    if writer is not None:
        writer.close()
    _remove(out)
    why = str(exc).split(' (errno', 1)[0]
    raise RecoverWriteError(f'{why}: the copy {plain(str(out))} could not be finished and '
                            'was removed (the source is unchanged); free space, then run '
                            'recover again') from None


def recover(source: str | os.PathLike, output: str | os.PathLike | None = None, *,
            compression: str = 'zstd',
            on_progress: Callable[[int], None] | None = None) -> RecoverReport:
    """Copy every readable message of ``source`` into a new finalised bag ``output``.

    Raises McapFileError if ``source`` cannot be read at all, RecoverWriteError (exit
    status 1) if the copy cannot be written (a full disk: the copy is removed, nothing
    partial is left), BagExistsError if ``output`` exists (nothing is overwritten) or is
    inside the source. Every message read is copied, also one longer than BagWriter takes
    from a recorder (``limits.MAX_MESSAGE_BYTES``; another writer's chunk held it), each
    such in a chunk of its own; one that does not fit a chunk even so is not copied:
    ``too_long`` counts it per topic and the copy's custom_data says so
    (``metadata.NOT_RECORDED_KEY``).
    """
    src = Path(source)
    reader, out = check_recover(src, output)
    report = RecoverReport(src, out, source_bytes=sum(f.stat().st_size for f in reader.files))
    writer: BagWriter | None = None
    n = 0
    try:
        for m in reader:
            if writer is None:
                st = reader.states[-1]
                custom = {k: v for k, v in st.custom.items() if k != md.LOG_TIME_KEY}
                custom['bridge_sim.recovered_from'] = str(src)
                writer = BagWriter(out, compression=compression, chunk_flush_s=3600.0,
                                   log_time=reader.log_time or 'wall', custom_data=custom)
            if m.topic in report.unlisted:
                report.unlisted[m.topic] += 1  # its topic did not fit metadata.yaml
                continue
            if m.topic not in report.counts:
                st = reader.states[-1]
                typ, qos = st.channel_meta.get(m.topic, (m.type_name, ''))
                schema = st.schemas.get(m.type_name)
                try:
                    writer.add_topic(m.topic, m.type_name, qos or None,
                                     schema=schema[1] if schema else None)
                except TooManyTopicsError:
                    report.unlisted[m.topic] = 1
                    writer.note(md.TOPICS_REFUSED_KEY, str(len(report.unlisted)))
                    continue
                report.counts[m.topic] = 0
            try:
                writer.write(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns,
                             max_bytes=MAX_CHUNK_BYTES)
            except MessageTooLargeError:  # another writer's chunk held it: the copy cannot
                report.too_long[m.topic] = report.too_long.get(m.topic, 0) + 1
                writer.note(md.NOT_RECORDED_KEY, str(sum(report.too_long.values())))
                continue
            report.counts[m.topic] += 1
            if report.start_ns is None or m.log_time_ns < report.start_ns:
                report.start_ns = m.log_time_ns
            if report.end_ns is None or m.log_time_ns > report.end_ns:
                report.end_ns = m.log_time_ns
            n += 1
            if on_progress is not None and n % 10000 == 0:
                on_progress(n)
        if writer is None:  # no message at all: still a valid, empty, finalised bag
            fmt = reader.recording_format  # kept as the source states it (or not)
            writer = BagWriter(out, compression=compression, log_time=reader.log_time or 'wall',
                               custom_data={'bridge_sim.recovered_from': str(src),
                                            **({} if fmt is None else {md.FORMAT_KEY: fmt})})
            for st in reader.states:
                for topic, (typ, qos) in st.channel_meta.items():
                    schema = st.schemas.get(typ)
                    try:
                        writer.add_topic(topic, typ, qos or None,
                                         schema=schema[1] if schema else None)
                    except TooManyTopicsError:
                        report.unlisted[topic] = 0
    except BagWriteError as exc:  # the disk is full: no partial copy is left
        _give_up(writer, out, exc)
    except BaseException:  # a signal (KeyboardInterrupt), a file refused midway: the
        if writer is not None:  # copy would look whole; none is left (only ours: a
            writer.close()  # BagExistsError is another's directory, never removed)
            _remove(out)
        raise
    finally:
        reader.close()
        if writer is not None:
            writer.close()
    if writer is not None and writer.error is not None:  # failed in its close
        _give_up(writer, out, writer.error)
    report.damage = list(reader.damage)
    report.was_finalized = reader.finalized
    report.readable_bytes = sum(s.valid_end for s in reader.states)
    return report
