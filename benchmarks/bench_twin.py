"""Score the calibrated twin against the truth on the project's own physics (issue 32.3).

    ./run.sh python benchmarks/bench_twin.py [--seeds 10] [--bridges NAME|FILE ...]
        [--quick] [--json OUT] [--cache DIR] [--plot PNG] [--perturb A3=0.2,A5=0.2]
        [--free NAME,...] [--hold S] [--n-intervals N]
    ./run.sh python benchmarks/bench_twin.py --report OUT1.json OUT2.json [--plot PNG]

Per bridge and seed:

1. A true bridge: the design file with its parameters perturbed at random (seeded, each
   factor drawn uniformly and independently): the structural damping eta_b, ce_b, eta_c,
   ce_c by +-40 %, the linear aerodynamic coefficient A1 by +-20 %, the stiffnesses EbIb,
   EcAc by +-8 % (``RANGES``). The perturbation is the benchmark's secret: ``calibrate``
   is given the design file and the records only.
2. Turbulent monitoring of the TRUE bridge with the project's own physics, no ROS: the FD
   model at N = 64 buffeted by the span-wise turbulent field (intensity 0.1,
   ``sim.monitoring.Monitor``, the node's own code), eight virtual accelerometers at k/9 of
   the span (k = 1..8, ADXL355 noise), one continuous stream of the mean winds 0.45, 0.55,
   0.65, 0.75, 0.85 of the true Uc in steps: each step a settle (at least 600 s and three
   decay times of the slowest mode at that wind; the identification leaves it out) and then
   one hour. Sensor rate: the lowest of 5, 10, 20 Hz whose 0.4 fs (identification's top) is
   1.2x the fourth mode. Why N = 64 and omega dt <= 0.14 on the fourth mode, not the demo's
   N = 32 and step: the calibration fits every identified mode's frequency through the
   model's modes, and at N = 32 with the recommended step (1/30 s on the case study) the FD
   model's second and third modes lie 0.9-1.6 % below them (the grid and the trapezoidal
   warp), which a calibration would read as a softer bridge; at N = 64 and 1/60 s: 0.07,
   0.16, 0.40, 0.21 % for the four lowest. Cost (AMD EPYC, load 8 on 2 cores): one
   simulated hour with 8 sensors takes 1.0 s of CPU at N = 32, 1.9 s at 64, 2.9 s at 128
   (1/30 s step). The records are cached (npz, keyed by the true bridge, the plan and the
   seed).
3. Each hour identified as ``bridge-sim identify`` does (``identify_window``, its
   defaults); on the same windows (a) the data-only forecast (``forecast``, a damping line
   per mode) and (b) the calibrated twin from the DESIGN file (``calibration.calibrate``
   and ``Calibration.forecast``, 90 % bands).
4. The truth, from the true bridge: the MSM (``analyze``: Uc, U*, kind) and the FD
   continuation at the simulated N (``continue``: the FD Hopf wind, the FD fold U* and the
   stable cycle a+ at the forecast's winds), once per truth, cached (JSON).
5. Scores: errors (mean, RMS, worst) of Uc (calibrated against data-only), U*, a+ (the
   FD a+, and the MSM a+ to separate the model's own MSM-FD gap); band coverage (truths
   inside the 90 % band, with the exact binomial range of the count a calibrated band
   gives); the false-safety rate (the warning's lowest wind above the true Uc).

A benchmark, not a test: it prints figures; nothing is asserted.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
from common import cpu_model, fmt  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

BRIDGES = {'case_study': REPO / 'bridge_sim' / 'config' / 'case_study.yaml',
           'symmetric_critical': REPO / 'bridge_sim' / 'config' / 'symmetric_critical.yaml',
           'light_footbridge': REPO / 'tests' / 'data' / 'light_footbridge.yaml',
           'supercritical': REPO / 'bridge_sim' / 'config' / 'supercritical.yaml'}
DEFAULT_BRIDGES = ('case_study', 'symmetric_critical', 'light_footbridge')
#: relative half-ranges of the perturbation (uniform, independent per parameter)
RANGES = {'eta_b': 0.40, 'ce_b': 0.40, 'eta_c': 0.40, 'ce_c': 0.40, 'A1': 0.20,
          'EbIb': 0.08, 'EcAc': 0.08}
FRACTIONS = (0.45, 0.55, 0.65, 0.75, 0.85)  # of the true (MSM) Uc
CONFIDENCE = 0.90
GOALS = {'Uc': 3.0, 'U_star': 5.0, 'a_plus': 10.0}  # % (issue 32.3)
CACHE_VERSION = 1  # bump when the simulated records change meaning


# --- 1. true bridges ----------------------------------------------------------------------

def load_design(name_or_path: str):
    """(name, BridgeParams) of a known bridge name (``BRIDGES``) or a bridge file."""
    from bridge_sim.io.bridge import load_params
    from bridge_sim.physics.model.params import BridgeParams

    path = BRIDGES.get(name_or_path, Path(name_or_path))
    name = name_or_path if name_or_path in BRIDGES else Path(name_or_path).stem
    params = load_params(path)
    if not isinstance(params, BridgeParams):
        raise SystemExit(f'{path}: a dimensionless bridge file has no SI parameters to '
                         'perturb; give an SI bridge file (bridge_sim/config/case_study.yaml)')
    return name, params


def perturbation(name: str, seed: int, ranges=None) -> dict:
    """{parameter: factor} of the true bridge ``seed`` of design ``name``: each factor
    1 + U(-r, r), drawn from a generator seeded by (seed, crc32(name)) so every bridge and
    seed has its own draw and the same one on every machine."""
    ranges = RANGES if ranges is None else ranges
    rng = np.random.default_rng([int(seed), zlib.crc32(name.encode())])
    return {k: float(1.0 + rng.uniform(-r, r)) for k, r in ranges.items()}


def true_bridge(design, factors: dict, label: str = 'true bridge'):
    """The design with each named parameter multiplied by its factor."""
    return dataclasses.replace(design, source=label,
                               **{k: getattr(design, k) * f for k, f in factors.items()})


def bridge_yaml(params) -> str:
    """The bridge as a bridge file (SI), every field at full precision."""
    from bridge_sim.physics.model.params import BridgeParams

    lines = [f'# {params.source}', 'bridge:']
    for f in dataclasses.fields(BridgeParams):
        if f.name != 'source':
            lines.append(f'  {f.name}: {float(getattr(params, f.name))!r}')
    return '\n'.join(lines) + '\n'


def params_key(params) -> str:
    return hashlib.sha256(bridge_yaml(params).split('\n', 1)[1].encode()).hexdigest()[:16]


# --- 2. turbulent monitoring of the true bridge -------------------------------------------

@dataclass(frozen=True)
class Plan:
    """How the monitoring is simulated (module docstring, 2)."""

    n_intervals: int = 64
    omega_dt: float = 0.14  # of the fourth mode: the trapezoidal warp <= 0.16 %
    hold_s: float = 3600.0
    fractions: tuple = FRACTIONS
    turbulence: float = 0.1
    settle_min_s: float = 600.0
    settle_decays: float = 3.0
    settle_max_s: float = 3600.0
    sensors: int = 8
    rate_hz: float | None = None  # None: sensor_rate(params)

    def key(self) -> dict:
        return dataclasses.asdict(self)


def stations_m(params, count: int = 8) -> np.ndarray:
    """Sensor positions [m]: k / (count + 1) of the span, k = 1..count."""
    return params.span * np.arange(1, count + 1) / (count + 1)


def sensor_rate(params, choices=(5.0, 10.0, 20.0)) -> float:
    """The lowest rate whose 0.4 fs (identification's default top) is 1.2x the fourth
    mode's frequency (MSM), so four modes at least are in the band."""
    from bridge_sim.physics.model.msm import analyse_modes

    f = sorted(a.frequency_hz for a in analyse_modes(params, 3))[3]
    return next((r for r in choices if 0.4 * r >= 1.2 * f), choices[-1])


def time_step_s(params, U_max: float, plan: Plan) -> float:
    """The largest integrator step [s]: the bridge's recommended one (the galloping
    mode's amplitude), and omega dt <= plan.omega_dt for the fourth mode, whose frequency
    the trapezoidal rule lowers by about (omega dt)^2 / 12 (0.16 % at 0.14): the
    calibration reads every mode's frequency, not only the critical one's."""
    from bridge_sim.physics.fd.accuracy import recommended_time_step_s
    from bridge_sim.physics.model.msm import analyse_modes

    w4 = sorted(a.omega_dim for a in analyse_modes(params, 3))[3]
    return min(recommended_time_step_s(params, U_max), plan.omega_dt / w4)


def settle_s(params, U: float, plan: Plan) -> float:
    """The part of a step left out: plan.settle_decays decay times 1 / (zeta omega) of the
    slowest-decaying of the four lowest modes at the mean wind U (the true MSM), at least
    settle_min_s, at most settle_max_s."""
    from bridge_sim.physics.model.msm import analyse_modes

    u = params.u_from_U(U)
    rates = []
    for a in sorted(analyse_modes(params, 3), key=lambda a: a.frequency_hz)[:4]:
        sigma = -(a.d0 + a.d1 * u) * params.Omega  # decay rate [1/s]
        if sigma > 0:
            rates.append(sigma)
    decay = plan.settle_decays / min(rates) if rates else plan.settle_max_s
    return float(min(max(decay, plan.settle_min_s), plan.settle_max_s))


@dataclass
class Records:
    """The simulated monitoring: acc[w] (samples, sensors) [m/s^2] of the hour at winds[w]
    [m/s], which starts at starts_s[w] on the stream's clock; fs [Hz]; channel names and
    their stations [m]; the integrator's step dt_s [s]; the CPU seconds the simulation
    took (0 when read from the cache)."""

    acc: np.ndarray
    winds: np.ndarray
    starts_s: np.ndarray
    settles_s: np.ndarray
    fs: float
    names: tuple
    stations_m: np.ndarray
    dt_s: float
    cpu_s: float = 0.0
    cached: bool = False


def simulate(params, winds, plan: Plan, seed: int, progress=None) -> Records:
    """One continuous turbulent stream of the true bridge at ``winds`` in steps (module
    docstring, 2): FDSimulation + the node's Monitor (turbulence, sensors, noise)."""
    from bridge_sim.physics.fd.simulation import FDSimulation
    from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

    cpu0 = time.process_time()
    rate = plan.rate_hz or sensor_rate(params)
    per = math.ceil((1.0 / rate) / time_step_s(params, max(winds), plan) - 1e-9)
    dt_s = (1.0 / rate) / per  # divides the sensor period, as the runtime makes it
    st = stations_m(params, plan.sensors)
    sim = FDSimulation(params, plan.n_intervals, dt_s * params.Omega)
    mon = Monitor(params, plan.n_intervals, dt_s, MonitoringConfig(
        turbulence_intensity=plan.turbulence, turbulence_seed=int(seed),
        sensor_rate=rate, sensor_stations=tuple(st), sensor_seed=int(seed) + 7,
        psd_window=60.0))
    chunk = int(round(600.0 / dt_s))
    acc, starts, settles = [], [], []
    t = 0.0
    for w, U in enumerate(winds):
        sim.set_wind(params.u_from_U(U))
        settle = settle_s(params, U, plan)
        n = int(round(settle / dt_s))
        while n > 0:
            k = min(n, chunk)
            mon.advance(sim, k, t0_s=t)
            t += k * dt_s
            n -= k
        starts.append(t)
        settles.append(settle)
        rows = []
        n = int(round(plan.hold_s / dt_s))
        while n > 0:
            k = min(n, chunk)
            rows.append(mon.advance(sim, k, t0_s=t).samples.accel)
            t += k * dt_s
            n -= k
        acc.append(np.concatenate(rows))
        if progress is not None:
            progress(f'simulated {U:.1f} m/s ({w + 1}/{len(winds)}, '
                     f'{time.process_time() - cpu0:.0f} s CPU)')
    m = min(len(a) for a in acc)
    return Records(np.stack([a[:m] for a in acc]), np.asarray(winds, float),
                   np.asarray(starts), np.asarray(settles), float(rate), mon.names,
                   np.asarray(st), dt_s, time.process_time() - cpu0)


def cached_records(cache: Path | None, name: str, params, winds, plan: Plan, seed: int,
                   progress=None) -> Records:
    """``simulate``'s records, from ``cache`` when an earlier run made the same ones."""
    if cache is None:
        return simulate(params, winds, plan, seed, progress)
    key = hashlib.sha256(json.dumps(
        [CACHE_VERSION, params_key(params), plan.key(), [float(u) for u in winds], seed],
        sort_keys=True).encode()).hexdigest()[:16]
    path = cache / f'records-{name}-seed{seed}-{key}.npz'
    if path.exists():
        with np.load(path) as z:
            return Records(z['acc'], z['winds'], z['starts_s'], z['settles_s'],
                           float(z['fs']), tuple(str(s) for s in z['names']),
                           z['stations_m'], float(z['dt_s']), 0.0, True)
    rec = simulate(params, winds, plan, seed, progress)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix('.tmp.npz')
    np.savez(tmp, acc=rec.acc, winds=rec.winds, starts_s=rec.starts_s,
             settles_s=rec.settles_s, fs=rec.fs, names=np.array(rec.names),
             stations_m=rec.stations_m, dt_s=rec.dt_s)
    os.replace(tmp, path)
    return rec


# --- 3. identification and the two forecasts ----------------------------------------------

def identify(rec: Records) -> list:
    """One WindowResult per hour, as ``bridge-sim identify`` identifies a window (its
    defaults: fmin from the window, fmax 0.4 fs)."""
    from bridge_sim.identification import identify_window

    return [identify_window(rec.acc[w], rec.fs, channels=rec.names, fmin_hz=None,
                            fmax_hz=None, start_s=float(rec.starts_s[w]),
                            wind_m_per_s=float(rec.winds[w]))
            for w in range(len(rec.winds))]


def data_only(windows, confidence: float = CONFIDENCE) -> dict:
    """The data-only forecast (a damping line per mode): Uc, its band, the warning's
    lowest wind (``earliest``) and why there is no forecast where there is none."""
    from bridge_sim.identification import forecast

    out = forecast(windows, confidence=confidence)
    fc = out.forecast
    return {'Uc': None if fc is None else _band(fc.critical_wind_m_per_s, fc.low_m_per_s,
                                                 fc.high_m_per_s),
            'earliest': out.earliest_m_per_s, 'reason': out.reason,
            'mode_hz': None if fc is None else fc.mode_frequency_hz}


def _band(value, low, high) -> dict:
    return {'value': _num(value), 'low': _num(low), 'high': _num(high)}


def _num(x):
    return None if x is None or not math.isfinite(float(x)) else float(x)


def calibrated(design, windows, rec: Records, seed: int,
               confidence: float = CONFIDENCE, free=None, priors=None) -> dict:
    """The calibrated twin's forecast from the DESIGN bridge and the windows: the issue's
    JSON (``TwinForecast.to_dict``) plus 'cpu_s'; {'error': ...} where it fails, and
    {'unavailable': ...} where the calibration package is not there."""
    try:
        from bridge_sim.calibration import calibrate, observations_from_windows
    except ImportError as exc:
        return {'unavailable': f'bridge_sim.calibration: {exc}'}
    t0 = time.process_time()
    try:
        obs = observations_from_windows(
            windows, stations_m={c: float(x) for c, x in zip(rec.names, rec.stations_m)})
        kw = {k: v for k, v in (('free', free), ('priors', priors)) if v is not None}
        cal = calibrate(design, obs, **kw)
        doc = cal.forecast(confidence=confidence, seed=seed).to_dict()
    except Exception as exc:  # noqa: BLE001  a benchmark scores failures too
        return {'error': f'{type(exc).__name__}: {exc}'}
    doc['cpu_s'] = time.process_time() - t0
    return doc


# --- 4. the truth -------------------------------------------------------------------------

def msm_truth(params) -> dict:
    """The MSM of the true bridge, as ``analyze`` gives it."""
    from bridge_sim.physics.model.msm import critical_mode

    c = critical_mode(params)
    return {'Uc': float(c.Uc), 'U_star': _num(c.U_star) if c.subcritical else None,
            'kind': c.kind, 'mode': c.mode.label, 'frequency_hz': c.frequency_hz,
            'fold_U': _num(c.fold_U)}


def fd_truth(params, n_intervals: int) -> dict:
    """The FD continuation of the true bridge's critical mode at N = n_intervals (as
    ``bridge-sim continue`` runs it: from the FD Hopf point to 1 % past the next mode's
    Uc): the Hopf wind, the fold (the FD U*) and the branch (U, amplitude [m], stable)."""
    from bridge_sim.physics.continuation.arclength import OrbitContinuation, continue_orbits
    from bridge_sim.physics.fd.accuracy import recommended_time_step
    from bridge_sim.physics.model.msm import analyse_modes, critical_mode

    msm = critical_mode(params)
    ucs = sorted(a.uc for a in analyse_modes(params, 4) if a.uc > msm.uc * (1 + 1e-9))
    u_max = 1.01 * ucs[0] if ucs else 2.0 * msm.uc
    t0 = time.process_time()
    oc = OrbitContinuation(params, n_intervals, msm.mode, msm,
                           dt_target=recommended_time_step(params))
    br = continue_orbits(oc, 0.0, u_max)
    fold = br.fold
    return {'hopf_U': float(params.U_from_u(oc.hopf.u)),
            'fold_U': None if fold is None else float(params.U_from_u(fold.u)),
            'fold_amplitude_m': None if fold is None else float(fold.amplitude * params.span),
            'branch': [[float(params.U_from_u(p.u)), float(p.amplitude * params.span),
                        bool(p.stable)] for p in br.points],
            'status': br.status, 'message': br.message, 'n_intervals': n_intervals,
            'cpu_s': time.process_time() - t0}


def cached_truth(cache: Path | None, params, n_intervals: int) -> dict:
    """``msm_truth`` and ``fd_truth`` of ``params``, the continuation cached."""
    out = {'msm': msm_truth(params)}
    if cache is None:
        out['fd'] = fd_truth(params, n_intervals)
        return out
    path = cache / f'truth-{params_key(params)}-N{n_intervals}.json'
    if path.exists():
        out['fd'] = json.loads(path.read_text())
        out['fd']['cached'] = True
        return out
    out['fd'] = fd_truth(params, n_intervals)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix('.tmp')
    tmp.write_text(json.dumps(out['fd']))
    os.replace(tmp, path)
    return out


def stable_amplitude(branch, U: float) -> float | None:
    """The FD stable cycle's amplitude [m] at U, linear between the branch's stable points
    that bracket U; None where no stable segment covers U (below the fold, past the end)."""
    pts = [(u, a) for u, a, stable in branch if stable]
    for (u0, a0), (u1, a1) in zip(pts, pts[1:]):
        if min(u0, u1) <= U <= max(u0, u1) and u1 != u0:
            return float(a0 + (a1 - a0) * (U - u0) / (u1 - u0))
    return None


def msm_amplitude(params, U: float) -> float | None:
    """The MSM's stable cycle a+ [m] at U (None: none there)."""
    from bridge_sim.physics.model.msm import critical_mode

    a = critical_mode(params).a_plus(params.u_from_U(U))
    return float(a * params.span) if math.isfinite(a) and a > 0 else None


# --- 5. scores ----------------------------------------------------------------------------

def error_pct(estimate, truth) -> float | None:
    if estimate is None or truth is None or truth == 0:
        return None
    return 100.0 * (float(estimate) / float(truth) - 1.0)


def holds(band: dict | None, truth) -> bool | None:
    """The band holds the truth (None: no band or no truth to hold)."""
    if band is None or truth is None or band.get('low') is None or band.get('high') is None:
        return None
    return bool(band['low'] <= truth <= band['high'])


def comparable_truth(name: str, true_params, design, free) -> float:
    """The true value a calibrated parameter is to be compared with: its own, except
    ce_b when ce_c is not free: the model holds only ce_b + ce_c, so the fitted ce_b
    carries ce_c's perturbation too (ce_b + ce_c - the design's ce_c)."""
    v = float(getattr(true_params, name))
    if name == 'ce_b' and 'ce_c' not in free and design is not None:
        v += float(true_params.ce_c) - float(design.ce_c)
    return v


def score_truth(truth: dict, plain: dict, twin: dict, true_params, design=None) -> dict:
    """One truth's scores: per quantity the estimate, the truth, the error [%] and
    whether the band holds it; the data-only and calibrated false safety."""
    uc = truth['msm']['Uc']
    fd = truth['fd']
    out = {'Uc_true': uc, 'Uc_fd_true': fd['hopf_U'], 'U_star_true': truth['msm']['U_star'],
           'U_star_fd_true': fd['fold_U'], 'kind_true': truth['msm']['kind'],
           'mode_true': truth['msm']['mode']}
    p = plain.get('Uc')
    out['plain'] = {'Uc': p, 'Uc_error_pct': error_pct(p and p['value'], uc),
                    'Uc_holds': holds(p, uc), 'earliest': plain.get('earliest'),
                    'false_safety': (plain.get('earliest') is not None
                                     and plain['earliest'] > uc),
                    'reason': plain.get('reason')}
    t = {'available': 'critical_wind_m_per_s' in twin,
         'why': twin.get('error') or twin.get('unavailable')}
    if t['available']:
        c = twin['critical_wind_m_per_s']
        f = twin.get('fold_wind_m_per_s') or {}
        t.update({
            'Uc': c, 'Uc_error_pct': error_pct(c.get('value'), uc), 'Uc_holds': holds(c, uc),
            'false_safety': c.get('low') is not None and c['low'] > uc,
            'U_star': f, 'U_star_error_pct': error_pct(f.get('value'), truth['msm']['U_star']),
            'U_star_holds': holds(f, truth['msm']['U_star']),
            'U_star_fd_error_pct': error_pct(f.get('value'), fd['fold_U']),
            'U_star_fd_holds': holds(f, fd['fold_U']),
            'kind': twin.get('bifurcation'), 'mode': twin.get('mode'),
            'kind_right': _kind_of(twin.get('bifurcation')) == truth['msm']['kind'],
            'cpu_s': twin.get('cpu_s'), 'amplitudes': []})
        j = twin.get('jump_m') or {}
        a_jump = stable_amplitude(fd['branch'], fd['hopf_U'])
        t['jump'] = {**j, 'fd_true': a_jump, 'error_pct': error_pct(j.get('value'), a_jump),
                     'holds': holds(j, a_jump)}
        uc_twin = c.get('value')
        for row in twin.get('amplitude_m') or []:
            U = row.get('wind_m_per_s')
            a_fd = stable_amplitude(fd['branch'], U)
            a_msm = msm_amplitude(true_params, U)
            t['amplitudes'].append({
                'wind_m_per_s': U, 'at': wind_label(U, uc_twin, f.get('value')),
                'value': row.get('value'), 'low': row.get('low'),
                'high': row.get('high'), 'fd_true': a_fd, 'msm_true': a_msm,
                'error_pct': error_pct(row.get('value'), a_fd),
                'holds': holds(row, a_fd),
                'msm_error_pct': error_pct(row.get('value'), a_msm),
                'msm_holds': holds(row, a_msm)})
    if t['available']:
        t['parameters'] = {}
        free = tuple(twin.get('parameters') or {})
        for name, est in (twin.get('parameters') or {}).items():
            true = comparable_truth(name, true_params, design, free)
            z = None if not est.get('std') else (est['value'] - true) / est['std']
            t['parameters'][name] = {'true': true, 'value': est['value'], 'std': est['std'],
                                     'error_pct': error_pct(est['value'], true), 'z': z}
    out['twin'] = t
    return out


def wind_label(U, uc, fold) -> str:
    """Where a forecast wind lies on the twin's own diagram: below its Uc (a subcritical
    twin) as the fraction of the way from its U* to its Uc ('U* + 0.50 (Uc - U*)'), else
    as its fraction of the twin's Uc ('1.05 Uc'), the default winds being U* + 0.25, 0.5,
    0.75 (Uc - U*) and 1, 1.05, 1.1, 1.2 Uc."""
    if uc is None or U is None:
        return '?'
    if fold is not None and U < uc * (1 - 1e-9) and uc > fold:
        return f'U* + {(U - fold) / (uc - fold):.2f} (Uc - U*)'
    return f'{U / uc:.2f} Uc'


def _kind_of(bifurcation):
    """The kind named by the forecast's 'bifurcation' (a string, or a dict with 'kind')."""
    if isinstance(bifurcation, dict):
        return bifurcation.get('kind')
    return bifurcation


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) two-sided interval of a binomial proportion k / n."""
    from scipy.stats import beta

    a = 1 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def summary(errors, holds_, nominal: float = CONFIDENCE, goal: float | None = None) -> dict:
    """Errors [%] (None: no estimate) and band verdicts (None: no band) -> n, mean, RMS,
    worst (largest |error|, signed), within the goal, coverage and whether the nominal
    rate lies inside the count's exact 95 % interval (``clopper_pearson``)."""
    e = np.array([x for x in errors if x is not None], float)
    h = [bool(x) for x in holds_ if x is not None]
    out = {'n': int(e.size), 'missing': sum(x is None for x in errors),
           'mean_pct': float(e.mean()) if e.size else None,
           'rms_pct': float(np.sqrt(np.mean(e * e))) if e.size else None,
           'worst_pct': float(e[np.argmax(np.abs(e))]) if e.size else None,
           'within_goal': None if goal is None or not e.size else int(np.sum(np.abs(e) <= goal)),
           'bands': len(h), 'held': int(sum(h)),
           'coverage': sum(h) / len(h) if h else None}
    if h:
        lo, hi = clopper_pearson(sum(h), len(h))
        out['coverage_range'] = (lo, hi)
        out['nominal_consistent'] = bool(lo <= nominal <= hi)
    return out


