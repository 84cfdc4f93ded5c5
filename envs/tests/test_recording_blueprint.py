"""The episode blueprint file: a blueprint store for the recordings' application id, with the
views the docs promise and the arena left out."""

import subprocess
from pathlib import Path

from envs import recording_blueprint

RERUN = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "rerun"


def test_blueprint_file_is_a_blueprint_for_the_recordings(tmp_path: Path) -> None:
    out = Path(recording_blueprint.save(tmp_path / "rec" / "episode.rbl"))
    assert out.is_file() and [p.name for p in out.parent.iterdir()] == ["episode.rbl"]
    printed = subprocess.run([str(RERUN), "rrd", "print", "-vvv", str(out)], capture_output=True,
                             text=True, timeout=60, env={"HOME": str(tmp_path), "PATH": "/bin"})
    text = printed.stdout + printed.stderr
    assert printed.returncode == 0, text[-2000:]
    assert "Blueprint" in text and '"pyramidbench"' in text
    for name in ("robot + table", "actions", "gripper", "reward / progress", "log",
                 "/world/scene/world/**"):
        assert name in text, f"{name!r} not in the blueprint"
