"""A BVH motion-capture clip read as a session: a tiny CMU/Mixamo-style clip written here, its
positions computed by an independent forward kinematics (scipy rotations, a recursive tree walk)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs.formats import ReadOptions
from retarget_cli.logs.reader import read_log, read_session
from retarget_cli.robot import joint_limits
from retarget_cli.session import SKELETON_JOINTS
from retarget_cli.skeleton import arm_angles

HERB = load_robot_config("herb")
ROT = ["Zrotation", "Xrotation", "Yrotation"]
# name, parent, offset (cm, Y up, the actor facing +Z with its left at +X), channels
TREE = [
    ("Hips", None, (0, 95, 0), ["Xposition", "Yposition", "Zposition"] + ROT),
    ("LeftUpLeg", "Hips", (9, -4, 0), ROT), ("LeftLeg", "LeftUpLeg", (0, -42, 0), ROT), ("LeftFoot", "LeftLeg", (0, -41, 0), ROT),
    ("RightUpLeg", "Hips", (-9, -4, 0), ROT), ("RightLeg", "RightUpLeg", (0, -42, 0), ROT), ("RightFoot", "RightLeg", (0, -41, 0), ROT),
    ("Spine", "Hips", (0, 10, 0), ROT), ("Spine1", "Spine", (0, 18, 0), ROT), ("Neck", "Spine1", (0, 22, 0), ROT),
    ("Head", "Neck", (0, 10, 0), ROT),
    ("LeftShoulder", "Spine1", (4, 18, 0), ROT), ("LeftArm", "LeftShoulder", (14, 0, 0), ROT),
    ("LeftForeArm", "LeftArm", (28, 0, 0), ROT), ("LeftHand", "LeftForeArm", (26, 0, 0), ROT),
    ("RightShoulder", "Spine1", (-4, 18, 0), ROT), ("RightArm", "RightShoulder", (-14, 0, 0), ROT),
    ("RightForeArm", "RightArm", (-28, 0, 0), ROT), ("RightHand", "RightForeArm", (-26, 0, 0), ROT),
]
END_SITES = {"LeftFoot": (0, -5, 12), "RightFoot": (0, -5, 12), "Head": (0, 16, 0), "LeftHand": (8, 0, 0), "RightHand": (-8, 0, 0)}


def motion(frames: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Per joint ``(F, channels)``: the right arm reaching forward with a bent elbow; the actor turned
    40 degrees about the vertical and walking slowly; everything else wobbling a little."""
    rng = np.random.default_rng(seed)
    s = np.arange(frames) / 8.0
    values = {}
    for name, _, _, channels in TREE:
        values[name] = rng.normal(0.0, 3.0, (frames, len(channels)))
    values["Hips"][:, :3] = np.column_stack([5 * np.sin(s), 0.5 * np.cos(s), 2 * s])
    values["Hips"][:, 3:] = np.column_stack([np.zeros(frames), np.zeros(frames), 40 + 5 * np.sin(0.3 * s)])  # Z X Y
    # right upper arm swung down/forward about Z and Y, elbow bent 30..110 degrees about Y
    values["RightArm"] = np.column_stack([60 + 15 * np.sin(s), 10 * np.cos(s), -30 + 20 * np.sin(0.7 * s)])
    values["RightForeArm"] = np.column_stack([5 * np.sin(s), 20 * np.cos(s), -(70 + 40 * np.sin(1.3 * s))])
    return {name: np.round(v, 6) for name, v in values.items()}  # as the text holds them


