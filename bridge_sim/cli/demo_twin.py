"""The early-warning demo's calibrated twin (issue 32.4): the bridge the demo simulates
(its *truth*) is the case study with its structural damping and its linear aerodynamic
coefficient A1 off by seeded factors; the monitor gets the case study's own file (the
*design*) as ``config_file`` and recalibrates it after each window, so the view and the
report show a twin converging from the design toward a truth it was never told.

Factors: eta_b, ce_b, eta_c each x U(1 - DAMPING, 1 + DAMPING), A1 x U(1 - AERO, 1 + AERO),
drawn from ``numpy.random.default_rng([32, seed])`` (seed: the demo's --turbulence-seed),
within the issue's plausible range of a design's error (damping +-40 %, A1 +-20 %).
"""
from __future__ import annotations

from pathlib import Path

DAMPING = 0.3
AERO = 0.15
DAMPING_NAMES = ('eta_b', 'ce_b', 'eta_c')


def perturbed(design, seed: int):
    """(truth BridgeParams, {name: factor}) of ``design`` for ``seed``."""
    import numpy as np

    rng = np.random.default_rng([32, int(seed)])
    factors = {n: float(rng.uniform(1 - DAMPING, 1 + DAMPING)) for n in DAMPING_NAMES}
    factors['A1'] = float(rng.uniform(1 - AERO, 1 + AERO))
    return design.replace(**{n: getattr(design, n) * f for n, f in factors.items()}), factors


def write_files(bag: Path, design, truth, factors: dict, seed: int) -> tuple[Path, Path]:
    """The design and truth bridge files beside the bag (``<bag>-design.yaml``,
    ``<bag>-truth.yaml``), each with a header saying what it is."""
    from bridge_sim.io.bridge import write_bridge

    said = ', '.join(f'{n} x {f:.3f}' for n, f in factors.items())
    d = bag.with_name(bag.name + '-design.yaml')
    t = bag.with_name(bag.name + '-truth.yaml')
    write_bridge(design, d, ['the early-warning demo: the design file the monitor '
                             'calibrates (the case study)'])
    write_bridge(truth, t, ['the early-warning demo: the simulated truth, the design with '
                            f'{said} (seed {seed}); the monitor is never told'])
    return d, t


class TwinRows:
    """The monitor's ``on_twin``: one row per recalibration, a line printed, the view."""

    def __init__(self, uc_truth: float, view=None):
        self.uc, self.view = uc_truth, view
        self.rows: list = []

    def __call__(self, doc: dict) -> None:
        self.rows.append(doc)
        print(f'    {self.line(doc)}', flush=True)
        if self.view is not None:
            self.view.update_twin(doc)

    def line(self, doc: dict) -> str:
        fc = doc.get('forecast')
        if fc is None:
            return f"twin: none yet ({doc.get('reason')})"
        c = fc['critical_wind_m_per_s']
        band = '' if c['low'] is None else f" [{c['low']:.1f}, {c['high']:.1f}]"
        return (f"twin ({doc['calibrated_windows']} window(s)): Uc {c['value']:.1f} m/s"
                f"{band}, {100 * (c['value'] / self.uc - 1):+.1f} % of the truth's, "
                f"{fc['bifurcation']}" + (f"; now: {doc['reason']}" if doc.get('reason')
                                          else ''))
