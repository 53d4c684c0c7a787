"""Score the galloping early warning on a generated battery (issue 27 item 7).

    ./run.sh python benchmarks/bench_early_warning.py [--seeds 10] [--cases ...]
        [--lengths 3600 10800] [--monitor-lengths 3600] [--quick] [--json OUT]

What generates each case: ``synthetic.stepped_modal_record``, modal oscillators
discretised exactly (matrix exponential, zero-order hold) whose frequency and damping
are set per wind, the state carried across a change of wind. Not the FD model: the
physics is not the point here, the early warning's decisions are, and the truth must be
known exactly (the zero crossing of each mode's damping law). Eight accelerometers,
four stations along the span on both edges of the deck (vertical modes move both edges
alike, torsional ones oppositely), 5 Hz, sensor noise 2 % of each channel's RMS, modal
forces growing as U^2 (the response grows as the damping falls). Winds 0.45, 0.6, 0.72
and 0.85 of the true Uc (40 m/s); at 0.85 Uc the critical damping is 0.15-0.3 %.

Cases (critical mode; beside it; the critical mode's damping law, u = U / Uc):
- separated: 0.35 Hz vertical; 0.62 Hz (to zero at 1.6 Uc) and 1.10 Hz; 0.012 (1 - u).
- close_pair: 0.30 Hz vertical; a torsional mode 1-3 % above or below (drawn), MAC
  0-0.5 (drawn), to zero at 1.3 Uc, and 0.62 Hz; 0.010 (1 - u).
- near_fmin: 0.108 Hz (1.08 x the default fmin); 0.135 Hz (to zero at 1.5 Uc) and
  0.35 Hz; 0.012 (1 - u).
- quadratic_steep: as separated, the critical law 0.010 (1 - u^2): a line errs late.
- quadratic_flat: as separated, 0.020 (1 - u)(1 - u / 2): a line errs early.
- coloured: as separated, the forces low-passed at 0.05 Hz and half their variance
  common to all modes (one wind loads them all).

Per case and seed (the pair's spacing, side and MAC drawn per seed):
- record lengths (--lengths, default 1 h and 3 h per wind): one stationary record per
  wind (after a spin-up of four decay times), identified whole
  (``identify_window`` with its defaults), the four windows forecast (``forecast``);
- the live monitor (--monitor-lengths, default 1 h per wind): one continuous stream of
  the four winds in steps, fed to ``live.SlidingWindows`` (window 1800 s every 600 s,
  the monitor's defaults) in 600 s chunks with the wind as readings; every window's
  outlook is a forecast the monitor would publish.

Scores, whatever forecast layer is on the branch (``score_outlook`` reads
``Outlook.earliest_m_per_s``, the wind the monitor's WARN is on, ``Outlook.forecast``,
and ``Outlook.governing`` where the forecast has it, else the forecast's mode):
- false safety: the warning's lowest wind (the band's low end, or a caution's) above the
  true Uc, as a fraction of the outlooks that give one (target <= 5 %);
- critical named: the governing (or forecast) mode is the critical one (nearer its
  frequency than any other true mode's), of the outlooks that give a warning (target
  >= 90 % at 3 h);
- forecast error: Outlook.forecast's critical wind against Uc (mean, std, worst, within
  5 %), and band coverage: its band holds Uc.
A benchmark, not a test: it prints figures; nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
from common import cpu_model, fmt  # noqa: E402

from bridge_sim.identification import forecast, identify_window  # noqa: E402
from bridge_sim.identification.errors import IdentificationError  # noqa: E402
from bridge_sim.identification.live import SlidingWindows  # noqa: E402
from bridge_sim.identification.synthetic import stepped_modal_record  # noqa: E402

UC = 40.0  # m/s, the true critical wind of every case
FRACTIONS = (0.45, 0.6, 0.72, 0.85)
FS = 5.0
STATIONS = np.array([0.2, 0.4, 0.6, 0.8])
WINDOW_S, HOP_S = 1800.0, 600.0  # the live monitor's defaults


@dataclass(frozen=True)
class Case:
    """One generated truth: modes(U) -> (f [Hz], zeta, force std), shapes (8, m), the
    index of the critical mode, and what was drawn for this seed."""

    name: str
    modes: object
    shapes: np.ndarray
    critical: int
    frequencies: tuple  # at Uc (the named mode is matched against these)
    drawn: str = ''
    colour_hz: float | None = None
    common: float = 0.0

    def decay_s(self) -> float:
        """The longest decay time 1 / (zeta omega) over the winds scored [s]."""
        out = 0.0
        for fr in FRACTIONS:
            f, z, _ = self.modes(fr * UC)
            out = max(out, float(np.max(1 / (np.asarray(z) * 2 * np.pi * np.asarray(f)))))
        return out


def _vertical(n):
    s = np.sin(n * np.pi * STATIONS)
    return np.concatenate([s, s])


def _torsional(c):
    s = np.sin(np.pi * STATIONS)
    return np.concatenate([s, c * s])


def mac_real(a, b) -> float:
    return float(np.dot(a, b) ** 2 / (np.dot(a, a) * np.dot(b, b)))


def _law(f, zetas, load=None):
    """modes(U) of fixed frequencies and damping laws zetas[r](u = U / Uc)."""
    f = np.asarray(f, float)
    ref = np.sqrt(0.01 / (2 * np.pi * f))

    def modes(U):
        u = U / UC
        return f, np.array([z(u) for z in zetas]), ref * max(u, 0.05) ** 2
    return modes


SEPARATED = ([0.35, 0.62, 1.10],
             [lambda u: 0.012 * (1 - u), lambda u: 0.011 * (1 - u / 1.6),
              lambda u: 0.013])


def make_case(name: str, seed: int) -> Case:
    """The case ``name`` (see the module's table) as drawn for ``seed``."""
    rng = np.random.default_rng(10_000 + seed)
    v1, v2, v3 = _vertical(1), _vertical(2), _vertical(3)
    if name in ('separated', 'coloured'):
        f, z = SEPARATED
        extra = dict(colour_hz=0.05, common=0.5) if name == 'coloured' else {}
        return Case(name, _law(f, z), np.column_stack([v1, v2, v3]), 0, tuple(f), **extra)
    if name == 'close_pair':
        gap = rng.uniform(0.01, 0.03) * rng.choice([-1.0, 1.0])
        c = rng.uniform(-1.0, 0.0)
        t = _torsional(c)
        f = [0.30, 0.30 * (1 + gap), 0.62]
        z = [lambda u: 0.010 * (1 - u), lambda u: 0.006 * (1 - u / 1.3),
             lambda u: 0.011]
        return Case(name, _law(f, z), np.column_stack([v1, t, v2]), 0, tuple(f),
                    drawn=f'torsional {100 * gap:+.1f} %, MAC {mac_real(v1, t):.2f}')
    if name == 'near_fmin':
        f = [0.108, 0.135, 0.35]
        z = [lambda u: 0.012 * (1 - u), lambda u: 0.010 * (1 - u / 1.5),
             lambda u: 0.010]
        return Case(name, _law(f, z), np.column_stack([v1, _torsional(-1.0), v2]), 0,
                    tuple(f))
    if name in ('quadratic_steep', 'quadratic_flat'):
        f, z = SEPARATED
        crit = ((lambda u: 0.010 * (1 - u * u)) if name == 'quadratic_steep'
                else (lambda u: 0.020 * (1 - u) * (1 - 0.5 * u)))
        return Case(name, _law(f, [crit] + z[1:]), np.column_stack([v1, v2, v3]), 0,
                    tuple(f))
    raise ValueError(f'unknown case {name!r}: choose from {", ".join(CASES)}')


CASES = ('separated', 'close_pair', 'near_fmin', 'quadratic_steep', 'quadratic_flat',
         'coloured')


def _record(case: Case, segments, seed: int, spin_up: bool = True):
    return stepped_modal_record(case.modes, segments, case.shapes, FS, seed=seed,
                                spin_up_s=min(4 * case.decay_s(), 4 * 3600.0)
                                if spin_up else 0.0,
                                colour_hz=case.colour_hz, common=case.common)


# --- scoring -----------------------------------------------------------------------------

def named_frequency(outlook) -> float | None:
    """The mode the warning names: Outlook.governing's (a forecast layer that chooses by
    risk), else Outlook.forecast's, else None."""
    gov = getattr(outlook, 'governing', None)
    if gov is not None:
        return float(gov.frequency_hz)
    if outlook.forecast is not None:
        return float(outlook.forecast.mode_frequency_hz)
    return None


def is_critical(freq: float | None, frequencies, critical: int) -> bool:
    """``freq`` is nearer the critical mode's frequency than any other true mode's."""
    if freq is None:
        return False
    d = np.abs(np.log(freq / np.asarray(frequencies, float)))
    return int(np.argmin(d)) == critical


def score_outlook(outlook, uc: float, frequencies, critical: int) -> dict:
    """One outlook against the truth: earliest (the warning's lowest wind, None: no
    warning bound), false_safety (earliest > uc), named_critical, and the forecast's
    estimate, band and error [%] (None without a forecast)."""
    earliest = outlook.earliest_m_per_s
    earliest = None if earliest is None else float(earliest)
    fc = outlook.forecast
    out = {'earliest': earliest, 'false_safety': earliest is not None and earliest > uc,
           'named_critical': is_critical(named_frequency(outlook), frequencies, critical),
           'estimate': None, 'low': None, 'high': None, 'error_pct': None,
           'band_holds': None}
    if fc is not None:
        out.update(estimate=float(fc.critical_wind_m_per_s), low=float(fc.low_m_per_s),
                   high=float(fc.high_m_per_s),
                   error_pct=float(100 * (fc.critical_wind_m_per_s / uc - 1)),
                   band_holds=bool(fc.low_m_per_s <= uc <= fc.high_m_per_s))
    return out


def summarise(scores) -> dict:
    """Counts and rates over a list of ``score_outlook`` dicts."""
    n = len(scores)
    warned = [s for s in scores if s['earliest'] is not None]
    fcs = [s for s in scores if s['estimate'] is not None]
    err = np.array([s['error_pct'] for s in fcs], float)
    return {'outlooks': n, 'with_warning': len(warned),
            'false_safety': sum(s['false_safety'] for s in warned),
            'false_safety_rate': (sum(s['false_safety'] for s in warned) / len(warned)
                                  if warned else math.nan),
            'named_critical': sum(s['named_critical'] for s in warned),
            'named_critical_rate': (sum(s['named_critical'] for s in warned) / len(warned)
                                    if warned else math.nan),
            'forecasts': len(fcs),
            'error_mean_pct': float(err.mean()) if err.size else math.nan,
            'error_std_pct': float(err.std()) if err.size else math.nan,
            'error_worst_pct': float(err[np.argmax(np.abs(err))]) if err.size else math.nan,
            'within_5pct': int(np.sum(np.abs(err) <= 5)),
            'band_holds': sum(bool(s['band_holds']) for s in fcs)}


# --- the runs ----------------------------------------------------------------------------

def _seed(case: Case, seed: int, part: int) -> int:
    """The generator's seed of one record: its own for every case, seed and part (cases
    sharing a frequency must not share their noise, or their errors are one sample)."""
    return 1_000_000 * (CASES.index(case.name) + 1) + 1000 * seed + part


def per_wind_records(case: Case, length_s: float, seed: int):
    """Forecast from one stationary record of length_s per wind: (outlook, windows)."""
    windows = []
    for k, fr in enumerate(FRACTIONS):
        U = fr * UC
        acc = _record(case, [(U, length_s)], seed=_seed(case, seed, k))
        windows.append(identify_window(acc, FS, start_s=k * length_s, wind_m_per_s=U))
    return forecast(windows), windows


def monitor_stream(case: Case, step_s: float, seed: int, chunk_s: float = 600.0):
    """The live monitor's outlooks on one stream of the winds in steps of step_s."""
    segs = [(fr * UC, step_s) for fr in FRACTIONS]
    # one sample past the last step: a window is due once a sample at or past its end
    # has come, so the window ending with the last step is identified too
    acc = _record(case, segs[:-1] + [(segs[-1][0], step_s + 1 / FS)],
                  seed=_seed(case, seed, 500))
    live = SlidingWindows(window_s=WINDOW_S, hop_s=HOP_S)
    t = np.arange(acc.shape[0]) / FS
    names = [f'a{j}' for j in range(acc.shape[1])]
    step = int(round(chunk_s * FS))
    starts = np.cumsum([0.0] + [d for _, d in segs[:-1]])
    outlooks = []
    for a in range(0, acc.shape[0], step):
        for s0, (U, _) in zip(starts, segs):
            if a / FS <= s0 < (a + step) / FS:
                live.add_wind(s0, U)
        for j, name in enumerate(names):
            live.add(name, t[a:a + step], acc[a:a + step, j])
        while (win := live.next_window()) is not None:
            try:
                res = win.identify()
            except IdentificationError as exc:  # as the monitor does: skipped, noted
                outlooks.append(live.accept(None, str(exc)))
            else:
                outlooks.append(live.accept(res))
    return outlooks


def damping_errors(case: Case, windows, length_s: float) -> list:
    """The critical mode's identified damping against the truth in each per-wind window:
    [{'fraction', 'zeta', 'error' (relative, None: not identified), 'floor'}], floor the
    relative Cramer-Rao scatter sqrt(1 / (zeta omega T)) of one mode under white noise."""
    out = []
    for fr, w in zip(FRACTIONS, windows):
        f, z, _ = case.modes(fr * UC)
        fc, zc = float(f[case.critical]), float(z[case.critical])
        ms = [m for m in w.modes if is_critical(m.frequency_hz, case.frequencies,
                                                case.critical)]
        m = min(ms, key=lambda m: abs(m.frequency_hz - fc), default=None)
        out.append({'fraction': fr, 'zeta': zc,
                    'error': None if m is None else float(m.damping_ratio / zc - 1),
                    'floor': math.sqrt(1 / (zc * 2 * math.pi * fc * length_s))})
    return out


def damping_table(results) -> None:
    """Per case, record length and wind: the critical mode's mean damping error (and
    its standard error), its scatter against the floor, the windows that missed it."""
    print('| case | per wind | wind / Uc | true damping | identified | mean error | '
          'scatter | scatter / floor |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    keys = sorted({k for r in results.values() for k in r if k.startswith('damping')},
                  key=lambda k: float(k.split()[1]))
    for k in keys:
        for name, r in results.items():
            for fr in FRACTIONS:
                rows = [d for d in r.get(k, []) if d['fraction'] == fr]
                if not rows:
                    continue
                e = np.array([d['error'] for d in rows if d['error'] is not None])
                n = e.size
                se = e.std(ddof=1) / math.sqrt(n) if n > 1 else math.nan
                sd = e.std(ddof=1) if n > 1 else math.nan
                print(f'| {name} | {k.split()[1]} s | {fr:g} | {100 * rows[0]["zeta"]:.2f} '
                      f'% | {n} / {len(rows)} | {fmt(100 * e.mean() if n else math.nan, "+.1f")}'
                      f' +- {fmt(100 * se, ".1f")} % | {fmt(100 * sd, ".1f", " %")} | '
                      f'{fmt(sd / rows[0]["floor"], ".2f")} |', flush=True)


def run_battery(cases, seeds: int, lengths, monitor_lengths, progress=print) -> dict:
    """{case: {'<L> s': [score...], 'monitor <L> s': [...], 'final monitor <L> s': [...]}},
    printing progress (one line per case and seed)."""
    out = {}
    t0 = time.monotonic()
    cpu0 = time.process_time()
    for name in cases:
        res = out.setdefault(name, {})
        for seed in range(seeds):
            case = make_case(name, seed)
            line = []
            for L in lengths:
                outlook, windows = per_wind_records(case, L, seed)
                s = score_outlook(outlook, UC, case.frequencies, case.critical)
                res.setdefault(f'{L:.0f} s', []).append(s)
                res.setdefault(f'damping {L:.0f} s', []).extend(
                    damping_errors(case, windows, L))
                line.append(_short(L, s))
            for L in monitor_lengths:
                outs = monitor_stream(case, L, seed)
                sc = [score_outlook(o, UC, case.frequencies, case.critical) for o in outs]
                res.setdefault(f'monitor {L:.0f} s', []).extend(sc)
                if sc:
                    res.setdefault(f'final monitor {L:.0f} s', []).append(sc[-1])
                    line.append('monitor ' + _short(L, sc[-1]) +
                                f' ({sum(x["false_safety"] for x in sc)} of {len(sc)} '
                                'outlooks falsely safe)')
            progress(f'  {name} seed {seed + 1}/{seeds}'
                     f'{" (" + case.drawn + ")" if case.drawn else ""}: ' + '; '.join(line) +
                     f'  [{time.monotonic() - t0:.0f} s wall, '
                     f'{time.process_time() - cpu0:.0f} s CPU]')
    return out


def _short(L, s) -> str:
    e = s['earliest']
    est = 'none' if s['estimate'] is None else f'{s["estimate"]:.1f}'
    return (f'{L / 3600:g} h: {est} m/s, warn from '
            f'{"-" if e is None else f"{e:.1f}"}{" FALSE SAFETY" if s["false_safety"] else ""}'
            f'{"" if s["named_critical"] else " (other mode)"}')


def table(results) -> list:
    """Rows of the report: (case, runs, summary) [results: (case, {runs: scores})]."""
    results = dict(results)
    rows = []
    keys = sorted({k for r in results.values() for k in r}, key=_key_order)
    for k in keys:
        for name, r in results.items():
            if k in r:
                rows.append((name, k, summarise(r[k])))
        allk = [s for r in results.values() for s in r.get(k, [])]
        rows.append(('all', k, summarise(allk)))
    return rows


def _key_order(k: str):
    kind = 0 if k[0].isdigit() else 1 if k.startswith('monitor') else 2
    return kind, float(k.split()[-2])


def print_table(rows) -> None:
    print('| case | runs | outlooks | with a warning | false safety | critical named | '
          'forecasts | mean error | std | worst | within 5 % | band holds Uc |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    for name, k, s in rows:
        print(f'| {name} | {k} | {s["outlooks"]} | {s["with_warning"]} | '
              f'{s["false_safety"]} ({fmt(100 * s["false_safety_rate"], ".0f", " %")}) | '
              f'{s["named_critical"]} ({fmt(100 * s["named_critical_rate"], ".0f", " %")})'
              f' | {s["forecasts"]} | {fmt(s["error_mean_pct"], "+.1f", " %")} | '
              f'{fmt(s["error_std_pct"], ".1f")} | {fmt(s["error_worst_pct"], "+.1f")} | '
              f'{s["within_5pct"]} | {s["band_holds"]} |', flush=True)




def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--cases', nargs='+', default=list(CASES), choices=CASES)
    ap.add_argument('--lengths', type=float, nargs='*', default=[3600.0, 10800.0],
                    help='record length per wind [s] of the per-wind forecasts')
    ap.add_argument('--monitor-lengths', type=float, nargs='*', default=[3600.0],
                    help="step length per wind [s] of the live monitor's stream")
    ap.add_argument('--quick', action='store_true',
                    help='a smoke run: 2 seeds of separated and close_pair, 1 h only')
    ap.add_argument('--json', help='write every score to this file')
    a = ap.parse_args(argv)
    if a.quick:
        a.seeds, a.cases, a.lengths, a.monitor_lengths = 2, ['separated', 'close_pair'], \
            [3600.0], [3600.0]
    head = os.popen('git rev-parse --short HEAD 2>/dev/null').read().strip() or 'unknown'
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs, load '
          f'{os.getloadavg()[0]:.1f}; OPENBLAS_NUM_THREADS='
          f'{os.environ["OPENBLAS_NUM_THREADS"]}; commit {head}', flush=True)
    print(f'battery: {", ".join(a.cases)}; {a.seeds} seeds; per-wind records '
          f'{", ".join(f"{L:.0f} s" for L in a.lengths) or "none"}; monitor steps '
          f'{", ".join(f"{L:.0f} s" for L in a.monitor_lengths) or "none"} (window '
          f'{WINDOW_S:.0f} s every {HOP_S:.0f} s); true Uc {UC:g} m/s, winds '
          f'{", ".join(f"{f:g}" for f in FRACTIONS)} Uc', flush=True)
    t0, c0 = time.monotonic(), time.process_time()
    res = run_battery(a.cases, a.seeds, a.lengths, a.monitor_lengths,
                      progress=lambda s: print(s, flush=True))
    print(f'battery done: {time.monotonic() - t0:.0f} s wall, '
          f'{time.process_time() - c0:.0f} s CPU', flush=True)
    print_table(table([(n, {k: v for k, v in r.items() if not k.startswith('damping')})
                       for n, r in res.items()]))
    damping_table(res)
    if a.json:
        with open(a.json, 'w') as fh:
            json.dump({'commit': head, 'results': res}, fh, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
