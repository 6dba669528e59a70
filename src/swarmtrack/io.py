"""Atomic file writes and the provenance (version, commit, machine) saved beside every result."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import secrets
import stat
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy

from . import __version__
from .errors import SwarmtrackError


def check_writable(path: str | os.PathLike) -> None:
    """Raise ValueError unless ``path`` is absent or a regular file that is not a symlink: a write here
    replaces nothing but a file of ours (no device, FIFO, socket or directory) and follows no link."""
    path = Path(path)
    if str(path) in ("", ".") or path.name in ("", ".", ".."):
        raise SwarmtrackError(f"{str(path)!r} is not a file name")
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return

    if stat.S_ISLNK(st.st_mode):
        raise SwarmtrackError(f"{path} is a symbolic link; writes here follow no link (remove it or write elsewhere)")
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file (a device, FIFO or socket)"
        raise SwarmtrackError(f"{path} is {kind}; refusing to replace it")


def open_append(path: str | os.PathLike, newline: str | None = None):
    """Open a file of ours for appending (metrics.csv, resumes.jsonl), refusing links and special files."""
    check_writable(path)
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    return open(os.open(path, flags, 0o644), "a", newline=newline)


def atomic_write_with(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp)`` on a fresh temporary name beside ``path``, then rename it into place.

    ``write`` creates the file itself (so it gets the usual umask permissions); on any failure the
    temporary file is removed and an existing ``path`` is left as it was.
    """
    path = Path(path)
    check_writable(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = str(path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):  # a full disk, a read-only folder: say which file (the old one is kept)
            raise OSError(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from None
        raise
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` atomically (and durably: fsync before the rename)."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())

    return atomic_write_with(path, write)


def replace_marked_block(path: str | os.PathLike, name: str, body: str) -> bool:
    """Replace the text between ``<!-- name:start -->`` and ``<!-- name:end -->`` in a Markdown file
    (atomically), keeping the markers; False, with the file untouched, where it lacks them."""
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    head, found, rest = Path(path).read_text().partition(start)
    if not found or end not in rest:
        return False
    tail = rest.split(end, 1)[1]
    atomic_write_bytes(path, f"{head}{start}\n\n{body.strip()}\n\n{end}{tail}".encode())
    return True


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=1, allow_nan=True) + "\n").encode())


def read_json(path: str | os.PathLike) -> Any:
    """The JSON document at ``path``; a file that does not parse (cut short, hand-edited) is bad input, named
    with where it breaks, not a traceback."""
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise SwarmtrackError(f"{path} is not valid JSON ({exc.msg}, line {exc.lineno} column {exc.colno}); "
                              "restore it (git checkout) or move it aside") from None


def git_commit() -> str | None:
    """The commit of the source tree this package runs from (with '-dirty' if modified), if known."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("-dirty" if dirty else "")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict[str, Any]:
    """What produced a result: package version, commit, Python, numpy, machine."""

    return {
        "swarmtrack": __version__,
        "commit": git_commit(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "machine": {"platform": platform.platform(), "cpu": cpu_model(), "cores": os.cpu_count()},
    }
