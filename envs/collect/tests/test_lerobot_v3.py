from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from envs.collect.lerobot_v3 import (
    ACTION,
    STATE,
    STATS_BY_EMBODIMENT_PATH,
    DatasetError,
    EpisodeData,
    content_hash,
    read_dataset,
    read_frames,
    validate_dataset,
    write_dataset,
)

DATA = "data/chunk-000/file-000.parquet"


def _episodes(seed: int = 0) -> list[EpisodeData]:
    rng = np.random.default_rng(seed)
    out = []
    cells = [
        (5, "open the drawer", "Panda"),
        (3, "stack", "Sawyer"),
        (7, "open the drawer", "IIWA"),
    ]
    for i, (n, task, robot) in enumerate(cells):
        succ = np.zeros(n, dtype=bool)
        succ[-1] = i != 1
        out.append(
            EpisodeData(
                task=task,
                embodiment=robot,
                states=rng.normal(size=(n, 40)).astype(np.float32),
                actions=rng.uniform(-1, 1, size=(n, 7)).astype(np.float32),
                success=succ,
                seed=100 + i,
            )
        )
    return out


@pytest.fixture()
def ds(tmp_path: Path) -> Path:
    root = tmp_path / "toy"
    write_dataset(root, _episodes(), fps=20, profile="teleop", robot_type="Panda,Sawyer,IIWA")
    return root


def test_round_trip(ds: Path) -> None:
    eps = _episodes()
    data = read_dataset(ds)
    np.testing.assert_array_equal(
        data.frames["observation.state"], np.concatenate([e.states for e in eps])
    )
    np.testing.assert_array_equal(data.frames["action"], np.concatenate([e.actions for e in eps]))
    np.testing.assert_array_equal(data.frames["success"], np.concatenate([e.success for e in eps]))
    assert data.frames["embodiment"].tolist() == ["Panda"] * 5 + ["Sawyer"] * 3 + ["IIWA"] * 7
    assert set(data.frames["profile"].tolist()) == {"teleop"}
    assert data.tasks == ["open the drawer", "stack"]
    np.testing.assert_array_equal(data.frames["task_index"], [0] * 5 + [1] * 3 + [0] * 7)
    np.testing.assert_array_equal(
        data.frames["frame_index"], list(range(5)) + list(range(3)) + list(range(7))
    )
    np.testing.assert_allclose(data.frames["timestamp"][5:8], [0, 0.05, 0.1], rtol=1e-6)
    np.testing.assert_array_equal(data.frames["index"], np.arange(15))
    np.testing.assert_array_equal(data.episodes["dataset_from_index"], [0, 5, 8])
    np.testing.assert_array_equal(data.episodes["dataset_to_index"], [5, 8, 15])
    np.testing.assert_array_equal(data.episodes["success"], [True, False, True])
    assert data.episodes["tasks"].tolist() == [["open the drawer"], ["stack"], ["open the drawer"]]
    assert data.info["codebase_version"] == "v3.0" and data.info["splits"] == {"train": "0:3"}
    # stats against numpy on the concatenated columns
    a = np.concatenate([e.actions for e in eps]).astype(np.float64)
    np.testing.assert_allclose(data.stats["action"]["mean"], a.mean(0), rtol=1e-6)
    np.testing.assert_allclose(data.stats["action"]["q99"], np.quantile(a, 0.99, axis=0), rtol=1e-6)
    assert data.stats["action"]["count"] == [15]
    schema = pq.read_schema(ds / DATA)
    assert schema.field("observation.state").type == pa.list_(pa.float32(), 40)
    assert pq.ParquetFile(ds / DATA).num_row_groups == 3  # one row group per episode


def test_summary(ds: Path) -> None:
    s = validate_dataset(ds, bench_schema=True)
    assert (s.episodes, s.frames, s.fps) == (3, 15, 20)
    assert s.embodiments == ("IIWA", "Panda", "Sawyer") and s.profiles == ("teleop",)
    assert s.success_rate == pytest.approx(2 / 3)
    assert json.loads(s.to_json())["frames"] == 15


def test_content_hash_is_reproducible_and_sensitive(tmp_path: Path, ds: Path) -> None:
    other = tmp_path / "toy2"
    write_dataset(other, _episodes(), fps=20, profile="teleop", robot_type="Panda,Sawyer,IIWA")
    assert content_hash(ds) == content_hash(other)
    third = tmp_path / "toy3"
    write_dataset(
        third, _episodes(seed=1), fps=20, profile="teleop", robot_type="Panda,Sawyer,IIWA"
    )
    assert content_hash(third) != content_hash(ds)


def _rewrite_data(root: Path, fn: object) -> None:
    t = pq.read_table(root / DATA)
    pq.write_table(fn(t), root / DATA)  # type: ignore[operator]


def _info(root: Path, fn: object) -> None:
    p = root / "meta/info.json"
    info = json.loads(p.read_text())
    fn(info)  # type: ignore[operator]
    p.write_text(json.dumps(info))


def _drop(name: str) -> object:
    return lambda t: t.drop_columns([name])