def _parameter_summary(twins) -> dict:
    """Per calibrated parameter: its errors against the true bridge [%] (mean, RMS) and
    the RMS of (estimate - truth) / std (1 when the stated stds are right) and how many
    truths lie within 1.645 std (90 % nominal)."""
    out = {}
    for name in sorted({n for t in twins for n in t.get('parameters', {})}):
        rows = [t['parameters'][name] for t in twins if name in t.get('parameters', {})]
        e = np.array([r['error_pct'] for r in rows if r['error_pct'] is not None], float)
        z = np.array([r['z'] for r in rows if r['z'] is not None], float)
        out[name] = {'n': len(rows),
                     'mean_pct': float(e.mean()) if e.size else None,
                     'rms_pct': float(np.sqrt(np.mean(e * e))) if e.size else None,
                     'rms_z': float(np.sqrt(np.mean(z * z))) if z.size else None,
                     'within_90': int(np.sum(np.abs(z) <= 1.645)), 'with_std': int(z.size)}
    return out


def summarise(scores) -> dict:
    """The battery's figures (``summary`` per quantity and forecast)."""
    tw = [s['twin'] for s in scores if s['twin']['available']]
    amps = [a for t in tw for a in t['amplitudes']]
    # past the twin's Uc (where every sample has a cycle) and below it (U*, midway)
    post = [a for a in amps if a['at'].endswith(' Uc') and float(a['at'][:-3]) >= 1.0]
    pre = [a for a in amps if a not in post]
    pl = [s['plain'] for s in scores]
    out = {
        'truths': len(scores), 'twin_forecasts': len(tw),
        'plain_forecasts': sum(p['Uc'] is not None for p in pl),
        'Uc_plain': summary([p['Uc_error_pct'] for p in pl], [p['Uc_holds'] for p in pl],
                            goal=GOALS['Uc']),
        'Uc_twin': summary([t['Uc_error_pct'] for t in tw], [t['Uc_holds'] for t in tw],
                           goal=GOALS['Uc']),
        'U_star_twin': summary([t['U_star_error_pct'] for t in tw],
                               [t['U_star_holds'] for t in tw], goal=GOALS['U_star']),
        'U_star_fd_twin': summary([t['U_star_fd_error_pct'] for t in tw],
                                  [t['U_star_fd_holds'] for t in tw], goal=GOALS['U_star']),
        'a_plus_twin': summary([a['error_pct'] for a in post], [a['holds'] for a in post],
                               goal=GOALS['a_plus']),
        'a_plus_msm_twin': summary([a['msm_error_pct'] for a in post],
                                   [a['msm_holds'] for a in post], goal=GOALS['a_plus']),
        'a_plus_below_twin': summary([a['error_pct'] for a in pre],
                                     [a['holds'] for a in pre], goal=GOALS['a_plus']),
        'jump_twin': summary([t['jump']['error_pct'] for t in tw],
                             [t['jump']['holds'] for t in tw], goal=GOALS['a_plus']),
        'a_plus_by_wind': {k: summary([a['error_pct'] for a in amps if a['at'] == k],
                                      [a['holds'] for a in amps if a['at'] == k],
                                      goal=GOALS['a_plus'])
                           for k in sorted({a['at'] for a in amps})},
        'a_plus_no_truth': sum(a['fd_true'] is None for a in amps),
        'kind_right': sum(bool(t['kind_right']) for t in tw),
        'parameters': _parameter_summary(tw),
        'false_safety_plain': sum(bool(p['false_safety']) for p in pl),
        'warned_plain': sum(p['earliest'] is not None for p in pl),
        'false_safety_twin': sum(bool(t['false_safety']) for t in tw),
    }
    return out


