"""The root of every error this project raises on purpose, and the configuration error.

Each subpackage has its own subclass (``recording.errors.RecordingError``,
``wire.cdr.CdrError``, ``runtime.live_server.LiveBridgeError``, ...), each also the builtin it
has always been (a ``ConfigError`` is a ``ValueError``), so that code catching the builtin still
works and a caller may catch ``WmrError`` for all of them.
"""


class WmrError(Exception):
    """An error of wmr_controller or wmr_sim: its text is one line meant for the user."""


class ConfigError(WmrError, ValueError):
    """A bad value or file. The message starts with the offending field's dotted name."""


class ConfigWarning(UserWarning):
    """A file or parameter set that runs, but holds something ignored (an unknown name)."""


def warn_config(text: str) -> None:
    """The default warning of a library caller (the tools print theirs as one line)."""
    import warnings  # noqa: PLC0415

    warnings.warn(text, ConfigWarning, stacklevel=3)
