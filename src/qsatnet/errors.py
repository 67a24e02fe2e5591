"""Exceptions raised at the API edge.

Every error a user can cause by bad input is a :class:`QsatnetError`; its message names the
offending value and says how to fix it. The command line turns it into one line on stderr and
exit code 2.
"""


class QsatnetError(ValueError):
    """Bad input: the message names the value and the fix."""
