"""Sizes and nesting from outside, bounded before they are allocated (issue 31, items 2 and
4): a bag's metadata.yaml (too big, a symlink to a sparse 3 GiB file, a custom_data that
is not a mapping, nested 50000 deep) and a bridge/description nested 50000 deep. Each is
a real file on disk given to the real command in process; each is one line naming what is
wrong (the description: one warning line, and the command goes on without a model)."""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from msgs_adapter.mcap import metadata as md
from msgs_adapter.mcap.reader import MAGIC
from tests.hostile import write_good_bag
from tests.hostile.harness import judge, run_in_process

pytestmark = pytest.mark.slow

DEEP = 50000


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    return write_good_bag(tmp_path_factory.mktemp('bounded') / 'good', n=30)


def _bag_with_metadata(good, tmp_path, text: str | None = None):
    bag = tmp_path / 'bag'
    shutil.copytree(good, bag)
    if text is not None:
        (bag / 'metadata.yaml').write_text(text)
    return bag


def _metadata_with(good, **info) -> str:
    base = md.read_metadata_file(good)
    return md.metadata_text(dict(base, **info))


def _commands(bag):
    return [['info', str(bag)], ['spectrum', str(bag)], ['identify', str(bag)]]


def _one_line(argv, *words):
    t0 = time.monotonic()
    rc, out, err = run_in_process(argv)
    wall = time.monotonic() - t0
    problem = judge(rc, err)
    assert problem is None, f'{argv}: {problem}\n{err[-2000:]}'
    assert rc == 2, (argv, rc, err[-500:])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, (argv, err[-1000:])
    for w in words:
        assert w in lines[0], (w, lines[0])
    # refused before the work: well under the 46 s and 300 s these files used to take
    assert wall < 30, (argv, wall)
    return lines[0]


