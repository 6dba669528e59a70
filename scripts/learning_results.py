"""Evaluate finished training runs on 100 held-out episodes and put them beside the untrained policies.

Usage: python scripts/learning_results.py NAME RUN_DIR [RUN_DIR ...]
Writes, for each run, RUN_DIR/eval.json (via `swarmtrack evaluate`) and a copy of its small text files
under results/runs/<run>/; then results/NAME.md, results/NAME.csv and results/NAME_learning.png.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from swarmtrack.env import make_config
from swarmtrack.eval import EVAL_SEED, evaluate
from swarmtrack.eval.figures import plot_learning_curves, read_metrics
from swarmtrack.io import atomic_write_bytes, provenance
from swarmtrack.policies import make_policy
from swarmtrack.train import RunSpec


def main() -> None:
    name, run_dirs = sys.argv[1], [Path(d) for d in sys.argv[2:]]
    specs = [RunSpec.load(d) for d in run_dirs]
    scenarios = list(dict.fromkeys(s.scenario for s in specs))  # in the order given
    rows = []
    for d, spec in zip(run_dirs, specs, strict=True):
        subprocess.run([sys.executable, "-m", "swarmtrack.cli", "evaluate", str(d), "--episodes", "100"], check=True)
        rec = json.loads((d / "eval.json").read_text())
        m = read_metrics(d)
        rows.append({"run": d.name, "algo": spec.algo, "scenario": spec.scenario, "seed": spec.seed,
                     "env_steps": int(m["env_steps"][-1]), "train_wall_s": round(float(m["wall_time"][-1]), 1),
                     "success_rate": rec["success_rate"], "tracked_targets": rec["tracked_targets"],
                     "mean_return": round(rec["mean_return"], 2), "return_std": round(rec["return_std"], 2),
                     "reachability_bound": rec["reachability_bound"]})
        keep = Path("results/runs") / d.name
        keep.mkdir(parents=True, exist_ok=True)
        for f in ("config.yaml", "metrics.csv", "eval.json"):
            shutil.copy2(d / f, keep / f)
    refs = {}
    for scenario in scenarios:
        cfg = make_config(scenario)
        for policy in ("random", "greedy", "oracle"):
            rec = evaluate(make_policy(policy, cfg), cfg, scenario=scenario, overrides={}, policy_name=policy,
                           episodes=100, seed=EVAL_SEED)
            refs[(scenario, policy)] = rec
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(Path("results") / f"{name}.csv", buf.getvalue().encode())
    prov = provenance()
    algos = sorted({s.algo for s in specs})
    lines = [f"# {', '.join(algos)} on {', '.join(scenarios)}", "",
             f"Held-out evaluation: 100 greedy episodes per run, evaluation seed {EVAL_SEED} (the same episodes "
             "for every row of a scenario). Made by `python scripts/learning_results.py` at commit "
             f"{prov['commit']} on {prov['machine']['cpu']} ({prov['machine']['cores']} cores).", "",
             "| scenario | policy | seed | env steps | training wall time | success rate | tracked targets | "
             "mean return | bound |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['algo']} | {r['seed']} | {r['env_steps']:,} | "
                     f"{r['train_wall_s'] / 60:.1f} min | {r['success_rate']:.3f} | {r['tracked_targets']:.2f} | "
                     f"{r['mean_return']:.1f} ± {r['return_std']:.1f} | {r['reachability_bound']:.2f} |")
    for scenario in scenarios:
        for algo in algos:
            group = [r for r in rows if r["scenario"] == scenario and r["algo"] == algo]
            if len(group) > 1:
                sr = np.array([r["success_rate"] for r in group])
                ret = np.array([r["mean_return"] for r in group])
                lines.append(f"| {scenario} | {algo}, mean of {len(group)} seeds | | | | "
                             f"{sr.mean():.3f} ± {sr.std():.3f} | | "
                             f"{ret.mean():.1f} ± {ret.std():.1f} (across seeds) | |")
        for policy in ("random", "greedy", "oracle"):
            rec = refs[(scenario, policy)]
            lines.append(f"| {scenario} | {policy} | | | | {rec['success_rate']:.3f} | {rec['tracked_targets']:.2f} | "
                         f"{rec['mean_return']:.1f} ± {rec['return_std']:.1f} | {rec['reachability_bound']:.2f} |")
    lines += ["", f"![learning curves]({name}_learning.png)", "",
              "Per-run config.yaml, metrics.csv and eval.json: `results/runs/<run>/`."]
    atomic_write_bytes(Path("results") / f"{name}.md", ("\n".join(lines) + "\n").encode())
    scenario = scenarios[0]
    # the mean line only averages seeds of one learner on one scenario (the first run's)
    seeds_of_first = [d.name for d, s in zip(run_dirs, specs, strict=True)
                      if (s.algo, s.scenario) == (specs[0].algo, specs[0].scenario)]
    plot_learning_curves(run_dirs, Path("results") / f"{name}_learning.png",
                         f"learning curves: {', '.join(algos)} on {', '.join(scenarios)} "
                         "(32 validation episodes a point)",
                         {"greedy": refs[(scenario, "greedy")]["success_rate"],
                          "oracle": refs[(scenario, "oracle")]["success_rate"]},
                         mean_of=seeds_of_first, mean_label=f"mean ({specs[0].algo}, {scenario})")


if __name__ == "__main__":
    main()
