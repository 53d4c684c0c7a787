"""What a ROS user's own tooling sees of the package: the manifest validates against the
format-3 schema and parses with catkin_pkg, its dependencies are the ones the code uses,
and colcon builds and installs it with an ament index entry."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
MANIFEST = REPO / 'package.xml'
SCHEMA = Path(__file__).parent / 'data' / 'package_format3.xsd'

# Python import name -> rosdep key in the manifest (ROS packages are their own keys);
# None: no rosdep key exists (tests/data/rosdep_keys_jazzy.txt), installed by pip from
# requirements.lock and named in the manifest's comment and docs/ros-conventions.md
PY_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
           'matplotlib': 'python3-matplotlib', 'numba': 'python3-numba',
           'rosbags': 'python3-rosbags-pip', 'mcap_ros2': 'mcap-ros2-support',
           'mcap': None, 'rerun_cli': None, 'rerun': None, 'pyarrow': None,
           'distributed': None, 'dask': None, 'foxglove': None, 'zstandard': None,
           'lz4': None}
#: pip distributions of the keyless imports, as the manifest's comment names them
PIP_ONLY = {'mcap': 'mcap', 'rerun': 'rerun-sdk', 'rerun_cli': 'rerun-sdk',
            'pyarrow': 'pyarrow', 'distributed': 'dask[distributed]',
            'dask': 'dask[distributed]', 'foxglove': 'foxglove-sdk',
            'zstandard': 'zstandard', 'lz4': 'lz4'}
ROSDEP_SNAPSHOT = Path(__file__).parent / 'data' / 'rosdep_keys_jazzy.txt'
STDLIB = set(sys.stdlib_module_names)
FIRST_PARTY = {'bridge_sim', 'msgs_adapter'}


def _schema():
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(SCHEMA)))


def test_manifest_validates_against_the_format3_schema():
    from lxml import etree

    schema = _schema()
    assert schema.validate(etree.parse(str(MANIFEST))), schema.error_log


def test_schema_rejects_the_old_localhost_email():
    """The schema is not vacuous: the email that broke catkin_pkg and colcon fails it."""
    from lxml import etree

    bad = MANIFEST.read_bytes().replace(b'bridge-sim@example.org', b'bridge-sim@localhost')
    assert not _schema().validate(etree.ElementTree(etree.fromstring(bad)))


def test_catkin_pkg_parses_and_validates():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(MANIFEST))
    pkg.validate()
    assert pkg.name == 'bridge_sim' and pkg.package_format == 3
    assert pkg.get_build_type() == 'ament_python'


def _imports_of_package_code() -> set[str]:
    names = set()
    for root in ('bridge_sim', 'msgs_adapter'):
        for f in (REPO / root).rglob('*.py'):
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                if isinstance(node, ast.Import):
                    names |= {a.name.split('.')[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names.add(node.module.split('.')[0])
    return names - STDLIB - FIRST_PARTY


def test_declared_dependencies_are_the_used_ones():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(MANIFEST))
    declared = {d.name for d in pkg.exec_depends}
    used = set()
    for name in _imports_of_package_code():
        if name in PY_KEYS:
            if PY_KEYS[name] is not None:
                used.add(PY_KEYS[name])
        elif name in ('rclpy',) or name.endswith(('_msgs', '_srvs', '_interfaces')) \
                or name == 'ament_index_python':
            used.add(name)
        else:
            pytest.fail(f'package code imports {name!r}, which has no manifest key here')
    assert used - declared == set(), f'used but not declared: {sorted(used - declared)}'
    assert declared - used == set(), f'declared but unused: {sorted(declared - used)}'


def _setup_requirements() -> tuple[list[str], dict[str, list[str]]]:
    """setup.py's install_requires and extras_require, read from its source."""
    for node in ast.walk(ast.parse((REPO / 'setup.py').read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            kw = {k.arg: k.value for k in node.keywords}
            return ast.literal_eval(kw['install_requires']), ast.literal_eval(
                kw['extras_require'])
    raise AssertionError('no setup() call in setup.py')


def _dist(requirement: str) -> str:
    from packaging.requirements import Requirement

    return Requirement(requirement).name.lower().replace('_', '-')


def _is_ros(name: str) -> bool:
    return name in ('rclpy', 'ament_index_python') or name.endswith(
        ('_msgs', '_srvs', '_interfaces'))


def test_pip_install_requires_what_the_package_imports():
    """Issue 28: `pip install .` in a fresh venv gives a working `bridge-sim analyze`
    (checked by hand in a scratch venv: README.md), because install_requires names the
    distribution of every library the package code imports (ROS 2 in the 'ros' extra),
    and nothing it does not import; requirements.lock pins each of them."""
    from importlib.metadata import packages_distributions

    requires, extras = _setup_requirements()
    named = {_dist(r) for r in requires}
    dists = packages_distributions()
    used, ros = set(), False
    for name in _imports_of_package_code():
        if _is_ros(name):
            ros = True
            continue
        assert name in dists, f'package code imports {name!r}: not installed here'
        used |= {d.lower().replace('_', '-') for d in dists[name]}
    assert used - named == set(), f'imported, not in install_requires: {used - named}'
    assert named - used == set(), f'in install_requires, not imported: {named - used}'
    assert ros and {_dist(r) for r in extras['ros']} == {'ros-jazzy-rclpy',
                                                         'ros-jazzy-common-interfaces'}
    lock = {_dist(line) for line in (REPO / 'requirements.lock').read_text().splitlines()
            if line.strip() and not line.startswith('#')}
    assert named | {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces'} <= lock


def test_runtime_and_development_locks_are_apart():
    """requirements.lock is the runtime (the demo's environment: no test, lint or colcon
    tool), requirements-dev.lock the rest; no package is pinned twice."""
    def pins(name):
        return {_dist(line) for line in (REPO / name).read_text().splitlines()
                if line.strip() and not line.startswith('#')}

    runtime, dev = pins('requirements.lock'), pins('requirements-dev.lock')
    assert not runtime & dev, runtime & dev
    for tool in ('pytest', 'pytest-xdist', 'ruff', 'import-linter', 'colcon-core',
                 'catkin-pkg', 'lxml', 'mcap-ros2-support'):
        assert tool in dev and tool not in runtime, tool


def _rosdep_keys() -> dict[str, set[str]]:
    sections: dict[str, set[str]] = {}
    current = None
    for line in ROSDEP_SNAPSHOT.read_text().splitlines():
        if line.startswith('#') or not line.strip():
            continue
        if line.startswith('['):
            current = sections.setdefault(line.strip('[]'), set())
        else:
            current.add(line.strip())
    return sections


def test_every_manifest_key_resolves_in_the_rosdep_snapshot():
    """Issue 23.1: `rosdep install` resolves every key. System keys are checked against
    rosdistro's rosdep/base.yaml and python.yaml, ROS package keys against the packages
    released in jazzy/distribution.yaml (snapshot and its commit in tests/data)."""
    from catkin_pkg.package import parse_package

    keys = _rosdep_keys()
    assert len(keys['system']) > 2000 and len(keys['jazzy']) > 2000  # a real snapshot
    pkg = parse_package(str(MANIFEST))
    deps = {d.name for d in pkg.exec_depends + pkg.test_depends + pkg.build_depends
            + pkg.buildtool_depends}
    missing = sorted(d for d in deps if d not in keys['system'] | keys['jazzy'])
    assert not missing, f'keys rosdep cannot resolve: {missing}'


def test_the_issue_keys_are_absent_from_the_snapshot():
    """The snapshot is not vacuous: the five keys that broke `rosdep install` are not in
    it, and the pip-only libraries have no key under the usual spellings."""
    keys = _rosdep_keys()
    every = keys['system'] | keys['jazzy']
    for bad in ('python3-mcap-pip', 'python3-rerun-sdk-pip', 'python3-distributed-pip',
                'python3-pyarrow', 'python3-mcap-ros2-support-pip'):
        assert bad not in every
    for lib in ('mcap', 'rerun-sdk', 'distributed', 'dask', 'pyarrow', 'foxglove-sdk'):
        assert not {f'python3-{lib}', f'python3-{lib}-pip'} & every, lib


def test_manifest_names_how_to_install_the_pip_only_libraries():
    text = MANIFEST.read_text()
    for dist in set(PIP_ONLY.values()):
        assert dist in text, f'package.xml does not say how to install {dist}'
    lock = (REPO / 'requirements.lock').read_text().lower()
    for dist in set(PIP_ONLY.values()):
        name = dist.split('[')[0]
        assert f'\n{name}==' in '\n' + lock, f'{name} is not pinned in requirements.lock'


#: what `colcon test` runs in the scratch workspace: a selected subset (the whole suite
#: takes many minutes on two shared cores; README.md gives both commands): the bridge
#: files and the CLI, the wind publisher over real DDS included, run by colcon's pytest
#: step from the workspace's copy of tests/
COLCON_TEST_SUBSET = ['tests/test_params.py', 'tests/test_cli.py', '-m', 'not slow']


def test_the_readme_gives_the_subset_colcon_test_runs_in_the_check():
    """README.md says exactly what the scratch workspace's `colcon test` runs (issue 29):
    the command with COLCON_TEST_SUBSET, and that the whole suite is not run there."""
    readme = ' '.join((REPO / 'README.md').read_text().split())
    args = ' '.join(f'"{a}"' if ' ' in a else a for a in COLCON_TEST_SUBSET)
    assert f'colcon test --pytest-args {args}' in readme
    assert 'The whole suite under colcon is not run by any check' in readme


def _copy_source(dst: Path) -> None:
    """The README's recipe: every file git tracks (`git archive HEAD | tar -x -C DST`),
    from the working tree here so that uncommitted edits are the ones tested."""
    dst.mkdir(parents=True)
    listed = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO, capture_output=True,
                            timeout=60)
    if listed.returncode != 0:
        pytest.skip('not a git checkout: the recipe copies what git tracks')
    for name in listed.stdout.decode().split('\0'):
        if name and (REPO / name).is_file():
            (dst / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, dst / name)


@pytest.mark.slow
def test_colcon_builds_installs_and_the_ament_index_finds_it(tmp_path, subprocess_env):
    """`colcon build` in a scratch workspace, then what `ros2 run bridge_sim bridge_node`
    does: find the package through ament_index_python and run its executable."""
    colcon = Path(sys.prefix) / 'bin' / 'colcon'
    if not colcon.exists():
        pytest.skip('colcon is not installed in this environment')
    ws = tmp_path / 'ws'
    _copy_source(ws / 'src' / 'bridge_sim')
    env = dict(subprocess_env)
    env['COLCON_HOME'] = str(tmp_path / 'colcon_home')
    out = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert 'ament_python' in out.stdout + out.stderr or (ws / 'install' / 'bridge_sim').is_dir()
    prefix = ws / 'install' / 'bridge_sim'
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'bridge_sim'
    assert marker.is_file(), 'no ament index entry: ros2 run would not find the package'
    assert (prefix / 'share' / 'bridge_sim' / 'config' / 'params.yaml').is_file()
    assert (prefix / 'share' / 'bridge_sim' / 'config' / 'fastdds_localhost.xml').is_file()
    env['AMENT_PREFIX_PATH'] = f"{prefix}:{env.get('AMENT_PREFIX_PATH', '')}"
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as share\n'
            "import os\nprint(get_package_prefix('bridge_sim'))\n"
            "print(os.path.join(share('bridge_sim'), 'config', 'params.yaml'))\n")
    found = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    assert found.stdout.split()[0] == str(prefix)
    exe = prefix / 'lib' / 'bridge_sim' / 'bridge_node'
    assert exe.is_file() and os.access(exe, os.X_OK)
    # the installed node runs from the install space and refuses a bad parameter cleanly
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env['PYTHONPATH'] = f"{site}:{env.get('PYTHONPATH', '')}"
    run = subprocess.run([str(exe), '--ros-args', '-p', 'n_intervals:=3'], env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stdout + run.stderr
    assert 'n_intervals' in run.stderr and 'Traceback' not in run.stderr
    # issue 29.2: with no DDS variable set, every socket of the installed node is on
    # loopback (it points Fast DDS at its shipped profile itself)
    if shutil.which('ss') is not None:
        from support.ros import DDS_VARS, sockets_of_running

        bare = {k: v for k, v in env.items() if k not in DDS_VARS}
        socks, rc, err = sockets_of_running([str(exe)], bare)
        assert len(socks) >= 3, (socks, err[-2000:])
        off = [s for s in socks if not s[1].startswith('127.0.0.1:')]
        assert not off, f'installed bridge_node: sockets off loopback: {off} (all: {socks})'
        assert 'Traceback' not in err, err[-2000:]
    # issue 29.8: `colcon test` runs the copied tests/ (a subset here: COLCON_TEST_SUBSET)
    tested = subprocess.run([str(colcon), 'test', '--base-paths', 'src',
                             '--pytest-args', *COLCON_TEST_SUBSET], cwd=ws, env=env,
                            capture_output=True, text=True, timeout=600)
    assert tested.returncode == 0, tested.stdout[-3000:] + tested.stderr[-3000:]
    import xml.etree.ElementTree as ET

    suite = ET.parse(ws / 'build' / 'bridge_sim' / 'pytest.xml').getroot()
    suite = suite if suite.tag == 'testsuite' else suite.find('testsuite')
    ran = int(suite.get('tests')) - int(suite.get('skipped'))
    assert ran >= 20 and suite.get('failures') == '0' and suite.get('errors') == '0', \
        ET.tostring(suite)[:3000]
    names = {c.get('classname', '') for c in suite.iter('testcase')}
    assert any('test_cli' in n for n in names) and any('test_params' in n for n in names)
    result = subprocess.run([str(colcon), 'test-result', '--test-result-base', 'build'],
                            cwd=ws, env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and f'{suite.get("tests")} tests' in result.stdout, \
        result.stdout + result.stderr
    # the monitor's executable, as `ros2 run bridge_sim monitor` starts it
    mon = prefix / 'lib' / 'bridge_sim' / 'monitor'
    assert mon.is_file() and os.access(mon, os.X_OK)
    helped = subprocess.run([str(mon), '--help'], env=env, capture_output=True, text=True,
                            timeout=120)
    assert helped.returncode == 0 and 'bridge-sim monitor' in helped.stdout, \
        helped.stdout + helped.stderr
