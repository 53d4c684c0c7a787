"""The physics of the bridge: parameters, natural modes, the multiple-scale (MSM) analysis,
damping calibration, wind profiles and the finite-difference (FD) model.

Imports numpy and scipy only (numba optional): never rclpy, mcap, rerun or the other
bridge_sim layers. The lint rule in ``bridge_sim/physics/ruff.toml`` enforces it.
"""
