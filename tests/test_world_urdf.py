"""Robot descriptions as their makers ship them (issues 19 and 25): tests/data/world/urdf/.

Franka's Panda (franka_ros) and a UR5e (universal_robot) replayed with their DAE visuals, Franka's
xacro expanded, Kinova's Gen3 and Rethink's Sawyer with fixed joints whose axis is ``0 0 0``. The
copies, their sources and licences are listed in tests/data/world/urdf/README.md.

Expected values come from the files themselves, read here without trimesh or robot.py: the COLLADA
XML gives each part's vertex positions, triangle count and the diffuse colour of the material its
triangles bind; the URDF's XML gives the visual origins, the joint chain (composed with scipy's
Rotation) and the limits.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from rrd_readback import read_back
from retarget_cli import viz
from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs.writer import write_session
from retarget_cli.robot import check_urdf, load_robot
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import operator_skeleton

WORLD = Path(__file__).resolve().parent / "data" / "world" / "urdf"
CONFIGS = WORLD / "configs"
FRAMES = 30

#: robot -> (config, --package-path root holding the package folder)
DRAWN = {"panda": (CONFIGS / "panda.yaml", WORLD / "franka_ros"),
         "ur5e": (CONFIGS / "ur5e.yaml", WORLD / "universal_robot")}


# ----------------------------------------------------------------------------- independent readers


def _collada_parts(path: Path) -> list[tuple[np.ndarray, int, tuple[int, int, int, int]]]:
    """``(positions (V, 3) metres, triangle count, RGBA 0..255 of the bound material's diffuse)``
    for each ``<instance_geometry>`` of the scene: COLLADA XML read with ElementTree only."""
    root = ET.parse(path).getroot()
    c = root.tag.split("}")[0] + "}"
    unit = root.find(f"{c}asset/{c}unit")
    metres = 1.0 if unit is None else float(unit.get("meter"))
    diffuse = {e.get("id"): [float(v) for v in e.find(f".//{c}diffuse/{c}color").text.split()]
               for e in root.iter(f"{c}effect")}
    effect_of = {m.get("id"): m.find(f"{c}instance_effect").get("url").lstrip("#") for m in root.iter(f"{c}material")}
    geometries = {g.get("id"): g for g in root.iter(f"{c}geometry")}
    parts = []
    for node in root.iter(f"{c}node"):
        matrix = node.find(f"{c}matrix")
        if matrix is not None:  # the copies place every part in the file's frame
            assert np.allclose(np.array(matrix.text.split(), dtype=float), np.eye(4).ravel())
        for instance in node.findall(f"{c}instance_geometry"):
            mesh = geometries[instance.get("url").lstrip("#")].find(f"{c}mesh")
            source = mesh.find(f"{c}vertices/{c}input[@semantic='POSITION']").get("source").lstrip("#")
            floats = next(s for s in mesh.findall(f"{c}source") if s.get("id") == source).find(f"{c}float_array")
            positions = np.array(floats.text.split(), dtype=float).reshape(-1, 3) * metres
            bound = {b.get("symbol"): b.get("target").lstrip("#") for b in instance.iter(f"{c}instance_material")}
            (triangles,) = mesh.findall(f"{c}triangles")  # one triangle set per part in these files
            rgba = diffuse[effect_of[bound[triangles.get("material")]]]
            parts.append((positions, int(triangles.get("count")), tuple(int(round(255 * v)) for v in rgba)))
    return parts


def _origin(element) -> np.ndarray:
    T = np.eye(4)
    if element is not None:
        T[:3, :3] = Rotation.from_euler("xyz", [float(v) for v in element.get("rpy", "0 0 0").split()]).as_matrix()
        T[:3, 3] = [float(v) for v in element.get("xyz", "0 0 0").split()]
    return T


def _urdf_mesh_visuals(urdf: Path, package_root: Path) -> dict[str, tuple[Path, np.ndarray]]:
    """link -> (the DAE its visual names, found under ``package_root``; link-from-mesh origin)."""
    out = {}
    for link in ET.parse(urdf).getroot().findall("link"):
        mesh = link.find("visual/geometry/mesh")
        if mesh is not None:
            assert mesh.get("scale") in (None, "1 1 1")
            out[link.get("name")] = (package_root / mesh.get("filename").removeprefix("package://"),
                                     _origin(link.find("visual/origin")))
    return out


def _values(chunks: list, width: int) -> np.ndarray:
    out = []
    for column in chunks:
        while hasattr(column, "flatten"):
            column = column.flatten()
        out.append(column.to_numpy(zero_copy_only=False))
    return np.concatenate(out).reshape(-1, width)


def _rgba(packed: np.ndarray) -> list[tuple[int, int, int, int]]:
    """rerun's packed 0xRRGGBBAA colours as RGBA tuples."""
    return [tuple((int(p) >> s) & 0xFF for s in (24, 16, 8, 0)) for p in np.asarray(packed).ravel()]


def _session(folder: Path, config_path: Path) -> Path:
    """A short session of the operator's right arm moving, written as the project's MCAP."""
    config = load_robot_config(config_path)
    t = np.arange(FRAMES) / 30.0
    X = np.stack([np.pi + 0.4 * np.sin(t), 0.8 + 0.3 * np.sin(0.7 * t), 0.3 * np.sin(0.5 * t),
                  1.0 + 0.4 * np.sin(0.9 * t)], axis=1)
    positions = operator_skeleton(X, config.operator_arm, config.base_rotation)
    times = 1_000_000_000 + np.round(t * 1e9).astype(np.int64)
    session = Session(source="test", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                      examples=Examples.empty())
    write_session(folder / "s.mcap", session)
    return folder / "s.mcap"


# ----------------------------------------------------------------------------- replay draws makers' meshes


@pytest.mark.parametrize("robot", sorted(DRAWN))
def test_replay_draws_the_makers_meshes_in_the_colours_of_their_materials(robot, tmp_path, monkeypatch, capsys):
    """Each link's Mesh3D holds the DAE's parts placed by the URDF's visual origin, every vertex in
    the diffuse colour of the material its part binds (the UR5e's URDF paints every link LightGrey:
    the files' own materials win, as in RViz), with the DAE's vertex and triangle counts."""
    config, root = DRAWN[robot]
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    out = tmp_path / "run.rrd"
    code, _, err = run_cli(monkeypatch, capsys, "replay", _session(tmp_path, config), "--config", config,
                           "--prior-only", "--out", out, "--package-path", root)
    assert code == 0, err
    assert "mesh" not in err and "Traceback" not in err
    data = read_back(out)
    visuals = _urdf_mesh_visuals(load_robot_config(config).urdf, root)
    assert len(visuals) >= 7
    seen_colours: set = set()
    for link, (dae, origin) in visuals.items():
        entity = data[f"/world/robot/prior/{viz.path_part(link)}"]
        recorded = _values(entity["Mesh3D:vertex_positions"], 3).astype(float)
        parts = _collada_parts(dae)
        assert len(recorded) == sum(len(p) for p, _, _ in parts)
        assert len(_values(entity["Mesh3D:triangle_indices"], 3)) == sum(n for _, n, _ in parts)
        if "Mesh3D:vertex_colors" in entity:
            colours = _rgba(_values(entity["Mesh3D:vertex_colors"], 1))
        else:
            colours = _rgba(_values(entity["Mesh3D:albedo_factor"], 1)[:1]) * len(recorded)
        expected = Counter()
        for positions, _, rgba in parts:
            expected[rgba] += len(positions)
        assert Counter(colours) == expected, link
        for rgba in expected:  # the vertices of each colour are the positions of the parts of that colour
            mine = recorded[[c == rgba for c in colours]]
            theirs = np.concatenate([p for p, _, c in parts if c == rgba]) @ origin[:3, :3].T + origin[:3, 3]
            assert cKDTree(theirs).query(mine)[0].max() < 2e-6 and cKDTree(mine).query(theirs)[0].max() < 2e-6
        seen_colours |= set(expected)
    assert len(seen_colours) >= 3  # the arms are not one colour: white and dark grey, blue ring and black


# ----------------------------------------------------------------------------- xacro


def _limits_from_xml(urdf_text: str, joints: tuple[str, ...]) -> np.ndarray:
    root = ET.fromstring(urdf_text)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    return np.array([[float(by_name[j].find("limit").get(k)) for k in ("lower", "upper")] for j in joints])


def test_the_makers_xacro_expands_to_the_robot_of_its_expanded_copy():
    """panda_xacro.yaml names franka_ros's own panda.urdf.xacro ($(find franka_description) is the
    folder above it): its limits and its FK equal those of the URDF that xacro wrote (the copy)."""
    from_xacro = load_robot_config(CONFIGS / "panda_xacro.yaml")
    from_copy = load_robot_config(CONFIGS / "panda.yaml")
    assert from_xacro.urdf.suffix == ".xacro" and from_xacro.xacro_args == (("hand", "false"),)
    expected = _limits_from_xml(from_copy.urdf.read_text(), from_copy.arm_joints)
    np.testing.assert_array_equal(check_urdf(from_xacro).limits, expected)
    q = np.random.default_rng(19).uniform(-1.0, 1.0, (5, 7))
    np.testing.assert_allclose(load_robot(from_xacro).forward_kinematics(q), load_robot(from_copy).forward_kinematics(q),
                               atol=1e-12)


def test_xacro_arg_on_the_command_line_reaches_the_expansion(tmp_path, monkeypatch, capsys):
    """hand:=true adds Franka's hand: a config ending at panda_hand is refused without it (the link
    is not in the expansion) and reads with it; a bad NAME:=VALUE is a one-line error."""
    config = tmp_path / "panda_hand.yaml"
    config.write_text((CONFIGS / "panda_xacro.yaml").read_text()
                      .replace("urdf: ../", f"urdf: {CONFIGS}/../").replace("end_effector_link: panda_link8",
                                                                            "end_effector_link: panda_hand"))
    session = _session(tmp_path, CONFIGS / "panda.yaml")
    code, _, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", config)
    assert code == 2 and "end_effector_link 'panda_hand' not in" in err and len(err.strip().splitlines()) == 1
    code, out, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", config, "--xacro-arg", "hand:=true")
    assert code == 0, err
    code, _, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", config, "--xacro-arg", "hand=true")
    assert code == 2 and err.startswith("error: --xacro-arg 'hand=true': give NAME:=VALUE") and err.count("\n") == 1
    # the option is per command: the next command without it expands with the config's own arguments
    code, _, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", config)
    assert code == 2 and "'panda_hand' not in" in err


def test_a_xacro_that_cannot_be_expanded_is_one_line_saying_how_to_expand_it(tmp_path, monkeypatch, capsys):
    """Sawyer's electric_gripper:=true includes sawyer_electric_gripper.urdf.xacro, which is not
    copied here; without the xacro package the line says to install it. Both name the file and
    `xacro ... >`."""
    config = CONFIGS / "sawyer.yaml"
    session = _session(tmp_path, CONFIGS / "panda.yaml")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    code, _, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", config,
                           "--xacro-arg", "electric_gripper:=true")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "sawyer.urdf.xacro: xacro could not expand it" in err
    assert err.count("sawyer_electric_gripper.urdf.xacro") == 1  # the missing include, said once
    assert "`xacro " in err and "electric_gripper:=true > robot.urdf`" in err
    monkeypatch.setitem(sys.modules, "xacro", None)  # as if not installed: importing it fails
    from retarget_cli import robot

    monkeypatch.setattr(robot, "_EXPANDED", {})
    with pytest.raises(RetargetError, match=r"is a xacro file and the xacro package is not installed \(pip install xacro\)"):
        check_urdf(load_robot_config(config))


