"""MJCF builders for the custom fixtures and objects: trays (target bins), a cabinet with a drawer,
a cup and a bowl. Each returns a robosuite ``MujocoXMLObject`` (written through a temporary file,
which robosuite parses at construction). Dimensions are in metres, bodies' origins sit at the
bottom centre (so ``z = table height`` places them on the table)."""

from __future__ import annotations

import math
import os
import tempfile

from robosuite.models.objects import MujocoXMLObject


def _g(kind: str, size: tuple[float, ...], pos: tuple[float, float, float], rgba: str,
       name: str = "", extra: str = "") -> str:
    s = " ".join(f"{v:.5f}" for v in size)
    p = " ".join(f"{v:.5f}" for v in pos)
    nm = f' name="{name}"' if name else ""
    return (f'<geom{nm} type="{kind}" size="{s}" pos="{p}" rgba="{rgba}" group="0" '
            f'{extra}/>')


def _xml_object(name: str, inner: str, height: float, radius: float, free: bool) -> MujocoXMLObject:
    xml = f"""<mujoco model="{name}">
  <worldbody>
    <body>
      <body name="object">
        {inner}
      </body>
      <site name="bottom_site" pos="0 0 0" rgba="0 0 0 0" size="0.005"/>
      <site name="top_site" pos="0 0 {height:.4f}" rgba="0 0 0 0" size="0.005"/>
      <site name="horizontal_radius_site" pos="{radius:.4f} 0 0" rgba="0 0 0 0" size="0.005"/>
    </body>
  </worldbody>
</mujoco>"""
    fd, path = tempfile.mkstemp(suffix=".xml", prefix=f"pb_{name}_")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        return MujocoXMLObject(path, name=name, joints="default" if free else None,
                               obj_type="all", duplicate_collision_geoms=True)
    finally:
        os.unlink(path)


def tray(name: str, inner: float, wall_h: float, rgba: str) -> MujocoXMLObject:
    """A square open tray (target bin): floor 1 cm thick, inner side ``inner``, walls ``wall_h``."""
    t = 0.01
    h = inner / 2 + t / 2
    parts = [_g("box", (h + t / 2, h + t / 2, 0.005), (0, 0, 0.005), rgba)]
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        size = (t / 2, h + t / 2, wall_h / 2) if sx else (h + t / 2, t / 2, wall_h / 2)
        parts.append(_g("box", size, (sx * h, sy * h, wall_h / 2), rgba))
    return _xml_object(name, "\n".join(parts), wall_h, h + t, free=False)


# Cabinet geometry (cabinet frame: x points away from the robot, the drawer opens toward -x).
CAB_DEPTH, CAB_WIDTH, CAB_HEIGHT = 0.26, 0.30, 0.16
DRAWER_TRAVEL = 0.24
HANDLE_Z = 0.09        # handle bar height above the table
HANDLE_LEN = 0.12      # bar length, sticking out of the drawer front toward the robot


