from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs.collect import collect as collect_mod
from envs.collect.collect import (
    collect_dataset,
    corpus_status,
    dataset_status,
    episode_seed,
    inspect_dataset,
)
from envs.collect.lerobot_v3 import content_hash, read_dataset, validate_dataset
from envs.collect.manifest import DatasetEntry
from envs.collect.profiles import load_profiles
from envs.collect.tests.fake_env import MakeCounter

PROFILES = load_profiles()
ENTRY = DatasetEntry("d1", "teleop", ("Panda", "Sawyer"), ("pick_place", "drawer"), 6, 11)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid  # reaped: no process has this id now (ids are not reused this quickly)


def test_build_writes_a_valid_dataset_and_spreads_cells(tmp_path: Path) -> None:
    make = MakeCounter()
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=make)
    assert not res.skipped and res.episodes == 6 and res.successes == 6  # teleop drops failures
    assert [(c[1], c[2]) for c in make.calls] == [
        ("pick_place", "Panda"), ("drawer", "Panda"), ("pick_place", "Sawyer"), ("drawer", "Sawyer")
    ]  # fmt: skip
    s = validate_dataset(tmp_path / "d1", bench_schema=True)
    assert s.embodiments == ("Panda", "Sawyer") and s.episodes == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d1"]  # no temporary left behind
    data = read_dataset(tmp_path / "d1")
    assert data.extra["provenance"]["entry"]["seed"] == 11
    assert data.episodes["embodiment"].tolist() == ["Panda"] * 4 + ["Sawyer"] * 2


def test_complete_dataset_is_skipped(tmp_path: Path) -> None:
    collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    before = content_hash(tmp_path / "d1")
    make = MakeCounter()
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=make)
    assert res.skipped and make.calls == [] and res.episodes == 6
    assert content_hash(tmp_path / "d1") == before


def test_killed_build_leaves_no_dataset_and_its_leftover_is_replaced(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt):  # killed while collecting the second cell
        collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter(fail_after=1))
    assert not (tmp_path / "d1").exists()
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "missing"
    # a half-written folder of a dead worker (killed while writing)
    leftover = tmp_path / f"d1.tmp-{_dead_pid()}"
    (leftover / "meta").mkdir(parents=True)
    (leftover / "meta" / "info.json").write_text("{")
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not res.skipped and not leftover.exists()
    validate_dataset(tmp_path / "d1")
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "built"


