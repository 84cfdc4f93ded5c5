"""stack: cube A (red, 4 cm) on cube B (green, 5 cm), as robosuite's Stack.

Same objects, placement range and success predicate as robosuite ``Stack``, hosted in the shared
table scene (one seeding/quirk/physics path for every task):
- Cubes: A half size 0.020, B half size 0.025; both x, y in [-0.08, 0.08] (at least 8 cm apart),
  yaw uniform in [0, 2 pi).
- Success: A touches B, A is above B (A's centre higher than B's top, horizontal offset < B's
  half size) and the gripper does not touch A.
- Step limit: 250 (x the robot's horizon_scale).
- Object features: A pos (3), A quat xyzw (4), B pos (3), B quat (4), A - B (3), A - eef (3) = 20.
- Progress: 0.25 A lifted >= 3 cm, 0.5 A above B within 2 cm horizontally, 0.75 A resting on B
  but still held, 1.0 success.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BoxObject

from envs.experts import WaypointExpert
from envs.registry import register
from envs.rs_base import TABLE_Z, RobosuiteTask
from envs.rs_pick import pick_place_plan, sample_separated, start_rot

HA, HB = 0.020, 0.025


@register("robosuite", "stack")
class Stack(RobosuiteTask):
    task = "stack"
    base_steps = 250

    def build_objects(self) -> list[Any]:
        self.a = BoxObject(name="cubeA", size=[HA] * 3, rgba=[1, 0, 0, 1],
                           friction=[1.2, 0.005, 0.0001], density=800)
        self.b = BoxObject(name="cubeB", size=[HB] * 3, rgba=[0, 1, 0, 1],
                           friction=[1.2, 0.005, 0.0001], density=800)
        return [self.a, self.b]

    def place(self, env: Any, rng: np.random.Generator) -> None:
        pts = sample_separated(rng, 2, np.array([-0.08, -0.08]), np.array([0.08, 0.08]), 0.08)
        yaws = rng.uniform(0, 2 * np.pi, size=2)
        self.set_free(self.a, np.array([pts[0][0], pts[0][1], TABLE_Z + HA + 0.001]), yaws[0])
        self.set_free(self.b, np.array([pts[1][0], pts[1][1], TABLE_Z + HB + 0.001]), yaws[1])

    def features(self) -> np.ndarray:
        a, b = self.body_pos(self.a.root_body), self.body_pos(self.b.root_body)
        return np.concatenate([a, self.body_quat_xyzw(self.a.root_body), b,
                               self.body_quat_xyzw(self.b.root_body), a - b, a - self.eef_pos()])

    def stage(self) -> float:
        a, b = self.body_pos(self.a.root_body), self.body_pos(self.b.root_body)
        over = np.linalg.norm(a[:2] - b[:2])
        on = a[2] > b[2] + HB and over < HB and bool(self.env.check_contact(self.a, self.b))
        if on:
            return 0.75 if self.touching_gripper(self.a) else 1.0
        if a[2] > TABLE_Z + HA + 0.03:
            return 0.5 if over < 0.02 else 0.25
        return 0.0

    def make_expert(self, params: dict[str, Any] | None) -> WaypointExpert:
        def plan(ex: WaypointExpert) -> list[Any]:
            a = self.body_pos(self.a.root_body)
            Ra = self.body_rot(self.a.root_body)
            yaw = float(np.arctan2(Ra[1, 0], Ra[0, 0]))
            b = self.body_pos(self.b.root_body)
            up = np.array([0.0, 0.0, HB + HA + 0.008])

            def dst() -> np.ndarray:  # B where it is now (the fingers may have nudged it)
                return self.body_pos(self.b.root_body) + up

            wps, _ = pick_place_plan(ex, start_rot(self), a, yaw, dst, start=self.eef_pos(),
                                    body=self.a.root_body, avoid=[b])
            return wps

        return WaypointExpert(self, plan, params)
