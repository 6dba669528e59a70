"""The `swarmtrack` command line. Every verb fails on bad input with one line and exit status 2."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import Any

import torch

from . import __version__
from .algos import ALGOS, algo_entry
from .bench import bench_update, format_table, format_update_table, run_bench, write_bench
from .env.config import SCENARIOS, EnvConfig, make_config
from .errors import SwarmtrackError
from .eval import EVAL_SEED, record_episode, run_episodes
from .eval.evaluate import evaluate_metrics
from .eval.figures import plot_test_episodes
from .experiments.profiles import PROFILES
from .experiments.reproduce import STAGES, reproduce
from .io import atomic_write_bytes, atomic_write_json, provenance, read_json
from .layout import EVAL_FILE
from .niceness import NICE_RANGE, check_niceness, run_niced
from .policies import POLICIES, make_policy
from .settings import bounds_of
from .tables import counted, fixed
from .train import Run, RunSpec, TrainConfig, load_trained_policy
from .train.config import field_docs
from .train.loop import OFF_POLICY_SETTINGS

POLICY_HELP = f"{', '.join(POLICIES)} (instead of RUN_DIR)"


class UsageError(SwarmtrackError):
    """Bad command-line input: reported as one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of argparse's usage block
        raise UsageError(f"{self.prog}: {message}")


_TRUE, _FALSE, _NONE = {"true", "yes", "on"}, {"false", "no", "off"}, {"none", "null", "~"}


def read_value(text: str) -> Any:
    """A ``--set`` value as people type it: an integer (``64``, ``1_000``), a number in any usual form
    (``3e-4``, ``1E6``, ``.5``), true/false/yes/no/on/off, none/null, or else the text itself.
    (``1`` and ``0`` stay integers here; a true-or-false setting takes them as true and false.)"""
    word = text.strip()
    if not word:
        raise UsageError("--set needs a value after '=' (write none for no value)")
    low = word.lower()
    if low in _NONE:
        return None
    if low in _TRUE or low in _FALSE:
        return low in _TRUE
    for number in (int, float):
        try:
            return number(word)
        except ValueError:
            pass
    return word


def parse_overrides(pairs: list[str] | None) -> dict[str, Any]:
    """`key=value` strings (any number after each --set) -> dict, the values read by `read_value`."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--set expects key=value, got {pair!r} (options such as a run folder go before --set)")
        out[key.strip()] = read_value(value)
    return out


def _scenario_args(p: argparse.ArgumentParser, seed_help: str = "evaluation seed (default 12345)") -> None:
    p.add_argument("--scenario", default=None, help=f"preset: {', '.join(SCENARIOS)} (default 3v3, or the run's)")
    p.add_argument("--set", dest="overrides", action="extend", nargs="+", metavar="KEY=VALUE",
                   help="override settings: one or more KEY=VALUE, e.g. --set target_motion=straight n_uavs=5"
                        " (evaluate, render, bound: environment parameters; train: also the learner's and"
                        " training settings, listed by `swarmtrack config`)")
    p.add_argument("--seed", type=int, default=None, help=seed_help)


def _policy(args):
    """(policy, env config, scenario, overrides, name) for --policy NAME or a trained RUN_DIR."""
    overrides = parse_overrides(args.overrides)
    seed = 0 if args.seed is None else args.seed
    if (args.run_dir is None) == (args.policy is None):
        raise UsageError("give either RUN_DIR or --policy NAME")
    if args.policy is not None:
        if args.stochastic:
            raise UsageError(f"--stochastic applies to trained policies; {args.policy!r} has one mode")
        scenario = args.scenario or "3v3"
        cfg = make_config(scenario, **overrides)
        return make_policy(args.policy, cfg, seed=seed), cfg, scenario, overrides, args.policy
    torch.set_num_threads(1)  # as in training and the grid's evaluations: the same numbers on any machine
    spec = RunSpec.load(args.run_dir)
    scenario = args.scenario or spec.scenario
    overrides = {**(spec.env_overrides if args.scenario is None else {}), **overrides}
    cfg = make_config(scenario, **overrides)
    _, policy = load_trained_policy(args.run_dir, deterministic=not args.stochastic, seed=seed, env=cfg)
    return policy, cfg, scenario, overrides, str(args.run_dir)


def with_settings(overrides: dict) -> str:
    """' with key=value ...' for the environment settings a command changed, as --set takes them; '' for none."""
    return " with " + " ".join(f"{key}={value}" for key, value in overrides.items()) if overrides else ""


def terms_text(terms: dict[str, float]) -> str:
    """The return's split as `evaluate` prints it, each term to one decimal (0, never -0)."""
    return ", ".join(f"{name} {fixed(terms[name], 1)}" for name in ("tracking", "collision", "boundary"))


