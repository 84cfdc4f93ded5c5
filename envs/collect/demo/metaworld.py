"""A small set of MetaWorld datasets (Sawyer; state float32[40], action float32[4]), the shapes
of the MetaWorld suite rather than the robosuite corpus's action float32[7]: the example and the
tests of ``bench mix`` on datasets that are not ours.

The corpus manifests know only the robosuite suite, so this module collects the MetaWorld
suite's tasks with the collector's own episode loop (``envs.collect.collect.run_episode``, the
profiles of ``profiles.toml``, attempt seeds from ``episode_seed``) and writes them with the one
LeRobot v3.0 writer. Each dataset is one profile on the given tasks; the held-out set is clean
(kinesthetic) episodes on seeds disjoint from every dataset's. Deterministic: the same call
writes the same bytes. Not in the collection code's fingerprint (``CODE_GLOBS``): nothing here
is a corpus dataset.

    python -m envs.collect.demo.metaworld --out DIR [--episodes N]
"""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from envs.collect.collect import episode_seed, run_episode
from envs.collect.lerobot_v3 import EpisodeData, write_dataset
from envs.collect.profiles import load_profiles

ROBOT = "Sawyer"
FPS = 80  # MetaWorld's control frequency (frame_skip 5 at a 0.0025 s timestep)
TASK_TEXT = {
    "pick-place-v3": "pick up the puck and place it at the goal",
    "drawer-open-v3": "open the drawer",
    "bin-picking-v3": "move the puck from one bin to the other",
}
TASKS = ("pick-place-v3", "drawer-open-v3")


@dataclass(frozen=True)
class DemoEntry:
    name: str
    profile: str
    episodes: int
    seed: int


#: The demo set: one dataset per collection profile, and the held-out split.
DATASETS = (
    DemoEntry("mw-kinesthetic", "kinesthetic", 6, 101),
    DemoEntry("mw-teleop", "teleop", 6, 102),
    DemoEntry("mw-scripted-suboptimal", "scripted-suboptimal", 6, 103),
    DemoEntry("mw-crowd", "crowd", 6, 104),
    DemoEntry("mw-play", "play", 6, 105),
)
HELDOUT = DemoEntry("mw-heldout", "kinesthetic", 4, 90101)


def collect(entry: DemoEntry, dest_root: Path, tasks: tuple[str, ...] = TASKS) -> Path:
    """Collect ``entry`` (episodes spread over ``tasks``) into ``dest_root/entry.name``."""
    from envs.registry import make

    profile = load_profiles()[entry.profile]
    final = dest_root / entry.name
    if final.exists():
        shutil.rmtree(final)
    episodes: list[EpisodeData] = []
    for i, task in enumerate(tasks):
        n_keep = entry.episodes // len(tasks) + (1 if i < entry.episodes % len(tasks) else 0)
        env = make("metaworld", task, ROBOT)
        try:
            expert = env.expert(dict(profile.expert) if profile.expert else None)
            kept, attempt = 0, 0
            while kept < n_keep and attempt < 4 * n_keep + 4:
                seed = episode_seed(entry.seed, ROBOT, task, attempt)
                attempt += 1
                ep, _, broke, _truth = run_episode(env, expert, profile, seed)
                if broke or ep.length == 0:
                    continue
                if not profile.keep_failures and not bool(ep.success.any()):
                    continue
                ep.task, ep.embodiment = TASK_TEXT[task], ROBOT
                episodes.append(ep)
                kept += 1
        finally:
            env.close()
    write_dataset(
        final,
        episodes,
        fps=FPS,
        profile=profile.name,
        robot_type=ROBOT,
        provenance={"demo": "metaworld", "entry": entry.__dict__, "tasks": list(tasks)},
    )
    return final


def collect_all(dest_root: Path | str, episodes: int | None = None) -> dict[str, list[str]]:
    """The demo set under ``dest_root``: {"datasets": [...], "heldout": [...]} (paths)."""
    dest_root = Path(dest_root)
    dest_root.mkdir(parents=True, exist_ok=True)

    def sized(e: DemoEntry) -> DemoEntry:
        return e if episodes is None else DemoEntry(e.name, e.profile, episodes, e.seed)

    data = [str(collect(sized(e), dest_root)) for e in DATASETS]
    held = [str(collect(sized(HELDOUT), dest_root))]
    return {"datasets": data, "heldout": held}


def main() -> None:
    p = argparse.ArgumentParser(description="collect the small MetaWorld demo datasets")
    p.add_argument("--out", required=True, help="folder to write the datasets into")
    p.add_argument("--episodes", type=int, default=None, help="episodes per dataset")
    a = p.parse_args()
    print(json.dumps(collect_all(a.out, a.episodes)))


if __name__ == "__main__":
    main()
