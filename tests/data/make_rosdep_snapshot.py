"""Regenerate rosdep_keys_jazzy.txt from a ros/rosdistro git directory (no network).

    python tests/data/make_rosdep_snapshot.py /path/to/rosdistro.git COMMIT

Keeps the key names only: the system keys of rosdep/base.yaml and rosdep/python.yaml,
and the package names released in jazzy/distribution.yaml (what rosdep resolves a ROS
package key to). test_package_manifest checks every key of package.xml against it.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

OUT = Path(__file__).with_name('rosdep_keys_jazzy.txt')


def main(git_dir: str, commit: str) -> None:
    def show(path: str) -> str:
        return subprocess.run(['git', '--git-dir', git_dir, 'show', f'{commit}:{path}'],
                              capture_output=True, text=True, check=True).stdout

    date = subprocess.run(['git', '--git-dir', git_dir, 'show', '-s', '--format=%cs', commit],
                          capture_output=True, text=True, check=True).stdout.strip()
    rules: dict = {}
    for f in ('rosdep/base.yaml', 'rosdep/python.yaml'):
        rules.update(yaml.safe_load(show(f)))
    released = set()
    for name, repo in yaml.safe_load(show('jazzy/distribution.yaml'))['repositories'].items():
        rel = repo.get('release')
        if rel:
            released |= set(rel.get('packages', [name]))
    lines = ['# rosdep keys (names only) of ros/rosdistro at commit',
             f'# {commit} ({date}):',
             '# rosdep/base.yaml and rosdep/python.yaml (system keys), then the packages '
             'released in',
             '# jazzy/distribution.yaml (ROS keys). Regenerate with '
             'tests/data/make_rosdep_snapshot.py.',
             '[system]', *sorted(rules), '[jazzy]', *sorted(released)]
    OUT.write_text('\n'.join(lines) + '\n')


if __name__ == '__main__':
    main(*sys.argv[1:3])
