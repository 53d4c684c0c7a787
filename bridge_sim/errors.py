"""One base error for everything bridge_sim reports to a user."""


class BridgeSimError(Exception):
    """Base of bridge_sim's errors: the message says what is wrong and what to do."""
