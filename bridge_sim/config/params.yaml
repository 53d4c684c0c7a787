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
    # bridge YAML file; empty = the paper's case study [at start only]
    config_file: ''

    # FD intervals N along the span (N+1 published nodes) (range 8..8192) [at start
    # only]
    n_intervals: 128

    # integrator time step [s]; 0 = chosen from the bridge so that the settled amplitude
    # is within 0.01 % (0.0399 s for the case study); a coarser step is warned about,
    # one past the stability limit refused (range 0..2) [at start only]
    time_step: 0.0

    # publish rate of the deck topics [Hz] (range 0.1..1000) [at start only]
    publish_rate: 50.0

    # simulated seconds per wall second (changeable live) (range 0.001..100000)
    real_time_factor: 1.0

    # 'critical', 'antisymmetric N' or 'symmetric N' [at start only]
    initial_mode: 'critical'

    # initial amplitude of initial_mode [m] (range 0..20) [at start only]
    initial_amplitude: 0.2

    # wind speed until a wind/speed message arrives [m/s] (range 0..200) [at start only]
    initial_wind_speed: 0.0

    # wind speeds above this are rejected [m/s] (range 1..200)
    max_wind_speed: 80.0

    # rclpy executor: 'events' (rclpy.experimental.EventsExecutor, the cheaper;
    # SingleThreadedExecutor where rclpy lacks it) or 'single' (SingleThreadedExecutor);
    # empty = BRIDGE_SIM_EXECUTOR, else 'events' [at start only]
    executor: ''

    # frame_id of deck/points (x along the span, z up) [at start only]
    frame_id: 'bridge'

    # publish /clock in bridge time at every tick (stamps are on it); false only with
    # use_sim_time:=true, following another node's /clock in lockstep [at start only]
    publish_clock: true

    # record every published message in-process to this new bag directory (empty = off);
    # log times are simulation time [at start only]
    record_path: ''

    # accept a time_step past the stability limit (it will diverge; for studying the
    # integrator) [at start only]
    allow_coarse_time_step: false

    # longitudinal turbulence intensity sigma_u / U (0 = steady wind, as in the paper;
    # 0.1 is typical) (range 0..0.5)
    turbulence_intensity: 0.0

    # integral length scale of u' [m] (EN 1991-1-4) (range 1..10000)
    turbulence_length_scale: 150.0

    # seed of the turbulent field (range 0..2.14748e+09)
    turbulence_seed: 0

    # 'kaimal' or 'von_karman'
    turbulence_spectrum: 'kaimal'

    # virtual accelerometers on sensors/<name>/imu and alarms
    sensors: false

    # accelerometer positions as fractions of the span (0..1, exclusive)
    sensor_stations: [0.25, 0.5, 0.75]

    # publish the accelerometers without gravity (pure dynamics); false: REP 145,
    # +9.80665 m/s^2 on z at rest
    sensor_remove_gravity: false

    # accelerometer sampling rate in bridge time [Hz]; must divide the step rate (range
    # 0.1..10000)
    sensor_rate: 100.0

    # accelerometer noise density [m/s^2/sqrt(Hz)] (25 ug/sqrt(Hz), an ADXL355) (range
    # 0..1)
    sensor_noise_density: 0.00025

    # standard deviation of each accelerometer's constant bias [m/s^2] (range 0..10)
    sensor_bias: 0.0

    # seed of the sensor noise and bias (range 0..2.14748e+09)
    sensor_seed: 0

    # WARN above this peak vertical acceleration [m/s^2] (EN 1990 A2.4.3.2 comfort
    # limit) (range 0.01..100)
    alarm_accel_warn: 0.7

    # ERROR above this peak vertical acceleration [m/s^2] (Setra 2006, class CL3 upper
    # limit) (range 0.01..100)
    alarm_accel_error: 2.5

    # the alarm: peak |a| over this many seconds of bridge time [s] (range 0.1..3600)
    alarm_window: 10.0

    # the alarm goes down a level after this many seconds of bridge time below 0.8 x its
    # threshold [s] (hysteresis: longer than the buffeting envelope's wandering, 1/(zeta
    # omega)) (range 0.1..86400)
    alarm_hold: 300.0

    # JSON of `bridge-sim continue` for this bridge: the FD limit cycles are drawn in
    # the Rerun diagram and their Floquet stability sets where the single-mode
    # prediction stops (instead of the next mode's Uc) [at start only]
    branch_file: ''

    # vertical exaggeration of the deck in deck/markers (RViz/Foxglove; changeable live)
    # (range 0..10000)
    marker_exaggeration: 1.0
