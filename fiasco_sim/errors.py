"""The one exception type users see: a bad input, named in one line."""

from __future__ import annotations


class FiascoError(ValueError):
    """Bad input (config, CLI argument, file, array) or a missing resource.

    The message names the problem in one line; the CLI prints it and exits with status 2.
    Subclasses ``ValueError`` so scikit-learn style callers can catch it as such.
    """


class ConfigError(FiascoError):
    """A task file, ``--set`` override or setting is invalid; the message names the key."""


class MissingResourceError(FiascoError, FileNotFoundError):
    """A dataset directory, weights file or other required file is absent or unreadable."""
