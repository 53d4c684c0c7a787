# Example ROS 2 parameters file for the bridge node:
#   bridge-sim run --ros-args --params-file bridge_sim/config/params.yaml
# (installed with colcon as share/bridge_sim/config/params.yaml)
#
# The key '/**' matches the node under any name and namespace, so the file also applies
# to `-r __ns:=/b1` (a key 'bridge_sim:' would silently match only the un-namespaced
# node). To give two bridges different values in one file, key each by its fully
# qualified name instead, e.g. '/b1/bridge_sim:' and '/b2/bridge_sim:'.
/**:
  ros__parameters:
    config_file: ''            # bridge YAML; empty = the paper's case study
    n_intervals: 128           # FD intervals N (N+1 published nodes)
    time_step: 0.04            # integrator step [s]
    publish_rate: 50.0         # [Hz]
    real_time_factor: 1.0      # bridge seconds per wall second (changeable live)
    initial_mode: critical     # or 'antisymmetric N' / 'symmetric N'
    initial_amplitude: 0.2     # [m]
    initial_wind_speed: 0.0    # [m/s]
    max_wind_speed: 80.0       # [m/s]
    frame_id: bridge
    publish_clock: true        # /clock in bridge time (use_sim_time:=true follows another)
    record_path: ''            # in-process recording to this new bag directory
    marker_exaggeration: 1.0   # deck/markers vertical exaggeration (changeable live)
