"""The base class of every error diskpile reports to a user as one line."""


class DiskpileError(Exception):
    """An error whose message is one line that names the offending input."""