def bvh_text(values: dict[str, np.ndarray], scale: float = 1.0, prefix: str = "", frame_time: float = 1 / 120,
             tree: list = TREE, end_sites: dict = END_SITES) -> str:
    children: dict[str | None, list] = {}
    for entry in tree:
        children.setdefault(entry[1], []).append(entry)
    lines = ["HIERARCHY"]

    def emit(entry, depth):
        name, parent, offset, channels = entry
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {prefix}{name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{scale * v:.6f}' for v in offset)}")
        lines.append(f"{pad}  CHANNELS {len(channels)} {' '.join(channels)}")
        for child in children.get(name, []):
            emit(child, depth + 1)
        if name in end_sites:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(f'{scale * v:.6f}' for v in end_sites[name])}", f"{pad}  }}"])
        lines.append(pad + "}")

    emit(children[None][0], 0)
    frames = len(next(iter(values.values())))
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time:.8f}"]
    order = [name for name, *_ in TREE_ORDER(tree)]
    rows = []
    for k in range(frames):
        row = []
        for name in order:
            v = values[name][k].copy()
            channels = dict((e[0], e[3]) for e in tree)[name]
            for c, channel in enumerate(channels):
                row.append(f"{v[c] * (scale if channel.endswith('position') else 1.0):.6f}")
        rows.append(" ".join(row))
    return "\n".join(lines + rows) + "\n"


def TREE_ORDER(tree: list = TREE):
    """Joints in the order the text lists them (depth first), which is the motion columns' order."""
    children: dict[str | None, list] = {}
    for entry in tree:
        children.setdefault(entry[1], []).append(entry)
    out = []

    def walk(entry):
        out.append(entry)
        for child in children.get(entry[0], []):
            walk(child)

    walk(children[None][0])
    return out


def independent_positions(values: dict[str, np.ndarray], tree: list = TREE) -> dict[str, np.ndarray]:
    """World positions per joint ``(F, 3)`` in file units, by scipy's intrinsic Euler rotations. A joint's
    translation is its OFFSET, or where it has position channels (README: they replace the offset) the
    vector of those channels' values, 0 on an axis it has no channel for."""
    world_rot: dict[str, Rotation] = {}
    world_pos: dict[str, np.ndarray] = {}
    for name, parent, offset, channels in TREE_ORDER(tree):
        v = values[name]
        rot_channels = [c for c in channels if c.endswith("rotation")]
        local = Rotation.from_euler("".join(c[0] for c in rot_channels), v[:, [channels.index(c) for c in rot_channels]], degrees=True)
        translation = np.tile(np.asarray(offset, float), (v.shape[0], 1))
        if any(c.endswith("position") for c in channels):
            translation = np.zeros_like(translation)
            for c, channel in enumerate(channels):
                if channel.endswith("position"):
                    translation[:, "XYZ".index(channel[0])] = v[:, c]
        if parent is None:
            world_rot[name], world_pos[name] = local, translation
        else:
            world_pos[name] = world_pos[parent] + world_rot[parent].apply(translation)
            world_rot[name] = world_rot[parent] * local
    return world_pos


def angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("fi,fi->f", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.arccos(np.clip(cos, -1, 1))


def test_bvh_elbow_bend_is_the_angle_between_the_clips_upper_arm_and_forearm(tmp_path):
    frames = 150
    values = motion(frames)
    path = tmp_path / "clip.bvh"
    path.write_text(bvh_text(values))
    contents = read_log(path, HERB)
    session = contents.session
    assert session.frame_count == frames
    # frame k at k * Frame Time, as written (8 decimals)
    np.testing.assert_array_equal(session.times_ns, np.rint(np.arange(frames) * 0.00833333 * 1e9).astype(np.int64))
    assert [t.messages for t in contents.topics] == [frames]

    truth = independent_positions(values)
    expected_bend = angle(truth["RightForeArm"] - truth["RightArm"], truth["RightHand"] - truth["RightForeArm"])
    assert expected_bend.min() > 0.4  # away from the straight-elbow singularity
    result = arm_angles(session, HERB, joint_limits(HERB))
    assert result.valid.all()
    assert not any("swapped" in note for note in result.notes)  # placed facing the sensor, labels as recorded
    assert np.abs(result.values[:, 3] - expected_bend).max() < 1e-3

    # one rigid placement per frame: the bones' lengths and mutual angles (Gram matrix) are the clip's own, in metres
    bones = [("RightArm", "RightForeArm", "right_shoulder", "right_elbow"), ("RightForeArm", "RightHand", "right_elbow", "right_hand"),
             ("Spine", "Neck", "torso", "neck"), ("RightArm", "LeftArm", "right_shoulder", "left_shoulder"),
             ("Spine", "LeftUpLeg", "torso", "left_hip")]
    j = {name: k for k, name in enumerate(SKELETON_JOINTS)}
    expected = np.stack([truth[b] - truth[a] for a, b, _, _ in bones], axis=1) * 0.01
    found = np.stack([session.positions[:, j[d]] - session.positions[:, j[c]] for _, _, c, d in bones], axis=1)
    np.testing.assert_allclose(np.einsum("fai,fbi->fab", found, found), np.einsum("fai,fbi->fab", expected, expected), atol=1e-9)
    upper = np.linalg.norm(session.positions[:, j["right_elbow"]] - session.positions[:, j["right_shoulder"]], axis=1)
    np.testing.assert_allclose(upper, 0.28, atol=1e-6)
    assert any("BVH unit: cm" in w for w in session.warnings)
    # the actor faces the sensor: its chest-forward direction points at the origin, torso median 2.2 m ahead
    torso = session.positions[:, j["torso"]]
    np.testing.assert_allclose(np.median(torso, axis=0), [2.2, 0.0, 0.15], atol=1e-9)


def test_bvh_units_are_inferred_or_given_and_change_nothing_else(tmp_path):
    values = motion(20, seed=1)
    in_cm = tmp_path / "cm.bvh"
    in_cm.write_text(bvh_text(values))
    in_m = tmp_path / "m.bvh"
    in_m.write_text(bvh_text(values, scale=0.01, prefix="mixamorig:"))  # Mixamo-style names, metres
    a, b = read_session(in_cm, HERB), read_session(in_m, HERB)
    assert any("BVH unit: m " in w for w in b.warnings)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-6)
    given = read_session(in_cm, HERB, ReadOptions(bvh_scale="0.02"))  # twice as tall: the same angles, longer bones
    assert not any("BVH unit" in w for w in given.warnings)
    j = SKELETON_JOINTS.index("right_shoulder"), SKELETON_JOINTS.index("right_elbow")
    np.testing.assert_allclose(np.linalg.norm(given.positions[:, j[1]] - given.positions[:, j[0]], axis=1), 0.56, atol=1e-6)
    with pytest.raises(RetargetError, match=r"--bvh-scale 'feet': give metres per BVH unit .* one of m, dm, cm, mm, in, ft, cmu"):
        read_session(in_cm, HERB, ReadOptions(bvh_scale="feet"))


def test_bvh_arm_joints_are_found_by_structure_whatever_their_names(tmp_path):
    """Forearms renamed to names no list holds: the same joints are found (the hierarchy decides)."""
    text = bvh_text(motion(3)).replace("RightForeArm", "RightElbowThing").replace("LeftForeArm", "LeftElbowThing")
    path = tmp_path / "odd.bvh"
    path.write_text(text)
    session = read_session(path, HERB)
    assert any("right_elbow RightElbowThing," in w for w in session.warnings)
    short = tmp_path / "short.bvh"
    short.write_text(bvh_text(motion(3))[:-40])
    with pytest.raises(RetargetError, match=r"short\.bvh: MOTION holds \d+ numbers, but 3 frames x \d+ channels need"):
        read_session(short, HERB)


