"""Corpus manifests: which datasets to collect (TOML files in ``corpus/``).

A manifest file::

    [corpus]
    name = "default"
    profiles = "profiles.toml"        # relative to the manifest file

    [[dataset]]
    name = "kin-panda-pick_place"     # folder name: [A-Za-z0-9_.-]+
    profile = "kinesthetic"
    embodiments = ["Panda"]           # seen robots only
    tasks = ["pick_place"]
    episodes = 25                     # kept episodes, spread evenly over (robot, task) cells
    seed = 101
    suite = "robosuite"               # optional

Loading checks every entry and raises ``ManifestError`` (one line naming the entry) on: unknown
profile, task or robot, a robot from the unseen split, duplicate names, episodes <= 0.

A *derived* manifest has no ``[[dataset]]`` entries of its own: it takes another manifest's,
with one profile for all and shifted seeds (the clean corpus of the ``clean-data`` reference
row: the same tasks, robots and episode counts as the corpus, recorded by the clean expert, on
other episodes)::

    [corpus]
    name = "clean-default"
    profiles = "profiles.toml"
    [corpus.derive]
    from = "corpus-default.toml"      # relative to this manifest
    profile = "kinesthetic"           # every derived dataset's profile (from this profiles file)
    seed_offset = 500000              # added to every dataset seed (>= 1: other episodes)
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from envs.collect.profiles import Profile, ProfileError, load_profiles

TASKS = ("pick_place", "bin_sort", "drawer", "pour", "stack")
ROBOTS = ("Panda", "Sawyer", "IIWA", "UR5e", "Kinova3", "Jaco", "XArm7")
SUITES = ("robosuite",)

CORPUS_DIR = Path(__file__).resolve().parent / "corpus"
REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SPLIT_PATH = REPO_ROOT / "embodiments" / "split.toml"
PRESETS = {name: CORPUS_DIR / f"corpus-{name}.toml" for name in ("default", "paper", "smoke")}

# Planning estimates for sizing corpora (control steps of one clean, successful Panda episode;
# robot multipliers), from the scripted-expert prototype in shared/notes/platform-facts.md.
TASK_STEPS = {"pick_place": 135, "stack": 89, "drawer": 70, "pour": 168, "bin_sort": 751}
ROBOT_STEP_FACTOR = {
    "Panda": 1.0,
    "Sawyer": 1.15,
    "IIWA": 1.6,
    "UR5e": 1.5,
    "Kinova3": 1.6,
    "Jaco": 2.2,
    "XArm7": 1.1,
}

_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


class ManifestError(ValueError):
    """A malformed manifest; the message is one line naming the file and entry."""


@dataclass(frozen=True)
class DatasetEntry:
    name: str
    profile: str
    embodiments: tuple[str, ...]
    tasks: tuple[str, ...]
    episodes: int
    seed: int
    suite: str = "robosuite"

    def cells(self) -> list[tuple[str, str, int]]:
        """(robot, task, kept episodes) per cell; episodes spread evenly, remainder to the first."""
        pairs = [(r, t) for r in self.embodiments for t in self.tasks]
        base, extra = divmod(self.episodes, len(pairs))
        out = [(r, t, base + (1 if i < extra else 0)) for i, (r, t) in enumerate(pairs)]
        return [c for c in out if c[2] > 0]

    def fingerprint(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "profile": self.profile,
            "embodiments": list(self.embodiments),
            "tasks": list(self.tasks),
            "episodes": self.episodes,
            "seed": self.seed,
            "suite": self.suite,
        }


@dataclass(frozen=True)
class Manifest:
    name: str
    path: Path
    entries: tuple[DatasetEntry, ...]
    profiles: dict[str, Profile]
    unseen: tuple[str, ...]

    def entry(self, name: str) -> DatasetEntry:
        for e in self.entries:
            if e.name == name:
                return e
        raise ManifestError(f"{self.path.name}: no dataset named '{name}'")

    def profile_of(self, entry: DatasetEntry) -> Profile:
        return self.profiles[entry.profile]


def estimate_steps(entry: DatasetEntry, profile: Profile) -> float:
    """Planning estimate of the control steps collecting ``entry`` costs (not a measurement)."""
    return sum(
        n * TASK_STEPS[t] * ROBOT_STEP_FACTOR[r] * profile.cost_factor for r, t, n in entry.cells()
    )


def resolve_preset(preset_or_path: str | Path) -> Path:
    key = str(preset_or_path)
    return PRESETS[key] if key in PRESETS else Path(key)


def load_unseen(split_path: Path | str | None = None) -> tuple[str, ...]:
    """Unseen robots from the embodiment split file: a top-level ``unseen = [...]`` list, or an
    ``[unseen]`` table with ``robots``/``embodiments`` (default ``embodiments/split.toml``)."""
    path = Path(split_path) if split_path is not None else DEFAULT_SPLIT_PATH
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ManifestError(f"embodiment split file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ManifestError(f"{path}: invalid TOML: {e}") from None
    unseen: Any = raw.get("unseen")
    if unseen is None and isinstance(raw.get("split"), dict):
        unseen = raw["split"].get("unseen")
    if isinstance(unseen, dict):
        unseen = unseen.get("robots", unseen.get("embodiments"))
    if not isinstance(unseen, list) or not all(isinstance(u, str) for u in unseen):
        raise ManifestError(f"{path}: no 'unseen' list of robot names")
    return tuple(unseen)


def load_manifest(
    path: Path | str,
    *,
    split_path: Path | str | None = None,
    profiles_path: Path | str | None = None,
) -> Manifest:
    """Load and check a manifest; ``path`` may also be a preset name ("default", "smoke")."""
    path = resolve_preset(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ManifestError(f"manifest not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ManifestError(f"{path}: invalid TOML: {e}") from None
    corpus = raw.get("corpus", {})
    if not isinstance(corpus, dict):
        raise ManifestError(f"{path.name}: [corpus] must be a table")
    if profiles_path is None:
        profiles_path = path.parent / str(corpus.get("profiles", "profiles.toml"))
    try:
        profiles = load_profiles(profiles_path)
    except ProfileError as e:
        raise ManifestError(str(e)) from None
    unseen = load_unseen(split_path)
    rows = raw.get("dataset")
    if "derive" in corpus:
        if rows is not None:
            raise ManifestError(f"{path.name}: [corpus.derive] and [[dataset]] entries together")
        rows = _derived_rows(path, corpus["derive"], profiles, split_path)
    if not isinstance(rows, list) or not rows:
        raise ManifestError(f"{path.name}: no [[dataset]] entries")
    entries: list[DatasetEntry] = []
    seen_names: set[str] = set()
    for i, row in enumerate(rows):
        e = _parse_entry(path.name, i, row, profiles, unseen)
        if e.name in seen_names:
            raise ManifestError(f"{path.name}: dataset '{e.name}': duplicate name")
        seen_names.add(e.name)
        entries.append(e)
    return Manifest(
        name=str(corpus.get("name", path.stem)),
        path=path,
        entries=tuple(entries),
        profiles=profiles,
        unseen=unseen,
    )


def _derived_rows(
    path: Path, derive: Any, profiles: dict[str, Profile], split_path: Path | str | None
) -> list[dict[str, Any]]:
    """The ``[[dataset]]`` rows of a derived manifest (see the module doc)."""
    where = f"{path.name}: [corpus.derive]"
    if not isinstance(derive, dict):
        raise ManifestError(f"{where} must be a table")
    extra = sorted(set(derive) - {"from", "profile", "seed_offset"})
    if extra:
        raise ManifestError(f"{where}: unknown key '{extra[0]}'")
    src = derive.get("from")
    if not isinstance(src, str) or not src:
        raise ManifestError(f"{where}: 'from' must name a manifest file")
    profile = derive.get("profile")
    if profile not in profiles:
        raise ManifestError(
            f"{where}: unknown profile '{profile}' (known: {', '.join(sorted(profiles))})"
        )
    offset = derive.get("seed_offset")
    if isinstance(offset, bool) or not isinstance(offset, int) or offset < 1:
        raise ManifestError(f"{where}: seed_offset must be a positive integer, got {offset!r}")
    src_path = (path.parent / src).resolve()
    if src_path == path.resolve():
        raise ManifestError(f"{where}: 'from' names this manifest itself")
    base = load_manifest(src_path, split_path=split_path)
    return [
        {"name": e.name, "profile": profile, "embodiments": list(e.embodiments),
         "tasks": list(e.tasks), "episodes": e.episodes, "seed": e.seed + offset,
         "suite": e.suite}
        for e in base.entries
    ]


def _parse_entry(
    fname: str, i: int, row: Any, profiles: dict[str, Profile], unseen: tuple[str, ...]
) -> DatasetEntry:
    if not isinstance(row, dict):
        raise ManifestError(f"{fname}: dataset #{i + 1}: must be a table")
    name = row.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ManifestError(f"{fname}: dataset #{i + 1}: 'name' must match [A-Za-z0-9_.-]+")
    where = f"{fname}: dataset '{name}'"
    known = {"name", "profile", "embodiments", "tasks", "episodes", "seed", "suite"}
    extra = sorted(set(row) - known)
    if extra:
        raise ManifestError(f"{where}: unknown key '{extra[0]}'")
    profile = row.get("profile")
    if profile not in profiles:
        raise ManifestError(
            f"{where}: unknown profile '{profile}' (known: {', '.join(sorted(profiles))})"
        )
    robots = _str_list(where, row, "embodiments")
    for r in robots:
        if r in unseen:
            raise ManifestError(f"{where}: embodiment '{r}' is in the unseen split")
        if r not in ROBOTS:
            raise ManifestError(f"{where}: unknown robot '{r}' (known: {', '.join(ROBOTS)})")
    tasks = _str_list(where, row, "tasks")
    for t in tasks:
        if t not in TASKS:
            raise ManifestError(f"{where}: unknown task '{t}' (known: {', '.join(TASKS)})")
    episodes = row.get("episodes")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ManifestError(f"{where}: episodes must be a positive integer, got {episodes!r}")
    seed = row.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ManifestError(f"{where}: seed must be a non-negative integer, got {seed!r}")
    suite = row.get("suite", "robosuite")
    if suite not in SUITES:
        raise ManifestError(f"{where}: unknown suite '{suite}' (known: {', '.join(SUITES)})")
    return DatasetEntry(name, profile, tuple(robots), tuple(tasks), episodes, seed, suite)


def _str_list(where: str, row: dict[str, Any], key: str) -> list[str]:
    v = row.get(key)
    if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
        raise ManifestError(f"{where}: '{key}' must be a non-empty list of names")
    if len(set(v)) != len(v):
        raise ManifestError(f"{where}: '{key}' lists a name twice")
    return v
