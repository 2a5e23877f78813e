"""The one error type the command line turns into a one-line message and exit status 2."""


class InputError(ValueError):
    """Bad user input: the message names the field and the problem, on one line."""