def cmd_evaluate(args) -> int:
    if args.violins and Path(args.violins).suffix.lower() != ".png":
        raise UsageError(f"--violins must end in .png, got {args.violins!r}")
    policy, cfg, scenario, overrides, name = _policy(args)
    seed = EVAL_SEED if args.seed is None else args.seed
    default = Path(args.run_dir) / EVAL_FILE if args.run_dir else Path(EVAL_FILE)
    out = Path(args.out) if args.out else default
    if not args.out and args.run_dir and default.exists():  # keep a run's own evaluation unless told
        try:
            old = json.loads(default.read_text())
        except (OSError, ValueError):
            old = {}
        planned = {"episodes": args.episodes, "seed": seed, "deterministic": not args.stochastic,
                   "scenario": scenario, "overrides": dict(overrides)}  # checked before the episodes run
        if any(old.get(k) != v for k, v in planned.items()) and not args.force:
            raise UsageError(f"{default} holds another evaluation ({old.get('episodes')} episodes, seed "
                             f"{old.get('seed')}); give --out to write this one elsewhere, or --force to replace it")
    result, metrics = evaluate_metrics(policy, cfg, scenario=scenario, overrides=overrides, policy_name=name,
                                       episodes=args.episodes, seed=seed, deterministic=not args.stochastic,
                                       progress=sys.stderr.isatty())
    result["provenance"] = provenance()
    atomic_write_json(out, result)
    print(f"{name} on {scenario}{with_settings(overrides)} ({args.episodes} episodes, seed {seed}): "
          f"success_rate {result['success_rate']:.3f} (reachability bound {result['reachability_bound']:.3f}), "
          f"tracked_targets {result['tracked_targets']:.2f}, mean_return {result['mean_return']:.1f} "
          f"± {result['return_std']:.1f} ({terms_text(result['reward_terms'])})")
    print(f"wrote {out}")
    if args.violins:
        plot_test_episodes(metrics.traces(), cfg, args.violins, f"Figure 9: {name} on {scenario}, seed {seed}")
        print(f"wrote {args.violins}")
    return 0


def cmd_render(args) -> int:
    from .env.render import save_episode

    out = Path(args.out)
    if out.suffix.lower() not in (".png", ".gif"):
        raise UsageError(f"--out must end in .png or .gif, got {args.out!r}")
    policy, cfg, scenario, overrides, name = _policy(args)
    seed = EVAL_SEED if args.seed is None else args.seed
    history = record_episode(policy, cfg, seed=seed)
    changed = "".join(f", {k}={v}" for k, v in overrides.items())
    mode = ", sampled actions" if args.stochastic else ""
    title = f"{Path(name).name} on {scenario}{changed}: first held-out episode of seed {seed}{mode}"
    if out.suffix.lower() == ".png":  # with the tracking summary the picture's own title gives
        from .env.render import episode_distances

        near, _ = episode_distances(cfg, history)
        title += f"; a UAV has a target in sensing range in {100 * (near <= cfg.obs_range).mean():.0f}% of UAV-steps"
    save_episode(cfg, history, out, title=title)
    print(f"wrote {out}")
    return 0


