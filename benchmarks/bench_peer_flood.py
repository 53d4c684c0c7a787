"""What a hostile peer's flood of big messages costs the node's other inputs (issue 31).

    ./run.sh python benchmarks/bench_peer_flood.py [--winds 225] [--rounds 2]
                                                   [--baseline DIR]

Starts `bridge-sim run -p record_path:=...` as its own process and, per case, a hostile
peer and a wind peer, each a process of its own (tests/support/flood_peer.py): the wind
peer sends ``--winds`` winds at 20 Hz (reliable, depth 10, as `ros2 topic pub`), the
hostile peer floods from before the first wind to after the last. The cases:

- ``none``: no flood (the baseline);
- ``service``: 5 MB ListParameters requests to the node's own parameter service (a
  burst of 100, then as fast as it sends);
- ``topic``: 5 MB messages on a topic the node does not read, to a reader in another
  process.

(5 MB on wind/speed itself cannot be sent from rclpy: its publisher refuses a Float64
that long. A writer of another DDS stack can; the node refuses it on its length,
``guard.MAX_BYTES``, docs/hardening.md.)

After the last wind the flood ends and the node has ``SETTLE_S`` to take what it holds
before it is stopped. For each case it prints the winds the node took (counted from its
recording, read back by the bag reader), which were lost, the node's peak RSS while the
winds came (sampled every 0.2 s from /proc), the floods sent, and the machine's load.
With ``--baseline DIR`` (another checkout with its own .venv) the same cases run on that
version's node too, in the same run, rounds alternated.
"""
from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))

from common import cpu_model, rss_mb, stop  # noqa: E402

PEER = Path(__file__).resolve().parents[1] / 'tests' / 'support' / 'flood_peer.py'
BIG = 5_000_000
CASES = ('none', 'service', 'topic')
#: after the last wind and the flood's end, before the node is stopped [s]
SETTLE_S = 5.0


def _peer(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(PEER), *map(str, args)], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, **kw)


def _end(proc) -> str:
    try:
        return proc.communicate(timeout=60)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


def one(case: str, prefix: Path | None, winds: int) -> dict:
    """One node, one case: the winds it took, which were lost, its peak RSS [MB] while
    they came, the floods sent."""
    import selectors

    from msgs_adapter.mcap import read_messages

    exe = (prefix or Path(sys.prefix)) / 'bin' / 'bridge-sim'
    with tempfile.TemporaryDirectory(prefix='bench_peer_flood_') as tmp:
        bag = Path(tmp) / 'bag'
        node = subprocess.Popen([str(exe), 'run', '--ros-args', '-p',
                                 f'record_path:={bag}'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        peers, flood, peak = [], None, 0.0
        try:
            if case == 'topic':
                peers.append(_peer('reader', '/flood'))
            if case == 'service':
                flood = _peer('hostile', '/bridge_sim/list_parameters', BIG, 100)
            elif case == 'topic':
                flood = _peer('raw', '/flood', BIG)
            if flood is not None:
                flood.stdout.readline()  # 'burst N' or 'flooding': under way
            wind = _peer('wind', winds, 20.0)
            peers.append(wind)
            sel = selectors.DefaultSelector()
            sel.register(wind.stdout, selectors.EVENT_READ)
            wind.stdout.readline()  # 'matched'
            deadline = time.monotonic() + 600
            while not sel.select(0.2):  # until 'sent N', after the last wind
                peak = max(peak, rss_mb(node.pid))
                if wind.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f'{case}: the wind peer stopped or hung')
        finally:
            # the flood ends, the node is given SETTLE_S to take what it holds, then it
            # stops (its recording finalised) while the wind peer is still there
            flooded = _end(flood).split() if flood is not None else []
            time.sleep(SETTLE_S)
            stop(node, timeout=60)
            for p in peers:
                _end(p)
        got = {round((struct.unpack_from('<d', m.data, 4)[0] - 10.0) * 100)
               for m in read_messages(bag, topics=['/wind/speed'])}
    lost = sorted(set(range(winds)) - got)
    return {'taken': len(got & set(range(winds))), 'lost': lost, 'peak': peak,
            'flood': int(flooded[-1]) if flooded else 0, 'load': os.getloadavg()[0]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--winds', type=int, default=225, help='winds sent, at 20 Hz')
    ap.add_argument('--rounds', type=int, default=2, help='runs of each case')
    ap.add_argument('--cases', nargs='+', choices=CASES, default=list(CASES))
    ap.add_argument('--baseline', type=Path, metavar='DIR',
                    help='another checkout with its own .venv, measured in the same run')
    args = ap.parse_args()
    print(f'{cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} at start; '
          f'{args.winds} winds at 20 Hz a case; floods of {BIG / 1e6:g} MB messages',
          flush=True)
    versions = [('this checkout', None)]
    if args.baseline is not None:
        versions.append((f'baseline {args.baseline}', args.baseline.resolve() / '.venv'))
    print(f'  {"version":30s} {"case":8s} {"taken":>9s} {"peak RSS":>8s} {"floods":>6s} '
          f'{"load":>5s}  lost')
    for _ in range(args.rounds):
        for case in args.cases:
            for label, prefix in versions:
                x = one(case, prefix, args.winds)
                lost = x['lost']
                shown = (f'{lost[:12]}{" ..." if len(lost) > 12 else ""}' if lost else '')
                print(f'  {label[:30]:30s} {case:8s} {x["taken"]:4d}/{args.winds:<4d} '
                      f'{x["peak"]:5.0f} MB {x["flood"]:6d} {x["load"]:5.1f}  {shown}',
                      flush=True)
    print(f'load {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
