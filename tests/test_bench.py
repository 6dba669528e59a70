"""Tests for the throughput benchmark: shapes of the result, the tables, the JSON file (never speed)."""

from __future__ import annotations

import json
import math

import pytest

from swarmtrack.bench import format_table, human, run_bench, write_bench

KEYS = {"what", "scenario", "agents", "num_envs", "agent_steps_per_s", "steps_timed", "seconds"}


@pytest.fixture(scope="module")
def tiny() -> dict:
    lines: list[str] = []
    result = run_bench(seconds=0.05, env_counts=(1, 4), scenarios=("3v3",), peers=False,
                       progress=lines.append)
    assert len(lines) == len(result["results"])  # one progress line per configuration
    return result


def test_result_is_well_formed(tiny: dict) -> None:
    assert set(tiny) == {"provenance", "settings", "results", "notes"}
    assert tiny["provenance"]["swarmtrack"]
    assert tiny["settings"]["threads"]["cpu_count"] >= 1
    assert tiny["settings"]["env_counts"] == [1, 4]
    rows = tiny["results"]
    assert [(r["what"], r["num_envs"]) for r in rows] == [("core", 1), ("core", 4), ("wrapper", 1)]
    for r in rows:
        assert set(r) >= KEYS
        assert r["scenario"] == "3v3" and r["agents"] == 3
        assert isinstance(r["steps_timed"], int) and r["steps_timed"] >= 1
        assert r["seconds"] > 0
        assert math.isfinite(r["agent_steps_per_s"]) and r["agent_steps_per_s"] > 0
        expected = r["steps_timed"] * r["num_envs"] * r["agents"] / r["seconds"]
        assert r["agent_steps_per_s"] == pytest.approx(expected)
    assert any("not run" in n for n in tiny["notes"])  # peers=False is said, not silent


def test_format_table_renders(tiny: dict) -> None:
    text = format_table(tiny)
    assert "swarmtrack core" in text and "swarmtrack wrapper" in text
    assert "| 3 | 1 |" in text and "| 3 | 4 |" in text
    # no peer was run: no peer columns of n/a, and the note says why
    assert "VMAS" not in text.split("Note")[0] and "mpe2" not in text and "n/a" not in text and "not run" in text


def test_format_table_ratio() -> None:
    def row(what: str, num_envs: int, rate: float) -> dict:
        return {"what": what, "scenario": "x", "agents": 3, "num_envs": num_envs, "agent_steps_per_s": rate}

    fake = {"results": [row("core", 1024, 3.71e6), row("vmas", 1024, 1e6), row("wrapper", 1, 37.5e3),
                        row("mpe2", 1, 12.5e3)], "notes": []}
    text = format_table(fake)
    assert "| 3 | 1024 | 3.71M | 1.00M | 3.71x |" in text
    assert "| 3 | 37.5k | 12.5k | 3.00x |" in text


def test_human() -> None:
    assert human(3.71e6) == "3.71M"
    assert human(12.5e3) == "12.5k"
    assert human(812.0) == "812"
    assert human(float("nan")) == "n/a"


def test_write_bench(tiny: dict, tmp_path) -> None:
    path = tmp_path / "out" / "bench.json"
    written = write_bench(tiny, path)
    assert written == path
    back = json.loads(path.read_text())
    assert back["results"] == tiny["results"]
    assert [p.name for p in path.parent.iterdir()] == ["bench.json"]  # no temporary file left behind


def test_update_bench_times_both_implementations():
    from swarmtrack.bench import bench_update, format_update_table

    rows = bench_update(repeats=1, progress=None)
    assert [r["impl"] for r in rows] == ["fused nn.GRU", "per-step GRUCell"]
    assert all(r["seconds_per_update"] > 0 and r["batch_episodes"] == 64 for r in rows)
    assert "per-step GRUCell" in format_update_table(rows)
