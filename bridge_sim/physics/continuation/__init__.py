"""Periodic orbits of the FD model: shooting, pseudo-arclength continuation,
branches and the two-parameter (Bautin) continuation.
"""
