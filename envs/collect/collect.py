"""Collect one dataset of a manifest: run the degraded expert, write LeRobot v3.0 atomically.

The dataset is written into ``<dest_root>/<name>.tmp-<pid>`` and renamed to
``<dest_root>/<name>`` only when whole, so a killed build never leaves a half dataset that
counts as done. A finished folder whose recorded fingerprint (entry + profile + the code that
makes demonstrations, see ``code_hash``) matches is skipped; one built from a different entry,
profile or code is rebuilt. Leftover ``.tmp-<pid>`` folders
of dead processes are removed.

Worker entry point (importable, picklable arguments, JSON-able result)::

    collect_by_name(manifest_path, name, dest_root, split_path=None, force=False) -> dict
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from envs.api import STATE_DIM, TaskEnv
from envs.collect.ground_truth import EpisodeTruth, summary, write_clean_actions
from envs.collect.lerobot_v3 import (
    INFO_PATH,
    PROVENANCE_PATH,
    EpisodeData,
    content_hash,
    validate_dataset,
    write_dataset,
)
from envs.collect.manifest import DatasetEntry, estimate_steps, load_manifest
from envs.collect.profiles import Profile, corrupt_labels

FPS = 20  # robosuite control frequency (Hz)
FORMAT_VERSION = 2  # bump when the collection loop changes what it records (2: ground truth)
REPO_ROOT = Path(__file__).resolve().parents[2]
# the code a dataset's fingerprint covers (relative to the repository root; not tests or docs)
CODE_GLOBS = (
    "envs/*.py",
    "envs/tasks/*.py",
    "envs/collect/*.py",
    "embodiments/*.toml",
    "envs/native/src/*.rs",
)
# envs/ modules that never touch a demonstration (checks, perf helpers, the gymnasium wrapper,
# recordings, the reference loop): editing them must not mark every cached corpus stale.
CODE_EXCLUDE = (
    "envs/check.py",
    "envs/gym_env.py",
    "envs/loop.py",
    "envs/perf_control.py",
    "envs/recording.py",
    "envs/recording_blueprint.py",
)
CONTROLLERS = ("native", "robosuite")  # envs.native_control.CONTROLLERS (no simulator import here)
TASK_TEXT = {
    "pick_place": "pick up the object and place it in the target bin",
    "bin_sort": "sort the objects into their matching bins",
    "drawer": "open the drawer",
    "pour": "pour the balls from the cup into the bowl",
    "stack": "stack the red cube on the green cube",
}

MakeEnv = Callable[..., TaskEnv]
Progress = Callable[[int, int], None]


class CollectError(RuntimeError):
    """Collection could not produce a dataset; one line naming the dataset."""


@dataclass(frozen=True)
class CollectResult:
    name: str
    path: str
    skipped: bool  # already built with the same fingerprint
    episodes: int
    frames: int
    successes: int
    attempts: int
    control_steps: int  # env.step calls, discarded attempts included
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def episode_seed(entry_seed: int, robot: str, task: str, attempt: int) -> int:
    """Seed of one attempt: sha256 of (dataset seed, robot, task, attempt) -> [0, 2**31)."""
    digest = hashlib.sha256(f"{entry_seed}:{robot}:{task}:{attempt}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def code_hash(root: Path = REPO_ROOT) -> str:
    """sha256 over the files that decide what a demonstration contains (tasks, experts, scene,
    embodiments, the collection loop and writer: ``CODE_GLOBS`` under ``root``; tests and docs
    excluded). Datasets built by other code are stale: an expert fix must not leave a cached
    corpus of the old expert's demonstrations that still counts as built."""
    h = hashlib.sha256()
    skip = {root / x for x in CODE_EXCLUDE}
    files = sorted({p for g in CODE_GLOBS for p in root.glob(g) if p.is_file() and p not in skip})
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()


@cache
def _code_hash_now() -> str:
    return code_hash()


def control_of(entry: DatasetEntry, controller: str) -> str | None:
    """The control path a dataset is collected with: robosuite tasks only (MetaWorld has its own
    controller); refuses an unknown name."""
    if controller not in CONTROLLERS:
        raise CollectError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}")
    return controller if entry.suite == "robosuite" else None


