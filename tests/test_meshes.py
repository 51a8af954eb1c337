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


# ----------------------------------------------------------------------------- colours in every shape trimesh returns


def _triangle_pair():
    import trimesh

    return trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]], process=False)


def test_part_colors_turns_each_shape_of_trimesh_visuals_into_per_vertex_rgba():
    """One RGBA for the whole mesh (the (4,) array trimesh gives franka_description's DAEs: the
    old crash), per-vertex, uniform and mixed per-face colours, a PBR material's colour, and nothing."""
    import trimesh
    from retarget_cli.robot import part_colors

    one = _triangle_pair()
    one.visual = trimesh.visual.ColorVisuals(vertex_colors=np.array([10, 20, 30, 255], dtype=np.uint8))
    _, _, colors = part_colors(one)
    assert colors.shape == (4, 4) and (colors == [10, 20, 30, 255]).all()

    per_vertex = _triangle_pair()
    rows = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [9, 9, 9, 100]], dtype=np.uint8)
    per_vertex.visual = trimesh.visual.ColorVisuals(per_vertex, vertex_colors=rows)
    np.testing.assert_array_equal(part_colors(per_vertex)[2], rows)

    uniform = _triangle_pair()
    uniform.visual = trimesh.visual.ColorVisuals(uniform, face_colors=np.array([[1, 2, 3, 255]] * 2, dtype=np.uint8))
    vertices, faces, colors = part_colors(uniform)
    assert len(vertices) == 4 and (colors == [1, 2, 3, 255]).all()  # one colour: vertices stay shared

    mixed = _triangle_pair()
    mixed.visual = trimesh.visual.ColorVisuals(mixed, face_colors=np.array([[255, 0, 0, 255], [0, 0, 255, 255]], dtype=np.uint8))
    vertices, faces, colors = part_colors(mixed)
    # each face gets its own three vertices in its own colour (no blend across the shared edge)
    assert len(vertices) == 6 and faces.tolist() == [[0, 1, 2], [3, 4, 5]]
    np.testing.assert_array_equal(vertices[faces[1]], [[1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert colors[:3].tolist() == [[255, 0, 0, 255]] * 3 and colors[3:].tolist() == [[0, 0, 255, 255]] * 3

    pbr = _triangle_pair()
    pbr.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(baseColorFactor=[64, 64, 64, 255]))
    assert (part_colors(pbr)[2] == [64, 64, 64, 255]).all()

    bare = _triangle_pair()
    bare.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial())
    assert part_colors(bare)[2] is None and part_colors(_triangle_pair())[2] is None


SHAPE_FILES = {
    # an OBJ whose .mtl gives a diffuse colour: the material's colour
    "plain.obj": ("mtllib plain.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl paint\nf 1 2 3\n", {"plain.mtl": "newmtl paint\nKd 0.2 0.4 0.6\n"}),
    # an OBJ with a texture image: Kd times the image's mean colour
    "tex.obj": ("mtllib tex.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3\n",
                {"tex.mtl": "newmtl skin\nKd 1.0 0.5 1.0\nmap_Kd tex.png\n"}),
    # a PLY with a colour per face, two faces of two colours sharing an edge
    "faces.ply": ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 2\nproperty list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\n"
                  "property uchar blue\nproperty uchar alpha\nend_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"
                  "3 0 1 2 255 0 0 255\n3 1 3 2 0 0 255 255\n", {}),
    # a PLY with a colour per vertex
    "verts.ply": ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                  "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
                  "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                  "0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 128\n3 0 1 2\n", {}),
}


