"""``bench data import`` checks (issue 19, case 6): each bad dataset is refused in one line
naming the culprit; a good one passes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from envs.collect.importing.validate import ImportCheckError, check_import, corpus_names
from envs.collect.lerobot_v3 import EpisodeData, write_dataset
from envs.collect.manifest import load_manifest


def _write(
    root: Path,
    robot: str = "Panda",
    adim: int = 7,
    poison: float | None = None,
    robot_type: str | None = "Panda",
) -> Path:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(6, adim)).astype(np.float32)
    if poison is not None:
        actions[4, 2] = poison
    ep = EpisodeData(
        task="open the drawer",
        embodiment=robot,
        states=rng.normal(size=(6, 40)).astype(np.float32),
        actions=actions,
        success=np.array([0, 0, 0, 0, 0, 1], dtype=bool),
    )
    write_dataset(root, [ep], fps=20, profile="teleop", robot_type=robot_type)
    return root


def test_a_clean_seen_robot_dataset_passes(tmp_path: Path) -> None:
    s = check_import(str(_write(tmp_path / "mine")), "mine")
    assert s["episodes"] == 1 and s["frames"] == 6 and s["action_dim"] == 7


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"robot": "UR5e", "robot_type": "UR5e"}, "embodiment 'UR5e' is in the unseen split"),
        ({"robot": "Kinova3", "robot_type": None}, "embodiment 'Kinova3' is in the unseen split"),
        ({"robot": "R2D2", "robot_type": None}, "embodiment 'R2D2' is not a seen robot"),
        ({"poison": float("nan")}, "column 'action' has a NaN or infinite value at row 4"),
        ({"poison": float("inf")}, "column 'action' has a NaN or infinite value at row 4"),
        ({"adim": 3}, "feature 'action' must be float32[7], got float32[3]"),
    ],
)
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the writer's stats of a NaN column
def test_bad_datasets_are_refused_in_one_line(
    tmp_path: Path, kwargs: dict[str, object], needle: str
) -> None:
    root = _write(tmp_path / "bad", **kwargs)  # type: ignore[arg-type]
    with pytest.raises(ImportCheckError) as e:
        check_import(str(root), "bad")
    msg = str(e.value)
    assert needle in msg and "\n" not in msg, msg


@pytest.mark.parametrize("name", ["a,b", "has space", "../up", ".hidden", ""])
def test_invalid_names_are_refused(tmp_path: Path, name: str) -> None:
    with pytest.raises(ImportCheckError, match="not a dataset name"):
        check_import(str(_write(tmp_path / "ok")), name)


def test_a_name_of_a_corpus_dataset_is_refused(tmp_path: Path) -> None:
    taken = load_manifest("smoke").entries[0].name  # independent of corpus_names()
    assert taken in corpus_names()
    with pytest.raises(ImportCheckError, match=f"'{taken}' is already a corpus dataset"):
        check_import(str(_write(tmp_path / "ok")), taken)
