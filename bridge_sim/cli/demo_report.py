"""The demo's bookkeeping and report: the scalar history, the jumps, the files (one
bag/.rrd naming for the hysteresis and the early-warning demos), the printed result."""
from __future__ import annotations

import sys
from datetime import datetime
from pathlib import Path

from bridge_sim.cli import common as C

#: wall seconds without progress that end a demo: a guard against a stuck run, not a
#: pace (a loaded machine runs the bridge slower, on bridge time: the same figures)
STALL_S = 120.0


def run_over(stop, rt) -> bool:
    """True once ``stop`` has a signal; CliError if the integration diverged: the checks
    every demo loop starts with (with a ``Watchdog`` on its progress)."""
    from bridge_sim.errors import CliError

    if stop.stopped:
        return True
    if rt.diverged:
        raise CliError(f'the integration diverged: {rt.error}')
    return False


class Watchdog:
    """A demo's guard on progress, not on the wall clock: ``check(progress, what)`` with
    any value that changes while the run advances (bridge time capped at the profile's
    end, windows in, ...) raises CliError once it has not changed for ``stall_s`` wall
    seconds, naming ``what()`` (where the run stands). A deadline on the whole run's wall
    time failed the turbulent demo on a loaded machine that was only slower."""

    def __init__(self, stall_s: float = STALL_S, clock=None):
        import time

        self.stall_s = float(stall_s)
        self._clock = clock or time.monotonic
        self._seen = (object(), self._clock())

    def check(self, progress, what) -> None:
        from bridge_sim.errors import CliError

        now = self._clock()
        if progress != self._seen[0]:
            self._seen = (progress, now)
        elif now - self._seen[1] > self.stall_s:
            raise CliError(f'the demo made no progress in {self.stall_s:.0f} s ({what()}): '
                           'the machine may be overloaded, or the run stuck')


def new_bag(out: Path, prefix: str, args):
    """(bag path, .rrd path or None, Rerun choice) for a new run in ``out``: a name that
    exists neither as a bag nor as an .rrd; the view saved beside it unless the Rerun
    flags say otherwise."""
    from bridge_sim.cli.rerun_args import choose
    from bridge_sim.io import check_output_dir

    check_output_dir(out, '--out', create=True)
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    bag = out / f'{prefix}-{stamp}'
    k = 1
    while bag.exists() or bag.with_suffix('.rrd').exists():
        bag = out / f'{prefix}-{stamp}-{k}'
        k += 1
    choice = choose(args, 'save', bag.with_name(bag.name + '.rrd'))
    rrd = Path(choice.target) if choice is not None and choice.mode == 'save' else None
    return bag, rrd, choice


class Collector:
    """A sink that keeps the scalar history of the run for the report."""

    def __init__(self):
        self.t, self.wind, self.fd, self.msm, self.steady = [], [], [], [], []
        self.events = []

    def frame(self, f):
        self.t.append(f.sim_time_s)
        self.wind.append(f.wind_speed)
        self.fd.append(f.modal_amplitude_m)
        self.msm.append(f.msm_amplitude_m)
        self.steady.append(f.steady_amplitude_m)

    def event(self, e):
        self.events.append(e)

    def close(self):
        pass


def find_jumps(t, wind, amp, t_peak: float, threshold: float):
    """Wind at the first upward crossing of ``threshold`` before ``t_peak`` and at the
    first downward crossing after it (linear interpolation between frames)."""
    up = down = None
    for i in range(1, len(t)):
        a0, a1 = amp[i - 1], amp[i]
        if up is None and a0 < threshold <= a1:
            up = (i, _interp(wind, i, a0, a1, threshold))
        elif up is not None and down is None and t[i] > t_peak and a0 >= threshold > a1:
            down = (i, _interp(wind, i, a0, a1, threshold))
    return (None if up is None else up[1]), (None if down is None else down[1])


def _amp(a: float) -> str:
    return f'{a:8.3f}' if a >= 0.01 else f'{a:8.1e}'


def _interp(w, i, a0, a1, th):
    s = (th - a0) / (a1 - a0) if a1 != a0 else 1.0
    return w[i - 1] + s * (w[i] - w[i - 1])


def _fmt(v, unit='m/s'):
    return 'not reached' if v is None else f'{v:6.2f} {unit}'


def _stopped(rep) -> int:
    files = rep['bag'] + (f' and {rep["rrd"]}' if rep['rrd'] else '')
    print(f'bridge-sim demo: stopped by {rep["stopped_by"]} at t = {rep["sim_time_s"]:.0f}'
          f' of {rep["duration_s"]:.0f} bridge seconds; finalised: {files}',
          file=sys.stderr, flush=True)
    return C.SIGNAL_EXIT


