"""What the CLI and the node catch and report as one line: the application's errors and
the recording/view layers' (``msgs_adapter``), which derive from no bridge_sim class."""
from bridge_sim.errors import BridgeSimError
from msgs_adapter.errors import AdapterError

USER_ERRORS = (BridgeSimError, AdapterError)
