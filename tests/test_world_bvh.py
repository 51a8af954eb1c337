"""BVH clips from other projects (tests/data/world/bvh/, README there) and, where a family cannot be
shipped, clips written here with that rig's names, offsets and channel orders.

For each: the tracker joints the structural finder picks, the unit it chooses, and the elbow bend
(both arms) and the right shoulder's pitch against an independent forward kinematics: this file's
own parser of the HIERARCHY and MOTION text and scipy's ``Rotation`` over the clip's channels
(``test_logs_bvh.independent_positions``), never the reader's FK.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs.formats import ReadOptions
from retarget_cli.logs.reader import read_session
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS
from retarget_cli.skeleton import arm_angles
from test_logs_bvh import angle, bvh_text, independent_positions

WORLD = Path(__file__).parent / "data" / "world" / "bvh"
HERB = load_robot_config("herb")
J = {name: k for k, name in enumerate(SKELETON_JOINTS)}
TOLERANCE = 0.01  # rad


def parse_text(text: str) -> tuple[list, dict[str, np.ndarray]]:
    """(tree, values): ``tree`` as ``test_logs_bvh`` writes it ``[(name, parent, offset, channels)]`` in
    file order (end sites left out), ``values[name]`` ``(F, channels)``: a parser of this file's own."""
    head, motion = text.split("MOTION", 1)
    tokens = head.split()
    tree, stack, k, pending, in_end = [], [], 0, None, 0
    while k < len(tokens):
        word = tokens[k]
        if word in ("ROOT", "JOINT"):
            pending, k = tokens[k + 1], k + 2
            tree.append([pending, stack[-1] if stack else None, None, []])
        elif word == "End":
            pending, in_end, k = "<end>", in_end + 1, k + 2
        elif word == "{":
            stack.append(pending)
            k += 1
        elif word == "}":
            if stack.pop() == "<end>":
                in_end -= 1
            k += 1
        elif word == "OFFSET":
            if stack[-1] != "<end>":
                tree[-1][2] = tuple(float(v) for v in tokens[k + 1:k + 4])
            k += 4
        elif word == "CHANNELS":
            count = int(tokens[k + 1])
            tree[-1][3] = tokens[k + 2:k + 2 + count]
            k += 2 + count
        else:
            k += 1
    numbers = re.split(r"Frame Time:\s*\S+", motion, maxsplit=1)[1].split()
    width = sum(len(c) for *_, c in tree)
    data = np.array(numbers, float).reshape(-1, width)
    values, column = {}, 0
    for name, _, _, channels in tree:
        values[name] = data[:, column:column + len(channels)]
        column += len(channels)
    return [tuple(entry) for entry in tree], values


def bend(truth: dict[str, np.ndarray], shoulder: str, elbow: str, hand: str) -> np.ndarray:
    return angle(truth[elbow] - truth[shoulder], truth[hand] - truth[elbow])


def session_bend(session, side: str) -> np.ndarray:
    p = session.positions
    return angle(p[:, J[f"{side}_elbow"]] - p[:, J[f"{side}_shoulder"]], p[:, J[f"{side}_hand"]] - p[:, J[f"{side}_elbow"]])


def shoulder_pitch(truth: dict[str, np.ndarray], torso: str, neck: str, arms: dict) -> np.ndarray:
    """|q2| of HERB's right arm: the angle between the right upper arm and the body's forward axis
    (x_b = y_b x z_b, z_b = neck - torso, y_b = left - right shoulder), from the positions alone."""
    z = truth[neck] - truth[torso]
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = truth[arms["left"][0]] - truth[arms["right"][0]]
    y -= np.sum(y * z, axis=1, keepdims=True) * z
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    forward = np.cross(y, z)
    return angle(truth[arms["right"][1]] - truth[arms["right"][0]], forward)


