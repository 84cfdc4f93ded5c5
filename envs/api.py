"""The environment boundary between the Rust harness and the Python simulators.

Rust owns the episode loop: it calls ``envs.registry.make(suite, task, robot, **options)`` once,
then ``reset(seed)`` and ``step(action)`` for every control step, and reads observations as
named 1-D float64 numpy arrays (zero-copy on the Rust side).

Observation keys every task exposes (embodiment-agnostic):
  ``state``     float64[STATE_DIM]: eef_pos(3) | eef_quat(4, xyzw) | gripper(1, 0=closed..1=open)
                | object features (task specific, zero padded to OBJECT_DIM)
  ``eef_pos``   float64[3]   end-effector position in the world frame (m)
  ``eef_quat``  float64[4]   end-effector orientation (x, y, z, w), its sign fixed by the hemisphere
                             of the top-down grasp (``envs.rotations.Q_REF``): continuous over
                             the orientations the tasks reach
  ``gripper``   float64[1]   normalised gripper opening
  ``object``    float64[OBJECT_DIM] task-specific object state (documented per task)
  ``proprio``   optional joint positions/velocities (not padded; differs per robot)

Actions (robosuite suite): float[7] in [-1, 1]: end-effector delta position (3), delta rotation
(3, axis-angle), gripper (1: -1 open .. +1 close), through an OSC_POSE arm controller, so an action
means the same on every robot. MetaWorld suite: float[4] (delta position, gripper).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

OBJECT_DIM = 32
STATE_DIM = 3 + 4 + 1 + OBJECT_DIM

Obs = dict[str, np.ndarray]


class Expert(Protocol):
    """A scripted policy with privileged state."""

    def reset(self, obs: Obs, seed: int) -> None: ...

    def act(self, obs: Obs) -> np.ndarray: ...


class TaskEnv(Protocol):
    """One (suite, task, robot) environment; reused across episodes."""

    suite: str
    task: str
    robot: str
    action_dim: int
    max_steps: int

    def reset(self, seed: int) -> Obs: ...

    def step(self, action: np.ndarray) -> tuple[Obs, float, bool, dict[str, Any]]:
        """Returns (obs, reward, done, info); info has ``success`` (bool), ``progress``
        (float in [0, 1]) and, when the simulator broke (NaN state, instability), ``error``
        (str) with ``done`` True."""
        ...

    def expert(self, params: dict[str, Any] | None = None) -> Expert: ...

    def close(self) -> None: ...
