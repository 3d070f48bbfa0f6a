"""Errors shared by every layer (imports nothing from the package)."""


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


MAX_ECHO_CHARS = 60


def short_repr(value, limit: int = MAX_ECHO_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (with '…' and the full length), so a refusal
    never echoes a huge input back whole."""
    text = repr(value)
    if len(text) <= limit:
        return text
    size = f', {len(value)} characters' if isinstance(value, str) else ''
    return f'{text[:limit]}…({type(value).__name__}{size})'