def test_a_urdf_or_xacro_passed_as_a_config_is_named_as_such(monkeypatch, capsys, tmp_path):
    from retarget_cli.config import robot_description_kind

    urdf = WORLD / "universal_robot" / "ur_description" / "urdf" / "ur5e.urdf"
    xacro = WORLD / "universal_robot" / "ur_description" / "urdf" / "ur5e.xacro"
    assert (robot_description_kind(urdf), robot_description_kind(xacro), robot_description_kind(CONFIGS / "ur5e.yaml")) == (
        "urdf", "xacro", None)
    session = _session(tmp_path, CONFIGS / "panda.yaml")
    code, _, err = run_cli(monkeypatch, capsys, "inspect", session, "--config", xacro)
    assert code == 2 and "is a xacro robot description, not a robot config" in err and err.count("\n") == 1


def test_a_xacro_with_macros_only_defines_no_links_and_says_so(tmp_path):
    """A xacro that only defines macros (franka_arm.xacro, meant to be included) expands to a robot
    with no links: said as such, not as 'valid links:' followed by nothing."""
    config = tmp_path / "macros.yaml"
    config.write_text((CONFIGS / "panda_xacro.yaml").read_text().replace(
        "urdf: ../franka_ros/franka_description/robots/panda/panda.urdf.xacro",
        f"urdf: {WORLD}/franka_ros/franka_description/robots/common/franka_arm.xacro"))
    with pytest.raises(RetargetError, match=r"franka_arm.xacro: the URDF defines no <link>"):
        check_urdf(load_robot_config(config))


