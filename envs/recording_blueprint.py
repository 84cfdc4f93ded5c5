"""The viewer layout of the episode recordings: a rerun blueprint (``.rbl``) next to them.

``bench run`` / ``bench eval`` write ``RUN_DIR/recordings/episode.rbl`` (when they record) before
the first trial; every episode recording of the folder then carries it inside as the application's
default blueprint (``harness/src/recording/mod.rs``), so a trial opens with it on its own:

    .venv/bin/rerun RUN_DIR/recordings/<trial>.rrd

Layout: left, a 3D view of ``/world`` (Z up, from the recording's ``ViewCoordinates``) without
the arena's walls and floor (``/world/scene/world/**``: MuJoCo's world body), so the viewer frames
the robot, the table and the task's objects; right, separate time series for the actions
(``/plots/action``), the gripper, reward / return / progress / success, and the text log.
The Rust crate (rerun 0.23.1, the SDK's and viewer's version in uv.lock) has the blueprint
archetypes but no builder, so the layout is made with the Python SDK's ``rerun.blueprint`` (one
file per run folder, read back and sent into each recording by the Rust writer; every episode
recording shares the application id ``pyramidbench`` the blueprint is for).
"""

from __future__ import annotations

import os
from pathlib import Path

APPLICATION_ID = "pyramidbench"  # harness/src/recording/mod.rs APPLICATION_ID
ARENA = "/world/scene/world/**"


def episode_blueprint():  # noqa: ANN201 - rerun.blueprint.Blueprint (imported lazily)
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="robot + table", origin="/world",
                              contents=["+ /world/**", f"- {ARENA}"]),
            rrb.Vertical(
                rrb.TimeSeriesView(name="actions", origin="/plots/action"),
                rrb.TimeSeriesView(name="gripper", contents=["/plots/gripper"]),
                rrb.TimeSeriesView(name="reward / progress",
                                   contents=["/plots/reward", "/plots/return", "/plots/progress",
                                             "/plots/success"]),
                rrb.TextLogView(name="log", origin="/log"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def save(path: str | os.PathLike[str]) -> str:
    """Writes the episode blueprint to ``path`` atomically (temp file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    episode_blueprint().save(APPLICATION_ID, str(tmp))
    os.replace(tmp, path)
    return str(path)
