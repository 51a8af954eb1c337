"""The structural joint finder (``logs/rig.py``) on joint trees other than a BVH file's: tf trees of an
openni-style skeleton rooted at the torso, at the head and at a hand, names with and without side
hints; expected roles written here by hand from the tree drawn in each test."""

from __future__ import annotations

import numpy as np
import pytest

from retarget_cli.logs.rig import NotHuman, find_roles, side_of_name

# An upright person, metres, z up, facing +x (left = +y): openni_tracker's joints.
POSITIONS = {
    "torso": (0, 0, 1.2), "neck": (0, 0, 1.45), "head": (0, 0, 1.65),
    "left_shoulder": (0, 0.2, 1.45), "left_elbow": (0.05, 0.25, 1.17), "left_hand": (0.3, 0.25, 1.1),
    "right_shoulder": (0, -0.2, 1.45), "right_elbow": (0.0, -0.22, 1.17), "right_hand": (0.0, -0.22, 0.9),
    "left_hip": (0, 0.1, 0.95), "left_knee": (0.02, 0.1, 0.5), "left_foot": (0, 0.1, 0.08),
    "right_hip": (0, -0.1, 0.95), "right_knee": (0.02, -0.1, 0.5), "right_foot": (0, -0.1, 0.08),
}
TORSO_ROOTED = {"torso": None, "neck": "torso", "head": "neck", "left_shoulder": "neck", "right_shoulder": "neck",
                "left_elbow": "left_shoulder", "left_hand": "left_elbow", "right_elbow": "right_shoulder",
                "right_hand": "right_elbow", "left_hip": "torso", "right_hip": "torso", "left_knee": "left_hip",
                "left_foot": "left_knee", "right_knee": "right_hip", "right_foot": "right_knee"}


def rerooted(parents: dict, root: str) -> dict:
    """The same tree with ``root`` as its root (every edge on the way to it reversed)."""
    neighbours: dict[str, set] = {n: set() for n in parents}
    for child, parent in parents.items():
        if parent is not None:
            neighbours[child].add(parent)
            neighbours[parent].add(child)
    out, stack = {root: None}, [root]
    while stack:
        k = stack.pop()
        for n in neighbours[k]:
            if n not in out:
                out[n] = k
                stack.append(n)
    return out


@pytest.mark.parametrize("root", ["torso", "head", "left_hand", "right_foot"])
def test_an_openni_tf_tree_rooted_anywhere_gives_each_joint_its_own_role(root):
    parents = rerooted(TORSO_ROOTED, root)
    rest = {n: np.array(p, float) for n, p in POSITIONS.items()}
    roles = find_roles(parents, rest)
    assert roles.joints == {name: name for name in POSITIONS}
    np.testing.assert_allclose(roles.up, [0, 0, 1], atol=1e-12)  # torso (spine bottom) to neck


def test_sides_come_from_geometry_when_names_do_not_tell():
    """Joints named a1..a3 / b1..b3: the arm on the body's left (up x forward, forward from the toes) is left."""
    names = {"left_shoulder": "a1", "left_elbow": "a2", "left_hand": "a3", "right_shoulder": "b1", "right_elbow": "b2",
             "right_hand": "b3", "left_hip": "c1", "left_knee": "c2", "left_foot": "c3", "right_hip": "d1",
             "right_knee": "d2", "right_foot": "d3"}
    rename = lambda n: names.get(n, n)  # noqa: E731
    parents = {rename(c): (None if p is None else rename(p)) for c, p in TORSO_ROOTED.items()}
    rest = {rename(n): np.array(p, float) for n, p in POSITIONS.items()}
    parents.update({"c4": "c3", "d4": "d3"})  # toes, forward (+x) of the ankles
    rest.update({"c4": np.array([0.15, 0.1, 0.02]), "d4": np.array([0.15, -0.1, 0.02])})
    roles = find_roles(parents, rest)
    assert roles.joints["left_hand"] == "a3" and roles.joints["right_elbow"] == "b2" and roles.joints["left_foot"] == "c3"
    assert any("told from geometry" in note for note in roles.notes)
    mirrored = {n: p * np.array([1, -1, 1]) for n, p in rest.items()}  # the same names on the other side
    assert find_roles(parents, mirrored).joints["left_hand"] == "b3"


def test_a_twist_joint_is_skipped_only_when_the_motion_keeps_it_in_line():
    """A joint half way along the upper arm: in line in every frame (twist) it is skipped; bent in the
    motion, it is the elbow and the next joint the wrist."""
    parents = dict(TORSO_ROOTED, left_twist="left_shoulder", left_elbow="left_twist")
    rest = {n: np.array(p, float) for n, p in POSITIONS.items()}
    rest["left_twist"] = (rest["left_shoulder"] + rest["left_elbow"]) / 2
    frames = 5
    motion = {n: np.tile(p, (frames, 1)) for n, p in rest.items()}
    bend = np.linspace(0.2, 1.0, frames)[:, None]
    motion["left_hand"] = rest["left_elbow"] + np.hstack([0.25 * np.sin(bend), np.zeros((frames, 1)), -0.25 * np.cos(bend)])
    roles = find_roles(parents, rest, motion)
    assert roles.joints["left_elbow"] == "left_elbow" and roles.joints["left_shoulder"] == "left_shoulder"
    assert any("left_twist" in note for note in roles.notes)


@pytest.mark.parametrize("name, side", [
    ("LeftArm", "left"), ("mixamorig:RightForeArm", "right"), ("clavicle.L", "left"), ("upperarm01.R", "right"),
    ("Shoulder_L", "left"), ("l_elbow", "left"), ("Hand_r", "right"), ("lShldr", "left"), ("rCollar", "right"),
    ("lcollar", "left"), ("relbow", "right"), ("LHipJoint", "left"), ("RThumb", "right"), ("LowerBack", None),
    ("lowerneck", None), ("Spine1", None), ("Chest2", None), ("head", None),
])
def test_side_from_name(name, side):
    assert side_of_name(name) == side


def test_a_tree_without_two_arms_is_not_human():
    with pytest.raises(NotHuman, match="no human skeleton found"):
        find_roles({"a": None, "b": "a", "c": "b", "d": "c"}, {k: np.array([0, 0, i], float) for i, k in enumerate("abcd")})
    one_arm = {k: v for k, v in TORSO_ROOTED.items() if k not in ("right_shoulder", "right_elbow", "right_hand")}
    with pytest.raises(NotHuman):
        find_roles(one_arm, {n: np.array(POSITIONS[n], float) for n in one_arm})
