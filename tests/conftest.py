"""Shared test set-up: DDS stays on loopback, each test gets its own ROS domain.

Fixtures only; the helpers are in ``tests/support`` (``from support.ros import ...``).

Real rclpy and real DDS throughout (no mocks): a private rclpy Context per test, on a
domain id of its own so that tests (and parallel runs) never see each other.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from support.ros import DOMAINS_ENV, next_domain_id, random_block

# One block of DDS domain ids per run, exported before xdist starts its workers (they
# inherit it and split it: support/ros.py).
os.environ.setdefault(DOMAINS_ENV, random_block())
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

@pytest.fixture(autouse=True)
def _environment_put_back():
    """A command run in this process sets what its own process needs (bridge_sim.ros.dds
    sets the DDS discovery range): put the environment back after every test, so the next
    test, on this worker whatever the order, starts from the run's own."""
    saved = dict(os.environ)
    yield
    if os.environ != saved:
        os.environ.clear()
        os.environ.update(saved)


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






@pytest.fixture
def subprocess_env(domain_id) -> dict:
    """Environment for a cross-process test: this test's domain, loopback DDS."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PATH'] = str(Path(sys.prefix) / 'bin') + ':' + env.get('PATH', '')
    return env



@pytest.fixture(scope='module')
def bridge():
    """The case study and its critical mode's MSM: (params, msm)."""
    from bridge_sim.physics.model.msm import critical_mode
    from bridge_sim.physics.model.params import BridgeParams

    p = BridgeParams.case_study()
    return p, critical_mode(p)


# --- the tiers ----------------------------------------------------------------------------
# `pytest -m "not slow"` is a developer's loop (pure numerics, adapters, in-process CLI
# checks); the README's test command runs everything. Slow: what carries the marker
# (`pytestmark = pytest.mark.slow` in a module whose tests start processes, clusters or
# whole FD runs; @pytest.mark.slow on one test that takes more than about a second on an
# idle core: a whole FD run, a long identification, a subprocess), and every test with
# real DDS (`ros`). The markers alone decide the tiers; no list of modules or tests does
# (tests/durations.txt orders the run, it selects nothing).
def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        if item.get_closest_marker('ros') is not None:
            item.add_marker(slow)
    _longest_first(items)


# --- the order: the long tests first, so that the xdist workers end together ---------------
# xdist hands tests out in collection order (run.sh: at most 2 at a time, --maxschedchunk),
# so a long test collected last kept one worker busy while the other had finished. Units
# go longest first by tests/durations.txt (a measured run; a test it does not name counts
# 0 s and keeps its place): a module with a module-scoped fixture is one unit (its tests
# stay together, the fixture is built once per worker), any other test is a unit alone.
# A unit of many short tests (file_grammar: 537, 0.1 s each) goes after every unit that is
# not: xdist's load scheduler sends a worker two more tests each time one of under 0.1 s
# ends, while its queue is shorter than a quarter of its share of what is pending, so a
# worker running such a block queued the long tests that came after it and ran them alone
# at the end (4 workers: three had finished for 150 s while the fourth still ran 49
# long tests). Only the order changes: which tests run is the markers' and -k's business.
SHORT_UNIT_S = 0.5  # [s] a unit's mean test time below which it is one of many short ones


def _longest_first(items):
    from support.durations import read

    seconds = read()
    if not seconds:
        return
    unit_of, cost, first, size = {}, {}, {}, {}
    for k, item in enumerate(items):
        defs = getattr(item, '_fixtureinfo', None)
        shared = defs is not None and any(
            d.scope == 'module' for fd in defs.name2fixturedefs.values() for d in fd)
        unit = item.module.__name__ if shared and item.module is not None else item.nodeid
        unit_of[item.nodeid] = unit
        cost[unit] = cost.get(unit, 0.0) + seconds.get(item.nodeid, 0.0)
        size[unit] = size.get(unit, 0) + 1
        first.setdefault(unit, k)

    def key(it):
        u = unit_of[it.nodeid]
        return (size[u] > 1 and cost[u] < SHORT_UNIT_S * size[u], -cost[u], first[u])

    items.sort(key=key)

