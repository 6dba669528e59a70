"""``swarmtrack reproduce``: train the grid of a profile, then aggregate it into table5.csv, the figures
and REPORT.md.

The grid lives in ``OUT/runs/<scenario>_<algo>_seed<N>/`` (ordinary run folders, each with its
eval.json); the aggregate goes to ``--results`` (default ``OUT/results``). A re-run skips finished runs
and resumes interrupted ones; aggregation uses every finished run and labels each row with its seeds
and steps, so a grid that is still running can be reported at any time.
"""

from __future__ import annotations

import datetime
import json
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ..errors import SwarmtrackError
from ..io import git_commit, open_append
from ..layout import EVAL_FILE
from ..tables import counted
from .aggregate import aggregate
from .backends import BACKENDS, run_local, run_ray
from .grid import prune, run_dir, status, steps_done
from .profiles import GridEntry, get_profile
from .results import HISTORY_FILE

STAGES = ("all", "train", "aggregate", "status")


def select(entries: list[GridEntry], scenarios=None, algos=None, seeds=None) -> list[GridEntry]:
    """The entries matching every filter given (None keeps all); a filter naming nothing in the
    profile's grid is an error."""
    for label, wanted, have in (("scenario", scenarios, {e.scenario for e in entries}),
                                ("algo", algos, {e.algo for e in entries}), ("seed", seeds, {e.seed for e in entries})):
        for value in wanted or ():
            if value not in have:
                raise SwarmtrackError(f"--{label}s: {value!r} is not in this profile's grid "
                                      f"(it has {', '.join(map(str, sorted(have)))})")
    keep = [e for e in entries
            if (not scenarios or e.scenario in scenarios or e.base_scenario in scenarios)
            and (not algos or e.algo in algos) and (seeds is None or e.seed in seeds)]
    return keep


def train_grid(entries: list[GridEntry], profile, out: str, backend: str, workers: int, address: str | None,
               progress: bool = True) -> list[tuple[GridEntry, BaseException]]:
    """Train and evaluate every unfinished entry; returns the failures."""
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    states = {e: status(out, e, profile) for e in entries}  # raises before anything runs on a mismatch
    todo = [e for e in entries if states[e] != "done"]
    for e in entries:
        if states[e] == "done":
            prune(run_dir(out, e))  # runs finished by an older version kept their buffers
    resumed = sum(states[e] == "partial" for e in todo)
    say(f"reproduce {profile.name}: {counted(len(entries), 'run')}, {len(entries) - len(todo)} finished, "
        f"{resumed} to resume, {len(todo) - resumed} to start; backend {backend}, {counted(workers, 'worker')}; "
        f"runs in {Path(out) / 'runs'}")
    failures: list[tuple[GridEntry, BaseException]] = []
    if not todo:
        return failures
    total = profile.total_steps * len(todo)
    bar = None
    if progress:
        bar = tqdm(total=total, unit="step", unit_scale=True, desc=f"grid {profile.name}", dynamic_ncols=True,
                   file=sys.stderr)
    finished: list[str] = []
    start = time.perf_counter()

    def tick() -> None:
        if bar is not None:
            done = sum(min(steps_done(out, e), profile.total_steps) for e in todo)
            bar.n = done
            bar.set_postfix_str(f"runs {len(finished)}/{len(todo)}", refresh=False)
            bar.refresh()

    def on_done(entry: GridEntry, result: dict[str, Any] | None, error: BaseException | None) -> None:
        elapsed = (time.perf_counter() - start) / 60
        if error is not None:
            failures.append((entry, error))
            msg = f"FAILED {entry.name}: {type(error).__name__}: {error}"
        elif result["status"] == "busy":
            msg = f"skipped {entry.name}: {result['reason']}"
        else:
            finished.append(entry.name)
            msg = (f"done {entry.name}: success_rate {result['success_rate']:.3f}, mean_return "
                   f"{result['mean_return']:.1f} ({len(finished)}/{len(todo)} after {elapsed:.1f} min)")
        (bar.write if bar is not None else say)(msg)

    try:
        if backend == "local":
            run_local(todo, profile, out, workers, on_done, tick)
        else:
            run_ray(todo, profile, out, workers, on_done, tick, address=address)
    finally:
        if bar is not None:
            bar.close()
    return failures


