"""Errors of the ``bslip`` command line."""


class UsageError(Exception):
    """A bad command-line value; printed as one line on stderr with exit status 2."""