# ----------------------------------------------------------------------------- fixed joints with zero axes


def _chain_pose(urdf_text: str, base: str, tip: str, q: dict[str, float]) -> np.ndarray:
    """tip-in-base by composing the URDF's joint origins and rotations with scipy (revolute and
    continuous joints about their unit axis; fixed joints: origin only, whatever their axis says)."""
    joints = {j.find("child").get("link"): j for j in ET.fromstring(urdf_text).findall("joint")}
    chain, link = [], tip
    while link != base:
        chain.append(joints[link])
        link = joints[link].find("parent").get("link")
    T = np.eye(4)
    for joint in reversed(chain):
        T = T @ _origin(joint.find("origin"))
        if joint.get("type") != "fixed":
            axis = np.array(joint.find("axis").get("xyz").split(), dtype=float)
            turn = np.eye(4)
            turn[:3, :3] = Rotation.from_rotvec(q.get(joint.get("name"), 0.0) * axis / np.linalg.norm(axis)).as_matrix()
            T = T @ turn
    return T


@pytest.mark.parametrize("name, tip_joint", [("gen3", "end_effector"), ("sawyer", "right_hand_camera")])
def test_makers_fixed_joints_with_zero_axes_load_and_place_their_links(name, tip_joint):
    """Kinova's Gen3 URDF and Sawyer's xacro end at fixed joints with <axis xyz="0 0 0">: they load, and
    the end effector's pose at random joint values equals the hand-composed chain."""
    config = load_robot_config(CONFIGS / f"{name}.yaml")
    from retarget_cli.robot import urdf_text

    text = urdf_text(config).decode()
    tip = next(j for j in ET.fromstring(text).findall("joint") if j.get("name") == tip_joint)
    assert tip.get("type") == "fixed" and tip.find("axis").get("xyz") == "0 0 0"
    robot = load_robot(config)
    q = np.random.default_rng(25).uniform(-1.0, 1.0, (4, len(config.arm_joints)))
    poses = robot.forward_kinematics(q)[:, robot.end_effector_index]
    for row, pose in zip(q, poses):
        expected = _chain_pose(text, config.base_link, config.end_effector_link, dict(zip(config.arm_joints, row)))
        np.testing.assert_allclose(pose, expected, atol=1e-9)


