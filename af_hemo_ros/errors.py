"""Errors shared by every layer (imports nothing from the package)."""


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""
