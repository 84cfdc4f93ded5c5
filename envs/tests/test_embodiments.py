from pathlib import Path

import pytest

import embodiments

ROBOTS = {"Panda", "Sawyer", "IIWA", "UR5e", "Kinova3", "Jaco", "XArm7"}


def test_seven_robots_defined() -> None:
    assert set(embodiments.names()) == ROBOTS
    for r in ROBOTS:
        e = embodiments.load(r)
        assert e.controller == "OSC_POSE"
        assert len(e.gripper_open_qpos) == len(e.gripper_closed_qpos) > 0


def test_default_split_holds_out_ur5e_and_kinova3() -> None:
    sp = embodiments.load_split()
    assert set(sp.unseen) == {"UR5e", "Kinova3"}
    assert set(sp.seen) == ROBOTS - {"UR5e", "Kinova3"}
    assert sp.is_unseen("UR5e") and not sp.is_unseen("Panda")
    with pytest.raises(ValueError, match="held out"):
        sp.require_seen("Kinova3")
    sp.require_seen("Panda")


def test_split_rejects_robot_in_both_lists(tmp_path: Path) -> None:
    f = tmp_path / "split.toml"
    f.write_text('seen = ["Panda", "UR5e"]\nunseen = ["UR5e", "Kinova3"]\n')
    with pytest.raises(ValueError, match="UR5e"):
        embodiments.load_split(f)


def test_split_rejects_unknown_robot(tmp_path: Path) -> None:
    f = tmp_path / "split.toml"
    f.write_text('seen = ["Panda"]\nunseen = ["Baxter"]\n')
    with pytest.raises(ValueError, match="Baxter"):
        embodiments.load_split(f)


def test_unknown_robot_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match="known: .*Panda"):
        embodiments.load("R2D2")
