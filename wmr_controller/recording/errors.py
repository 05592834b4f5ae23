"""The errors of the recording subpackage: one root, each also the builtin it has always been."""

from wmr_controller.common.errors import WmrError


class RecordingError(WmrError):
    """A bag that cannot be read, written or repaired; the text names the path and why."""


class BagReadError(RecordingError, RuntimeError):
    """There is no readable bag at the given path."""


class BagWriteError(RecordingError, RuntimeError):
    """The bag cannot be created or written; the message names the path."""


class ReindexError(RecordingError, RuntimeError):
    """The bag cannot be reindexed; the message says why. The input is unchanged."""


class DamagedRecordError(RecordingError, ValueError):
    """A record whose content contradicts its own declared lengths."""


class UnknownMessageTypeError(RecordingError, LookupError):
    """A message type whose definition cannot be found or understood."""


class PartialBagError(RecordingError, ValueError):
    """A bag a tool will not compute from as it is (truncated, cut, contaminated, in use)."""
