"""The recording errors: each names the bag or file and says what to do."""
from __future__ import annotations

from msgs_adapter.errors import RecordingError


class McapFileError(RecordingError):
    """A recording cannot be read: names the file and says what is wrong with it."""


class BagExistsError(RecordingError):
    """A recording would overwrite an existing file or directory."""


class BagWriteError(RecordingError):
    """A write that cannot be done: closed writer, type clash, bad argument, or an OSError
    (disk full, file too large) that stopped the bag; what was written stays readable."""


class SchemaNotFoundError(RecordingError):
    """No installed .msg file for a message type."""


class UnsafeTypeError(McapFileError):
    """A message type in a file that is not an installed ROS interface: never imported."""


class EmptyBagError(McapFileError):
    """A bag directory whose recorder was killed before it wrote its first bytes."""


class UndecodableMessageError(McapFileError):
    """A recorded message whose CDR does not decode as its type (names topic and log time);
    the file itself is sound, so a reader can skip the message and count it."""


class MessageTooLargeError(RecordingError):
    """A message longer than a recording holds (``limits.MAX_MESSAGE_BYTES``): not
    written; the bag goes on (unlike BagWriteError, it stops nothing)."""


class TooManyTopicsError(RecordingError):
    """A topic whose entry would take the bag's metadata.yaml past what the readers take
    (``metadata.MAX_METADATA_BYTES``): not recorded; the bag goes on."""
