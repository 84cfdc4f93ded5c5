"""pick_place: one cube picked from the table and placed in a target tray.

Layout follows robosuite's PickPlace family (object start region, a target bin, success = object
in the target bin and released), re-hosted on one table so every arm reaches it and the object is
a primitive (physics size overrides apply).
- Cube: 4.2 cm (half size 0.021), 100 g-ish (density 1000 x 0.8 scaling of robosuite's default).
  Start: x in [-0.12, 0.08], y in [-0.22, -0.06], yaw in [-pi/4, pi/4].
- Tray: inner side 0.14 m, walls 3.5 cm; centre x in [-0.06, 0.06], y in [0.12, 0.18].
- Success: cube centre inside the tray's inner square, below the wall top, not touching the gripper.
- Step limit: 250 (x the robot's horizon_scale).
- Object features: cube pos (3), cube quat xyzw (4), tray centre (3), cube - eef (3) = 13.
- Progress: 0.25 cube lifted >= 3 cm, 0.5 carried above the tray, 0.75 inside the tray while
  held, 1.0 success.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BoxObject

from envs.experts import WaypointExpert
from envs.registry import register
from envs.rs_base import TABLE_Z, RobosuiteTask
from envs.rs_objects import tray
from envs.rs_pick import in_box, pick_place_plan, start_rot

HALF = 0.021
TRAY_IN = 0.14
WALL = 0.035


@register("robosuite", "pick_place")
class PickPlace(RobosuiteTask):
    task = "pick_place"
    base_steps = 250

    def build_objects(self) -> list[Any]:
        self.cube = BoxObject(name="cube", size=[HALF] * 3, rgba=[0.85, 0.2, 0.2, 1],
                              friction=[1.2, 0.005, 0.0001], density=800)
        self.tray = tray("tray", TRAY_IN, WALL, "0.3 0.3 0.35 1")
        return [self.cube, self.tray]

    def place(self, env: Any, rng: np.random.Generator) -> None:
        xy = rng.uniform([-0.12, -0.22], [0.08, -0.06])
        yaw = rng.uniform(-np.pi / 4, np.pi / 4)
        self.tray_center = np.array([*rng.uniform([-0.06, 0.12], [0.06, 0.18]), TABLE_Z])
        self.set_fixed(self.tray, self.tray_center)
        self.set_free(self.cube, np.array([xy[0], xy[1], TABLE_Z + HALF + 0.001]), yaw)

    def features(self) -> np.ndarray:
        c = self.body_pos(self.cube.root_body)
        return np.concatenate([c, self.body_quat_xyzw(self.cube.root_body), self.tray_center,
                               c - self.eef_pos()])

    def stage(self) -> float:
        c = self.body_pos(self.cube.root_body)
        inside = in_box(c, self.tray_center, TRAY_IN / 2, TABLE_Z + 0.01 + WALL)
        held = self.touching_gripper(self.cube)
        if inside and not held:
            return 1.0
        if inside:
            return 0.75
        if c[2] > TABLE_Z + HALF + 0.03:
            near = np.linalg.norm(c[:2] - self.tray_center[:2]) < TRAY_IN / 2
            return 0.5 if near else 0.25
        return 0.0

    def make_expert(self, params: dict[str, Any] | None) -> WaypointExpert:
        def plan(ex: WaypointExpert) -> list[Any]:
            c = self.body_pos(self.cube.root_body)
            yaw = float(np.arctan2(self.body_rot(self.cube.root_body)[1, 0],
                                   self.body_rot(self.cube.root_body)[0, 0]))
            dst = self.tray_center + np.array([0.0, 0.0, 0.01 + HALF + 0.015])
            wps, _ = pick_place_plan(ex, start_rot(self), c, yaw, dst, start=self.eef_pos(),
                                    body=self.cube.root_body)
            return wps

        return WaypointExpert(self, plan, params)
