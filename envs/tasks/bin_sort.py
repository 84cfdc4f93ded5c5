"""bin_sort: two objects, each sorted into the tray of its colour.

- Objects: a red cube (4.2 cm) and a green cylinder (radius 2.1 cm, height 4.2 cm); start x in
  [-0.12, 0.10], y in [-0.22, -0.05], at least 9 cm apart; cube yaw in [-pi/4, pi/4].
- Trays: inner side 0.12 m, walls 3.5 cm, at (x, 0.16) with x = -0.08 and 0.10 (+- 1 cm
  jitter); which tray is red and which is green is drawn per episode.
- Success: every object inside its own tray's inner square, below the wall top, not touching
  the gripper.
- Step limit: 550 (x the robot's horizon_scale). The expert sorts the nearer object first.
- Object features: per object (pos 3, quat xyzw 4, its tray centre 3) = 20, then eef-relative
  positions of both objects (6) = 26.
- Progress: per object 0.25 lifted, 0.5 in its tray (held), 1.0 in its tray released; progress is
  the mean over the objects (1.0 = success).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BoxObject, CylinderObject

from envs.experts import WaypointExpert
from envs.registry import register
from envs.rs_base import TABLE_Z, RobosuiteTask
from envs.rs_objects import tray
from envs.rs_pick import in_box, pick_place_plan, sample_separated, start_rot

HALF = 0.021
TRAY_IN = 0.12
WALL = 0.035


@register("robosuite", "bin_sort")
class BinSort(RobosuiteTask):
    task = "bin_sort"
    base_steps = 550

    def build_objects(self) -> list[Any]:
        fr = [1.2, 0.005, 0.0001]
        self.objs = [
            BoxObject(name="cube", size=[HALF] * 3, rgba=[0.85, 0.2, 0.2, 1], friction=fr,
                      density=800),
            CylinderObject(name="cyl", size=[HALF, HALF], rgba=[0.2, 0.7, 0.25, 1], friction=fr,
                           density=800),
        ]
        self.trays = [tray("tray_red", TRAY_IN, WALL, "0.6 0.2 0.2 1"),
                      tray("tray_green", TRAY_IN, WALL, "0.2 0.5 0.25 1")]
        return [*self.objs, *self.trays]

    def place(self, env: Any, rng: np.random.Generator) -> None:
        xs = [-0.08, 0.10]
        if rng.random() < 0.5:
            xs = xs[::-1]
        jit = rng.uniform(-0.01, 0.01, size=(2, 2))
        self.tray_centers = [np.array([xs[i] + jit[i, 0], 0.16 + jit[i, 1], TABLE_Z])
                             for i in range(2)]
        for t, c in zip(self.trays, self.tray_centers, strict=True):
            self.set_fixed(t, c)
        pts = sample_separated(rng, 2, np.array([-0.12, -0.22]), np.array([0.10, -0.05]), 0.09)
        yaws = rng.uniform(-np.pi / 4, np.pi / 4, size=2)
        for o, q, y in zip(self.objs, pts, yaws, strict=True):
            self.set_free(o, np.array([q[0], q[1], TABLE_Z + HALF + 0.001]), float(y))

    def features(self) -> np.ndarray:
        eef = self.eef_pos()
        f = []
        rel = []
        for o, c in zip(self.objs, self.tray_centers, strict=True):
            p = self.body_pos(o.root_body)
            f += [p, self.body_quat_xyzw(o.root_body), c]
            rel.append(p - eef)
        return np.concatenate(f + rel)

    def _obj_stage(self, o: Any, c: np.ndarray) -> float:
        p = self.body_pos(o.root_body)
        if in_box(p, c, TRAY_IN / 2, TABLE_Z + 0.01 + WALL):
            return 0.5 if self.touching_gripper(o) else 1.0
        return 0.25 if p[2] > TABLE_Z + HALF + 0.03 else 0.0

    def stage(self) -> float:
        return float(np.mean([self._obj_stage(o, c)
                              for o, c in zip(self.objs, self.tray_centers, strict=True)]))

    def make_expert(self, params: dict[str, Any] | None) -> WaypointExpert:
        def plan(ex: WaypointExpert) -> list[Any]:
            rot0 = start_rot(self)
            eef = self.eef_pos()
            order = sorted(range(2), key=lambda i: float(np.linalg.norm(
                self.body_pos(self.objs[i].root_body)[:2] - eef[:2])))
            wps: list[Any] = []
            start: np.ndarray | None = eef
            for i in order:
                o = self.objs[i]
                R = self.body_rot(o.root_body)
                yaw = float(np.arctan2(R[1, 0], R[0, 0]))
                dst = self.tray_centers[i] + np.array([0.0, 0.0, 0.01 + HALF + 0.015])
                # the first pick steers clear of the other object (by the second it is sorted)
                avoid = [self.body_pos(self.objs[1 - i].root_body)] if i == order[0] else None
                more, start = pick_place_plan(ex, rot0, self.body_pos(o.root_body), yaw, dst,
                                              start=start, body=o.root_body, avoid=avoid)
                wps += more
            return wps

        return WaypointExpert(self, plan, params)