def test_fr3_replays_its_pbr_material_colour_and_stand_ins_for_the_meshes_not_here(tmp_path, monkeypatch, capsys):
    """FR3's DAE visuals carry a PBR material and no vertex colours (it crashed replay like the Panda's):
    link1, the one copied, is drawn in its material's diffuse colour; the others, not found, are one
    warning and stand-ins."""
    config = CONFIGS / "fr3.yaml"
    root = WORLD / "franka_description"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    out = tmp_path / "run.rrd"
    code, _, err = run_cli(monkeypatch, capsys, "replay", _session(tmp_path, config), "--config", config,
                           "--prior-only", "--out", out, "--package-path", root)
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:") and "mesh" in line]
    assert len(warnings) == 1 and "7 mesh file(s) not found" in warnings[0], err
    data = read_back(out)
    dae, origin = _urdf_mesh_visuals(load_robot_config(config).urdf, root)["fr3_link1"]
    ((positions, triangles, rgba),) = _collada_parts(dae)
    entity = data["/world/robot/prior/fr3_link1"]
    assert _rgba(_values(entity["Mesh3D:albedo_factor"], 1)) == [rgba]
    assert len(_values(entity["Mesh3D:vertex_positions"], 3)) == len(positions)
    assert len(_values(entity["Mesh3D:triangle_indices"], 3)) == triangles
    assert "Cylinders3D:lengths" in data["/world/robot/prior/fr3_link2"] or "Boxes3D:half_sizes" in data["/world/robot/prior/fr3_link2"]


def test_xacro_args_in_a_config_whose_urdf_is_no_xacro_are_refused(tmp_path):
    config = tmp_path / "panda_args.yaml"
    config.write_text((CONFIGS / "panda.yaml").read_text().replace("urdf: ../", f"urdf: {CONFIGS}/../")
                      + "xacro_args: {hand: true}\n")
    with pytest.raises(RetargetError, match=r"'xacro_args' given, but 'urdf' .*panda.urdf is not a xacro file"):
        load_robot_config(config)


def test_find_in_a_xacro_away_from_its_package_uses_ros_package_path(tmp_path, monkeypatch):
    """The Panda's xacro copied away from franka_description/: $(find franka_description) is found
    only through ROS_PACKAGE_PATH, and is a one-line error naming the package without it."""
    lone = tmp_path / "robot.urdf.xacro"
    lone.write_bytes((WORLD / "franka_ros" / "franka_description" / "robots" / "panda" / "panda.urdf.xacro").read_bytes())
    config = tmp_path / "panda.yaml"
    config.write_text((CONFIGS / "panda_xacro.yaml").read_text().replace(
        "urdf: ../franka_ros/franka_description/robots/panda/panda.urdf.xacro", f"urdf: {lone}"))
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.raises(RetargetError, match=r"\$\(find franka_description\): no folder named franka_description"):
        check_urdf(load_robot_config(config))
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(WORLD / "franka_ros"))
    expected = _limits_from_xml((WORLD / "franka_ros/franka_description/robots/panda/panda.urdf").read_text(),
                                load_robot_config(config).arm_joints)
    np.testing.assert_array_equal(check_urdf(load_robot_config(config)).limits, expected)
