"""``bench data import`` checks: an external LeRobot v3.0 dataset becomes a source only if it
could have been a manifest entry.

- its name is a valid dataset name (``[A-Za-z0-9][A-Za-z0-9_.-]*``: no comma, no path parts)
  and clashes with no dataset of any corpus manifest (``envs/collect/corpus/*.toml``);
- it passes the LeRobot v3.0 validator with PyramidBench's schema (``observation.state``
  float32[40], ``action`` float32[7], the shapes every corpus dataset has);
- it names its embodiments (``embodiment`` column or ``robot_type``), all of them seen robots of
  the embodiment split (an unseen robot in training data would make "unseen" a lie);
- every floating-point value of every numeric column is finite.

``ImportError_`` carries one line naming the dataset and the culprit.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from envs.collect.lerobot_v3 import INFO_PATH, read_data_table, validate_dataset
from envs.collect.manifest import CORPUS_DIR, DEFAULT_SPLIT_PATH, ManifestError, load_manifest

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class ImportCheckError(ValueError):
    """An import refused; one line naming the dataset and what is wrong."""


def corpus_names(corpus_dir: Path = CORPUS_DIR) -> dict[str, str]:
    """Every dataset name of every manifest in ``corpus_dir`` -> the manifest file naming it."""
    out: dict[str, str] = {}
    for p in sorted(corpus_dir.glob("*.toml")):
        if p.name == "profiles.toml":
            continue
        try:
            m = load_manifest(p)
        except ManifestError:
            continue  # a broken manifest is reported when it is used, not here
        for e in m.entries:
            out.setdefault(e.name, p.name)
    return out


def split_robots(split_path: Path = DEFAULT_SPLIT_PATH) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(seen, unseen) robots of the embodiment split file."""
    raw = tomllib.loads(Path(split_path).read_text())
    return tuple(raw.get("seen", ())), tuple(raw.get("unseen", ()))


def _non_finite(col: pa.ChunkedArray) -> int | None:
    """Row of the first NaN/inf value of a float (or list-of-float) column, else None."""
    typ = col.type
    arr = col.combine_chunks()
    if pa.types.is_fixed_size_list(typ) or pa.types.is_list(typ) or pa.types.is_large_list(typ):
        if not pa.types.is_floating(typ.value_type):
            return None
        lens = pc.list_value_length(arr).to_numpy(zero_copy_only=False).astype(np.int64)
        flat = pc.list_flatten(arr).to_numpy(zero_copy_only=False)
        bad = ~np.isfinite(flat)
        if not bad.any():
            return None
        first = int(np.argmax(bad))
        return int(np.searchsorted(np.cumsum(lens), first, side="right"))
    if pa.types.is_floating(typ):
        vals = arr.to_numpy(zero_copy_only=False)
        bad = ~np.isfinite(vals)
        return int(np.argmax(bad)) if bad.any() else None
    return None


def check_import(
    path: str,
    name: str,
    corpus_dir: str | None = None,
    split_path: str | None = None,
) -> dict[str, Any]:
    """Validate ``path`` as import ``name``; the dataset summary (as ``inspect_dataset``) when it
    passes, ``ImportCheckError`` (one line) when not."""
    root = Path(path)
    where = f"import '{name}' ({root})"
    if not NAME.match(name):
        raise ImportCheckError(
            f"import name {name!r} is not a dataset name ([A-Za-z0-9][A-Za-z0-9_.-]*: no comma, "
            "space or slash); pass --name"
        )
    clash = corpus_names(Path(corpus_dir) if corpus_dir else CORPUS_DIR).get(name)
    if clash is not None:
        raise ImportCheckError(
            f"import name '{name}' is already a corpus dataset (in {clash}); pass another --name"
        )
    try:
        summary = validate_dataset(root, bench_schema=True)
    except Exception as e:  # DatasetError and anything the reader raised: one line
        raise ImportCheckError(f"{where}: {e}") from None
    seen, unseen = split_robots(Path(split_path) if split_path else DEFAULT_SPLIT_PATH)
    robots = set(summary.embodiments)
    if summary.robot_type:
        robots |= {r.strip() for r in str(summary.robot_type).split(",") if r.strip()}
    if not robots:
        raise ImportCheckError(
            f"{where}: names no embodiment (no 'embodiment' column and no robot_type in "
            f"{INFO_PATH}); a source must say which robot it shows"
        )
    for r in sorted(robots):
        if r in unseen:
            raise ImportCheckError(
                f"{where}: embodiment '{r}' is in the unseen split (embodiments/split.toml); "
                "unseen robots appear only in evaluation"
            )
        if r not in seen:
            raise ImportCheckError(
                f"{where}: embodiment '{r}' is not a seen robot (seen: {', '.join(seen)})"
            )
    data = read_data_table(root)
    for col in data.column_names:
        row = _non_finite(data.column(col))
        if row is not None:
            raise ImportCheckError(
                f"{where}: column '{col}' has a NaN or infinite value at row {row}"
            )
    return dict(summary.__dict__)
