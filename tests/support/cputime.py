"""What each test costs in CPU time, the figure a shared, loaded machine distorts least
(its wall time there is mostly waiting for a core): a pytest plugin, loaded on demand.

    ./run.sh test -p tests.support.cputime --junitxml=/tmp/j.xml

Each test's CPU seconds (set-up, call and tear-down) in its worker's process and in the
processes it started and waited for (getrusage: self and children) are added to its
report as the user property ``cpu_s`` (so a JUnit XML file holds them, one <property> a
test case) and summed at the end of the run: the total, the share of the started
processes and the most expensive modules. It changes nothing else.
"""
from __future__ import annotations

import resource

import pytest

PROPERTY = 'cpu_s'


def _cpu() -> tuple[float, float]:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    item._bridge_sim_cpu0 = _cpu()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    start = getattr(item, '_bridge_sim_cpu0', None)
    if call.when == 'teardown' and start is not None:
        me, kids = _cpu()
        outcome.get_result().user_properties.append(
            (PROPERTY, f'{me - start[0]:.3f}+{kids - start[1]:.3f}'))


def cpu_of(report) -> tuple[float, float] | None:
    """(seconds in the test's own process, in the processes it started) of a teardown
    report, None without the property."""
    for name, value in getattr(report, 'user_properties', ()):
        if name == PROPERTY:
            me, kids = str(value).split('+')
            return float(me), float(kids)
    return None


_seen: dict[str, tuple[float, float]] = {}


def pytest_runtest_logreport(report):
    if report.when == 'teardown':
        cpu = cpu_of(report)
        if cpu is not None:
            _seen[report.nodeid] = cpu


def pytest_terminal_summary(terminalreporter):
    if not _seen or hasattr(terminalreporter.config, 'workerinput'):
        return
    me = sum(c[0] for c in _seen.values())
    kids = sum(c[1] for c in _seen.values())
    modules: dict[str, float] = {}
    for nodeid, (a, b) in _seen.items():
        mod = nodeid.split('::')[0]
        modules[mod] = modules.get(mod, 0.0) + a + b
    tr = terminalreporter
    tr.write_sep('-', 'CPU time (tests/support/cputime.py)')
    tr.write_line(f'{len(_seen)} tests: {me + kids:.0f} s of a core ({me:.0f} s in the test '
                  f'processes, {kids:.0f} s in the processes they started)')
    for mod, s in sorted(modules.items(), key=lambda kv: -kv[1])[:12]:
        tr.write_line(f'{s:8.1f} s  {mod}')
