"""The Rerun view of the bridge: sink, bifurcation diagram, blueprint, recording -> frames,
viewer launch."""
