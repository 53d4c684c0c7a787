"""Every bridge_sim ROS process ends after SIGINT/SIGTERM, with 130: a stress test.

    ./run.sh python benchmarks/stress_shutdown.py [--rounds 40] [--burners 0]
        [--scenarios all] [--conditions together,stagger,churn,join] [--churners 1]
        [--force-race] [--hang-s 30] [--out DIR] [--domains 10:25]

Issue 31.8's rule at the last moments of a run. Each round starts one scenario's console
processes the way a user does (`bridge-sim run` with either executor, `bridge-sim wind`
at 1 kHz or 10 Hz, `record`, `replay`, `monitor`) on one DDS domain, waits until each is
up, and signals them under one condition:

- ``together``: every process in the same instant (SIGTERM to the first, SIGINT to the
  others, as tests/test_node.py's wind-flood test does);
- ``stagger``: 0-15 ms apart, in random order, each its random signal;
- ``churn``: together, while ``--churners`` peer processes create and destroy 5
  publishers in a loop (endpoints joining and leaving: every participant's discovery listener
  is busy all the time);
- ``join``: together, with one more `bridge-sim wind` started 0.3-2.5 s before the
  signals (its participant and endpoints are being discovered during the teardown); it
  is signalled 1.5 s after the others (a peer leaving after them).

The processes start with SIGINT at its default action, as from a terminal: started from
a background job of a non-interactive shell (``nohup ... &``) they would inherit it
ignored, and a SIGINT before ``bridge_sim.signals.install()`` (their first 0.3-0.5 s)
would be lost, which is the shell's doing, not theirs.

For every process it records the exit status, the time from its signal to its exit, and
whether the line of the hard exit deadline was printed. A process not gone after
``--hang-s`` seconds is a hang: its CPU use over one second, ``gdb -batch -ex 'thread
apply all bt'`` and ``py-spy dump --native`` go to DIR/hang-<round>-<kind>-<pid>.txt,
then it is killed. ``--burners N`` runs N busy-loop processes for the whole run (load),
killed at the end. The tally at the end: per process kind and condition, processes,
exits 130, other exits, hangs, tracebacks, and the median/max time to exit.

The hang this was written for (docs/hardening.md, "Signals": the Fast DDS 2.14 lock-up):
rmw's destroy_participant calls ``set_listener(nullptr)``, which in the wheel's
libfastrtps waits for a running participant-listener callback with an overflowed
deadline and spins holding the mutex that callback needs to end; a console process ends
anyway, 20 s later, through ``signals.hard_deadline``. It needs a peer's endpoint to
come or go in one instant, so it is rare; ``--force-race`` preloads
benchmarks/force_listener_race.c (built with the C compiler) into the processes under
test, which forces that interleaving once per process with the real libraries (column
``frc``: forced; ``ddl``: the deadline's line printed).
"""
from __future__ import annotations

import argparse
import collections
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import cpu_model, cpu_seconds

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BIN = Path(sys.prefix) / 'bin'
BAG = ROOT / 'recordings' / 'samples' / 'demo-hysteresis'
RUN = ['run', '--ros-args', '-p', 'real_time_factor:=20.0', '-p', 'publish_rate:=50.0']

#: the process kinds: (bridge-sim arguments, the line that says it is up or None)
KINDS = {
    'run-events': (RUN + ['-p', 'executor:=events'], 'bridge ready'),
    'run-single': (RUN + ['-p', 'executor:=single'], 'bridge ready'),
    'wind1k': (['wind', 'constant', '37.5', '--rate', '1000', '--quiet'], None),
    'wind10': (['wind', 'constant', '30', '--rate', '10'], '[wind] t ='),
    'record': (['record', '-o', '{tmp}/bag'], 'recording to'),
    'replay': (['replay', str(BAG), '--loop', '--rate', '5'], None),
    'monitor': (['monitor', '--no-rerun'], 'monitor ready'),
}
#: the scenarios: the kinds started together on one domain
SCENARIOS = {
    'run-events+wind1k': ['run-events', 'wind1k'],
    'run-single+wind1k': ['run-single', 'wind1k'],
    'run-events+wind10+record': ['run-events', 'wind10', 'record'],
    'run-single+monitor+wind10': ['run-single', 'monitor', 'wind10'],
    'replay+record+monitor': ['replay', 'record', 'monitor'],
}
CONDITIONS = ('together', 'stagger', 'churn', 'join')
UP_S = 40.0  # at most this long for a process to say it is up (a loaded machine)
#: the line of signals.hard_deadline when the deferred DDS teardown did not end in time
DEADLINE_WORDS = ('did not finish its shutdown',)
RACE_SHIM = HERE / 'force_listener_race.c'
LIVE: list = []  # every process started, killed if the run is stopped