# --- the run ------------------------------------------------------------------------------

def run_one(name: str, design, seed: int, plan: Plan, cache: Path | None,
            progress=print, ranges=None, free=None, priors=None) -> dict:
    """One truth end to end: its perturbation, records, windows, forecasts, truth, scores."""
    factors = perturbation(name, seed, ranges)
    true = true_bridge(design, factors, f'{name} truth seed {seed}')
    msm = msm_truth(true)
    winds = [f * msm['Uc'] for f in plan.fractions]
    t0 = time.process_time()
    rec = cached_records(cache, name, true, winds, plan,
                         seed=zlib.crc32(f'{name}/{seed}'.encode()) % 2**31,
                         progress=lambda s: progress(f'    {name} seed {seed}: {s}'))
    t1 = time.process_time()
    windows = identify(rec)
    t2 = time.process_time()
    truth = cached_truth(cache, true, plan.n_intervals)
    t3 = time.process_time()
    plain = data_only(windows)
    twin = calibrated(design, windows, rec, seed, free=free, priors=priors)
    scores = score_truth(truth, plain, twin, true, design)
    return {'bridge': name, 'seed': seed, 'factors': factors, 'true_bridge': bridge_yaml(true),
            'fs_hz': rec.fs, 'winds_m_per_s': list(map(float, rec.winds)),
            'settles_s': list(map(float, rec.settles_s)), 'records_cached': rec.cached,
            'windows': [w.to_dict() for w in windows], 'truth': truth, 'data_only': plain,
            'twin': twin, 'scores': scores,
            'cpu_s': {'simulate': rec.cpu_s if not rec.cached else 0.0,
                      'simulate_and_read': t1 - t0, 'identify': t2 - t1, 'truth': t3 - t2,
                      'twin': twin.get('cpu_s')}}