def check_clip(path: Path, unit: str, torso: str, neck: str, arms: dict, head: str | None = None,
               options: ReadOptions | None = None):
    """Read ``path``, check the roles, the unit and the angles against the independent FK; return the session."""
    session = read_session(path, HERB, options)
    found = next(w for w in session.warnings if w.startswith("BVH joints"))
    expected = {"torso": torso, "neck": neck, "head": head, **{f"{s}_{p}": n for s in arms for p, n in zip(("shoulder", "elbow", "hand"), arms[s])}}
    for role, name in expected.items():
        if name is None:
            assert f" {role} " not in found.split("; none for")[0], found
        else:
            assert f"{role} {name}," in found + ",", (role, found)
    if unit:
        assert any(w.startswith(f"BVH unit: {unit} (") for w in session.warnings), session.warnings
    tree, values = parse_text(path.read_text())
    truth = independent_positions(values, tree)
    for side in ("left", "right"):
        expected_bend = bend(truth, *arms[side])
        assert np.abs(session_bend(session, side) - expected_bend).max() < TOLERANCE, side
    result = arm_angles(session, HERB, joint_limits(HERB))
    assert result.valid.all()
    assert np.abs(result.values[:, 3] - bend(truth, *arms["right"])).max() < TOLERANCE
    free = ~result.shoulder_held
    pitch = shoulder_pitch(truth, torso, neck, arms)
    assert np.abs(np.abs(result.values[free, 1]) - pitch[free]).max() < TOLERANCE
    return session, truth


# ----------------------------------------------------------------------------- shipped clips

CMU_ARMS = {"left": ("LeftArm", "LeftForeArm", "LeftHand"), "right": ("RightArm", "RightForeArm", "RightHand")}
SHIPPED = {
    # CMU's widespread conversion: Neck at OFFSET 0 0 0 from Spine1, LeftShoulder = clavicle at Spine1 too
    "cmu_01_01_cgspeed.bvh": ("cmu", "Spine", "Neck1", CMU_ARMS, "Head"),
    # PFNN's hierarchy (the CMU layout in metres; 60 frames near the rest pose)
    "pfnn_hierarchy.bvh": ("m", "Spine", "Neck1", CMU_ARMS, "Head"),
    # A Mixamo export (mixamorig: prefix, HeadTop_End and eyes as joints, fingers)
    "mixamo_bvh_python.bvh": ("cm", "mixamorig:Spine1", "mixamorig:Neck",
                              {s: tuple(f"mixamorig:{n}" for n in arm) for s, arm in CMU_ARMS.items()}, "mixamorig:Head"),
    # Biovision / MocapBank: LeftCollar = clavicle, LeftShoulder = upper arm
    "mocapbank_bvh_python.bvh": ("cm", "Chest", "Neck", {"left": ("LeftShoulder", "LeftElbow", "LeftWrist"),
                                                          "right": ("RightShoulder", "RightElbow", "RightWrist")}, "Head"),
    # MakeHuman's default rig: clavicle, shoulder01, upperarm01, twist upperarm02, lowerarm01, twist lowerarm02, wrist; Z up, dm
    "makehuman_benchmark_rotations.bvh": ("dm", "spine03", "neck01", {"left": ("upperarm01.L", "lowerarm01.L", "wrist.L"),
                                                                      "right": ("upperarm01.R", "lowerarm01.R", "wrist.R")}, "head"),
    # MakeHuman's older rig: Clavicle_L, UpArm_L, LoArm_L, Hand_L, zero-length __ helper joints, a jaw, eyes and tongue; Z up, dm
    "makehuman_walk1.bvh": ("dm", "Spine2", "Neck", {"left": ("UpArm_L", "LoArm_L", "Hand_L"), "right": ("UpArm_R", "LoArm_R", "Hand_R")},
                            "Head"),
}


#: The ankles, not the toes (a foot's short end bones are dropped), where the clip has toes.
FEET = {"cmu_01_01_cgspeed.bvh": "LeftFoot", "pfnn_hierarchy.bvh": "LeftFoot", "mixamo_bvh_python.bvh": "mixamorig:LeftFoot",
        "mocapbank_bvh_python.bvh": "LeftAnkle", "makehuman_walk1.bvh": "Foot_L"}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_a_public_clip_reads_with_the_independent_elbow_bend_and_unit(name):
    unit, torso, neck, arms, head = SHIPPED[name]
    session, _ = check_clip(WORLD / name, unit, torso, neck, arms, head)
    if name in FEET:
        assert any(f"left_foot {FEET[name]}," in w for w in session.warnings)
    assert session.frame_count == len(parse_text((WORLD / name).read_text())[1][torso])


def test_cmu_keeps_the_clavicle_out_of_the_shoulder_and_the_zero_length_neck_out_of_the_body_frame():
    """The CMU clip that gave '278 of 278 frames undefined': every frame is now defined, and the notes
    say which zero-length bones were skipped."""
    session = read_session(WORLD / "cmu_01_01_cgspeed.bvh", HERB)
    note = next(w for w in session.warnings if "zero-length" in w)
    assert "LeftShoulder" in note and "Neck" in note
    assert "BVH unit: cmu" in " ".join(session.warnings)


