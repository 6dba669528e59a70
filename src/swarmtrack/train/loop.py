"""The experiment loop every learner shares: collect episodes, update, evaluate, log, checkpoint, resume.

A run folder holds ``config.yaml`` (every setting, the package version and git commit),
``metrics.csv``, TensorBoard events under ``tb/`` and ``checkpoints/``. ``Run.create`` starts one,
``Run.resume`` continues one from its last checkpoint with networks, optimisers, temperature,
counters, random states and (unless ``save_buffer`` was off) the replay buffer, so a resumed run
continues where the killed one stood.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from tqdm import tqdm

from ..algos import algo_entry
from ..algos.base import EnvSpec, Learner
from ..env.config import EnvConfig, make_config, ser_weight
from ..env.core import VectorTrackingEnv
from ..env.observations import ObsLayout
from ..errors import SwarmtrackError
from ..eval.evaluate import run_episodes
from ..io import atomic_write_bytes, check_writable, open_append, provenance
from ..layout import (
    BUFFER_FILE,
    CHECKPOINTS_DIR,
    CONFIG_FILE,
    LOCK_FILE,
    METRICS_FILE,
    RESUMES_FILE,
    TB_DIR,
    VALIDATION_SEED,
)
from ..nn.features import MEMORY_FEATURES
from .buffer import EpisodeBuffer
from .checkpoint import checkpoint_steps, latest_checkpoint, load_state, save_checkpoint
from .config import TrainConfig, build, split_overrides
from .finetune import describe_source, warm_start
from .logger import RunLogger
from .rollout import collect_episodes

TRAIN_WINDOW = 80  # episodes in the training success window (the paper's)

# Settings added to the learner configs after runs were saved without them: a config.yaml that lacks
# one was trained with this value (the behaviour before the setting existed), whatever today's default.
LEGACY_ALGO_SETTINGS = {"obs_frame": "world", "reward_scale": 1.0, "target_memory": False, "credit": "team",
                        "encoder": "slots", "state_encoder": "flat", "critic_input": "state"}
LEGACY_TRAIN_SETTINGS = {"relabel_ser": False}
OFF_POLICY_SETTINGS = frozenset({"batch_size", "buffer_size", "updates_per_episode", "relabel_ser"})  # replay only
BOOKKEEPING_SETTINGS = frozenset({"total_steps", "eval_interval", "eval_episodes", "checkpoint_interval",
                                  "keep_checkpoints", "save_buffer", "threads"})


class RunBusyError(SwarmtrackError):
    """Another live process is training this run folder."""


def lock_run_dir(run_dir: Path):
    """Hold RUN_DIR/.lock for the life of this process (or until the returned file is closed), so that a
    second process cannot train the same folder at once and interleave its checkpoints and metrics.

    A POSIX record lock: it is per process (the same process may reopen its own run) and released by the
    OS however the holder ends, SIGKILL included, so a stale lock never blocks a resume."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no guard
        return None
    check_writable(Path(run_dir) / LOCK_FILE)  # a link here would have its target's contents replaced
    fd = os.open(Path(run_dir) / LOCK_FILE, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    handle = open(fd, "a+")  # noqa: SIM115 (held open: the lock lives as long as it)
    try:
        fcntl.lockf(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or "?"
        handle.close()
        raise RunBusyError(f"{run_dir} is being trained by another process (pid {holder}); "
                           "wait for it or stop it first") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"{os.getpid()}\n")
    handle.flush()
    return handle


@dataclass
class RunSpec:
    """What a run is: enough to rebuild it from config.yaml."""

    algo: str
    scenario: str
    seed: int
    env_overrides: dict[str, Any]
    algo_config: Any
    train: TrainConfig
    init_from: dict[str, Any] | None = None
    """Where the starting weights come from, for a fine-tuned run (finetune.py); None: the seed's."""

    @property
    def env_config(self) -> EnvConfig:
        return make_config(self.scenario, **self.env_overrides)

    @property
    def training_env_config(self) -> EnvConfig:
        """The environment the learner collects its episodes in: ``env_config`` with the training
        reward's safe distance, if ``train.reward_safe_distance`` sets one (only the reward differs)."""
        reach = self.train.reward_safe_distance
        if reach is None:
            return self.env_config
        try:
            return self.env_config.replace(safe_distance=reach)
        except SwarmtrackError as exc:
            raise SwarmtrackError(f"train.reward_safe_distance={reach:g}: {exc}") from None

    def to_yaml(self) -> str:
        record = {"algo": self.algo, "scenario": self.scenario, "seed": self.seed,
                  "env_overrides": self.env_overrides, "env": self.env_config.to_dict(),
                  "algo_config": dataclasses.asdict(self.algo_config), "train": self.train_record(),
                  "provenance": provenance()}
        if self.init_from is not None:
            record["init_from"] = self.init_from
        return yaml.safe_dump(record, sort_keys=False)

    def train_record(self) -> dict[str, Any]:
        """The training settings config.yaml records: all but the replay settings an on-policy learner
        never reads."""
        record = dataclasses.asdict(self.train)
        if not algo_entry(self.algo).learner.off_policy:
            record = {k: v for k, v in record.items() if k not in OFF_POLICY_SETTINGS}
        return record

    def differences(self, other: RunSpec) -> dict[str, Any]:
        """This run's learner and training settings that differ from ``other``'s (values of this one),
        leaving out the budget, bookkeeping (evaluation, checkpoints, threads) and, for an on-policy
        learner, the replay settings it never reads."""
        ours = {**dataclasses.asdict(self.algo_config), **dataclasses.asdict(self.train)}
        theirs = {**dataclasses.asdict(other.algo_config), **dataclasses.asdict(other.train)}
        on_policy = not algo_entry(self.algo).learner.off_policy
        unread = BOOKKEEPING_SETTINGS | (OFF_POLICY_SETTINGS if on_policy else frozenset())
        return {k: v for k, v in ours.items() if k not in unread and theirs.get(k) != v}

    def settings_name(self) -> str:
        """Which registry settings this run used: the learner's defaults, its paper settings, or custom."""
        learner, _, variant = self.algo.replace("-paper", "").partition("-")  # fmasac, no-ser
        base = "-".join(filter(None, (learner, variant)))
        for name in (base, "-".join(filter(None, (learner, "paper", variant)))):
            try:
                reference = RunSpec.from_settings(name, self.scenario, self.seed, {})
            except ValueError:
                continue
            if not self.differences(reference):
                return "paper" if "-paper" in name else "defaults"
        return "custom"

    @classmethod
    def from_settings(cls, algo: str, scenario: str, seed: int, settings: dict[str, Any],
                      total_steps: int | None = None, init_from: dict[str, Any] | None = None,
                      learner_settings: dict[str, Any] | None = None) -> RunSpec:
        """The run's settings: the registry entry's, then ``learner_settings`` (a fine-tuned run's source
        learner config), then ``settings`` (``--set``)."""
        entry = algo_entry(algo)
        over = split_overrides(settings, entry.config)
        unread = sorted(set(over.train) & OFF_POLICY_SETTINGS) if not entry.learner.off_policy else []
        if unread:
            raise SwarmtrackError(f"{algo} learns from fresh episodes, not a replay buffer: it does not read "
                                  f"{', '.join(unread)}")
        algo_cfg = build(entry.config, {**entry.overrides, **(learner_settings or {}), **over.algo})
        train_values = {**entry.train_overrides, **over.train}
        if total_steps is not None and "total_steps" in over.train:
            raise SwarmtrackError("the budget is given twice (--steps and total_steps); give one of them")
        if total_steps is not None:
            train_values["total_steps"] = total_steps
        train_cfg = build(TrainConfig, train_values)
        make_config(scenario, **over.env)  # validate now, before anything is written
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise SwarmtrackError(f"seed must be an integer in [0, 2**63), got {seed!r}")
        spec = cls(algo, scenario, seed, over.env, algo_cfg, train_cfg, init_from)
        check_memory(spec, spec.training_env_config)  # also checks the training reward's safe distance
        return spec

    @classmethod
    def fine_tuned(cls, source: str | Path, settings: dict[str, Any], algo: str | None = None,
                   scenario: str | None = None, seed: int = 0, total_steps: int | None = None) -> RunSpec:
        """The spec of a run fine-tuned from ``source`` (finetune.py): the source's learner and learner
        settings (``algo``, if given, must name the same learner), its scenario and environment overrides
        unless ``scenario`` names another, then ``settings`` (``--set``) on top; the training settings are
        the registry's, as for any new run."""
        record = describe_source(source)
        trained = cls.load(record["run"])
        algo = algo or trained.algo
        if algo_entry(algo).learner is not algo_entry(trained.algo).learner:
            raise SwarmtrackError(f"--init-from {source}: that run trained {trained.algo}, whose weights {algo} "
                                  "cannot use")
        env_settings = dict(trained.env_overrides) if scenario is None else {}
        return cls.from_settings(algo, scenario or trained.scenario, seed, {**env_settings, **settings}, total_steps,
                                 init_from=record, learner_settings=dataclasses.asdict(trained.algo_config))

    @classmethod
    def load(cls, run_dir: Path) -> RunSpec:
        path = Path(run_dir) / CONFIG_FILE
        if not path.exists():
            raise SwarmtrackError(f"{run_dir} is not a run folder (no config.yaml)")
        try:
            record = yaml.safe_load(path.read_text())
            entry = algo_entry(record["algo"])
            check_record(path, record, entry.config)
            return cls(record["algo"], record["scenario"], int(record["seed"]), dict(record["env_overrides"] or {}),
                       build(entry.config, _with_legacy(entry.config, record["algo_config"], LEGACY_ALGO_SETTINGS)),
                       build(TrainConfig, _with_legacy(TrainConfig, record["train"], LEGACY_TRAIN_SETTINGS)),
                       record.get("init_from"))
        except (KeyError, TypeError, yaml.YAMLError) as exc:
            raise SwarmtrackError(f"{path}: not a valid run config ({exc})") from None


CONFIG_SECTIONS = frozenset({"algo", "scenario", "seed", "env_overrides", "env", "algo_config", "train", "provenance",
                             "init_from"})


def check_record(path: Path, record: dict[str, Any], algo_config: type) -> None:
    """Refuse a config.yaml with keys no run writes (a typo, or an edit that would be silently ignored)."""
    for section, known in ((None, CONFIG_SECTIONS), ("algo_config", {f.name for f in dataclasses.fields(algo_config)}),
                           ("train", {f.name for f in dataclasses.fields(TrainConfig)})):
        values = record if section is None else record[section]
        unknown = sorted(set(values) - set(known))
        if unknown:
            where = "at the top" if section is None else f"in {section}"
            raise SwarmtrackError(f"{path}: unknown key {unknown[0]!r} {where}; a run's config.yaml holds only what "
                                  "the run was started with")


def _with_legacy(config_type: type, saved: dict[str, Any], legacy: dict[str, Any]) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(config_type)}
    return {**{k: v for k, v in legacy.items() if k in names}, **saved}


