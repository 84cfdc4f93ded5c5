"""envs.scene on a hand-written MJCF model: every expected value is derived by hand from the XML."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from envs import scene

TETRA = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])

XML = """
<mujoco>
  <asset>
    <mesh name="tetra" vertex="0 0 0  0.1 0 0  0 0.2 0  0 0 0.3" face="0 2 1  0 1 3  0 3 2  1 2 3"/>
    <material name="red" rgba="0.9 0.1 0.1 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.2 0.2 0.2 1"/>
    <body name="boxbody" pos="0 0 0.5">
      <freejoint/>
      <geom name="box_vis" type="box" size="0.1 0.2 0.3" rgba="1 0 0 1"
            contype="0" conaffinity="0" group="1"/>
      <geom name="box_col" type="box" size="0.1 0.2 0.3" group="0"/>
    </body>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 0 1"/>
      <geom name="cap" type="capsule" size="0.05 0.2" pos="0.5 0 0" euler="0 90 0" rgba="0 1 0 1"/>
      <geom name="ghost" type="sphere" size="0.1" rgba="1 1 1 0"/>
      <geom name="hidden" type="sphere" size="0.1" group="3"/>
      <body name="hand" pos="1 0 0">
        <geom name="ball" type="sphere" size="0.07" rgba="0 0 1 1"/>
        <geom name="tet" type="mesh" mesh="tetra" pos="0 0 0.1" material="red"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(XML)


def _by_name(desc: dict) -> dict[str, dict]:
    return {g["name"]: g for g in desc["geoms"]}


def test_visibility_rule_keeps_visual_geoms_only(model: mujoco.MjModel) -> None:
    desc = scene.extract_scene(model)
    assert set(_by_name(desc)) == {"floor", "box_vis", "cap", "ball", "tet"}
    assert desc["skipped"] == {
        "hidden_group": 1,
        "transparent": 1,
        "unsupported_type": 0,
        "collision_duplicate": 1,
    }
    assert [b["name"] for b in desc["bodies"]] == ["world", "boxbody", "arm", "hand"]


def test_geom_fields(model: mujoco.MjModel) -> None:
    desc = scene.extract_scene(model)
    g = _by_name(desc)
    names = [b["name"] for b in desc["bodies"]]
    assert g["box_vis"]["type"] == "box"
    assert g["box_vis"]["size"] == pytest.approx([0.1, 0.2, 0.3])
    assert g["box_vis"]["rgba"] == pytest.approx([1, 0, 0, 1])
    assert names[g["box_vis"]["body"]] == "boxbody"
    assert g["floor"]["type"] == "plane" and names[g["floor"]["body"]] == "world"
    assert g["ball"]["type"] == "sphere" and g["ball"]["size"][0] == pytest.approx(0.07)
    cap = g["cap"]
    assert cap["type"] == "capsule" and cap["size"][:2] == pytest.approx([0.05, 0.2])
    assert cap["pos"] == pytest.approx([0.5, 0, 0])
    c = math.cos(math.pi / 4)
    assert cap["quat"] == pytest.approx([c, 0, c, 0], abs=1e-6)  # euler 0 90 0 about y
    # default geom rgba + material: the material's colour
    assert g["tet"]["rgba"] == pytest.approx([0.9, 0.1, 0.1, 1], abs=1e-6)
    assert g["box_vis"]["mesh"] is None


def test_mesh_vertices_in_geom_frame_reproduce_the_xml(model: mujoco.MjModel) -> None:
    desc = scene.extract_scene(model)
    tet = _by_name(desc)["tet"]
    mesh = desc["meshes"][tet["mesh"]]
    verts = np.array(mesh["vertices"]).reshape(-1, 3)
    faces = np.array(mesh["faces"]).reshape(-1, 3)
    assert verts.shape == (4, 3) and faces.shape == (4, 3)
    assert faces.min() >= 0 and faces.max() == 3
    quat = np.array(tet["quat"])
    in_body = []
    for v in verts:
        out = np.zeros(3)
        mujoco.mju_rotVecQuat(out, v, quat)
        in_body.append(out + np.array(tet["pos"]))
    expected = TETRA + np.array([0.0, 0.0, 0.1])  # the geom's pos in the XML
    got = np.array(in_body)
    for e in expected:
        assert np.min(np.linalg.norm(got - e, axis=1)) < 1e-5


def test_body_poses_match_hand_derived_kinematics(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    desc = scene.extract_scene(model)
    a = 0.6
    qfree = [0.3, -0.2, 0.7, math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
    data.qpos[:7] = qfree
    data.qpos[7] = math.pi / 2
    mujoco.mj_forward(model, data)
    xpos, xquat = scene.BodyPoser(desc)(data)
    assert xpos.dtype == np.float64 and xquat.dtype == np.float64
    assert xpos.shape == (4, 3) and xquat.shape == (4, 4)
    assert xpos.flags.c_contiguous and xquat.flags.c_contiguous
    names = [b["name"] for b in desc["bodies"]]
    i_box, i_hand = names.index("boxbody"), names.index("hand")
    np.testing.assert_allclose(xpos[i_box], qfree[:3], atol=1e-12)
    np.testing.assert_allclose(xquat[i_box], qfree[3:], atol=1e-12)
    # arm at (0, 0, 1) turned 90 degrees about z; hand 1 m along the arm's x: world (0, 1, 1)
    np.testing.assert_allclose(xpos[i_hand], [0.0, 1.0, 1.0], atol=1e-12)
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(xquat[i_hand], [c, 0.0, 0.0, c], atol=1e-12)
    # copies, not views
    xpos[0, 0] = 99.0
    assert data.xpos[0, 0] == 0.0


def test_body_poses_rejects_bad_ids(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    with pytest.raises(ValueError, match="body ids"):
        scene.body_poses(data, np.array([0, 17]))


def test_json_round_trip(model: mujoco.MjModel) -> None:
    assert json.loads(scene.scene_json(model)) == json.loads(json.dumps(scene.extract_scene(model)))


def test_mujoco_handles(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    plain = SimpleNamespace(model=model, data=data)
    assert scene.mujoco_handles(plain) == (model, data)
    robosuite_like = SimpleNamespace(
        sim=SimpleNamespace(model=SimpleNamespace(_model=model), data=SimpleNamespace(_data=data))
    )
    assert scene.mujoco_handles(robosuite_like) == (model, data)
    gym_like = SimpleNamespace(unwrapped=plain)
    assert scene.mujoco_handles(gym_like) == (model, data)
    with pytest.raises(TypeError, match="no MuJoCo model"):
        scene.mujoco_handles(SimpleNamespace())
