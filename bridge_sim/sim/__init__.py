"""The simulation as a running system, without ROS: the runtime (FD model + MSM amplitude
advancing together), its configuration, Frame/Event/Regime, the sink interface, the
real-time pacer and the topic names.

Imports ``bridge_sim.physics`` only: never rclpy, mcap or rerun (enforced by
``bridge_sim/sim/ruff.toml``).
"""
