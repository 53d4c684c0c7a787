"""The PNG of 'bridge-sim calibrate': the identified damping against the calibrated
model's, and the predicted bifurcation diagram with its bands."""
from __future__ import annotations

import numpy as np

#: winds of the diagram: this many between a fifth of Uc and 1.3 Uc
DIAGRAM_WINDS = 60


def plot(path, cal, fc, *, samples: int = 200, seed: int = 0) -> None:
    """Left: each matched model mode's identified damping ratios (error bars: the std
    the fit used) against the wind, and the calibrated model's -(d0 + d1 u) / omega.
    Right: a+ (stable) and a- (unstable) of the critical mode against the wind with
    their 90 % bands (``samples`` posterior draws over a grid of winds), Uc and the fold
    wind with their bands, and the highest wind recorded."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from bridge_sim.calibration.model import model_modes, short_label

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.6))
    uc = fc.critical_wind.value
    winds = [m.observation.wind_m_per_s for m in cal.matches]
    top = 1.3 * uc if uc else 1.2 * max(winds)
    grid = np.linspace(0.0, top, 60)
    modes = model_modes(cal.params, cal.mode_count)
    for k, label in enumerate(dict.fromkeys(m.mode for m in cal.matches)):
        ms = [m for m in cal.matches if m.mode == label]
        c = f'C{k % 10}'
        ax.errorbar([m.observation.wind_m_per_s for m in ms],
                    [100 * m.observation.damping_ratio for m in ms],
                    [100 * m.observation.damping_std for m in ms], fmt='o', ms=4, color=c,
                    label=f'{short_label(label)} {modes[label].frequency_hz:.3f} Hz')
        ax.plot(grid, 100 * modes[label].damping_ratio(grid), '-', color=c, lw=1.2)
    ax.axhline(0.0, color='k', lw=0.5)
    _vband(ax, fc.critical_wind, 'k', 'Uc')
    ax.set_xlabel('mean wind U [m/s]')
    ax.set_ylabel('damping ratio [%]')
    ax.set_title('identified (points) and calibrated model (lines): one A1 for every mode',
                 fontsize=9)
    ax.legend(fontsize=7)
    if uc:
        lo = max(0.2 * uc, (fc.fold_wind.low or uc) * 0.95)
        diagram = cal.forecast(np.linspace(lo, top, DIAGRAM_WINDS), samples=samples,
                               seed=seed)
        u = np.array([w for w, _ in diagram.amplitudes])
        for bands, name, style in (([b for _, b in diagram.amplitudes], 'a+ (stable)', '-'),
                                   (list(diagram.unstable), 'a- (unstable)', '--')):
            val = np.array([np.nan if b.value is None else b.value for b in bands])
            low = np.array([np.nan if b.low is None else b.low for b in bands])
            high = np.array([np.nan if b.high is None else b.high for b in bands])
            bx.plot(u, val, style, color='C0', label=name)
            bx.fill_between(u, low, high, color='C0', alpha=0.2, lw=0)
        bx.plot([0, uc], [0, 0], '-', color='C0', lw=2)
        bx.plot([uc, top], [0, 0], '--', color='C0', lw=1)
        _vband(bx, fc.critical_wind, 'k', 'Uc')
        if fc.fold_wind.value is not None:
            _vband(bx, fc.fold_wind, 'C3', 'fold')
    bx.axvline(max(winds), color='0.5', lw=0.8, ls=':', label='highest wind recorded')
    bx.set_xlabel('mean wind U [m/s]')
    bx.set_ylabel(f'amplitude of {fc.mode} [m]')
    bx.set_title(f'predicted diagram ({fc.bifurcation}), {100 * fc.confidence:.0f} % '
                 'bands from the posterior', fontsize=9)
    bx.set_xlim(0, top)
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100, format='png')
    plt.close(fig)


def _vband(ax, band, colour, name) -> None:
    if band.value is None:
        return
    ax.axvline(band.value, color=colour, lw=0.8, ls='--', label=f'{name} {band.value:.1f} m/s')
    if band.low is not None:
        ax.axvspan(band.low, band.high, color=colour, alpha=0.08, lw=0)