def env_spec(cfg: EnvConfig) -> EnvSpec:
    probe = VectorTrackingEnv(cfg, num_envs=1)
    return EnvSpec(cfg.n_uavs, cfg.n_actions, probe.obs_dim, probe.state_dim, cfg.episode_limit, cfg.n_targets, cfg)


def make_learner(spec: RunSpec, env: EnvConfig | None = None) -> Learner:
    """The run's learner, built for its own environment or for ``env`` (acting elsewhere)."""
    entry = algo_entry(spec.algo)
    learner = entry.learner(env_spec(spec.env_config if env is None else env), spec.algo_config, seed=spec.seed)
    learner.name = spec.algo
    return learner


MAX_THREADS = 256


def memory_needed(spec: RunSpec, env: EnvConfig) -> dict[str, int]:
    """Bytes the run's largest arrays take (float32): the replay buffer (off-policy), one rollout of
    fresh episodes with its network inputs, and the networks with their optimiser and target copies."""
    layout = ObsLayout.of(env)
    n, T, B, H = env.n_uavs, env.episode_limit, spec.train.num_envs, spec.algo_config.hidden_dim
    per_episode = 4 * (T + 1) * (n * layout.obs_dim + layout.state_dim + 3 * n + 2)
    inputs = layout.obs_dim + MEMORY_FEATURES * env.n_targets + env.n_actions + n  # featurised, memory included
    out = {"rollout": B * per_episode + 4 * B * (T + 1) * n * (inputs + 4 * H),
           "networks": 16 * 8 * (3 * (2 * H * H) + H * (inputs + env.n_actions + layout.state_dim))}
    if algo_entry(spec.algo).learner.off_policy:
        out["replay buffer"] = spec.train.buffer_size * per_episode
    return out