def fingerprint(entry: DatasetEntry, profile: Profile, controller: str = "native") -> str:
    blob = json.dumps(
        {
            "format": FORMAT_VERSION,
            "entry": entry.fingerprint(),
            "profile": profile.fingerprint(),
            "code": _code_hash_now(),
            "controller": control_of(entry, controller),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def dataset_status(
    dest_root: Path | str, entry: DatasetEntry, profile: Profile, controller: str = "native"
) -> str:
    """ "built" (complete, same fingerprint), "stale" (complete, other fingerprint) or "missing".
    The fingerprint covers the control path: a dataset collected through the robosuite
    controller is stale for a native-controller corpus and the other way round."""
    final = Path(dest_root) / entry.name
    prov = final / PROVENANCE_PATH
    if not (final / INFO_PATH).is_file() or not prov.is_file():
        return "missing"
    try:
        recorded = json.loads(prov.read_text()).get("fingerprint")
    except json.JSONDecodeError:
        return "stale"
    return "built" if recorded == fingerprint(entry, profile, controller) else "stale"


def collect_dataset(
    entry: DatasetEntry,
    profile: Profile,
    dest_root: Path | str,
    *,
    make_env: MakeEnv | None = None,
    force: bool = False,
    progress: Progress | None = None,
    controller: str = "native",
) -> CollectResult:
    """Collect ``entry`` under ``profile`` into ``dest_root/entry.name`` (atomic, resumable).

    ``make_env(suite, task, robot, **options)`` defaults to ``envs.registry.make``; options carry
    ``physics={mass_scale, friction_scale, size_scale}`` when the profile perturbs them and
    ``controller`` (the control path, robosuite tasks only).
    ``progress(kept_episodes, target_episodes)`` is called after each kept episode.
    """
    dest_root = Path(dest_root)
    final = dest_root / entry.name
    if entry.profile != profile.name:
        raise CollectError(f"dataset '{entry.name}': profile '{profile.name}' != '{entry.profile}'")
    dest_root.mkdir(parents=True, exist_ok=True)
    _remove_dead_tmp(dest_root, entry.name)
    control = control_of(entry, controller)
    status = dataset_status(dest_root, entry, profile, controller)
    if status == "built" and not force:
        info = json.loads((final / INFO_PATH).read_text())
        prov = json.loads((final / PROVENANCE_PATH).read_text())
        return CollectResult(
            entry.name, str(final), True, int(info["total_episodes"]), int(info["total_frames"]),
            int(prov.get("successes", 0)), int(prov.get("attempts", 0)),
            int(prov.get("control_steps", 0)), 0.0,
        )  # fmt: skip
    if make_env is None:
        from envs.registry import make  # the tasks side; imported lazily

        make_env = make

    t0 = time.perf_counter()
    episodes: list[EpisodeData] = []
    truths: list[EpisodeTruth] = []
    attempts = steps = truncated = failed = 0
    for robot, task, n_keep in entry.cells():
        cell = _collect_cell(
            entry, profile, robot, task, n_keep, make_env, len(episodes), progress, control
        )
        episodes.extend(cell.kept)
        truths.extend(cell.truths)
        attempts += cell.attempts
        steps += cell.steps
        truncated += cell.truncated
        failed += cell.failed
    if not episodes:
        raise CollectError(f"dataset '{entry.name}': no episode was kept in {attempts} attempts")
    successes = sum(bool(ep.success.any()) for ep in episodes)
    provenance = {
        "fingerprint": fingerprint(entry, profile, controller),
        "code": _code_hash_now(),
        "controller": control,
        "format_version": FORMAT_VERSION,
        "entry": entry.fingerprint(),
        "profile": profile.fingerprint(),
        "intended_tier": profile.intended_tier,
        "attempts": attempts,
        "successes": successes,
        "control_steps": steps,
        "ground_truth": summary(
            [ep.actions for ep in episodes], truths, attempts=attempts,
            truncated_attempts=truncated, failed_attempts=failed,
        ),
    }  # fmt: skip
    tmp = dest_root / f"{entry.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    write_dataset(
        tmp,
        episodes,
        fps=FPS,
        profile=profile.name,
        robot_type=",".join(entry.embodiments),
        provenance=provenance,
    )
    write_clean_actions(tmp, truths)
    _replace_dir(tmp, final)
    return CollectResult(
        entry.name,
        str(final),
        False,
        len(episodes),
        sum(ep.length for ep in episodes),
        successes,
        attempts,
        steps,
        time.perf_counter() - t0,
    )


@dataclass
class _Cell:
    kept: list[EpisodeData]
    truths: list[EpisodeTruth]
    attempts: int
    steps: int
    truncated: int  # attempts whose horizon the profile cut short
    failed: int  # attempts that failed, broke or were truncated (kept or not)


def _collect_cell(
    entry: DatasetEntry,
    profile: Profile,
    robot: str,
    task: str,
    n_keep: int,
    make_env: MakeEnv,
    already: int,
    progress: Progress | None,
    control: str | None = None,
) -> _Cell:
    options: dict[str, Any] = {}
    if profile.physics.env_options():
        options["physics"] = profile.physics.env_options()
    if control is not None:
        options["controller"] = control
    env = make_env(entry.suite, task, robot, **options)
    cell = _Cell([], [], 0, 0, 0, 0)
    max_attempts = n_keep if profile.keep_failures else 4 * n_keep + 4
    try:
        expert = env.expert(dict(profile.expert) if profile.expert else None)
        clean = env.expert(None)
        while len(cell.kept) < n_keep and cell.attempts < max_attempts:
            seed = episode_seed(entry.seed, robot, task, cell.attempts)
            cell.attempts += 1
            ep, used, broke, truth = run_episode(env, expert, profile, seed, clean)
            cell.steps += used
            if broke or truth.truncated or not bool(ep.success.any()):
                cell.failed += 1
            cell.truncated += int(truth.truncated)
            if broke or ep.length == 0:
                continue
            if not profile.keep_failures and not bool(ep.success.any()):
                continue
            ep.task = TASK_TEXT[task]
            ep.embodiment = robot
            cell.kept.append(ep)
            cell.truths.append(truth)
            if progress is not None:
                progress(already + len(cell.kept), entry.episodes)
    finally:
        env.close()
    return cell


def run_episode(
    env: TaskEnv, expert: Any, profile: Profile, seed: int, clean: Any = None
) -> tuple[EpisodeData, int, bool, EpisodeTruth]:
    """One attempt under ``profile``: returns (episode, control steps, simulator broke, its
    ground truth). ``clean`` (the clean expert, or None: no clean labels, zeros) is queried on
    every observation but never acts, so the episode is the same with or without it."""
    rng = np.random.default_rng(seed)
    obs = env.reset(seed)
    expert.reset(obs, seed)
    if clean is not None:
        clean.reset(obs, seed)
    adim = int(env.action_dim)
    horizon = int(env.max_steps)
    ex = profile.explore
    truncated = False
    if ex.truncate_prob > 0 and rng.random() < ex.truncate_prob:
        horizon = max(1, int(horizon * rng.uniform(0.2, 0.8)))
        truncated = True
    latency = profile.physics.action_latency
    rest = np.zeros(adim)
    rest[-1] = -1.0  # gripper open
    queue = [rest.copy() for _ in range(latency)]
    states: list[np.ndarray] = []
    executed: list[np.ndarray] = []
    clean_labels: list[np.ndarray] = []
    success: list[bool] = []
    walk_left = 0
    walk = rest.copy()
    broke = False
    for _ in range(horizon):
        state = _state_vector(obs)
        command = np.asarray(expert.act(obs), dtype=np.float64)
        if clean is not None:
            clean_labels.append(np.clip(np.asarray(clean.act(obs), dtype=np.float64), -1, 1))
        if walk_left == 0 and ex.segment_prob > 0 and rng.random() < ex.segment_prob:
            walk_left = ex.segment_len
            walk = np.clip(command, -1, 1)
        if walk_left > 0:  # undirected random walk in translation; gripper held
            walk[: min(3, adim - 1)] += rng.normal(0.0, ex.step_std, size=min(3, adim - 1))
            walk[3 : adim - 1] = 0.0
            walk = np.clip(walk, -1.0, 1.0)
            command = walk.copy()
            walk_left -= 1
        command = np.clip(command, -1.0, 1.0)
        queue.append(command)
        applied = queue.pop(0)
        obs, _reward, done, info = env.step(applied)
        states.append(state)
        executed.append(applied)
        success.append(bool(info.get("success", False)))
        if info.get("error"):
            broke = True
            break
        if done or success[-1]:
            break
    n = len(states)
    recorded = corrupt_labels(np.asarray(executed).reshape(n, adim), profile.labels, rng)
    ep = EpisodeData(
        task="",
        embodiment="",
        states=np.asarray(states, dtype=np.float32).reshape(n, STATE_DIM),
        actions=recorded,
        success=np.asarray(success, dtype=bool),
        seed=seed,
    )
    labels = np.asarray(clean_labels).reshape(n, adim) if clean is not None else np.zeros((n, adim))
    won = bool(ep.success.any())
    truth = EpisodeTruth(labels.astype(np.float32), won, truncated and not won)
    return ep, n, broke, truth


def _state_vector(obs: dict[str, np.ndarray]) -> np.ndarray:
    s = np.asarray(obs["state"], dtype=np.float64).reshape(-1)
    if s.shape[0] != STATE_DIM:
        raise CollectError(f"observation 'state' has {s.shape[0]} values, expected {STATE_DIM}")
    return s


def _remove_dead_tmp(dest_root: Path, name: str) -> None:
    """Remove ``<name>.tmp-<pid>`` / ``<name>.old-<pid>`` left by dead processes (or by us)."""
    for marker in (".tmp-", ".old-"):
        for p in dest_root.glob(f"{name}{marker}*"):
            pid_text = p.name.rsplit(marker, 1)[-1]
            pid = int(pid_text) if pid_text.isdigit() else -1
            if pid == os.getpid() or not _alive(pid):
                shutil.rmtree(p, ignore_errors=True)


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _replace_dir(tmp: Path, final: Path) -> None:
    if final.exists():
        old = final.with_name(f"{final.name}.old-{os.getpid()}")
        os.rename(final, old)
        os.rename(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, final)


def collect_by_name(
    manifest_path: str,
    name: str,
    dest_root: str,
    split_path: str | None = None,
    force: bool = False,
    controller: str = "native",
) -> dict[str, Any]:
    """Worker entry point: collect dataset ``name`` of the manifest; JSON-able result."""
    manifest = load_manifest(manifest_path, split_path=split_path)
    entry = manifest.entry(name)
    prof = manifest.profile_of(entry)
    return collect_dataset(entry, prof, dest_root, force=force, controller=controller).to_dict()


def corpus_status(
    manifest_path: str, dest_root: str, split_path: str | None = None, controller: str = "native"
) -> list[dict[str, Any]]:
    """For ``bench data list``: each dataset of the manifest with its build status
    ("built", "stale" or "missing", for the ``controller`` path) and the planning estimate of
    its control steps."""
    manifest = load_manifest(manifest_path, split_path=split_path)
    out = []
    for e in manifest.entries:
        prof = manifest.profile_of(e)
        out.append(
            e.fingerprint()
            | {
                "intended_tier": prof.intended_tier,
                "status": dataset_status(dest_root, e, prof, controller),
                "estimated_steps": round(estimate_steps(e, prof)),
            }
        )
    return out


def inspect_dataset(path: str, bench_schema: bool = False) -> dict[str, Any]:
    """For ``bench data inspect`` / ``import``: validate and summarise one dataset folder
    (raises DatasetError with a one-line message when malformed); adds its content hash."""
    summary = validate_dataset(path, bench_schema=bench_schema)
    return dict(summary.__dict__) | {"content_hash": content_hash(path)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Collect datasets of a corpus manifest.")
    ap.add_argument("--manifest", default="smoke", help="preset name or TOML path")
    ap.add_argument("--dest", required=True, help="folder that holds one folder per dataset")
    ap.add_argument("--name", action="append", help="dataset name (repeatable; default all)")
    ap.add_argument("--split", default=None, help="embodiment split TOML")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--controller", default="native", choices=CONTROLLERS)
    args = ap.parse_args(argv)
    manifest = load_manifest(args.manifest, split_path=args.split)
    names = args.name or [e.name for e in manifest.entries]
    for n in names:
        entry = manifest.entry(n)
        res = collect_dataset(entry, manifest.profile_of(entry), args.dest, force=args.force,
                              controller=args.controller)
        print(json.dumps(res.to_dict()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
