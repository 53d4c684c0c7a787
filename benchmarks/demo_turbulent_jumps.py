"""The turbulent demo's jumps over several seeds (issue 30.6; docs/monitoring.md).

    ./run.sh python benchmarks/demo_turbulent_jumps.py              seeds 0-9, --quick
    ./run.sh python benchmarks/demo_turbulent_jumps.py --seeds 3 --full

Runs ``bridge-sim demo --turbulence 0.1 --turbulence-seed S --no-rerun --report`` for each
seed (one after the other: the demo paces itself against the wall clock) and prints
each jump up against Uc, the jump down against U*, and the spread. A loaded machine runs
the demo slower (on bridge time: the same figures); a run that fails (e.g. one that made
no progress for demo_report.STALL_S) is reported and left out of the figures.
ROS_DOMAIN_ID is taken from the environment (default 0). Exit code 0.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def run_seed(seed: int, full: bool, work: Path) -> dict | str:
    exe = Path(sys.prefix) / 'bin' / 'bridge-sim'
    report = work / f'seed{seed}.json'
    cmd = [str(exe), 'demo', '--turbulence', '0.1', '--turbulence-seed', str(seed),
           '--no-rerun', '--out', str(work / f'rec{seed}'), '--report', str(report)]
    if not full:
        cmd.append('--quick')
    res = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
    if res.returncode != 0:
        lines = (res.stderr.strip() or res.stdout.strip() or 'no output').splitlines()
        return lines[-1]
    return json.loads(report.read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, default=10, help='seeds 0 .. N-1 (default 10)')
    ap.add_argument('--full', action='store_true', help='the full-speed demo, not --quick')
    args = ap.parse_args(argv)
    print(f'load average at the start: {os.getloadavg()[0]:.1f}', flush=True)
    ups, downs = [], []
    with tempfile.TemporaryDirectory(prefix='demo_jumps_') as tmp:
        for s in range(args.seeds):
            r = run_seed(s, args.full, Path(tmp))
            if isinstance(r, str):
                print(f'  seed {s}: not counted ({r})', flush=True)
                continue
            up, down = r['fd_jump_up_m_per_s'], r['fd_jump_down_m_per_s']
            uc, us = r['Uc_m_per_s'], r['U_star_m_per_s']
            if up is None or down is None:
                print(f'  seed {s}: a jump not reached (up {up}, down {down})', flush=True)
                continue
            ups.append(up - uc)
            downs.append(down / us - 1)
            print(f'  seed {s}: jump up {up:6.2f} m/s (Uc + {up - uc:4.2f}), jump down '
                  f'{down:6.2f} m/s ({100 * (down / us - 1):+5.1f} % of U*)', flush=True)
    if ups:
        print(f'jump up - Uc over {len(ups)} seeds: {min(ups):.2f} ... {max(ups):.2f} m/s, '
              f'median {statistics.median(ups):.2f}; within 2 m/s: '
              f'{sum(u <= 2.0 for u in ups)} of {len(ups)}')
        print(f'jump down / U* - 1: {100 * min(downs):+.1f} ... {100 * max(downs):+.1f} %')
    return 0


if __name__ == '__main__':
    sys.exit(main())