def check_memory(spec: RunSpec, env: EnvConfig) -> None:
    """Refuse, before anything is allocated or written, settings that would not fit this machine."""
    if spec.train.threads > MAX_THREADS:
        raise SwarmtrackError(f"threads must be at most {MAX_THREADS}, got {spec.train.threads}")
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: no guard
        return
    need = memory_needed(spec, env)
    if sum(need.values()) > 0.8 * total:
        parts = ", ".join(f"{k} {v / 2**30:,.1f} GiB" for k, v in need.items())
        raise SwarmtrackError(f"these settings need about {sum(need.values()) / 2**30:,.1f} GiB ({parts}); "
                              f"this machine has {total / 2**30:,.1f} GiB. Lower buffer_size, num_envs, "
                              "episode_limit, hidden_dim or the swarm's size")


# what loading a checkpoint into learners and counters of another shape raises
CHECKPOINT_MISMATCH = (KeyError, TypeError, RuntimeError, AttributeError, IndexError)


def checkpoint_mismatch(ckpt: Path, run_dir: Path, exc: BaseException) -> SwarmtrackError:
    """The one-line error for a checkpoint that does not fit its run's config.yaml."""
    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return SwarmtrackError(f"{ckpt} does not fit {Path(run_dir) / 'config.yaml'} (edited, or another run's?): "
                           f"{message}")


