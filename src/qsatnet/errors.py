"""Exceptions raised at the API edge.

Every error a user can cause by bad input is a :class:`QsatnetError`; its message names the
offending value and says how to fix it. The command line turns it into one line on stderr and
exit code 2.
"""

# Characters of an offending value an error message echoes at most (a 10 MB string stays out).
MAX_ECHO_CHARS = 200


class QsatnetError(ValueError):
    """Bad input: the message names the value and the fix."""


def shorten(value: object, limit: int = MAX_ECHO_CHARS) -> str:
    """The printable form of an offending value, at most ``limit`` characters plus a length note.

    Strings are shown with ``repr`` (quotes, and escapes for newlines, control characters and
    bytes that are not valid UTF-8), anything else with ``repr`` too, so that an error message
    stays on one line. A longer text keeps its head and tail around ``...``.

    Args:
        value: the value to show.
        limit: characters kept.

    Returns:
        e.g. ``'53:x'`` or ``'xxxx...xxxx' (10000000 characters)``.
    """
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        text = f"<{type(value).__name__}>"
    if len(text) <= limit:
        return text
    head = limit * 3 // 4
    tail = limit - head - 3
    length = f" ({len(value)} characters)" if isinstance(value, (str, bytes)) else ""
    return f"{text[:head]}...{text[-tail:]}{length}"
