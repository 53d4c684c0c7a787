"""bridge_sim: galloping of a suspension bridge in a steady crosswind.

Layers, each importing only the ones above it:

- ``bridge_sim.physics``: parameters, modes, MSM, calibration, wind profiles, FD model
  (numpy/scipy only);
- ``bridge_sim.sim``: runtime, Frame/Event/Regime, sinks, pacer, topic names (no ROS);
- ``msgs_adapter``: numpy <-> ROS messages, MCAP bags, the Rerun view;
- ``bridge_sim.ros``: the rclpy node and apps;
- ``bridge_sim.cli``: the ``bridge-sim`` command line.
"""

__version__ = '0.1.0'
