"""LeRobotDataset v3.0, the project's one module for the format (pyarrow only): writer, readers,
statistics, validator and content hash. Collection, imports, the training side (``policies``) and
the test fixtures all go through it.

Layout (one folder per dataset), as lerobot 0.6.1 writes and reads it::

    meta/info.json                          codebase_version "v3.0", fps, features, totals, paths
    meta/stats.json                         per numeric feature: min max mean std count q01..q99
    meta/stats_by_embodiment.json           ours: {embodiment: {observation.state, action: stats}}
    meta/pyramidbench.json                  ours, optional: the collection's provenance
    meta/tasks.parquet                      task_index (int64), task string as the pandas index
    meta/episodes/chunk-000/file-000.parquet  one row per episode (indices, tasks, stats/...)
    data/chunk-000/file-000.parquet         one row per frame, one row group per episode

Frame columns written by PyramidBench: observation.state float32[S] and action float32[A]
(fixed_size_list), embodiment (string), success (bool: task solved after this frame's action),
profile (string), timestamp (float32), frame_index, episode_index, index, task_index (int64).

Two readers: ``read_dataset`` (every column and the episode table, validated first: tools and
tests) and ``read_frames`` (the training view, ``RawDataset``: the columns a policy learns from,
rows in (episode, frame) order, the per-embodiment statistics from
``meta/stats_by_embodiment.json`` or, for a dataset without that file, computed from the frames
by the function that writes it, so both give the same numbers). ``read_frames(root, state_key,
action_key)`` reads a dataset of another tool with its own float state and action features
(``bench mix``; ``policies/own_data.py`` picks the keys).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

CODEBASE_VERSION = "v3.0"
STATE = "observation.state"
ACTION = "action"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 200
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
STATS_BY_EMBODIMENT_PATH = "meta/stats_by_embodiment.json"
PROVENANCE_PATH = "meta/pyramidbench.json"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)

STATE_NAMES = (
    ["eef_pos_x", "eef_pos_y", "eef_pos_z", "eef_quat_x", "eef_quat_y", "eef_quat_z", "eef_quat_w"]
    + ["gripper"]
    + [f"object_{i}" for i in range(32)]
)
ACTION7_NAMES = ["dx", "dy", "dz", "drx", "dry", "drz", "gripper"]
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
EPISODE_COLUMNS = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
)
# The columns ``read_frames`` needs (every dataset PyramidBench trains on has them).
FRAME_COLUMNS = (*DEFAULT_COLUMNS, STATE, ACTION, "embodiment", "success")
OWN_COLUMNS = ("episode_index", "frame_index", "task_index")  # besides a user's state and action
FLOAT_DTYPES = ("float16", "float32", "float64")


class DatasetError(ValueError):
    """A malformed dataset; the message is one line naming the dataset and the defect."""


@dataclass
class EpisodeData:
    """One recorded episode, as the collector hands it to the writer."""

    task: str  # natural-language task string
    embodiment: str
    states: np.ndarray  # float32[T, S]
    actions: np.ndarray  # float32[T, A]
    success: np.ndarray  # bool[T]
    seed: int = 0

    @property
    def length(self) -> int:
        return int(self.states.shape[0])


@dataclass
class LeRobotData:
    """A dataset read back: column arrays (string columns as numpy str arrays)."""

    root: Path
    info: dict[str, Any]
    stats: dict[str, dict[str, list[float]]]
    tasks: list[str]  # by task_index
    episodes: dict[str, np.ndarray]
    frames: dict[str, np.ndarray]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.info["total_frames"])

    @property
    def num_episodes(self) -> int:
        return int(self.info["total_episodes"])


@dataclass
class RawDataset:
    """The training view of one dataset (``read_frames``): rows in (episode_index, frame_index)
    order."""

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
    # {embodiment: {STATE: stats, ACTION: stats}}, one entry per embodiment of the frames
    stats_by_embodiment: dict[str, dict[str, dict[str, list[float]]]]

    @property
    def n_frames(self) -> int:
        return int(self.state.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(np.unique(self.episode).size)


@dataclass(frozen=True)
class DatasetSummary:
    name: str
    path: str
    episodes: int
    frames: int
    fps: int
    tasks: tuple[str, ...]
    robot_type: str | None
    features: tuple[str, ...]
    state_dim: int | None
    action_dim: int | None
    embodiments: tuple[str, ...]
    profiles: tuple[str, ...]
    success_rate: float | None  # episode-level, when a success column exists

    def to_json(self) -> str:
        return json.dumps(self.__dict__, sort_keys=True)


# ---------------------------------------------------------------- writer


def write_dataset(
    root: Path | str,
    episodes: Sequence[EpisodeData],
    *,
    fps: int,
    profile: str,
    robot_type: str | None = None,
    provenance: dict[str, Any] | None = None,
) -> Path:
    """Write ``episodes`` as a LeRobot v3.0 dataset into the (new or empty) folder ``root``;
    returns the folder. Not atomic by itself: the collector writes into a temporary sibling and
    renames it.

    ``provenance`` (JSON-able) goes to ``meta/pyramidbench.json``. Output bytes depend only on
    the inputs (no clock, no host), so the content hash is reproducible.
    """
    root = Path(root)
    if not episodes:
        raise DatasetError(f"{root.name}: refusing to write a dataset with no episodes")
    if root.exists() and any(root.iterdir()):
        raise DatasetError(f"{root}: destination folder is not empty")
    sdim, adim = episodes[0].states.shape[1], episodes[0].actions.shape[1]
    for i, ep in enumerate(episodes):
        t = ep.length
        if t == 0:
            raise DatasetError(f"{root.name}: episode {i} is empty")
        shapes = (ep.states.shape, ep.actions.shape, ep.success.shape)
        if shapes != ((t, sdim), (t, adim), (t,)):
            raise DatasetError(f"{root.name}: episode {i} arrays disagree in shape")

    tasks: list[str] = []
    for ep in episodes:
        if ep.task not in tasks:
            tasks.append(ep.task)
    task_of = {t: i for i, t in enumerate(tasks)}
    lengths = np.array([ep.length for ep in episodes], dtype=np.int64)
    ends = np.cumsum(lengths)
    starts = ends - lengths
    n = int(ends[-1])

    cols: dict[str, np.ndarray] = {
        "observation.state": np.concatenate([ep.states for ep in episodes]).astype(np.float32),
        "action": np.concatenate([ep.actions for ep in episodes]).astype(np.float32),
        "embodiment": np.concatenate([[ep.embodiment] * ep.length for ep in episodes]),
        "success": np.concatenate([ep.success for ep in episodes]).astype(bool),
        "profile": np.array([profile] * n),
        "timestamp": np.concatenate([np.arange(ep.length) / fps for ep in episodes]).astype(
            np.float32
        ),
        "frame_index": np.concatenate([np.arange(ep.length) for ep in episodes]).astype(np.int64),
        "episode_index": np.repeat(np.arange(len(episodes), dtype=np.int64), lengths),
        "index": np.arange(n, dtype=np.int64),
        "task_index": np.repeat(
            np.array([task_of[ep.task] for ep in episodes], dtype=np.int64), lengths
        ),
    }
    features = _features(sdim, adim)

    (root / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    table = pa.table({k: _arrow(cols[k], features[k]) for k in features})
    data_path = root / DATA_PATH.format(chunk_index=0, file_index=0)
    writer = pq.ParquetWriter(str(data_path), table.schema, compression="snappy")
    try:
        for s, e in zip(starts, ends, strict=True):
            writer.write_table(table.slice(int(s), int(e - s)))  # one row group per episode
    finally:
        writer.close()

    numeric = [k for k, f in features.items() if f["dtype"] not in ("string",)]
    ep_cols: dict[str, pa.Array] = {
        "episode_index": pa.array(np.arange(len(episodes), dtype=np.int64)),
        "tasks": pa.array([[ep.task] for ep in episodes], type=pa.list_(pa.string())),
        "length": pa.array(lengths),
        "data/chunk_index": pa.array(np.zeros(len(episodes), dtype=np.int64)),
        "data/file_index": pa.array(np.zeros(len(episodes), dtype=np.int64)),
        "dataset_from_index": pa.array(starts.astype(np.int64)),
        "dataset_to_index": pa.array(ends.astype(np.int64)),
    }
    per_ep = [
        {k: feature_stats(cols[k][int(s) : int(e)]) for k in numeric}
        for s, e in zip(starts, ends, strict=True)
    ]
    for k in numeric:
        for stat in per_ep[0][k]:
            typ = pa.list_(pa.int64()) if stat == "count" else pa.list_(pa.float64())
            ep_cols[f"stats/{k}/{stat}"] = pa.array([p[k][stat] for p in per_ep], type=typ)
    ep_cols["meta/episodes/chunk_index"] = pa.array(np.zeros(len(episodes), dtype=np.int64))
    ep_cols["meta/episodes/file_index"] = pa.array(np.zeros(len(episodes), dtype=np.int64))
    ep_cols["embodiment"] = pa.array([ep.embodiment for ep in episodes], type=pa.string())
    ep_cols["success"] = pa.array([bool(ep.success.any()) for ep in episodes], type=pa.bool_())
    ep_cols["profile"] = pa.array([profile] * len(episodes), type=pa.string())
    ep_cols["seed"] = pa.array([int(ep.seed) for ep in episodes], type=pa.int64())
    pq.write_table(pa.table(ep_cols), str(root / EPISODES_PATH.format(chunk_index=0, file_index=0)))

    _write_tasks(root / TASKS_PATH, tasks)
    stats = {k: feature_stats(cols[k]) for k in numeric}
    _write_json(root / STATS_PATH, stats)
    by_emb = embodiment_stats(cols[STATE], cols[ACTION], cols["embodiment"])
    _write_json(root / STATS_BY_EMBODIMENT_PATH, by_emb)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "fps": int(fps),
        "total_episodes": len(episodes),
        "total_frames": n,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
        "splits": {"train": f"0:{len(episodes)}"},
    }
    _write_json(root / INFO_PATH, info)
    if provenance is not None:
        _write_json(root / PROVENANCE_PATH, provenance)
    return root


def _features(sdim: int, adim: int) -> dict[str, dict[str, Any]]:
    snames = STATE_NAMES if sdim == len(STATE_NAMES) else [f"state_{i}" for i in range(sdim)]
    anames = ACTION7_NAMES if adim == 7 else [f"action_{i}" for i in range(adim)]
    scalar = {"shape": [1], "names": None}
    return {
        "observation.state": {"dtype": "float32", "shape": [sdim], "names": list(snames)},
        "action": {"dtype": "float32", "shape": [adim], "names": list(anames)},
        "embodiment": {"dtype": "string", **scalar},
        "success": {"dtype": "bool", **scalar},
        "profile": {"dtype": "string", **scalar},
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def _arrow(values: np.ndarray, feature: dict[str, Any]) -> pa.Array:
    dtype = feature["dtype"]
    if dtype == "string":
        return pa.array(values.tolist(), type=pa.string())
    typ = pa.from_numpy_dtype(np.dtype(dtype))
    if feature["shape"] == [1]:
        return pa.array(values, type=typ)
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=typ)
    return pa.FixedSizeListArray.from_arrays(flat, int(feature["shape"][0]))


def feature_stats(values: np.ndarray) -> dict[str, list[float]]:
    """LeRobot's statistics of one feature's frames ([N] or [N, D]), in float64: min, max, mean,
    std (population), count and the ``QUANTILES`` (q01, q10, q50, q90, q99), each a list."""
    x = np.asarray(values, dtype=np.float64)
    x = x.reshape(len(x), -1)
    out: dict[str, Any] = {
        "min": x.min(axis=0).tolist(),
        "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0).tolist(),
        "std": x.std(axis=0).tolist(),
        "count": [len(x)],
    }
    qs = np.quantile(x, QUANTILES, axis=0)
    for q, row in zip(QUANTILES, qs, strict=True):
        out[f"q{round(q * 100):02d}"] = row.tolist()
    return out


def embodiment_stats(
    state: np.ndarray, action: np.ndarray, embodiment: Sequence[str] | np.ndarray
) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``meta/stats_by_embodiment.json``: {embodiment: {STATE: stats, ACTION: stats}} over each
    embodiment's frames (``feature_stats``), embodiments sorted."""
    emb = np.asarray(embodiment)
    return {
        e: {STATE: feature_stats(state[emb == e]), ACTION: feature_stats(action[emb == e])}
        for e in sorted(set(emb.tolist()))
    }


