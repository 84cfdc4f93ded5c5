"""An independent check of a folder against the LeRobotDataset v3.0 layout as LeRobot documents it.

Written from LeRobot's own documentation of the v3.0 format (the dataset layout page and the
``meta/info.json`` of datasets LeRobot publishes), not from ``envs/collect/lerobot_v3.py``: it
imports nothing of the project, so it can hold the project's writer to the documented format.

The documented layout::

    meta/info.json       codebase_version "v3.0", robot_type, fps, total_episodes, total_frames,
                         total_tasks, chunks_size, data_files_size_in_mb, video_files_size_in_mb,
                         splits {"train": "0:N"}, data_path, video_path, features
    meta/stats.json      per feature: min, max, mean, std, count (and quantiles)
    meta/tasks.parquet   task_index, the task string as the (pandas) index
    meta/episodes/chunk-XXX/file-YYY.parquet   one row per episode: episode_index, tasks,
                         length, data/chunk_index, data/file_index, dataset_from_index,
                         dataset_to_index, meta/episodes/chunk_index, meta/episodes/file_index
    data/chunk-XXX/file-YYY.parquet            one row per frame: the features' columns
    videos/<key>/chunk-XXX/file-YYY.mp4        (video features only)
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
INFO_KEYS = (
    "codebase_version", "robot_type", "fps", "total_episodes", "total_frames", "total_tasks",
    "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "splits", "data_path",
    "video_path", "features",
)
DEFAULT_FEATURES = {
    "timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
    "task_index": "int64",
}
EPISODE_COLUMNS = (
    "episode_index", "tasks", "length", "data/chunk_index", "data/file_index",
    "dataset_from_index", "dataset_to_index", "meta/episodes/chunk_index",
    "meta/episodes/file_index",
)
STATS = ("min", "max", "mean", "std", "count")
CHUNK_FILE = re.compile(r"chunk-\d{3}/file-\d{3}\.parquet")


class SpecError(AssertionError):
    """The folder departs from the documented v3.0 layout; the message says where."""


def check(root: Path | str) -> dict[str, Any]:
    """Checks ``root``; returns {episodes, frames, tasks, features} or raises ``SpecError``."""
    root = Path(root)

    def need(cond: bool, msg: str) -> None:
        if not cond:
            raise SpecError(f"{root.name}: {msg}")

    for rel in ("meta/info.json", "meta/stats.json", "meta/tasks.parquet"):
        need((root / rel).is_file(), f"missing {rel}")
    info = json.loads((root / "meta/info.json").read_text())
    for key in INFO_KEYS:
        need(key in info, f"meta/info.json lacks {key!r}")
    need(info["codebase_version"] == "v3.0", f"codebase_version {info['codebase_version']!r}")
    need(isinstance(info["fps"], int) and info["fps"] > 0, "fps is not a positive integer")
    need(info["data_path"] == DATA_PATH, f"data_path {info['data_path']!r} != {DATA_PATH!r}")
    features: dict[str, Any] = info["features"]
    videos = [k for k, f in features.items() if f.get("dtype") == "video"]
    allowed = (VIDEO_PATH,) if videos else (None, VIDEO_PATH)
    need(info["video_path"] in allowed, f"video_path {info['video_path']!r}")
    need(info["splits"] == {"train": f"0:{info['total_episodes']}"},
         f"splits {info['splits']!r} do not cover the {info['total_episodes']} episodes")
    for key, ft in features.items():
        need({"dtype", "shape", "names"} <= set(ft), f"feature {key!r} lacks dtype/shape/names")
        need(isinstance(ft["shape"], list) and all(isinstance(d, int) for d in ft["shape"]),
             f"feature {key!r} shape {ft['shape']!r} is not a list of ints")
    for key, dtype in DEFAULT_FEATURES.items():
        need(key in features, f"default feature {key!r} missing")
        need(features[key]["dtype"] == dtype and features[key]["shape"] == [1],
             f"default feature {key!r} is {features[key]['dtype']}{features[key]['shape']}")

    # file names: the chunk/file pattern everywhere, nothing else under data/ and meta/episodes/
    for sub in ("data", "meta/episodes"):
        files = sorted(p.relative_to(root / sub).as_posix() for p in (root / sub).rglob("*")
                       if p.is_file())
        need(bool(files), f"no files under {sub}/")
        for f in files:
            need(bool(CHUNK_FILE.fullmatch(f)), f"{sub}/{f} is not chunk-XXX/file-YYY.parquet")

    # tasks: task_index 0..T-1 with the strings as the pandas index
    tasks_t = pq.read_table(root / "meta/tasks.parquet")
    pandas_meta = json.loads((tasks_t.schema.metadata or {}).get(b"pandas", b"{}"))
    index_cols = pandas_meta.get("index_columns", [])
    need(len(index_cols) == 1 and isinstance(index_cols[0], str),
         "meta/tasks.parquet has no string index (the task) for pandas")
    need(tasks_t.column("task_index").to_pylist() == list(range(tasks_t.num_rows)),
         "meta/tasks.parquet task_index is not 0..T-1")
    tasks = [str(t) for t in tasks_t.column(index_cols[0]).to_pylist()]
    need(info["total_tasks"] == len(tasks), f"total_tasks {info['total_tasks']} != {len(tasks)}")

    # episodes metadata
    ep_files = sorted((root / "meta/episodes").rglob("*.parquet"))
    eps = pa.concat_tables([pq.read_table(p) for p in ep_files], promote_options="default")
    for col in EPISODE_COLUMNS:
        need(col in eps.column_names, f"meta/episodes lacks column {col!r}")
    need(eps.num_rows == info["total_episodes"],
         f"{eps.num_rows} episode rows, total_episodes {info['total_episodes']}")
    ep = {c: eps.column(c).to_pylist() for c in EPISODE_COLUMNS}
    need(ep["episode_index"] == list(range(eps.num_rows)), "episode_index is not 0..E-1")
    for c, f in zip(ep["meta/episodes/chunk_index"], ep["meta/episodes/file_index"], strict=True):
        rel = f"meta/episodes/chunk-{c:03d}/file-{f:03d}.parquet"
        need((root / rel).is_file(), f"episode rows point at missing {rel}")

    # frames, per data file the episodes point at
    numeric = [k for k, f in features.items() if f["dtype"] not in ("video", "image", "string")]
    frames: dict[str, list[np.ndarray]] = {k: [] for k in numeric}
    total = 0
    pointed = sorted(set(zip(ep["data/chunk_index"], ep["data/file_index"], strict=True)))
    need(len(pointed) == len(list((root / "data").rglob("*.parquet"))),
         "a data file no episode points at")
    for c, f in pointed:
        rel = DATA_PATH.format(chunk_index=c, file_index=f)
        need((root / rel).is_file(), f"episode rows point at missing {rel}")
        t = pq.read_table(root / rel)
        for key in features:
            if features[key]["dtype"] != "video":
                need(key in t.column_names, f"{rel} lacks column {key!r}")
        index = t.column("index").to_numpy()
        episode_of = t.column("episode_index").to_numpy()
        task_of = t.column("task_index").to_numpy()
        frame_index = t.column("frame_index").to_numpy()
        for i in range(eps.num_rows):
            if (ep["data/chunk_index"][i], ep["data/file_index"][i]) != (c, f):
                continue
            lo, hi = ep["dataset_from_index"][i], ep["dataset_to_index"][i]
            need(hi - lo == ep["length"][i], f"episode {i}: to - from != length")
            rows = np.nonzero((index >= lo) & (index < hi))[0]
            need(len(rows) == hi - lo, f"episode {i}: {len(rows)} frames in {rel}, {hi - lo} due")
            need(bool((episode_of[rows] == i).all()), f"episode {i}: frames of another episode")
            need(np.array_equal(frame_index[rows], np.arange(hi - lo)),
                 f"episode {i}: frame_index is not 0..length-1")
            need(all(tasks[k] in ep["tasks"][i] for k in set(task_of[rows].tolist())),
                 f"episode {i}: its frames' task is not in its tasks {ep['tasks'][i]!r}")
        total += t.num_rows
        for k in numeric:
            frames[k].append(np.asarray(t.column(k).to_pylist(), dtype=np.float64)
                             .reshape(t.num_rows, -1))
    need(total == info["total_frames"], f"{total} frames, total_frames {info['total_frames']}")
    need(sum(ep["length"]) == total, "episode lengths do not add up to the frames")

    # stats: recomputed from the frames
    stats = json.loads((root / "meta/stats.json").read_text())
    for k in numeric:
        need(k in stats, f"meta/stats.json lacks {k!r}")
        for s in STATS:
            need(s in stats[k], f"meta/stats.json {k!r} lacks {s!r}")
        x = np.concatenate(frames[k])
        need(stats[k]["count"] == [len(x)], f"stats {k!r} count {stats[k]['count']} != {len(x)}")
        for s, want in (("min", x.min(0)), ("max", x.max(0)), ("mean", x.mean(0)),
                        ("std", x.std(0))):
            got = np.asarray(stats[k][s], dtype=np.float64).reshape(-1)
            need(got.shape == want.shape and np.allclose(got, want, rtol=1e-6, atol=1e-6),
                 f"stats {k!r} {s} disagrees with the frames")
    return {"episodes": eps.num_rows, "frames": total, "tasks": tasks,
            "features": sorted(features)}
