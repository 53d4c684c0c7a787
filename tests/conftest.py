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

from support.ros import next_domain_id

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
# checks: under 2 minutes); the README's test command runs everything. Slow: what is
# marked so by hand (long numerical runs), every test with real DDS (`ros`: nodes,
# discovery, subprocesses; seconds each), and the modules below, whose tests start
# processes, clusters or whole FD runs (measured with --durations: most take 2-25 s).
SLOW_MODULES = {
    'test_cli_physics', 'test_continuation', 'test_continuation_two_parameter',
    'test_demo', 'test_hostile', 'test_hostile_generated', 'test_hostile_files',
    'test_identification_cli', 'test_package_manifest', 'test_rerun_cli',
    'test_rerun_monitoring_replay', 'test_rerun_viewer', 'test_signals_and_full_disk',
    'test_spectrum', 'test_sweep', 'test_sweep_separatrix', 'test_bag_hardening',
}


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        module = item.module.__name__.rsplit('.', 1)[-1] if item.module else ''
        if module in SLOW_MODULES or item.get_closest_marker('ros') is not None:
            item.add_marker(slow)