def test_a_clip_that_is_not_a_human_is_refused_in_one_line():
    path = WORLD / "fairmotion_sinusoidal_chain.bvh"
    with pytest.raises(RetargetError) as caught:
        read_session(path, HERB)
    text = str(caught.value)
    assert text.startswith(f"{path}: no human skeleton found") and "base, child1, child2, child3 (4 joints)" in text
    assert "--joint-map" in text and "\n" not in text


def test_the_not_human_refusal_and_the_cli_say_it_in_one_line(monkeypatch, capsys):
    from cli_run import run_cli

    code, out, err = run_cli(monkeypatch, capsys, "inspect", WORLD / "fairmotion_sinusoidal_chain.bvh")
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "no human skeleton found" in err


# ----------------------------------------------------------------------------- families written here

ZXY, ZYX, XYZ = ["Zrotation", "Xrotation", "Yrotation"], ["Zrotation", "Yrotation", "Xrotation"], ["Xrotation", "Yrotation", "Zrotation"]
POS = ["Xposition", "Yposition", "Zposition"]


def mirror(entries: list, *renames: tuple[str, str]) -> list:
    """The right side of left-side ``entries``: names (and parents among them) renamed by the first
    matching ``(left, right)`` prefix or part, x offsets negated."""
    def rename(name: str) -> str:
        for left, right in renames:
            if name.startswith(left):
                return right + name[len(left):]
        return name

    own = {n for n, *_ in entries}
    return [(rename(n), rename(p) if p in own else p, (-o[0], o[1], o[2]), c) for n, p, o, c in entries]


#: LAFAN1's header and first frame as a published excerpt quotes them (see the data README): every
#: joint Z Y X, the root's positions first; bones along local X.
LAFAN1_FRAME = [float(v) for v in """-224.689499 91.882057 -431.625488 91.911438 5.797277 88.877003 -173.825528 -1.357308
177.800425 -8.189491 -1.405895 -8.436305 72.185442 4.507118 -5.155255 21.454553 0.003093 -0.000001 -171.432885 6.949201 -171.416698
-10.045297 3.093132 10.020026 77.536437 -5.597355 6.281055 21.454560 -0.003116 -0.000019 6.938949 -0.425479 0.083695 3.863257 -0.856897
0.159520 3.545122 -0.855727 0.162024 5.062785 -5.967228 -2.955440 -18.981926 10.359066 -7.856502 -95.384773 -86.109622 -86.694348
-1.744817 13.837001 -10.454342 -23.351689 -15.926113 1.189659 8.269972 -3.007814 30.896924 -101.166918 82.060809 81.176272 -5.484384
-12.039369 6.737670 -22.244692 15.926982 -1.200329 7.052535 3.369541 -14.328745""".split()]


def lafan1() -> list:
    """LAFAN1 (ubisoft-laforge-animation-dataset, CC BY-NC-ND 4.0: not shipped, see the data README):
    its names, offsets (cm) and channel orders, in its file order; bones along local X at zero rotation."""
    def side(name: str, sign: float, offsets: list) -> list:
        parents = ["Hips", f"{name}UpLeg", f"{name}Leg", f"{name}Foot"]
        return [(f"{name}{part}", parent, offset, ZYX) for part, parent, offset in zip(("UpLeg", "Leg", "Foot", "Toe"), parents, offsets)]

    def arm(name: str, offsets: list) -> list:
        parents = ["Spine2", f"{name}Shoulder", f"{name}Arm", f"{name}ForeArm"]
        return [(f"{name}{part}", parent, offset, ZYX) for part, parent, offset in zip(("Shoulder", "Arm", "ForeArm", "Hand"), parents, offsets)]

    return ([("Hips", None, (-224.689499, 91.882057, -431.625488), POS + ZYX)]
            + side("Left", 1, [(0.103456, 1.857840, 10.548509), (43.5, -0.000042, 0.00001), (42.372192, 0.000019, 0.0), (17.299999, 0.0, 0.000003)])
            + side("Right", -1, [(0.103456, 1.857823, -10.548508), (43.500042, -0.000027, 0.000004), (42.372261, 0.0, 0.00001),
                                 (17.299994, -0.000006, 0.000017)])
            + [("Spine", "Hips", (6.901967, -2.603732, -0.000003), ZYX), ("Spine1", "Spine", (12.588099, 0.00001, 0.000008), ZYX),
               ("Spine2", "Spine1", (12.343201, -0.000018, -0.000005), ZYX), ("Neck", "Spine2", (25.832890, 0.000023, 0.000007), ZYX),
               ("Head", "Neck", (11.766609, -0.000008, -0.000006), ZYX)]
            + arm("Left", [(19.745909, -1.480347, 6.000101), (11.284133, 0.000018, -0.00002), (33.00005, -0.000013, 0.000019),
                           (25.200005, 0.000032, 0.000011)])
            + arm("Right", [(19.746101, -1.480358, -6.000078), (11.28414, 0.0, -0.000001), (33.000103, 0.000016, -0.000001),
                            (25.199762, 0.000123, 0.000432)]))