def test_metadata_over_its_size_bound_is_refused_before_it_is_read(good_bag, tmp_path):
    # 8 million list items took more than 300 s and 3.4 GB; 2 MiB of them is refused
    # from fstat, before one byte is parsed
    text = _metadata_with(good_bag) + 'extra:\n' + '- 1\n' * (md.MAX_METADATA_BYTES // 4)
    bag = _bag_with_metadata(good_bag, tmp_path, text)
    for argv in _commands(bag):
        _one_line(argv, 'metadata.yaml', f'more than the {md.MAX_METADATA_BYTES} bytes')


def test_metadata_symlinked_to_a_sparse_3_gib_file_is_refused_unread(good_bag, tmp_path):
    sparse = tmp_path / 'sparse'
    with open(sparse, 'wb') as fh:
        fh.truncate(3 * 2**30)  # 3 GiB of holes: no disk used
    bag = _bag_with_metadata(good_bag, tmp_path)
    (bag / 'metadata.yaml').unlink()
    os.symlink(sparse, bag / 'metadata.yaml')
    for argv in _commands(bag):
        _one_line(argv, 'metadata.yaml', str(3 * 2**30))


@pytest.mark.parametrize('custom, words', [
    (['a', 'b'], ['custom_data is list', 'not a mapping']),
    ('text', ['custom_data is str', 'not a mapping']),
    ({'k': {'nested': 'x'}}, ['custom_data is a mapping with a value that is not text']),
])
def test_custom_data_that_is_not_a_mapping_is_one_line(good_bag, tmp_path, custom, words):
    bag = _bag_with_metadata(good_bag, tmp_path, _metadata_with(good_bag, custom_data=custom))
    for argv in _commands(bag):
        _one_line(argv, 'metadata.yaml', *words)


def test_custom_data_nested_50000_deep_is_one_line(good_bag, tmp_path):
    text = _metadata_with(good_bag, custom_data=None).replace(
        'custom_data: ~', 'custom_data: ' + '[' * DEEP + ']' * DEEP)
    assert '[' * DEEP in text
    bag = _bag_with_metadata(good_bag, tmp_path, text)
    for argv in _commands(bag):
        _one_line(argv, 'metadata.yaml', 'nested more than 32 levels deep')


def test_metadata_is_read_once_per_open(good_bag, tmp_path, monkeypatch):
    from bridge_sim.io import input as inp
    from msgs_adapter.mcap import MessageReader

    bag = _bag_with_metadata(good_bag, tmp_path, _metadata_with(good_bag))
    reads = []
    real = inp.parse_yaml

    def counting(text, name):
        reads.append(name)
        return real(text, name)

    monkeypatch.setattr(inp, 'parse_yaml', counting)
    md._last = None
    reader = MessageReader(bag)  # bag_storage, bag_files and the reader all want it
    assert sum(1 for _ in reader) > 0
    assert reads == [f'metadata {bag / "metadata.yaml"}'], reads


def test_description_nested_50000_deep_is_one_warning_not_a_traceback(tmp_path):
    from rclpy.serialization import serialize_message

    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter

    bag = tmp_path / 'deep_description'
    t0 = 1_700_000_000_000_000_000
    import numpy as np

    from bridge_sim.ros.sensors import IMU_TYPE, imu_msg

    with BagWriter(bag, compression='zstd', chunk_size=65536) as w:
        w.write('/bridge/description', 'std_msgs/msg/String',
                serialize_message(rm.string_msg('[' * DEEP + ']' * DEEP)), log_time_ns=t0)
        rng = np.random.default_rng(0)
        for k in range(4000):  # 200 s at 20 Hz: a 0.8 Hz mode in noise
            t = t0 + k * 50_000_000
            a = 0.1 * np.sin(2 * np.pi * 0.8 * k / 20) + 0.01 * rng.standard_normal()
            w.write('/sensors/mid/imu', IMU_TYPE, serialize_message(
                imu_msg(t, 'mid', a, 1e-6, include_gravity=False)), log_time_ns=t)
    rc, out, err = run_in_process(['spectrum', str(bag)])
    assert 'Traceback' not in err and 'RecursionError' not in err, err[-2000:]
    warned = [ln for ln in err.splitlines() if 'bridge/description' in ln]
    assert len(warned) == 1 and 'nested more than 32 levels deep' in warned[0], err[-1000:]



def _bomb_bag(tmp_path, declared: int, expands_to: int = 2**30) -> Path:
    """A bag (one .mcap written record by record with the mcap library) holding one zstd
    chunk of a few tens of kB that expands to ``expands_to`` bytes and declares
    ``declared``."""
    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header

    comp = zstandard.ZstdCompressor().compressobj()
    block = b'\0' * 2**20
    data = b''.join(comp.compress(block) for _ in range(expands_to // len(block)))
    data += comp.flush()
    b = RecordBuilder()
    Header(profile='ros2', library='crafted').write(b)
    Chunk(compression='zstd', data=data, message_start_time=0, message_end_time=0,
          uncompressed_crc=0, uncompressed_size=declared).write(b)
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    bag = tmp_path / 'bomb'
    bag.mkdir()
    (bag / 'bomb_0.mcap').write_bytes(MAGIC + b.end() + MAGIC)
    return bag


@pytest.mark.parametrize('declared, words', [
    (2**30, ['declares 1073741824 bytes uncompressed', 'more than the 67108864']),
    (1000, ['declares 1000 bytes', 'expands to more than the 67108864']),  # it lies
])
def test_a_zstd_bomb_chunk_is_refused_before_it_is_allocated(tmp_path, declared, words):
    import resource

    bag = _bomb_bag(tmp_path, declared)
    size = (bag / 'bomb_0.mcap').stat().st_size
    assert size < 100_000, size  # tens of kB on disk
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for argv in (['identify', str(bag)], ['spectrum', str(bag)]):
        _one_line(argv, 'bomb_0.mcap', 'the chunk at byte', *words)
    # peak memory (KiB): at most the 64 MiB bound and the compressed chunk above what
    # this process had already used, never the 1 GiB (it used 2.1 GB); 200 MiB of slack
    # for what the commands themselves import and allocate
    grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grew < 200 * 1024, f'peak RSS grew by {grew} KiB'


def test_a_message_record_over_its_bound_is_skipped_unread_and_counted(tmp_path):
    """A message record outside chunks declaring more than MAX_RECORD_BYTES (here real:
    the file holds all of it) is skipped unread as a corrupt record naming its size; the
    message after it is read, and the peak memory does not grow by the record's size."""
    import resource

    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, DataEnd, Footer, Header, Message, Schema

    from msgs_adapter.mcap.reader import MAX_RECORD_BYTES, MessageReader

    b = RecordBuilder()
    Header(profile='ros2', library='crafted').write(b)
    Schema(id=1, name='std_msgs/msg/Float64', encoding='ros2msg', data=b'float64 data').write(b)
    Channel(id=1, schema_id=1, topic='/wind/speed', message_encoding='cdr',
            metadata={}).write(b)
    good = b'\x00\x01\x00\x00' + bytes(8)
    huge = MAX_RECORD_BYTES + 2**20
    Message(channel_id=1, sequence=0, log_time=1, publish_time=1, data=bytes(huge)).write(b)
    Message(channel_id=1, sequence=1, log_time=2, publish_time=2, data=good).write(b)
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    bag = tmp_path / 'huge'
    bag.mkdir()
    (bag / 'huge_0.mcap').write_bytes(MAGIC + b.end() + MAGIC)
    del b
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    reader = MessageReader(bag)
    got = list(reader)
    grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert [(m.topic, m.log_time_ns, m.data) for m in got] == [('/wind/speed', 2, good)]
    assert any(f'declares {huge + 22} bytes, more than the {MAX_RECORD_BYTES}' in p
               for p in reader.problems), reader.problems
    assert grew < huge // 1024 // 2, f'peak RSS grew by {grew} KiB'  # never read whole