def test_kill_during_write_then_resume(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = collect_mod.write_dataset

    def dies_half_way(root: Path, *a: object, **k: object) -> None:
        real(root, *a, **k)  # type: ignore[arg-type]
        (root / "meta" / "stats.json").unlink()
        raise KeyboardInterrupt("killed after writing part of the files")

    monkeypatch.setattr(collect_mod, "write_dataset", dies_half_way)
    with pytest.raises(KeyboardInterrupt):
        collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not (tmp_path / "d1").exists() and len(list(tmp_path.glob("d1.tmp-*"))) == 1
    monkeypatch.setattr(collect_mod, "write_dataset", real)
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not res.skipped and list(tmp_path.glob("d1.tmp-*")) == []
    validate_dataset(tmp_path / "d1")


def test_changed_entry_is_stale_and_rebuilt(tmp_path: Path) -> None:
    collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    bigger = dataclasses.replace(ENTRY, episodes=8)
    assert dataset_status(tmp_path, bigger, PROFILES["teleop"]) == "stale"
    res = collect_dataset(bigger, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not res.skipped and res.episodes == 8
    assert json.loads((tmp_path / "d1/meta/info.json").read_text())["total_episodes"] == 8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d1"]


def test_code_hash_covers_the_demonstration_code_only(tmp_path: Path) -> None:
    for rel in ["envs/experts.py", "envs/tasks/stack.py", "envs/collect/collect.py",
                "embodiments/jaco.toml", "envs/tests/test_x.py", "envs/README.md"]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(f"# {rel}\n")
    h0 = collect_mod.code_hash(tmp_path)
    assert collect_mod.code_hash(tmp_path) == h0  # a pure function of the files
    (tmp_path / "envs/tests/test_x.py").write_text("changed\n")
    (tmp_path / "envs/README.md").write_text("changed\n")
    for rel in collect_mod.CODE_EXCLUDE:  # checks, perf helpers, wrappers, recordings
        (tmp_path / rel).write_text("changed\n")
    assert collect_mod.code_hash(tmp_path) == h0  # tests, docs and those do not count
    for rel in ["envs/experts.py", "envs/tasks/stack.py", "embodiments/jaco.toml"]:
        before = collect_mod.code_hash(tmp_path)
        (tmp_path / rel).write_text((tmp_path / rel).read_text() + "x = 1\n")
        assert collect_mod.code_hash(tmp_path) != before, rel
    # the real tree: every covered glob matches something (a renamed folder would hash nothing)
    for g in collect_mod.CODE_GLOBS:
        assert list(collect_mod.REPO_ROOT.glob(g)), g
    for rel in collect_mod.CODE_EXCLUDE:  # an excluded file that was renamed would count again
        assert (collect_mod.REPO_ROOT / rel).is_file(), rel


def test_dataset_built_by_other_code_is_stale_and_rebuilt(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "built"
    prov = json.loads((tmp_path / "d1/meta/pyramidbench.json").read_text())
    assert prov["code"] == collect_mod.code_hash()
    monkeypatch.setattr(collect_mod, "_code_hash_now", lambda: "0" * 64)  # the experts changed
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "stale"
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not res.skipped
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "built"


def test_control_path_is_part_of_the_fingerprint(tmp_path: Path) -> None:
    make = MakeCounter()
    collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=make, controller="robosuite")
    assert {c[3].get("controller") for c in make.calls} == {"robosuite"}
    prov = json.loads((tmp_path / "d1/meta/pyramidbench.json").read_text())
    assert prov["controller"] == "robosuite"
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"], "robosuite") == "built"
    # a native-controller corpus does not take demonstrations made by the robosuite controller
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"], "native") == "stale"
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"]) == "stale"  # native by default
    res = collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=MakeCounter())
    assert not res.skipped
    assert dataset_status(tmp_path, ENTRY, PROFILES["teleop"], "native") == "built"
    with pytest.raises(collect_mod.CollectError, match="unknown controller 'osc'"):
        collect_dataset(ENTRY, PROFILES["teleop"], tmp_path, make_env=make, controller="osc")


def test_same_entry_same_bytes(tmp_path: Path) -> None:
    for sub in ("a", "b"):
        collect_dataset(ENTRY, PROFILES["teleop"], tmp_path / sub, make_env=MakeCounter())
    assert content_hash(tmp_path / "a" / "d1") == content_hash(tmp_path / "b" / "d1")
    other = dataclasses.replace(ENTRY, seed=12)
    collect_dataset(other, PROFILES["teleop"], tmp_path / "c", make_env=MakeCounter())
    assert content_hash(tmp_path / "c" / "d1") != content_hash(tmp_path / "a" / "d1")


def test_failures_kept_or_dropped_by_profile(tmp_path: Path) -> None:
    play = PROFILES["play"]  # ~1 in 3 attempts abandoned part-way on the fake env
    entry = DatasetEntry("c", "play", ("Panda",), ("pick_place",), 12, 2)
    res = collect_dataset(entry, play, tmp_path / "keep", make_env=MakeCounter())
    assert res.attempts == 12 and 0 < res.successes < 12  # every attempt kept, failures too
    strict = dataclasses.replace(play, keep_failures=False)
    res2 = collect_dataset(entry, strict, tmp_path / "drop", make_env=MakeCounter())
    ok = read_dataset(tmp_path / "drop" / "c").episodes["success"]
    assert res2.attempts > res2.episodes and bool(np.all(ok))


def test_episode_seeds_are_distinct_and_stable() -> None:
    seeds = {episode_seed(5, r, "stack", a) for r in ("Panda", "Jaco") for a in range(50)}
    assert len(seeds) == 100
    assert episode_seed(5, "Panda", "stack", 0) == episode_seed(5, "Panda", "stack", 0)


def test_corpus_status_and_inspect(tmp_path: Path) -> None:
    split = tmp_path / "split.toml"
    split.write_text('unseen = ["UR5e", "Kinova3"]\n')
    rows = corpus_status("smoke", str(tmp_path / "out"), str(split))
    assert [r["status"] for r in rows] == ["missing"] * 3
    entry = DatasetEntry(**{k: v for k, v in rows[0].items() if k in ENTRY.fingerprint()}
                         | {"embodiments": tuple(rows[0]["embodiments"]),
                            "tasks": tuple(rows[0]["tasks"])})  # fmt: skip
    collect_dataset(entry, PROFILES[entry.profile], tmp_path / "out", make_env=MakeCounter())
    rows = corpus_status("smoke", str(tmp_path / "out"), str(split))
    assert [r["status"] for r in rows] == ["built", "missing", "missing"]
    info = inspect_dataset(str(tmp_path / "out" / entry.name), bench_schema=True)
    assert info["episodes"] == entry.episodes and len(info["content_hash"]) == 64
