"""`--set` as people type it, unknown keys with their valid neighbours, `swarmtrack config`, and
settings a learner does not read."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from typing import ClassVar  # at module top: dataclasses look ClassVar up in the module's names

import numpy as np
import pytest
import yaml

from swarmtrack.algos import FMASACConfig, MAPPOConfig
from swarmtrack.cli import UsageError, main, parse_overrides, read_value
from swarmtrack.env import EnvConfig
from swarmtrack.settings import Bound, above, at_least, between, bounds_of, check_fields
from swarmtrack.train import RunSpec, TrainConfig
from swarmtrack.train.config import field_docs


@pytest.mark.parametrize(("text", "value"), [
    ("3e-4", 3e-4), ("1E6", 1e6), (".5", 0.5), ("-2.5", -2.5), ("64", 64), ("1_000", 1000),
    ("true", True), ("Yes", True), ("on", True), ("FALSE", False), ("no", False), ("off", False),
    ("none", None), ("null", None), ("~", None), ("straight", "straight"), ("body", "body"),
])
def test_values_read_as_typed(text, value):
    got = read_value(text)
    assert got == value and type(got) is type(value)


def test_several_pairs_after_one_set_and_bad_pairs():
    args = ["--set", "actor_lr=3e-4", "learn_alpha=1", "target_entropy_fraction=none", "--set", "gamma=.95"]
    from swarmtrack.cli import build_parser

    parsed = build_parser().parse_args(["train", "--algo", "fmasac", *args])
    settings = parse_overrides(parsed.overrides)
    assert settings == {"actor_lr": 3e-4, "learn_alpha": 1, "target_entropy_fraction": None, "gamma": 0.95}
    cfg = RunSpec.from_settings("fmasac", "3v3", 0, settings).algo_config
    assert (cfg.actor_lr, cfg.learn_alpha, cfg.target_entropy_fraction, cfg.gamma) == (3e-4, True, None, 0.95)
    assert RunSpec.from_settings("fmasac", "3v3", 0, {"learn_alpha": 0}).algo_config.learn_alpha is False
    with pytest.raises(ValueError, match="learn_alpha must be true or false"):
        RunSpec.from_settings("fmasac", "3v3", 0, {"learn_alpha": 2})
    with pytest.raises(UsageError, match="needs a value"):
        parse_overrides(["gamma="])
    with pytest.raises(UsageError, match="run folder go before --set"):
        parse_overrides(["runs/x"])


def test_unknown_keys_name_the_closest_valid_ones(capsys):
    assert main(["train", "--algo", "fmasac", "--set", "actr_lr=1e-3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean actor_lr" in err and "valid: actor_lr" in err and "n_uavs" in err


def test_on_policy_learners_refuse_and_do_not_record_replay_settings(tmp_path, capsys):
    for key in ("batch_size=8", "buffer_size=100", "updates_per_episode=2", "relabel_ser=false"):
        assert main(["train", "--algo", "mappo", "--set", key, "--out", str(tmp_path / "x")]) == 2
        assert "does not read" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    record = yaml.safe_load(RunSpec.from_settings("mappo", "3v3", 0, {}).to_yaml())
    assert "batch_size" not in record["train"] and "num_envs" in record["train"]
    assert "batch_size" in yaml.safe_load(RunSpec.from_settings("fmasac", "3v3", 0, {}).to_yaml())["train"]


def test_config_lists_every_setting_with_its_value_and_meaning(capsys):
    assert main(["config", "--algo", "fmasac", "--set", "actor_lr=3e-4"]) == 0
    out = capsys.readouterr().out
    assert "actor_lr = 0.0003  # [fmasac/3v3: the field's default is 0.001] (> 0) Actor learning rate" in out
    assert "batch_size = 32  # [fmasac/3v3: the field's default is 64] (>= 1)" in out
    assert "obs_range = 200.0  # (> 0) d_o: a UAV senses" in out
    assert "gamma = 0.99  # (in [0, 1]) Discount" in out and "obs_frame = 'body'  # (one of body, world)" in out
    assert "use_ser = True  # Add the SER" in out  # a field with no bound shows none
    assert main(["config", "--algo", "mappo"]) == 0
    assert "batch_size" not in capsys.readouterr().out
    docs = field_docs(FMASACConfig)  # own fields and the base classes'
    assert docs["td_lambda"].startswith("lambda of the TD(lambda)") and docs["gamma"] == "Discount (Table 4)."


def test_a_closed_pipe_ends_quietly():
    done = subprocess.run(f"{sys.executable} -m swarmtrack.cli config --verbose | head -1", shell=True,
                          capture_output=True, text=True, timeout=120)
    assert done.stdout.startswith("# settings of fmasac") and done.stderr == ""


def test_train_names_the_real_swarm_warns_before_the_first_update_and_its_bar_ends_where_it_stops(tmp_path, capsys):
    tiny = ["episode_limit=10", "num_envs=3", "batch_size=12", "hidden_dim=8", "eval_interval=60",
            "eval_episodes=2", "checkpoint_interval=60", "n_uavs=2", "n_targets=1"]
    assert main(["train", "--algo", "fmasac", "--steps", "50", "--out", str(tmp_path / "r"), "--set", *tiny]) == 0
    err = capsys.readouterr().err
    assert "on 3v3 with episode_limit=10 n_uavs=2 n_targets=1 (2 UAVs, 1 target; seed 0, 50 steps)" in err
    assert "training stops at 60 steps, after whole rollouts of 30" in err
    assert "first update comes after 120 steps" in err and "will not learn" in err
    assert "60.0/60.0" in err and "train_success=" in err and "sps=" not in err


def test_build_checks_every_field_by_its_declared_type():
    """build's one check is the config's own __post_init__, which starts with check_fields, as every
    config class of the package does."""
    from swarmtrack.train.config import build

    @dataclass(frozen=True)
    class Settings:
        steps: int | None = None
        rate: float | None = 0.5
        name: str = "x"
        on: bool = False

        def __post_init__(self) -> None:
            check_fields(self)

    assert build(Settings, {"steps": 3.0, "rate": 1, "on": 1}) == Settings(steps=3, rate=1.0, on=True)
    assert build(Settings, {"steps": None, "rate": None}) == Settings(steps=None, rate=None)
    for values, why in (({"steps": "abc"}, "steps must be an integer"), ({"steps": 2.5}, "steps must be an integer"),
                        ({"rate": "fast"}, "rate must be a number"), ({"rate": float("inf")}, "rate must be a finite"),
                        ({"name": 3}, "name must be a word"), ({"name": None}, "name cannot be none"),
                        ({"on": 2}, "on must be true or false")):
        with pytest.raises(ValueError, match=why):
            build(Settings, values)


@pytest.mark.parametrize(("make", "why"), [
    (lambda: EnvConfig(n_uavs="3"), "n_uavs must be an integer"),
    (lambda: EnvConfig(obs_range=float("nan")), "obs_range must be a finite"),
    (lambda: TrainConfig(batch_size=2.5), "train.batch_size must be an integer"),
    (lambda: FMASACConfig(actor_lr="fast"), "actor_lr must be a number"),
    (lambda: FMASACConfig(learn_alpha=2), "learn_alpha must be true or false"),
    (lambda: FMASACConfig(target_entropy_fraction=float("inf")), "target_entropy_fraction must be a finite"),
    (lambda: FMASACConfig(encoder=3), "encoder must be a word"),
    (lambda: MAPPOConfig(ppo_epochs=None), "ppo_epochs cannot be none"),
])
def test_every_config_checks_its_field_types_when_built_directly(make, why):
    """The Python API takes the path `--set` takes: a wrong type is a ValueError naming the field (not
    a TypeError from a range check comparing a string with a number)."""
    with pytest.raises(ValueError, match=why):
        make()


def test_every_config_stores_values_in_its_fields_types():
    env, train, algo = EnvConfig(n_uavs=np.int64(4), map_size=3000), TrainConfig(batch_size=16.0), FMASACConfig(
        actor_lr=1, learn_alpha=np.bool_(False))
    assert (env.n_uavs, type(env.n_uavs), env.map_size, type(env.map_size)) == (4, int, 3000.0, float)
    assert (train.batch_size, type(train.batch_size)) == (16, int)
    assert (algo.actor_lr, type(algo.actor_lr), algo.learn_alpha) == (1.0, float, False)


def _config_classes():
    from swarmtrack.algos import ALGOS

    return [EnvConfig, TrainConfig, *sorted({entry.config for entry in ALGOS.values()}, key=lambda c: c.__name__)]


# a field whose smallest allowed value another field's default rules out (a rule tying the two)
BOUND_TIES = {(TrainConfig, "buffer_size"): {"batch_size": 1}}


@pytest.mark.parametrize("cls", _config_classes(), ids=lambda c: c.__name__)
def test_every_bound_is_checked_at_both_ends_with_one_line_naming_the_field(cls):
    """Brute force over every BOUNDS entry of every config class: a value just past each closed end, and
    exactly at each open end, is refused in a line naming the field and the allowed values; a value just
    inside is taken."""
    prefix = "train." if cls is TrainConfig else ""
    for name, bound in bounds_of(cls).items():
        if bound.choices:
            cls(**{name: bound.choices[-1]})
            words = ", ".join(bound.choices)
            with pytest.raises(ValueError, match=rf"^{prefix}{name} must be one of {words}, got 'x'$"):
                cls(**{name: "x"})
            continue
        integer = isinstance(getattr(cls(), name), int)
        step = 1 if integer else 1e-9
        ends = [(bound.low, bound.low_open, -1), (bound.high, bound.high_open, +1)]
        for end, open_, outward in ends:
            if end is None:
                continue
            bad = end if open_ else end + outward * step
            good = end - outward * step if open_ else end
            with pytest.raises(ValueError, match=rf"^{prefix}{name} must be (in|>|>=) .*got "):
                cls(**{name: bad})
            cls(**{name: good, **BOUND_TIES.get((cls, name), {})})


def test_a_bound_that_names_no_field_is_a_bug_not_bad_input():
    @dataclass(frozen=True)
    class Settings:
        rate: float = 1.0
        BOUNDS: ClassVar[dict[str, Bound]] = {"rte": above(0)}

        def __post_init__(self) -> None:
            check_fields(self)

    with pytest.raises(TypeError, match="Settings.BOUNDS names no field: rte"):
        Settings()


def test_a_subclass_bound_replaces_its_base_and_none_passes_every_bound():
    @dataclass(frozen=True)
    class Base:
        rate: float | None = 1.0
        count: int = 1
        BOUNDS: ClassVar[dict[str, Bound]] = {"rate": above(0), "count": at_least(1)}

        def __post_init__(self) -> None:
            check_fields(self)

    @dataclass(frozen=True)
    class Child(Base):
        BOUNDS: ClassVar[dict[str, Bound]] = {"rate": between(0, 1)}

    assert Base(rate=None).rate is None and Base(rate=5.0).rate == 5.0
    with pytest.raises(ValueError, match=r"^rate must be in \[0, 1\], got 5.0$"):
        Child(rate=5.0)
    with pytest.raises(ValueError, match="^count must be >= 1, got 0$"):
        Child(count=0)  # the base's bound still holds
    assert str(between(0, 1, low_open=True, high_open=True)) == "in (0, 1)" and str(above(0.5)) == "> 0.5"
    assert str(Bound(high=2, high_open=True)) == "< 2" and str(Bound(high=2)) == "<= 2"
