"""The one error type for bad input.

``SwarmtrackError`` is raised for a setting, value, file, folder or command that the user must fix;
the command line prints its message as one line and exits with status 2. It is a ``ValueError``, so
code that calls the API and catches ``ValueError`` sees it too. Any other exception is a bug (or the
machine's: a full disk is an ``OSError``), and the command line lets its traceback through.
"""

from __future__ import annotations


class SwarmtrackError(ValueError):
    """Bad input, named in one line."""
