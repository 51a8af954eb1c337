"""Mesh visuals (issue 10): a maker-style URDF whose only visuals are STL, OBJ and DAE meshes.

The test robot lives in tests/data/mesh_robot/ (a ROS-style package: urdf/, meshes/, written by
its make_meshes.py). Expected values are computed here independently of robot.py and trimesh:
the mesh files are parsed by hand (binary STL records, OBJ ``v`` lines, COLLADA ``float_array``
scaled by its ``<unit meter>``), placed by the URDF's origin and scale, and the link poses are a
hand-written product of the URDF's joint transforms, so a wrong scale, origin, unit, axis or
link transform in the recording fails.
"""

from __future__ import annotations

import shutil
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from rrd_readback import read_back
from retarget_cli import viz
from retarget_cli.config import load_robot_config
from retarget_cli.logs.writer import write_session
from retarget_cli.robot import load_robot, load_visuals, resolve_mesh
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import operator_skeleton

PACKAGE = Path(__file__).resolve().parent / "data" / "mesh_robot"
CONFIG = PACKAGE / "mesh_robot.yaml"
URDF = PACKAGE / "urdf" / "mesh_robot.urdf"
FRAMES = 45


# ----------------------------------------------------------------------------- independent readers


def _stl_vertices(path: Path) -> np.ndarray:
    data = path.read_bytes()
    (count,) = struct.unpack_from("<I", data, 80)
    records = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=count, offset=84)
    return records["v"].reshape(-1, 3).astype(float)


def _obj_vertices(path: Path) -> np.ndarray:
    return np.array([[float(x) for x in line.split()[1:4]] for line in path.read_text().splitlines() if line.startswith("v ")])


def _dae_vertices(path: Path) -> np.ndarray:
    root = ET.parse(path).getroot()
    ns = {"c": root.tag.split("}")[0].strip("{")}
    unit = float(root.find("c:asset/c:unit", ns).get("meter"))
    arrays = [a for a in root.iter(f"{{{ns['c']}}}float_array") if "verts" in a.get("id")]
    return np.array(arrays[0].text.split(), dtype=float).reshape(-1, 3) * unit


READERS = {".stl": _stl_vertices, ".obj": _obj_vertices, ".dae": _dae_vertices}


def _origin(element) -> np.ndarray:
    T = np.eye(4)
    if element is not None:
        T[:3, :3] = Rotation.from_euler("xyz", [float(v) for v in element.get("rpy", "0 0 0").split()]).as_matrix()
        T[:3, 3] = [float(v) for v in element.get("xyz", "0 0 0").split()]
    return T


def _expected_link_vertices() -> dict[str, np.ndarray]:
    """Each link's mesh vertices in its link frame: origin @ diag(scale) @ file vertices."""
    out = {}
    for link in ET.parse(URDF).getroot().findall("link"):
        visual = link.find("visual")
        mesh = visual.find("geometry/mesh")
        path = PACKAGE / mesh.get("filename").removeprefix("package://mesh_robot/")
        scale = np.array([float(v) for v in mesh.get("scale", "1 1 1").split()])
        T = _origin(visual.find("origin"))
        out[link.get("name")] = (READERS[path.suffix](path) * scale) @ T[:3, :3].T + T[:3, 3]
    return out


def _expected_link_poses(q: np.ndarray) -> dict[str, np.ndarray]:
    """Link poses in the base frame at joint values ``q`` (4,): T_child = T_parent @ origin @ Rz(q)."""
    poses = {"base": np.eye(4)}
    for k, joint in enumerate(ET.parse(URDF).getroot().findall("joint")):
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_rotvec([0, 0, q[k]]).as_matrix()
        poses[joint.find("child").get("link")] = poses[joint.find("parent").get("link")] @ _origin(joint.find("origin")) @ turn
    return poses


