"""The PNG of 'bridge-sim identify': damping against wind, fits, bands, forecast, model."""
from __future__ import annotations

import math

import numpy as np


def plot(path, outlook, model=None) -> None:
    """Identified damping ratios (error bars: 1 std) against mean wind per tracked mode,
    each mode's weighted fit, the critical mode's forecast and 90 % band, and, when
    ``model`` [(label, f Hz, zeta0, Uc m/s)] is given, the model's zeta0 (1 - U/Uc)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    fc = outlook.forecast
    umax = max([max(t.winds) for t in outlook.trends if t.winds] or [1.0])
    top = max(umax, fc.high_m_per_s if fc else umax) * 1.1
    for k, t in enumerate(outlook.trends):
        c = f'C{k % 10}'
        ax.errorbar(t.winds, 100 * np.array(t.dampings), yerr=100 * np.array(t.stds),
                    fmt='o', color=c, label=f'{t.frequency_hz:.3f} Hz identified')
        if math.isfinite(t.slope):
            u = np.linspace(0, top, 50)
            ax.plot(u, 100 * (t.intercept + t.slope * u), '-', color=c, lw=1,
                    label=f'{t.frequency_hz:.3f} Hz fit'
                    + (f' (no forecast: {t.reason[:40]}...)' if t.reason else ''))
    if fc is not None:
        ax.axvspan(fc.low_m_per_s, min(fc.high_m_per_s, top), color='red', alpha=0.15,
                   label=f'90 % band {fc.low_m_per_s:.1f}-{fc.high_m_per_s:.1f} m/s')
        ax.axvline(fc.critical_wind_m_per_s, color='red',
                   label=f'forecast Uc {fc.critical_wind_m_per_s:.1f} m/s '
                   f'({fc.mode_frequency_hz:.3f} Hz)')
    for label, f, z0, uc in model or []:
        if math.isfinite(uc):
            u = np.linspace(0, min(uc, top), 50)
            ax.plot(u, 100 * z0 * (1 - u / uc), '--', color='k', lw=1,
                    label=f'model {label} ({f:.3f} Hz): Uc {uc:.1f} m/s')
    ax.axhline(0, color='grey', lw=0.5)
    ax.set_xlim(0, top)
    ax.set_xlabel('mean wind [m/s]')
    ax.set_ylabel('damping ratio [%]')
    ax.set_title('Damping against wind and the galloping forecast'
                 + ('' if fc else f'\n(no forecast: {(outlook.reason or "")[:80]})'),
                 fontsize=10)
    ax.legend(fontsize=7, loc='upper right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)  # the caller's bridge_sim.io.atomic_output temporary
    plt.close(fig)
