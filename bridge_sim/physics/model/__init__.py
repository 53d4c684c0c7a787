"""The bridge model: parameters (SI and dimensionless), natural modes, the MSM
analysis, damping calibration, regimes and modal envelopes.
"""
