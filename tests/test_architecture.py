"""The shape of the code base (issue 10), checked rather than promised: layers, module
size, no classes hidden in functions, a CLI that imports only the command it runs."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ('bridge_sim', 'msgs_adapter')
MAX_LINES = 600


def _modules():
    for pkg in PACKAGES:
        yield from sorted((REPO / pkg).rglob('*.py'))


@pytest.mark.parametrize('path', list(_modules()), ids=lambda p: str(p.relative_to(REPO)))
def test_no_module_over_600_lines(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f'{path.relative_to(REPO)} has {n} lines (limit {MAX_LINES})'


@pytest.mark.parametrize('path', list(_modules()), ids=lambda p: str(p.relative_to(REPO)))
def test_no_class_defined_inside_a_function(path):
    tree = ast.parse(path.read_text(), str(path))
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inner = [n.name for n in ast.walk(fn) if isinstance(n, ast.ClassDef)]
            assert not inner, f'{path.name}: class {inner} defined inside {fn.name}()'


HEAVY = ('scipy', 'numba', 'rclpy', 'rerun', 'mcap', 'matplotlib', 'distributed')


@pytest.mark.parametrize('command', ['info', 'record', 'replay', 'view', 'recover',
                                     'identify', 'monitor'])
def test_help_of_a_command_imports_no_heavy_library(command):
    """`bridge-sim CMD --help` builds only CMD's parser: none of the libraries that made
    `info --help` take 1.2-1.9 s is imported (the time itself: benchmarks/bench_cli.py)."""
    code = ('import sys\nfrom bridge_sim.cli.main import main\n'
            'try:\n    main([sys.argv[1], "--help"])\nexcept SystemExit:\n    pass\n'
            f'print("LOADED:" + ",".join(m for m in {HEAVY!r} if m in sys.modules))\n')
    out = subprocess.run([sys.executable, '-c', code, command], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    loaded = out.stdout.rsplit('LOADED:', 1)[1].strip()
    assert loaded == '', f'bridge-sim {command} --help imported {loaded}'


def _imported(f: Path):
    """The modules ``f`` imports: absolute names, and '..name' for an import from a
    parent package (relative imports inside a package are its own business)."""
    for node in ast.walk(ast.parse(f.read_text(), str(f))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
        elif isinstance(node, ast.ImportFrom) and node.level > 1:
            yield '..' + (node.module or '')


def _breaches(folder: Path, banned) -> list[str]:
    return [f'{f.relative_to(REPO)} imports {name}' for f in sorted(folder.rglob('*.py'))
            for name in _imported(f)
            if name.startswith('..') or any(name == b or name.startswith(b + '.')
                                             for b in banned)]


UPPER = ('rclpy', 'mcap', 'mcap_ros2', 'rosbags', 'rerun', 'msgs_adapter', 'bridge_sim.ros',
         'bridge_sim.cli', 'std_msgs', 'sensor_msgs')


@pytest.mark.parametrize('layer, also', [
    ('physics', ('bridge_sim.sim', 'bridge_sim.analysis', 'bridge_sim.io')),
    ('analysis', ('bridge_sim.sim',)),
    ('sim', ('bridge_sim.analysis',)),
    # identification must work on a real bridge's data: no model, no plotting, no numba
    ('identification', ('bridge_sim.physics', 'bridge_sim.sim', 'bridge_sim.ensemble',
                        'matplotlib', 'numba')),
])
def test_lower_layers_never_import_the_upper_ones(layer, also):
    """The import rule ruff enforces (banned-api in each layer's ruff.toml), checked here
    on the source too, so removing the lint config cannot hide a breach."""
    assert _breaches(REPO / 'bridge_sim' / layer, UPPER + also) == []


def test_msgs_adapter_imports_nothing_of_the_physics():
    """Issue 20: the adapters compute no physics; MSM values are passed in."""
    assert _breaches(REPO / 'msgs_adapter', ('bridge_sim.physics',)) == []


FILE_CALLS = {'open', 'read_text', 'write_text', 'read_bytes', 'write_bytes', 'mkdir',
              'unlink', 'savefig', 'savez', 'load', 'save', 'as_file', 'files'}
CLOCK_MODULES = {'time', 'datetime', 'os', 'io', 'shutil', 'tempfile', 'glob',
                 'importlib.resources', 'pathlib'}


def test_physics_reads_no_files_and_no_clock():
    """Issue 20/22: loading and saving live in bridge_sim.io, timings in the caller. The
    physics imports none of the modules that read files or clocks, and calls no file
    method (np.load/np.save included)."""
    for f in (REPO / 'bridge_sim' / 'physics').rglob('*.py'):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            where = f'{f.relative_to(REPO)}:{getattr(node, "lineno", 0)}'
            if isinstance(node, ast.Import):
                hit = [a.name for a in node.names if a.name in CLOCK_MODULES]
                assert not hit, f'{where} imports {hit}'
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                mod = node.module or ''
                assert mod not in CLOCK_MODULES and not any(
                    mod == 'importlib' and a.name == 'resources' for a in node.names), \
                    f'{where} imports from {mod}'
            elif isinstance(node, ast.Call):
                fn = node.func
                name = fn.id if isinstance(fn, ast.Name) else (
                    fn.attr if isinstance(fn, ast.Attribute) else '')
                assert name not in FILE_CALLS, f'{where} calls {name}()'


def test_test_helpers_are_imported_one_way():
    """Issue 20: one copy of each helper, in tests/support, imported as ``support.<module>``;
    no test imports conftest (as conftest or tests.conftest: two copies, two domain-id
    counters) or another test module."""
    assert _breaches(REPO / 'tests', ('conftest', 'tests.conftest', 'tests.support')) == []
    assert [f'{f.name}: {n}' for f in sorted((REPO / 'tests').rglob('*.py'))
            for n in _imported(f) if n.startswith('test_')] == []


def test_no_benchmark_imports_the_cli():
    """Issue 20: benchmarks measure the layers below the CLI (or run it as a process)."""
    assert _breaches(REPO / 'benchmarks', ('bridge_sim.cli',)) == []