def _same_point_sets(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    """Every point of ``a`` has one of ``b`` within ``atol`` and vice versa (files repeat vertices)."""
    assert cKDTree(b).query(a)[0].max() < atol
    assert cKDTree(a).query(b)[0].max() < atol


# ----------------------------------------------------------------------------- loading


def test_meshes_are_read_and_placed_in_their_link_frames_as_the_urdf_says():
    loaded = load_visuals(load_robot(load_robot_config(CONFIG)))
    assert loaded.warnings == () and loaded.stand_ins == ()
    expected = _expected_link_vertices()
    assert sorted(v.link for v in loaded.visuals) == sorted(expected)
    for visual in loaded.visuals:
        _same_point_sets(visual.mesh_data.vertices.astype(float), expected[visual.link], atol=1e-6)
    # the DAE is in millimetres: 80 mm radius -> 0.08 m; scale 0.75 on the second link -> 0.06 m
    radii = {v.link: np.linalg.norm(v.mesh_data.vertices, axis=1).max() for v in loaded.visuals}
    assert radii["shoulder"] == pytest.approx(0.08, abs=1e-6) and radii["shoulder_pitch"] == pytest.approx(0.06, abs=1e-6)


@pytest.mark.parametrize("scale", [(1.0, 2.0, 0.5), (-1.0, 2.0, 0.5)], ids=["stretched", "mirrored"])
def test_placed_normals_and_winding_agree_with_the_placed_triangle(scale):
    """A URDF scale that stretches or mirrors a mesh: each placed normal is the unit normal of the
    placed triangle as its winding orders it (cross product of its edges, worked out here), so
    lighting and back-face culling stay right. Tetrahedron faces, outward normals, wound CCW."""
    from retarget_cli.robot import _placed

    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.uint32)
    # one vertex per face corner, so each vertex normal is its face's normal
    corners = vertices[faces.reshape(-1)]
    a, b, c = corners[0::3], corners[1::3], corners[2::3]
    face_normals = np.cross(b - a, c - a)
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    origin = np.eye(4)
    origin[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.2, 0.7]).as_matrix()
    origin[:3, 3] = [0.1, 0.2, 0.3]
    raw = (corners, np.arange(12, dtype=np.uint32).reshape(4, 3), np.repeat(face_normals, 3, axis=0), None, None)
    mesh = _placed(raw, origin, np.asarray(scale), Path("t.stl"))
    p = mesh.vertices.astype(float)[mesh.triangles.astype(int)]  # (4, 3 corners, 3)
    expected = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    got = mesh.normals.astype(float)[mesh.triangles.astype(int)]
    np.testing.assert_allclose(got, np.repeat(expected[:, None], 3, axis=1), atol=1e-6)


def test_package_urls_resolve_from_package_paths_then_ros_package_path(tmp_path, monkeypatch):
    """A URDF away from its package: --package-path (a folder holding NAME/, or NAME itself), then
    ROS_PACKAGE_PATH; no root and no parent folder named NAME -> not found."""
    shutil.copytree(PACKAGE / "meshes", tmp_path / "share" / "mesh_robot" / "meshes")
    lone = tmp_path / "elsewhere" / "robot.urdf"
    lone.parent.mkdir()
    lone.write_text(URDF.read_text())
    name = "package://mesh_robot/meshes/base.stl"
    target = tmp_path / "share" / "mesh_robot" / "meshes" / "base.stl"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    assert resolve_mesh(name, lone, []).path is None
    assert resolve_mesh(name, lone, [tmp_path / "share"]).path == target
    assert resolve_mesh(name, lone, [tmp_path / "share" / "mesh_robot"]).path == target
    # a relative path leaving the URDF's folder is read only inside a package root (see the confinement tests)
    assert resolve_mesh("../share/mesh_robot/meshes/base.stl", lone, [tmp_path / "share"]).path.resolve() == target
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{tmp_path / 'nothing'}:{tmp_path / 'share'}")
    from retarget_cli.robot import package_roots

    assert resolve_mesh(name, lone, package_roots()).path == target


# ----------------------------------------------------------------------------- replay recording


def _session(folder: Path) -> Path:
    """A short session of an operator moving the right arm (no examples)."""
    config = load_robot_config(CONFIG)
    t = np.arange(FRAMES) / 30.0
    X = np.stack([np.pi + 0.4 * np.sin(t), 0.8 + 0.3 * np.sin(0.7 * t), 0.3 * np.sin(0.5 * t), 1.0 + 0.4 * np.sin(0.9 * t)], axis=1)
    positions = operator_skeleton(X, config.operator_arm, config.base_rotation)
    times = 1_000_000_000 + np.round(t * 1e9).astype(np.int64)
    session = Session(source="test", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                      examples=Examples.empty())
    write_session(folder / "s.mcap", session)
    return folder / "s.mcap"


