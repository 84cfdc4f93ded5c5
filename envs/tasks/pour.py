"""pour: tilt a cup holding five small balls so that they land in a bowl.

- Cup: free, inner radius 3.2 cm, height 8.5 cm (disc bottom + 12 box staves), holding 5 balls
  (radius 9 mm). Cup centre x in [-0.06, 0.04], y in [-0.16, -0.10].
- Bowl: welded, inner radius 7.5 cm, walls 4.5 cm, 12 mm floor; centre x in [-0.04, 0.04],
  y in [0.08, 0.14].
- How tilting is controlled: the expert grasps a grip block on the cup's -x side (3.2 cm wide)
  top-down, 2.5 cm below the rim, with the fingers closing along the world y axis (the wrist
  turns about the vertical as needed), so the hand stays clear of the cup mouth; it carries the
  cup so the grasp point is above the bowl, then commands OSC_POSE rotations about the world x
  axis (perpendicular to the finger-closing axis, so the pads' normal forces hold the torque) in
  24 steps to TILT = 110 degrees, mouth toward +y (toward the bowl), and holds (tilting further
  drove UR5e's wrist into a singularity in a trace: the arm flipped and threw the balls).
  With the robot quirk ``pour_follow_cup`` (Jaco) the approach and descent follow the cup (its
  open fingers nudge it) and the carry and pour targets correct for where the grip block sits in
  the hand, measured while the cup is upright. On XArm7 the same following pushed the cup further
  (pour 100% -> 70% over 20 episodes), so it is a quirk, not the default.
- Success: at least 3 of the 5 balls (SUCCESS_FRACTION = 0.6) inside the bowl (horizontal distance
  from its centre < its inner radius, below its rim + 1 cm).
- Step limit: 260 (x the robot's horizon_scale).
- Object features: cup pos (3), cup quat xyzw (4), bowl centre (3), 5 ball positions (15),
  fraction of balls in the bowl (1), cup - eef (3) = 29.
- Progress: 0.25 cup lifted >= 3 cm, 0.5 cup tilted >= 45 degrees, 0.75 a ball in the bowl,
  1.0 success.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.models.objects import BallObject
from scipy.spatial.transform import Rotation

from envs.experts import InHandOffset, Waypoint, WaypointExpert, align_yaw
from envs.registry import register
from envs.rs_base import TABLE_Z, RobosuiteTask
from envs.rs_objects import BOWL_H, BOWL_R, CUP_H, CUP_R, GRIP_OUT, bowl, cup
from envs.rs_pick import close_steps, start_rot

N_BALLS = 5
BALL_R = 0.009
SUCCESS_FRACTION = 0.6
TILT = np.deg2rad(110.0)


@register("robosuite", "pour")
class Pour(RobosuiteTask):
    task = "pour"
    base_steps = 260

    def build_objects(self) -> list[Any]:
        self.cup = cup("cup")
        self.bowl = bowl("bowl")
        self.balls = [BallObject(name=f"ball{i}", size=[BALL_R], rgba=[0.9, 0.3, 0.1, 1],
                                 density=1000, friction=[0.6, 0.005, 0.0001])
                      for i in range(N_BALLS)]
        return [self.cup, self.bowl, *self.balls]

    def object_names(self) -> list[Any]:
        return [self.cup, *self.balls]

    def place(self, env: Any, rng: np.random.Generator) -> None:
        c = rng.uniform([-0.06, -0.16], [0.04, -0.10])
        b = rng.uniform([-0.04, 0.08], [0.04, 0.14])
        self.cup_start = np.array([c[0], c[1], TABLE_Z])
        self.bowl_center = np.array([b[0], b[1], TABLE_Z])
        self.set_free(self.cup, self.cup_start + np.array([0, 0, 0.001]))
        self.set_fixed(self.bowl, self.bowl_center)
        offs = [(0.012, 0.012, 0), (-0.012, 0.012, 0), (0.012, -0.012, 0), (-0.012, -0.012, 0),
                (0.0, 0.0, 0.021)]
        for ball, (dx, dy, dz) in zip(self.balls, offs, strict=True):
            self.set_free(ball, self.cup_start + np.array([dx, dy, 0.008 + BALL_R + 0.002 + dz]))

    def in_bowl(self) -> int:
        n = 0
        for ball in self.balls:
            p = self.body_pos(ball.root_body)
            if np.linalg.norm(p[:2] - self.bowl_center[:2]) < BOWL_R and \
                    p[2] < TABLE_Z + BOWL_H + 0.01:
                n += 1
        return n

    def features(self) -> np.ndarray:
        c = self.body_pos(self.cup.root_body)
        balls = [self.body_pos(b.root_body) for b in self.balls]
        return np.concatenate([c, self.body_quat_xyzw(self.cup.root_body), self.bowl_center,
                               *balls, [self.in_bowl() / N_BALLS], c - self.eef_pos()])

    def stage(self) -> float:
        n = self.in_bowl()
        if n >= SUCCESS_FRACTION * N_BALLS:
            return 1.0
        if n > 0:
            return 0.75
        up = self.body_rot(self.cup.root_body)[:, 2]
        if up[2] < np.cos(np.deg2rad(45)):
            return 0.5
        return 0.25 if self.body_pos(self.cup.root_body)[2] > TABLE_Z + 0.03 else 0.0

    def make_expert(self, params: dict[str, Any] | None) -> WaypointExpert:
        def plan(ex: WaypointExpert) -> list[Any]:
            p = ex.p
            rot0 = start_rot(self)
            axis = rot0[:, 0 if self.emb.closing_axis == "x" else 1]
            R = align_yaw(rot0, axis, np.array([0.0, 1.0, 0.0]), np.pi)
            lip = np.array([-CUP_R - 0.005 - GRIP_OUT / 2, 0.0, CUP_H - 0.025])
            down = p["grasp_offset"] + np.array([0.0, 0.0, -self.emb.pad_height])

            def wall() -> np.ndarray:  # the grip block where the cup is now (it can be nudged)
                return self.body_pos(self.cup.root_body) + lip

            g0 = wall() + down
            up = np.array([0.0, 0.0, p["approach_height"]])
            cs = close_steps(self)
            carry_z = TABLE_Z + BOWL_H + 0.06 + (CUP_H - 0.025) + 0.01
            # where the grip block should be when the tilt starts
            pour_wall = np.array([self.bowl_center[0], self.bowl_center[1] - 0.055,
                                  TABLE_Z + BOWL_H + 0.075])
            follow = bool(self.emb.quirks.get("pour_follow_cup", False))
            # hand minus grip block (plus ``down``), tracked while the cup is upright
            in_hand = InHandOffset(self, wall, down, np.zeros(3), gate=lambda: follow and bool(
                self.body_rot(self.cup.root_body)[2, 2] > np.cos(np.deg2rad(15))))

            memo = {"g": g0, "pour": pour_wall + down}  # targets read while moving

            def grasp_at() -> np.ndarray:
                if follow:
                    memo["g"] = wall() + down
                return memo["g"]

            def carry_over() -> np.ndarray:
                t = pour_wall + down + in_hand()
                return np.array([t[0], t[1], carry_z])

            def pour_at() -> np.ndarray:
                memo["pour"] = pour_wall + down + in_hand()
                return memo["pour"]

            eef = self.eef_pos()
            wps = []
            if eef[2] < g0[2] + 0.05:
                wps.append(Waypoint(np.array([eef[0], eef[1], g0[2] + up[2]]), -1.0, rot=R,
                                    tol=0.03, max_steps=40))
            wps += [
                Waypoint(lambda: grasp_at() + up, -1.0, rot=R, tol=0.01, max_steps=100),
                Waypoint(grasp_at, -1.0, tol=0.005, max_steps=60, max_speed=0.4),
                Waypoint(lambda: memo["g"], 1.0, tol=0.02, hold=cs, max_steps=cs + 30),
                Waypoint(lambda: np.array([memo["g"][0], memo["g"][1], carry_z]), 1.0, tol=0.02,
                         max_steps=60, max_speed=0.6),
                Waypoint(carry_over, 1.0, tol=0.015, max_steps=100, max_speed=0.6),
                Waypoint(pour_at, 1.0, tol=0.01, max_steps=40, max_speed=0.5),
            ]
            n = 24
            for k in range(1, n + 1):
                Rt = Rotation.from_euler("x", -TILT * k / n).as_matrix() @ R
                wps.append(Waypoint(lambda: memo["pour"], 1.0, rot=Rt, tol=0.03,
                                    rot_tol=0.1, max_steps=4, max_speed=0.3))
            wps.append(Waypoint(lambda: memo["pour"], 1.0, tol=0.05, rot_tol=0.2, hold=40,
                                max_steps=60))
            return wps

        return WaypointExpert(self, plan, params)
