"""bridge_sim: galloping of a suspension bridge in a steady crosswind.

The physics (``params``, ``modes``, ``msm``, ``calibration``, ``fd``) imports numpy and
scipy only; ROS, MCAP and Rerun live in ``bridge_sim.node`` and ``msgs_adapter``.
"""

__version__ = '0.1.0'
