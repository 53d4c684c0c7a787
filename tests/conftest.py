"""Shared test set-up: DDS stays on loopback, each test gets its own ROS domain.

Real rclpy and real DDS throughout (no mocks): a private rclpy Context per test, on a
domain id of its own so that tests (and parallel runs) never see each other.
"""
from __future__ import annotations

import contextlib
import itertools
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
REPO = Path(__file__).resolve().parent.parent
DDS_PROFILE = REPO / 'bridge_sim' / 'config' / 'fastdds_localhost.xml'
# Fast DDS's receiving sockets on 127.0.0.1 (the profile run.sh also sets)
for _var in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
    os.environ.setdefault(_var, str(DDS_PROFILE))
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('RERUN_ANALYTICS', '0')
_share = Path(sys.prefix) / 'share'
if (_share / 'std_msgs').is_dir() and str(sys.prefix) not in os.environ.get(
    'AMENT_PREFIX_PATH', ''
).split(':'):
    os.environ['AMENT_PREFIX_PATH'] = ':'.join(
        p for p in (sys.prefix, os.environ.get('AMENT_PREFIX_PATH', '')) if p
    )

# Domain ids 0-232 are valid. This run takes a random block of 40 (seeded by pid and
# time), so two runs on one machine are unlikely to overlap; each test takes the next id.
_BASE = random.Random(os.getpid() ^ time.time_ns()).randrange(1, 232 - 40)
_ids = itertools.count()


def next_domain_id() -> int:
    return _BASE + next(_ids) % 40


@pytest.fixture
def domain_id(monkeypatch) -> int:
    """A fresh ROS domain id, also exported for subprocesses started by the test."""
    d = next_domain_id()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(d))
    return d


@pytest.fixture
def ros_context(domain_id):
    """A private, initialised rclpy Context on this test's domain."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def spin_until(executor, predicate, timeout: float, step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


@pytest.fixture
def subprocess_env(domain_id) -> dict:
    """Environment for a cross-process test: this test's domain, loopback DDS."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PATH'] = str(Path(sys.prefix) / 'bin') + ':' + env.get('PATH', '')
    return env


@contextlib.contextmanager
def small_disk(path: Path, size: str = '256k', read_only: bool = False):
    """A real full disk: a tmpfs of ``size`` mounted at ``path`` (needs root, as on the
    CI machine); ``read_only``: mounted read-only. Yields 'tmpfs', or 'none' where
    mounting is not permitted (then the directory is plain, and callers fall back to
    RLIMIT_FSIZE or skip)."""
    path.mkdir(parents=True, exist_ok=True)
    opts = f'size={size}' + (',ro' if read_only else '')
    res = subprocess.run(['mount', '-t', 'tmpfs', '-o', opts, 'tmpfs', str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        yield 'none'
        return
    try:
        yield 'tmpfs'
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)
