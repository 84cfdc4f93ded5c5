import pytest

from envs import registry

FIVE = {"pick_place", "bin_sort", "drawer", "pour", "stack"}


def test_suites_and_tasks() -> None:
    assert set(registry.suites()) == {"robosuite", "metaworld"}
    assert set(registry.tasks("robosuite")) == FIVE
    assert set(registry.tasks("metaworld")) == {"drawer-open-v3", "bin-picking-v3",
                                                "pick-place-v3"}
    assert registry.robots("metaworld", "drawer-open-v3") == ["Sawyer"]


def test_pairs_and_split() -> None:
    allp = registry.pairs()
    assert len(allp) == 5 * 7 + 3
    unseen = registry.pairs("unseen")
    assert {p["robot"] for p in unseen} == {"UR5e", "Kinova3"}
    assert len(unseen) == 10
    assert all(p["split"] == "seen" for p in registry.pairs("seen"))
    assert len(registry.pairs("seen")) + len(unseen) == len(allp)


@pytest.mark.parametrize(("args", "culprit"), [
    (("nosuite", "drawer", "Panda"), "nosuite"),
    (("robosuite", "juggle", "Panda"), "juggle"),
    (("robosuite", "drawer", "R2D2"), "R2D2"),
    (("metaworld", "drawer-open-v3", "Panda"), "Panda"),
])
def test_unknown_names_raise_one_line(args: tuple[str, str, str], culprit: str) -> None:
    with pytest.raises(ValueError) as e:
        registry.make(*args)
    msg = str(e.value)
    assert culprit in msg and "known" in msg and "\n" not in msg


def test_bad_split_name() -> None:
    with pytest.raises(ValueError, match="bogus"):
        registry.pairs("bogus")
