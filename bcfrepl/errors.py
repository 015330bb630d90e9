"""Exceptions shared across bcfrepl."""


class UsageError(Exception):
    """A bad argument or input file: the CLI prints it as one line and exits with code 2."""
