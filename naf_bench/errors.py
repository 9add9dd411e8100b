"""User-facing errors.

Library code raises :class:`NafBenchError` (or a subclass) for bad input; only
the CLI turns it into a message and exit status 2. Library code never exits.
"""


class NafBenchError(Exception):
    """Bad input from the user: the message names what is wrong and what is allowed."""


class UnknownNameError(NafBenchError, KeyError):
    """A name that is not in a registry."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""
