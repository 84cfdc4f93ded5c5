"""The training side's view of LeRobot v3.0 datasets: frames as numpy arrays (and, for tests
and tools, a small fixture writer).

The format itself (constants, the collection writer, the validator, the content hash) lives in
one module, ``envs.collect.lerobot_v3``; this module takes its constants and hash from there.

One folder per dataset::

    meta/info.json                        features (shapes), fps, codebase_version "v3.0", templates
    meta/stats.json                       per feature: mean/std/min/max/q01/q99 (lists) and count
    meta/stats_by_embodiment.json         optional (ours): {embodiment: {feature: stats}}
    meta/tasks.parquet                    task (string), task_index (int64)
    meta/episodes/chunk-000/file-000.parquet
    data/chunk-000/file-000.parquet       timestamp, frame_index, episode_index, index, task_index,
                                          observation.state, action, embodiment, success

Only the data parquet files and meta/info.json are required by the reader; tasks.parquet gives the
task strings (without it task ``i`` is called ``"task_<i>"``), stats.json is required by the
normaliser (see ``policies.normalize``).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from envs.collect.lerobot_v3 import (
    ACTION,
    CHUNKS_SIZE,
    CODEBASE_VERSION,
    DATA_FILES_SIZE_IN_MB,
    DATA_PATH,
    STATE,
    VIDEO_FILES_SIZE_IN_MB,
    content_hash,
)
from policies.errors import PolicyError

__all__ = [
    "ACTION",
    "STATE",
    "Episode",
    "RawDataset",
    "content_hash",
    "read_dataset",
    "write_dataset",
]

REQUIRED_COLUMNS = (
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
    STATE,
    ACTION,
    "embodiment",
    "success",
)


@dataclass
class RawDataset:
    """One dataset's frames as numpy arrays, rows in (episode_index, frame_index) order."""

    root: Path
    name: str
    state: np.ndarray  # float32 [N, S]
    action: np.ndarray  # float32 [N, A]
    episode: np.ndarray  # int64 [N]
    frame_index: np.ndarray  # int64 [N]
    task_index: np.ndarray  # int64 [N], local to this dataset
    tasks: list[str]  # local task index -> task string
    embodiment: list[str]  # per frame
    success: np.ndarray  # bool [N]
    info: dict[str, Any]
    stats: dict[str, Any] | None
    stats_by_embodiment: dict[str, Any] | None

    @property
    def n_frames(self) -> int:
        return int(self.state.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(np.unique(self.episode).size)


def _list_column(table: pa.Table, name: str, root: Path) -> np.ndarray:
    col = table.column(name).combine_chunks()
    if not (pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type)):
        raise PolicyError(f"{root}: column {name!r} is {col.type}, expected a list of floats")
    lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
    if lengths.size and (lengths.min() != lengths.max()):
        raise PolicyError(f"{root}: column {name!r} has rows of different lengths")
    width = int(lengths[0]) if lengths.size else 0
    flat = pc.list_flatten(col).to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    return flat.reshape(len(col), width)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        with path.open() as f:
            data = json.load(f)
    except FileNotFoundError:
        raise PolicyError(f"{path}: missing") from None
    except json.JSONDecodeError as e:
        raise PolicyError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise PolicyError(f"{path}: expected a JSON object")
    return data


def _read_tasks(root: Path, n_local: int) -> list[str]:
    path = root / "meta" / "tasks.parquet"
    if not path.exists():
        return [f"task_{i}" for i in range(n_local)]
    table = pq.read_table(path)
    names = [n for n in table.column_names if n != "task_index"]
    string_cols = [n for n in names if pa.types.is_string(table.schema.field(n).type)]
    if "task_index" not in table.column_names or not string_cols:
        raise PolicyError(f"{path}: expected columns task (string) and task_index")
    col = "task" if "task" in string_cols else string_cols[0]
    idx = table.column("task_index").to_numpy()
    text = table.column(col).to_pylist()
    tasks = [f"task_{i}" for i in range(max(n_local, int(idx.max()) + 1 if idx.size else 0))]
    for i, t in zip(idx, text, strict=True):
        tasks[int(i)] = str(t)
    return tasks


def data_files(root: Path) -> list[Path]:
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise PolicyError(f"{root}: no data/chunk-*/file-*.parquet files")
    return files


