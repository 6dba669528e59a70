"""The one error type for bad input.

``SwarmtrackError`` is raised for a setting, value, file, folder or command that the user must fix;
the command line prints its message as one line and exits with status 2. It is a ``ValueError``, so
code that calls the API and catches ``ValueError`` sees it too. Any other exception is a bug (or the
machine's: a full disk is an ``OSError``), and the command line lets its traceback through.
"""

from __future__ import annotations

import sys
from collections.abc import Callable


class SwarmtrackError(ValueError):
    """Bad input, named in one line."""


def exit_status(main: Callable[[], int | None], prog: str) -> int:
    """Run a script's ``main`` as the command line runs a verb: bad input is one line naming it and status 2;
    any other exception is a bug and keeps its traceback."""
    try:
        return main() or 0
    except SwarmtrackError as exc:
        print(f"{prog}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