def _run(monkeypatch, capsys, *args) -> tuple[int, str, str]:
    return run_cli(monkeypatch, capsys, *args)


def _values(chunks: list, width: int) -> np.ndarray:
    """A recorded component's values over all chunks, as rows of ``width`` numbers."""
    out = []
    for column in chunks:
        while hasattr(column, "flatten"):
            column = column.flatten()
        out.append(column.to_numpy(zero_copy_only=False))
    return np.concatenate(out).reshape(-1, width)


def _quaternion_matrix(xyzw: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(xyzw).as_matrix()


def test_replay_draws_the_meshes_and_moves_them_with_their_links(tmp_path, monkeypatch, capsys):
    """The recording holds one Mesh3D per link with the file's vertices placed by the URDF, in the
    URDF's colours; at a frame, link transform @ vertices equals the hand-computed FK of the
    recorded joint values (clamped into the URDF limits, as the robot is drawn) @ vertices."""
    session = _session(tmp_path)
    out = tmp_path / "run.rrd"
    code, _, err = _run(monkeypatch, capsys, "replay", session, "--config", CONFIG, "--prior-only", "--out", out)
    assert code == 0, err
    assert "warning" not in err and "mesh" not in err
    data = read_back(out)
    expected = _expected_link_vertices()
    colors = {"base": (128, 128, 128, 255), "shoulder": (255, 128, 0, 255), "shoulder_pitch": (0, 0, 255, 255),
              "upper_arm": (128, 128, 128, 255), "forearm": (255, 128, 0, 255)}
    # joint values at frame k from the joint plots (the prior's line), clamped as replay does
    limits = np.array([[0.5415926535897931, 5.741592653589793], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1]])
    k = 30
    q = np.array([_values(data[f"/joints/{j}"]["Scalars:scalars"], 1)[k, 0] for j in ("j1", "j2", "j3", "j4")])
    q = np.clip(q, limits[:, 0], limits[:, 1])
    poses = _expected_link_poses(q)
    for link, vertices in expected.items():
        entity = data[f"/world/robot/prior/{viz.path_part(link)}"]
        recorded = _values(entity["Mesh3D:vertex_positions"], 3)
        _same_point_sets(recorded, vertices, atol=1e-6)
        albedo = int(_values(entity["Mesh3D:albedo_factor"], 1)[0, 0])
        assert tuple((albedo >> s) & 0xFF for s in (24, 16, 8, 0)) == colors[link]
        if link == "base":
            continue  # static: the base link is the base frame
        translation = _values(entity["Transform3D:translation"], 3)[k]
        quaternion = _values(entity["Transform3D:quaternion"], 4)[k]
        world = recorded @ _quaternion_matrix(quaternion).T + translation
        T = poses[link]
        _same_point_sets(world, vertices @ T[:3, :3].T + T[:3, 3], atol=1e-5)


def test_a_missing_mesh_is_one_warning_on_the_terminal_and_a_stand_in(tmp_path, monkeypatch, capsys):
    """Two links whose meshes are missing: one warning line on stderr naming the file, the link and
    where package:// was looked for; the links are drawn as primitives sized from their joints (the
    upper arm reaches its elbow joint 0.55 m up and 0.045 m along x: a cylinder of that length)."""
    package = tmp_path / "mesh_robot"
    shutil.copytree(PACKAGE, package)
    (package / "meshes" / "upper_arm.obj").unlink()
    (package / "meshes" / "forearm.stl").unlink()
    session = _session(tmp_path)
    out = tmp_path / "run.rrd"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    code, _, err = _run(monkeypatch, capsys, "replay", session, "--config", package / "mesh_robot.yaml",
                        "--prior-only", "--out", out, "--package-path", tmp_path / "nowhere")
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, err
    assert "2 mesh file(s) not found" in warnings[0] and "upper_arm.obj" in warnings[0] and "link upper_arm" in warnings[0]
    assert str(tmp_path / "nowhere") in warnings[0]
    data = read_back(out)
    arm = data["/world/robot/prior/upper_arm"]
    length = np.hypot(0.55, 0.045)
    assert _values(arm["Cylinders3D:lengths"], 1)[:, 0] == pytest.approx([length])
    centre = _values(arm["Cylinders3D:centers"], 3)[0]
    np.testing.assert_allclose(centre, [0.0225, 0.0, 0.275], atol=1e-6)
    assert "Boxes3D:half_sizes" in data["/world/robot/prior/forearm"]  # the end effector: a cube ...
    # ... at its link frame's origin, not where the missing mesh's <origin xyz="0 0 0.15"> put the mesh
    np.testing.assert_allclose(_values(data["/world/robot/prior/forearm"]["Boxes3D:centers"], 3)[0], [0, 0, 0], atol=1e-9)
    texts = [t for c in data["/events"]["TextLog:text"] for t in c.flatten().to_pylist()]
    assert sum("mesh file(s) not found" in t for t in texts) == 1