def _set_index(t: pa.Table) -> pa.Table:
    idx = np.arange(t.num_rows)
    idx[7:] += 1
    return t.set_column(t.schema.get_field_index("index"), "index", pa.array(idx))


def _short_state(t: pa.Table) -> pa.Table:
    s = t.column("observation.state").combine_chunks()
    vals = s.flatten().to_numpy().reshape(-1, 40)[:, :39].reshape(-1)
    arr = pa.FixedSizeListArray.from_arrays(pa.array(vals), 39)
    return t.set_column(t.schema.get_field_index("observation.state"), "observation.state", arr)


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (lambda r: (r / "meta/stats.json").unlink(), "missing meta/stats.json"),
        (lambda r: (r / "meta/tasks.parquet").unlink(), "missing meta/tasks.parquet"),
        (lambda r: shutil.rmtree(r / "meta/episodes"), "missing meta/episodes"),
        (lambda r: (r / DATA).unlink(), "missing data file data/chunk-000/file-000.parquet"),
        (
            lambda r: _info(r, lambda i: i.update(codebase_version="v2.1")),
            "codebase_version is 'v2.1'",
        ),
        (lambda r: _info(r, lambda i: i.update(total_frames=16)), "total_frames is 16"),
        (lambda r: _rewrite_data(r, _drop("action")), "column 'action' missing from data"),
        (lambda r: _rewrite_data(r, _short_state), "'observation.state' has 39 values per row"),
        (lambda r: _rewrite_data(r, _set_index), "index has a gap or disorder at row 7"),
        (lambda r: (r / "meta/info.json").write_text("{"), "invalid JSON"),
    ],
)
def test_validator_errors(ds: Path, damage: object, needle: str) -> None:
    damage(ds)  # type: ignore[operator]
    with pytest.raises(DatasetError) as e:
        validate_dataset(ds)
    msg = str(e.value)
    assert needle in msg, msg
    assert "'toy'" in msg and "\n" not in msg


def test_bench_schema_rejects_other_dims(tmp_path: Path) -> None:
    eps = _episodes()
    for e in eps:
        e.actions = e.actions[:, :4]
    write_dataset(tmp_path / "mw", eps, fps=20, profile="x")
    validate_dataset(tmp_path / "mw")  # a valid LeRobot dataset ...
    with pytest.raises(DatasetError, match=r"'action' must be float32\[7\]"):
        validate_dataset(tmp_path / "mw", bench_schema=True)  # ... but not a PyramidBench source


LEROBOT_PY = os.environ.get("LEROBOT_PYTHON", "/tmp/lerobot-venv/bin/python")


