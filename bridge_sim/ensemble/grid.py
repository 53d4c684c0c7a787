"""The sweep's plan: winds x initial amplitudes x bridge variants, validated up front.

Ranges are written ``START:STOP:COUNT`` (COUNT evenly spaced values, both ends included;
``VALUE`` alone is one value). Every check happens here, before any member runs: an
empty or inverted range, a parameter name that does not exist, a value outside its
range (through ``BridgeParams``' own validation, which names the field and its unit).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bridge_sim.errors import AnalysisError
from bridge_sim.io.bridge import load_params
from bridge_sim.physics.model.params import BridgeParams, ParameterError

MAX_WIND = 200.0  # [m/s], as the node's max_wind_speed range
MAX_COUNT = 10000  # values in one range
MAX_MEMBERS = 2_000_000


class SweepError(AnalysisError, ValueError):
    """A sweep option is malformed or out of range (the message names it)."""


def parse_range(text: str, name: str, lo: float, hi: float, unit: str) -> np.ndarray:
    """``START:STOP:COUNT`` or ``VALUE`` -> values, each in (lo, hi] [unit]."""
    parts = str(text).strip().split(':')
    what = f'{name} {text!r}'
    try:
        nums = [float(parts[0])] if len(parts) == 1 else None
        if len(parts) == 3:
            nums = [float(parts[0]), float(parts[1]), int(parts[2])]
    except ValueError:
        nums = None
    if nums is None:
        raise SweepError(f'{what}: expected START:STOP:COUNT (e.g. 25:45:41) or one '
                         f'VALUE, in {unit}')
    if len(nums) == 1:
        values = np.array(nums)
    else:
        start, stop, count = nums
        if count < 2:
            raise SweepError(f'{what}: COUNT must be >= 2 (or give one VALUE)')
        if count > MAX_COUNT:
            raise SweepError(f'{what}: COUNT must be <= {MAX_COUNT}')
        if not stop > start:
            raise SweepError(f'{what}: empty or inverted range (STOP must be > START); '
                             'write START:STOP:COUNT with START < STOP')
        values = np.linspace(start, stop, count)
    if not np.all(np.isfinite(values)):
        raise SweepError(f'{what}: values must be finite')
    bad = values[(values <= lo) | (values > hi)]
    if bad.size:
        raise SweepError(f'{what}: {bad[0]:g} {unit} is out of range; every value must be '
                         f'> {lo:g} and <= {hi:g} {unit}')
    return values


def _units(base) -> dict:
    """The parameters --vary may name for ``base``: BridgeParams' SI fields with their
    units, or a DimensionlessParams' groups and scales."""
    return (base or BridgeParams.case_study()).field_units()


def bridge_from_fields(values: dict, label: str = ''):
    """A Variant's parameters back as a bridge: DimensionlessParams when they are the
    groups (a ``Lambda2`` field), else BridgeParams."""
    if 'Lambda2' in values:
        from bridge_sim.physics.model.dimensionless import DimensionlessParams

        return DimensionlessParams(**values, source=label or '<dimensionless>')
    return BridgeParams(**values, source=label)


def parse_vary(text: str, base=None) -> tuple[str, np.ndarray]:
    """``NAME=START:STOP:COUNT`` with NAME a parameter of ``base`` (default: BridgeParams'
    SI fields) -> (name, values)."""
    name, sep, rng = str(text).partition('=')
    name = name.strip()
    units = _units(base)
    if not sep or not name:
        raise SweepError(f'--vary {text!r}: expected NAME=START:STOP:COUNT, e.g. ce_b=40:70:7')
    if name not in units:
        raise SweepError(f'--vary {text!r}: unknown bridge parameter {name!r}; known: '
                         f'{", ".join(sorted(units))}')
    values = parse_range(rng, f'--vary {name}', -math.inf, math.inf, units[name])
    return name, values


@dataclass(frozen=True)
class Variant:
    """One bridge of the sweep: its parameters and how it differs from the base."""

    index: int
    params: dict  # BridgeParams fields (SI), or DimensionlessParams' (groups and scales)
    label: str
    changes: dict = field(default_factory=dict)  # varied name -> value

    def bridge(self):
        return bridge_from_fields(self.params, self.label)


def _fields(p) -> dict:
    d = asdict(p)
    d.pop('source', None)
    return d


def _name(p: BridgeParams) -> str:
    if p == BridgeParams():
        return 'case study (Di Nino & Luongo 2020)'
    return Path(p.source).name if p.source else 'bridge'


def check_product(counts: dict, limit: int = MAX_MEMBERS) -> int:
    """The product of ``counts`` (what -> number of values), refused past ``limit`` by
    arithmetic alone: nothing of the size of the product is built first."""
    total = 1
    for n in counts.values():
        total *= max(int(n), 1)
    if total > limit:
        shape = ' x '.join(f'{n} {w}' for w, n in counts.items())
        raise SweepError(f'{total} members ({shape}) is more than {limit}; use coarser '
                         'ranges or fewer --vary')
    return total


