"""``bench data export``: built corpus datasets copied out for LeRobot's own loader.

Two smoke datasets are built through the binary into a temporary cache and exported. The export
is held to LeRobot v3.0's documented layout (``tests/lerobot_v3_spec.py``, written from LeRobot's
documentation, independent of the project's writer), and, where the LeRobot venv exists
(``scripts/lerobot-venv``), loaded with LeRobot 0.6.1 itself (``tests/lerobot_probe.py``) and
compared value by value with the parquet files read here with pyarrow.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lerobot_v3_spec as spec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("smoke-kin-panda-pick_place", "smoke-crowd-panda-stack")
LEROBOT_PY = Path(os.environ.get("PYRAMIDBENCH_LEROBOT_PYTHON",
                                 str(ROOT / ".venv-lerobot" / "bin" / "python")))


def _bench() -> str:
    return os.environ.get("PYRAMIDBENCH_BENCH", str(ROOT / "target" / "release" / "bench"))


def _run(cache: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYRAMIDBENCH_CACHE": str(cache)}
    return subprocess.run([_bench(), *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=900)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    t = tmp_path_factory.mktemp("export")
    cache, out = t / "cache", t / "out"
    built = _run(cache, "data", "build", "--preset", "smoke", "--only", ",".join(NAMES),
                 "--workers", "1")
    assert built.returncode == 0, built.stderr
    done = _run(cache, "data", "export", "--preset", "smoke", "--only", ",".join(NAMES),
                "--out", str(out))
    assert done.returncode == 0, done.stderr
    return {"cache": cache, "out": out, "stdout": done.stdout, "tmp": t}


def _files(d: Path) -> dict[str, bytes]:
    """Every exported file and its bytes; the folder lock (it holds the pid of whichever `bench`
    last took it) is bookkeeping, not output."""
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != ".export.lock"}


def _frames(root: Path) -> pa.Table:
    return pa.concat_tables([pq.read_table(p) for p in sorted((root / "data").rglob("*.parquet"))])


def test_export_copies_the_built_datasets_and_lists_them(exported: dict[str, Any]) -> None:
    out = exported["out"]
    index = json.loads((out / "export.json").read_text())
    assert index["codebase_version"] == "v3.0"
    assert [d["name"] for d in index["datasets"]] == sorted(NAMES)
    for row in index["datasets"]:
        name = row["name"]
        assert row["repo_id"] == f"pyramidbench/{name}"
        assert row["root"] == f"pyramidbench/{name}"
        src = exported["cache"] / "corpus" / "smoke" / name
        dst = out / row["root"]
        assert _files(dst) == _files(src), name  # the very bytes the corpus stage built
        assert row["episodes"] == 2
        assert row["frames"] == _frames(dst).num_rows
        assert row["heldout"] is False
        inspected = _run(exported["cache"], "data", "inspect", name, "--preset", "smoke", "--json")
        assert inspected.returncode == 0, inspected.stderr
        assert row["content_hash"] == json.loads(inspected.stdout)["content_hash"]
    assert f'LeRobotDataset("pyramidbench/{NAMES[0]}", root=' in exported["stdout"]
    assert not [p for p in (out / "pyramidbench").iterdir() if ".tmp-" in p.name]


def test_the_export_has_lerobot_v3s_documented_layout(exported: dict[str, Any]) -> None:
    for name in NAMES:
        got = spec.check(exported["out"] / "pyramidbench" / name)
        assert got["episodes"] == 2
        assert got["frames"] == _frames(exported["out"] / "pyramidbench" / name).num_rows
        assert {"observation.state", "action", "timestamp", "index"} <= set(got["features"])
        assert len(got["tasks"]) == 1


def _rewrite_episodes(root: Path, col: str, fn: Any) -> None:
    p = next((root / "meta" / "episodes").rglob("*.parquet"))
    t = pq.read_table(p)
    i = t.column_names.index(col)
    vals = fn(np.asarray(t.column(col).to_pylist()))
    t = t.set_column(i, col, pa.array(vals, type=t.schema.field(col).type))
    pq.write_table(t, p)


def _edit_json(path: Path, fn: Any) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


def _ranges_off(root: Path) -> None:
    _rewrite_episodes(root, "dataset_to_index", lambda v: v - np.eye(1, len(v), 0, dtype=int)[0])


def _stats_off(root: Path) -> None:
    _edit_json(root / "meta/stats.json",
               lambda s: s["action"].__setitem__("mean", [m + 0.01 for m in s["action"]["mean"]]))


def _v2_file_name(root: Path) -> None:
    f = root / "data/chunk-000/file-000.parquet"
    f.rename(f.with_name("episode_000000.parquet"))


BROKEN = {
    "codebase_version": (lambda r: _edit_json(r / "meta/info.json", lambda i: i.update(
        codebase_version="v2.1")), "codebase_version 'v2.1'"),
    "data_path": (lambda r: _edit_json(r / "meta/info.json", lambda i: i.update(
        data_path="data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet")),
        "data_path"),
    "splits": (lambda r: _edit_json(r / "meta/info.json", lambda i: i.pop("splits")),
               "lacks 'splits'"),
    "v2 file name": (_v2_file_name, "is not chunk-XXX/file-YYY.parquet"),
    "episode ranges": (_ranges_off, "to - from != length"),
    "stats": (_stats_off, "stats 'action' mean disagrees"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_the_layout_check_fails_on_a_departure_from_the_format(
        exported: dict[str, Any], tmp_path: Path, case: str) -> None:
    root = tmp_path / "ds"
    shutil.copytree(exported["out"] / "pyramidbench" / NAMES[0], root)
    spec.check(root)  # intact copy passes
    breaker, needle = BROKEN[case]
    breaker(root)
    with pytest.raises(spec.SpecError, match=re.escape(needle)):
        spec.check(root)


def _refused(cache: Path, args: list[str], needle: str) -> None:
    r = _run(cache, *args)
    assert r.returncode != 0, args
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and needle in last, r.stderr


def test_bad_exports_are_refused_in_one_line_and_write_nothing(exported: dict[str, Any]) -> None:
    cache, out = exported["cache"], exported["out"]
    before = _files(out)
    base = ["data", "export", "--preset", "smoke", "--out", str(out)]
    _refused(cache, [*base, "--only", NAMES[0]], "exists (pass --force to replace it)")
    _refused(cache, [*base, "--only", "no-such-set"], "unknown dataset 'no-such-set'")
    _refused(cache, [*base, "--only", "smoke-play-xarm7-stack"],
             "'smoke-play-xarm7-stack' is missing; build it first: bench data build "
             "--preset smoke --only smoke-play-xarm7-stack")
    # the whole corpus without --only: the unbuilt one is named before anything is copied
    _refused(cache, [*base, "--force"], "is missing; build it first")
    assert _files(out) == before
    # --force replaces one dataset and keeps the other's row
    again = _run(cache, *base, "--only", NAMES[1], "--force")
    assert again.returncode == 0, again.stderr
    assert _files(out) == before


@pytest.mark.skipif(not LEROBOT_PY.is_file(),
                    reason=f"no LeRobot venv at {LEROBOT_PY}: make it with scripts/lerobot-venv "
                    "(lerobot 0.6.1 needs Python >= 3.12 and numpy >= 2, so it cannot join the "
                    "project's venv, locked at Python 3.11 and numpy 1.26.4)")
def test_lerobot_itself_loads_the_export(exported: dict[str, Any]) -> None:
    out = exported["out"]
    roots = {f"pyramidbench/{n}": str(out / "pyramidbench" / n) for n in NAMES}
    chunk = 5
    req = {"datasets": roots, "multi_root": str(out), "indices": [0, 1, 7], "chunk": chunk}
    hf = exported["tmp"] / "hf-home"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1",
           "HF_HOME": str(hf), "HF_LEROBOT_HOME": str(hf / "lerobot")}
    r = subprocess.run([str(LEROBOT_PY), str(ROOT / "tests" / "lerobot_probe.py"),
                        json.dumps(req)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-4000:]
    line = [x for x in r.stdout.splitlines() if x.startswith("PROBE_JSON ")][-1]
    got = json.loads(line[len("PROBE_JSON "):])
    total = 0
    for repo_id, root in roots.items():
        g = got[repo_id]
        info = json.loads((Path(root) / "meta/info.json").read_text())
        t = _frames(Path(root))
        eps = pq.read_table(next((Path(root) / "meta/episodes").rglob("*.parquet")))
        tasks = pq.read_table(Path(root) / "meta/tasks.parquet").column("task").to_pylist()
        n = t.num_rows
        total += n
        assert (g["len"], g["num_episodes"], g["fps"]) == (n, 2, info["fps"])
        assert g["features"] == sorted(info["features"])
        assert g["tasks"] == tasks
        assert g["from"] == eps.column("dataset_from_index").to_pylist()
        assert g["to"] == eps.column("dataset_to_index").to_pylist()
        action = np.asarray(t.column("action").to_pylist(), dtype=np.float32)
        state = np.asarray(t.column("observation.state").to_pylist(), dtype=np.float32)
        for i, item in g["items"].items():
            i = int(i)
            assert np.array_equal(np.asarray(item["action"], dtype=np.float32), action[i])
            assert np.array_equal(np.asarray(item["observation.state"], dtype=np.float32),
                                  state[i])
            assert item["index"] == i
            assert item["episode_index"] == t.column("episode_index")[i].as_py()
            assert item["task"] == tasks[t.column("task_index")[i].as_py()]
            assert item["embodiment"] == t.column("embodiment")[i].as_py()
        mean = json.loads((Path(root) / "meta/stats.json").read_text())["action"]["mean"]
        assert np.allclose(g["stats_action_mean"], mean)
        # an action chunk: K frames of the episode, padded past its end (episode 0 ends at to[0])
        assert np.array_equal(np.asarray(g["chunk_first"], dtype=np.float32), action[:chunk])
        assert g["chunk_first_pad"] == [False] * chunk
        end0 = g["to"][0]
        last = np.asarray(g["chunk_last0"], dtype=np.float32)
        assert np.array_equal(last[0], action[end0 - 1])
        assert g["chunk_last0_pad"] == [False] + [True] * (chunk - 1)
        assert g["episode1_len"] == g["to"][1] - g["from"][1]
        assert g["episode1_first"]["index"] == g["from"][1]
        assert g["episode1_first"]["episode_index"] == 1
    assert got["__multi__"]["len"] == total
    assert got["__multi__"]["last_dataset_index"] == len(NAMES) - 1
