"""The runtime's configuration and the node's parameters: every range written once here,
mirrored into the ROS ``ParameterDescriptor``s by ``bridge_sim.ros.node``."""
from __future__ import annotations

from dataclasses import dataclass

# name: (default, description, range or None, read_only)
PARAMETERS = {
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
    'frame_id': ('bridge', 'frame_id of deck/points (x along the span, z up)', None, True),
    'publish_clock': (False, 'publish /clock with the simulation time at every tick', None,
                      True),
    'record_path': ('', 'record every published message in-process to this new bag '
                    'directory (empty = off); log times are simulation time', None, True),
    'allow_coarse_time_step': (False, 'accept a time_step past the stability limit (it '
                               'will diverge; for studying the integrator)', None, True),
    'marker_exaggeration': (1.0, 'vertical exaggeration of the deck in deck/markers '
                            '(RViz/Foxglove; changeable live)', (0.0, 10000.0), False),
}

#: parameters whose value may change while the node runs
LIVE_PARAMETERS = tuple(n for n, (_, _, _, ro) in PARAMETERS.items() if not ro)


@dataclass(frozen=True)
class RuntimeConfig:
    n_intervals: int = 128
    time_step: float = 0.0  # integrator step [s]; 0 = chosen from the bridge
    allow_coarse_time_step: bool = False  # accept a step past the stability limit
    tick_s: float = 0.0  # bridge seconds per publish tick (the node's); an automatic step
    #                      then divides it, so every tick brings the same number of steps
    initial_mode: str = 'critical'  # 'critical' | 'antisymmetric N' | 'symmetric N'
    initial_amplitude: float = 0.2  # [m]
    initial_wind_speed: float = 0.0  # [m/s]
    max_wind_speed: float = 80.0  # [m/s]


