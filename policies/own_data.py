"""A user's own LeRobot v3.0 datasets, with their own float state and action features, as the
training view (``RawDataset``) the proxy and the trainer learn from (``bench mix``).

``read_features(root, state_key, action_key)`` reads the two named float features (a list column
of D floats, or a scalar float column as D = 1) and the bookkeeping columns every v3.0 dataset has
(``episode_index``, ``frame_index``, ``task_index``, ``meta/tasks.parquet``), through the format
module's own helpers (``envs.collect.lerobot_v3``). What a dataset written by another tool lacks:

* ``embodiment``: the column where there is one, else ``info.json``'s ``robot_type``, else
  ``"unknown"`` (one embodiment per dataset: the normaliser's per-embodiment statistics);
* ``success``: the column where there is one, else all false (the proxy does not read it).

The per-embodiment statistics are computed from the frames (``embodiment_stats``, the function
the writer stores them with), so a dataset PyramidBench wrote gives the numbers ``read_frames``
gives. ``resolve_keys`` picks the keys when the user gives none, by the rule of
``harness/src/own_data.rs`` (which resolves them for ``bench mix`` and passes them on).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from envs.collect.lerobot_v3 import (
    ACTION,
    CODEBASE_VERSION,
    INFO_PATH,
    STATE,
    DatasetError,
    RawDataset,
    _float_rows,
    _read_json,
    _read_tasks,
    embodiment_stats,
)

BOOKKEEPING = ("episode_index", "frame_index", "task_index")
FLOAT_DTYPES = ("float16", "float32", "float64")


def float_features(info: dict[str, Any]) -> dict[str, int]:
    """The 1-D float features of ``info.json`` and their widths, in file order."""
    out: dict[str, int] = {}
    for key, ft in (info.get("features") or {}).items():
        shape = list(ft.get("shape") or [])
        if ft.get("dtype") in FLOAT_DTYPES and len(shape) == 1:
            out[key] = int(shape[0])
    return out


def resolve_keys(
    info: dict[str, Any], state_key: str | None = None, action_key: str | None = None
) -> tuple[str, str]:
    """(state key, action key): the given ones, else ``observation.state`` (without it, the only
    1-D float ``observation.*`` feature) and ``action``; each must be a 1-D float feature of
    ``info`` (the rule of ``harness/src/own_data.rs``)."""
    floats = float_features(info)
    have = ", ".join(floats) or "none"
    if state_key is None:
        obs = [k for k in floats if k.startswith("observation.")]
        if STATE in floats:
            state_key = STATE
        elif len(obs) == 1:
            state_key = obs[0]
        else:
            raise DatasetError(
                f"no {STATE!r} and {len(obs)} other observation.* float features "
                f"(float features: {have}); name the state key"
            )
    keys = (state_key, action_key or ACTION)
    for what, key in zip(("state", "action"), keys, strict=True):
        if key not in floats:
            raise DatasetError(
                f"{what} key {key!r} is no 1-D float feature (float features: {have})"
            )
    return keys


def _column(table: pa.Table, key: str, root: Path) -> np.ndarray:
    col = table.column(key)
    if pa.types.is_floating(col.type):
        return col.to_numpy().astype(np.float32).reshape(-1, 1)
    return _float_rows(table, key, root)


def read_features(root: str | Path, state_key: str, action_key: str) -> RawDataset:
    """The training view of the dataset at ``root`` with ``state_key`` / ``action_key`` as state
    and action; a ``DatasetError`` names the dataset and the defect."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: dataset folder does not exist")
    info = _read_json(root / INFO_PATH)
    if info.get("codebase_version") != CODEBASE_VERSION:
        got = info.get("codebase_version")
        raise DatasetError(f"{root}: codebase_version is {got!r}, expected {CODEBASE_VERSION!r}")
    try:
        resolve_keys(info, state_key, action_key)
    except DatasetError as e:
        raise DatasetError(f"{root}: {e}") from None
    files = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(f"{root}: no data/chunk-*/file-*.parquet files")
    wanted = [state_key, action_key, *BOOKKEEPING]
    optional = ("embodiment", "success")
    tables = []
    for f in files:
        names = pq.read_schema(f).names
        missing = [c for c in wanted if c not in names]
        if missing:
            raise DatasetError(f"{f}: missing column(s) {', '.join(missing)}")
        tables.append(pq.read_table(f, columns=wanted + [c for c in optional if c in names]))
    table = pa.concat_tables(tables, promote_options="permissive")
    if table.num_rows == 0:
        raise DatasetError(f"{root}: dataset has no frames")
    state = _column(table, state_key, root)
    action = _column(table, action_key, root)
    episode = table.column("episode_index").to_numpy().astype(np.int64)
    frame = table.column("frame_index").to_numpy().astype(np.int64)
    order = np.lexsort((frame, episode))
    state, action, episode, frame = state[order], action[order], episode[order], frame[order]
    task_index = table.column("task_index").to_numpy().astype(np.int64)[order]
    n = table.num_rows
    if "embodiment" in table.column_names:
        emb = np.asarray(table.column("embodiment").to_pylist(), dtype=object)[order]
        embodiment = [str(e) for e in emb]
    else:
        embodiment = [str(info.get("robot_type") or "unknown")] * n
    if "success" in table.column_names:
        success = np.asarray(table.column("success").to_numpy(zero_copy_only=False), bool)[order]
    else:
        success = np.zeros(n, bool)
    if not np.isfinite(state).all() or not np.isfinite(action).all():
        raise DatasetError(f"{root}: {state_key} or {action_key} has non-finite values")
    tasks = _read_tasks(root)
    if task_index.min() < 0 or task_index.max() >= len(tasks):
        raise DatasetError(f"{root}: task_index out of range of the {len(tasks)} tasks")
    state = np.ascontiguousarray(state)
    action = np.ascontiguousarray(action)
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
        stats_by_embodiment=embodiment_stats(state, action, embodiment),
    )


def reader(state_key: str, action_key: str) -> Callable[[str | Path], RawDataset]:
    """``read_features`` with the keys bound (the trainer's ``reader``)."""
    return functools.partial(read_features, state_key=state_key, action_key=action_key)