def read_dataset(root: str | os.PathLike[str]) -> RawDataset:
    """Read one LeRobot v3.0 dataset folder; a clear error names the culprit on bad input."""
    root = Path(root)
    if not root.is_dir():
        raise PolicyError(f"{root}: dataset folder does not exist")
    info = _read_json(root / "meta" / "info.json")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise PolicyError(f"{root}: codebase_version is {version!r}, expected {CODEBASE_VERSION!r}")
    tables = []
    for f in data_files(root):
        t = pq.read_table(f)
        missing = [c for c in REQUIRED_COLUMNS if c not in t.column_names]
        if missing:
            raise PolicyError(f"{f}: missing column(s) {', '.join(missing)}")
        tables.append(t.select(list(REQUIRED_COLUMNS)))
    table = pa.concat_tables(tables, promote_options="permissive")
    if table.num_rows == 0:
        raise PolicyError(f"{root}: dataset has no frames")
    state = _list_column(table, STATE, root)
    action = _list_column(table, ACTION, root)
    episode = table.column("episode_index").to_numpy().astype(np.int64)
    frame = table.column("frame_index").to_numpy().astype(np.int64)
    order = np.lexsort((frame, episode))
    if not np.array_equal(order, np.arange(order.size)):
        state, action, episode, frame = state[order], action[order], episode[order], frame[order]
    task_index = table.column("task_index").to_numpy().astype(np.int64)[order]
    embodiment = [str(e) for e in np.asarray(table.column("embodiment").to_pylist())[order]]
    success = np.asarray(table.column("success").to_numpy(zero_copy_only=False), bool)[order]
    if not np.isfinite(state).all() or not np.isfinite(action).all():
        raise PolicyError(f"{root}: observation.state or action has non-finite values")
    stats_path = root / "meta" / "stats.json"
    stats = _read_json(stats_path) if stats_path.exists() else None
    by_emb_path = root / "meta" / "stats_by_embodiment.json"
    by_emb = _read_json(by_emb_path) if by_emb_path.exists() else None
    n_local = int(task_index.max()) + 1
    return RawDataset(
        root=root,
        name=root.name,
        state=np.ascontiguousarray(state),
        action=np.ascontiguousarray(action),
        episode=episode,
        frame_index=frame,
        task_index=task_index,
        tasks=_read_tasks(root, n_local),
        embodiment=embodiment,
        success=success,
        info=info,
        stats=stats,
        stats_by_embodiment=by_emb,
    )


# ----------------------------------------------------------------------------------------------
# Writing (tests, synthetic fixtures; the data helper may reuse it)


@dataclass
class Episode:
    state: np.ndarray  # [T, S]
    action: np.ndarray  # [T, A]
    task: str
    embodiment: str
    success: bool


def feature_stats(x: np.ndarray) -> dict[str, Any]:
    """LeRobot-style statistics of a [N, D] array (lists, plus count)."""
    x = np.asarray(x, np.float64)
    return {
        "mean": x.mean(0).tolist(),
        "std": x.std(0).tolist(),
        "min": x.min(0).tolist(),
        "max": x.max(0).tolist(),
        "q01": np.quantile(x, 0.01, axis=0).tolist(),
        "q99": np.quantile(x, 0.99, axis=0).tolist(),
        "count": [int(x.shape[0])],
    }


def _tasks_table(tasks: list[str]) -> pa.Table:
    # pandas metadata so that pandas (and lerobot) read "task" as the index, as LeRobot writes it.
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    schema = pa.schema(
        [("task_index", pa.int64()), ("task", pa.string())],
        metadata={b"pandas": json.dumps(pandas_meta).encode()},
    )
    return pa.table({"task_index": list(range(len(tasks))), "task": tasks}, schema=schema)