def grid_status(entries: list[GridEntry], profile, out: str) -> str:
    """Where each run of the grid stands, read from its folder; writes nothing, so it is safe to call
    while the grid trains."""

    lines, counts = [], {"done": 0, "partial": 0, "new": 0}
    width = max(len(e.name) for e in entries)
    for e in entries:
        state = status(out, e, profile)
        counts[state] += 1
        if state == "done":
            result = json.loads((run_dir(out, e) / EVAL_FILE).read_text())
            detail = (f"finished     held-out success {result['success_rate']:.3f}, "
                      f"mean return {result['mean_return']:.1f}")
        elif state == "partial":
            steps = steps_done(out, e)
            detail = (f"in progress  {steps:,} of {profile.total_steps:,} steps "
                      f"({100 * steps / profile.total_steps:.0f}%)")
        else:
            detail = "not started"
        lines.append(f"{e.name:<{width}}  {detail}")
    head = (f"reproduce {profile.name}: {counted(len(entries), 'run')} in {Path(out) / 'runs'}: "
            f"{counts['done']} finished, {counts['partial']} in progress, {counts['new']} not started")
    return "\n".join([head, *lines])




def record_invocation(out: str, settings: dict[str, Any]) -> None:
    """Append this invocation (time, settings, commit, command line) to OUT/history.jsonl, for the report."""


    Path(out).mkdir(parents=True, exist_ok=True)
    line = {"time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), **settings,
            "commit": git_commit()}
    with open_append(Path(out) / HISTORY_FILE) as f:  # one short append per invocation: a log, not a result
        f.write(json.dumps(line) + "\n")


def reproduce(profile_name: str, out: str, backend: str = "local", workers: int | None = None,
              address: str | None = None, results: str | None = None, pretrained: str | None = None,
              stage: str = "all",
              scenarios=None, algos=None, seeds=None, progress: bool = True, command: str | None = None) -> int:
    """The whole of ``swarmtrack reproduce``; ``command`` is the command line to record (None: the API)."""

    profile = get_profile(profile_name)
    if backend not in BACKENDS:
        raise SwarmtrackError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    if stage not in STAGES:
        raise SwarmtrackError(f"unknown stage {stage!r}; known: {', '.join(STAGES)}")
    if workers is not None and workers < 1:
        raise SwarmtrackError(f"--workers must be a positive integer, got {workers}")
    if address and backend != "ray":
        raise SwarmtrackError("--address applies to the ray backend")
    entries = select(profile.entries(), scenarios, algos, seeds)
    if stage == "status":
        print(grid_status(entries, profile, out))
        return 0
    workers = workers or max(1, min(os.cpu_count() or 1, len(entries)))
    record_invocation(out, {"profile": profile_name, "stage": stage, "backend": backend, "workers": workers,
                            "scenarios": scenarios, "algos": algos, "seeds": seeds, "command": command})
    failures = []
    if stage in ("all", "train"):
        failures = train_grid(entries, profile, out, backend, workers, address, progress)
        for entry, error in failures:
            print(f"swarmtrack: run {entry.name} failed:", file=sys.stderr)
            traceback.print_exception(error, file=sys.stderr)
    if stage in ("all", "aggregate"):

        written = aggregate(profile, out, results or str(Path(out) / "results"),
                            pretrained or str(Path(out) / "pretrained"))
        folders = sorted({str(p.parent) for p in written})
        report = next((p for p in written if p.name == "REPORT.md"), None)
        print(f"wrote {len(written)} files in {', '.join(folders)}" + (f"; start with {report}" if report else ""))
    return 1 if failures else 0
