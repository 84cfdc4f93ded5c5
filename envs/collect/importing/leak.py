"""Imports that are copies of data the benchmark already holds (issue 33, case 2).

A held-out dataset imported under a new name would let the quality proxy score episodes it was
trained on (the proxy's held-out loss is its score), and a corpus dataset imported again would
count twice. Names are checked elsewhere; this checks content: an import whose content hash
equals a known dataset's is a copy, and one sharing any episode with a known dataset (the same
states and actions, whatever its episode indices or file layout) is a near-copy. Both are
refused, naming the dataset.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pyarrow as pa

from envs.collect.lerobot_v3 import ACTION, STATE, _read_parquet_dir, content_hash


class LeakError(ValueError):
    """An import that copies a held-out or corpus dataset."""


def episode_hashes(root: Path | str) -> set[str]:
    """SHA-256 of every episode's states and actions (float32 bytes, frame order)."""
    table: pa.Table = _read_parquet_dir(Path(root) / "data")
    ep = table.column("episode_index").to_numpy()
    states = np.asarray(table.column(STATE).to_pylist(), dtype=np.float32)
    actions = np.asarray(table.column(ACTION).to_pylist(), dtype=np.float32)
    frame = table.column("frame_index").to_numpy() if "frame_index" in table.column_names else None
    out: set[str] = set()
    for e in np.unique(ep):
        rows = np.flatnonzero(ep == e)
        if frame is not None:
            rows = rows[np.argsort(frame[rows], kind="stable")]
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(states[rows]).tobytes())
        h.update(b"|")
        h.update(np.ascontiguousarray(actions[rows]).tobytes())
        out.add(h.hexdigest())
    return out


def check_not_a_copy(path: str, known: dict[str, str]) -> None:
    """Raises when the dataset at ``path`` equals (content hash) or shares an episode with one
    of ``known`` (label -> dataset folder: held-out, corpus and imported datasets)."""
    mine = content_hash(path)
    episodes = episode_hashes(path)
    for label, other in sorted(known.items()):
        if Path(other).resolve() == Path(path).resolve() or not Path(other, "data").is_dir():
            continue
        if content_hash(other) == mine:
            raise LeakError(f"{path} is a copy of {label} ({other}): same content hash {mine[:12]}")
        shared = len(episodes & episode_hashes(other))
        if shared:
            raise LeakError(
                f"{path} shares {shared} of its {len(episodes)} episodes with {label} ({other})"
            )