def lafan1_motion(tree: list, frames: int, seed: int = 3) -> dict[str, np.ndarray]:
    """Frame 0 LAFAN1's own first frame; then upright as its data stands the actor up (the hips turned
    about 90 degrees about Z and X, the legs about 180), the arms down, wobbles on top."""
    values = wobble(tree, frames, seed)
    column = 0
    for name, _, _, channels in tree:
        real = np.array(LAFAN1_FRAME[column:column + len(channels)])
        values[name] = values[name] + real if name != "Hips" else np.tile(real, (frames, 1)) + values[name]
        column += len(channels)
    values["Hips"][0] = LAFAN1_FRAME[:6]
    for name, *_ in tree:
        if name != "Hips":
            values[name][0] = LAFAN1_FRAME[sum(len(c) for n, _, _, c in tree[:[e[0] for e in tree].index(name)]):][:3]
    return values


def wobble(tree: list, frames: int, seed: int) -> dict[str, np.ndarray]:
    """Every rotation channel a smooth random motion of +-25 degrees, the elbows +-60 around 60; the
    root's positions a slow walk (file units, about a metre's worth at the clip's scale is not needed)."""
    rng = np.random.default_rng(seed)
    s = np.arange(frames)[:, None] / 10.0
    values = {}
    for name, parent, _, channels in tree:
        phase, speed = rng.uniform(0, 6, len(channels)), rng.uniform(0.5, 1.5, len(channels))
        amplitude = np.array([0.0 if c.endswith("position") else 25.0 for c in channels])
        values[name] = np.round(amplitude * np.sin(speed * s + phase), 4)
        if parent is None:
            values[name][:, [k for k, c in enumerate(channels) if c.endswith("position")]] = 0.0
    for name, _, _, channels in tree:
        if re.search(r"(fore|elbow|loarm|lowerarm)", name, re.I):
            values[name][:, 0] = np.round(60 + 50 * np.sin(0.7 * s[:, 0] + len(name)), 4)
    return values


def daz_camel() -> list:
    """Daz Studio (a CMU clip exported in cm): hip, abdomen, chest, neck, head, lCollar, lShldr,
    lForeArm, lHand, lThigh, lShin, lFoot; the rest pose's arms raised 45 degrees, a head-top end."""
    left = [("lCollar", "chest", (3.5, 18.0, -1.0), ZXY), ("lShldr", "lCollar", (11.0, 1.0, 0.0), ZXY),
            ("lForeArm", "lShldr", (19.8, 19.8, 0.0), ZXY), ("lHand", "lForeArm", (17.7, 17.7, 0.0), ZXY),
            ("lThigh", "hip", (9.0, -6.0, 0.0), ZXY), ("lShin", "lThigh", (0.0, -43.0, 1.0), ZXY), ("lFoot", "lShin", (0.0, -42.0, -2.0), ZXY)]
    return ([("hip", None, (0.0, 100.0, 0.0), POS + ZXY), ("abdomen", "hip", (0.0, 8.0, 0.0), ZXY),
             ("chest", "abdomen", (0.0, 20.0, 0.0), ZXY), ("neck", "chest", (0.0, 24.0, -1.0), ZXY), ("head", "neck", (0.0, 9.0, 1.0), ZXY)]
            + left + mirror(left, ("l", "r")))


