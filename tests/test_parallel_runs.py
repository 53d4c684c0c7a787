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