def _write_tasks(path: Path, tasks: list[str]) -> None:
    # The pandas metadata makes `pd.read_parquet` restore the task strings as the index, which
    # is what lerobot's load_tasks expects (it writes the file with DataFrame.to_parquet).
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.3.3",
    }
    schema = pa.schema([("task_index", pa.int64()), ("task", pa.string())]).with_metadata(
        {"pandas": json.dumps(pandas_meta)}
    )
    table = pa.table(
        {"task_index": np.arange(len(tasks), dtype=np.int64), "task": tasks}, schema=schema
    )
    pq.write_table(table, str(path))


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2) + "\n")


# ---------------------------------------------------------------- reader


def read_dataset(root: Path | str, *, validate: bool = True) -> LeRobotData:
    """Read a v3.0 dataset, every column (ours or external; video features are not loaded)."""
    root = Path(root)
    if validate:
        validate_dataset(root)
    info = json.loads((root / INFO_PATH).read_text())
    stats = json.loads((root / STATS_PATH).read_text())
    tasks = _read_tasks(root)
    ep_table = _read_parquet_dir(root / "meta" / "episodes")
    episodes = {
        k: _column_numpy(ep_table.column(k))
        for k in ep_table.column_names
        if not k.startswith("stats/")
    }
    data = read_data_table(root)
    frames = {
        k: _column_numpy(data.column(k))
        for k, f in info["features"].items()
        if f["dtype"] not in ("video", "image") and k in data.column_names
    }
    prov = root / PROVENANCE_PATH
    extra = {"provenance": json.loads(prov.read_text())} if prov.exists() else {}
    return LeRobotData(root, info, stats, tasks, episodes, frames, extra)


