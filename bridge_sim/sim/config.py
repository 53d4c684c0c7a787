"""The node's parameters, in one table: every default, description and range written once
here. Derived from it: the ROS ``ParameterDescriptor``s (``bridge_sim.ros.parameters``),
the ``RuntimeConfig`` defaults below and the shipped ROS parameters file
(``params_file_text``; ``python -m bridge_sim.sim.config`` writes
bridge_sim/config/params.yaml)."""
from __future__ import annotations

import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple


class Param(NamedTuple):
    default: object  # its type is the parameter's (float, int, str, bool, list of float)
    description: str
    range: tuple | None  # (low, high) inclusive, or None
    read_only: bool


# name: (default, description, range or None, read_only)
_TABLE = {
    'config_file': ('', "bridge YAML file; empty = the paper's case study", None, True),
    'n_intervals': (128, 'FD intervals N along the span (N+1 published nodes)', (8, 8192),
                    True),
    'time_step': (0.0, 'integrator time step [s]; 0 = chosen from the bridge so that the '
                  'settled amplitude is within 0.01 % (0.0399 s for the case study); a '
                  'coarser step is warned about, one past the stability limit refused',
                  (0.0, 2.0), True),
    'publish_rate': (50.0, 'publish rate of the deck topics [Hz]', (0.1, 1000.0), True),
    'real_time_factor': (1.0, 'simulated seconds per wall second (changeable live)',
                         (0.001, 100000.0), False),
    'initial_mode': ('critical', "'critical', 'antisymmetric N' or 'symmetric N'", None,
                     True),
    'initial_amplitude': (0.2, 'initial amplitude of initial_mode [m]', (0.0, 20.0), True),
    'initial_wind_speed': (0.0, 'wind speed until a wind/speed message arrives [m/s]',
                           (0.0, 200.0), True),
    'max_wind_speed': (80.0, 'wind speeds above this are rejected [m/s]', (1.0, 200.0),
                       False),
    'executor': ('', "rclpy executor: 'events' (rclpy.experimental.EventsExecutor, the "
                 "cheaper; SingleThreadedExecutor where rclpy lacks it) or 'single' "
                 "(SingleThreadedExecutor); empty = BRIDGE_SIM_EXECUTOR, else 'events'",
                 None, True),
    'frame_id': ('bridge', 'frame_id of deck/points (x along the span, z up)', None, True),
    'publish_clock': (True, 'publish /clock in bridge time at every tick (stamps are on '
                      "it); false only with use_sim_time:=true, following another node's "
                      '/clock in lockstep', None, True),
    'record_path': ('', 'record every published message in-process to this new bag '
                    'directory (empty = off); log times are simulation time', None, True),
    'allow_coarse_time_step': (False, 'accept a time_step past the stability limit (it '
                               'will diverge; for studying the integrator)', None, True),
    'turbulence_intensity': (0.0, 'longitudinal turbulence intensity sigma_u / U (0 = '
                             'steady wind, as in the paper; 0.1 is typical)', (0.0, 0.5),
                             False),
    'turbulence_length_scale': (150.0, "integral length scale of u' [m] (EN 1991-1-4)",
                                (1.0, 10000.0), False),
    'turbulence_seed': (0, 'seed of the turbulent field', (0, 2**31 - 1), False),
    'turbulence_spectrum': ('kaimal', "'kaimal' or 'von_karman'", None, False),
    'sensors': (False, 'virtual accelerometers on sensors/<name>/imu and alarms', None,
                False),
    'sensor_stations': ([0.25, 0.5, 0.75], 'accelerometer positions as fractions of the '
                        'span (0..1, exclusive)', None, False),
    'sensor_remove_gravity': (False, 'publish the accelerometers without gravity (pure '
                              'dynamics); false: REP 145, +9.80665 m/s^2 on z at rest',
                              None, False),
    'sensor_rate': (100.0, 'accelerometer sampling rate in bridge time [Hz]; must divide '
                    'the step rate', (0.1, 10000.0), False),
    'sensor_noise_density': (2.5e-4, 'accelerometer noise density [m/s^2/sqrt(Hz)] '
                             '(25 ug/sqrt(Hz), an ADXL355)', (0.0, 1.0), False),
    'sensor_bias': (0.0, "standard deviation of each accelerometer's constant bias "
                    '[m/s^2]', (0.0, 10.0), False),
    'sensor_seed': (0, 'seed of the sensor noise and bias', (0, 2**31 - 1), False),
    'alarm_accel_warn': (0.7, 'WARN above this peak vertical acceleration [m/s^2] '
                         '(EN 1990 A2.4.3.2 comfort limit)', (0.01, 100.0), False),
    'alarm_accel_error': (2.5, 'ERROR above this peak vertical acceleration [m/s^2] '
                          '(Setra 2006, class CL3 upper limit)', (0.01, 100.0), False),
    'alarm_window': (10.0, 'the alarm: peak |a| over this many seconds of bridge time [s]',
                     (0.1, 3600.0), False),
    'alarm_hold': (300.0, 'the alarm goes down a level after this many seconds of bridge '
                   'time below 0.8 x its threshold [s] (hysteresis: longer than the '
                   "buffeting envelope's wandering, 1/(zeta omega))", (0.1, 86400.0), False),
    'branch_file': ('', 'JSON of `bridge-sim continue` for this bridge: the FD limit cycles '
                    'are drawn in the Rerun diagram and their Floquet stability sets where '
                    "the single-mode prediction stops (instead of the next mode's Uc)",
                    None, True),
    'marker_exaggeration': (1.0, 'vertical exaggeration of the deck in deck/markers '
                            '(RViz/Foxglove; changeable live)', (0.0, 10000.0), False),
}
PARAMETERS = {name: Param(*row) for name, row in _TABLE.items()}