@pytest.mark.parametrize("frame_time, why", [
    ("x", r"Frame Time 'x' must be a positive number of seconds"),  # was a ValueError traceback
    ("1e-300", r"Frame Time 1e-300 s: 3 frames would not have distinct times in nanoseconds"),  # inspect divided by 0
    ("1e300", r"Frame Time 1e300 s: 3 frames would not have distinct times in nanoseconds"),  # int64 overflow
])
def test_a_frame_time_that_cannot_time_the_frames_is_one_line_naming_it(tmp_path, monkeypatch, capsys, frame_time, why):
    """Found by the fuzz corpus: every frame at 0 ns (1e-300 s), times past int64 (1e300 s), not a number."""
    from cli_run import run_cli

    text = bvh_text(motion(3))
    written = text.replace(f"Frame Time: {1 / 120:.8f}", f"Frame Time: {frame_time}")
    assert written != text
    path = tmp_path / "clip.bvh"
    path.write_text(written)
    with pytest.raises(RetargetError, match=rf"clip\.bvh: {why}"):
        read_session(path, HERB)
    code, _, err = run_cli(monkeypatch, capsys, "inspect", path)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "Frame Time" in err


def test_non_finite_offsets_and_a_channel_count_that_is_no_number_name_their_line(tmp_path):
    """An OFFSET of inf or nan was read and failed later as 'cannot tell the BVH unit: ... nan units
    tall'; a CHANNELS count of '1e3' as Python's int() message. Each now names the line and the field."""
    lines = bvh_text(motion(3)).split("\n")
    offset = next(k for k, line in enumerate(lines) if line.strip().startswith("OFFSET"))
    channels = next(k for k, line in enumerate(lines) if line.strip().startswith("CHANNELS"))
    for bad, k, why in ((lines[offset].replace("OFFSET 0.000000", "OFFSET nan"), offset, "OFFSET needs three finite numbers"),
                        (lines[offset].replace("OFFSET 0.000000", "OFFSET 1e400"), offset, "OFFSET needs three finite numbers"),
                        (lines[channels].replace("CHANNELS 6", "CHANNELS 1e3"), channels,
                         "CHANNELS needs the number of channels first, got '1e3'")):
        assert bad != lines[k]
        path = tmp_path / "clip.bvh"
        path.write_text("\n".join(lines[:k] + [bad] + lines[k + 1:]))
        with pytest.raises(RetargetError, match=rf"clip\.bvh: line {k + 1}: {why}"):
            read_session(path, HERB)


def test_a_joint_with_channels_0_reads_as_the_same_joint_with_zero_rotations(tmp_path) -> None:
    """``CHANNELS 0`` (a joint with no motion of its own) is a valid count: the joint keeps its OFFSET and
    the identity rotation, so the clip reads as the same clip with that joint's rotations all 0 degrees."""
    values = motion(5)
    values["Neck"][:] = 0.0
    still = [(name, parent, offset, [] if name == "Neck" else channels) for name, parent, offset, channels in TREE]
    zero, none = tmp_path / "zero.bvh", tmp_path / "none.bvh"
    zero.write_text(bvh_text(values))
    none.write_text(bvh_text(values, tree=still))
    assert "CHANNELS 0" in none.read_text() and "CHANNELS 0" not in zero.read_text()
    a, b = read_session(zero, HERB), read_session(none, HERB)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.times_ns, b.times_ns)


@pytest.mark.parametrize("line, inserted, why", [
    ("MOTION", "ROOT Other", "a second ROOT (only one skeleton per clip is read)"),
    (1, "JOINT Early", "JOINT outside a joint"),
    (1, "End Site", "End outside a joint"),
    (1, "{", "'{' without a joint"),
    ("MOTION", "}", "unbalanced '}'"),
    (1, "Frames: 3", "unexpected 'Frames:'"),
])
def test_a_hierarchy_out_of_order_is_one_line_naming_its_line_and_keyword(tmp_path, line, inserted, why):
    """The whole message, with the keyword as the file spells it ('End', not the joint's name)."""
    lines = bvh_text(motion(3)).split("\n")
    at = lines.index("MOTION") if line == "MOTION" else line  # before MOTION, or right after HIERARCHY
    path = tmp_path / "clip.bvh"
    path.write_text("\n".join(lines[:at] + [inserted] + lines[at:]))
    with pytest.raises(RetargetError) as info:
        read_session(path, HERB)
    assert str(info.value) == f"{path}: line {at + 1}: {why}"


