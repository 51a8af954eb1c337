"""A user's joint map: which of a clip's (or tree's) joints plays each tracker joint.

Format (``--joint-map FILE.yaml`` on every command that reads a SESSION, or ``session.joint_map`` in
a robot config; ``retarget inspect CLIP --joint-map -`` prints one, filled in by the structural finder
of ``logs/rig.py``, ready to edit)::

    joints:
      neck: Neck1          # tracker joint (session.SKELETON_JOINTS) -> the clip's joint name
      torso: Spine
      left_shoulder: LeftArm
      head: null           # the clip has none (not found, not guessed)

A tracker joint the map leaves out is found by structure; one it names overrides the finder; ``null``
removes it. Keys are validated here (unknown ones are refused with the valid names); the joint names
against the clip by its reader, which lists every name it cannot find at once.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

from ..errors import RetargetError, clipped, short_repr
from ..session import SKELETON_JOINTS

#: ``--joint-map -`` (inspect): print the map instead of reading one.
PRINT = "-"


def read_joint_map(path: str | Path) -> dict[str, str | None]:
    """The map in file ``path``: tracker joint -> joint name or ``None`` (one-line errors name the key)."""
    from ..safe_yaml import CONFIG_LIMITS, load_yaml

    doc = load_yaml(path, "joint map", CONFIG_LIMITS)
    return parse_joint_map(doc, str(path))


def parse_joint_map(doc: object, where: str) -> dict[str, str | None]:
    """A map from its parsed YAML (a file's, or a config's inline mapping); ``where`` names it in errors."""
    if isinstance(doc, dict) and set(doc) == {"joints"}:
        doc = doc["joints"]
    if not isinstance(doc, dict):
        raise RetargetError(f"{where}: a joint map is a mapping 'joints: {{<tracker joint>: <clip joint>}}', "
                            f"got {short_repr(doc)}")
    unknown = [str(k) for k in doc if k not in SKELETON_JOINTS]
    if unknown:
        raise RetargetError(f"{where}: unknown tracker joint{'s' if len(unknown) > 1 else ''} "
                            f"{clipped(', '.join(map(repr, unknown)))}; valid: {', '.join(SKELETON_JOINTS)}")
    bad = [k for k, v in doc.items() if v is not None and not (isinstance(v, str) and v)]
    if bad:
        raise RetargetError(f"{where}: joints.{bad[0]} must be a joint name (text) or null, got {short_repr(doc[bad[0]])}")
    return {str(k): v for k, v in doc.items()}


def format_joint_map(roles: Mapping[str, str | None], clip_joints: list[str], source: str,
                     notes: tuple[str, ...] = ()) -> str:
    """A map file's text for ``roles`` (tracker joint -> joint name or None), every tracker joint listed,
    with the clip's joints in a comment. Names are JSON-quoted (valid YAML whatever they hold)."""
    lines = [f"# retarget joint map for {source}: tracker joint -> the clip's joint (null: none).",
             "# Found by structure (logs/rig.py); edit, then pass it with --joint-map FILE.yaml.",
             f"# The clip's {len(clip_joints)} joints: {clipped(', '.join(clip_joints), 2000)}"]
    lines += [f"# {note}" for note in notes]
    lines.append("joints:")
    for joint in SKELETON_JOINTS:
        name = roles.get(joint)
        lines.append(f"  {joint}: {'null' if name is None else json.dumps(name)}")
    return "\n".join(lines) + "\n"
