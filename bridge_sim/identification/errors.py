"""The identification package's one error base."""
from bridge_sim.errors import BridgeSimError


class IdentificationError(BridgeSimError, ValueError):
    """Data that cannot be identified, or a forecast that cannot be made: the message says
    what is wrong with the data and what to do."""