@pytest.mark.parametrize("name", sorted(SHAPE_FILES))
def test_mesh_files_colours_reach_the_mesh_data_whatever_their_shape(name, tmp_path):
    """Through the reader: each file's colours as the file states them (worked out here by hand)."""
    from PIL import Image

    from retarget_cli.robot import _read_mesh_or_error

    text, companions = SHAPE_FILES[name]
    (tmp_path / name).write_text(text)
    for other, content in companions.items():
        (tmp_path / other).write_text(content)
    pixels = np.array([[[200, 100, 0, 255], [100, 50, 200, 255]]], dtype=np.uint8)  # mean (150, 75, 100, 255)
    Image.fromarray(pixels).save(tmp_path / "tex.png")
    vertices, triangles, _, colors, colored = _read_mesh_or_error(tmp_path / name)
    assert colored.all()
    expected = {
        "plain.obj": [[51, 102, 153, 255]] * 3,  # 0.2, 0.4, 0.6 of 255
        "tex.obj": [[150, round(75 * 128 / 255), 100, 255]] * 3,  # Kd 0.5 is 128/255
        "faces.ply": [[255, 0, 0, 255]] * 3 + [[0, 0, 255, 255]] * 3,
        "verts.ply": [[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 128]],
    }[name]
    assert colors.tolist() == expected
    assert len(vertices) == len(expected) and triangles.max() == len(vertices) - 1


def test_a_file_partly_coloured_keeps_its_colours_and_the_urdf_colours_the_rest():
    """A mesh whose first part has colours of its own and whose second has none (a DAE triangle set
    binding no material): drawn with the file's colours where it has them and the URDF's elsewhere;
    a ghost is its track's colour throughout."""
    from retarget_cli.robot import MeshData

    own = np.array([[255, 0, 0, 255], [255, 0, 0, 255], [0, 0, 0, 0], [0, 0, 0, 0]], dtype=np.uint8)
    mesh = MeshData(np.zeros((4, 3), np.float32), np.array([[0, 1, 2], [1, 3, 2]], np.uint32), None, own, Path("m.dae"),
                    np.array([True, True, False, False]))
    part = viz.Geometry("l", "mesh", (), np.eye(4), (0, 128, 0, 255), mesh)

    def packed(rgba):
        return (rgba[0] << 24) | (rgba[1] << 16) | (rgba[2] << 8) | rgba[3]

    drawn = viz.mesh_archetype([part], (9, 9, 9, 255), ghost=False).vertex_colors.as_arrow_array().to_pylist()
    assert drawn == [packed((255, 0, 0, 255))] * 2 + [packed((0, 128, 0, 255))] * 2
    ghost = viz.mesh_archetype([part], (9, 9, 9, 200), ghost=True)
    assert ghost.vertex_colors is None and ghost.albedo_factor.as_arrow_array().to_pylist() == [packed((9, 9, 9, 200))]


# ----------------------------------------------------------------------------- mesh paths confined (issue 20)


def _package_with_meshes_named(tmp_path: Path, names: dict[str, str]) -> Path:
    """A copy of mesh_robot whose links' <mesh filename>s are ``names[link]``; returns its config."""
    import re

    package = tmp_path / "mesh_robot"
    shutil.copytree(PACKAGE, package)
    text = URDF.read_text()
    for link, filename in names.items():
        text = re.sub(rf'(<link name="{link}">.*?<mesh filename=")[^"]*(")', rf"\g<1>{filename}\g<2>", text, count=1, flags=re.S)
    (package / "urdf" / "mesh_robot.urdf").write_text(text)
    return package / "mesh_robot.yaml"


