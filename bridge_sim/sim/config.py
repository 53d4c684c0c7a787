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
    'branch_file': ('', 'JSON of `bridge-sim continue` for this bridge: the FD limit cycles '
                    'are drawn in the Rerun diagram and their Floquet stability sets where '
                    "the single-mode prediction stops (instead of the next mode's Uc)",
                    None, True),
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
    sample_s: float = 0.0  # sensor sampling period in bridge seconds (0 = no sensors): an
    #                        automatic step then divides it (the sensors need that)
    initial_mode: str = 'critical'  # 'critical' | 'antisymmetric N' | 'symmetric N'
    initial_amplitude: float = 0.2  # [m]
    initial_wind_speed: float = 0.0  # [m/s]
    max_wind_speed: float = 80.0  # [m/s]


