"""Writes the small copies in this folder from checkouts of their source repositories (see README.md).

Run once by hand (not by the tests): ``python make_copies.py SOURCES`` where ``SOURCES`` holds the
checkouts as ``franka_ros/``, ``franka_description/``, ``universal_robot/``, ``ros_kortex/`` and
``sawyer_robot/``. Text files (URDFs, xacros, YAML, package.xml) are copied byte for byte; the
expanded URDFs are what the ``xacro`` package (PyPI) writes for the named arguments, with
``$(find PKG)`` the package folder; the DAE visuals are decimated (each part of a file on its own,
keeping its material) with trimesh's quadric decimation (``fast-simplification``, not a project
dependency) and written back as COLLADA in metres, coordinates rounded to 10 micrometres, so each
file is under about 250 kB. The licences (Apache-2.0, BSD) allow modified copies; README.md says
which files are modified.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent

#: (source checkout/path, copy under HERE): text files copied as they are.
COPIES = [
    ("franka_ros/LICENSE", "franka_ros/LICENSE"),
    ("franka_ros/franka_description/package.xml", "franka_ros/franka_description/package.xml"),
    *[(f"franka_ros/franka_description/robots/{p}", f"franka_ros/franka_description/robots/{p}") for p in (
        "panda/panda.urdf.xacro", "panda/joint_limits.yaml", "common/franka_robot.xacro", "common/franka_arm.xacro",
        "common/franka_hand.xacro", "common/utils.xacro", "common/inertial.yaml")],
    ("franka_description/LICENSE", "franka_description/LICENSE"),
    ("franka_description/NOTICE", "franka_description/NOTICE"),
    ("franka_description/package.xml", "franka_description/franka_description/package.xml"),
    *[(f"universal_robot/ur_description/{p}", f"universal_robot/ur_description/{p}") for p in (
        "package.xml", "urdf/ur5e.xacro", "urdf/inc/ur5e_macro.xacro", "urdf/inc/ur_macro.xacro",
        "urdf/inc/ur_common.xacro", "urdf/inc/ur_transmissions.xacro", "config/ur5e/default_kinematics.yaml",
        "config/ur5e/joint_limits.yaml", "config/ur5e/physical_parameters.yaml", "config/ur5e/visual_parameters.yaml")],
    ("ros_kortex/LICENSE", "ros_kortex/LICENSE"),
    ("ros_kortex/kortex_description/arms/gen3/7dof/urdf/GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf",
     "ros_kortex/kortex_description/arms/gen3/7dof/urdf/GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf"),
    ("sawyer_robot/LICENSE", "sawyer_robot/LICENSE"),
    *[(f"sawyer_robot/sawyer_description/{p}", f"sawyer_robot/sawyer_description/{p}") for p in (
        "package.xml", "urdf/sawyer.urdf.xacro", "urdf/sawyer_base.urdf.xacro")],
]

#: (package folder under SOURCES, xacro inside it, arguments, expanded URDF under HERE)
EXPANSIONS = [
    ("franka_ros/franka_description", "robots/panda/panda.urdf.xacro", {},
     "franka_ros/franka_description/robots/panda/panda.urdf"),
    ("franka_description", "robots/fr3/fr3.urdf.xacro", {"hand": "false"},
     "franka_description/franka_description/robots/fr3/fr3.urdf"),
    ("universal_robot/ur_description", "urdf/ur5e.xacro", {}, "universal_robot/ur_description/urdf/ur5e.urdf"),
]

#: (source DAE, copy, faces to keep in all)
DECIMATED = [
    *[(f"franka_ros/franka_description/meshes/visual/link{k}.dae",
       f"franka_ros/franka_description/meshes/visual/link{k}.dae", 2500) for k in range(8)],
    ("franka_description/meshes/robot_arms/fr3/visual/link1.dae",
     "franka_description/franka_description/meshes/robot_arms/fr3/visual/link1.dae", 2500),
    *[(f"universal_robot/ur_description/meshes/ur5e/visual/{name}.dae",
       f"universal_robot/ur_description/meshes/ur5e/visual/{name}.dae", 2500)
      for name in ("base", "shoulder", "upperarm", "forearm", "wrist1", "wrist2", "wrist3")],
]


def expand(package: Path, xacro_file: str, args: dict[str, str]) -> str:
    import xacro
    import xacro.substitution_args as substitution

    substitution._eval_find = substitution._eval_dict["find"] = lambda name: str(package)
    document = xacro.process_file(str(package / xacro_file), mappings=dict(args))
    return document.toprettyxml(indent="  ")


def decimate(source: Path, faces: int) -> bytes:
    scene = trimesh.load(str(source), force="scene")
    if scene.units not in (None, "meters", "meter", "m"):
        scene = scene.convert_units("meters")
    parts = [p for p in scene.dump(concatenate=False) if len(p.faces)]
    total = sum(len(p.faces) for p in parts)
    out = []
    for part in parts:
        material = part.visual.material if part.visual.kind == "texture" else None
        keep = max(12, int(round(faces * len(part.faces) / total)))
        if len(part.faces) > keep:
            part = trimesh.Trimesh(part.vertices, part.faces)  # merged by position, so seams can collapse
            part = part.simplify_quadric_decimation(face_count=keep)
        # rounded, then merged where rounding made two vertices one: the file holds what a reader keeps
        part = trimesh.Trimesh(np.round(part.vertices, 5), part.faces, process=True)
        part.remove_unreferenced_vertices()
        if material is not None:
            part.visual = trimesh.visual.TextureVisuals(material=material)
        out.append(part)
    dae = trimesh.exchange.dae.export_collada(out).decode()
    dae = re.sub(r"<(created|modified)>[^<]*<", r"<\1>2026-01-01T00:00:00<", dae)
    dae = dae.replace("<up_axis>Y_UP</up_axis>", '<unit name="meter" meter="1"/>\n    <up_axis>Z_UP</up_axis>', 1)
    for k, token in enumerate(dict.fromkeys(re.findall(r"\b[0-9a-f]{32}\b", dae))):  # pycollada's uuid4 ids
        dae = dae.replace(token, f"id{k}")

    def shorter(match: re.Match) -> str:
        return match.group(1) + " ".join(f"{float(v):.6g}" for v in match.group(2).split()) + "<"

    dae = re.sub(r"(<float_array[^>]*>)([^<]*)<", shorter, dae)
    original = source.read_text(errors="replace")
    notices = "".join(re.findall(r"<!--.*?-->\s*", original[: original.find("<COLLADA")], flags=re.S))  # licence headers
    changed = f"<!-- modified: a decimated copy of {source.name}, written by tests/data/world/urdf/make_copies.py -->\n"
    return (notices + changed + dae).encode()


def main(sources: Path) -> None:
    for source, copy in COPIES:
        (HERE / copy).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(sources / source, HERE / copy)
    for package, xacro_file, args, copy in EXPANSIONS:
        (HERE / copy).parent.mkdir(parents=True, exist_ok=True)
        text = expand(sources / package, xacro_file, args)
        (HERE / copy).write_text(text.replace(str(sources), "SOURCES"))  # xacro's banner names the source file
    for source, copy, faces in DECIMATED:
        (HERE / copy).parent.mkdir(parents=True, exist_ok=True)
        (HERE / copy).write_bytes(decimate(sources / source, faces))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
