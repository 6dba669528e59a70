"""Where the runs of a grid execute: a process pool on this machine, or Ray core tasks on a cluster.

Both call :func:`grid.execute` once per unfinished entry with one thread per worker (on a small
machine, one thread a process was measured faster than processes sharing threads). ``on_done`` hears
of each finished or failed run (a failure stops nothing else) and ``tick`` is called every
``poll_s`` seconds, for the progress bar.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from ..errors import SwarmtrackError
from .grid import execute
from .profiles import GridEntry, Profile

Done = Callable[[GridEntry, dict[str, Any] | None, BaseException | None], None]
BACKENDS = ("local", "ray")


def run_local(entries: list[GridEntry], profile: Profile, out: str, workers: int, on_done: Done,
              tick: Callable[[], None], poll_s: float = 5.0) -> None:
    # spawn, not fork: a forked child would inherit this process's torch and numba thread pools
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        pending = {pool.submit(execute, e, profile, out): e for e in entries}
        previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)  # `kill` stops the workers too
        try:
            while pending:
                finished, _ = wait(pending, timeout=poll_s, return_when=FIRST_COMPLETED)
                for future in finished:
                    entry = pending.pop(future)
                    exc = future.exception()
                    on_done(entry, None if exc else future.result(), exc)
                tick()
        except KeyboardInterrupt:
            for future in pending:
                future.cancel()
            for proc in list(getattr(pool, "_processes", {}).values()):  # workers die; checkpoints stay
                proc.terminate()
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_ray(entries: list[GridEntry], profile: Profile, out: str, workers: int, on_done: Done,
            tick: Callable[[], None], address: str | None = None, poll_s: float = 5.0) -> None:
    try:
        import ray
    except ImportError:
        raise SwarmtrackError("the ray backend needs Ray: from a clone, "
                              "pip install torch==2.13.0 -e '.[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        # A local instance gets `workers` CPUs; with --address the cluster decides.
        kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
        ray.init(**kwargs, include_dashboard=False, log_to_driver=False)  # Ray gives a 1-CPU task 1 OMP thread
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(execute)
        out_abs = os.path.abspath(out)  # workers see the same path: on a cluster it must be shared storage
        pending = {task.remote(e, profile, out_abs): e for e in entries}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=poll_s)
            for ref in ready:
                entry = pending.pop(ref)
                result, error = None, None
                try:
                    result = ray.get(ref)
                except Exception as exc:  # a failed run is reported; the others go on
                    error = exc
                on_done(entry, result, error)
            tick()
    finally:
        if started_here:
            ray.shutdown()

