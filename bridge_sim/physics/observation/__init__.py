"""What sensors see of the model: virtual accelerometers and spectra.
"""