def line(r: dict) -> str:
    """One progress line of a truth's result."""
    s = r['scores']
    p, t = s['plain'], s['twin']

    def est(b):
        return '-' if not b or b.get('value') is None else \
            f'{b["value"]:.1f} [{fmt(b.get("low"))}, {fmt(b.get("high"))}]'
    parts = [f'Uc {s["Uc_true"]:.2f} (FD {s["Uc_fd_true"]:.2f})',
             f'data-only {est(p["Uc"])} {fmt(p["Uc_error_pct"], "+.1f")} %'
             + (' FALSE SAFETY' if p['false_safety'] else '')]
    if t['available']:
        parts.append(f'twin {est(t["Uc"])} {fmt(t["Uc_error_pct"], "+.1f")} %; U* '
                     f'{fmt(s["U_star_true"])} twin {est(t["U_star"])}')
        if t['amplitudes']:
            a = t['amplitudes'][0]
            parts.append(f'a+({a["wind_m_per_s"]:.1f}) FD {fmt(a["fd_true"], ".3f")} m, twin '
                         f'{fmt(a["value"], ".3f")} m')
    else:
        parts.append(f'twin: {t["why"]}')
    return '; '.join(parts)


def print_summary(rows) -> None:
    """The report's table: one row per quantity (and the bridges' own rows)."""
    print('| bridges | quantity | forecast | n | mean error | RMS | worst | within goal | '
          'band holds (90 % nominal) |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- | --- |')
    names = {'Uc_plain': ('Uc', 'data-only'), 'Uc_twin': ('Uc', 'calibrated'),
             'U_star_twin': ('U* (MSM)', 'calibrated'),
             'U_star_fd_twin': ('U* (FD fold)', 'calibrated'),
             'a_plus_twin': ('a+ (FD), 1-1.2 Uc', 'calibrated'),
             'a_plus_msm_twin': ('a+ (MSM), 1-1.2 Uc', 'calibrated'),
             'a_plus_below_twin': ('a+ (FD), between U* and Uc', 'calibrated'),
             'jump_twin': ('jump (FD a+ at its Hopf)', 'calibrated')}
    for label, sm in rows:
        for key, (q, how) in names.items():
            x = sm[key]
            if not x['n'] and not x['bands']:
                continue
            goal = GOALS['a_plus' if key.startswith(('a_plus', 'jump')) else
                         'U_star' if key.startswith('U_star') else 'Uc']
            verdict = '' if x.get('nominal_consistent', True) else \
                ', too wide' if x['coverage'] > CONFIDENCE else ', TOO NARROW'
            cov = '-' if x['coverage'] is None else (
                f'{x["held"]} / {x["bands"]} ({100 * x["coverage"]:.0f} %; 95 % range '
                f'{100 * x["coverage_range"][0]:.0f}-{100 * x["coverage_range"][1]:.0f} %'
                f'{verdict})')
            print(f'| {label} | {q} | {how} | {x["n"]} | {fmt(x["mean_pct"], "+.1f")} % | '
                  f'{fmt(x["rms_pct"], ".1f")} % | {fmt(x["worst_pct"], "+.1f")} % | '
                  f'{"-" if x["within_goal"] is None else x["within_goal"]} (<= {goal:g} %)'
                  f' | {cov} |', flush=True)
    print(f'\na+ (FD truth) by forecast wind, {rows[-1][0]}:')
    for k, x in rows[-1][1]['a_plus_by_wind'].items():
        print(f'  {k}: n {x["n"]} (no FD cycle there: {x["missing"]}), mean '
              f'{fmt(x["mean_pct"], "+.1f")} %, RMS {fmt(x["rms_pct"], ".1f")} %, band holds '
              f'{x["held"]} / {x["bands"]}', flush=True)
    print(f'\ncalibrated parameters against the true bridge, {rows[-1][0]}:')
    for k, x in rows[-1][1]['parameters'].items():
        print(f'  {k}: error mean {fmt(x["mean_pct"], "+.1f")} %, RMS {fmt(x["rms_pct"], ".1f")}'
              f' %; RMS (estimate - truth) / std {fmt(x["rms_z"], ".2f")}; within 1.645 std '
              f'{x["within_90"]} / {x["with_std"]}', flush=True)
    for label, sm in rows:
        print(f'{label}: {sm["truths"]} truths; data-only forecasts {sm["plain_forecasts"]},'
              f' false safety {sm["false_safety_plain"]} of {sm["warned_plain"]} warnings; '
              f'calibrated forecasts {sm["twin_forecasts"]}, false safety (band low end '
              f'above Uc) {sm["false_safety_twin"]}, kind right {sm["kind_right"]}; a+ '
              f'winds with no FD stable cycle {sm["a_plus_no_truth"]}', flush=True)