def cmd_train(args) -> int:
    if args.resume:
        if args.algo or args.overrides or args.init_from:
            raise UsageError("--resume continues a run as configured; give no --algo, --set or --init-from with it "
                             "(--steps N extends it to N steps)")
        run = Run.resume(Path(args.resume), total_steps=args.steps, allow_inexact=args.allow_inexact)
        print(f"resuming {args.resume} at {run.env_steps} of {run.spec.train.total_steps} steps", file=sys.stderr)
    else:
        if args.allow_inexact:
            raise UsageError("--allow-inexact applies to --resume")
        seed = 0 if args.seed is None else args.seed
        if args.init_from:
            spec = RunSpec.fine_tuned(args.init_from, parse_overrides(args.overrides), args.algo, args.scenario, seed,
                                      args.steps)
        elif not args.algo:
            raise UsageError("train needs --algo (or --resume RUN_DIR, or --init-from RUN_DIR)")
        else:
            spec = RunSpec.from_settings(args.algo, args.scenario or "3v3", seed, parse_overrides(args.overrides),
                                         args.steps)
        out = Path(args.out) if args.out else Path("runs") / f"{spec.algo}_{spec.scenario}_seed{seed}"
        run = Run.create(out, spec)
        print(f"training {spec.algo} on {spec.scenario}{with_settings(spec.env_overrides)} "
              f"({counted(spec.env_config.n_uavs, 'UAV')}, {counted(spec.env_config.n_targets, 'target')}; "
              f"seed {seed}, {spec.train.total_steps:,} steps) in {out}", file=sys.stderr)
        if spec.train.reward_safe_distance is not None:
            print(f"the learner trains on a reward with safe distance {spec.train.reward_safe_distance:g} m; "
                  f"evaluations score the environment's ({spec.env_config.safe_distance:g} m)", file=sys.stderr)
        if spec.train.reward_pair_weight != 1.0:
            print(f"the learner trains with the pair penalty weighted {spec.train.reward_pair_weight:g}; "
                  "evaluations score the environment's (weight 1)", file=sys.stderr)
        if run.spec.init_from:
            source = run.spec.init_from
            print(f"starting from {source['run']} at {source['env_steps']:,} steps: copied "
                  f"{', '.join(source['copied'])}; everything else starts fresh", file=sys.stderr)
    if run.final_steps != run.spec.train.total_steps:
        print(f"note: training stops at {run.final_steps:,} steps, after whole rollouts of {run.rollout_steps:,} "
              "steps", file=sys.stderr)
    if run.first_update_steps > run.final_steps:
        print(f"warning: the first update comes after {run.first_update_steps:,} steps (a minibatch of episodes); "
              f"this run ends at {run.final_steps:,} and will not learn anything. Give --steps "
              f"{run.first_update_steps:,} or more, or a smaller batch_size", file=sys.stderr)
    run.train(progress=not args.no_progress)
    print(f"done: {run.env_steps} steps, {run.episodes} episodes, {run.wall_time:.0f} s of training; "
          f"metrics in {run.dir / 'metrics.csv'}")
    return 0


def cmd_bound(args) -> int:
    args.scenario = args.scenario or "3v3"
    cfg = make_config(args.scenario, **parse_overrides(args.overrides))
    seed = EVAL_SEED if args.seed is None else args.seed
    # The targets' paths do not depend on the UAVs (except "evasive"), so any policy gives the bound.
    metrics = run_episodes(make_policy("oracle", cfg), cfg, episodes=args.episodes, seed=seed)
    print(f"reachability bound on success_rate for {args.scenario} ({args.episodes} episodes, seed {seed}): "
          f"{metrics.reachability_bound:.3f}")
    return 0


def cmd_bench(args) -> int:
    say = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    out = Path(args.out)
    previous = read_json(out) if out.exists() and args.only else {}
    if args.only == "update":  # keep the environment part of an earlier run
        result = {k: v for k, v in previous.items() if k != "update"} or {"results": [], "notes": []}
    else:
        result = run_bench(seconds=args.seconds, peers=not args.no_peers, progress=say)
    if args.only == "env":
        result["update"] = previous.get("update", [])
    else:
        result["update"] = bench_update(progress=say)
        result["update_provenance"] = provenance()
    tables = [t for t in (format_table(result) if result["results"] else "", format_update_table(result["update"]))
              if t]
    parts = [(name, result.get(key)) for name, key in (("throughput", "provenance"), ("update", "update_provenance"))]
    header = "# swarmtrack bench\n\n" + "".join(
        f"The {name} tables: `swarmtrack bench` at commit {prov['commit']} on {prov['machine']['cpu']} "
        f"({prov['machine']['cores']} cores).\n" for name, prov in parts if prov) + "\n"
    write_bench(result, out)
    md = out.with_suffix(".md")
    atomic_write_bytes(md, (header + "\n\n".join(tables) + "\n").encode())
    print("\n\n".join(tables))
    print(f"wrote {out} and {md}")
    return 0


