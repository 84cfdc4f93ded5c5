from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from policies.errors import PolicyError
from policies.lerobot import content_hash, read_dataset, write_dataset
from policies.synthetic import make_episodes


def test_round_trip(tmp_path: Path) -> None:
    eps = make_episodes(5, 7, seed=0, embodiments=("Panda", "UR5e"), tasks=("lift", "drawer"))
    root = write_dataset(tmp_path / "d", eps)
    ds = read_dataset(root)
    assert ds.n_frames == 35 and ds.n_episodes == 5
    np.testing.assert_array_equal(ds.state, np.concatenate([e.state for e in eps]))
    np.testing.assert_array_equal(ds.action, np.concatenate([e.action for e in eps]))
    assert ds.embodiment == [e.embodiment for e in eps for _ in range(7)]
    assert [ds.tasks[i] for i in ds.task_index] == [e.task for e in eps for _ in range(7)]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert info["features"]["observation.state"]["shape"] == [40]
    t = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    typ = t.schema.field("observation.state").type
    assert pa.types.is_fixed_size_list(typ) and typ.list_size == 40
    assert typ.value_type == pa.float32()


def test_rows_sorted_by_episode_and_frame(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "d", make_episodes(3, 4, seed=0))
    f = root / "data" / "chunk-000" / "file-000.parquet"
    t = pq.read_table(f)
    pq.write_table(t.take(np.random.default_rng(0).permutation(t.num_rows)), f)
    ds = read_dataset(root)
    assert ds.episode.tolist() == [0] * 4 + [1] * 4 + [2] * 4
    assert ds.frame_index.tolist() == [0, 1, 2, 3] * 3
    orig = t.column("observation.state").to_pylist()
    np.testing.assert_array_equal(ds.state, np.asarray(orig, np.float32))


def test_content_hash_tracks_data(tmp_path: Path) -> None:
    a = write_dataset(tmp_path / "a", make_episodes(2, 5, seed=0))
    b = write_dataset(tmp_path / "b", make_episodes(2, 5, seed=0))
    c = write_dataset(tmp_path / "c", make_episodes(2, 5, seed=1))
    assert content_hash(a) == content_hash(b) != content_hash(c)


def test_bad_datasets_name_the_culprit(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "d", make_episodes(2, 5, seed=0))
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["codebase_version"] = "v2.1"
    info_path.write_text(json.dumps(info))
    with pytest.raises(PolicyError, match="codebase_version"):
        read_dataset(root)
    root2 = write_dataset(tmp_path / "e", make_episodes(2, 5, seed=0))
    f = root2 / "data" / "chunk-000" / "file-000.parquet"
    pq.write_table(pq.read_table(f).drop_columns(["action"]), f)
    with pytest.raises(PolicyError, match="missing column.*action"):
        read_dataset(root2)
    shutil.rmtree(root2 / "data")
    with pytest.raises(PolicyError, match="no data"):
        read_dataset(root2)
    with pytest.raises(PolicyError, match="does not exist"):
        read_dataset(tmp_path / "nope")