def plot(results, path: Path) -> None:
    """Calibrated against data-only Uc errors: per bridge a column of each, a grey line
    joining the two forecasts of one truth (same records)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r['bridge'] for r in results))
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for i, name in enumerate(names):
        for r in (r for r in results if r['bridge'] == name):
            e0 = r['scores']['plain'].get('Uc_error_pct')
            e1 = r['scores']['twin'].get('Uc_error_pct')
            if e0 is not None and e1 is not None:
                ax.plot([i - 0.2, i + 0.2], [e0, e1], color='0.75', lw=0.7, zorder=1)
            for x, e, colour in ((i - 0.2, e0, 'tab:orange'), (i + 0.2, e1, 'tab:blue')):
                if e is not None:
                    ax.scatter([x], [e], s=18, color=colour, zorder=2)
    ax.scatter([], [], s=18, color='tab:orange', label='data-only (a damping line per mode)')
    ax.scatter([], [], s=18, color='tab:blue', label='calibrated twin (design file + records)')
    ax.axhspan(-GOALS['Uc'], GOALS['Uc'], color='0.92', zorder=0,
               label=f'goal +-{GOALS["Uc"]:g} %')
    ax.axhline(0, color='0.4', lw=0.8)
    ax.set_xticks(range(len(names)), names)
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_ylabel('Uc forecast error against the truth [%]')
    w = results[0]['windows']
    ax.set_title(f'{len(results)} true bridges, {len(w)} winds x '
                 f'{(w[0]["end_s"] - w[0]["start_s"]) / 3600:.2g} h of turbulent monitoring each')
    ax.legend(fontsize=8, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)




def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split('\n')[0],
        epilog='Records and FD continuations are cached under --cache: a rerun only '
               'identifies and calibrates (about 10-30 s of CPU per truth).')
    ap.add_argument('--seeds', type=int, default=10, help='true bridges per design')
    ap.add_argument('--first-seed', type=int, default=0)
    ap.add_argument('--bridges', nargs='+', default=list(DEFAULT_BRIDGES),
                    help=f'design bridges: names ({", ".join(BRIDGES)}) or bridge files')
    ap.add_argument('--hold', type=float, default=3600.0, help='seconds scored per wind')
    ap.add_argument('--n-intervals', type=int, default=64,
                    help='FD intervals of the simulated truth and its continuation')
    ap.add_argument('--omega-dt', type=float, default=Plan.omega_dt,
                    help='largest omega dt of the fourth mode (default %(default)s)')
    ap.add_argument('--quick', action='store_true',
                    help='a smoke run: 1 seed of the case study, 1200 s per wind')
    ap.add_argument('--json', help='write every truth and score to this file')
    ap.add_argument('--cache', default=str(REPO / 'out' / 'bench_twin_cache'),
                    help='cache of simulated records and continuations (default: %(default)s);'
                    " 'none' for none")
    ap.add_argument('--plot', help='write the Uc error plot (PNG) here')
    ap.add_argument('--perturb', metavar='NAME=R,...', default='',
                    help='more parameters to perturb by +-R (a fraction), drawn after the '
                    'default ones (which keep their draws): e.g. A3=0.2,A5=0.2, the '
                    'nonlinear coefficients the pre-critical records cannot inform')
    ap.add_argument('--report', nargs='+', metavar='JSON',
                    help='run nothing: print the figures (and --plot) of the truths in '
                    'these --json files (runs split over processes; a truth in two files '
                    "counts once, the later file's)")
    ap.add_argument('--free', metavar='NAME,...',
                    help="the parameters calibrate frees (default: calibrate's own default)")
    ap.add_argument('--prior', metavar='NAME=REL,...', default='',
                    help="calibrate's prior relative stds to change (as calibrate --prior)")
    a = ap.parse_args(argv)
    priors = {}
    for item in filter(None, a.prior.split(',')):
        key, _, r = item.partition('=')
        try:
            priors[key.strip()] = float(r)
        except ValueError:
            ap.error(f'--prior {item!r}: give NAME=REL, REL a fraction (A1=0.4)')
    priors = priors or None
    free = None if not a.free else tuple(x.strip() for x in a.free.split(',') if x.strip())
    if a.report:
        return report_files(a.report, a.plot)
    from bridge_sim.physics.model.params import BridgeParams

    names = {f.name for f in dataclasses.fields(BridgeParams)} - {'source'}
    ranges = dict(RANGES)
    for item in filter(None, a.perturb.split(',')):
        key, _, r = item.partition('=')
        try:
            ranges[key.strip()] = float(r)
        except ValueError:
            ap.error(f'--perturb {item!r}: give NAME=R, R a fraction (A3=0.2)')
        if not (key.strip() in names and 0 < ranges[key.strip()] < 1):
            ap.error(f'--perturb {item!r}: NAME must be a bridge-file parameter and '
                     '0 < R < 1')
    if a.quick:
        a.seeds, a.bridges, a.hold = 1, ['case_study'], 1200.0
    if a.seeds < 1 or a.hold <= 0:
        ap.error('--seeds must be >= 1 and --hold > 0')
    cache = None if a.cache == 'none' else Path(a.cache)
    designs = [load_design(b) for b in a.bridges]
    if not 0 < a.omega_dt <= 0.5:
        ap.error(f'--omega-dt {a.omega_dt:g}: give 0 < omega dt <= 0.5')
    plan = Plan(n_intervals=a.n_intervals, hold_s=a.hold, omega_dt=a.omega_dt)
    head = os.popen(f'git -C {REPO} rev-parse --short HEAD 2>/dev/null').read().strip()
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs, load '
          f'{" ".join(f"{x:.1f}" for x in os.getloadavg())}; OPENBLAS_NUM_THREADS='
          f'{os.environ["OPENBLAS_NUM_THREADS"]}; commit {head or "unknown"}', flush=True)
    print(f'battery: {", ".join(n for n, _ in designs)}; seeds {a.first_seed}..'
          f'{a.first_seed + a.seeds - 1}; winds {", ".join(f"{f:g}" for f in plan.fractions)}'
          f' of the true Uc, {plan.hold_s:g} s each after a settle; N = {plan.n_intervals}, '
          f'omega dt <= {plan.omega_dt:g} on the fourth mode, '
          f'turbulence {plan.turbulence:g}, {plan.sensors} accelerometers; perturbation '
          + ', '.join(f'{k} +-{100 * r:.0f} %' for k, r in ranges.items())
          + f'; calibrate frees {", ".join(free) if free else "its default"}'
          + (f', priors {priors}' if priors else ''), flush=True)
    results = []
    t0, c0 = time.monotonic(), time.process_time()
    total = len(designs) * a.seeds
    for name, design in designs:
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            r = run_one(name, design, seed, plan, cache, progress=print, ranges=ranges,
                        free=free, priors=priors)
            results.append(r)
            c = r['cpu_s']
            print(f'  [{len(results)}/{total}] {name} seed {seed}: {line(r)}  '
                  f'[sim {c["simulate"]:.0f} s, identify {c["identify"]:.0f} s, truth '
                  f'{c["truth"]:.1f} s, twin {fmt(c["twin"])} s CPU; '
                  f'{time.monotonic() - t0:.0f} s wall]', flush=True)
    print(f'battery done: {time.monotonic() - t0:.0f} s wall, '
          f'{time.process_time() - c0:.0f} s CPU; load now '
          f'{" ".join(f"{x:.1f}" for x in os.getloadavg())}', flush=True)
    rows = report(results, a.plot)
    if a.json:
        Path(a.json).write_text(json.dumps({'commit': head, 'cpu': cpu_model(),
                                            'plan': plan.key(), 'ranges': ranges,
                                            'free': free, 'priors': priors,
                                            'summary': dict(rows), 'results': results},
                                           indent=1, default=_json_default))
        print(f'json: {a.json}')
    return 0


def report(results, plot_path=None) -> list:
    """Print the figures of ``results`` (per bridge, and all) and plot them; the rows."""
    names = list(dict.fromkeys(r['bridge'] for r in results))
    rows = [(n, summarise([r['scores'] for r in results if r['bridge'] == n]))
            for n in names]
    if len(names) > 1:
        rows.append(('all', summarise([r['scores'] for r in results])))
    print_summary(rows)
    if plot_path:
        plot(results, Path(plot_path))
        print(f'plot: {plot_path}')
    return rows


def report_files(paths, plot_path=None) -> int:
    """``--report``: the figures of the truths in earlier --json files."""
    found = {}
    for path in paths:
        try:
            doc = json.loads(Path(path).read_text())
            rs = doc['results']
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SystemExit(f'--report {path}: not a bench_twin --json file ({exc})') from None
        print(f'{path}: {len(rs)} truths (commit {doc.get("commit")}, {doc.get("cpu")}, '
              f'perturbation {doc.get("ranges")})')
        for r in rs:
            found[(r['bridge'], r['seed'])] = rescore(r)
    report(list(found.values()), plot_path)
    return 0


def rescore(r: dict) -> dict:
    """A stored truth scored again by this scorer (from its truth, forecasts and true
    bridge file), so a report never mixes two versions of the scoring."""
    from bridge_sim.io.input import parse_yaml
    from bridge_sim.physics.model.dimensionless import params_from_document

    true = params_from_document(parse_yaml(r['true_bridge'], 'true bridge'))
    design = load_design(r['bridge'])[1] if r['bridge'] in BRIDGES else None
    return dict(r, scores=score_truth(r['truth'], r['data_only'], r['twin'], true, design))


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f'{type(x).__name__} is not JSON')


if __name__ == '__main__':
    sys.exit(main())
