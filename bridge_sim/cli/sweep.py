"""Ensembles of FD runs over a grid: basin of attraction, separatrix, parameter studies.

Every member starts at rest in --mode, scaled to its initial amplitude (metres; for an
antisymmetric mode its largest displacement, for a symmetric one the midspan value),
at its wind, and runs until it settles (bridge_sim.ensemble.members states the
criterion, the one shared with validate; a member's time limit follows its own slowest
growth or decay rate, at least 3000 dimensionless time units, 3.3 h of the case study).
Its outcome is rest, cycle, two-mode, diverged or unsettled; its amplitude is the
first-harmonic amplitude of the critical mode's coordinate over the last period.
Members run in chunks on the batched FD kernel; chunks run on every core (threads), on
a Dask LocalCluster (--scheduler local:N, on 127.0.0.1) or on an existing Dask scheduler
(--scheduler tcp://HOST:PORT). Results are identical, bit for bit, whatever the engine
and the chunk size.

Outputs in --out DIR:
  members.parquet   one row per member: member, variant, wind_m_per_s,
                    initial_amplitude_m, mode, outcome, amplitude_m, settle_time_s,
                    other_modes_fraction, steps, chunk, seed (+ one column per --vary)
  separatrix.csv    per variant and wind: a- bracketed by the grid (a_minus_lo_m,
                    a_minus_hi_m, a_minus_m), a_plus_m from the settled cycles, and
                    the MSM's msm_a_minus_m / msm_a_plus_m (and with --branch the FD
                    branch's continue_a_minus_m / continue_a_plus_m)
  basin_map.png     initial amplitude vs wind coloured by outcome, with the MSM a+ and
                    a- and (--branch) the FD branch of bridge-sim continue
  sweep.json        the plan, its digest and a summary; chunks/ the cached chunks
A rerun with the same options does only the chunks that are missing. Members of chunks
that failed (after retries) are 'missing' in the table, and the exit code is 1.

With --turbulence I: K = --seeds members per mean wind (and --amplitude, if given),
each with its own turbulence seed, run from rest for --duration seconds of buffeting by
a frozen turbulent field (the node's turbulence model, bit for bit); a member gallops
when its amplitude reaches half-way from a- to a+ (bridge_sim.ensemble.turbulent).
members.parquet then has turbulence_intensity, seed, time_to_gallop_s (null if it never
galloped) and max_amplitude_m; fragility.csv the probability of galloping within the
duration per wind with a 95 % Wilson interval, and fragility.png draws it against the
MSM's Uc and U*.

Examples:
  bridge-sim sweep --out basin/                       the case study's basin map
                                                      (41 winds x 32 amplitudes)
  bridge-sim sweep --wind 30:40:11 --amplitude 0.1:3:30 --vary ce_b=40:70:7 --out study/
  bridge-sim sweep --bridges bridges.yaml --out cmp/  a YAML list of bridge files
  bridge-sim sweep --scheduler local:2 --out basin/   on a Dask LocalCluster
  bridge-sim sweep --scheduler tcp://10.0.0.5:8786 --out basin/   on a cluster
  bridge-sim sweep --wind 25:45:8 --turbulence 0.1 --seeds 32 --duration 3600 --out frag/
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from bridge_sim.cli import common as C
from bridge_sim.errors import CliError
from bridge_sim.failures import USER_ERRORS

DEFAULT_WIND = '25:45:41'
DEFAULT_AMPLITUDE = '0.05:3:32'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', metavar='DIR', required=True,
                        help='output and cache directory (created if needed)')
    parser.add_argument('--config', metavar='FILE', default=None,
                        help="bridge YAML file (SI units); default: the paper's case study")
    parser.add_argument('--wind', metavar='START:STOP:COUNT', default=DEFAULT_WIND,
                        help=f'wind speeds [m/s] (default {DEFAULT_WIND})')
    parser.add_argument('--amplitude', metavar='START:STOP:COUNT', default=None,
                        help=f'initial amplitudes [m] in --mode (default {DEFAULT_AMPLITUDE}; '
                        'with --turbulence: from rest, unless given)')
    parser.add_argument('--turbulence', metavar='I', default=None,
                        type=C.real(0, 1, lo_open=True, hint='turbulence intensity sigma_u/U;'
                                    ' typical 0.05-0.2'),
                        help='turbulent ensembles: K seeded members per mean wind, each run for '
                        '--duration, and the probability of galloping (fragility.csv/png)')
    parser.add_argument('--seeds', metavar='K', type=C.integer(1, 100000), default=None,
                        help='with --turbulence: members (seeds) per wind (default 32)')
    parser.add_argument('--duration', metavar='T', default=None,
                        type=C.real(0, 1e7, lo_open=True, unit='s'),
                        help='with --turbulence: bridge time of each member [s] (default 3600)')
    parser.add_argument('--seed', metavar='S', type=C.integer(0, 2**31 - 1), default=0,
                        help='with --turbulence: the first turbulence seed (member s gets S + s;'
                        ' default 0)')
    parser.add_argument('--mode', default='critical',
                        help="starting mode: 'critical' (default), 'antisymmetric N', "
                        "'symmetric N' (or A1, S2, ...)")
    parser.add_argument('--vary', metavar='NAME=START:STOP:COUNT', action='append',
                        default=[], help='vary a bridge parameter (SI, as in the bridge '
                        'file); repeat for a product grid')
    parser.add_argument('--bridges', metavar='LIST.yaml', default=None,
                        help='a YAML list of bridge files, one variant each (instead of '
                        '--vary/--config)')
    parser.add_argument('--n-intervals', metavar='N', type=C.integer(8, 4096),
                        default=128, help='FD subintervals along the span (default 128)')
    parser.add_argument('--dt', metavar='DT', type=C.real(0, 0.1, lo_open=True), default=None,
                        help="FD time step, dimensionless (default: the bridges' recommended "
                        'step, the smallest over the variants: 0.01 for the case study)')
    parser.add_argument('--max-time', metavar='T', type=C.real(0, 1e6, lo_open=True),
                        default=None, help='time limit of every member, dimensionless '
                        "(default: each member's own, 30 of its slowest MSM e-folding "
                        'times and at least 3000)')
    parser.add_argument('--chunk-size', metavar='M', type=C.integer(1, 4096),
                        default=64, help='members per chunk (default 64)')
    parser.add_argument('--jobs', metavar='J', type=C.integer(1, 1024), default=None,
                        help='local threads (default: every core)')
    parser.add_argument('--scheduler', metavar='ADDR', default=None,
                        help="'local:N' (a Dask LocalCluster of N processes on 127.0.0.1) "
                        "or 'tcp://HOST:PORT' (an existing Dask scheduler)")
    parser.add_argument('--branch', metavar='JSON', default=None,
                        help='FD branch of bridge-sim continue --json to draw on the map')
    parser.add_argument('--dashboard', metavar='PORT', type=C.integer(1, 65535),
                        default=None, help='with --scheduler local:N: serve the Dask '
                        'dashboard on 127.0.0.1:PORT (default: no dashboard)')
    parser.add_argument('--overwrite', action='store_true',
                        help='discard a different sweep cached in --out')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')


def build_plan(args):
    """The validated plan (every input check happens here, before any work)."""
    from bridge_sim.ensemble.grid import (
        MAX_MEMBERS,
        MAX_WIND,
        Plan,
        SweepError,
        check_product,
        parse_range,
        parse_vary,
        variants_from_list,
        variants_from_vary,
    )
    from bridge_sim.ensemble.members import resolve_mode
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.msm import critical_mode

    winds = parse_range(args.wind, '--wind', 0.0, MAX_WIND, 'm/s')
    turb = getattr(args, 'turbulence', None)
    if args.bridges and (args.vary or args.config):
        raise SweepError('--bridges replaces --config and --vary: give one or the other')
    if args.bridges:
        variants = variants_from_list(args.bridges)
    else:
        base = load_params(args.config)
        varies = [parse_vary(t, base) for t in args.vary]
        # the plan's size by arithmetic, before any bridge of the product is built
        # (the amplitudes' range is checked against the spans below; here only counted)
        counts = {'winds': len(winds)}
        if turb is None or args.amplitude is not None:
            counts['amplitudes'] = len(parse_range(args.amplitude or DEFAULT_AMPLITUDE,
                                                   '--amplitude', -math.inf, math.inf, 'm'))
        if turb is not None:
            counts['seeds'] = args.seeds if args.seeds is not None else 32
        counts.update((f'--vary {n}', len(v)) for n, v in varies)
        check_product(counts, MAX_MEMBERS)
        variants = variants_from_vary(base, varies)
    spans = [v.params['span'] for v in variants]
    if turb is None:
        for name in ('seeds', 'duration'):
            if getattr(args, name, None) is not None:
                raise SweepError(f'--{name} needs --turbulence I (a turbulent ensemble)')
    if turb is not None and args.amplitude is None:
        amps = [0.0]  # from rest
    else:
        amps = parse_range(args.amplitude or DEFAULT_AMPLITUDE, '--amplitude', 0.0,
                           0.5 * min(spans), 'm')
    extra = {}
    if turb is not None:
        extra = {'seed': args.seed, 'turbulence': float(turb),
                 'seeds': args.seeds if args.seeds is not None else 32,
                 'duration_s': args.duration if args.duration is not None else 3600.0}
    plan = Plan(tuple(float(w) for w in winds), tuple(float(a) for a in amps),
                tuple(variants), args.mode, args.n_intervals, _time_step(args.dt, variants),
                args.max_time, **extra)
    if plan.size > MAX_MEMBERS:
        raise SweepError(f'{plan.size} members is more than {MAX_MEMBERS}; use coarser ranges')
    for v in variants:
        p = v.bridge()
        try:
            resolve_mode(p, args.mode, critical_mode(p), args.n_intervals)
        except USER_ERRORS as exc:
            raise SweepError(f'--mode: {exc}') from None
    return plan


#: what a sweep writes in --out (the cache's chunks/ and sweep.json, the data, the figure)
OUTPUT_FILES = ('sweep.json', 'members.parquet', 'members.csv', 'separatrix.csv',
                'basin_map.png', 'fragility.csv', 'fragility.png')


def _check_outputs(out: Path) -> None:
    """The files a sweep will replace in an existing ``--out``, before any work: each is a
    regular file or absent (a symbolic link, FIFO or directory there is refused now, not
    after the whole sweep), and chunks/ is a real directory."""
    from bridge_sim.io import check_output_dir, check_output_file

    if not out.is_dir():
        return
    for name in OUTPUT_FILES:
        if os.path.lexists(out / name):
            check_output_file(out / name, '--out', force=True)
    if os.path.lexists(out / 'chunks'):
        check_output_dir(out / 'chunks', '--out', create=False)


def main(args) -> int:
    from bridge_sim.ensemble import execute, outputs

    plan = build_plan(args)
    kind = execute.check_scheduler(args.scheduler)
    branch = None
    if args.branch:
        from bridge_sim.io.branch import load_branch

        branch = load_branch(args.branch)
    if args.dashboard is not None and (kind is None or kind[0] != 'local'):
        raise CliError('--dashboard needs --scheduler local:N (a cluster of its own); '
                       "an existing scheduler's dashboard is that scheduler's")
    if args.dashboard is not None:
        import importlib.util

        if importlib.util.find_spec('bokeh') is None:
            raise CliError('--dashboard needs the bokeh package, which is not '
                           'installed: pip install bokeh, or leave --dashboard out')
    from bridge_sim.io import check_output_dir, inputs_checked

    out = check_output_dir(args.out, '--out', create=False)
    _check_outputs(out)
    # the cache is checked before the cluster starts (a different sweep in --out is
    # refused here); it is created once the scheduler is reached
    cache = execute.Cache(out, plan, args.chunk_size, overwrite=args.overwrite)
    inputs_checked('sweep')
    client, cluster = execute.connect(kind, dashboard=args.dashboard)  # unreachable: fails
    t0 = time.monotonic()
    try:
        engine = args.scheduler or f'local threads ({args.jobs or os.cpu_count()})'
        seeds = f' x {plan.seeds} seeds, I = {plan.turbulence:g}, {plan.duration_s:g} s' \
            if plan.turbulent else ''
        print(f'sweep: {plan.size} members ({len(plan.winds)} winds x '
              f'{len(plan.amplitudes)} amplitudes x {len(plan.variants)} bridges{seeds}), '
              f'N = {plan.n_intervals}, dt = {plan.dt:g}, chunks of {args.chunk_size}, '
              f'on {engine}')
        results, failed = execute.run_plan(plan, args.chunk_size, cache, kind, client,
                                           args.jobs, progress=not args.no_progress)
    except BaseException:  # a signal, or an error: the cluster closes with work in flight
        execute.close(client, cluster, stopping=True)
        raise
    execute.close(client, cluster)
    wall = time.monotonic() - t0
    cols = execute.assemble(plan, args.chunk_size, results)
    table = outputs.member_columns(plan, cols)
    path = outputs.write_members(out, table)
    if plan.turbulent:
        from bridge_sim.ensemble import fragility as F

        rows = F.fragility(plan, cols)
        F.write_fragility(out, rows)
        data, figure = 'fragility.csv', 'fragility.png'

        def draw():
            F.plot_fragility(out, plan, rows)
    else:
        rows = outputs.separatrix(plan, cols, branch)
        outputs.write_separatrix(out, rows)
        data, figure = 'separatrix.csv', 'basin_map.png'

        def draw():
            outputs.basin_map(out, plan, cols, branch)
    counts = {name: table['outcome'].count(name) for name in sorted(set(table['outcome']))}
    summary = {'members': plan.size, 'outcomes': counts, 'failed_chunks': failed,
               'wall_s': wall, 'engine': args.scheduler or 'local'}
    # the data and the summary are written before the figure: a plot that fails loses
    # nothing (sweep.json then says so too)
    cache.write_manifest(summary)
    plot_error = _draw(draw)
    drawn = f', {figure}'
    if plot_error is not None:
        drawn = ''
        if (out / figure).is_file():  # an earlier run's figure is not this one's
            (out / figure).unlink()
        cache.write_manifest(dict(summary, plot_error=f'{figure}: {plot_error}'))
    print(f'sweep: {", ".join(f"{k} {v}" for k, v in counts.items())} in {wall:.1f} s; '
          f'wrote {path.name}, {data}{drawn} in {out}')
    if plot_error is not None:
        print(f'bridge-sim sweep: error: {figure} not drawn ({plot_error}); the data are '
              f'written ({path.name}, {data}, sweep.json); rerun the same command to draw '
              'it again from the cached chunks', file=sys.stderr)
    if failed:
        print(f'sweep: {len(failed)} chunk(s) failed after retries; their '
              f"{counts.get('missing', 0)} members are 'missing' (rerun to retry them): "
              + '; '.join(f'chunk {c}: {m}' for c, m in sorted(failed.items())[:3]))
    return 1 if failed or plot_error is not None else 0


def _draw(draw) -> str | None:
    """Run the plot; None if it drew, else its error on one line. Any exception: the
    figure is the last output, after the data, and its failure must lose none of them."""
    try:
        draw()
    except Exception as exc:  # noqa: BLE001 - reported in one line, the data are kept
        text = ' '.join(str(exc).split()) or 'no message'
        return f'{type(exc).__name__}: {text}'
    return None


def _time_step(dt, variants) -> float:
    """--dt, or the recommended step of every variant's bridge, the smallest of them
    (physics/fd/accuracy: omega dt <= 0.088, the cycle's aerodynamic damping on the
    fourth-order branch, error bound 1e-4)."""
    if dt is not None:
        return float(dt)
    from bridge_sim.physics.fd.accuracy import recommended_time_step

    return min(recommended_time_step(v.bridge()) for v in variants)