def cabinet(name: str) -> MujocoXMLObject:
    """A welded cabinet with one drawer on a slide joint ``<name>_slide`` (0 = closed, opening
    moves the drawer toward -x, range 0..DRAWER_TRAVEL), with a handle bar sticking out of the
    drawer front toward the robot and a wider end cap, grasped top-down."""
    d, w, h, t = CAB_DEPTH, CAB_WIDTH, CAB_HEIGHT, 0.01
    wood, dark, metal = "0.55 0.38 0.22 1", "0.35 0.22 0.12 1", "0.7 0.7 0.75 1"
    shell = [
        _g("box", (d / 2, w / 2, t / 2), (0, 0, h - t / 2), wood),            # top
        _g("box", (d / 2, w / 2, t / 2), (0, 0, t / 2), wood),                # bottom
        _g("box", (d / 2, t / 2, h / 2), (0, w / 2 - t / 2, h / 2), wood),    # side
        _g("box", (d / 2, t / 2, h / 2), (0, -w / 2 + t / 2, h / 2), wood),   # side
        _g("box", (t / 2, w / 2, h / 2), (d / 2 - t / 2, 0, h / 2), wood),    # back
    ]
    dd, dw, dh = d - 2 * t, w - 2 * t - 0.004, h - 2 * t - 0.006   # drawer box
    z0 = t + 0.003 + dh / 2
    fr = "friction=\"1 0.005 0.0001\""
    drawer = [
        _g("box", (dd / 2, dw / 2, 0.004), (0, 0, z0 - dh / 2 + 0.004), dark, extra=fr),
        _g("box", (dd / 2, 0.004, dh / 2 * 0.8), (0, dw / 2 - 0.004, z0 - dh * 0.1), dark),
        _g("box", (dd / 2, 0.004, dh / 2 * 0.8), (0, -dw / 2 + 0.004, z0 - dh * 0.1), dark),
        _g("box", (0.004, dw / 2, dh / 2 * 0.8), (dd / 2 - 0.004, 0, z0 - dh * 0.1), dark),
        # front panel, flush with the cabinet front (x = -d/2)
        _g("box", (0.006, w / 2 - 0.003, h / 2 - 0.004), (-d / 2 + 0.006, 0, h / 2), dark),
        # handle bar (3 cm wide, 2.4 cm tall) and end cap (7 cm wide, 4 cm tall)
        _g("box", (HANDLE_LEN / 2, 0.015, 0.012), (-d / 2 - HANDLE_LEN / 2, 0, HANDLE_Z), metal,
           name="handle"),
        _g("box", (0.008, 0.035, 0.02), (-d / 2 - HANDLE_LEN - 0.008, 0, HANDLE_Z), metal,
           name="handle_cap"),
    ]
    inner = "\n".join(shell) + f"""
        <body name="drawer" pos="0 0 0">
          <inertial pos="0 0 {z0:.4f}" mass="0.6" diaginertia="0.004 0.004 0.004"/>
          <joint name="slide" type="slide" axis="-1 0 0" range="0 {DRAWER_TRAVEL}" limited="true"
                 damping="3" frictionloss="0.5" armature="0.01"/>
          {chr(10).join(drawer)}
        </body>"""
    return _xml_object(name, inner, h, w / 2, free=False)


# Cup and bowl (pour task).
CUP_R, CUP_H = 0.032, 0.085
BOWL_R, BOWL_H = 0.075, 0.045


def _ring(r: float, height: float, n: int, thick: float, z0: float, rgba: str,
          extra: str = "") -> list[str]:
    half_w = r * math.tan(math.pi / n) + thick / 2
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        q = f'euler="0 0 {a:.5f}"'
        out.append(
            f'<geom type="box" size="{thick / 2:.5f} {half_w:.5f} {height / 2:.5f}" '
            f'pos="{(r + thick / 2) * math.cos(a):.5f} {(r + thick / 2) * math.sin(a):.5f} '
            f'{z0 + height / 2:.5f}" {q} rgba="{rgba}" group="0" {extra}/>')
    return out


GRIP_W = 0.032       # width (y) of the grip block the fingers squeeze
GRIP_OUT = 0.026     # how far the grip block sticks out of the wall (radially, -x)
GRIP_H = 0.04        # height of the grip block, its top 5 mm below the rim


def cup(name: str) -> MujocoXMLObject:
    """A free cup: a disc bottom and a ring of 12 box staves (6 mm), inner radius CUP_R, height
    CUP_H, with a grip block on its -x side (GRIP_W wide, GRIP_OUT deep), grasped top-down with
    the fingers closing along y, so the hand stays clear of the cup mouth."""
    rgba = "0.2 0.45 0.85 1"
    fr = 'density="600" friction="1.5 0.005 0.0001"'
    parts = [_g("cylinder", (CUP_R + 0.006, 0.004), (0, 0, 0.004), rgba, extra='density="600"')]
    parts += _ring(CUP_R, CUP_H - 0.008, 12, 0.006, 0.008, rgba, extra=fr)
    parts.append(_g("box", (GRIP_OUT / 2, GRIP_W / 2, GRIP_H / 2),
                    (-(CUP_R + 0.005 + GRIP_OUT / 2), 0, CUP_H - 0.005 - GRIP_H / 2), rgba,
                    extra=fr))
    return _xml_object(name, "\n".join(parts), CUP_H, CUP_R + 0.006, free=True)


def bowl(name: str) -> MujocoXMLObject:
    """A welded bowl: 12 mm floor (thinner floors let 9 mm balls tunnel), 16 staves."""
    rgba = "0.85 0.75 0.3 1"
    parts = [_g("cylinder", (BOWL_R + 0.006, 0.006), (0, 0, 0.006), rgba)]
    parts += _ring(BOWL_R, BOWL_H - 0.012, 16, 0.006, 0.012, rgba)
    return _xml_object(name, "\n".join(parts), BOWL_H, BOWL_R + 0.006, free=False)