def cmd_config(args) -> int:
    """Every setting --set takes for one learner on one scenario: section, name, value, what it does."""
    spec = RunSpec.from_settings(args.algo, args.scenario, 0, parse_overrides(args.overrides))
    on_policy = not algo_entry(args.algo).learner.off_policy
    sections = (("env", spec.env_config, EnvConfig), ("algo", spec.algo_config, type(spec.algo_config)),
                ("train", spec.train, TrainConfig))
    print(f"# settings of {args.algo} on {args.scenario} (swarmtrack train --set KEY=VALUE; "
          "a key in two sections is written section.KEY)")
    for section, values, config_type in sections:
        docs, bounds = field_docs(config_type), bounds_of(config_type)
        print(f"\n[{section}]")
        for f in dataclasses.fields(config_type):
            if section == "train" and on_policy and f.name in OFF_POLICY_SETTINGS:
                continue  # replay settings: an on-policy learner has none
            doc = docs.get(f.name, "")
            if f.name in bounds:
                doc = f"({bounds[f.name]}) {doc}"
            if getattr(values, f.name) != f.default:  # this learner's (or scenario's) value, not the field's
                doc = f"[{args.algo}/{args.scenario}: the field's default is {f.default!r}] {doc}"
            print(f"{f.name} = {getattr(values, f.name)!r}" + (f"  # {doc}" if args.verbose or len(doc) < 100
                                                              else f"  # {doc[:97]}..."))
    return 0


def cmd_reproduce(args) -> int:
    out = args.out or str(Path("runs") / f"reproduce-{args.profile}")
    return reproduce(args.profile, out, backend=args.backend, workers=args.workers, address=args.address,
                     results=args.results, pretrained=args.pretrained, stage=args.stage, scenarios=args.scenarios,
                     algos=args.algos, seeds=args.seeds, progress=not args.no_progress,
                     command=" ".join(["swarmtrack", *args.argv]))


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="swarmtrack", description="Cooperative multi-target tracking by UAV swarms.")
    parser.add_argument("--version", action="version", version=f"swarmtrack {__version__}")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser, metavar="VERB")

    p = sub.add_parser("train", help="train a learner; --resume RUN_DIR continues an interrupted run")
    p.add_argument("--algo", default=None, help=f"one of {', '.join(ALGOS)}")
    _scenario_args(p, seed_help="training seed (default 0): fixes everything")
    p.add_argument("--steps", type=int, default=None,
                   help="environment steps (default 1,005,000); with --resume, extends the run to this many")
    p.add_argument("--out", default=None, help="run folder (default runs/ALGO_SCENARIO_seedN)")
    p.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue this run from its last checkpoint")
    p.add_argument("--allow-inexact", action="store_true",
                   help="with --resume: continue even if the checkpoint lost its replay buffer (recorded in "
                        "resumes.jsonl)")
    p.add_argument("--init-from", default=None, metavar="RUN_DIR",
                   help="fine-tune: a new run starting from this run's latest weights (or from RUN_DIR/checkpoints/"
                        "step_N), with its learner and settings; --scenario and --set change them")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _nice_arg(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="run a policy on fresh episodes, print the metrics, write eval.json")
    p.add_argument("run_dir", nargs="?", default=None, metavar="RUN_DIR", help="a training run folder")
    p.add_argument("--policy", default=None, help=POLICY_HELP)
    _scenario_args(p)
    p.add_argument("--episodes", type=int, default=100, help="held-out episodes (default 100)")
    p.add_argument("--stochastic", action="store_true", help="sample actions (trained policies)")
    p.add_argument("--out", default=None, help="eval.json path (default RUN_DIR/eval.json, or ./eval.json)")
    p.add_argument("--force", action="store_true",
                   help="replace RUN_DIR/eval.json even if it holds an evaluation of other episodes or settings")
    p.add_argument("--violins", default=None, metavar="FILE.png",
                   help="also draw the paper's figure 9 (distance violins, success per UAV) of these episodes")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("render", help="one episode as a trajectory picture (.png) or animation (.gif)")
    p.add_argument("run_dir", nargs="?", default=None, metavar="RUN_DIR", help="a training run folder")
    p.add_argument("--policy", default=None, help=POLICY_HELP)
    _scenario_args(p)
    p.add_argument("--stochastic", action="store_true", help="sample actions (trained policies)")
    p.add_argument("--out", required=True, help="FILE.png or FILE.gif")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("bound", help="the reachability upper bound on success_rate of a scenario")
    p.add_argument("--scenario", default="3v3", help=f"preset: {', '.join(SCENARIOS)} (default 3v3)")
    p.add_argument("--set", dest="overrides", action="extend", nargs="+", metavar="KEY=VALUE",
                   help="override environment parameters, e.g. --set spawn_fraction=1")
    p.add_argument("--seed", type=int, default=None, help="evaluation seed (default 12345)")
    p.add_argument("--episodes", type=int, default=100, help="episodes to measure it on (default 100)")
    p.set_defaults(func=cmd_bound)

    p = sub.add_parser("config", help="every setting --set takes for a learner, with its value and meaning")
    p.add_argument("--algo", default="fmasac", help=f"one of {', '.join(ALGOS)} (default fmasac)")
    p.add_argument("--scenario", default="3v3", help=f"preset: {', '.join(SCENARIOS)} (default 3v3)")
    p.add_argument("--set", dest="overrides", action="extend", nargs="+", metavar="KEY=VALUE",
                   help="show the values with these settings changed")
    p.add_argument("--verbose", action="store_true", help="whole descriptions, not their first 100 characters")
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("bench", help="throughput benchmarks, side by side with VMAS and PettingZoo MPE")
    p.add_argument("--seconds", type=float, default=2.0, help="timing per measurement")
    p.add_argument("--no-peers", action="store_true", help="skip VMAS and mpe2")
    p.add_argument("--only", choices=("env", "update"), default=None,
                   help="run one part and keep the other part of an existing --out file")
    p.add_argument("--out", default="runs/bench.json",
                   help="results JSON, with a markdown table beside it (default runs/bench.json; the committed "
                        "results/bench.json is written only when named)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("reproduce", help="the paper's experiments: train a grid, then table5.csv, figures, REPORT.md")
    p.add_argument("--profile", required=True, choices=tuple(PROFILES),
                   help="; ".join(f"{k}: {v.about}" for k, v in PROFILES.items()))
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool here (default); ray: Ray core tasks "
                        "(from a clone: pip install torch==2.13.0 -e '.[ray]')")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local instance)")
    p.add_argument("--workers", type=int, default=None, help="parallel runs (default: the CPU count)")
    p.add_argument("--out", default=None, help="grid folder (default runs/reproduce-PROFILE)")
    p.add_argument("--results", default=None, help="where table5.csv, figures and REPORT.md go (default OUT/results)")
    p.add_argument("--pretrained", default=None,
                   help="where the median seed's policy of each FMASAC and MAPPO row goes (default OUT/pretrained)")
    p.add_argument("--stage", choices=STAGES, default="all",
                   help="train the grid, aggregate what has finished, both (default), or show where each run stands")
    p.add_argument("--scenarios", nargs="+", default=None, help="only these scenarios of the grid")
    p.add_argument("--algos", nargs="+", default=None, help="only these learners of the grid")
    p.add_argument("--seeds", nargs="+", type=int, default=None, help="only these seeds of the grid")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _nice_arg(p)
    p.set_defaults(func=cmd_reproduce)
    return parser


