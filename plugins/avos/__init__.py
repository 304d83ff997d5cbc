"""avos: active visual object search on AVD-format scans (explore, approach, terminate)."""

__version__ = "0.1.0"


class AvosError(Exception):
    """A user-facing error: one sentence naming the file, key or row and what to do.

    The command-line tool prints it without a traceback; anything else is a bug.
    """