def float_features(info: dict[str, Any]) -> dict[str, int]:
    """The 1-D float features of ``info.json`` and their widths, in file order."""
    out: dict[str, int] = {}
    for key, ft in (info.get("features") or {}).items():
        shape = list(ft.get("shape") or [])
        if ft.get("dtype") in FLOAT_DTYPES and len(shape) == 1:
            out[key] = int(shape[0])
    return out


def read_frames(
    root: str | os.PathLike[str], state_key: str | None = None, action_key: str | None = None
) -> RawDataset:
    """Read the frames a policy learns from; a ``DatasetError`` names the culprit on bad input.
    Lighter than the validator (run on import and collection): it checks the version, the
    columns, the widths and that every value is finite, and sorts rows by (episode_index,
    frame_index).

    Without keys, PyramidBench's frames: the columns ``FRAME_COLUMNS`` (all required), the
    per-embodiment statistics of ``meta/stats_by_embodiment.json``. With ``state_key`` and
    ``action_key`` (both; a user's own dataset, ``bench mix``): those two 1-D float features of
    ``info.json`` as state and action (a list column of D floats, or a scalar float column as
    D = 1) and the bookkeeping columns every v3.0 dataset has (``OWN_COLUMNS``); what a dataset
    of another tool lacks: ``embodiment`` is the column where there is one, else ``info.json``'s
    ``robot_type``, else ``"unknown"``; ``success`` the column, else all false (the proxy does
    not read it); the per-embodiment statistics are computed from the frames (the function the
    writer stores them with, so a dataset PyramidBench wrote gives the numbers of the default
    read)."""
    own = state_key is not None or action_key is not None
    if own and (state_key is None or action_key is None):
        raise DatasetError("read_frames: give both state_key and action_key, or neither")
    skey, akey = state_key or STATE, action_key or ACTION
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: dataset folder does not exist")
    info = _read_json(root / INFO_PATH)
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise DatasetError(
            f"{root}: codebase_version is {version!r}, expected {CODEBASE_VERSION!r}"
        )
    if own:
        floats = float_features(info)
        for what, key in (("state", skey), ("action", akey)):
            if key not in floats:
                have = ", ".join(floats) or "none"
                raise DatasetError(
                    f"{root}: {what} key {key!r} is no 1-D float feature (float features: {have})"
                )
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(f"{root}: no data/chunk-*/file-*.parquet files")
    required = [skey, akey, *OWN_COLUMNS] if own else list(FRAME_COLUMNS)
    tables = []
    for f in files:
        names = pq.read_schema(f).names
        missing = [c for c in required if c not in names]
        if missing:
            raise DatasetError(f"{f}: missing column(s) {', '.join(missing)}")
        extra = [c for c in ("embodiment", "success") if own and c in names]
        tables.append(pq.read_table(f, columns=[*required, *extra]))
    table = pa.concat_tables(tables, promote_options="permissive")
    if table.num_rows == 0:
        raise DatasetError(f"{root}: dataset has no frames")
    state = _float_column(table, skey, root)
    action = _float_column(table, akey, root)
    episode = table.column("episode_index").to_numpy().astype(np.int64)
    frame = table.column("frame_index").to_numpy().astype(np.int64)
    order = np.lexsort((frame, episode))
    if not np.array_equal(order, np.arange(order.size)):
        state, action, episode, frame = state[order], action[order], episode[order], frame[order]
    task_index = table.column("task_index").to_numpy().astype(np.int64)[order]
    n = table.num_rows
    if "embodiment" in table.column_names:
        embodiment = [str(e) for e in np.asarray(table.column("embodiment").to_pylist())[order]]
    else:
        embodiment = [str(info.get("robot_type") or "unknown")] * n
    if "success" in table.column_names:
        success = np.asarray(table.column("success").to_numpy(zero_copy_only=False), bool)[order]
    else:
        success = np.zeros(n, bool)
    if not np.isfinite(state).all() or not np.isfinite(action).all():
        raise DatasetError(f"{root}: {skey} or {akey} has non-finite values")
    tasks = _read_tasks(root)
    if task_index.min() < 0 or task_index.max() >= len(tasks):
        raise DatasetError(f"{root}: task_index out of range of the {len(tasks)} tasks")
    state = np.ascontiguousarray(state)
    action = np.ascontiguousarray(action)
    stats = (
        embodiment_stats(state, action, embodiment)
        if own
        else _read_embodiment_stats(root, state, action, embodiment)
    )
    return RawDataset(
        root=root,
        name=root.name,
        state=state,
        action=action,
        episode=episode,
        frame_index=frame,
        task_index=task_index,
        tasks=tasks,
        embodiment=embodiment,
        success=success,
        info=info,
        stats_by_embodiment=stats,
    )