def _nice_arg(p: argparse.ArgumentParser) -> None:
    low, high = NICE_RANGE
    p.add_argument("--nice", type=_niceness, default=None, metavar="N",
                   help=f"run at nice N ({low}..{high}) in a session of its own, so that other terminals' work "
                        "comes first too (plain `nice` does not do that where Linux groups processes by session)")


def _niceness(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    try:
        return check_niceness(value)
    except SwarmtrackError as exc:  # argparse would hide a ValueError's message
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--nice ")) from None


# verb -> its options that name a file to write (not a folder)
FILE_OPTIONS = {"evaluate": ("out", "violins"), "render": ("out",), "bench": ("out",)}


def check_paths(args: argparse.Namespace) -> None:
    """Refuse an empty name (which would fall back to a default or mean the current folder) and a file
    option ending in a slash (which would write a file named like the folder)."""
    for name, value in vars(args).items():
        if value == "":
            label = "RUN_DIR" if name == "run_dir" else "--" + name.replace("_", "-")
            raise UsageError(f"{label} is empty; give a name (or leave the option out for its default)")
    for name in FILE_OPTIONS.get(args.verb, ()):
        value = getattr(args, name, None)
        if value and value.endswith(("/", os.sep)):
            raise UsageError(f"--{name} {value!r} names a folder; give a file name")


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else list(argv)

    def parse_and_run() -> int:
        args = build_parser().parse_args(words)
        args.argv = words
        check_paths(args)
        if getattr(args, "nice", None) is not None:
            return run_niced(args.nice, lambda: _reported(lambda: args.func(args)))
        return args.func(args)

    return _reported(parse_and_run)


def _reported(work) -> int:
    """Run a verb: bad input and unwritable paths become one line and status 2."""
    try:
        return work()
    except BrokenPipeError:  # the reader left (`swarmtrack config | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (SwarmtrackError, OSError) as exc:  # bad input or an unwritable path: one line, exit 2
        # (any other exception, a ValueError from a learner's bug included, shows its traceback)
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if not message.startswith("swarmtrack"):
            message = f"swarmtrack: error: {message}"
        print(message, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("swarmtrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
