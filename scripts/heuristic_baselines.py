"""Success rate and return of the untrained policies on every preset, beside the reachability bound.

Writes results/heuristics.csv and results/heuristics.md (100 evaluation episodes per cell, seed 12345).
Run: python scripts/heuristic_baselines.py [--episodes 100] [--seed 12345]
"""

from __future__ import annotations

import argparse
import csv
import io
import time

from swarmtrack.env import SCENARIOS, make_config
from swarmtrack.eval import EVAL_SEED, evaluate
from swarmtrack.io import atomic_write_bytes, provenance
from swarmtrack.policies import POLICIES, make_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=EVAL_SEED)
    args = parser.parse_args()
    prov = provenance()  # before writing anything, so that a clean tree is not reported dirty by our own outputs
    rows = []
    for scenario in SCENARIOS:
        cfg = make_config(scenario)
        for name in POLICIES:
            start = time.perf_counter()
            rec = evaluate(make_policy(name, cfg), cfg, scenario=scenario, overrides={}, policy_name=name,
                           episodes=args.episodes, seed=args.seed)
            rows.append({"scenario": scenario, "policy": name, "episodes": args.episodes, "seed": args.seed,
                         "success_rate": round(rec["success_rate"], 4),
                         "tracked_targets": round(rec["tracked_targets"], 3),
                         "mean_return": round(rec["mean_return"], 2), "return_std": round(rec["return_std"], 2),
                         "reachability_bound": round(rec["reachability_bound"], 4),
                         "seconds": round(time.perf_counter() - start, 2)})
            print(rows[-1])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes("results/heuristics.csv", buf.getvalue().encode())
    lines = [f"# Untrained policies on the six presets ({args.episodes} episodes each, evaluation seed {args.seed})",
             "", f"Made by `python scripts/heuristic_baselines.py` at commit {prov['commit']} on "
             f"{prov['machine']['cpu']} ({prov['machine']['cores']} cores).", "",
             "| scenario | bound | " + " | ".join(POLICIES) + " | "
             + " | ".join(f"{p} return" for p in POLICIES) + " |",
             "|---|---|" + "---|" * (2 * len(POLICIES))]
    for scenario in SCENARIOS:
        cell = {r["policy"]: r for r in rows if r["scenario"] == scenario}
        lines.append(f"| {scenario} | {cell['oracle']['reachability_bound']:.2f} | "
                     + " | ".join(f"{cell[p]['success_rate']:.3f}" for p in POLICIES) + " | "
                     + " | ".join(f"{cell[p]['mean_return']:.1f} ± {cell[p]['return_std']:.1f}" for p in POLICIES)
                     + " |")
    lines += ["", "Distinct targets tracked (of m; more than 70 steps with some UAV in range):", "",
              "| scenario | " + " | ".join(POLICIES) + " |", "|---|" + "---|" * len(POLICIES)]
    for scenario in SCENARIOS:
        cell = {r["policy"]: r for r in rows if r["scenario"] == scenario}
        lines.append(f"| {scenario} | " + " | ".join(f"{cell[p]['tracked_targets']:.2f}" for p in POLICIES) + " |")
    lines += ["", "Success rate: the fraction of UAV-episodes with more than 70 tracking steps. Bound: the",
              "reachability upper bound on any policy's success rate on the same episodes. Return: the team",
              "return (kappa = 0), mean ± std over episodes. `pooled` and `pooled-share` plan for the whole",
              "swarm from every UAV's sightings (docs/environment.md#policies-that-need-no-training)."]
    atomic_write_bytes("results/heuristics.md", ("\n".join(lines) + "\n").encode())


if __name__ == "__main__":
    main()
