import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_CHILD = """
import warnings, logging
warnings.filterwarnings("ignore"); logging.disable(logging.WARNING)
import numpy as np
from envs import registry
env = registry.make("robosuite", "stack", "Panda", render=True, camera_size=64)
o = env.reset(0)
o, *_ = env.step(np.zeros(7))
img = o["image"]
assert img.shape == (64 * 64 * 3,) and img.dtype == np.float64, img.shape
assert 0.0 <= img.min() and img.max() <= 1.0 and img.std() > 0.01
assert "image" not in registry.make("robosuite", "stack", "Panda").reset(0)
print("ok")
"""


def test_headless_camera_images() -> None:
    """Offscreen images work headless with at least one of MUJOCO_GL (if set), egl, osmesa."""
    errors = []
    for gl in dict.fromkeys([os.environ.get("MUJOCO_GL") or "egl", "egl", "osmesa"]):
        env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "MUJOCO_GL": gl,
               "PYOPENGL_PLATFORM": gl}
        out = subprocess.run([sys.executable, "-c", _CHILD], cwd=ROOT, capture_output=True,
                             text=True, env=env)
        if out.returncode == 0 and out.stdout.strip().splitlines()[-1:] == ["ok"]:
            return
        errors.append(f"{gl}: {out.stderr.strip().splitlines()[-1:]}")
    raise AssertionError("; ".join(errors))