def poser_pirouette() -> list:
    """three.js's examples/models/bvh/pirouette.bvh (Poser/Daz names in lower case, a root with only
    three rotation channels, ``neck`` with an End Site and no head): its names, offsets and orders."""
    left = [("lcollar", "chest", (2.68224, 19.2634, -4.8768), ZYX), ("lshldr", "lcollar", (8.77824, -1.95073, 1.46304), ZYX),
            ("lforearm", "lshldr", (28.1742, -1.7115, 0.48768), ZYX), ("lhand", "lforearm", (22.5879, 0.773209, 7.07136), ZYX)]
    left_leg = [("lbuttock", "hip", (8.77824, 4.35084, 1.2192), ZYX), ("lthigh", "lbuttock", (0.0, -1.70687, -2.19456), ZYX),
                ("lshin", "lthigh", (0.0, -36.8199, 0.73152), ZYX), ("lfoot", "lshin", (-0.73152, -45.1104, -5.12064), ZYX)]
    return ([("hip", None, (0.0, 0.0, 0.0), ZYX), ("abdomen", "hip", (0.0, 20.6881, -0.73152), ZYX),
             ("chest", "abdomen", (0.0, 11.7043, -0.48768), ZYX), ("neck", "chest", (0.0, 22.1894, -2.19456), ZYX)]
            + left + mirror(left, ("l", "r")) + left_leg + mirror(left_leg, ("l", "r")))


def cgspeed_daz_friendly() -> list:
    """cgspeed's Daz-friendly CMU release: hip, abdomen, chest, neck, head, lshoulder (clavicle
    there), lelbow? no: lcollar, lshoulder, lelbow, lhand; here in feet, every joint Z X Y."""
    left = [("lcollar", "chest", (0.12, 0.6, 0.0), ZXY), ("lshoulder", "lcollar", (0.4, 0.0, 0.0), ZXY),
            ("lelbow", "lshoulder", (0.95, 0.0, 0.0), ZXY), ("lhand", "lelbow", (0.85, 0.0, 0.0), ZXY),
            ("lhip", "hip", (0.3, -0.2, 0.0), ZXY), ("lknee", "lhip", (0.0, -1.4, 0.0), ZXY), ("lfoot", "lknee", (0.0, -1.4, 0.0), ZXY)]
    return ([("hip", None, (0.0, 3.2, 0.0), POS + ZXY), ("abdomen", "hip", (0.0, 0.35, 0.0), ZXY),
             ("chest", "abdomen", (0.0, 0.65, 0.0), ZXY), ("neck", "chest", (0.0, 0.75, 0.0), ZXY), ("head", "neck", (0.0, 0.35, 0.0), ZXY)]
            + left + mirror(left, ("l", "r")))


def cmu_asf() -> list:
    """CMU converted from the original ASF/AMC: Hips, lowerback, Chest, Chest2, lowerneck, Neck, Head;
    LeftCollar = clavicle, LeftShoulder = upper arm, LeftElbow, LeftWrist, lhand and a thumb; inches."""
    left = [("LeftCollar", "Chest2", (1.2, 2.6, 0.0), ZYX), ("LeftShoulder", "LeftCollar", (5.8, 0.3, 0.0), ZYX),
            ("LeftElbow", "LeftShoulder", (11.3, 0.0, 0.0), ZYX), ("LeftWrist", "LeftElbow", (9.8, 0.0, 0.0), ZYX),
            ("lhand", "LeftWrist", (1.4, 0.0, 0.0), ZYX), ("lfingers", "lhand", (1.1, 0.0, 0.0), ZYX), ("lthumb", "LeftWrist", (0.8, 0.0, 0.8), ZYX),
            ("LeftHip", "Hips", (3.4, -2.9, 1.2), ZYX), ("LeftKnee", "LeftHip", (0.0, -16.8, 0.0), ZYX),
            ("LeftAnkle", "LeftKnee", (0.0, -16.4, 0.0), ZYX), ("LeftToe", "LeftAnkle", (0.0, -0.9, 3.6), ZYX)]
    return ([("Hips", None, (0.0, 37.0, 0.0), POS + ZYX), ("lowerback", "Hips", (0.0, 0.8, -0.1), ZYX), ("Chest", "lowerback", (0.0, 4.4, 0.0), ZYX),
             ("Chest2", "Chest", (0.0, 4.4, 0.2), ZYX), ("lowerneck", "Chest2", (0.0, 3.4, 0.0), ZYX), ("Neck", "lowerneck", (0.0, 1.9, 0.1), ZYX),
             ("Head", "Neck", (0.0, 2.0, 0.0), ZYX)] + left + mirror(left, ("Left", "Right"), ("l", "r")))


