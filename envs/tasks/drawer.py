"""drawer: pull a cabinet drawer open.

A welded cabinet (26 x 30 x 16 cm) with one drawer on a slide joint (travel 0.24 m, damping 3,
friction loss 0.5); a 12 cm handle bar (3 cm wide; long enough that every wrist clears the
cabinet top) sticks out of the drawer front toward the robot
and ends in a wider end cap, so a top-down grasp with the fingers on both sides of the bar holds
it for every arm; the expert turns the wrist about the vertical so the fingers close across the bar.
- Cabinet centre: x in [0.20, 0.26], y in [-0.10, 0.10], yaw in [-0.35, 0.35] rad (front faces
  the robot at yaw 0). The drawer starts closed.
- Success: drawer opened >= 0.15 m.
- Step limit: 200 (x the robot's horizon_scale).
- Object features: grasp point on the handle (3), opening (1), cabinet centre (3), cos/sin yaw
  (2), pull direction (3), grasp point - eef (3) = 15.
- Progress: 0.25 gripper touching the handle, 0.5 opened >= 5 cm, 0.75 >= 10 cm, 1.0 >= 15 cm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.experts import Waypoint, WaypointExpert, align_yaw
from envs.registry import register
from envs.rs_base import TABLE_Z, RobosuiteTask
from envs.rs_objects import cabinet
from envs.rs_pick import close_steps, start_rot

SUCCESS_OPEN = 0.15
PULL = 0.21


@register("robosuite", "drawer")
class Drawer(RobosuiteTask):
    task = "drawer"
    base_steps = 200

    def build_objects(self) -> list[Any]:
        self.cab = cabinet("cabinet")
        return [self.cab]

    def contact_excludes(self) -> list[tuple[str, str]]:
        # the cabinet is welded to the world, so MuJoCo's parent-child filter does not apply
        return [("cabinet_main", "cabinet_drawer")]

    def object_names(self) -> list[Any]:
        return []  # physics overrides do not resize the cabinet

    def place(self, env: Any, rng: np.random.Generator) -> None:
        xy = rng.uniform([0.20, -0.10], [0.26, 0.10])
        self.yaw = float(rng.uniform(-0.35, 0.35))
        self.center = np.array([xy[0], xy[1], TABLE_Z])
        self.set_fixed(self.cab, self.center, self.yaw)

    def opening(self) -> float:
        return float(self.sim.data.get_joint_qpos("cabinet_slide"))

    def pull_dir(self) -> np.ndarray:
        return -np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])

    def grasp_point(self) -> np.ndarray:
        g = self.sim.data.geom_xpos[self.sim.model.geom_name2id("cabinet_handle")].copy()
        return g - 0.01 * self.pull_dir()

    def features(self) -> np.ndarray:
        g = self.grasp_point()
        return np.concatenate([g, [self.opening()], self.center,
                               [np.cos(self.yaw), np.sin(self.yaw)], self.pull_dir(),
                               g - self.eef_pos()])

    def stage(self) -> float:
        o = self.opening()
        if o >= SUCCESS_OPEN:
            return 1.0
        if o >= 0.10:
            return 0.75
        if o >= 0.05:
            return 0.5
        return 0.25 if self.touching_gripper(self.cab) else 0.0

    def make_expert(self, params: dict[str, Any] | None) -> WaypointExpert:
        def plan(ex: WaypointExpert) -> list[Any]:
            p = ex.p
            rot0 = start_rot(self)
            axis = rot0[:, 0 if self.emb.closing_axis == "x" else 1]
            across = np.array([-self.pull_dir()[1], self.pull_dir()[0], 0.0])
            R = align_yaw(rot0, axis, across, np.pi)
            g = self.grasp_point() + p["grasp_offset"] + np.array([0, 0, -self.emb.pad_height])
            up = np.array([0.0, 0.0, p["approach_height"]])
            cs = close_steps(self)
            eef = self.eef_pos()
            wps = []
            if eef[2] < g[2] + 0.08:
                wps.append(Waypoint(np.array([eef[0], eef[1], g[2] + up[2]]), -1.0, rot=R,
                                    tol=0.03, max_steps=40))
            end = g + PULL * self.pull_dir()
            wps += [
                Waypoint(g + up, -1.0, rot=R, tol=0.01, max_steps=100),
                Waypoint(g, -1.0, tol=0.006, max_steps=60, max_speed=0.5),
                Waypoint(g, 1.0, tol=0.02, hold=cs, max_steps=cs + 30),
                Waypoint(end, 1.0, tol=0.01, max_steps=150, max_speed=0.4),
                Waypoint(end, -1.0, tol=0.03, hold=cs, max_steps=cs + 30),
                Waypoint(end + up, -1.0, tol=0.02, max_steps=40),
            ]
            return wps

        return WaypointExpert(self, plan, params)
