"""Errors shared by the core, the tools and the nodes."""


class ConfigError(ValueError):
    """A bad value or file. The message starts with the offending field's dotted name."""