def h36m() -> list:
    """An H36M-style clip (video-to-BVH converters): no Head, ``Neck`` at the thorax's point (OFFSET 0),
    the upper arm named LeftShoulder hanging straight from the thorax; millimetres, X Y Z orders."""
    left = [("LeftShoulder", "Thorax", (150.0, -20.0, 0.0), XYZ), ("LeftElbow", "LeftShoulder", (280.0, 0.0, 0.0), XYZ),
            ("LeftWrist", "LeftElbow", (250.0, 0.0, 0.0), XYZ), ("LeftHip", "Hips", (130.0, 0.0, 0.0), XYZ),
            ("LeftKnee", "LeftHip", (0.0, -440.0, 0.0), XYZ), ("LeftAnkle", "LeftKnee", (0.0, -430.0, 0.0), XYZ)]
    return ([("Hips", None, (0.0, 950.0, 0.0), POS + XYZ), ("Spine", "Hips", (0.0, 230.0, 0.0), XYZ),
             ("Thorax", "Spine", (0.0, 250.0, 0.0), XYZ), ("Neck", "Thorax", (0.0, 0.0, 0.0), XYZ)]
            + left + mirror(left, ("Left", "Right")))


FAMILIES = {
    "lafan1": (lafan1, lafan1_motion, "cm", "Spine1", "Neck", CMU_ARMS, "Head", {"LeftToe": (0, 0, 0), "Head": (10, 0, 0)}),
    "daz": (daz_camel, None, "cm", "abdomen", "neck", {"left": ("lShldr", "lForeArm", "lHand"), "right": ("rShldr", "rForeArm", "rHand")},
            "head", {"head": (0.0, 18.0, 0.0), "lFoot": (0, -4, 12), "rFoot": (0, -4, 12)}),
    "poser pirouette": (poser_pirouette, None, "cm", "abdomen", "neck", {"left": ("lshldr", "lforearm", "lhand"),
                                                                          "right": ("rshldr", "rforearm", "rhand")}, None,
                        {"neck": (0, 10, 0), "lhand": (11.2, 1.2, 3.4), "rhand": (-11.2, 1.2, 3.4)}),
    "cgspeed daz-friendly": (cgspeed_daz_friendly, None, "ft", "abdomen", "neck", {"left": ("lshoulder", "lelbow", "lhand"),
                                                                                  "right": ("rshoulder", "relbow", "rhand")}, "head", {}),
    "cmu asf": (cmu_asf, None, "in", "Chest", "lowerneck", {"left": ("LeftShoulder", "LeftElbow", "LeftWrist"),
                                                                 "right": ("RightShoulder", "RightElbow", "RightWrist")}, "Head", {}),
    "h36m": (h36m, None, "mm", "Spine", "Thorax", {"left": ("LeftShoulder", "LeftElbow", "LeftWrist"),
                                                    "right": ("RightShoulder", "RightElbow", "RightWrist")}, None, {}),
}


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_a_rig_family_written_here_reads_with_the_independent_elbow_bend_and_unit(tmp_path, family):
    make, motion_of, unit, torso, neck, arms, head, end_sites = FAMILIES[family]
    tree = make()
    values = (motion_of or (lambda t, f: wobble(t, f, 5)))(tree, 90)
    path = tmp_path / f"{family.replace(' ', '_')}.bvh"
    path.write_text(bvh_text(values, tree=tree, end_sites=end_sites))
    session, truth = check_clip(path, unit, torso, neck, arms, head)
    # up from the body: the placed actor's median torso-to-neck line is within 25 degrees of the sensor's z
    rise = np.median(session.positions[:, J["neck"]] - session.positions[:, J["torso"]], axis=0)
    assert np.degrees(np.arccos(rise[2] / np.linalg.norm(rise))) < 25


def test_lafan1_bones_along_local_x_do_not_tilt_the_actor(tmp_path):
    """In the zero-rotation pose LAFAN1's spine lies along +X; the reader takes up from the moving
    body, so the placed hips-to-head line stands within a few degrees of vertical (the old reader
    took the rest pose's hips-to-head, X here, and laid the actor down)."""
    tree = lafan1()
    values = {name: np.zeros((60, len(c))) for name, _, _, c in tree}
    values["Hips"][:, 3] = 90.0  # only a stand-up turn of the hips (Z): a still, upright actor
    for side in ("Left", "Right"):
        values[f"{side}UpLeg"][:, 0] = 180.0
    path = tmp_path / "lafan1.bvh"
    path.write_text(bvh_text(values, tree=tree, end_sites={"Head": (10, 0, 0)}))
    session = read_session(path, HERB)
    rise = session.positions[:, J["head"]] - session.positions[:, J["torso"]]
    tilt = np.degrees(np.arccos(rise[:, 2] / np.linalg.norm(rise, axis=1)))
    assert tilt.max() < 1.0