def write_dataset(
    root: str | os.PathLike[str], episodes: list[Episode], fps: int = 20
) -> Path:
    """Write ``episodes`` as a LeRobot v3.0 dataset folder at ``root`` (atomically: a temporary
    sibling folder renamed when whole). Returns the folder."""
    root = Path(root)
    if not episodes:
        raise PolicyError(f"{root}: no episodes to write")
    tasks = sorted({e.task for e in episodes})
    task_id = {t: i for i, t in enumerate(tasks)}
    s_dim = int(episodes[0].state.shape[1])
    a_dim = int(episodes[0].action.shape[1])
    cols: dict[str, list[Any]] = {c: [] for c in REQUIRED_COLUMNS}
    ep_rows: dict[str, list[Any]] = {
        "episode_index": [], "length": [], "tasks": [], "data/chunk_index": [],
        "data/file_index": [], "dataset_from_index": [], "dataset_to_index": [],
    }
    start = 0
    for ei, ep in enumerate(episodes):
        t_len = int(ep.state.shape[0])
        if ep.state.shape != (t_len, s_dim) or ep.action.shape != (t_len, a_dim):
            raise PolicyError(f"{root}: episode {ei} has inconsistent shapes")
        cols["timestamp"] += (np.arange(t_len, dtype=np.float32) / fps).tolist()
        cols["frame_index"] += list(range(t_len))
        cols["episode_index"] += [ei] * t_len
        cols["index"] += list(range(start, start + t_len))
        cols["task_index"] += [task_id[ep.task]] * t_len
        cols[STATE] += list(np.asarray(ep.state, np.float32))
        cols[ACTION] += list(np.asarray(ep.action, np.float32))
        cols["embodiment"] += [ep.embodiment] * t_len
        cols["success"] += [bool(ep.success)] * t_len
        for k, v in (("episode_index", ei), ("length", t_len), ("tasks", [ep.task]),
                     ("data/chunk_index", 0), ("data/file_index", 0),
                     ("dataset_from_index", start), ("dataset_to_index", start + t_len)):
            ep_rows[k].append(v)
        start += t_len
    data = pa.table({
        "timestamp": pa.array(cols["timestamp"], pa.float32()),
        "frame_index": pa.array(cols["frame_index"], pa.int64()),
        "episode_index": pa.array(cols["episode_index"], pa.int64()),
        "index": pa.array(cols["index"], pa.int64()),
        "task_index": pa.array(cols["task_index"], pa.int64()),
        STATE: pa.FixedSizeListArray.from_arrays(
            pa.array(np.concatenate(cols[STATE]).ravel(), pa.float32()), s_dim),
        ACTION: pa.FixedSizeListArray.from_arrays(
            pa.array(np.concatenate(cols[ACTION]).ravel(), pa.float32()), a_dim),
        "embodiment": pa.array(cols["embodiment"], pa.string()),
        "success": pa.array(cols["success"], pa.bool_()),
    })
    state_all = np.concatenate([e.state for e in episodes])
    action_all = np.concatenate([e.action for e in episodes])
    emb_all = np.concatenate([[e.embodiment] * e.state.shape[0] for e in episodes])
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ",".join(sorted({e.embodiment for e in episodes})),
        "total_episodes": len(episodes),
        "total_frames": start,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
        "fps": fps,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": {
            "timestamp": {"dtype": "float32", "shape": [1], "names": None},
            "frame_index": {"dtype": "int64", "shape": [1], "names": None},
            "episode_index": {"dtype": "int64", "shape": [1], "names": None},
            "index": {"dtype": "int64", "shape": [1], "names": None},
            "task_index": {"dtype": "int64", "shape": [1], "names": None},
            STATE: {"dtype": "float32", "shape": [s_dim], "names": None},
            ACTION: {"dtype": "float32", "shape": [a_dim], "names": None},
            "embodiment": {"dtype": "string", "shape": [1], "names": None},
            "success": {"dtype": "bool", "shape": [1], "names": None},
        },
    }
    stats = {STATE: feature_stats(state_all), ACTION: feature_stats(action_all)}
    by_emb = {
        e: {STATE: feature_stats(state_all[emb_all == e]),
            ACTION: feature_stats(action_all[emb_all == e])}
        for e in sorted(set(emb_all.tolist()))
    }
    tmp = root.with_name(root.name + ".tmp-write")
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    (tmp / "data" / "chunk-000").mkdir(parents=True)
    pq.write_table(data, tmp / "data" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.table(ep_rows), tmp / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    pq.write_table(_tasks_table(tasks), tmp / "meta" / "tasks.parquet")
    for name, obj in (("info.json", info), ("stats.json", stats),
                      ("stats_by_embodiment.json", by_emb)):
        with (tmp / "meta" / name).open("w") as f:
            json.dump(obj, f, indent=1)
    if root.exists():
        shutil.rmtree(root)
    os.replace(tmp, root)
    return root
