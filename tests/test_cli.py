"""Every CLI verb end to end, and bad input: one line on stderr, exit status 2, nothing overwritten."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from swarmtrack.cli import main, terms_text


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_writes_eval_json(tmp_path, capsys):
    out = tmp_path / "eval.json"
    code, stdout, _ = run(capsys, "evaluate", "--policy", "oracle", "--scenario", "3v3", "--episodes", "8",
                          "--out", str(out))
    assert code == 0
    rec = json.loads(out.read_text())
    assert rec["policy"] == "oracle" and rec["episodes"] == 8 and rec["seed"] == 12345
    assert rec["deterministic"] is True and len(rec["per_episode"]) == 8
    assert 0 <= rec["success_rate"] <= rec["reachability_bound"] <= 1
    assert "success_rate" in stdout and str(out) in stdout
    assert f"({terms_text(rec['reward_terms'])})" in stdout
    assert rec["provenance"]["swarmtrack"]


def test_the_printed_return_split_rounds_to_one_decimal_and_never_prints_minus_zero():
    terms = {"tracking": 281.14, "collision": -105.46, "boundary": -0.004, "collision_tracking": -90.0}
    assert terms_text(terms) == "tracking 281.1, collision -105.5, boundary 0.0"


def test_evaluate_with_overrides(tmp_path, capsys):
    out = tmp_path / "e.json"
    code, stdout, _ = run(capsys, "evaluate", "--policy", "greedy", "--episodes", "3", "--set",
                          "target_motion=straight", "--set", "n_uavs=2", "--out", str(out))
    assert code == 0
    assert stdout.startswith("greedy on 3v3 with target_motion=straight n_uavs=2 (3 episodes, seed 12345): ")
    rec = json.loads(out.read_text())
    assert rec["overrides"] == {"target_motion": "straight", "n_uavs": 2}
    assert len(rec["per_episode"][0]["uav_tracking_steps"]) == 2


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["evaluate", "--policy", "greedy", "--set", "bogus=1"], "unknown environment parameter 'bogus'"),
        (["evaluate", "--policy", "greedy", "--set", "obs_range=-5"], "obs_range must be > 0"),
        (["evaluate", "--policy", "greedy", "--set", "n_uavs"], "--set expects key=value"),
        (["evaluate", "--policy", "greedy", "--scenario", "7v7"], "unknown scenario '7v7'"),
        (["evaluate", "--policy", "nope"], "unknown policy 'nope'"),
        (["evaluate", "--policy", "greedy", "--episodes", "0"], "episodes must be a positive integer"),
        (["evaluate", "--policy", "greedy", "--episodes", "x"], "invalid int value"),
        (["evaluate", "--policy", "greedy", "--seed", "-1"], "seed must be a non-negative integer"),
        (["evaluate", "--policy", "greedy", "--stochastic"], "--stochastic applies to trained policies"),
        (["render", "--policy", "greedy", "--out", "x.mp4"], "must end in .png or .gif"),
        (["bound", "--scenario", "nope"], "unknown scenario"),
        (["frobnicate"], "invalid choice"),
        ([], "required"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, pattern):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and pattern in err, err
    assert err.startswith("swarmtrack")


def test_failed_evaluate_leaves_existing_results_alone(tmp_path, capsys):
    out = tmp_path / "eval.json"
    out.write_text('{"kept": true}')
    code, _, _ = run(capsys, "evaluate", "--policy", "greedy", "--set", "n_actions=1", "--out", str(out))
    assert code == 2 and json.loads(out.read_text()) == {"kept": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]


def test_bound(capsys):
    code, out, _ = run(capsys, "bound", "--scenario", "10v10-uniform", "--episodes", "50")
    assert code == 0
    value = float(out.strip().split()[-1])
    assert 0.4 < value < 0.9  # measured about 0.67 on 100 episodes (spec)


@pytest.mark.parametrize("suffix", [".png", ".gif"])
def test_render(tmp_path, capsys, suffix):
    pytest.importorskip("swarmtrack.env.render")
    out = tmp_path / f"episode{suffix}"
    code, _, _ = run(capsys, "render", "--policy", "oracle", "--scenario", "3v3", "--set", "episode_limit=20",
                     "--out", str(out))
    assert code == 0 and out.stat().st_size > 1000


def test_console_script_help_lists_every_verb():
    res = subprocess.run([sys.executable, "-m", "swarmtrack.cli", "--help"], capture_output=True, text=True)
    assert res.returncode == 0
    for verb in ("train", "evaluate", "render", "bound", "bench"):
        assert verb in res.stdout


def test_bench_only_with_an_earlier_result_that_does_not_parse_is_one_line_and_status_2(tmp_path, capsys):
    out = tmp_path / "bench.json"
    out.write_text('{"results": [')
    assert main(["bench", "--only", "update", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bench.json is not valid JSON" in err
    assert out.read_text() == '{"results": ['  # left as it was