@pytest.mark.skipif(not Path(LEROBOT_PY).exists(), reason="no throwaway lerobot venv")
def test_lerobot_loads_it(ds: Path) -> None:
    script = Path(__file__).with_name("lerobot_check.py")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(ds.parent / "hf")}
    env.pop("PYTHONPATH", None)
    out = subprocess.run([LEROBOT_PY, str(script), str(ds)], capture_output=True, text=True,
                         env=env, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["num_frames"] == 15 and got["num_episodes"] == 3
    assert got["item7_task"] == "stack" and got["item7_embodiment"] == "Sawyer"
    np.testing.assert_allclose(got["item7_action"], _episodes()[1].actions[2], rtol=1e-6)


def test_content_hash_is_the_documented_digest_of_the_parquet_files(tmp_path: Path) -> None:
    import hashlib

    (tmp_path / "data").mkdir()
    (tmp_path / "meta").mkdir()
    (tmp_path / "data" / "b.parquet").write_bytes(b"BB")
    (tmp_path / "a.parquet").write_bytes(b"A")
    (tmp_path / "meta" / "info.json").write_text("{}")
    want = hashlib.sha256()
    for rel, data in (("a.parquet", b"A"), ("data/b.parquet", b"BB")):
        want.update(len(rel).to_bytes(8, "little") + rel.encode())
        want.update(len(data).to_bytes(8, "little") + data)
    assert content_hash(tmp_path) == want.hexdigest()
    # Metadata is not part of the identity: the quality cache keeps its key.
    (tmp_path / "meta" / "info.json").write_text('{"fps": 20}')
    assert content_hash(tmp_path) == want.hexdigest()


# ---------------------------------------------------------------- the training view


def test_read_frames_round_trip(ds: Path) -> None:
    eps = _episodes()
    raw = read_frames(ds)
    assert raw.n_frames == 15 and raw.n_episodes == 3 and raw.name == "toy"
    np.testing.assert_array_equal(raw.state, np.concatenate([e.states for e in eps]))
    np.testing.assert_array_equal(raw.action, np.concatenate([e.actions for e in eps]))
    np.testing.assert_array_equal(raw.success, np.concatenate([e.success for e in eps]))
    assert raw.embodiment == [e.embodiment for e in eps for _ in range(e.length)]
    assert [raw.tasks[i] for i in raw.task_index] == [e.task for e in eps for _ in range(e.length)]
    assert raw.episode.tolist() == [0] * 5 + [1] * 3 + [2] * 7
    assert raw.state.dtype == np.float32 and raw.info["fps"] == 20


def test_read_frames_sorts_rows_by_episode_and_frame(ds: Path) -> None:
    t = pq.read_table(ds / DATA)
    pq.write_table(t.take(np.random.default_rng(0).permutation(t.num_rows)), ds / DATA)
    raw = read_frames(ds)
    assert raw.episode.tolist() == [0] * 5 + [1] * 3 + [2] * 7
    assert raw.frame_index.tolist() == [*range(5), *range(3), *range(7)]
    np.testing.assert_array_equal(raw.state, np.concatenate([e.states for e in _episodes()]))


def test_read_frames_names_the_culprit(tmp_path: Path, ds: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        read_frames(tmp_path / "nope")
    _rewrite_data(ds, _drop("action"))
    with pytest.raises(DatasetError, match="missing column.*action"):
        read_frames(ds)
    _info(ds, lambda i: i.update(codebase_version="v2.1"))
    with pytest.raises(DatasetError, match="codebase_version is 'v2.1'"):
        read_frames(ds)
    _info(ds, lambda i: i.update(codebase_version="v3.0"))
    shutil.rmtree(ds / "data")
    with pytest.raises(DatasetError, match="no data"):
        read_frames(ds)


def test_stats_by_embodiment_are_each_robots_frames_and_read_alike_without_the_file(
    ds: Path,
) -> None:
    eps = _episodes()
    stored = json.loads((ds / STATS_BY_EMBODIMENT_PATH).read_text())
    assert sorted(stored) == ["IIWA", "Panda", "Sawyer"]
    for e in eps:  # one episode per robot in the toy dataset
        for key, x in ((STATE, e.states), (ACTION, e.actions)):
            got = stored[e.embodiment][key]
            x64 = x.astype(np.float64)
            np.testing.assert_allclose(got["mean"], x64.mean(0), rtol=1e-12)
            np.testing.assert_allclose(got["std"], x64.std(0), rtol=1e-12)
            np.testing.assert_allclose(got["q10"], np.quantile(x64, 0.1, axis=0), rtol=1e-12)
            assert got["count"] == [e.length]
    assert read_frames(ds).stats_by_embodiment == stored
    (ds / STATS_BY_EMBODIMENT_PATH).unlink()  # a dataset written before the file existed
    assert read_frames(ds).stats_by_embodiment == stored  # exactly the same numbers


# The sha256 of every file of a small mixed dataset, as the writer wrote it before the format
# module was merged (issue 30; stats_by_embodiment.json is new): caches built before then stay
# valid. Parquet bytes name the pyarrow version, so the check runs with the version that made it.
GOLDEN_PYARROW = "19.0.1"
GOLDEN = {
    "data/chunk-000/file-000.parquet":
        "52d58f7d87ef85e64f167fd549b26a35ccf67ac1bc4311d28bcd077e64e6b1ba",
    "meta/episodes/chunk-000/file-000.parquet":
        "a6c5c4e341450e3e18e36aa1af1db4046a28accc561d713cbce8f09a294fe350",
    "meta/info.json":
        "e2a623171860f859217319c3b43eff17ab232dce9b9ddbd0d76ef91efce7e003",
    "meta/pyramidbench.json":
        "549b29d5ab0ac668791fec3faf37d7e22f2749c2e191d5aaf801b284ed6f70e5",
    "meta/stats.json":
        "989644ab42df23611fac5092dfb559163732b8641ed1b3ed0981b86c978d1cd6",
    "meta/stats_by_embodiment.json":
        "efb7b50afa70cd90288e64691672846b9f98da582da8e9ca897fac312422df84",
    "meta/tasks.parquet":
        "08ebf462ba98863387d1f6aa50a24cef83e2b672d28b4ed52b2090a862d98bd7",
}


@pytest.mark.skipif(pa.__version__ != GOLDEN_PYARROW, reason="hashes recorded with pyarrow 19.0.1")
def test_writer_output_is_byte_for_byte_what_it_was(tmp_path: Path) -> None:
    import hashlib

    rng = np.random.default_rng(7)

    def ep(task: str, emb: str, t: int, seed: int) -> EpisodeData:
        s = rng.normal(size=(t, 40)).astype(np.float32)
        a = rng.uniform(-1, 1, size=(t, 7)).astype(np.float32)
        succ = np.zeros(t, bool)
        succ[-1] = seed % 2 == 0
        return EpisodeData(task, emb, s, a, succ, seed)

    episodes = [ep("stack", "Panda", 9, 1), ep("open the drawer", "Sawyer", 5, 2),
                ep("stack", "IIWA", 12, 3), ep("stack", "Panda", 7, 4)]  # fmt: skip
    root = write_dataset(tmp_path / "mixed", episodes, fps=20, profile="teleop",
                         robot_type="Panda,Sawyer,IIWA",
                         provenance={"fingerprint": "abc", "attempts": 5})  # fmt: skip
    got = {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
           for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip
    assert got == GOLDEN
