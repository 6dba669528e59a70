"""The failure catalogue: hostile and careless input, as users type it, across the command line, the
Python API and run folders. Every case must be refused the same way: exit status 2 and one line on
stderr naming the problem (a ValueError from the API), with no file changed anywhere under the test's
folder (the run, its copies, a victim file, the current directory where defaults would land)."""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from swarmtrack.cli import main
from swarmtrack.train.checkpoint import latest_checkpoint

TINY = ["n_uavs=2", "n_targets=2", "episode_limit=10", "num_envs=2", "batch_size=4", "buffer_size=50",
        "hidden_dim=8", "eval_interval=20", "eval_episodes=2", "checkpoint_interval=20"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny finished FMASAC run (two checkpoints, with buffers) and its own 2-episode eval.json."""
    out = tmp_path_factory.mktemp("hostile") / "run"
    assert main(["train", "--algo", "fmasac", "--steps", "40", "--out", str(out), "--no-progress", "--set", *TINY]) == 0
    assert main(["evaluate", str(out), "--episodes", "2"]) == 0
    return out


@pytest.fixture
def place(trained, tmp_path, monkeypatch):
    """A scratch folder holding a copy of the run, a victim file, a link to it, a FIFO and a folder, as
    the current directory."""
    run = tmp_path / "run"
    shutil.copytree(trained, run, symlinks=True, ignore=shutil.ignore_patterns(".lock"))
    (tmp_path / "victim.txt").write_text("keep me")
    (tmp_path / "link.json").symlink_to(tmp_path / "victim.txt")
    (tmp_path / "link.png").symlink_to(tmp_path / "victim.txt")
    os.mkfifo(tmp_path / "fifo.json")
    (tmp_path / "folder").mkdir()
    (tmp_path / "notarun").mkdir()
    monkeypatch.chdir(tmp_path)
    return tmp_path


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under root: its type, and a file's size and content hash, a link's target. A run's
    lock file is left out: any command that may train a folder takes its lock first, and it holds no
    data (only the pid of the last process that held it)."""
    out = {}
    for path in sorted(root.rglob("*")):
        st = os.lstat(path)
        key = str(path.relative_to(root))
        if path.name == ".lock" and stat.S_ISREG(st.st_mode):
            continue
        if stat.S_ISLNK(st.st_mode):
            out[key] = ("link", os.readlink(path))
        elif stat.S_ISREG(st.st_mode):
            out[key] = ("file", st.st_size, hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            out[key] = (stat.S_IFMT(st.st_mode),)
    return out


def expand(argv: list[str], root: Path) -> list[str]:
    return [a.replace("{tmp}", str(root)).replace("{run}", str(root / "run")) for a in argv]


TRAIN = ["train", "--algo", "fmasac", "--steps", "40", "--out", "{tmp}/new", "--no-progress"]
EVAL = ["evaluate", "--policy", "greedy", "--episodes", "2"]
RENDER = ["render", "--policy", "greedy"]

# id -> (argv, a piece of the one error line)
CLI_CASES = {
    # train: settings
    "no algo": (["train", "--steps", "40"], "needs --algo"),
    "unknown algo": (["train", "--algo", "fmasacc"], "unknown algo 'fmasacc'"),
    "unknown scenario": ([*TRAIN, "--scenario", "4v4"], "unknown scenario '4v4'"),
    "empty scenario": ([*TRAIN, "--scenario", ""], "--scenario is empty"),
    "empty out": (["train", "--algo", "fmasac", "--out", ""], "--out is empty"),
    "unknown key": ([*TRAIN, "--set", "gama=0.9"], "gama"),
    "key without value": ([*TRAIN, "--set", "gamma"], "expects key=value"),
    "value without key": ([*TRAIN, "--set", "=1"], "expects key=value"),
    "unknown section": ([*TRAIN, "--set", "net.gamma=0.9"], "unknown config section"),
    "word for a number": ([*TRAIN, "--set", "gamma=abc"], "gamma"),
    "gamma above 1": ([*TRAIN, "--set", "gamma=2"], "gamma"),
    "negative gamma": ([*TRAIN, "--set", "gamma=-0.1"], "gamma"),
    "zero width": ([*TRAIN, "--set", "hidden_dim=0"], "hidden_dim"),
    "negative width": ([*TRAIN, "--set", "hidden_dim=-1"], "hidden_dim"),
    "fractional width": ([*TRAIN, "--set", "hidden_dim=1.5"], "hidden_dim"),
    "huge width": ([*TRAIN, "--set", "hidden_dim=1000000000"], "GiB"),
    "huge num_envs": ([*TRAIN, "--set", "num_envs=1e11"], "num_envs"),
    "huge episode": ([*TRAIN, "--set", "episode_limit=10000000000"], "episode_limit"),
    "huge swarm": ([*TRAIN, "--set", "n_uavs=1000000"], "GiB"),
    "huge target count": ([*TRAIN, "--set", "n_targets=100000000"], "GiB"),
    "too many threads": ([*TRAIN, "--set", "threads=100000"], "threads"),
    "zero threads": ([*TRAIN, "--set", "threads=0"], "threads"),
    "absurd learning rate": ([*TRAIN, "--set", "actor_lr=1e300"], "actor_lr"),
    "zero learning rate": ([*TRAIN, "--set", "critic_lr=0"], "critic_lr"),
    "infinite updates": ([*TRAIN, "--set", "updates_per_episode=.inf"], "updates_per_episode"),
    "nan entropy target": ([*TRAIN, "--set", "target_entropy=.nan"], "target_entropy"),
    "absurd temperature": ([*TRAIN, "--set", "initial_alpha=1e300"], "initial_alpha"),
    "absurd map": ([*TRAIN, "--set", "map_size=1.0e+308"], "map_size"),
    "negative sensing": ([*TRAIN, "--set", "obs_range=-1"], "obs_range"),
    "no UAVs": ([*TRAIN, "--set", "n_uavs=0"], "n_uavs"),
    "boolean UAV count": ([*TRAIN, "--set", "n_uavs=true"], "n_uavs"),
    "unknown motion": ([*TRAIN, "--set", "target_motion=teleport"], "target_motion"),
    "unknown credit": ([*TRAIN, "--set", "credit=selfish"], "credit"),
    "unknown encoder": ([*TRAIN, "--set", "encoder=graph"], "encoder"),
    "unknown frame": ([*TRAIN, "--set", "obs_frame=polar"], "obs_frame"),
    "lambda above 1": ([*TRAIN, "--set", "td_lambda=1.5"], "td_lambda"),
    "zero batch": ([*TRAIN, "--set", "batch_size=0"], "batch_size"),
    "zero buffer": ([*TRAIN, "--set", "buffer_size=0"], "buffer_size"),
    "yes-no for a switch": ([*TRAIN, "--set", "save_buffer=maybe"], "save_buffer"),
    "text total steps": ([*TRAIN, "--set", "total_steps=abc"], "total_steps"),
    "text total steps alone": (["train", "--algo", "fmasac", "--set", "total_steps=abc", "--out", "{tmp}/new"],
                               "total_steps"),
    "replay setting for mappo": (["train", "--algo", "mappo", "--set", "batch_size=8", "--out", "{tmp}/m"],
                                 "does not read batch_size"),
    "more failures than UAVs": ([*TRAIN, "--set", "failure_step=5", "failed_uavs=3"], "failed_uavs"),
    "message loss above 1": ([*TRAIN, "--set", "message_loss=1.5"], "message_loss"),
    # train: seeds, steps, folders
    "negative seed": ([*TRAIN, "--seed", "-1"], "seed"),
    "seed past 63 bits": ([*TRAIN, "--seed", str(2**64)], "seed"),
    "text seed": ([*TRAIN, "--seed", "abc"], "--seed"),
    "zero steps": (["train", "--algo", "fmasac", "--steps", "0", "--out", "{tmp}/new"], "steps"),
    "negative steps": (["train", "--algo", "fmasac", "--steps", "-5", "--out", "{tmp}/new"], "steps"),
    "text steps": (["train", "--algo", "fmasac", "--steps", "many"], "--steps"),
    "out holds a run": (["train", "--algo", "fmasac", "--steps", "40", "--out", "{run}"], "already holds a run"),
    "out is a file": (["train", "--algo", "fmasac", "--steps", "40", "--out", "{tmp}/victim.txt"], "victim.txt"),
    "stale metrics": (["train", "--algo", "fmasac", "--steps", "40", "--out", "{tmp}/stale"], "of some other run"),
    "resume nothing": (["train", "--resume", "{tmp}/nothing"], "not a run folder"),
    "resume a plain folder": (["train", "--resume", "{tmp}/notarun"], "not a run folder"),
    "resume with algo": (["train", "--resume", "{run}", "--algo", "fmasac"], "--resume continues a run"),
    "resume with set": (["train", "--resume", "{run}", "--set", "gamma=0.9"], "--resume continues a run"),
    "resume cut back": (["train", "--resume", "{run}", "--steps", "20"], "never cut back"),
    "resume and init": (["train", "--resume", "{run}", "--init-from", "{run}"], "--init-from"),
    "inexact without resume": ([*TRAIN, "--allow-inexact"], "--allow-inexact applies to --resume"),
    "init from nothing": (["train", "--init-from", "{tmp}/nothing", "--out", "{tmp}/ft"], "not a run folder"),
    "init from other learner": (["train", "--init-from", "{run}", "--algo", "mappo", "--out", "{tmp}/ft"],
                                "cannot use"),
    "init with other width": (["train", "--init-from", "{run}", "--set", "hidden_dim=16", "--out", "{tmp}/ft"],
                              "does not fit"),
    # evaluate
    "evaluate nothing": (["evaluate"], "RUN_DIR or --policy"),
    "evaluate both": (["evaluate", "{run}", "--policy", "greedy"], "RUN_DIR or --policy"),
    "unknown policy": (["evaluate", "--policy", "smart"], "smart"),
    "stochastic greedy": ([*EVAL, "--stochastic"], "--stochastic"),
    "zero episodes": (["evaluate", "--policy", "greedy", "--episodes", "0"], "episodes"),
    "negative episodes": (["evaluate", "--policy", "greedy", "--episodes", "-3"], "episodes"),
    "absurd episodes": (["evaluate", "--policy", "greedy", "--episodes", "1000000000000"], "episodes"),
    "evaluate unknown scenario": ([*EVAL, "--scenario", "3v4"], "unknown scenario"),
    "evaluate unknown parameter": ([*EVAL, "--set", "speed=3"], "speed"),
    "evaluate learner setting": ([*EVAL, "--set", "gamma=0.9"], "gamma"),
    "evaluate negative seed": ([*EVAL, "--seed", "-2"], "seed"),
    "evaluate into a device": ([*EVAL, "--out", "/dev/null"], "not a regular file"),
    "evaluate into a fifo": ([*EVAL, "--out", "{tmp}/fifo.json"], "not a regular file"),
    "evaluate into a link": ([*EVAL, "--out", "{tmp}/link.json"], "symbolic link"),
    "evaluate into a folder": ([*EVAL, "--out", "{tmp}/folder"], "is a directory"),
    "evaluate into a slash": ([*EVAL, "--out", "{tmp}/new/"], "names a folder"),
    "violins not png": ([*EVAL, "--violins", "{tmp}/v.jpg"], ".png"),
    "evaluate empty run": (["evaluate", ""], "RUN_DIR is empty"),
    "evaluate missing run": (["evaluate", "{tmp}/nothing"], "not a run folder"),
    "evaluate plain folder": (["evaluate", "{tmp}/notarun"], "not a run folder"),
    "evaluate over own eval": (["evaluate", "{run}", "--episodes", "3"], "holds another evaluation"),
    "evaluate other actions": (["evaluate", "{run}", "--set", "n_actions=3", "--out", "{tmp}/e.json"],
                               "chooses among 5 actions"),
    # render
    "render to text": ([*RENDER, "--out", "{tmp}/r.txt"], ".png or .gif"),
    "render without out": (RENDER, "--out"),
    "render stochastic greedy": ([*RENDER, "--stochastic", "--out", "{tmp}/r.png"], "--stochastic"),
    "render into a slash": ([*RENDER, "--out", "{tmp}/r.png/"], "names a folder"),
    "render into a link": ([*RENDER, "--out", "{tmp}/link.png"], "link.png"),
    "render unknown policy": (["render", "--policy", "nope", "--out", "{tmp}/r.png"], "nope"),
    "render missing run": (["render", "{tmp}/nothing", "--out", "{tmp}/r.png"], "not a run folder"),
    # bound, config, bench, reproduce, the verb itself
    "bound zero episodes": (["bound", "--episodes", "0"], "episodes"),
    "bound unknown scenario": (["bound", "--scenario", "7v7"], "unknown scenario"),
    "bound unknown parameter": (["bound", "--set", "wind=3"], "wind"),
    "config unknown algo": (["config", "--algo", "qmix"], "qmix"),
    "config unknown key": (["config", "--set", "gama=1"], "gama"),
    "bench zero seconds": (["bench", "--seconds", "0", "--out", "{tmp}/b.json"], "seconds"),
    "bench unknown part": (["bench", "--only", "gpu"], "--only"),
    "bench into a slash": (["bench", "--out", "{tmp}/b/"], "names a folder"),
    "reproduce unknown profile": (["reproduce", "--profile", "huge"], "--profile"),
    "reproduce unknown backend": (["reproduce", "--profile", "smoke", "--backend", "slurm"], "--backend"),
    "reproduce zero workers": (["reproduce", "--profile", "smoke", "--workers", "0", "--out", "{tmp}/g"],
                               "workers"),
    "reproduce unknown algo": (["reproduce", "--profile", "smoke", "--algos", "qmix", "--out", "{tmp}/g"], "qmix"),
    "unknown verb": (["fly"], "fly"),
    "no verb": ([], "VERB"),
}


@pytest.mark.parametrize("case", list(CLI_CASES), ids=list(CLI_CASES))
def test_cli_refuses_in_one_line_and_touches_nothing(case, place, capsys):
    argv, why = CLI_CASES[case]
    (place / "stale").mkdir()
    (place / "stale" / "metrics.csv").write_text("800,8\n")
    before = snapshot(place)
    assert main(expand(argv, place)) == 2, case
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swarmtrack") and expand([why], place)[0] in err, err
    assert snapshot(place) == before, case
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def _edit_config(run: Path, change) -> None:
    record = yaml.safe_load((run / "config.yaml").read_text())
    change(record)
    (run / "config.yaml").write_text(yaml.safe_dump(record, sort_keys=False))


def _edit_state(run: Path, change) -> None:
    path = latest_checkpoint(run) / "state.pt"
    state = torch.load(path, weights_only=True)
    torch.save(change(state), path)


def _set(record: dict, section: str, key: str, value) -> None:
    record[section][key] = value


def _nan_actor(state):
    next(iter(state["learner"]["actor"].values())).fill_(float("nan"))
    return state


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])