def load_learner_state(learner: Any, state: dict[str, Any], ckpt: Path, actor_only: bool = False) -> None:
    """Load a checkpoint's learner state, refusing non-finite weights (a corrupted or diverged file)."""
    learner_state = state["learner"]
    if actor_only:
        learner.actor.load_state_dict(learner_state["actor"])
    else:
        learner.load_state_dict(learner_state)
    for name, net in learner.networks.items():
        if any(not torch.isfinite(p).all() for p in net.state_dict().values() if torch.is_tensor(p)):
            raise SwarmtrackError(f"{ckpt} has non-finite weights in {name} (corrupted, or training diverged)")


def same_sizes(a: EnvConfig, b: EnvConfig) -> bool:
    return (a.n_uavs, a.n_targets, a.n_actions) == (b.n_uavs, b.n_targets, b.n_actions)


def check_portable(spec: RunSpec, env: EnvConfig, where: str) -> None:
    """Raise ValueError unless the run's actor can act in ``env``: the same sizes, or an entity-set actor
    (one for all UAVs) and the same action set."""
    trained = spec.env_config
    if same_sizes(trained, env):
        return
    cfg = spec.algo_config
    why = None
    if getattr(cfg, "encoder", "slots") != "sets":
        why = "its networks have fixed input slots (encoder=slots; train with --set encoder=sets for any size)"
    elif cfg.separate_actors:
        why = "it has one actor per UAV (separate_actors)"
    elif trained.n_actions != env.n_actions:
        why = f"it chooses among {trained.n_actions} actions, not {env.n_actions}"
    if why:
        on = f"{spec.scenario}{' with overrides' if spec.env_overrides else ''}"
        raise SwarmtrackError(f"the policy in {where} was trained with {trained.n_uavs} UAVs, {trained.n_targets} "
                              f"targets and {trained.n_actions} actions ({on}); it cannot act with {env.n_uavs} UAVs, "
                              f"{env.n_targets} targets and {env.n_actions} actions: {why}")