def _default(name: str):
    return PARAMETERS[name].default


@dataclass(frozen=True)
class RuntimeConfig:
    """What ``sim.runtime.BridgeRuntime`` runs with; the defaults are the parameters'."""

    n_intervals: int = _default('n_intervals')
    time_step: float = _default('time_step')  # integrator step [s]; 0 = chosen from the bridge
    allow_coarse_time_step: bool = _default('allow_coarse_time_step')  # accept a step past
    #                      the stability limit
    tick_s: float = 0.0  # bridge seconds per publish tick (the node's); an automatic step
    #                      then divides it, so every tick brings the same number of steps
    sample_s: float = 0.0  # sensor sampling period in bridge seconds (0 = no sensors): an
    #                        automatic step then divides it (the sensors need that)
    initial_mode: str = _default('initial_mode')  # 'critical' | 'antisymmetric N' | ...
    initial_amplitude: float = _default('initial_amplitude')  # [m]
    initial_wind_speed: float = _default('initial_wind_speed')  # [m/s]
    max_wind_speed: float = _default('max_wind_speed')  # [m/s]


#: where the shipped ROS parameters file is (installed with colcon as
#: share/bridge_sim/config/params.yaml)
PARAMS_FILE = Path(__file__).resolve().parent.parent / 'config' / 'params.yaml'

_PARAMS_FILE_HEAD = """\
# The bridge node's ROS 2 parameters at their defaults, generated from the parameter
# table (bridge_sim/sim/config.py) by `python -m bridge_sim.sim.config`: edit the table,
# not this file. Use it as a starting point:
#   bridge-sim run --ros-args --params-file bridge_sim/config/params.yaml
# (installed with colcon as share/bridge_sim/config/params.yaml)
#
# The key '/**' matches the node under any name and namespace, so the file also applies
# to `-r __ns:=/b1` (a key 'bridge_sim:' would silently match only the un-namespaced
# node). To give two bridges different values in one file, key each by its fully
# qualified name instead, e.g. '/b1/bridge_sim:' and '/b2/bridge_sim:'.
/**:
  ros__parameters:
"""


def _yaml_value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return "'" + v.replace("'", "''") + "'"  # quoted: 'on' or 'null' stay strings
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_yaml_value(x) for x in v) + ']'
    return repr(v)


def params_file_text() -> str:
    """The shipped ROS parameters file: every parameter at its default, its description
    (and range, and whether it changes live) as the comment above it."""
    lines = [_PARAMS_FILE_HEAD]
    for name, p in PARAMETERS.items():
        note = p.description
        if p.range is not None:
            note += f' (range {p.range[0]:g}..{p.range[1]:g})'
        if p.read_only:
            note += ' [at start only]'
        lines += textwrap.wrap(note, 88, initial_indent='    # ', subsequent_indent='    # ')
        lines.append(f'    {name}: {_yaml_value(p.default)}\n')
    return '\n'.join(lines[:1]) + '\n'.join(lines[1:])


if __name__ == '__main__':  # python -m bridge_sim.sim.config [PATH]: write the file
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else PARAMS_FILE
    out.write_text(params_file_text())
    print(f'wrote {out}')
