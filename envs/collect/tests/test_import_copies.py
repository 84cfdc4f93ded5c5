"""Issue 33, cases 2 and 8: the content hash covers the normaliser's files (a same-size edit of
``meta/stats.json`` changes it), and an import that copies a known dataset, whole or by episode,
is refused naming it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from envs.collect.importing.leak import LeakError, check_not_a_copy
from envs.collect.lerobot_v3 import EpisodeData, content_hash, write_dataset


def _episodes(seed: int, n: int = 3) -> list[EpisodeData]:
    rng = np.random.default_rng(seed)
    return [
        EpisodeData(
            task="open the drawer",
            embodiment="Panda",
            states=rng.normal(size=(6, 40)).astype(np.float32),
            actions=rng.uniform(-1, 1, size=(6, 7)).astype(np.float32),
            success=np.array([0, 0, 0, 0, 0, 1], dtype=bool),
        )
        for _ in range(n)
    ]


def _write(root: Path, eps: list[EpisodeData]) -> str:
    write_dataset(root, eps, fps=20, profile="teleop", robot_type="Panda")
    return str(root)


def test_a_same_size_stats_edit_changes_the_content_hash(tmp_path: Path) -> None:
    d = _write(tmp_path / "d", _episodes(0))
    before = content_hash(d)
    stats = Path(d, "meta/stats.json")
    text = stats.read_text()
    # One digit of the first mean changed in place: same size, other statistics.
    at = text.index('"mean"')
    at += next(i for i, c in enumerate(text[at:]) if c in "123456789")
    edited = text[:at] + ("2" if text[at] == "1" else "1") + text[at + 1:]
    assert len(edited) == len(text) and json.loads(edited) != json.loads(text)
    stats.write_text(edited)
    assert content_hash(d) != before


def test_copies_and_near_copies_of_a_known_dataset_are_refused(tmp_path: Path) -> None:
    eps = _episodes(0)
    held = _write(tmp_path / "heldout-panda", eps)
    known = {"held-out dataset heldout-panda": held}
    copy = tmp_path / "x"
    shutil.copytree(held, copy)
    with pytest.raises(LeakError, match="copy of held-out dataset heldout-panda"):
        check_not_a_copy(str(copy), known)
    # One held-out episode among new ones, reindexed into another dataset.
    near = _write(tmp_path / "near", [*_episodes(5, 2), eps[1]])
    with pytest.raises(LeakError, match="shares 1 of its 3 episodes with held-out"):
        check_not_a_copy(near, known)
    # Unrelated data passes.
    check_not_a_copy(_write(tmp_path / "fresh", _episodes(9)), known)