def _link(run: Path, name: str, target: Path) -> None:
    path = run / name
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
    path.symlink_to(target)


# id -> (how the run copy is damaged, which command meets it, a piece of the one error line)
FOLDER_CASES = {
    "config not yaml": (lambda r: (r / "config.yaml").write_text("algo: [fmasac\n"), "both", "config"),
    "config a list": (lambda r: (r / "config.yaml").write_text("- 1\n- 2\n"), "both", "config"),
    "config unknown algo": (lambda r: _edit_config(r, lambda c: c.update(algo="qmix")), "both", "qmix"),
    "config scenario a list": (lambda r: _edit_config(r, lambda c: c.update(scenario=[3])), "both", "scenario"),
    "config algo_config a list": (lambda r: _edit_config(r, lambda c: c.update(algo_config=[1, 2])), "both",
                                  "config"),
    "config unknown learner key": (lambda r: _edit_config(r, lambda c: _set(c, "algo_config", "warp", 9)), "both",
                                   "warp"),
    "config edited width": (lambda r: _edit_config(r, lambda c: _set(c, "algo_config", "hidden_dim", 16)), "both",
                            "does not fit"),
    "config edited swarm": (lambda r: _edit_config(r, lambda c: c.update(env_overrides={**c["env_overrides"],
                                                                                        "n_uavs": 3})),
                            "resume", "does not fit"),
    "config impossible value": (lambda r: _edit_config(r, lambda c: _set(c, "algo_config", "gamma", 7)), "both",
                                "gamma"),
    "state truncated": (lambda r: _truncate(latest_checkpoint(r) / "state.pt"), "both", "state.pt"),
    "state a list": (lambda r: _edit_state(r, lambda s: [1, 2]), "both", "does not fit"),
    "state without learner": (lambda r: _edit_state(r, lambda s: {k: v for k, v in s.items() if k != "learner"}),
                              "both", "does not fit"),
    "state nan weights": (lambda r: _edit_state(r, _nan_actor), "both", "non-finite weights"),
    "buffer truncated": (lambda r: _truncate(latest_checkpoint(r) / "buffer.npz"), "resume", "replay buffer"),
    "buffer lost": (lambda r: (latest_checkpoint(r) / "buffer.npz").unlink(), "resume", "lost its replay buffer"),
    "metrics without header": (lambda r: (r / "metrics.csv").write_text("20,2\n40,4\n"), "resume", "header"),
    "metrics text steps": (lambda r: (r / "metrics.csv").write_text((r / "metrics.csv").read_text() + "abc,1\n"),
                           "resume", "not a number"),
    "lock a link": (lambda r: _link(r, ".lock", r.parent / "victim.txt"), "resume", "symbolic link"),
    "metrics a link": (lambda r: _link(r, "metrics.csv", r.parent / "victim.txt"), "resume", "symbolic link"),
    "resumes a link": (lambda r: _link(r, "resumes.jsonl", r.parent / "victim.txt"), "resume", "symbolic link"),
    "tb a link": (lambda r: _link(r, "tb", r.parent / "folder"), "resume", "is a link"),
}


