"""The finite-difference model: the scheme (the one step, its operators and its
linearisation), the single-run simulation, the batched kernel, the linear analysis and
the time-step accuracy.
"""
