"""The shape of the code base (issues 10, 28), checked rather than promised: the import
layers (import-linter's contracts in pyproject.toml), no classes hidden in functions, a
CLI that imports only the command it runs, a physics that reads no files or clocks."""
from __future__ import annotations

import ast
import contextlib
import io
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ('bridge_sim', 'msgs_adapter')


def _modules():
    for pkg in PACKAGES:
        yield from sorted((REPO / pkg).rglob('*.py'))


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


def test_the_import_layers_hold():
    """docs/architecture.md's layers, the forbidden imports and no circles, as import-linter
    contracts (pyproject.toml's [tool.importlinter]); import-linter's report on failure."""
    from importlinter.cli import lint_imports

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = lint_imports(config_filename=str(REPO / 'pyproject.toml'), no_cache=True,
                          no_logo=True)
    assert rc == 0, out.getvalue()[-6000:] + err.getvalue()[-2000:]
    assert 'BROKEN' not in out.getvalue() and ' KEPT' in out.getvalue()


def _contracts() -> list[dict]:
    import tomllib

    return tomllib.loads((REPO / 'pyproject.toml').read_text())['tool']['importlinter'][
        'contracts']


def test_every_package_has_its_layer():
    """A new package or top-level module of bridge_sim (or msgs_adapter) is in the layers
    contract, so no code escapes the rules by being left out of them."""
    layers = next(c for c in _contracts() if c['type'] == 'layers')['layers']
    named = {m.strip() for layer in layers for m in layer.replace(':', '|').split('|')}
    parts = {'msgs_adapter'}
    for child in sorted((REPO / 'bridge_sim').iterdir()):
        if child.name.startswith(('_', '.')) or child.name == 'config':
            continue
        if child.suffix == '.py' or (child / '__init__.py').exists():
            parts.add(f'bridge_sim.{child.stem}')
    io_modules = {f'bridge_sim.io.{f.stem}' for f in (REPO / 'bridge_sim' / 'io').glob('*.py')
                  if f.stem != '__init__'}
    covered = {m for m in parts if m in named} | (
        {'bridge_sim.io'} if io_modules <= named else set())
    assert covered == parts, sorted(parts - covered)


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