def test_an_unreadable_mesh_is_one_warning_and_a_stand_in_and_each_file_is_read_once(tmp_path, monkeypatch):
    """A damaged DAE used by two links: one warning naming the file, both links drawn as stand-ins
    (the shoulder's child joint is at its origin: a cube), the other meshes drawn."""
    package = tmp_path / "mesh_robot"
    shutil.copytree(PACKAGE, package)
    (package / "meshes" / "shoulder.dae").write_text("<COLLADA><library_geometries><geometry")
    loaded = load_visuals(load_robot(load_robot_config(package / "mesh_robot.yaml")))
    assert len(loaded.warnings) == 1 and "1 mesh file(s) could not be read" in loaded.warnings[0]
    assert "shoulder.dae" in loaded.warnings[0] and "\n" not in loaded.warnings[0]
    assert loaded.stand_ins == ("shoulder", "shoulder_pitch")
    shapes = {v.link: v.shape for v in loaded.visuals}
    assert shapes == {"base": "mesh", "shoulder": "box", "shoulder_pitch": "box", "upper_arm": "mesh", "forearm": "mesh"}


# ----------------------------------------------------------------------------- compare-kernels recording


def test_compare_kernels_finds_the_meshes_through_package_path(tmp_path, monkeypatch, capsys):
    """A config and URDF away from their package (so only --package-path can resolve package://):
    every ghost robot of the compare-kernels recording carries each link's mesh, with the file's
    vertices placed by the URDF (read here by hand)."""
    shutil.copytree(PACKAGE / "meshes", tmp_path / "share" / "mesh_robot" / "meshes")
    lone = tmp_path / "elsewhere"
    lone.mkdir()
    (lone / "robot.urdf").write_text(URDF.read_text())
    (lone / "robot.yaml").write_text(CONFIG.read_text().replace("urdf: urdf/mesh_robot.urdf", "urdf: robot.urdf"))
    session = _session(tmp_path)
    examples = tmp_path / "examples.yaml"  # the session has none of its own: three after the fact
    examples.write_text("examples:\n  - {t: 0.2, joints: {j2: 1.0}}\n  - {t: 0.7, joints: {j4: 1.3}}\n"
                        "  - {t: 1.2, joints: {j1: 3.3, j2: 0.9}}\n")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    from retarget_cli.robot import package_roots

    # without --package-path nothing resolves (no ROS_PACKAGE_PATH, no folder named mesh_robot above the URDF)
    assert resolve_mesh("package://mesh_robot/meshes/base.stl", lone / "robot.urdf", package_roots()).path is None
    out = tmp_path / "compare.rrd"
    code, _, err = _run(monkeypatch, capsys, "compare-kernels", session, "--config", lone / "robot.yaml", "--examples",
                        examples, "--widths", "4", "--curvature", "2", "--out", out, "--package-path", tmp_path / "share")
    assert code == 0, err
    assert "mesh" not in err
    data = read_back(out)
    expected = _expected_link_vertices()
    ghosts = sorted({entity.split("/")[2] for entity in data if entity.startswith("/ghosts/")})
    assert len(ghosts) >= 2  # the prior and at least one trained method
    for ghost in ghosts:
        for link, vertices in expected.items():
            recorded = _values(data[f"/ghosts/{ghost}/{viz.path_part(link)}"]["Mesh3D:vertex_positions"], 3)
            _same_point_sets(recorded, vertices, atol=1e-6)