def test_mesh_paths_leaving_the_urdfs_folders_are_refused_in_one_warning_and_drawn_as_stand_ins(tmp_path, monkeypatch):
    """A ``package://`` path climbing out with ``..``, an absolute path elsewhere, a symlink to a file
    outside and a FIFO inside the package are not opened (the reader never sees them); an absolute
    path and a symlink that stay inside the package are read."""
    import os

    from retarget_cli import robot as robot_module

    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(PACKAGE / "meshes" / "base.stl", outside / "secret.stl")
    config = _package_with_meshes_named(tmp_path, {
        "base": "package://mesh_robot/../outside/secret.stl",
        "shoulder": str(outside / "secret.stl"),
        "shoulder_pitch": "package://mesh_robot/meshes/link_out.stl",
        "upper_arm": "package://mesh_robot/meshes/pipe.stl",
        "forearm": str(tmp_path / "mesh_robot" / "meshes" / "forearm_in.stl"),
    })
    meshes = tmp_path / "mesh_robot" / "meshes"
    (meshes / "link_out.stl").symlink_to(outside / "secret.stl")
    os.mkfifo(meshes / "pipe.stl")
    (meshes / "forearm_in.stl").symlink_to(meshes / "forearm.stl")  # a symlink that stays inside ...
    (tmp_path / "mesh_robot" / "package.xml").write_text("<package><name>mesh_robot</name></package>")  # ... the package
    opened = []
    real_reader = robot_module._read_mesh_or_error
    monkeypatch.setattr(robot_module, "_read_mesh_or_error", lambda path: opened.append(Path(path).resolve()) or real_reader(path))
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    loaded = load_visuals(load_robot(load_robot_config(config)))
    assert all(outside not in p.parents and p.suffix == ".stl" and p.name != "pipe.stl" for p in opened), opened
    assert loaded.stand_ins == ("base", "shoulder", "shoulder_pitch", "upper_arm")
    assert {v.link: v.shape for v in loaded.visuals}["forearm"] == "mesh"
    (warning,) = loaded.warnings
    assert "4 mesh file(s) refused (not opened)" in warning and "'package://mesh_robot/../outside/secret.stl'" in warning
    assert "outside the URDF's folder" in warning and "\n" not in warning
    for link, filename, why in [("shoulder_pitch", "package://mesh_robot/meshes/link_out.stl", "a symlink outside"),
                                ("upper_arm", "package://mesh_robot/meshes/pipe.stl", "not a regular file")]:
        found = resolve_mesh(filename, tmp_path / "mesh_robot" / "urdf" / "mesh_robot.urdf", [])
        assert found.path is None and found.refused.startswith(why), (link, found)


def test_a_relative_path_into_the_urdfs_package_is_read_and_out_of_it_refused(tmp_path):
    """``../meshes/x.stl`` from ``urdf/`` stays inside the ROS package (the parent holding package.xml);
    without a package.xml it leaves the URDF's folder and is refused, unless --package-path allows it."""
    urdf = tmp_path / "mesh_robot" / "urdf" / "mesh_robot.urdf"
    _package_with_meshes_named(tmp_path, {})
    assert resolve_mesh("../meshes/base.stl", urdf, []).refused.startswith("a path outside")
    assert resolve_mesh("../meshes/base.stl", urdf, [tmp_path]).path is not None
    (tmp_path / "mesh_robot" / "package.xml").write_text("<package><name>mesh_robot</name></package>")
    assert resolve_mesh("../meshes/base.stl", urdf, []).path.resolve() == tmp_path / "mesh_robot" / "meshes" / "base.stl"
    assert resolve_mesh("../../mesh_robot/../outside.stl", urdf, []).path is None


def test_a_scale_that_overflows_the_vertices_is_a_named_warning_and_nothing_infinite_is_recorded(tmp_path, monkeypatch, capsys):
    """scale="1e308 1 1" is finite (the URDF check passes it) but the placed vertices are not: the
    visual is drawn as a stand-in with a warning naming the file, the link and the scale, no numpy
    warning escapes, and every recorded vertex is finite."""
    import re
    import warnings

    config = _package_with_meshes_named(tmp_path, {})
    urdf = tmp_path / "mesh_robot" / "urdf" / "mesh_robot.urdf"
    urdf.write_text(re.sub(r'(upper_arm.obj")', r'\1 scale="1e308 1 1"', urdf.read_text()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded = load_visuals(load_robot(load_robot_config(config)))
    (warning,) = loaded.warnings
    assert "1 mesh file(s) not drawn" in warning and "upper_arm.obj" in warning and "link upper_arm" in warning
    assert "scale 1e+308 1 1 makes its vertices overflow" in warning
    assert loaded.stand_ins == ("upper_arm",)
    out = tmp_path / "run.rrd"
    code, _, err = _run(monkeypatch, capsys, "replay", _session(tmp_path), "--config", config, "--prior-only", "--out", out)
    assert code == 0 and "not drawn" in err and "RuntimeWarning" not in err
    data = read_back(out)
    for entity, columns in data.items():
        if "Mesh3D:vertex_positions" in columns:
            assert np.isfinite(_values(columns["Mesh3D:vertex_positions"], 3)).all(), entity
