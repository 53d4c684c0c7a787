"""The suite runs in parallel (issue 28): xdist's workers, and runs side by side, never
share a DDS domain id; the block of a run is split between its workers."""
from __future__ import annotations

import os

import pytest

from support.ros import (
    DOMAINS_ENV,
    RANDOM_BLOCK,
    next_domain_id,
    parse_block,
    random_block,
    worker_slice,
)


def test_workers_get_disjoint_slices_of_the_block():
    for start, count, workers in ((76, 25, 2), (1, 40, 3), (0, 233, 8), (10, 2, 2)):
        ids = [set(range(b, b + n)) for b, n in
               (worker_slice(start, count, f'gw{k}', workers) for k in range(workers))]
        assert all(ids) and sum(map(len, ids)) == len(set().union(*ids))  # disjoint
        assert set().union(*ids) <= set(range(start, start + count))
    assert worker_slice(76, 25, '', 1) == (76, 25)  # no xdist: the whole block
    with pytest.raises(ValueError, match='cannot be split between 3 workers'):
        worker_slice(5, 2, 'gw0', 3)


def test_a_block_is_checked_and_a_random_one_is_valid():
    assert parse_block('76:25') == (76, 25)
    for bad in ('76', '76:0', '220:20', 'a:b', '-1:5'):
        with pytest.raises(ValueError, match=DOMAINS_ENV):
            parse_block(bad)
    for _ in range(50):
        start, count = parse_block(random_block())
        assert count == RANDOM_BLOCK and 1 <= start and start + count <= 232


def test_this_process_draws_from_its_own_slice():
    start, count = parse_block(os.environ[DOMAINS_ENV])  # conftest.py exported the block
    base, n = worker_slice(start, count, os.environ.get('PYTEST_XDIST_WORKER', ''),
                           int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')))
    drawn = {next_domain_id() for _ in range(2 * n)}
    assert drawn == set(range(base, base + n))


BURN = """
import subprocess, sys, time


def _burn(seconds):
    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_burns_here():
    _burn(0.3)


def test_burns_in_a_child():
    subprocess.run([sys.executable, '-c', 'import time\\nend = time.process_time() + 0.3\\n'
                    'while time.process_time() < end: pass'], check=True)


def test_sleeps():
    time.sleep(0.3)
"""


def test_the_cpu_time_plugin_counts_each_tests_own_and_its_childrens(tmp_path):
    """tests/support/cputime.py (how the suite is measured on a shared machine): a test that
    burns 0.3 s of a core is counted there, one whose child burns it is counted as its
    started processes', one that sleeps 0.3 s costs almost nothing; the JUnit XML holds the
    property and the summary says the total. Bounds: at least the 0.3 s burnt (CPU time
    is not stretched by load), a sleeping test under 0.1 s."""
    import subprocess
    import sys
    import xml.etree.ElementTree as ET
    from pathlib import Path

    repo = Path(__file__).resolve().parent.parent
    (tmp_path / 'test_burn.py').write_text(BURN)
    env = dict(os.environ, PYTHONPATH=str(repo))
    junit = tmp_path / 'j.xml'
    out = subprocess.run([sys.executable, '-m', 'pytest', '-p', 'tests.support.cputime',
                          '-p', 'no:cacheprovider', '-q', str(tmp_path / 'test_burn.py'),
                          f'--junitxml={junit}', f'--rootdir={tmp_path}'], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    cpu = {}
    for tc in ET.parse(junit).iter('testcase'):
        (prop,) = [p.get('value') for p in tc.iter('property') if p.get('name') == 'cpu_s']
        cpu[tc.get('name')] = tuple(float(v) for v in prop.split('+'))
    assert cpu['test_burns_here'][0] >= 0.3 and cpu['test_burns_here'][1] < 0.1
    assert cpu['test_burns_in_a_child'][1] >= 0.3
    assert sum(cpu['test_sleeps']) < 0.1
    assert '3 tests:' in out.stdout and 'CPU time' in out.stdout
