from __future__ import annotations

from pathlib import Path

import pytest

from envs.collect.manifest import (
    ManifestError,
    estimate_steps,
    load_manifest,
)

GOOD = """
[corpus]
name = "t"
profiles = "{profiles}"

[[dataset]]
name = "a"
profile = "kinesthetic"
embodiments = ["Panda"]
tasks = ["drawer"]
episodes = 4
seed = 1
"""


@pytest.fixture()
def split(tmp_path: Path) -> Path:
    p = tmp_path / "split.toml"
    p.write_text('seen = ["Panda", "Sawyer", "IIWA", "Jaco", "XArm7"]\n')
    p.write_text(p.read_text() + 'unseen = ["UR5e", "Kinova3"]\n')
    return p


def _write(tmp_path: Path, extra: str) -> Path:
    profiles = Path(__file__).resolve().parents[1] / "corpus" / "profiles.toml"
    p = tmp_path / "m.toml"
    p.write_text(GOOD.format(profiles=profiles) + extra)
    return p


def _entry(**kw: object) -> str:
    row = {"name": '"b"', "profile": '"crowd"', "embodiments": '["Sawyer"]',
           "tasks": '["stack"]', "episodes": "3", "seed": "2"}  # fmt: skip
    row.update({k: str(v) for k, v in kw.items()})
    return "\n[[dataset]]\n" + "".join(f"{k} = {v}\n" for k, v in row.items())


def test_good_manifest_loads(tmp_path: Path, split: Path) -> None:
    m = load_manifest(_write(tmp_path, _entry()), split_path=split)
    assert [e.name for e in m.entries] == ["a", "b"]
    assert m.entry("b").embodiments == ("Sawyer",) and m.unseen == ("UR5e", "Kinova3")


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (_entry(profile='"wizard"'), "dataset 'b': unknown profile 'wizard'"),
        (_entry(tasks='["juggle"]'), "dataset 'b': unknown task 'juggle'"),
        (_entry(embodiments='["R2D2"]'), "dataset 'b': unknown robot 'R2D2'"),
        (_entry(embodiments='["Panda", "UR5e"]'), "dataset 'b': embodiment 'UR5e' is in the"),
        (_entry(name='"a"'), "dataset 'a': duplicate name"),
        (_entry(episodes="0"), "dataset 'b': episodes must be a positive integer"),
        (_entry(episodes="-3"), "dataset 'b': episodes must be a positive integer"),
    ],
)
def test_manifest_errors_name_the_entry(
    tmp_path: Path, split: Path, extra: str, needle: str
) -> None:
    with pytest.raises(ManifestError) as e:
        load_manifest(_write(tmp_path, extra), split_path=split)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg


def test_missing_split_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ManifestError, match="split file not found"):
        load_manifest(_write(tmp_path, ""), split_path=tmp_path / "nope.toml")


@pytest.mark.parametrize("name,tiers", [("default", {1: 6, 2: 8, 3: 4}),
                                        ("paper", {1: 8, 2: 11, 3: 6})])
def test_corpus_is_a_pyramid_within_budget(split: Path, name: str, tiers: dict[int, int]) -> None:
    m = load_manifest(name, split_path=split)
    assert len(m.entries) == sum(tiers.values())
    by_tier: dict[int, list] = {}
    for e in m.entries:
        by_tier.setdefault(m.profile_of(e).intended_tier, []).append(e)
    assert {t: len(v) for t, v in by_tier.items()} == tiers
    robots = {t: {r for e in v for r in e.embodiments} for t, v in by_tier.items()}
    assert len(robots[1]) < len(robots[2]) < len(robots[3])  # diversity grows down the pyramid
    eps = {t: sum(e.episodes for e in v) for t, v in by_tier.items()}
    assert eps[1] < eps[2]  # more lower-quality data than top-quality data
    assert not {r for v in robots.values() for r in v} & set(m.unseen)
    # 20 min on 2 cores at ~100 control steps/s/core = 240k steps; keep headroom
    assert sum(estimate_steps(e, m.profile_of(e)) for e in m.entries) <= 200_000
    assert len({e.seed for e in m.entries}) == len(m.entries)