def test_a_rig_without_head_or_neck_reads_with_the_shoulders(tmp_path):
    """No joint above the chest (the neck role falls to the chest itself): read, every frame defined."""
    tree = [entry for entry in cgspeed_daz_friendly() if entry[0] not in ("neck", "head")]
    path = tmp_path / "headless.bvh"
    path.write_text(bvh_text(wobble(tree, 30, 2), tree=tree, end_sites={}))
    session = read_session(path, HERB)
    assert np.isnan(session.positions[:, J["head"]]).all()
    assert any("neck chest," in w for w in session.warnings)
    assert arm_angles(session, HERB, joint_limits(HERB)).valid.all()


def test_a_human_with_200_face_bones_or_a_200_joint_chain_gives_a_bounded_one_line_error(tmp_path):
    tree = [("root", None, (0, 0, 0), POS + ZXY)] + [(f"bone{k:03d}", "root" if k == 0 else f"bone{k - 1:03d}", (0, 1, 0), ZXY)
                                                     for k in range(200)]
    path = tmp_path / "chain.bvh"
    path.write_text(bvh_text(wobble(tree, 3, 1), tree=tree, end_sites={}))
    with pytest.raises(RetargetError) as caught:
        read_session(path, HERB)
    text = str(caught.value)
    assert "no human skeleton found" in text and "(201 joints)" in text and len(text) < 700
    # a human with 200 face bones under the head reads, the face ignored
    face = [(f"face{k:03d}", "head", (0.01 * (k % 7), 0.02, 0.01 * (k % 5)), ZXY) for k in range(200)]
    human = cgspeed_daz_friendly() + face
    path = tmp_path / "face.bvh"
    path.write_text(bvh_text(wobble(human, 5, 1), tree=human, end_sites={}))
    session = read_session(path, HERB)
    assert any("head head," in w for w in session.warnings)


# ----------------------------------------------------------------------------- the user's map


def test_inspect_prints_a_map_that_reads_the_same_when_fed_back(tmp_path, monkeypatch, capsys):
    from cli_run import run_cli

    clip = WORLD / "mocapbank_bvh_python.bvh"
    code, out, err = run_cli(monkeypatch, capsys, "inspect", clip, "--joint-map", "-")
    assert code == 0, err
    assert out.startswith("# retarget joint map") and 'left_shoulder: "LeftShoulder"' in out and "right_elbow: \"RightElbow\"" in out
    mapping = tmp_path / "map.yaml"
    mapping.write_text(out)
    plain = read_session(clip, HERB)
    from retarget_cli.commands.common import read_options

    mapped = read_session(clip, HERB, read_options(joint_map=str(mapping)))
    np.testing.assert_array_equal(plain.positions, mapped.positions)
    assert any("joint map applied" in w for w in mapped.warnings)


def test_a_map_overrides_the_finder_and_reads_a_clip_that_is_no_human():
    """The four-joint chain, mapped by hand (torso, two shoulders, a right arm): read, and the right
    elbow bend (base to child2, child2 to child3) is the chain's own by the independent FK."""
    clip = WORLD / "fairmotion_sinusoidal_chain.bvh"
    mapping = {"torso": "child1", "left_shoulder": "child3", "right_shoulder": "base", "right_elbow": "child2", "right_hand": "child3"}
    session = read_session(clip, HERB, ReadOptions(bvh_scale="m", joint_map=tuple(mapping.items())))
    tree, values = parse_text(clip.read_text())
    truth = independent_positions(values, tree)
    expected = bend(truth, "base", "child2", "child3")
    assert np.ptp(expected) > 0.1
    np.testing.assert_allclose(session_bend(session, "right"), expected, atol=1e-9)
    assert np.isnan(session.positions[:, J["head"]]).all()  # not mapped, and no human to find it in


