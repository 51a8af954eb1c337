"""Writes the mesh files of the test robot ``mesh_robot`` (run from anywhere; deterministic).

Generated, not fetched, so there is no licence to check: boxes, a cylinder and an icosphere from
trimesh's own primitives, written as binary STL, OBJ and COLLADA (DAE, in millimetres with
``<unit meter="0.001">`` so the unit conversion is exercised). ``urdf/mesh_robot.urdf`` uses them as
its only visuals through ``package://mesh_robot/meshes/...``.
"""

from __future__ import annotations

import re
from pathlib import Path

import trimesh

MESHES = Path(__file__).resolve().parent / "meshes"


def main() -> None:
    MESHES.mkdir(exist_ok=True)
    (MESHES / "base.stl").write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=(0.24, 0.24, 0.346))))
    cylinder = trimesh.creation.cylinder(radius=0.05, height=0.55, sections=10)
    (MESHES / "upper_arm.obj").write_text(trimesh.exchange.obj.export_obj(cylinder, include_normals=False))
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=80.0)  # millimetres
    dae = trimesh.exchange.dae.export_collada(sphere).decode()
    dae = re.sub(r"<(created|modified)>[^<]*<", r"<\1>2026-01-01T00:00:00<", dae)  # same bytes every run
    dae = dae.replace("<up_axis>Y_UP</up_axis>", '<unit name="millimeter" meter="0.001"/>\n    <up_axis>Z_UP</up_axis>', 1)
    ids = dict.fromkeys(re.findall(r"\b[0-9a-f]{32}\b", dae))  # pycollada's random uuid4 ids, in order
    for k, token in enumerate(ids):
        dae = dae.replace(token, f"id{k}")
    # no material: the URDF colours this file (two links, two colours), as RViz colours a DAE triangle
    # set that binds none (a bound material, even trimesh's black default, would be the file's own)
    dae = re.sub(r"\s*<bind_material>.*?</bind_material>", "", dae, flags=re.S).replace(' material="material0"', "")
    assert 'meter="0.001"' in dae and "bind_material" not in dae
    (MESHES / "shoulder.dae").write_text(dae)
    (MESHES / "forearm.stl").write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.box(extents=(0.06, 0.04, 0.15))))


if __name__ == "__main__":
    main()
