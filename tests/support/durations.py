"""The suite's long tests and what they take: tests/durations.txt, read by tests/conftest.py
to hand the long tests out first (so that the xdist workers end together). It decides the
order only: which tests run, and their tiers, are the markers' business.

Refresh it from a whole run's JUnit XML (the times of a loaded machine are fine: only
their order counts):

    ./run.sh test --junitxml=/tmp/j.xml
    ./run.sh python -m tests.support.durations /tmp/j.xml
"""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

FILE = Path(__file__).resolve().parent.parent / 'durations.txt'
MIN_S = 2.0  # shorter tests keep their collection order: their order changes nothing
HEADER = """\
# seconds (set-up, call and tear-down) of the tests that take 2 s or more: the order
# in which tests/conftest.py hands them out (longest first), nothing else.
# Written by tests/support/durations.py from {source}; refresh with
#   ./run.sh test --junitxml=/tmp/j.xml && ./run.sh python -m tests.support.durations /tmp/j.xml
"""


def read(path: Path = FILE) -> dict[str, float]:
    """{node id: seconds} of the file (empty when it is missing)."""
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith('#'):
            s, nodeid = line.split(' ', 1)
            out[nodeid] = float(s)
    return out


def from_junit(xml: Path) -> dict[str, float]:
    """{node id: seconds} of every test case of a pytest JUnit XML file."""
    out = {}
    for tc in ET.parse(xml).iter('testcase'):
        parts = tc.get('classname', '').split('.')
        path = '/'.join(parts[:2]) + '.py'  # tests.test_x[.Class]
        out['::'.join([path, *parts[2:], tc.get('name', '')])] = float(tc.get('time', 0))
    return out


def write(times: dict[str, float], source: str, path: Path = FILE) -> int:
    rows = sorted(((s, n) for n, s in times.items() if s >= MIN_S), key=lambda r: (-r[0], r[1]))
    path.write_text(HEADER.format(source=source) + ''.join(f'{s:.1f} {n}\n' for s, n in rows))
    return len(rows)


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_file():
        print('usage: python -m tests.support.durations JUNIT.xml (a whole run of the suite)',
              file=sys.stderr)
        return 2
    n = write(from_junit(Path(argv[0])), Path(argv[0]).name)
    print(f'{FILE}: {n} tests of {MIN_S:g} s or more')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