def test_blank_lines_anywhere_in_the_hierarchy_change_nothing(tmp_path):
    text = bvh_text(motion(5))
    head, motion_part = text.split("MOTION")
    spaced = "\n\n".join(head.split("\n")).replace("OFFSET", "\t \nOFFSET") + "MOTION" + motion_part
    plain, blank = tmp_path / "plain.bvh", tmp_path / "blank.bvh"
    plain.write_text(text)
    blank.write_text(spaced)
    assert "\n\n" in spaced and "\t \n" in spaced
    a, b = read_session(plain, HERB), read_session(blank, HERB)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.times_ns, b.times_ns)


@pytest.mark.parametrize("where", ["position channel", "offset", "rotation channel"])
def test_a_coordinate_too_large_to_place_the_skeleton_is_one_line_naming_it(tmp_path, monkeypatch, capsys, where):
    """Found by the fuzz corpus: a position of 1e308 was read, its squares overflowed (a numpy warning)
    and inspect exited 0 with infinite lengths. A coordinate beyond 1e9 file units (1,000 km in mm)
    now names its frame and channel, or its line; a rotation of 1e308 degrees is only an angle."""
    import warnings

    from cli_run import run_cli

    values = motion(3)
    lines = bvh_text(values).split("\n")
    if where == "position channel":  # frame 2 of the root's Yposition (its second channel)
        values["Hips"][2, 1] = 1e308
        text, why = bvh_text(values), r"MOTION frame 2: Hips Yposition is 1e\+308, beyond \+-1e\+09 \(file units\)"
    elif where == "offset":
        k = next(k for k, line in enumerate(lines) if line.strip().startswith("OFFSET"))
        lines[k] = lines[k].replace("OFFSET 0.000000", "OFFSET -2e9")
        text, why = "\n".join(lines), rf"line {k + 1}: OFFSET needs three finite numbers within \+-1e\+09, got '-2e9 "
    else:
        values["RightArm"][1, 0] = 1e308
        text, why = bvh_text(values), None
    path = tmp_path / "clip.bvh"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow on the way
        code, _, err = run_cli(monkeypatch, capsys, "inspect", path)
    if why is None:
        assert code == 0, err
        return
    with pytest.raises(RetargetError, match=rf"clip\.bvh: {why}"):
        read_session(path, HERB)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1, err


@pytest.mark.parametrize("root, fore_arm", [
    (["Xposition", "Yposition", "Zposition"], []),  # CMU / LAFAN1: the root's three
    (["Xposition", "Zposition"], []),  # a ground-plane trajectory: no height channel, height 0 (not the OFFSET's 95)
    (["Zposition", "Xposition", "Yposition"], ["Yposition", "Xposition"]),  # any order; a non-root joint too
])
def test_bvh_position_channels_replace_the_offset_in_world_positions(tmp_path, root, fore_arm):
    """``forward_kinematics`` (file units, before any placement) of a clip whose root OFFSET is (0, 95, 0):
    a joint with position channels is at those channels' values, whatever its OFFSET, matching scipy."""
    from retarget_cli.logs.bvh import forward_kinematics, parse

    tree = [(n, p, o, root + ROT if p is None else (fore_arm + ROT if n == "RightForeArm" else c)) for n, p, o, c in TREE]
    rng = np.random.default_rng(7)
    values = {n: np.round(np.column_stack([rng.normal(0, 20 if ch.endswith("position") else 30, 4) for ch in c]), 6)
              for n, _, _, c in tree}
    path = tmp_path / "clip.bvh"
    path.write_text(bvh_text(values, tree=tree))
    clip = parse(path.read_text(), path)
    found = forward_kinematics(clip)
    truth = independent_positions(values, tree)
    assert set(truth) <= set(clip.names)
    for name, expected in truth.items():
        np.testing.assert_allclose(found[:, clip.names.index(name)], expected, atol=1e-9, err_msg=name)
    # the rest pose is the offsets alone: the root at its OFFSET
    np.testing.assert_array_equal(forward_kinematics(clip, rest=True)[0, 0], [0.0, 95.0, 0.0])