def test_a_map_naming_joints_the_clip_lacks_lists_them_all_at_once(tmp_path):
    from retarget_cli.commands.common import read_options

    mapping = tmp_path / "map.yaml"
    mapping.write_text("joints:\n  neck: Nek\n  left_shoulder: LArm\n  right_shoulder: RightShoulder\n")
    with pytest.raises(RetargetError) as caught:
        read_session(WORLD / "mocapbank_bvh_python.bvh", HERB, read_options(joint_map=str(mapping)))
    text = str(caught.value)
    assert "the joint map names joints the clip lacks: LArm, Nek;" in text and "(19 joints)" in text
    mapping.write_text("joints:\n  nek: Neck\n  elbow: X\n")
    with pytest.raises(RetargetError, match=r"map\.yaml: unknown tracker joints 'nek', 'elbow'; valid: head, neck, torso"):
        read_options(joint_map=str(mapping))


def test_tracker_joints_a_map_removes_are_listed_all_at_once_with_the_clips_joints(tmp_path):
    from retarget_cli.commands.common import read_options

    mapping = tmp_path / "map.yaml"
    mapping.write_text("joints:\n  torso: null\n  right_shoulder: null\n  left_hand: null\n  right_elbow: null\n")
    with pytest.raises(RetargetError) as caught:
        read_session(WORLD / "mocapbank_bvh_python.bvh", HERB, read_options(joint_map=str(mapping)))
    text = str(caught.value)
    assert "tracker joints not found: torso, right_shoulder, left_hand, right_elbow;" in text
    assert "joints in the clip: Hips, Chest, Chest2, LeftCollar" in text and "--joint-map -" in text


def test_a_robot_config_session_joint_map_is_read_like_the_option(tmp_path):
    import yaml

    from retarget_cli.config import bundled_config_dir

    base = yaml.safe_load((bundled_config_dir() / "herb.yaml").read_text())
    base["urdf"] = str((bundled_config_dir() / base["urdf"]).resolve())
    base["session"] = {**(base.get("session") or {}), "joint_map": "map.yaml"}
    (tmp_path / "map.yaml").write_text("joints:\n  torso: Chest2\n")
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(base))
    robot = load_robot_config(str(tmp_path / "robot.yaml"))
    assert dict(robot.session.joint_map) == {"torso": "Chest2"}
    session = read_session(WORLD / "mocapbank_bvh_python.bvh", robot)
    assert any("joint map applied" in w and "torso Chest2," in w for w in session.warnings)
    base["session"]["joint_map"] = {"torsoo": "Chest2"}
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(base))
    with pytest.raises(RetargetError, match=r"robot\.yaml: session\.joint_map: unknown tracker joint 'torsoo'; valid: head"):
        load_robot_config(str(tmp_path / "robot.yaml"))


@pytest.mark.parametrize("command", ["inspect", "train", "replay", "compare-kernels", "audit", "convert"])
def test_every_session_command_takes_the_joint_map(command, capsys):
    from retarget_cli.cli import main

    main([command, "--help"])  # returns normally (exit code 0)
    assert "--joint-map" in capsys.readouterr().out


def test_a_joint_map_changes_what_train_reads(tmp_path, monkeypatch, capsys):
    """Through the CLI: convert with a map that swaps which clip joint is the torso; the written session's
    torso track is that joint's, and `--joint-map -` outside inspect is one line."""
    from cli_run import run_cli

    from retarget_cli.logs.reader import read_session as read

    clip = WORLD / "mocapbank_bvh_python.bvh"
    mapping = tmp_path / "map.yaml"
    mapping.write_text("joints:\n  torso: Chest2\n")
    code, _, err = run_cli(monkeypatch, capsys, "convert", clip, "--out", tmp_path / "out.mcap", "--joint-map", mapping)
    assert code == 0, err
    plain = read(clip, HERB)
    mapped = read(tmp_path / "out.mcap")
    moved = np.linalg.norm(mapped.positions[:, J["torso"]] - mapped.positions[:, J["neck"]], axis=1)
    before = np.linalg.norm(plain.positions[:, J["torso"]] - plain.positions[:, J["neck"]], axis=1)
    tree, values = parse_text(clip.read_text())
    truth = independent_positions(values, tree)
    np.testing.assert_allclose(moved, np.linalg.norm(truth["Chest2"] - truth["Neck"], axis=1) * 0.01, atol=1e-6)
    assert np.abs(moved - before).min() > 0.01
    code, _, err = run_cli(monkeypatch, capsys, "train", clip, "--joint-map", "-")
    assert code == 2 and err.count("\n") == 1 and "--joint-map -: only `retarget inspect" in err
