"""Long work at low CPU priority, in a way that also holds under Linux's autogroup scheduler.

With autogroup on (the default of most Linux distributions), the kernel first shares the CPUs
between sessions (terminals, `ssh` logins, services) and only then between the processes of a
session by their nice values. So `nice -n 19 swarmtrack train ...` yields to the other processes of
its own terminal, but not to a job started from another one: each session keeps an equal share. A
session's group has its own nice value (`/proc/PID/autogroup`), which an unprivileged process may
raise but not lower again. So that the user's own terminal is not left at low priority,
:func:`run_niced` runs the work in a child in a session of its own, lowers that session's priority,
and waits, passing interrupts on.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from .errors import SwarmtrackError

NICE_RANGE = (0, 19)
AUTOGROUP = Path("/proc/self/autogroup")


def check_niceness(niceness: int) -> int:
    low, high = NICE_RANGE
    if not low <= niceness <= high:
        raise SwarmtrackError(f"--nice must be in {low}..{high} (19 is the lowest priority), got {niceness}")
    if not hasattr(os, "setpriority"):
        raise SwarmtrackError("--nice needs a system with process priorities (os.setpriority); this one has none")
    return niceness


def lower_priority(niceness: int) -> None:
    """Raise this process's nice value to `niceness` (never lower it: that needs privileges), and its
    autogroup's where the kernel has autogroups."""
    check_niceness(niceness)
    current = os.getpriority(os.PRIO_PROCESS, 0)
    os.setpriority(os.PRIO_PROCESS, 0, max(current, niceness))
    if AUTOGROUP.exists():
        try:
            AUTOGROUP.write_text(f"{niceness}\n")
        except OSError as exc:  # a group already at a higher nice value refuses a lower one
            print(f"note: the session's priority stays as it was ({exc.strerror})", file=sys.stderr)


def run_niced(niceness: int, work: Callable[[], int]) -> int:
    """Run `work` at nice `niceness` and return its exit status.

    Where the kernel groups processes by session, `work` runs in a forked child that starts a session
    of its own, so that lowering the group's priority affects nothing else; SIGINT and SIGTERM sent to
    this process (Ctrl-C, `kill`) are passed on to it. Elsewhere `work` runs in this process.
    """
    check_niceness(niceness)
    if not AUTOGROUP.exists() or not hasattr(os, "fork"):
        lower_priority(niceness)
        return work()
    sys.stdout.flush()
    sys.stderr.flush()
    child = os.fork()
    if child == 0:  # the child: never returns into the caller's code
        status = 1
        try:
            os.setsid()  # a new session, hence a new autogroup of its own
            lower_priority(niceness)
            status = work()
        except KeyboardInterrupt:
            status = 130
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # os._exit below skips the interpreter's own report
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status)
    forward = lambda signum, frame: os.kill(child, signum)  # noqa: E731
    previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        _, status = os.waitpid(child, 0)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    code = os.waitstatus_to_exitcode(status)
    return 128 - code if code < 0 else code  # killed by signal N: 128 + N, as a shell reports it


__all__ = ["NICE_RANGE", "check_niceness", "lower_priority", "run_niced"]