def test_default_corpus_is_the_paper_corpus_on_the_default_preset_tasks(split: Path) -> None:
    corpus_dir = Path(__file__).resolve().parents[1] / "corpus"
    default = load_manifest("default", split_path=split)
    paper = load_manifest("paper", split_path=split)
    evaluated = {"pick_place", "drawer", "stack"}
    kept = [e for e in paper.entries if set(e.tasks) <= evaluated]
    assert [(e.name, e.seed, e.tasks, e.embodiments, e.episodes) for e in default.entries] == [
        (e.name, e.seed, e.tasks, e.embodiments, e.episodes) for e in kept]
    held = load_manifest(corpus_dir / "heldout-default.toml", split_path=split)
    assert {t for e in held.entries for t in e.tasks} == evaluated


def test_smoke_corpus_is_tiny(split: Path) -> None:
    m = load_manifest("smoke", split_path=split)
    # 2 min on one core at ~100 steps/s is 12k steps; env construction needs the rest
    assert sum(estimate_steps(e, m.profile_of(e)) for e in m.entries) <= 3_000
    assert len({m.profile_of(e).intended_tier for e in m.entries}) == 3


@pytest.mark.parametrize("name", ["default", "paper", "smoke"])
def test_clean_manifest_mirrors_its_corpus_with_the_clean_expert(split: Path, name: str) -> None:
    corpus_dir = Path(__file__).resolve().parents[1] / "corpus"
    base = load_manifest(name, split_path=split)
    clean = load_manifest(corpus_dir / f"clean-{name}.toml", split_path=split)
    assert clean.name == f"clean-{name}"
    assert len(clean.entries) == len(base.entries)
    for b, o in zip(base.entries, clean.entries, strict=True):
        assert (o.name, o.embodiments, o.tasks, o.episodes, o.suite) == (
            b.name, b.embodiments, b.tasks, b.episodes, b.suite)
        assert o.profile == "kinesthetic" and o.seed == b.seed + 500000
    heldout = load_manifest(corpus_dir / f"heldout-{name}.toml", split_path=split)
    assert {e.profile for e in heldout.entries} == {"kinesthetic"}  # the held-out expert


def test_derived_manifest_errors(tmp_path: Path, split: Path) -> None:
    profiles = Path(__file__).resolve().parents[1] / "corpus" / "profiles.toml"
    _write(tmp_path, "")  # m.toml, the source
    def derived(body: str, rows: str = "") -> Path:
        p = tmp_path / "d.toml"
        p.write_text(f'[corpus]\nname = "d"\nprofiles = "{profiles}"\n{body}{rows}')
        return p

    ok = derived('[corpus.derive]\nfrom = "m.toml"\nprofile = "crowd"\nseed_offset = 7\n')
    (e,) = load_manifest(ok, split_path=split).entries
    assert (e.name, e.profile, e.seed, e.episodes) == ("a", "crowd", 8, 4)
    cases = {
        "seed_offset": '[corpus.derive]\nfrom = "m.toml"\nprofile = "crowd"\nseed_offset = 0\n',
        "unknown profile": '[corpus.derive]\nfrom = "m.toml"\nprofile = "x"\nseed_offset = 1\n',
        "unknown key": '[corpus.derive]\nfrom = "m.toml"\nprofile = "crowd"\nseed_offset = 1\n'
                       'speed = 2\n',
        "not found": '[corpus.derive]\nfrom = "nope.toml"\nprofile = "crowd"\nseed_offset = 1\n',
        "itself": '[corpus.derive]\nfrom = "d.toml"\nprofile = "crowd"\nseed_offset = 1\n',
    }
    for why, body in cases.items():
        with pytest.raises(ManifestError, match=why):
            load_manifest(derived(body), split_path=split)
    both = derived('[corpus.derive]\nfrom = "m.toml"\nprofile = "crowd"\nseed_offset = 1\n',
                   '\n[[dataset]]\nname = "z"\n')
    with pytest.raises(ManifestError, match="together"):
        load_manifest(both, split_path=split)