def print_report(r: dict):
    def rel(a, b):
        return '' if a is None or b is None else f'({100 * (a / b - 1):+.1f} %)'

    print('\nResult')
    print(f'  jump up    (deck leaves rest):   FD {_fmt(r["fd_jump_up_m_per_s"])}   MSM '
          f'amplitude equation {_fmt(r["msm_jump_up_m_per_s"])} '
          f'{rel(r["fd_jump_up_m_per_s"], r["msm_jump_up_m_per_s"])}   static Uc '
          f'{r["Uc_m_per_s"]:.2f} m/s')
    print(f'  jump down  (deck falls to rest): FD {_fmt(r["fd_jump_down_m_per_s"])}   MSM '
          f'amplitude equation {_fmt(r["msm_jump_down_m_per_s"])}   static U* '
          f'{r["U_star_m_per_s"]:.2f} m/s {rel(r["fd_jump_down_m_per_s"], r["U_star_m_per_s"])}')
    print(f'  amplitude reached: {r["peak_amplitude_m"]:.2f} m at '
          f'{r["wind_at_peak_amplitude_m_per_s"]:.1f} m/s, a+ there {r["a_plus_at_peak_m"]:.2f} m '
          f'{rel(r["peak_amplitude_m"], r["a_plus_at_peak_m"])}; lowest amplitude before '
          f'the jump {r["min_amplitude_m"]:.1e} m')
    if r.get('turbulence_intensity'):
        print(f'  With turbulence (I = {r["turbulence_intensity"]:g}) the deck is buffeted '
              'below Uc instead of decaying to rest, so it\n  jumps up soon after Uc (0-3 m/s '
              'above it, how much depending on the seed); the MSM '
              'amplitude equation, which sees the steady mean wind only, keeps the\n  '
              'delayed jump of a slow passage through the Hopf point: the difference is '
              'the effect of\n  turbulence. Falling, the deck leaves the galloping branch '
              'near U* either way.')
    else:
        print('  The jump up comes well after Uc: below Uc the deck decayed to the amplitude '
              'above, and a slow\n  passage through a Hopf point keeps that memory; the '
              'amplitude equation run under the same wind\n  predicts the same delay. The '
              'jump down is close to U*, delayed slightly by the passage through the fold. '
              'With\n  --turbulence 0.1 the buffeted deck jumps up 0-3 m/s above Uc.')
    print(f'\nFiles\n  bag (rosbag2 MCAP): {r["bag"]}')
    if r['rrd']:
        print(f'  Rerun recording:    {r["rrd"]}   (open with: rerun {r["rrd"]})')
    print(f'  {r["frames"]} frames at real-time factor {r["real_time_factor_achieved"]:.0f}'
          f' (asked {r["real_time_factor"]:g})')


def hysteresis_report(c: Collector, msm, a_star: float, args, extra: dict) -> dict:
    """The demo's report from what the collector saw: the FD and MSM jumps up and down
    (where the amplitude crosses a_star), the peak against a+, plus ``extra``."""
    from bridge_sim.errors import CliError

    if not c.t:
        raise CliError(f'the node published no frame: nothing to report (bag: '
                       f'{extra.get("bag")})')
    up, down = find_jumps(c.t, c.wind, c.fd, args.rise, a_star)
    mup, mdown = find_jumps(c.t, c.wind, c.msm, args.rise, a_star)
    i_peak = max(range(len(c.fd)), key=lambda i: c.fd[i])
    return {
        'Uc_m_per_s': msm.Uc, 'U_star_m_per_s': msm.U_star, 'fold_amplitude_m': a_star,
        'fd_jump_up_m_per_s': up, 'fd_jump_down_m_per_s': down,
        'msm_jump_up_m_per_s': mup, 'msm_jump_down_m_per_s': mdown,
        'peak_amplitude_m': c.fd[i_peak], 'a_plus_at_peak_m': c.steady[i_peak],
        'wind_at_peak_amplitude_m_per_s': c.wind[i_peak],
        'min_amplitude_m': min(c.fd[: max(1, i_peak)]),
        'turbulence_intensity': args.turbulence, 'turbulence_seed': args.turbulence_seed,
        'frames': len(c.t), **extra,
    }


def open_viewer(rrd: str) -> None:
    """A Rerun viewer on the saved .rrd (detached), or one line saying there is no
    display."""
    import subprocess
    import sys

    from msgs_adapter.rerun import has_display, rerun_executable

    if not has_display():
        print('no display here: open the .rrd on a machine with one (rerun FILE.rrd)',
              file=sys.stderr)
        return
    subprocess.Popen([rerun_executable(), rrd], start_new_session=True)