def _read_embodiment_stats(
    root: Path, state: np.ndarray, action: np.ndarray, embodiment: list[str]
) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``meta/stats_by_embodiment.json``, which must cover every embodiment of the frames; for a
    dataset without the file (one written before the collector wrote it, or an import) the same
    statistics computed from the frames (the float32 frames round-trip exactly, so the numbers
    are the ones the writer would have stored)."""
    path = root / STATS_BY_EMBODIMENT_PATH
    if not path.exists():
        return embodiment_stats(state, action, embodiment)
    stats = _read_json(path)
    for e in sorted(set(embodiment)):
        have = stats.get(e)
        if not isinstance(have, dict) or STATE not in have or ACTION not in have:
            raise DatasetError(f"{path}: no {STATE}/{ACTION} statistics for embodiment {e!r}")
    return stats


def _float_column(table: pa.Table, name: str, root: Path) -> np.ndarray:
    """A float column as float32 [N, D]: a list-of-floats column, or a scalar one as D = 1."""
    col = table.column(name)
    if pa.types.is_floating(col.type):
        return col.to_numpy().astype(np.float32).reshape(-1, 1)
    return _float_rows(table, name, root)


def _float_rows(table: pa.Table, name: str, root: Path) -> np.ndarray:
    """A list-of-floats column as a float32 [N, D] array (every row of one width)."""
    col = table.column(name).combine_chunks()
    if not (pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type)):
        raise DatasetError(f"{root}: column {name!r} is {col.type}, expected a list of floats")
    lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
    if lengths.size and (lengths.min() != lengths.max()):
        raise DatasetError(f"{root}: column {name!r} has rows of different lengths")
    width = int(lengths[0]) if lengths.size else 0
    flat = pc.list_flatten(col).to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    return flat.reshape(len(col), width)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing") from None
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object")
    return data


def _read_tasks(root: Path) -> list[str]:
    if not (root / TASKS_PATH).is_file():
        raise DatasetError(f"{root}: missing {TASKS_PATH}")
    t = pq.read_table(str(root / TASKS_PATH))
    names = set(t.column_names)
    task_col = "task" if "task" in names else "__index_level_0__"
    if "task_index" not in names or task_col not in names:
        raise DatasetError(f"{root.name}: {TASKS_PATH} needs task_index and task columns")
    idx = t.column("task_index").to_numpy()
    strings = t.column(task_col).to_pylist()
    out = [""] * len(idx)
    for i, s in zip(idx.tolist(), strings, strict=True):
        if not 0 <= i < len(out):
            raise DatasetError(f"{root.name}: {TASKS_PATH} task_index {i} out of range")
        out[i] = str(s)
    return out


def _read_parquet_dir(folder: Path) -> pa.Table:
    paths = sorted(folder.glob("*/*.parquet"))
    if not paths:
        raise DatasetError(f"{folder.parent.parent.name}: no parquet files under {folder.name}/")
    return pa.concat_tables([pq.read_table(str(p)) for p in paths], promote_options="default")


def read_data_table(root: Path | str) -> pa.Table:
    """Every frame of the dataset at ``root`` as one arrow table (the data files in path order)."""
    return _read_parquet_dir(Path(root) / "data")


def _column_numpy(col: pa.ChunkedArray) -> np.ndarray:
    typ = col.type
    if pa.types.is_fixed_size_list(typ) or pa.types.is_list(typ) or pa.types.is_large_list(typ):
        if pa.types.is_string(typ.value_type) or pa.types.is_large_string(typ.value_type):
            return np.array(col.to_pylist(), dtype=object)
        arr = col.combine_chunks()
        lengths = pc.list_value_length(arr).to_numpy(zero_copy_only=False)
        if len(lengths) and (lengths == lengths[0]).all():
            flat = pc.list_flatten(arr).to_numpy(zero_copy_only=False)
            return flat.reshape(len(arr), int(lengths[0]))
        return np.array(col.to_pylist(), dtype=object)
    if pa.types.is_string(typ) or pa.types.is_large_string(typ):
        return np.array(col.to_pylist(), dtype=str)
    return col.to_numpy()


# ---------------------------------------------------------------- validator


def validate_dataset(root: Path | str, *, bench_schema: bool = False) -> DatasetSummary:
    """Check a v3.0 dataset folder; raise ``DatasetError`` with one line naming the defect.

    Checks: meta files present and parseable, codebase_version "v3.0", info totals, every
    non-video feature present as a data column with its dtype family and shape, episode
    bookkeeping (contiguous from/to indices, lengths, episode_index and frame_index), global
    ``index`` without gaps, task_index in range. ``bench_schema`` also requires PyramidBench's
    observation.state float32[40] and action float32[7].
    """
    root = Path(root)
    name = root.name

    def fail(msg: str) -> DatasetError:
        return DatasetError(f"dataset '{name}' ({root}): {msg}")

    if not root.is_dir():
        raise fail("not a folder")
    for rel in (INFO_PATH, STATS_PATH, TASKS_PATH):
        if not (root / rel).is_file():
            raise fail(f"missing {rel}")
    try:
        info = json.loads((root / INFO_PATH).read_text())
        json.loads((root / STATS_PATH).read_text())
    except json.JSONDecodeError as e:
        raise fail(f"invalid JSON in meta: {e}") from None
    if not isinstance(info, dict):
        raise fail(f"{INFO_PATH} is not an object")
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise fail(f"codebase_version is {version!r}, expected {CODEBASE_VERSION!r}")
    for key in ("fps", "features", "total_episodes", "total_frames", "data_path"):
        if key not in info:
            raise fail(f"{INFO_PATH} lacks '{key}'")
    features = info["features"]
    if not isinstance(features, dict):
        raise fail(f"{INFO_PATH} 'features' is not an object")
    for col in DEFAULT_COLUMNS:
        if col not in features:
            raise fail(f"feature '{col}' missing from {INFO_PATH}")
    if not sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        raise fail("missing meta/episodes/chunk-*/file-*.parquet")
    try:
        tasks = _read_tasks(root)
        eps = _read_parquet_dir(root / "meta" / "episodes")
    except (pa.ArrowException, OSError) as e:
        raise fail(f"unreadable meta parquet: {e}") from None
    except DatasetError as e:
        raise fail(str(e).split(": ", 1)[-1]) from None
    for col in EPISODE_COLUMNS:
        if col not in eps.column_names:
            raise fail(f"column '{col}' missing from meta/episodes")
    n_eps = eps.num_rows
    if n_eps != info["total_episodes"]:
        raise fail(f"meta/episodes has {n_eps} rows but total_episodes is {info['total_episodes']}")

    ep_chunk = eps.column("data/chunk_index").to_numpy()
    ep_file = eps.column("data/file_index").to_numpy()
    for c, f in sorted(set(zip(ep_chunk.tolist(), ep_file.tolist(), strict=True))):
        rel = str(info["data_path"]).format(chunk_index=c, file_index=f)
        if not (root / rel).is_file():
            raise fail(f"missing data file {rel}")
    try:
        data = read_data_table(root)
    except (pa.ArrowException, OSError) as e:
        raise fail(f"unreadable data parquet: {e}") from None

    n = data.num_rows
    if n != info["total_frames"]:
        raise fail(f"data has {n} frames but total_frames is {info['total_frames']}")
    for key, ft in features.items():
        if ft.get("dtype") in ("video",):
            continue
        if key not in data.column_names:
            raise fail(f"column '{key}' missing from data")
        _check_column(fail, key, ft, data.column(key))
    if bench_schema:
        for key, dim in (("observation.state", 40), ("action", 7)):
            ft = features.get(key)
            if ft is None:
                raise fail(f"feature '{key}' missing (needed as a PyramidBench source)")
            if list(ft.get("shape", [])) != [dim] or ft.get("dtype") != "float32":
                raise fail(
                    f"feature '{key}' must be float32[{dim}], got {ft.get('dtype')}"
                    f"{list(ft.get('shape', []))}"
                )

    index = data.column("index").to_numpy()
    if n and not np.array_equal(index, np.arange(n)):
        bad = int(np.argmax(index != np.arange(n)))
        raise fail(f"index has a gap or disorder at row {bad} (value {int(index[bad])})")
    frm = eps.column("dataset_from_index").to_numpy()
    to = eps.column("dataset_to_index").to_numpy()
    length = eps.column("length").to_numpy()
    ep_idx = eps.column("episode_index").to_numpy()
    order = np.argsort(ep_idx, kind="stable")
    ep_idx, frm, to, length = ep_idx[order], frm[order], to[order], length[order]
    if not np.array_equal(ep_idx, np.arange(n_eps)):
        raise fail("meta/episodes episode_index is not 0..N-1")
    if n_eps and (frm[0] != 0 or to[-1] != n or not np.array_equal(frm[1:], to[:-1])):
        raise fail("episode frame ranges (dataset_from_index/to_index) are not contiguous")
    if not np.array_equal(to - frm, length):
        bad = int(np.argmax(to - frm != length))
        span = int(to[bad] - frm[bad])
        raise fail(f"episode {bad}: length {int(length[bad])} != to - from {span}")
    frame_ep = data.column("episode_index").to_numpy()
    if not np.array_equal(frame_ep, np.repeat(ep_idx, length)):
        raise fail("data episode_index disagrees with the meta/episodes frame ranges")
    frame_index = data.column("frame_index").to_numpy()
    expected_fi = np.arange(n) - np.repeat(frm, length)
    if not np.array_equal(frame_index, expected_fi):
        bad = int(np.argmax(frame_index != expected_fi))
        raise fail(f"frame_index does not restart at 0 per episode (row {bad})")
    task_index = data.column("task_index").to_numpy()
    if n and (task_index.min() < 0 or task_index.max() >= len(tasks)):
        raise fail(f"task_index out of range of the {len(tasks)} tasks in {TASKS_PATH}")

    cols = set(data.column_names)
    emb = tuple(sorted(set(data.column("embodiment").to_pylist()))) if "embodiment" in cols else ()
    prof = tuple(sorted(set(data.column("profile").to_pylist()))) if "profile" in cols else ()
    success_rate = None
    if "success" in eps.column_names:
        success_rate = float(np.mean(eps.column("success").to_numpy(zero_copy_only=False)))
    elif "success" in cols:
        s = data.column("success").to_numpy(zero_copy_only=False).astype(bool)
        success_rate = float(np.mean([s[a:b].any() for a, b in zip(frm, to, strict=True)]))

    def dim(key: str) -> int | None:
        ft = features.get(key)
        return int(ft["shape"][0]) if ft and ft.get("shape") else None

    return DatasetSummary(
        name=name,
        path=str(root),
        episodes=n_eps,
        frames=n,
        fps=int(info["fps"]),
        tasks=tuple(tasks),
        robot_type=info.get("robot_type"),
        features=tuple(features),
        state_dim=dim("observation.state"),
        action_dim=dim("action"),
        embodiments=emb,
        profiles=prof,
        success_rate=success_rate,
    )


def _check_column(fail: Any, key: str, ft: dict[str, Any], col: pa.ChunkedArray) -> None:
    dtype = str(ft.get("dtype"))
    shape = list(ft.get("shape") or [1])
    typ = col.type
    if dtype == "image":
        return
    is_list = (
        pa.types.is_fixed_size_list(typ) or pa.types.is_list(typ) or pa.types.is_large_list(typ)
    )
    if shape == [1] and not is_list:
        value_type = typ
    elif len(shape) == 1 and is_list:
        value_type = typ.value_type
        if pa.types.is_fixed_size_list(typ):
            if typ.list_size != shape[0]:
                raise fail(f"column '{key}' has {typ.list_size} values per row, info says {shape}")
        else:
            lens = pc.list_value_length(col.combine_chunks()).to_numpy(zero_copy_only=False)
            if len(lens) and (lens != shape[0]).any():
                bad = int(np.argmax(lens != shape[0]))
                got = int(lens[bad])
                raise fail(f"column '{key}' row {bad} has {got} values, info says {shape}")
    else:
        if len(shape) > 1:
            return  # multi-dimensional arrays (Array2D...) are not checked further
        raise fail(f"column '{key}' is {typ}, info says shape {shape}")
    family_ok = {
        "string": pa.types.is_string(value_type) or pa.types.is_large_string(value_type),
        "bool": pa.types.is_boolean(value_type),
    }.get(dtype)
    if family_ok is None:
        try:
            family_ok = value_type == pa.from_numpy_dtype(np.dtype(dtype))
        except TypeError:
            family_ok = True  # exotic dtype names are not ours to judge
    if not family_ok:
        raise fail(f"column '{key}' has type {value_type}, info says {dtype}")


# ---------------------------------------------------------------- content hash


NORMALISER_FILES = (STATS_PATH, "meta/stats_by_embodiment.json")


def content_hash(root: Path | str) -> str:
    """The dataset's identity: SHA-256 over every parquet file, then the normaliser's files
    (``meta/stats.json``, ``meta/stats_by_embodiment.json`` where present), each as
    length-prefixed relative path, size and bytes, parquet files in sorted path order. The one
    hash of the project: `bench data inspect` shows it and the quality cache
    (`policies.quality`) keys on it. The normaliser's files are in it because training reads
    them (an edit of the same size changes the trained policy); the other metadata JSON is left
    out: it is derived from the parquet files."""
    root = Path(root)
    h = hashlib.sha256()
    files = sorted(p for p in root.rglob("*.parquet") if p.is_file())
    if not files:
        raise DatasetError(f"{root}: no parquet files to hash")
    files += [root / n for n in NORMALISER_FILES if (root / n).is_file()]
    for p in files:
        rel = p.relative_to(root).as_posix().encode()
        h.update(len(rel).to_bytes(8, "little"))
        h.update(rel)
        h.update(p.stat().st_size.to_bytes(8, "little"))
        with p.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()