class Run:
    """One training run in a folder."""

    def __init__(self, run_dir: Path, spec: RunSpec):
        self.dir, self.spec = Path(run_dir), spec
        cfg, tc = spec.env_config, spec.train
        torch.set_num_threads(tc.threads)
        self.learner = make_learner(spec)
        es = env_spec(cfg)
        self.env = VectorTrackingEnv(spec.training_env_config, num_envs=tc.num_envs, seed=spec.seed,
                                     seed_domain="train")
        self.buffer = EpisodeBuffer(tc.buffer_size, cfg.episode_limit, es.n_agents, es.obs_dim, es.state_dim)
        self.rng = np.random.default_rng(spec.seed)
        self.policy = self.learner.policy(deterministic=False, seed=spec.seed + 1)
        self.env_steps = self.episodes = 0
        self.update_credit = 0.0  # fractional updates owed (updates_per_episode * episodes)
        self.wall_time = 0.0  # training seconds so far, across resumes
        self.window: list[tuple[float, float]] = []  # (return, success) of the last training episodes
        self.last_losses: dict[str, float] = {}
        self.last_eval: dict[str, Any] = {}
        self.next_eval = tc.eval_interval
        self.next_checkpoint = tc.checkpoint_interval
        self.lock = None  # RUN_DIR/.lock, held while this process trains the folder
        self.allow_inexact = False  # resume even though the checkpoint's replay buffer is lost
        self.inexact: str | None = None  # why this resume does not continue exactly, if it does not

    # ------------------------------------------------------------------ create / resume
    @classmethod
    def create(cls, run_dir: Path, spec: RunSpec) -> Run:
        run_dir = Path(run_dir)
        if (run_dir / CONFIG_FILE).exists() or (run_dir / CHECKPOINTS_DIR).exists():
            raise SwarmtrackError(f"{run_dir} already holds a run; continue it with --resume {run_dir}")
        stale = [name for name in (METRICS_FILE, RESUMES_FILE, TB_DIR) if (run_dir / name).exists()]
        if stale:
            raise SwarmtrackError(f"{run_dir} holds {', '.join(stale)} of some other run; give an empty or new folder")
        existed = run_dir.exists()
        run_dir.mkdir(parents=True, exist_ok=True)
        had_lock = (run_dir / LOCK_FILE).exists()
        lock = lock_run_dir(run_dir)
        if (run_dir / CONFIG_FILE).exists():  # another process created it between the check and the lock
            raise SwarmtrackError(f"{run_dir} already holds a run; continue it with --resume {run_dir}")

        def abandon() -> None:  # a failed start leaves nothing behind: no run to block a retry, no folder
            lock.close()
            if not had_lock:
                (run_dir / LOCK_FILE).unlink(missing_ok=True)
            if not existed and not any(run_dir.iterdir()):
                run_dir.rmdir()

        try:  # build everything before config.yaml is written
            run = cls(run_dir, spec)
            run.start_from_source()
        except (MemoryError, RuntimeError, OverflowError) as exc:
            abandon()
            raise SwarmtrackError(f"cannot start a run with these settings: {str(exc).splitlines()[0]}") from None
        except ValueError:
            abandon()
            raise
        atomic_write_bytes(run_dir / CONFIG_FILE, run.spec.to_yaml().encode())
        run.lock, run.logger = lock, RunLogger(run_dir)
        return run

    @classmethod
    def resume(cls, run_dir: Path, total_steps: int | None = None, allow_inexact: bool = False) -> Run:
        """Continue a run from its latest checkpoint; ``total_steps`` extends it (or sets a new end not
        below the steps already done), which config.yaml and resumes.jsonl then record. A checkpoint
        that has lost its replay buffer is refused unless ``allow_inexact``: the run would continue
        with an empty buffer, not as the uninterrupted run would (resumes.jsonl then says so)."""
        spec = RunSpec.load(run_dir)
        lock = lock_run_dir(run_dir)
        check_writable(Path(run_dir) / RESUMES_FILE)  # before anything is written, as every file below
        extend = total_steps is not None and total_steps != spec.train.total_steps
        if extend:  # checked now, written only once the checkpoint and logs have loaded
            spec = cls.extended(run_dir, spec, total_steps)
        run = cls(run_dir, spec)
        run.lock, run.allow_inexact = lock, allow_inexact
        ckpt = latest_checkpoint(run_dir)
        if ckpt is None:  # killed before the first checkpoint: start over in the same folder
            run.start_from_source()
        else:
            run.load(ckpt)
        run.logger = RunLogger(run_dir, resume_steps=run.env_steps)
        if extend:
            cls.write_total_steps(run_dir, total_steps)
        if ckpt is not None:
            run.record_resume()
        return run

    @staticmethod
    def extended(run_dir: Path, spec: RunSpec, total_steps: int) -> RunSpec:
        """The spec with its end at ``total_steps``, which must not be below the steps already done."""
        if isinstance(total_steps, bool) or not isinstance(total_steps, int) or total_steps < 1:
            raise SwarmtrackError(f"--steps must be a positive integer, got {total_steps!r}")
        ckpt = latest_checkpoint(run_dir)
        done = checkpoint_steps(ckpt) if ckpt is not None else 0
        if total_steps < done:
            raise SwarmtrackError(f"{run_dir} has already trained {done} steps; --steps {total_steps} would end it "
                                  "before that (a run is extended, never cut back)")
        return dataclasses.replace(spec, train=dataclasses.replace(spec.train, total_steps=total_steps))

    @staticmethod
    def write_total_steps(run_dir: Path, total_steps: int) -> None:
        """Set the run's end in config.yaml (only that value changes; the file keeps the commit that
        started the run)."""
        path = Path(run_dir) / CONFIG_FILE
        record = yaml.safe_load(path.read_text())
        record["train"]["total_steps"] = total_steps
        atomic_write_bytes(path, yaml.safe_dump(record, sort_keys=False).encode())

    def start_from_source(self) -> None:
        """A fine-tuned run's starting weights (finetune.py); which networks were copied goes into the
        spec (config.yaml), and a restart must copy the same ones."""
        if self.spec.init_from is None:
            return
        copied = warm_start(self.learner, self.spec.init_from)
        recorded = self.spec.init_from.get("copied")
        if recorded is not None and recorded != copied:
            raise SwarmtrackError(f"init_from: {self.spec.init_from['run']} no longer gives the networks this run "
                                  f"recorded ({', '.join(recorded)})")
        self.spec = dataclasses.replace(self.spec, init_from={**self.spec.init_from, "copied": copied})

    def close(self) -> None:
        """Close the logs and let another process take the folder (as the end of this process would)."""
        self.logger.close()
        if self.lock is not None:
            self.lock.close()
            self.lock = None

    def record_resume(self) -> None:
        """Append (time, step, commit) to resumes.jsonl: config.yaml names the commit that started the
        run, this names each one that continued it."""

        line = {"time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "env_steps": self.env_steps, "total_steps": self.spec.train.total_steps,
                "commit": provenance()["commit"]}
        if self.inexact:
            line["inexact"] = self.inexact
        with open_append(self.dir / RESUMES_FILE) as f:
            f.write(json.dumps(line) + "\n")

    def state(self) -> dict[str, Any]:
        return {"learner": self.learner.state_dict(), "env_steps": self.env_steps, "episodes": self.episodes,
                "update_credit": self.update_credit, "wall_time": self.wall_time,
                "window": [list(w) for w in self.window], "next_eval": self.next_eval,
                "next_checkpoint": self.next_checkpoint, "numpy_rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "policy_rng": self.policy.generator.get_state(),
                "env_episode_index": torch.from_numpy(self.env.episode_index.copy()),
                "buffer_saved": self.spec.train.save_buffer and self.learner.off_policy,
                "buffer_size": self.buffer.size}

    def load(self, ckpt: Path) -> None:
        s = load_state(ckpt)
        try:
            self._restore(ckpt, s)
        except CHECKPOINT_MISMATCH as exc:
            raise checkpoint_mismatch(ckpt, self.dir, exc) from None

    def _restore(self, ckpt: Path, s: dict[str, Any]) -> None:
        load_learner_state(self.learner, s, ckpt)
        self.env_steps, self.episodes = int(s["env_steps"]), int(s["episodes"])
        self.update_credit, self.wall_time = float(s["update_credit"]), float(s["wall_time"])
        self.window = [tuple(w) for w in s["window"]]
        self.next_eval, self.next_checkpoint = int(s["next_eval"]), int(s["next_checkpoint"])
        self.rng.bit_generator.state = s["numpy_rng"]
        torch.set_rng_state(s["torch_rng"])
        self.policy.generator.set_state(s["policy_rng"])
        self.env.episode_index[:] = s["env_episode_index"].numpy()
        if s["buffer_saved"] and (ckpt / BUFFER_FILE).exists():
            self.buffer.load(ckpt / BUFFER_FILE)
        elif self.learner.off_policy and self.env_steps < self.spec.train.total_steps:

            if s["buffer_saved"] and not self.allow_inexact:
                raise SwarmtrackError(f"{ckpt} has lost its replay buffer ({BUFFER_FILE}): the run would continue "
                                      "with an empty one, not as the uninterrupted run would; give --allow-inexact "
                                      "to resume so anyway (resumes.jsonl records it)")
            why = "was saved without it (save_buffer=false)" if not s["buffer_saved"] else f"has lost {BUFFER_FILE}"
            self.inexact = f"empty replay buffer: the checkpoint {why}"
            print(f"warning: {ckpt} {why}: training continues with an empty replay buffer, so not exactly as an "
                  "uninterrupted run would", file=sys.stderr)

    def checkpoint(self) -> Path:
        tc = self.spec.train
        replay = tc.save_buffer and self.learner.off_policy  # an on-policy learner's buffer stays empty
        return save_checkpoint(self.dir, self.env_steps, self.state(), self.buffer if replay else None,
                               keep=tc.keep_checkpoints)

    # ------------------------------------------------------------------ the loop
    def train(self, progress: bool = True) -> None:
        tc = self.spec.train
        T = self.spec.env_config.episode_limit
        bar = None
        if progress:
            # one bar tick per rollout; the bar ends where the loop does (the first whole rollout at or past
            # total_steps); tqdm's rate is the one speed shown (wall time, evaluations included)
            bar = tqdm(total=self.final_steps, initial=self.env_steps, unit="step", unit_scale=True,
                       desc=f"{self.spec.algo} {self.spec.scenario} seed {self.spec.seed}", dynamic_ncols=True)
        try:
            while self.env_steps < tc.total_steps:
                start = time.perf_counter()
                self._iteration()
                self.wall_time += time.perf_counter() - start
                if bar is not None:
                    bar.update(tc.num_envs * T)
                    bar.set_postfix(self._postfix(), refresh=False)
                if self.env_steps >= self.next_eval or self.env_steps >= tc.total_steps:
                    self.evaluate_and_log()
                    while self.next_eval <= self.env_steps:
                        self.next_eval += tc.eval_interval
                if self.env_steps >= self.next_checkpoint or self.env_steps >= tc.total_steps:
                    while self.next_checkpoint <= self.env_steps:  # advanced first: the checkpoint saves it
                        self.next_checkpoint += tc.checkpoint_interval
                    self.checkpoint()
        finally:
            if bar is not None:
                bar.close()
            self.logger.close()

    def _iteration(self) -> None:
        tc = self.spec.train
        cfg = self.spec.env_config
        kappa = np.array([ser_weight(self.episodes + b, cfg) if tc.use_ser else 0.0 for b in range(tc.num_envs)])
        episodes, metrics = collect_episodes(self.env, self.policy, kappa, tc.reward_pair_weight)
        self.episodes += tc.num_envs
        self.env_steps += tc.num_envs * cfg.episode_limit
        success = metrics.success.mean(axis=1)
        self.window = (self.window + list(zip(metrics.returns.tolist(), success.tolist(), strict=True)))
        self.window = self.window[-TRAIN_WINDOW:]
        if not self.learner.off_policy:  # on-policy: learn from the fresh episodes, then drop them
            self.last_losses = self.learner.update({k: torch.from_numpy(v) for k, v in episodes.items()})
        else:
            self.buffer.add(episodes)
            self._off_policy_updates()
        self.learner.on_episodes(self.episodes)

    def _off_policy_updates(self) -> None:
        tc = self.spec.train
        if self.buffer.size >= tc.batch_size:
            kappa = None
            if tc.relabel_ser:  # the weight the next episode would be collected with
                kappa = ser_weight(self.episodes, self.spec.env_config) if tc.use_ser else 0.0
            self.update_credit += tc.updates_per_episode * tc.num_envs
            while self.update_credit >= 1.0:
                self.last_losses = self.learner.update(self.buffer.sample(tc.batch_size, self.rng, kappa))
                self.update_credit -= 1.0

    @property
    def rollout_steps(self) -> int:
        return self.spec.train.num_envs * self.spec.env_config.episode_limit

    @property
    def final_steps(self) -> int:
        """Where training stops: whole rollouts, so the first multiple of a rollout at or past total_steps."""
        left = max(self.spec.train.total_steps - self.env_steps, 0)
        return self.env_steps + -(-left // self.rollout_steps) * self.rollout_steps

    @property
    def first_update_steps(self) -> int:
        """Environment steps before the first gradient step: a full minibatch of episodes in the buffer
        (off-policy), or the first rollout (on-policy)."""
        if not self.learner.off_policy:
            return self.rollout_steps
        episodes = -(-self.spec.train.batch_size // self.spec.train.num_envs) * self.spec.train.num_envs
        return episodes * self.spec.env_config.episode_limit

    def _postfix(self) -> dict[str, str]:
        post = {}
        if self.window:  # the last training episodes (exploring); eval_* are the held-out greedy ones
            ret, suc = np.mean(self.window, axis=0)
            post.update(train_success=f"{suc:.2f}", train_ret=f"{ret:.0f}")
        if self.last_eval:
            post.update(eval_success=f"{self.last_eval['success_rate']:.2f}")
        if "alpha" in self.last_losses:
            post["alpha"] = f"{self.last_losses['alpha']:.3f}"
        return post

    def evaluate_and_log(self) -> dict[str, Any]:
        tc = self.spec.train
        m = run_episodes(self.learner.policy(deterministic=True), self.spec.env_config, episodes=tc.eval_episodes,
                         seed=VALIDATION_SEED)
        window = np.mean(self.window, axis=0) if self.window else (float("nan"), float("nan"))
        row = {"env_steps": self.env_steps, "episodes": self.episodes, "wall_time": round(self.wall_time, 2),
               "mean_return": float(m.returns.mean()), "success_rate": m.success_rate,
               "tracked_targets": float(m.tracked_targets.mean()),
               "mean_uav_target_distance": m.mean_uav_target_distance,
               "mean_uav_uav_distance": m.mean_uav_uav_distance,
               "train_return": float(window[0]), "train_success_rate": float(window[1]),
               **{k: v for k, v in self.last_losses.items() if k in ("alpha", "entropy") or k.startswith("losses/")}}
        self.logger.row(row)
        # the last update's other statistics (gradient norms, value scales, clip fraction): TensorBoard only
        diagnostics = {f"update/{k.replace('/', '_')}": v for k, v in self.last_losses.items() if k not in row}
        if diagnostics:
            self.logger.scalars(diagnostics, self.env_steps)
        self.last_eval = row
        return row