@pytest.mark.parametrize("case", list(FOLDER_CASES), ids=list(FOLDER_CASES))
def test_damaged_run_folders_are_refused_in_one_line_and_left_as_they_are(case, place, capsys):
    damage, where, why = FOLDER_CASES[case]
    run = place / "run"
    damage(run)
    before = snapshot(place)
    commands = {"evaluate": ["evaluate", str(run), "--episodes", "2", "--out", str(place / "e.json")],
                "resume": ["train", "--resume", str(run), "--steps", "60", "--no-progress"]}
    for name in (("evaluate", "resume") if where == "both" else (where,)):
        assert main(commands[name]) == 2, (case, name)
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and why in err, (case, name, err)
        assert snapshot(place) == before, (case, name)


def test_a_read_only_run_folder_is_one_line_and_keeps_its_checkpoint(place, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    run = place / "run"
    before = snapshot(place)
    for path in [run, *[p for p in run.rglob("*") if p.is_dir()]]:
        path.chmod(0o555)
    try:
        assert main(["train", "--resume", str(run), "--steps", "60", "--no-progress"]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    finally:
        for path in [run, *[p for p in run.rglob("*") if p.is_dir()]]:
            path.chmod(0o755)
    assert snapshot(place) == before


def _env():
    from swarmtrack.env import vector_env

    env = vector_env("3v3", num_envs=2)
    env.reset()
    return env


def _api_cases():
    from swarmtrack.env import compute_observations, compute_rewards, make_config, parallel_env, vector_env
    from swarmtrack.train import RunSpec, load_trained_policy

    cfg = make_config("3v3")
    xy = np.full((2, 3, 2), 1000.0)
    heading = np.zeros((2, 3))
    return {
        "scenario None": lambda: vector_env(None),
        "scenario a number": lambda: vector_env(3),
        "zero envs": lambda: vector_env("3v3", num_envs=0),
        "boolean envs": lambda: vector_env("3v3", num_envs=True),
        "unknown parameter": lambda: vector_env("3v3", wind=2),
        "unknown seed domain": lambda: vector_env("3v3", seed_domain="test"),
        "negative seed": lambda: vector_env("3v3", seed=-1),
        "reset nan start": lambda: _env().reset(options={"uav_xy": np.full((3, 2), np.nan)}),
        "reset start off the map": lambda: _env().reset(options={"uav_xy": np.full((3, 2), -5.0)}),
        "reset wrong shape": lambda: _env().reset(options={"uav_xy": np.zeros((4, 2))}),
        "reset complex start": lambda: _env().reset(options={"uav_heading": np.zeros(3) + 1j}),
        "reset kappa above 1": lambda: _env().reset(options={"kappa": 2.0}),
        "reset unknown option": lambda: _env().reset(options={"wind": 1}),
        "reset text option": lambda: _env().reset(options={"kappa": "half"}),
        "step None": lambda: _env().step(None),
        "step floats": lambda: _env().step(np.zeros((2, 3))),
        "step nan": lambda: _env().step(np.full((2, 3), np.nan)),
        "step out of range": lambda: _env().step(np.full((2, 3), 9)),
        "step negative": lambda: _env().step(np.full((2, 3), -1)),
        "step wrong shape": lambda: _env().step(np.zeros((3, 3), dtype=int)),
        "rewards mismatched batch": lambda: compute_rewards(cfg, np.full((4, 3, 2), 1000.0), xy),
        "rewards huge mismatch": lambda: compute_rewards(cfg, np.full((3_000, 3, 2), 1000.0), np.full((1, 3, 2), 1e3)),
        "rewards wrong width": lambda: compute_rewards(cfg, np.full((2, 3, 1), 1000.0), xy),
        "rewards nan": lambda: compute_rewards(cfg, np.full((2, 3, 2), np.nan), xy),
        "rewards kappa above 1": lambda: compute_rewards(cfg, xy, xy, kappa=3.0),
        "observations mismatched": lambda: compute_observations(cfg, xy, heading, np.full((2, 4, 2), 1e3),
                                                                np.zeros((2, 3))),
        "observations inf heading": lambda: compute_observations(cfg, xy, np.full((2, 3), np.inf), xy, heading),
        "pettingzoo render mode": lambda: parallel_env("3v3", render_mode="ascii"),
        "pettingzoo bad action": lambda: _pz_step(parallel_env("3v3"), 7),
        "pettingzoo float action": lambda: _pz_step(parallel_env("3v3"), 1.5),
        "pettingzoo unknown max_cycles": lambda: parallel_env("3v3", max_cycles=0),
        "spec bad seed": lambda: RunSpec.from_settings("fmasac", "3v3", -4, {}),
        "spec unknown setting": lambda: RunSpec.from_settings("fmasac", "3v3", 0, {"gama": 1}),
        "load a missing run": lambda: load_trained_policy("/nonexistent/run"),
    }


def _pz_step(env, action):
    env.reset(seed=0)
    return env.step({agent: action for agent in env.agents})


API_CASES = list(_api_cases())


@pytest.mark.parametrize("case", API_CASES, ids=API_CASES)
def test_api_refuses_with_a_value_error(case):
    with pytest.raises(ValueError) as info:
        _api_cases()[case]()
    assert "\n" not in str(info.value).strip() and str(info.value)


def test_the_catalogue_has_at_least_a_hundred_cases():
    assert len(CLI_CASES) + len(FOLDER_CASES) + len(API_CASES) >= 100