def churn_child() -> None:
    """The churning peer: a publisher on a new topic created and destroyed in a loop."""
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import Float64

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('stress_churn', context=ctx)
    i = 0
    try:
        while ctx.ok():  # 5 writers announced, then their removal: 10 discovery events
            pubs = [node.create_publisher(Float64, f'churn/t{(i + k) % 50}', 10)
                    for k in range(5)]
            time.sleep(0.001)
            for pub in pubs:
                node.destroy_publisher(pub)
            i += 5
    except KeyboardInterrupt:
        pass
    os._exit(0)  # a peer, not under test: no teardown of its own to wait for


class Proc:
    def __init__(self, kind: str, env: dict, tmp: Path, tag: str, preload: str = ''):
        args, self.ready = KINDS[kind]
        if preload:
            env = dict(env, LD_PRELOAD=preload)
        self.kind = kind
        self.log = tmp / f'{tag}-{kind}.log'
        argv = [str(BIN / 'bridge-sim')] + [a.format(tmp=tmp / tag) for a in args]
        self.p = subprocess.Popen(argv, env=env, stdout=self.log.open('w'),
                                  stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        LIVE.append(self.p)
        self.t_start = time.monotonic()
        self.sig = self.t_sig = self.t_end = None

    def up(self) -> bool:
        if self.ready is None:
            return time.monotonic() - self.t_start > 4.0
        try:
            return self.ready in self.log.read_text(errors='replace')
        except OSError:
            return False

    def signal(self, sig: int) -> None:
        self.sig, self.t_sig = sig, time.monotonic()
        try:
            self.p.send_signal(sig)
        except ProcessLookupError:
            pass

    def text(self) -> str:
        try:
            return self.log.read_text(errors='replace')
        except OSError:
            return ''


def dump_hang(proc: Proc, out: Path, tag: str) -> Path:
    """CPU over 1 s, gdb's and py-spy's stacks of a process that did not end."""
    pid = proc.p.pid
    c0 = cpu_seconds(pid)
    time.sleep(1.0)
    cpu = cpu_seconds(pid) - c0
    path = out / f'hang-{tag}-{proc.kind}-{pid}.txt'
    parts = [f'{proc.kind} pid {pid}: {cpu * 100:.0f} % of a core over 1 s, '
             f'{time.monotonic() - proc.t_sig:.1f} s after signal {proc.sig}\n',
             '--- its output ---\n', proc.text()[-4000:]]
    for name, cmd in (('gdb', ['gdb', '-p', str(pid), '-batch', '-ex',
                               'thread apply all bt']),
                      ('py-spy', ['py-spy', 'dump', '--native', '--pid', str(pid)])):
        if shutil.which(cmd[0]) is None:
            parts.append(f'--- {name}: not installed ---\n')
            continue
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
            parts.append(f'--- {name} ---\n{r.stdout}\n{r.stderr}\n')
        except subprocess.TimeoutExpired:
            parts.append(f'--- {name}: timed out ---\n')
    path.write_text(''.join(parts))
    return path


def one_round(r: int, scenario: str, condition: str, domain: int, args, out: Path,
              tmp: Path, say) -> list[dict]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PATH=f'{BIN}:{os.environ.get("PATH", "")}')
    tag = f'r{r:03d}'
    (tmp / tag).mkdir()
    rng = random.Random(r)
    peers = []
    if condition == 'churn':
        peers += [subprocess.Popen([sys.executable, __file__, '--churn-child'], env=env,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                  for _ in range(args.churners)]
    procs = [Proc(k, env, tmp, tag, args.preload) for k in SCENARIOS[scenario]]
    t0 = time.monotonic()
    while not all(p.up() or p.p.poll() is not None for p in procs):
        if time.monotonic() - t0 > UP_S:
            break
        time.sleep(0.1)
    time.sleep(rng.uniform(0.5, 2.0))  # some traffic; the 1 kHz wind flooding
    joiner = None
    if condition == 'join':  # started 0.3-2.5 s before the others' signals
        joiner = Proc('wind10', env, tmp, tag + 'j', args.preload)
        joiner.kind = 'wind10-joining'
        time.sleep(rng.uniform(0.3, 2.5))
    if condition == 'stagger':
        order = list(procs)
        rng.shuffle(order)
        for p in order:
            p.signal(rng.choice((signal.SIGINT, signal.SIGTERM)))
            time.sleep(rng.uniform(0.0, 0.015))
    else:
        for i, p in enumerate(procs):
            p.signal(signal.SIGTERM if i == 0 else signal.SIGINT)
    t_sig = time.monotonic()
    rows = []
    pending = list(procs)
    while pending or joiner is not None:
        if joiner is not None and time.monotonic() - t_sig > 1.5:  # a peer leaving later
            joiner.signal(signal.SIGINT)
            procs.append(joiner)
            pending.append(joiner)
            joiner = None
        for p in list(pending):
            if p.p.poll() is not None:
                p.t_end = time.monotonic()
                pending.remove(p)
        if pending and all(time.monotonic() - p.t_sig > args.hang_s for p in pending):
            break
        time.sleep(0.01)
    for p in procs:
        hung = p.t_end is None
        dump = None
        if hung:
            dump = dump_hang(p, out, tag)
            p.p.kill()
            p.p.wait()
        text = p.text()
        rows.append({'round': r, 'scenario': scenario, 'condition': condition,
                     'kind': p.kind, 'signal': signal.Signals(p.sig).name,
                     'rc': None if hung else p.p.returncode, 'hung': hung,
                     'exit_s': None if hung else p.t_end - p.t_sig,
                     'deadline': any(w in text for w in DEADLINE_WORDS),
                     'forced': 'callback(s) in flight' in text
                     and '0 callback(s) in flight' not in text,
                     'traceback': 'Traceback' in text, 'dump': dump,
                     'last': text.strip().splitlines()[-1][:160] if text.strip() else ''})
    for peer in peers:
        peer.send_signal(signal.SIGINT)
        try:
            peer.wait(timeout=5)
        except subprocess.TimeoutExpired:
            peer.kill()
            peer.wait()
    bad = [f'{x["kind"]}:{"HUNG" if x["hung"] else x["rc"]}' for x in rows
           if x['hung'] or x['rc'] != 130 or x['traceback']]
    say(f'round {r:3d} {scenario:27s} {condition:8s} domain {domain}: '
        + ' '.join(f'{x["kind"]}={"HUNG" if x["hung"] else x["rc"]}'
                   f'({"-" if x["exit_s"] is None else format(x["exit_s"], ".2f")}s)'
                   for x in rows)
        + (f'   <-- {" ".join(bad)}' if bad else '')
        + f'   load {os.getloadavg()[0]:.1f}')
    for x in rows:
        if x['dump']:
            say(f'      hang dump: {x["dump"]}')
        elif x['rc'] != 130 or x['traceback']:
            say(f'      {x["kind"]} rc {x["rc"]}, last line: {x["last"]!r}')
    return rows


def tally(rows: list[dict], say) -> None:
    groups = collections.defaultdict(list)
    for x in rows:
        groups[(x['kind'], x['condition'])].append(x)
    say(f'{"kind":16s} {"condition":9s} {"n":>4s} {"130":>4s} {"other":>5s} {"hang":>4s} '
        f'{"tb":>3s} {"ddl":>3s} {"frc":>3s} {"median s":>8s} {"max s":>6s}')
    for (kind, cond), xs in sorted(groups.items()):
        times = [x['exit_s'] for x in xs if x['exit_s'] is not None]
        other = sum(1 for x in xs if not x['hung'] and x['rc'] != 130)
        say(f'{kind:16s} {cond:9s} {len(xs):4d} {sum(x["rc"] == 130 for x in xs):4d} '
            f'{other:5d} {sum(x["hung"] for x in xs):4d} '
            f'{sum(x["traceback"] for x in xs):3d} {sum(x["deadline"] for x in xs):3d} '
            f'{sum(x["forced"] for x in xs):3d} '
            f'{statistics.median(times) if times else float("nan"):8.2f} '
            f'{max(times) if times else float("nan"):6.2f}')
    n, hangs = len(rows), sum(x['hung'] for x in rows)
    say(f'total: {n} processes, {sum(x["rc"] == 130 for x in rows)} exit 130, '
        f'{sum(1 for x in rows if not x["hung"] and x["rc"] != 130)} other exits, '
        f'{hangs} hangs, {sum(x["deadline"] for x in rows)} deadline lines')


def fastdds_version() -> str:
    from importlib import metadata

    try:
        return metadata.version('ros-fastrtps')
    except metadata.PackageNotFoundError:
        return 'unknown'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=40)
    ap.add_argument('--burners', type=int, default=0, help='busy-loop processes (load)')
    ap.add_argument('--scenarios', default='all', help=f'comma list of {", ".join(SCENARIOS)}')
    ap.add_argument('--conditions', default=','.join(CONDITIONS))
    ap.add_argument('--churners', type=int, default=1,
                    help='churning peers in the churn condition')
    ap.add_argument('--hang-s', type=float, default=30.0)
    ap.add_argument('--out', type=Path, default=None, help='hang dumps (default: a temp dir)')
    ap.add_argument('--domains', default=os.environ.get('BRIDGE_SIM_TEST_DOMAINS', '10:25'),
                    help='START:COUNT of the DDS domains to rotate through')
    ap.add_argument('--force-race', action='store_true',
                    help='LD_PRELOAD benchmarks/force_listener_race.c (compiled with cc) into '
                    'the processes under test: the interleaving of the lock-up, forced')
    ap.add_argument('--churn-child', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.churn_child:
        churn_child()
        return 0
    scenarios = list(SCENARIOS) if args.scenarios == 'all' else args.scenarios.split(',')
    conditions = args.conditions.split(',')
    for s in scenarios:
        if s not in SCENARIOS:
            ap.error(f'unknown scenario {s!r} (one of {", ".join(SCENARIOS)})')
    for c in conditions:
        if c not in CONDITIONS:
            ap.error(f'unknown condition {c!r} (one of {", ".join(CONDITIONS)})')
    start, count = (int(v) for v in args.domains.split(':'))
    out = args.out or Path(tempfile.mkdtemp(prefix='stress_shutdown-'))
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix='stress_shutdown-run-'))
    args.preload = ''
    if args.force_race:
        cc = shutil.which('cc') or shutil.which('gcc')
        if cc is None:
            ap.error('--force-race compiles benchmarks/force_listener_race.c: no cc or gcc '
                     'on PATH (install a C compiler)')
        args.preload = str(tmp / 'force_listener_race.so')
        subprocess.run([cc, '-O2', '-shared', '-fPIC', str(RACE_SHIM), '-o', args.preload,
                        '-ldl'], check=True)

    def say(line):
        print(line, flush=True)

    say(f'CPU {cpu_model()} x {os.cpu_count()}; Fast DDS (ros-fastrtps wheel) '
        f'{fastdds_version()}; {args.rounds} rounds; {args.burners} burners; '
        f'{"race forced (LD_PRELOAD); " if args.preload else ""}load '
        + ' / '.join(f'{x:.1f}' for x in os.getloadavg()) + f'; hang dumps in {out}')
    # the children start with SIGINT at its default action (module doc); SIGTERM to this
    # script stops it as Ctrl-C does, the tally so far printed and every process killed
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    burners = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
               for _ in range(args.burners)]
    rows = []
    try:
        cases = [(s, c) for s in scenarios for c in conditions]
        for r in range(args.rounds):
            scenario, condition = cases[r % len(cases)]
            rows += one_round(r, scenario, condition, start + r % count, args, out, tmp, say)
    except KeyboardInterrupt:
        say('stopped: the tally so far')
    finally:
        for p in LIVE:
            if p.poll() is None:
                p.kill()
                p.wait()
        for b in burners:
            b.kill()
            b.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    tally(rows, say)
    return 1 if any(x['hung'] or x['rc'] != 130 for x in rows) else 0


if __name__ == '__main__':
    sys.exit(main())
