"""Throughput benchmark: agent-steps per second of the batched core and the PettingZoo wrapper, with peers.

What is measured: ``agent_steps_per_s = env steps * n_agents / wall seconds``, with observations and
rewards included (every ``step`` of every simulator here computes them). Episodes are 100 steps long
and the reset that starts each new episode is inside the timed window, since running episodes needs it.

Contenders, side by side in one run (interleaved: each of ours, then its peer, back to back):

* ``core``: ``swarmtrack.env.vector_env`` for every (scenario, num_envs);
* ``wrapper``: ``swarmtrack.env.pettingzoo_env.parallel_env``, one env, dict actions;
* ``vmas``: VMAS ``simple_spread`` batched on the CPU under ``torch.no_grad()`` with one torch thread,
  for the same agent counts and env counts as the core (optional);
* ``mpe2``: PettingZoo MPE ``simple_spread`` (``mpe2``), one env, the same loop as our wrapper (optional).

Timing method: one long window per configuration (not best-of-k short repeats). After a warm-up (the
first calls compile numba / warm torch's allocator; a few steps and a reset, never timed) the env is
reset and stepped until ``seconds`` of wall time (``time.perf_counter``) have passed, resetting after
every 100th step. A single long window that starts at an episode boundary includes the resets at their
natural frequency (one per 100 steps), which short repeats would over- or under-sample; the price is
sensitivity to background load, so run it on a quiet machine: each row also records the window's
``cpu_seconds`` (``time.process_time``; well below ``seconds`` means the process was preempted) and
``settings`` the load average before and after the run. At least one step is always timed, so a
configuration slower than ``seconds`` per step still reports a rate (from fewer than 100 steps, and then
without a reset). Actions are pre-generated (a few distinct arrays from a seeded numpy Generator, or
dicts of Python ints for the PettingZoo loops) and cycled, so action sampling is not timed.

Threads: the core's numba kernels are serial (no ``parallel=True``), so it runs on one core whatever
numba's thread count is; torch is set to one thread for VMAS (its faster setting on small batches here),
and restored afterwards. The thread settings and ``os.cpu_count()`` are recorded in ``settings``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numba
import numpy as np
import torch

from .algos import FMASAC, FMASACConfig
from .env import make_config, vector_env
from .env.pettingzoo_env import parallel_env
from .errors import SwarmtrackError
from .io import atomic_write_json, provenance
from .tables import markdown_table
from .train.loop import env_spec

EPISODE_STEPS = 100
N_ACTION_SETS = 8  # distinct pre-generated action arrays, cycled
WARMUP_STEPS = 5
ACTION_SEED = 0
THREAD_ENV_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")

Progress = Callable[[str], Any] | None


def _say(progress: Progress, msg: str) -> None:
    if progress is not None:
        progress(msg)


def _row(what: str, scenario: str, agents: int, num_envs: int, steps: int, seconds: float,
         resets: int, cpu_seconds: float) -> dict[str, Any]:
    return {"what": what, "scenario": scenario, "agents": int(agents), "num_envs": int(num_envs),
            "agent_steps_per_s": steps * num_envs * agents / seconds if seconds > 0 else math.nan,
            "steps_timed": int(steps), "seconds": float(seconds), "resets": int(resets),
            "cpu_seconds": float(cpu_seconds)}


def _report(progress: Progress, row: dict[str, Any]) -> None:
    _say(progress, f"  {row['what']:<7} {row['scenario']:<13} n={row['agents']:<2} B={row['num_envs']:<5} "
                   f"{human(row['agent_steps_per_s']):>7} agent-steps/s "
                   f"({row['steps_timed']} steps in {row['seconds']:.2f} s)")


# ---------------------------------------------------------------------------------------------- ours
def _time_steps(step: Callable[[int], bool], reset: Callable[[], Any], seconds: float) -> tuple[int, float, int, float]:
    """The one timing loop of every env measured: ``step(s)`` (s = steps so far; True when the episode
    has ended, then ``reset()``) until ``seconds`` of wall time have passed; (steps, wall seconds,
    resets, CPU seconds)."""
    steps = resets = 0
    c0 = time.process_time()
    t0 = time.perf_counter()
    end = t0 + seconds
    while True:
        if step(steps):
            reset()
            resets += 1
        steps += 1
        now = time.perf_counter()
        if now >= end:
            return steps, now - t0, resets, time.process_time() - c0


def bench_core(scenario: str, num_envs: int, seconds: float) -> dict[str, Any]:
    """The batched core: B envs stepped at once with int64 [B, n] actions, reset when truncated."""
    env = vector_env(scenario, num_envs=num_envs, seed=0)
    n = env.n_uavs
    rng = np.random.default_rng(ACTION_SEED)
    acts = [rng.integers(0, env.n_actions, size=(num_envs, n), dtype=np.int64) for _ in range(N_ACTION_SETS)]
    k = len(acts)
    env.reset()
    for i in range(WARMUP_STEPS):  # the first call compiles (or loads) the numba kernels
        env.step(acts[i % k])
    env.reset()
    timed = _time_steps(lambda s: env.step(acts[s % k])[3][0], env.reset, seconds)
    return _row("core", scenario, n, num_envs, *timed)


def _dict_actions(agents: Sequence[str], n_actions: int) -> list[dict[str, int]]:
    rng = np.random.default_rng(ACTION_SEED)
    ints = rng.integers(0, n_actions, size=(N_ACTION_SETS, len(agents)))
    return [{a: int(ints[j, i]) for i, a in enumerate(agents)} for j in range(N_ACTION_SETS)]


def _bench_parallel_env(env: Any, what: str, scenario: str, seconds: float) -> dict[str, Any]:
    """A PettingZoo ParallelEnv, one env: dict actions, reset when ``env.agents`` is empty."""
    agents = list(env.possible_agents)
    acts = _dict_actions(agents, int(env.action_space(agents[0]).n))
    k = len(acts)
    env.reset(seed=0)
    for i in range(WARMUP_STEPS):
        env.step(acts[i % k])
    env.reset()

    def step(s: int) -> bool:
        env.step(acts[s % k])
        return not env.agents

    return _row(what, scenario, len(agents), 1, *_time_steps(step, env.reset, seconds))


def bench_wrapper(scenario: str, seconds: float) -> dict[str, Any]:
    """Our PettingZoo ParallelEnv wrapper (one env)."""
    env = parallel_env(scenario)
    try:
        return _bench_parallel_env(env, "wrapper", scenario, seconds)
    finally:
        env.close()


# --------------------------------------------------------------------------------------------- peers
def bench_mpe2(n_agents: int, seconds: float) -> dict[str, Any]:
    """PettingZoo MPE ``simple_spread`` from ``mpe2`` (one env, discrete actions, 100-step episodes)."""
    from mpe2 import simple_spread_v3

    env = simple_spread_v3.parallel_env(N=n_agents, max_cycles=EPISODE_STEPS, continuous_actions=False)
    try:
        return _bench_parallel_env(env, "mpe2", "simple_spread", seconds)
    finally:
        env.close()


def bench_vmas(n_agents: int, num_envs: int, seconds: float) -> dict[str, Any]:
    """VMAS ``simple_spread``, B envs batched on the CPU, discrete actions, reset every 100 steps.

    VMAS takes a list of n tensors, one per agent, of shape [B, 1] holding the action index (a [B]
    tensor is unsqueezed in place by ``step``, so [B, 1] is made up front). Its discrete space for
    ``simple_spread`` is Discrete(9) (3 x 3 per axis); the size is read from ``env.action_space``.
    """
    import vmas  # an optional peer (the bench extra)

    env = vmas.make_env("simple_spread", num_envs=num_envs, device="cpu", continuous_actions=False,
                        n_agents=n_agents, seed=0, max_steps=EPISODE_STEPS)
    n_actions = int(env.action_space[0].n)
    gen = torch.Generator().manual_seed(ACTION_SEED)
    acts = [[torch.randint(0, n_actions, (num_envs, 1), generator=gen) for _ in range(n_agents)]
            for _ in range(N_ACTION_SETS)]
    k = len(acts)
    with torch.no_grad():
        env.reset()
        for i in range(WARMUP_STEPS):
            env.step(acts[i % k])
        env.reset()

        def step(s: int) -> bool:  # the episode ends every EPISODE_STEPS steps, reset or not
            env.step(acts[s % k])
            return (s + 1) % EPISODE_STEPS == 0

        timed = _time_steps(step, env.reset, seconds)
    return _row("vmas", "simple_spread", n_agents, num_envs, *timed)


def _markdown_right(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    return markdown_table(header, rows, numbers_right=True)


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        return None


def _peer_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in ("numba", "torch", "vmas", "mpe2", "pettingzoo"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _thread_settings() -> dict[str, Any]:
    info: dict[str, Any] = {"cpu_count": os.cpu_count(),
                            "env": {v: os.environ.get(v) for v in THREAD_ENV_VARS}}
    try:
        info["numba_threads"] = int(numba.get_num_threads())
    except Exception:  # pragma: no cover - numba is a dependency
        info["numba_threads"] = None
    info["core_threads"] = 1  # serial numba kernels: the core uses one core whatever numba_threads is
    try:
        import threadpoolctl

        info["numpy_blas"] = [{k: d.get(k) for k in ("internal_api", "num_threads")}
                              for d in threadpoolctl.threadpool_info()]
    except ImportError:
        info["numpy_blas"] = "threadpoolctl not installed (BLAS is not used by any stepped code)"
    return info


# ------------------------------------------------------------------------------------------ the run
def run_bench(seconds: float = 2.0, env_counts: Iterable[int] = (1, 64, 1024, 8192),
              scenarios: Iterable[str] = ("3v3", "10v10"), peers: bool = True,
              progress: Progress = print) -> dict[str, Any]:
    """Measure agent-steps per second of the core, the wrapper and (if ``peers``) VMAS and mpe2.

    Args:
        seconds: wall time of each timed window (one per configuration, warm-up excluded).
        env_counts: batch sizes for the batched contenders (our core, VMAS).
        scenarios: our presets; the peers run ``simple_spread`` with the same agent counts.
        peers: also run VMAS and mpe2 when they import (skipped with a note if not installed).
        progress: called with one line per finished configuration (None: silent).

    Returns:
        ``{"provenance", "settings", "results": [row, ...], "notes": [str, ...]}``; each row has
        what, scenario, agents, num_envs, agent_steps_per_s, steps_timed, seconds (and resets,
        cpu_seconds).
    """
    if not (seconds > 0 and math.isfinite(seconds)):
        raise SwarmtrackError(f"seconds must be a positive number, got {seconds!r}")
    env_counts = [int(b) for b in env_counts]
    if not env_counts or min(env_counts) < 1:
        raise SwarmtrackError(f"env_counts must be positive integers, got {env_counts!r}")
    scenarios = list(scenarios)
    agents_of = {s: make_config(s).n_uavs for s in scenarios}
    notes: list[str] = [
        "agent_steps_per_s = env steps * agents / wall seconds; observations, rewards and the reset of "
        "each 100-step episode are inside the timed window; action sampling is not (pre-generated, cycled).",
        "timing: one window of ~`seconds` per configuration after an untimed warm-up (numba compile / load, "
        f"{WARMUP_STEPS} steps and a reset); the window starts at an episode boundary.",
        "core: numba kernels are serial, so the core is single-threaded; "
        "VMAS runs with torch.set_num_threads(1).",
    ]
    results: list[dict[str, Any]] = []
    load_before = _loadavg()

    have_vmas = have_mpe2 = False
    torch_threads: dict[str, Any] = {}
    if peers:
        try:
            import vmas  # noqa: F401
        except ImportError as e:
            notes.append(f"vmas: not installed ({e}); skipped")
        else:
            have_vmas = True
        try:
            from mpe2 import simple_spread_v3  # noqa: F401
        except ImportError as e:
            notes.append(f"mpe2: not installed ({e}); skipped")
        else:
            have_mpe2 = True
    else:
        notes.append("peers: not run (peers=False)")

    def record(row: dict[str, Any]) -> None:
        results.append(row)
        _report(progress, row)

    # Interleaved (ours, then the peer on the same agent count and batch size, back to back), so that a
    # ratio compares two windows a few seconds apart even when the machine's speed drifts.
    before = None
    if have_vmas:
        before = torch.get_num_threads()
        torch.set_num_threads(1)
        torch_threads = {"torch_threads": 1, "torch_threads_before": before}
    try:
        peer_done: set[tuple[str, int, int]] = set()
        for s in scenarios:
            n = agents_of[s]
            for b in env_counts:
                record(bench_core(s, b, seconds))
                if have_vmas and ("vmas", n, b) not in peer_done:
                    peer_done.add(("vmas", n, b))
                    record(bench_vmas(n, b, seconds))
        for s in scenarios:
            n = agents_of[s]
            record(bench_wrapper(s, seconds))
            if have_mpe2 and ("mpe2", n, 1) not in peer_done:
                peer_done.add(("mpe2", n, 1))
                record(bench_mpe2(n, seconds))
    finally:
        if before is not None:
            torch.set_num_threads(before)

    short = [f"{r['what']} n={r['agents']} B={r['num_envs']} ({r['steps_timed']} steps)" for r in results
             if r["steps_timed"] < EPISODE_STEPS]
    if short:
        notes.append(f"windows shorter than one {EPISODE_STEPS}-step episode, so no reset was timed "
                     f"(rate slightly optimistic): {', '.join(short)}")
    settings = {"seconds": float(seconds), "env_counts": env_counts, "scenarios": scenarios,
                "agents": agents_of, "peers": bool(peers), "episode_steps": EPISODE_STEPS,
                "warmup_steps": WARMUP_STEPS, "action_sets": N_ACTION_SETS, "action_seed": ACTION_SEED,
                "timing": "one window per configuration, time.perf_counter", "versions": _peer_versions(),
                "threads": {**_thread_settings(), **torch_threads},
                "loadavg_before": load_before, "loadavg_after": _loadavg()}
    return {"provenance": provenance(), "settings": settings, "results": results, "notes": notes}


# ------------------------------------------------------------------------------------------- output
def human(x: float) -> str:
    """A rate in a readable form: 3.71M, 12.5k, 812."""
    if x is None or not math.isfinite(x):
        return "n/a"
    v, suffix = x, ""
    for scale, name in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            v, suffix = x / scale, name
            break
    if abs(v) >= 100:
        return f"{v:.0f}{suffix}"
    if abs(v) >= 10:
        return f"{v:.1f}{suffix}"
    return f"{v:.2f}{suffix}" if suffix else f"{v:.1f}"


def _ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or not (b > 0) or not math.isfinite(a):
        return "n/a"
    r = a / b
    if r >= 100:
        return f"{r:.0f}x"
    return f"{r:.1f}x" if r >= 10 else f"{r:.2f}x"


def format_table(result: dict[str, Any]) -> str:
    """Two markdown tables of agent-steps/s: core vs VMAS by (agents, num_envs); wrapper vs mpe2."""
    rate: dict[tuple[str, int, int], float] = {}
    for r in result.get("results", []):
        rate[(r["what"], int(r["agents"]), int(r["num_envs"]))] = float(r["agent_steps_per_s"])

    def get(what: str, n: int, b: int) -> float | None:
        return rate.get((what, n, b))

    def cell(x: float | None) -> str:
        return "n/a" if x is None else human(x)

    peers = any(w in ("vmas", "mpe2") for (w, _, _) in rate)  # --no-peers: our columns only
    batched = sorted({(n, b) for (w, n, b) in rate if w in ("core", "vmas")})
    columns = 5 if peers else 3
    t1 = _markdown_right(["agents", "num_envs", "swarmtrack core", "VMAS simple_spread", "core/VMAS"][:columns],
                         [[str(n), str(b), cell(get("core", n, b)), cell(get("vmas", n, b)),
                           _ratio(get("core", n, b), get("vmas", n, b))][:columns] for n, b in batched])
    single = sorted({n for (w, n, _) in rate if w in ("wrapper", "mpe2")})
    t2 = _markdown_right(["agents", "swarmtrack wrapper", "mpe2 simple_spread", "wrapper/mpe2"][: columns - 1],
                         [[str(n), cell(get("wrapper", n, 1)), cell(get("mpe2", n, 1)),
                           _ratio(get("wrapper", n, 1), get("mpe2", n, 1))][: columns - 1] for n in single])
    parts = ["Agent-steps per second, batched (one CPU thread each):", "", t1, "",
             "Agent-steps per second, PettingZoo ParallelEnv, one env:", "", t2]
    notes = [n for n in result.get("notes", []) if "not installed" in n or "not run" in n]
    if notes:
        parts += ["", *[f"Note: {n}" for n in notes]]
    return "\n".join(parts) + "\n"


def bench_update(scenario: str = "3v3", repeats: int = 5, progress: Progress = print) -> list[dict[str, Any]]:
    """Seconds per FMASAC update on a paper-sized batch (64 episodes x 100 steps), fused GRU against a
    plain per-step GRUCell loop computing the same losses, back to back, one torch thread."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    spec = env_spec(make_config(scenario))
    g = torch.Generator().manual_seed(0)
    T, n, B = spec.episode_limit, spec.n_agents, 64
    batch = {"obs": torch.rand(B, T + 1, n, spec.obs_dim, generator=g) * 2 - 1,
             "state": torch.rand(B, T + 1, spec.state_dim, generator=g) * 2 - 1,
             "actions": torch.randint(0, spec.n_actions, (B, T, n), generator=g),
             "agent_reward": torch.randn(B, T, n, generator=g)}
    batch["reward"] = batch["agent_reward"].sum(-1)
    rows = []
    try:
        for impl, per_step in (("fused nn.GRU", False), ("per-step GRUCell", True)):
            learner = FMASAC(spec, FMASACConfig(per_step_gru=per_step), seed=0)
            learner.update(batch)  # warm-up
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                learner.update(batch)
                times.append(time.perf_counter() - start)
            rows.append({"what": "fmasac_update", "impl": impl, "scenario": scenario, "batch_episodes": B,
                         "episode_steps": T, "seconds_per_update": float(np.median(times)),
                         "seconds_all": times})
            _say(progress, f"  update  {impl:<17} {scenario}: {np.median(times) * 1000:.0f} ms per update")
    finally:
        torch.set_num_threads(before)
    return rows


def format_update_table(rows: Sequence[dict[str, Any]]) -> str:
    """Markdown: seconds per paper-sized update for each implementation."""
    if not rows:
        return ""
    base = rows[0]["seconds_per_update"]
    body = [[r["impl"], f"{r['seconds_per_update'] * 1000:.0f} ms", f"{r['seconds_per_update'] / base:.2f}x"]
            for r in rows]
    head = f"FMASAC update, {rows[0]['batch_episodes']} episodes x {rows[0]['episode_steps']} steps, " \
           f"{rows[0]['scenario']}, one torch thread (median of repeats):\n\n"
    return head + _markdown_right(["implementation", "time per update", "relative"], body)


def write_bench(result: dict[str, Any], path: str | os.PathLike = "results/bench.json") -> Path:
    """Write the result as JSON, atomically (temporary file + rename)."""
    return atomic_write_json(path, result)
