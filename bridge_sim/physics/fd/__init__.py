"""The finite-difference model: the single-run simulation, the batched kernel, the
banded building blocks, its linearisation and its time-step accuracy.
"""
