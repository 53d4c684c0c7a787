"""The error bases of msgs_adapter, independent of the application above it: a
recording that cannot be read or written (``RecordingError``, the MCAP layer) and a
view that cannot be built (``ViewError``, the Rerun layer). Messages name the file or
the option and say what to do."""


class AdapterError(Exception):
    """Base of msgs_adapter's errors."""


class RecordingError(AdapterError):
    """A recording cannot be read or written (``msgs_adapter.mcap``)."""


class ViewError(AdapterError):
    """The Rerun view cannot be built or shown (``msgs_adapter.rerun``)."""