def small_tree(neck=(0, 0.375, 0), head=(0, 0.125, 0), head_name="Head", leg=0.45) -> list:
    """A minimal readable actor in metres (Y up, facing +Z, left at +X): hips at the origin, a spine
    joint (the torso) 0.125 m up, neck, head, arms at the neck, legs of two bones of ``leg`` metres."""
    return [
        ("Hips", None, (0, 0, 0), ["Xposition", "Yposition", "Zposition"] + ROT),
        ("Spine", "Hips", (0, 0.125, 0), ROT), ("Neck", "Spine", neck, ROT), (head_name, "Neck", head, ROT),
        ("LeftArm", "Neck", (0.125, 0, 0), ROT), ("LeftForeArm", "LeftArm", (0.25, 0, 0), ROT),
        ("LeftHand", "LeftForeArm", (0.25, 0, 0), ROT), ("RightArm", "Neck", (-0.125, 0, 0), ROT),
        ("RightForeArm", "RightArm", (-0.25, 0, 0), ROT), ("RightHand", "RightForeArm", (-0.25, 0, 0), ROT),
        ("LeftUpLeg", "Hips", (0.1, 0, 0), ROT), ("LeftLeg", "LeftUpLeg", (0, -leg, 0), ROT), ("LeftFoot", "LeftLeg", (0, -leg, 0), ROT),
        ("RightUpLeg", "Hips", (-0.1, 0, 0), ROT), ("RightLeg", "RightUpLeg", (0, -leg, 0), ROT), ("RightFoot", "RightLeg", (0, -leg, 0), ROT),
    ]


def small_clip(path, tree: list, scale: float = 1.0, end_sites: dict | None = None) -> None:
    """Two frames in the rest pose (every channel 0), written ``scale`` file units per metre."""
    values = {n: np.zeros((2, len(c))) for n, _, _, c in tree}
    path.write_text(bvh_text(values, scale=scale, tree=tree, end_sites=end_sites or {}))


#: Metres per unit of each unit the reader knows (logs/bvh.py UNITS, written out here).
UNIT_METRES = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048, "cmu": 0.0254 / 0.45}


@pytest.mark.parametrize("unit", sorted(UNIT_METRES))
def test_bvh_units_come_from_the_stature_on_the_joints_not_end_sites_or_raised_arms(tmp_path, unit):
    """The same 1.7 m actor written in each unit reads in that unit: its height is the tree path from
    the feet to the head (0.45 + 0.45 + 0.125 + 0.375 + 0.125 + the 0.1 hip offset = 1.625 m) over the
    0.86 of a standing height it spans (1.89 m); a 2 m head-top End Site and arms raised over the head
    in the rest pose change nothing."""
    tree = small_tree()
    raised = [(n, p, (o[0], 0.25, 0) if n.endswith(("ForeArm", "Hand")) else o, c) for n, p, o, c in tree]
    path = tmp_path / "actor.bvh"
    small_clip(path, raised, 1.0 / UNIT_METRES[unit], end_sites={"Head": (0, 2.0, 0)})
    session = read_session(path, HERB)
    height = 1.625 / 0.86 / UNIT_METRES[unit]
    note = next(w for w in session.warnings if w.startswith("BVH unit"))
    assert note.startswith(f"BVH unit: {unit} ({UNIT_METRES[unit]:g} m per unit), chosen from the actor's height of "
                           f"{height:.4g} units (feet to head) = 1.89 m"), note
    assert session.metadata["bvh_scale_m"] == repr(UNIT_METRES[unit])


