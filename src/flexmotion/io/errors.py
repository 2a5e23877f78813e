"""Bad user input: the error the command line turns into a one-line message and exit status 2
(defined in :mod:`flexmotion.errors`, importable here too)."""

from ..errors import InputError

__all__ = ["InputError"]