def variants_from_vary(base: BridgeParams, varies: list[tuple[str, np.ndarray]],
                       limit: int = MAX_MEMBERS):
    """Cartesian product of the --vary ranges over ``base``; each bridge validated now.
    Its size is checked against ``limit`` before the product is built."""
    check_product({f'--vary {n}': len(v) for n, v in varies}, limit)
    combos = [{}]
    for name, values in varies:
        if any(name in c for c in combos):
            raise SweepError(f'--vary {name} given twice')
        combos = [dict(c, **{name: float(v)}) for c in combos for v in values]
    out = []
    for k, ch in enumerate(combos):
        try:
            p = base.replace(**ch)
        except ParameterError as exc:
            raise SweepError(f'--vary: {exc}') from None
        label = ', '.join(f'{n}={v:g}' for n, v in ch.items()) or _name(base)
        out.append(Variant(k, _fields(p), label, ch))
    return out


def variants_from_list(path: str) -> list[Variant]:
    """A YAML list of bridge files (paths relative to the list's folder)."""
    from bridge_sim.io import InputError, read_yaml

    p = Path(path)
    try:
        doc = read_yaml(p, what='bridge list', flag='--bridges')
    except InputError as exc:
        raise SweepError(f'--bridges: {exc}') from None
    if isinstance(doc, dict) and set(doc) == {'bridges'}:
        doc = doc['bridges']
    if not isinstance(doc, list) or not doc or not all(isinstance(s, str) for s in doc):
        raise SweepError(f'--bridges {path}: expected a non-empty YAML list of bridge files')
    out = []
    for k, rel in enumerate(doc):
        f = Path(rel) if Path(rel).is_absolute() else p.parent / rel
        try:
            b = load_params(f)
        except ParameterError as exc:
            raise SweepError(f'--bridges {path}: {exc}') from None
        out.append(Variant(k, _fields(b), str(rel), {'bridge_file': str(rel)}))
    return out


@dataclass(frozen=True)
class Plan:
    """Everything that determines the members' results (and so the cache's identity)."""

    winds: tuple  # [m/s]
    amplitudes: tuple  # initial amplitudes [m], in ``mode``
    variants: tuple  # of Variant
    mode: str = 'critical'
    n_intervals: int = 128
    dt: float = 0.01  # dimensionless
    max_time: float | None = None  # dimensionless time limit of every member; None: each
    #                               member's own (settling.time_limit of its MSM rates)
    seed: int = 0  # base of the members' seeds (turbulence: member s gets seed + s)
    turbulence: float = 0.0  # turbulence intensity I_u (0: none, the deterministic sweep)
    seeds: int = 0  # turbulent members per wind and amplitude (each its own seed)
    duration_s: float = 3600.0  # a turbulent member's run [s of bridge time]

    @property
    def turbulent(self) -> bool:
        return self.turbulence > 0

    @property
    def n_seeds(self) -> int:
        return self.seeds if self.turbulent else 1

    @property
    def size(self) -> int:
        return len(self.winds) * len(self.amplitudes) * len(self.variants) * self.n_seeds

    def members(self):
        """(variant, wind, amplitude) index arrays: variant-major, then (turbulent plans)
        seed, then wind, then amplitude; ``seed_index`` gives the seed of each."""
        iv, iw, ia, _ = self._grid()
        return iv, iw, ia

    def seed_index(self) -> np.ndarray:
        """Each member's seed number s (0 .. seeds-1; 0 for a deterministic plan)."""
        return self._grid()[3]

    def turbulence_seeds(self) -> np.ndarray:
        """Each member's turbulence seed: ``seed`` + its seed number."""
        return self.seed + self.seed_index()

    def _grid(self):
        nv, nw, na = len(self.variants), len(self.winds), len(self.amplitudes)
        iv, js, iw, ia = np.meshgrid(np.arange(nv), np.arange(self.n_seeds), np.arange(nw),
                                     np.arange(na), indexing='ij')
        return iv.ravel(), iw.ravel(), ia.ravel(), js.ravel()

    def to_json(self) -> dict:
        d = asdict(self)
        d['variants'] = [asdict(v) for v in self.variants]
        d['winds'] = list(self.winds)
        d['amplitudes'] = list(self.amplitudes)
        return d

    def digest(self, chunk_size: int) -> str:
        """Identity of the results (the chunking too: it names the cached files)."""
        # format 2: the batched kernel's arithmetic regrouped (round-off differs from 1);
        # format 3: the shared settling rule (analysis.settling) judges the members;
        # format 4: the batched kernel computes the single run's arithmetic (issue 28.4)
        doc = dict(self.to_json(), chunk_size=chunk_size, format=4)
        if not self.turbulent:  # the deterministic plans' digests as before the fields
            for k in ('turbulence', 'seeds', 'duration_s'):
                doc.pop(k)
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def member_seeds(seed: int, index) -> np.ndarray:
    """A deterministic 63-bit seed per member index (not per chunk: the same whatever the
    chunking), from numpy's SeedSequence with the index as spawn key."""
    return np.array([int(np.random.SeedSequence(seed, spawn_key=(int(i),)).generate_state(
        1, np.uint64)[0] >> np.uint64(1)) for i in np.atleast_1d(index)], dtype=np.int64)