def test_bvh_units_with_no_human_height_in_any_unit_are_one_line_naming_bvh_scale(tmp_path):
    """Legs of 0.8415 units: a path of 2.408 units from the feet to the head, 2.8 units tall: 2.8 m in
    m, 0.85 m in ft, 0.28 m in dm: no unit gives 1.0..2.4 m (the gap between ft and m)."""
    path = tmp_path / "odd.bvh"
    small_clip(path, small_tree(leg=0.8415))
    with pytest.raises(RetargetError) as caught:
        read_session(path, HERB)
    text = str(caught.value)
    assert text.startswith(f"{path}: cannot tell the BVH unit: the actor is 2.8 units tall (feet to head), which no unit makes "
                           "a person of 1.0-2.4 m (2.8 m in m, 0.28 m in dm"), text
    assert text.endswith("pass --bvh-scale (metres per unit, or one of m, dm, cm, mm, in, ft, cmu)")


def test_bvh_without_head_or_neck_reads_with_the_shoulders_midpoint(tmp_path):
    """No joint above the arms (the clip that said 'no Head or Neck joint to find the clip's up axis'):
    the neck is the joint the arms hang from, the head absent; every frame's angles defined."""
    tree = [(n, "Spine" if p == "Neck" else p, o, c) for n, p, o, c in small_tree() if n not in ("Neck", "Head")]
    path = tmp_path / "headless.bvh"
    small_clip(path, tree)
    session = read_session(path, HERB)
    j = {name: k for k, name in enumerate(SKELETON_JOINTS)}
    assert np.isnan(session.positions[:, j["head"]]).all()
    assert arm_angles(session, HERB, joint_limits(HERB)).valid.all()


@pytest.mark.parametrize("head_name", ["Head", "Skull"])
def test_bvh_up_axis_is_the_body_frames_torso_to_neck(tmp_path, head_name):
    """The neck leans 0.125 m forward of the spine joint (the torso): the torso-to-neck line becomes the
    sensor's z, whatever the head is named (structure decides), the head straight above the hips
    then behind that line (+x: away from the sensor the actor faces)."""
    path = tmp_path / "lean.bvh"
    small_clip(path, small_tree(neck=(0, 0.375, 0.125), head=(0, 0.125, -0.125), head_name=head_name))
    session = read_session(path, HERB)
    j = {name: k for k, name in enumerate(SKELETON_JOINTS)}
    rise = session.positions[:, j["neck"]] - session.positions[:, j["torso"]]
    np.testing.assert_allclose(rise, [[0, 0, np.hypot(0.375, 0.125)]] * 2, atol=1e-12)
    head = session.positions[:, j["head"]] - session.positions[:, j["torso"]]
    assert (head[:, 0] > 0.05).all()


@pytest.mark.parametrize("units_tall, chosen, other", [(23.0, "cmu", "dm"), (40.0, "cmu", "in"), (19.0, "dm", "cmu")])
def test_bvh_units_when_two_give_a_human_height_the_nearest_1_7_m_wins(tmp_path, units_tall, chosen, other):
    """23 units is 2.30 m in dm and 1.30 m in cmu (|log(2.30/1.7)| = 0.30 > |log(1.30/1.7)| = 0.27: cmu);
    40 units 1.02 m in in and 2.26 m in cmu (cmu); 19 units 1.90 m in dm and 1.07 m in cmu (dm)."""
    path = tmp_path / "actor.bvh"
    small_clip(path, small_tree(), units_tall / (1.625 / 0.86))
    session = read_session(path, HERB)
    metres = {u: units_tall * UNIT_METRES[u] for u in (chosen, other)}
    assert all(1.0 <= m <= 2.4 for m in metres.values())  # both plausible
    assert session.metadata["bvh_scale_m"] == repr(UNIT_METRES[chosen])
