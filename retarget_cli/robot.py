"""Robots from URDF: joints, limits, the kinematic chain, visuals and batched forward kinematics.

The only module that imports ``yourdfpy``, the mesh loaders (``trimesh``, with ``pycollada`` for DAE)
and ``xacro``, inside ``load_robot``, ``load_visuals`` and ``urdf_text``, so light commands stay fast.
A config's URDF may be a maker's xacro: ``urdf_text`` expands it (``config.xacro_args``) and every
reader here reads that text.

Invariants (shapes, units, frames):

- Joint values ``Q``: ``(F, n)`` float64, radians for revolute joints (metres for prismatic), columns
  in ``config.arm_joints`` order. NaN in a row gives NaN poses for the links it moves (gaps stay gaps).
- ``limits``: ``(n, 2)`` ``[lower, upper]`` from the URDF ``<limit>``; continuous joints (or joints
  without a ``<limit>``) are ``[-inf, inf]``.
- ``Robot.joint_links``: ``(parent link, child link)`` of each arm joint (the child is what it moves).
- ``Robot.link_names``: ``L`` links. First the chain from ``config.base_link`` (index 0) to
  ``config.end_effector_link`` in order, then every link attached rigidly (fixed joints only) to a chain
  link, e.g. a tool plate. ``Robot.link_parents[k]`` is the index of link ``k``'s parent (-1 for base).
- Poses: ``(F, L, 4, 4)`` homogeneous transforms of each link frame expressed in the base-link frame,
  metres. The base link's pose is the identity. Returned as a view of a frame-last ``(L, 4, 4, F)``
  block (the layout the vectorised kinematics fills without a scatter copy).
- Translations ``(F, L, 3)`` metres and quaternions ``(F, L, 4)``: unit quaternions in **xyzw** order
  (scalar last, rerun's and scipy's order), canonicalised to ``w >= 0``; also frame-last views.
- ``Robot.body_from_base``: ``(4, 4)`` base frame into the operator's body frame (x forward, y left,
  z up) with the robot's shoulder at the origin, from the config's ``R_0B``.
- Visuals: geometry in the frame of its link (``Visual.origin`` is link-from-geometry, 4x4). Meshes are
  read by ``load_visuals`` (``MeshData``: vertices already in the link frame, metres, float32 and
  finite; per-vertex RGBA from the file by ``part_colors``); mesh files are opened only inside the
  URDF's folder, its package and the package roots (``resolve_mesh``); a mesh missing, refused,
  unreadable or overflowing its scale becomes a stand-in primitive sized from the link's joints, with
  one warning per kind.
"""

from __future__ import annotations

import io
import os
import re
import stat
import threading
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .config import RobotConfig
from .errors import RetargetError, clipped, listed, short_repr

_MOVABLE = ("revolute", "continuous", "prismatic")
_SUPPORTED = _MOVABLE + ("fixed",)


# ----------------------------------------------------------------------------- validation


@dataclass(frozen=True)
class UrdfCheck:
    """A URDF checked against its robot config by ``check_urdf``.

    ``limits``: ``(n, 2)`` ``[lower, upper]`` of ``config.arm_joints`` (radians, metres for prismatic);
    ``chain``: the joint names from ``config.base_link`` down to ``config.end_effector_link``.
    """

    limits: np.ndarray
    chain: tuple[str, ...]


def check_urdf(config: RobotConfig) -> UrdfCheck:
    """``_check_urdf`` once per URDF file state and config: inspect, train and replay call it from
    several places (limits, arm angles, the audit, ``load_robot``); the file is parsed once. The
    key holds the file's modification time and size, so an edited URDF is checked again."""
    try:
        status = os.stat(config.urdf)
    except OSError as exc:
        raise RetargetError(f"{config.urdf}: URDF does not parse ({exc.strerror})") from None
    check = _cached_check(config, (str(config.urdf), status.st_mtime_ns, status.st_size, str(config.path),
                                   config.base_link, config.end_effector_link, tuple(config.arm_joints),
                                   config.xacro_args))
    return UrdfCheck(limits=check.limits.copy(), chain=check.chain)


_CHECKED: dict[tuple, UrdfCheck] = {}


def _cached_check(config: RobotConfig, key: tuple) -> UrdfCheck:
    if key not in _CHECKED:
        if len(_CHECKED) > 64:  # a long-lived process (tests, a sweep worker) keeps a few
            _CHECKED.clear()
        _CHECKED[key] = _check_urdf(config)
    return _CHECKED[key]


def _check_urdf(config: RobotConfig) -> UrdfCheck:
    """Validate ``config.urdf`` against ``config``: the one check that inspect, train, replay (and every
    other command) share, so a URDF one command accepts is never refused by another.

    Read with xml.etree (no yourdfpy: importing it costs about 0.6 s, and the light commands need
    only the limits). Checked, each failure a one-line ``RetargetError`` naming the URDF and the
    link or joint: the XML parses; link and joint names are present and unique; every joint names
    a defined parent and child link and no link is the child of two joints (a URDF is a tree);
    joint and visual origins have three finite ``xyz`` and ``rpy`` components within
    ``MAX_URDF_NUMBER``; visual sizes (also within it) and mesh scales are finite numbers of the
    right count (``_check_geometry``); axes of joints that move have three finite components, not
    all zero (a fixed joint has no axis: makers' ``0 0 0`` there is ignored); base and end-effector
    links exist and the chain up from the end effector reaches the base without a cycle; the arm
    joints are on it, in order, and movable (revolute, continuous or prismatic); their limits are
    numbers with lower <= upper.
    """
    urdf = config.urdf
    root = _strict_xml(urdf, urdf_text(config))
    links = _named_elements(root, "link", urdf)
    joints = _named_elements(root, "joint", urdf)
    for name, link in links.items():
        for k, visual in enumerate(link.findall("visual")):
            _check_origin(visual.find("origin"), f"{urdf}: link {short_repr(name)} visual {k}")
            _check_geometry(visual.find("geometry"), f"{urdf}: link {short_repr(name)} visual {k}")
    parent_joint: dict[str, str] = {}  # child link -> the joint above it
    for name, joint in joints.items():
        where = f"{urdf}: joint {short_repr(name)}"
        kind = joint.get("type")
        if kind is None:
            raise RetargetError(f"{where} has no type")
        for end in ("parent", "child"):
            element = joint.find(end)
            link = None if element is None else element.get("link")
            if link is None:
                raise RetargetError(f"{where} has no <{end} link=...>")
            if link not in links:
                raise RetargetError(f"{where}: {end} link {short_repr(link)} is not defined (no <link name={short_repr(link)}>)")
        child = joint.find("child").get("link")  # type: ignore[union-attr]
        if child in parent_joint:
            raise RetargetError(
                f"{urdf}: link {short_repr(child)} is the child of two joints ({short_repr(parent_joint[child])} and {short_repr(name)}); "
                "a URDF is a tree"
            )
        parent_joint[child] = name
        _check_origin(joint.find("origin"), where)
        axis = joint.find("axis")
        if axis is not None and kind != "fixed":  # a fixed joint has no axis to check (makers write 0 0 0)
            direction = _triple(axis.get("xyz", "1 0 0"), f"{where} <axis xyz>")
            if kind in _MOVABLE and not np.any(direction):
                raise RetargetError(f"{where} has axis {direction.tolist()}; it needs a non-zero direction")
    for role, link in (("base_link", config.base_link), ("end_effector_link", config.end_effector_link)):
        if link not in links:
            raise RetargetError(f"{config.path}: {role} {short_repr(link)} not in {urdf}; valid links: {listed(links)}")
    chain = _chain_names(config, parent_joint, joints)
    movable = [n for n, j in joints.items() if j.get("type") in _MOVABLE]
    for name in config.arm_joints:
        if name not in joints:
            raise _unknown("joint", name, movable, config)
    _check_arm_on_chain(config, chain, {n: joints[n].get("type") for n in chain})
    limits = np.empty((len(config.arm_joints), 2))
    for i, name in enumerate(config.arm_joints):
        element = joints[name]
        limit = element.find("limit")
        limits[i] = _limit_pair(element.get("type"), None if limit is None else (limit.get("lower"), limit.get("upper")),
                                f"{urdf}: joint {short_repr(name)}")
    return UrdfCheck(limits=limits, chain=tuple(chain))


def joint_limits(config: RobotConfig) -> np.ndarray:
    """``(n, 2)`` ``[lower, upper]`` of ``config.arm_joints`` from the URDF validated by ``check_urdf``.

    Why not yourdfpy: importing it pulls in trimesh and lxml (about 0.6 s), and ``train`` and
    ``inspect`` need only these 2n numbers. ``load_robot(config).limits`` gives the same values.
    """
    return check_urdf(config).limits


def joint_velocity_limits(config: RobotConfig) -> np.ndarray:
    """``(n,)`` rad/s (m/s for prismatic joints): each arm joint's URDF ``<limit velocity>``; ``inf``
    where the URDF gives none, or 0 (URDF's default, which no maker means as "never moves").

    Read after ``check_urdf`` has validated the file; a velocity that is not a number is a one-line error.
    """
    check_urdf(config)
    joints = _named_elements(_strict_xml(config.urdf, urdf_text(config)), "joint", config.urdf)
    speeds = np.full(len(config.arm_joints), np.inf)
    for i, name in enumerate(config.arm_joints):
        limit = joints[name].find("limit")
        text = None if limit is None else limit.get("velocity")
        try:
            value = np.inf if text is None else float(text)
        except ValueError:
            raise RetargetError(f"{config.urdf}: joint {name!r}: <limit velocity> {text!r} is not a number") from None
        if np.isnan(value) or value < 0:
            raise RetargetError(f"{config.urdf}: joint {name!r}: <limit velocity> {text!r} must be >= 0")
        speeds[i] = value if value > 0 else np.inf
    return speeds


def _named_elements(root: ET.Element, tag: str, urdf: Path) -> dict[str, ET.Element]:
    """The robot's direct ``<link>``/``<joint>`` children by name (not ``<transmission><joint>``)."""
    out: dict[str, ET.Element] = {}
    for k, element in enumerate(root.findall(tag)):
        name = element.get("name")
        if not name:
            raise RetargetError(f"{urdf}: <{tag}> number {k} has no name")
        if name in out:
            raise RetargetError(f"{urdf}: {tag} {short_repr(name)} is defined twice; {tag} names must be unique")
        out[name] = element
    return out


def _triple(text: str, where: str) -> np.ndarray:
    """Three finite numbers from a URDF attribute such as ``xyz="0 0 0.3"``."""
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise RetargetError(f"{where} is {clipped(text, 60)!r}: not numbers") from None
    if values.shape != (3,):
        raise RetargetError(f"{where} is {clipped(text, 60)!r}: it needs 3 numbers, not {values.size}")
    if not np.isfinite(values).all():
        raise RetargetError(f"{where} is {clipped(text, 60)!r}: its components must be finite")
    return values


#: Largest origin component (metres, radians) and primitive size (metres) a URDF may give: a robot
#: spans metres, and the recording stores float32, where 1e308 (finite here) would become infinite.
MAX_URDF_NUMBER = 1.0e6


def _check_origin(origin: ET.Element | None, where: str) -> None:
    if origin is not None:
        for key in ("xyz", "rpy"):
            text = origin.get(key, "0 0 0")
            if np.abs(_triple(text, f"{where} <origin {key}>")).max() > MAX_URDF_NUMBER:
                raise RetargetError(f"{where} <origin {key}> is {clipped(text, 60)!r}: its components must be within "
                                    f"+-{MAX_URDF_NUMBER:g} ({'radians' if key == 'rpy' else 'metres'})")


def _check_geometry(geometry: ET.Element | None, where: str) -> None:
    """Sizes the viewer needs: box ``size`` 3 numbers, cylinder ``radius``/``length`` and sphere
    ``radius`` numbers, all finite and >= 0; mesh ``filename`` given, ``scale`` 1 or 3 finite numbers."""
    if geometry is None:
        return
    for shape in geometry:
        numbers = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",)}.get(shape.tag)
        for key in numbers or ():
            text = shape.get(key, "")
            try:
                values = np.array([float(v) for v in text.split()])
            except ValueError:
                values = np.array([np.nan])
            count = 3 if key == "size" else 1
            if values.shape != (count,) or not np.isfinite(values).all() or (values < 0).any():
                raise RetargetError(f"{where} <{shape.tag} {key}> is {clipped(text, 60)!r}: it needs {count} finite "
                                    f"number{'s' if count > 1 else ''} >= 0")
            if (values > MAX_URDF_NUMBER).any():
                raise RetargetError(f"{where} <{shape.tag} {key}> is {clipped(text, 60)!r}: at most "
                                    f"{MAX_URDF_NUMBER:g} metres")
        if shape.tag == "mesh":
            if not shape.get("filename"):
                raise RetargetError(f"{where} <mesh> has no filename")
            text = shape.get("scale", "1 1 1")
            try:
                values = np.array([float(v) for v in text.split()])
            except ValueError:
                values = np.array([np.nan])
            if values.size not in (1, 3) or not np.isfinite(values).all():
                raise RetargetError(f"{where} <mesh scale> is {clipped(text, 60)!r}: it needs 1 or 3 finite numbers")


def _chain_names(config: RobotConfig, parent_joint: dict[str, str], joints: dict[str, ET.Element]) -> list[str]:
    """Joint names from base_link down to end_effector_link (walked up from the tip, cycles refused)."""
    chain: list[str] = []
    seen = {config.end_effector_link}
    link = config.end_effector_link
    while link != config.base_link:
        name = parent_joint.get(link)
        if name is None:
            raise RetargetError(
                f"{config.path}: end_effector_link {short_repr(config.end_effector_link)} is not below base_link "
                f"{short_repr(config.base_link)} in {config.urdf} (the chain up from it ends at {short_repr(link)})"
            )
        chain.append(name)
        link = joints[name].find("parent").get("link")  # type: ignore[union-attr]
        if link in seen:
            raise RetargetError(
                f"{config.urdf}: the chain up from end_effector_link {short_repr(config.end_effector_link)} loops back to "
                f"link {short_repr(link)} (through joint {short_repr(name)}) without reaching base_link {short_repr(config.base_link)}"
            )
        seen.add(link)
    chain.reverse()
    return chain


def _check_arm_on_chain(config: RobotConfig, chain: list[str], kinds: dict[str, str | None]) -> None:
    """The arm joints lie on the chain, base to tip, and move; the chain's joints are of supported types."""
    for name in chain:
        if kinds[name] not in _SUPPORTED:
            raise RetargetError(
                f"{config.urdf}: joint {short_repr(name)} has type {short_repr(kinds[name])}; supported: {', '.join(_SUPPORTED)}"
            )
    missing = [n for n in config.arm_joints if n not in kinds]
    if missing:
        valid = [n for n in chain if kinds[n] in _MOVABLE]
        raise RetargetError(
            f"{config.path}: arm joint {short_repr(missing[0])} is not on the chain {clipped(config.base_link, 80)} -> "
            f"{clipped(config.end_effector_link, 80)}; valid joints: {listed(valid)}"
        )
    for name in config.arm_joints:
        if kinds[name] not in _MOVABLE:
            raise RetargetError(
                f"{config.path}: arm joint {short_repr(name)} is {short_repr(kinds[name])} in {config.urdf}; arm joints must be movable"
                f" ({', '.join(_MOVABLE)})"
            )
    order = [n for n in chain if n in config.arm_joints]
    if order != list(config.arm_joints):
        raise RetargetError(
            f"{config.path}: 'arm_joints' must list the chain's joints base to tip: {listed(order, total=400)}"
        )


def _strict_xml(urdf: Path, text: bytes) -> ET.Element:
    """The URDF's XML root; malformed XML is a user error (yourdfpy would silently recover from it)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RetargetError(f"{urdf}: URDF does not parse ({exc})") from exc
    if root.tag != "robot":
        raise RetargetError(f"{urdf}: URDF does not parse (root element is <{root.tag}>, not <robot>)")
    if root.find("link") is None:
        raise RetargetError(f"{urdf}: the URDF defines no <link> (a robot description names its links at the top level)")
    return root


# ----------------------------------------------------------------------------- xacro


def urdf_text(config: RobotConfig) -> bytes:
    """The URDF's XML: the file as it is, or, for a xacro (``config.is_xacro_file``), its expansion
    by the ``xacro`` package with ``config.xacro_args`` (``NAME:=VALUE``). Expanded once per file
    state and arguments in a process. A xacro that cannot be expanded (xacro missing, an include
    not found, a bad argument) is a one-line error that says how to expand it by hand."""
    from .config import is_xacro_file

    urdf = config.urdf
    try:
        if not is_xacro_file(urdf):
            return Path(urdf).read_bytes()
        status = os.stat(urdf)
    except OSError as exc:
        raise RetargetError(f"{urdf}: URDF does not parse ({exc.strerror})") from None
    key = (str(urdf), status.st_mtime_ns, status.st_size, config.xacro_args)
    if key not in _EXPANDED:
        if len(_EXPANDED) > 16:
            _EXPANDED.clear()
        _EXPANDED[key] = _expand_xacro(Path(urdf), dict(config.xacro_args))
    return _EXPANDED[key]


_EXPANDED: dict[tuple, bytes] = {}


def _expand_xacro(path: Path, args: dict[str, str]) -> bytes:
    """``xacro PATH NAME:=VALUE ...`` in process. ``$(find NAME)`` is the folder named NAME among the
    xacro's parents, else ``NAME`` inside a ``ROS_PACKAGE_PATH`` folder (no ROS install needed).
    What xacro prints is captured: its message is the error's text."""
    import contextlib

    shown = " ".join(f"{k}:={v}" for k, v in args.items())
    by_hand = f"expand it with `xacro {path}{' ' + shown if shown else ''} > robot.urdf` and name robot.urdf in the config"
    try:
        import xacro
        import xacro.substitution_args as substitution
    except ImportError:
        raise RetargetError(f"{path}: is a xacro file and the xacro package is not installed "
                            f"(pip install xacro); or {by_hand}") from None
    captured = io.StringIO()
    with _XACRO_LOCK:  # xacro keeps its state in module globals (and $(find) is patched in): one at a time
        saved = substitution._eval_find, substitution._eval_dict.get("find")
        substitution._eval_find = substitution._eval_dict["find"] = _package_finder(path)  # xacro has no hook
        try:
            with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
                document = xacro.process_file(str(path), mappings=dict(args))
            return document.toxml(encoding="utf-8")
        except Exception as exc:  # xacro raises XacroException, ArgException, NameError, IOError, ...
            said = _xacro_message(exc) or " ".join(captured.getvalue().split()) or type(exc).__name__
            raise RetargetError(f"{path}: xacro could not expand it ({clipped(said, 200)}); pass --xacro-arg "
                                f"NAME:=VALUE for its arguments, or {by_hand}") from None
        finally:
            substitution._eval_find, substitution._eval_dict["find"] = saved


_XACRO_LOCK = threading.Lock()


def _xacro_message(exc: BaseException) -> str:
    """xacro's error text once: its ``XacroException`` repeats the wrapped error after its own message
    (``<class 'ValueError'>: M M``), and names classes as ``<class '...'>``."""
    text = str(exc.args[0]) if exc.args and exc.args[0] is not None else ""
    for extra in (getattr(exc, "exc", None), getattr(exc, "suffix", None)):
        said_already = str(extra) in text or str(getattr(extra, "filename", None)) in text  # an OSError's file
        if extra is not None and not said_already:
            text = f"{text} {extra}".strip()
    text = text or str(exc)
    return " ".join(re.sub(r"<class '(?:[\w.]+\.)?(\w+)'>", r"\1", text).split())


def _package_finder(path: Path):
    """``$(find NAME)`` for xacro: a parent folder of ``path`` named NAME, else ``ROOT/NAME`` for a
    ``ROS_PACKAGE_PATH`` folder ROOT; unknown packages are an error naming them."""

    def find(package: str) -> str:
        for folder in Path(path).resolve().parents:
            if folder.name == package:
                return str(folder)
        for root in package_roots():
            if (root / package).is_dir():
                return str((root / package).resolve())
            if root.name == package and root.is_dir():
                return str(root.resolve())
        raise ValueError(f"$(find {package}): no folder named {package} above the xacro or in ROS_PACKAGE_PATH")

    return find


def _limit_pair(kind: str, bounds: tuple[object, object] | None, where: str) -> tuple[float, float]:
    """URDF semantics: continuous joints are unlimited; missing lower/upper attributes default to 0.

    ``where`` (URDF and joint) names a limit that is not a number or whose lower exceeds its upper
    (clipping into it would move every value to the upper bound and call it clamped).
    """
    if kind == "continuous" or bounds is None:
        return (-np.inf, np.inf)
    try:
        lower, upper = (0.0 if b is None else float(b) for b in bounds)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RetargetError(f"{where}: <limit> lower/upper {short_repr(bounds[0])}, {short_repr(bounds[1])} are not numbers") from None
    if np.isnan(lower) or np.isnan(upper) or lower > upper:
        raise RetargetError(f"{where}: <limit> lower {lower:g} must not exceed upper {upper:g}")
    return (lower, upper)


def _unknown(kind: str, name: str, valid: list[str], config: RobotConfig) -> RetargetError:
    return RetargetError(
        f"{config.path}: {kind} {short_repr(name)} not in {config.urdf}; valid {kind}s: {listed(valid)}"
    )


# ----------------------------------------------------------------------------- limits and speed


def clamp_to_limits(Q: np.ndarray, limits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip ``Q`` ``(F, n)`` into ``limits`` ``(n, 2)``; ``mask`` ``(F, n)`` is True where a value was moved.

    NaN stays NaN and is never reported as clamped.
    """
    Q = np.asarray(Q, dtype=float)
    lower, upper = limits[:, 0], limits[:, 1]
    with np.errstate(invalid="ignore"):
        mask = (Q < lower) | (Q > upper)
    return np.clip(Q, lower, upper), mask


# ----------------------------------------------------------------------------- the robot


@dataclass(frozen=True)
class Visual:
    """One visual element of a link, in that link's frame.

    ``shape`` is ``box`` (``size`` = full extents x, y, z), ``cylinder`` (``size`` = radius, length;
    axis along the geometry's z), ``sphere`` (``size`` = radius,) or ``mesh`` (``size`` = scale x, y, z;
    ``mesh`` = the filename as written in the URDF, not resolved). ``rgba`` in [0, 1] or None.
    """

    link: str
    link_index: int
    shape: str
    size: tuple[float, ...]
    origin: np.ndarray  # (4, 4) link-from-geometry
    rgba: np.ndarray | None
    mesh: str | None = None
    mesh_data: MeshData | None = None  # the mesh's triangles, filled in by ``load_visuals``


@dataclass(frozen=True)
class MeshData:
    """The triangles of one mesh visual, placed in its link's frame (URDF ``origin`` and ``scale``
    applied, COLLADA ``<unit>`` converted to metres).

    ``vertices`` ``(V, 3)`` float32 metres; ``triangles`` ``(T, 3)`` uint32 vertex indices
    (counter-clockwise seen from outside); ``normals`` ``(V, 3)`` float32 unit vectors or None;
    ``vertex_colors`` ``(V, 4)`` uint8 RGBA from the file itself (``part_colors``; None when no part
    of it has colours), ``vertex_colored`` ``(V,)`` bool: which vertices those colours hold (False:
    a part without colours of its own, drawn in the URDF's colour); ``source``: the file read.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray | None
    vertex_colors: np.ndarray | None
    source: Path
    vertex_colored: np.ndarray | None = None


@dataclass(frozen=True)
class _Step:
    """How one link's frame follows from its parent's: ``T = T_parent @ origin @ motion(q)``.

    Revolute (and continuous) joints about axis ``a = S e_z``: ``origin @ S @ Rz(q) @ S^T``, stored as
    ``frame = origin @ blockdiag(S, 1)`` and ``unframe = blockdiag(S^T, 1)`` (None when ``a`` is z).
    Fixed and prismatic joints have ``frame = origin``; prismatic ones then slide by ``q`` along
    ``axis`` (child frame). ``frame_q``/``unframe_q`` are the same rotations as right-product
    matrices of xyzw quaternions (see ``_right_product_matrix``).
    """

    parent: int
    frame: np.ndarray  # (4, 4)
    unframe: np.ndarray | None  # (4, 4) or None
    frame_q: np.ndarray  # (4, 4)
    unframe_q: np.ndarray | None  # (4, 4) or None
    kind: str  # fixed | revolute | prismatic
    axis: np.ndarray  # (3,) unit, child frame
    column: int  # column of Q driving it; -1: fixed, or a movable joint held at `held`
    held: float


@dataclass(frozen=True)
class Robot:
    """A robot arm loaded once from its URDF; see the module docstring for shapes and frames."""

    name: str
    urdf: Path
    base_link: str
    end_effector_link: str
    link_names: tuple[str, ...]
    link_parents: tuple[int, ...]
    joint_names: tuple[str, ...]
    joint_links: tuple[tuple[str, str], ...]  # (parent link, child link) of each arm joint
    limits: np.ndarray  # (n, 2)
    max_joint_speed: float
    visuals: tuple[Visual, ...]
    body_from_base: np.ndarray  # (4, 4): base frame into the operator's body frame, shoulder at origin
    notes: tuple[str, ...]
    _steps: tuple[_Step, ...]

    @property
    def end_effector_index(self) -> int:
        return self.link_names.index(self.end_effector_link)

    def forward_kinematics(self, Q: np.ndarray) -> np.ndarray:
        """Poses ``(F, L, 4, 4)`` of every link in the base frame for configurations ``Q`` ``(F, n)``.

        The result is a view of a frame-last ``(L, 4, 4, F)`` block: each matrix entry of each link is
        one contiguous run over frames, which is what keeps the kinematics vectorised (see
        ``_pose_step``). Index it freely; ``np.ascontiguousarray`` if a C-ordered copy is needed.
        """
        return self._pose_block(_checked(Q, len(self.joint_names))).transpose(3, 0, 1, 2)

    def link_translations_quaternions(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations ``(F, L, 3)`` metres and quaternions ``(F, L, 4)`` **xyzw** (``w >= 0``), base frame.

        Quaternions are chained directly (products with constant quaternions and half-angle joint
        rotations) and joint offsets rotated by them, so no rotation matrix is ever formed: this
        costs about as much as ``forward_kinematics``. Both are views of frame-last blocks.
        """
        translations, quaternions = self._translation_quaternion_blocks(_checked(Q, len(self.joint_names)))
        quaternions = np.where(quaternions[:, 3:4] < 0, -quaternions, quaternions)
        return translations.transpose(2, 0, 1), quaternions.transpose(2, 0, 1)

    def clamp(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Q_clamped, mask)``: ``Q`` clipped into the URDF limits; mask ``(F, n)`` where it moved."""
        return clamp_to_limits(Q, self.limits)

    def _joint_values(self, Q: np.ndarray, step: _Step) -> np.ndarray:
        return Q[:, step.column] if step.column >= 0 else np.full(Q.shape[0], step.held)

    def _pose_block(self, Q: np.ndarray) -> np.ndarray:
        """``(L, 4, 4, F)`` poses: one pass over the links per chunk of frames, none over frames."""
        block = np.zeros((len(self._steps), 4, 4, Q.shape[0]))
        block[:, 3, 3] = 1.0
        block[0, [0, 1, 2], [0, 1, 2]] = 1.0  # the base link is the base frame
        for chunk in _chunks(Q.shape[0]):
            part, q = block[..., chunk], Q[chunk]
            for k, step in enumerate(self._steps[1:], start=1):
                _pose_step(part[step.parent], part[k], step, self._joint_values(q, step))
        return block

    def _translation_quaternion_blocks(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(L, 3, F)`` translations and ``(L, 4, F)`` xyzw quaternions (sign not canonicalised)."""
        translations = np.zeros((len(self._steps), 3, Q.shape[0]))
        quaternions = np.zeros((len(self._steps), 4, Q.shape[0]))
        quaternions[0, 3] = 1.0
        for chunk in _chunks(Q.shape[0]):
            p_part, q_part, values = translations[..., chunk], quaternions[..., chunk], Q[chunk]
            for k, step in enumerate(self._steps[1:], start=1):
                parent = q_part[step.parent]
                # The origin's translation is expressed in the parent frame: p_child = p + R_parent @ t.
                p_part[k] = p_part[step.parent] + _rotate(parent, step.frame[:3, 3])
                quat = _combine_rows(parent, step.frame_q)  # parent (x) quat(origin @ S)
                if step.kind == "prismatic":
                    p_part[k] += self._joint_values(values, step) * _rotate(quat, step.axis)
                elif step.kind == "revolute":
                    half = 0.5 * self._joint_values(values, step)
                    quat = _times_z_rotation(quat, np.cos(half), np.sin(half))
                    if step.unframe_q is not None:
                        quat = _combine_rows(quat, step.unframe_q)
                q_part[k] = quat
        return translations, quaternions


#: Frames per chunk: a few thousand keeps every (3, chunk) temporary in cache (1.5-2x faster than
#: whole-session temporaries at 108k frames) while per-chunk Python overhead stays negligible.
CHUNK_FRAMES = 4096


def _chunks(frames: int) -> list[slice]:
    return [slice(start, min(start + CHUNK_FRAMES, frames)) for start in range(0, frames, CHUNK_FRAMES)]


def _checked(Q: np.ndarray, n: int) -> np.ndarray:
    Q = np.asarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != n:
        raise ValueError(f"Q must be (F, {n}), got {Q.shape}")
    return Q


def _combine(vectors: list[np.ndarray] | np.ndarray, weights: np.ndarray) -> np.ndarray | float:
    """``sum_k weights[k] * vectors[k]`` for constant weights, skipping zeros and unit factors.

    Why not BLAS: the equivalent ``(3F, 3) @ (3, 3)`` product runs in 2 ms single-threaded but took
    160 ms with multi-threaded OpenBLAS on a busy 2-core machine; URDF frames are mostly
    axis-aligned, so skipping zeros also does less work than the dense product.
    """
    total: np.ndarray | float = 0.0
    for vector, weight in zip(vectors, weights):
        if weight == 0.0:
            continue
        term = vector if weight == 1.0 else -vector if weight == -1.0 else weight * vector
        total = term if isinstance(total, float) else total + term
    return total


def _combine_rows(rows: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Rows of ``M^T @ rows``: row ``j`` is ``sum_k M[k, j] * rows[k]`` (``rows`` is ``(m, F)``)."""
    out = np.empty((M.shape[1],) + rows.shape[1:])
    for j in range(M.shape[1]):
        out[j] = _combine(rows, M[:, j])
    return out


def _pose_step(parent: np.ndarray, child: np.ndarray, step: _Step, q: np.ndarray) -> None:
    """Fill ``child`` ``(4, 4, F)`` from ``parent`` ``(4, 4, F)``, vectorised over frames.

    A revolute joint about axis ``a = S e_z`` is ``origin @ S @ Rz(q) @ S^T``: ``R_parent @ R_origin @ S``
    is a product with a constant, ``Rz(q)`` only mixes the first two columns
    (``c*P0 + s*P1, c*P1 - s*P0``), and ``S^T`` (only when ``a`` is not z) is one more constant.
    A rotation column ``j`` is ``block[:3, j]``, a ``(3, F)`` array.
    """
    frame = step.frame
    columns = [parent[:3, j] for j in range(3)]
    # The origin's translation is expressed in the parent frame: p_child = p + R_parent @ t.
    child[:3, 3] = parent[:3, 3] + _combine(columns, frame[:3, 3])
    if step.kind != "revolute":
        for j in range(3):
            child[:3, j] = _combine(columns, frame[:3, j])
        if step.kind == "prismatic":
            child[:3, 3] += q * _combine([child[:3, j] for j in range(3)], step.axis)
        return
    first, second = _combine(columns, frame[:3, 0]), _combine(columns, frame[:3, 1])
    c, s = np.cos(q), np.sin(q)
    child[:3, 0] = c * first + s * second
    child[:3, 1] = c * second - s * first
    child[:3, 2] = _combine(columns, frame[:3, 2])
    if step.unframe is not None:
        rotated = [child[:3, j] for j in range(3)]
        child[:3, :3] = np.stack([_combine(rotated, step.unframe[:3, i]) for i in range(3)], axis=1)


def _times_z_rotation(quat: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``quat (x) (0, 0, s, c)``: right-multiply xyzw quaternions ``(4, F)`` by rotations about z."""
    x, y, z, w = quat
    return np.stack([c * x + s * y, c * y - s * x, c * z + s * w, c * w - s * z])


def _rotate(quat: np.ndarray, vector: np.ndarray) -> np.ndarray | float:
    """``R(quat) @ vector`` ``(3, F)`` for unit xyzw quaternions ``(4, F)`` and a constant ``(3,)`` vector.

    ``v' = v + w t + u x t`` with ``t = 2 u x v`` (``u`` the vector part): no matrix is formed.
    """
    if not np.any(vector):
        return 0.0
    u, w = quat[:3], quat[3]
    vx, vy, vz = vector
    t = 2.0 * np.stack([u[1] * vz - u[2] * vy, u[2] * vx - u[0] * vz, u[0] * vy - u[1] * vx])
    cross = np.stack([u[1] * t[2] - u[2] * t[1], u[2] * t[0] - u[0] * t[2], u[0] * t[1] - u[1] * t[0]])
    return vector[:, None] + w * t + cross


def _right_product_matrix(quat: np.ndarray) -> np.ndarray:
    """``M`` with ``p @ M == p (x) quat`` for xyzw row quaternions ``p`` (Hamilton product)."""
    x, y, z, w = quat
    return np.array([[w, -z, y, -x], [z, w, -x, -y], [-y, x, w, -z], [x, y, z, w]])


def _axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation ``S`` with ``S e_z = axis`` (identity when the axis is already z)."""
    if np.allclose(axis, (0.0, 0.0, 1.0), atol=0.0, rtol=0.0):
        return np.eye(3)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def rotation_to_quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` **xyzw** of rotation matrices ``(..., 3, 3)``, ``w >= 0``.

    Shepperd's method, vectorised: each matrix uses the largest of ``|w|, |x|, |y|, |z|`` as pivot, so
    no branch divides by a small number. NaN matrices give NaN quaternions.
    """
    m = R
    diag = np.stack(
        [
            1.0 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2],  # 4 w^2
            1.0 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],  # 4 x^2
            1.0 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],  # 4 y^2
            1.0 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],  # 4 z^2
        ],
        axis=-1,
    )
    zy, yz = m[..., 2, 1], m[..., 1, 2]
    xz, zx = m[..., 0, 2], m[..., 2, 0]
    yx, xy = m[..., 1, 0], m[..., 0, 1]
    # Each candidate (x, y, z, w), scaled by 4 * pivot component.
    candidates = np.stack(
        [
            np.stack([zy - yz, xz - zx, yx - xy, diag[..., 0]], axis=-1),
            np.stack([diag[..., 1], xy + yx, xz + zx, zy - yz], axis=-1),
            np.stack([xy + yx, diag[..., 2], yz + zy, xz - zx], axis=-1),
            np.stack([xz + zx, yz + zy, diag[..., 3], yx - xy], axis=-1),
        ],
        axis=-2,
    )
    pivot = np.argmax(np.nan_to_num(diag, nan=0.0), axis=-1)[..., None, None]
    quat = np.take_along_axis(candidates, pivot, axis=-2)[..., 0, :]
    quat = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return np.where(quat[..., 3:4] < 0, -quat, quat)


# ----------------------------------------------------------------------------- loading


def load_robot(config: RobotConfig) -> Robot:
    """Read ``config.urdf`` once (meshes are not loaded: ``load_visuals`` does that) and build the
    chain base -> end effector. The URDF is first validated by ``check_urdf``, as every command does."""
    check = check_urdf(config)
    import yourdfpy  # heavy (trimesh, lxml): only replay and the FK users pay for it

    try:
        # load_meshes=False: URDFs that reference meshes (package://...) load without the files.
        model = yourdfpy.URDF.load(
            io.BytesIO(urdf_text(config)), load_meshes=False, build_scene_graph=False, build_collision_scene_graph=False
        ).robot
    except Exception as exc:  # yourdfpy raises lxml, ValueError, KeyError, ... for malformed files
        raise RetargetError(f"{config.urdf}: URDF does not parse ({type(exc).__name__}: {exc})") from exc
    by_name = {j.name: j for j in model.joints}
    chain = [by_name[name] for name in check.chain]
    steps, names, parents, notes = _build_steps(config, model, chain)
    robot = Robot(
        name=model.name,
        urdf=config.urdf,
        base_link=config.base_link,
        end_effector_link=config.end_effector_link,
        link_names=tuple(names),
        link_parents=tuple(parents),
        joint_names=tuple(config.arm_joints),
        joint_links=tuple((j.parent, j.child) for j in chain if j.name in config.arm_joints),
        limits=check.limits,
        max_joint_speed=config.max_joint_speed,
        visuals=_visuals(model, names),
        body_from_base=np.eye(4),
        notes=tuple(notes),
        _steps=tuple(steps),
    )
    return _with_body_frame(robot, config)


def _build_steps(config: RobotConfig, model, chain: list) -> tuple[list[_Step], list[str], list[int], list[str]]:
    """Chain links first, then rigid attachments (fixed-joint subtrees hanging off chain links)."""
    identity = _make_step(-1, np.eye(4), "fixed", np.array([0.0, 0.0, 1.0]), -1, 0.0)
    steps, names, parents, notes = [identity], [config.base_link], [-1], []
    for joint in chain:
        steps.append(_joint_step(joint, len(names) - 1, config, notes))
        names.append(joint.child)
        parents.append(len(names) - 2)
    frontier = list(range(len(names)))
    while frontier:
        parent = frontier.pop(0)
        for joint in model.joints:
            if joint.parent == names[parent] and joint.type == "fixed" and joint.child not in names:
                steps.append(_joint_step(joint, parent, config, notes))
                names.append(joint.child)
                parents.append(parent)
                frontier.append(len(names) - 1)
    return steps, names, parents, notes


def _joint_step(joint, parent: int, config: RobotConfig, notes: list[str]) -> _Step:
    if joint.type not in _SUPPORTED:
        raise RetargetError(
            f"{config.urdf}: joint {short_repr(joint.name)} has type {short_repr(joint.type)}; supported: {', '.join(_SUPPORTED)}"
        )
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, dtype=float)
    if joint.type == "fixed":  # a fixed joint has no axis: makers write 0 0 0 there (Kinova, Sawyer)
        axis = np.array([0.0, 0.0, 1.0])
    # Normalised, as the URDF spec asks. yourdfpy does not normalise prismatic axes (it slides by
    # q * |axis|), so a non-unit prismatic axis is the one place the two disagree.
    norm = np.linalg.norm(axis)
    if not np.isfinite(norm) or norm == 0.0:
        raise RetargetError(f"{config.urdf}: joint {short_repr(joint.name)} has axis {axis.tolist()}; it needs a non-zero direction")
    axis = axis / norm
    kind = "revolute" if joint.type == "continuous" else joint.type
    column, held = -1, 0.0
    if joint.name in config.arm_joints:
        column = config.arm_joints.index(joint.name)
    elif kind != "fixed":
        # A movable joint on the chain that the config does not drive: hold it at 0 (inside limits).
        low, high = _joint_limit(joint, config.urdf)
        held = float(np.clip(0.0, low, high))
        notes.append(f"joint {joint.name} is not in arm_joints: held at {held:g}")
    return _make_step(parent, origin, kind, axis, column, held)


def _make_step(parent: int, origin: np.ndarray, kind: str, axis: np.ndarray, column: int, held: float) -> _Step:
    S = _axis_frame(axis) if kind == "revolute" else np.eye(3)
    frame = origin.copy()
    frame[:3, :3] = origin[:3, :3] @ S
    unframe = None
    if not np.array_equal(S, np.eye(3)):
        unframe = np.eye(4)
        unframe[:3, :3] = S.T
    frame_q = _right_product_matrix(rotation_to_quaternion_xyzw(frame[:3, :3]))
    unframe_q = None if unframe is None else _right_product_matrix(rotation_to_quaternion_xyzw(S.T))
    return _Step(parent, frame, unframe, frame_q, unframe_q, kind, axis, column, held)


def _joint_limit(joint, urdf: Path) -> tuple[float, float]:
    limit = joint.limit
    return _limit_pair(joint.type, None if limit is None else (limit.lower, limit.upper), f"{urdf}: joint {short_repr(joint.name)}")


def _visuals(model, names: list[str]) -> tuple[Visual, ...]:
    palette = {m.name: m.color.rgba for m in model.materials if m.name and m.color is not None}
    out = []
    for link in model.links:
        if link.name not in names:
            continue
        for visual in link.visuals:
            shape = _shape(visual.geometry)
            if shape is None:
                continue
            rgba = None
            if visual.material is not None:
                if visual.material.color is not None:
                    rgba = visual.material.color.rgba
                else:
                    rgba = palette.get(visual.material.name)
            origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
            kind, size, mesh = shape
            color = None if rgba is None else np.asarray(rgba, dtype=float)
            out.append(Visual(link.name, names.index(link.name), kind, size, origin, color, mesh))
    return tuple(out)


def _shape(geometry) -> tuple[str, tuple[float, ...], str | None] | None:
    if geometry is None:
        return None
    if geometry.box is not None:
        return "box", tuple(float(v) for v in geometry.box.size), None
    if geometry.cylinder is not None:
        return "cylinder", (float(geometry.cylinder.radius), float(geometry.cylinder.length)), None
    if geometry.sphere is not None:
        return "sphere", (float(geometry.sphere.radius),), None
    if geometry.mesh is not None:
        scale = geometry.mesh.scale
        scale = np.ones(3) if scale is None else np.broadcast_to(np.asarray(scale, dtype=float), (3,))
        return "mesh", tuple(float(v) for v in scale), geometry.mesh.filename
    return None


# ----------------------------------------------------------------------------- mesh visuals

#: Mesh formats read (through trimesh; COLLADA through pycollada) and tested; trimesh reads others too.
MESH_FORMATS = (".stl", ".obj", ".dae")
#: Stand-in for a missing mesh on a link with no child joint offset (end effector, coincident frames).
STAND_IN_BOX = 0.05  # metres, edge of a cube
#: Links shorter than this (child joint origin nearer than this) get the cube, not a cylinder.
STAND_IN_MIN_LENGTH = 0.01  # metres


@dataclass(frozen=True)
class LoadedVisuals:
    """``visuals``: the robot's visuals with every mesh read (``mesh_data`` set), or, where a mesh file
    is missing, refused, unreadable or unusable, a stand-in primitive (``stand_ins`` names those
    links); ``warnings``: at most one line per kind of problem, for the terminal."""

    visuals: tuple[Visual, ...]
    warnings: tuple[str, ...]
    stand_ins: tuple[str, ...]


@dataclass(frozen=True)
class MeshFile:
    """Where a URDF ``<mesh filename>`` leads: ``path`` (a regular file inside an allowed folder), or
    None with ``refused`` saying why a file that exists was not opened (None: nothing found)."""

    path: Path | None
    refused: str | None = None


def package_roots(package_paths: Sequence[str | Path] = ()) -> tuple[Path, ...]:
    """Folders searched for ``package://NAME/...``: ``--package-path`` folders, then ``ROS_PACKAGE_PATH``."""
    roots = [Path(p) for p in package_paths]
    roots += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return tuple(roots)


def allowed_mesh_folders(urdf: Path, roots: Sequence[Path]) -> tuple[Path, ...]:
    """The folders a mesh may be read from (resolved, symlinks followed): the URDF's own folder, the
    ROS package the URDF lies in (its nearest parent holding a ``package.xml``, so ``../meshes/`` from
    ``urdf/`` is found), and the package roots. Nothing else is opened, whatever the URDF names."""
    here = Path(urdf).resolve().parent
    folders = [here]
    package = next((p for p in (here, *here.parents) if (p / "package.xml").is_file()), None)
    if package is not None:
        folders.append(package)
    for root in roots:
        try:
            folders.append(Path(root).resolve())
        except (OSError, RuntimeError):  # a symlink loop: that root allows nothing
            continue
    return tuple(dict.fromkeys(folders))


def resolve_mesh(filename: str, urdf: Path, roots: Sequence[Path]) -> MeshFile:
    """The file a URDF ``<mesh filename>`` names, confined to ``allowed_mesh_folders``.

    ``package://NAME/REST``: ``ROOT/NAME/REST`` for each root (and ``ROOT/REST`` when the root is
    itself the package folder NAME), then a folder named NAME among the URDF's own parents (a
    package checked out as it is: ``NAME/urdf/robot.urdf`` beside ``NAME/meshes/``).
    ``file:///abs/path`` and absolute paths as they are; a relative path is relative to the URDF.
    A candidate is taken only if, with ``..`` and symlinks resolved, it lies inside an allowed
    folder (a package's own folder found above the URDF counts as one) and is a regular file:
    absolute paths elsewhere, ``..`` escapes, symlinks out and device files are ``refused``.
    """
    urdf = Path(urdf)
    allowed = list(allowed_mesh_folders(urdf, roots))
    if filename.startswith("package://"):
        package, _, relative = filename[len("package://"):].partition("/")
        candidates = []
        for root in roots:
            candidates.append(Path(root) / package / relative)
            if Path(root).name == package:
                candidates.append(Path(root) / relative)
        for folder in urdf.resolve().parents:
            if folder.name == package:
                candidates.append(folder / relative)
                allowed.append(folder)
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        path = Path(filename)
        candidates = [path if path.is_absolute() else urdf.parent / path]
    refused = None
    for candidate in candidates:
        verdict = _confined(candidate, allowed)
        if verdict is None:
            return MeshFile(candidate)
        if verdict != "missing" and refused is None:
            refused = verdict
    return MeshFile(None, refused)


def _confined(candidate: Path, allowed: Sequence[Path]) -> str | None:
    """None if ``candidate`` may be read; ``"missing"`` if nothing is there; else why it is refused."""
    try:
        if not os.path.lexists(candidate):
            return "missing"
        real = candidate.resolve()
        mode = os.stat(real).st_mode
    except (OSError, RuntimeError, ValueError):  # a dangling link, a loop, a NUL in the name
        return "missing"
    if not any(real == folder or folder in real.parents for folder in allowed):
        kind = "a symlink" if real != Path(os.path.normpath(candidate.absolute())) else "a path"
        return f"{kind} outside the URDF's folder, its package and the package roots ({real})"
    if not stat.S_ISREG(mode):
        return f"not a regular file ({real})"
    return None


def load_visuals(robot: Robot, package_paths: Sequence[str | Path] = ()) -> LoadedVisuals:
    """Read the robot's mesh visuals (OBJ, STL, DAE, ...) with trimesh; see ``LoadedVisuals``.

    A mesh that cannot be found (``package://`` resolved by ``resolve_mesh`` over
    ``package_roots(package_paths)``), is refused (outside the allowed folders, not a regular
    file), cannot be read, or whose URDF scale makes its vertices overflow, is drawn as a stand-in
    sized from its link's joints (``stand_in``): the run goes on, and one warning per kind says
    which file, which link and why. Each file is read once, however many links use it.
    """
    roots = package_roots(package_paths)
    cache: dict[Path, tuple | Exception] = {}
    out: list[Visual] = []
    problems: dict[str, list[tuple[Visual, str]]] = {"missing": [], "refused": [], "unreadable": [], "unusable": []}
    stand_in_links: set[str] = set()
    for visual in robot.visuals:
        if visual.shape != "mesh" or visual.mesh is None:
            out.append(visual)
            continue
        found = resolve_mesh(visual.mesh, robot.urdf, roots)
        path = found.path
        raw = None if path is None else cache.setdefault(path, _read_mesh_or_error(path))
        placed = _placed(raw, visual.origin, np.asarray(visual.size), path) if isinstance(raw, tuple) else None
        if placed is not None:
            out.append(replace(visual, mesh_data=placed))
            continue
        if path is None:
            kind, detail = ("refused", found.refused) if found.refused else ("missing", "")
        elif isinstance(raw, Exception):
            kind, detail = "unreadable", f"{type(raw).__name__}: {clipped(' '.join(str(raw).split()), 60)}"
        else:
            kind, detail = "unusable", f"scale {' '.join(f'{s:g}' for s in visual.size)} makes its vertices overflow"
        problems[kind].append((visual, detail))
        if visual.link not in stand_in_links:  # one stand-in per link, however many meshes it lacks
            stand_in_links.add(visual.link)
            out.append(stand_in(robot, visual))
    warnings = [_mesh_warning(robot.urdf, kind, items, roots) for kind, items in problems.items() if items]
    return LoadedVisuals(tuple(out), tuple(warnings), tuple(sorted(stand_in_links)))


def _mesh_warning(urdf: Path, kind: str, items: list[tuple[Visual, str]], roots: Sequence[Path]) -> str:
    """One line for every mesh visual with the same kind of problem: the count, the first file,
    its links and why; for missing files, where package:// looked."""
    files = dict.fromkeys(clipped(str(v.mesh), 200) for v, _ in items)
    first_visual, detail = items[0]
    first = clipped(str(first_visual.mesh), 200)
    links = ", ".join(dict.fromkeys(v.link for v, _ in items if clipped(str(v.mesh), 200) == first))
    more = f" and {len(files) - 1} more" if len(files) > 1 else ""
    what = {"missing": "not found", "refused": "refused (not opened)", "unreadable": "could not be read",
            "unusable": "not drawn"}[kind]
    line = f"{urdf}: {len(files)} mesh file(s) {what}, drawn as stand-in shapes: {first!r} (link {links}"
    line += f": {detail}){more}" if detail else f"){more}"
    if kind == "missing":
        looked = ", ".join(str(r) for r in roots) or "no --package-path or ROS_PACKAGE_PATH given"
        line += f"; package:// looked in: {looked} (add --package-path DIR or ROS_PACKAGE_PATH)"
    elif kind == "refused":
        line += "; meshes are read only inside the URDF's folder, its package and --package-path folders"
    return line


def stand_in(robot: Robot, visual: Visual) -> Visual:
    """A primitive in place of a missing mesh on ``visual.link``, sized from the link's joints.

    The link reaches from its frame's origin to the farthest origin of the joints below it (in its
    frame, at rest): a cylinder along that segment, radius 15% of its length (1-6 cm); a link with
    no such joint (the end effector) or a shorter one is a cube of ``STAND_IN_BOX``. The URDF's
    colour of the visual is kept.
    """
    k = visual.link_index
    offsets = [step.frame[:3, 3] for step in robot._steps[1:] if step.parent == k]
    reach = max(offsets, key=lambda v: float(np.linalg.norm(v)), default=np.zeros(3))
    length = float(np.linalg.norm(reach))
    origin = np.eye(4)
    if length < STAND_IN_MIN_LENGTH:
        return replace(visual, shape="box", size=(STAND_IN_BOX,) * 3, origin=origin, mesh_data=None)
    origin[:3, :3] = _axis_frame(reach / length)
    origin[:3, 3] = reach / 2
    radius = float(np.clip(0.15 * length, 0.01, 0.06))
    return replace(visual, shape="cylinder", size=(radius, length), origin=origin, mesh_data=None)


def _read_mesh_or_error(path: Path) -> tuple | Exception:
    """``(vertices (V, 3), triangles (T, 3), normals (V, 3), colours (V, 4) uint8 or None, coloured
    (V,) bool or None)`` in metres, in the mesh file's own frame; or the exception that reading
    raised (reported, not fatal). Each part of the file (a COLLADA node, an OBJ group) is placed by
    its scene transform and coloured by ``part_colors``; parts without colours of their own have
    ``coloured`` False (they take the URDF's colour when drawn)."""
    import trimesh  # with yourdfpy already imported by load_robot; pycollada for .dae

    try:
        scene = trimesh.load(str(path), force="scene")
        if scene.units not in (None, "meters", "meter", "m"):
            scene = scene.convert_units("meters")  # COLLADA <unit meter="0.001">
        parts = [g for g in scene.dump(concatenate=False) if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if not parts:
            raise ValueError("no triangles in the file")
        vertices, triangles, normals, colors = [], [], [], []
        offset = 0
        for part in parts:
            v, f, c = part_colors(part)
            vertices.append(v)
            triangles.append(f + offset)
            normals.append(_vertex_normals(v, f, part))
            colors.append(c)
            offset += len(v)
        vertices_all = np.concatenate(vertices).astype(float)
        if not np.isfinite(vertices_all).all():
            raise ValueError("vertices are not finite")
        coloured = np.concatenate([np.full(len(v), c is not None) for v, c in zip(vertices, colors)])
        rgba = None
        if coloured.any():
            rgba = np.concatenate([np.zeros((len(v), 4), np.uint8) if c is None else c for v, c in zip(vertices, colors)])
        return (vertices_all, np.concatenate(triangles).astype(np.uint32), np.concatenate(normals), rgba,
                None if rgba is None else coloured)
    except Exception as exc:  # trimesh and pycollada raise many types for damaged files
        return exc


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray, part) -> np.ndarray:
    """The part's vertex normals; recomputed when ``part_colors`` split its vertices per face."""
    if len(vertices) == len(part.vertices):
        return np.asarray(part.vertex_normals, dtype=float)
    import trimesh

    return np.asarray(trimesh.Trimesh(vertices, faces, process=False).vertex_normals, dtype=float)


def part_colors(part) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(vertices (V, 3), faces (T, 3), colours (V, 4) uint8 or None)`` of one trimesh part: the one
    place that turns every shape of trimesh's visuals into per-vertex RGBA.

    - ``ColorVisuals`` with per-vertex colours: as they are; one RGBA for the whole part (what
      trimesh returns for a single colour, shape ``(4,)``): repeated on every vertex.
    - ``ColorVisuals`` with per-face colours: one colour on every face, repeated on every vertex;
      faces of different colours get vertices of their own (one per corner), so no colour bleeds
      into a neighbouring face.
    - ``TextureVisuals`` (COLLADA and OBJ materials; franka_description's DAE visuals): reduced to one
      colour, the material's colour (PBR ``baseColorFactor``, simple ``diffuse``) times the mean
      colour of its texture image if it has one.
    - Nothing defined (an STL, an OBJ without a material, a DAE triangle set with no material):
      None, so the URDF's ``<material>`` colours it, as RViz does.
    """
    vertices = np.asarray(part.vertices, dtype=float)
    faces = np.asarray(part.faces, dtype=np.int64)
    visual = part.visual
    kind = getattr(visual, "kind", None)
    if kind == "texture":
        color = _material_color(getattr(visual, "material", None))
        return vertices, faces, None if color is None else np.tile(color, (len(vertices), 1))
    if kind == "face":
        face_colors = _rgba_rows(visual.face_colors, len(faces))
        if face_colors is None:
            return vertices, faces, None
        if (face_colors == face_colors[:1]).all():
            return vertices, faces, np.tile(face_colors[0], (len(vertices), 1))
        corners = np.arange(faces.size).reshape(faces.shape)
        return vertices[faces.reshape(-1)], corners, np.repeat(face_colors, 3, axis=0)
    if kind == "vertex":
        return vertices, faces, _rgba_rows(visual.vertex_colors, len(vertices))
    return vertices, faces, None


def _rgba_rows(colors, count: int) -> np.ndarray | None:
    """``(count, 4)`` uint8 RGBA from what trimesh holds: ``(4,)``/``(3,)`` one colour, or rows of 3 or 4."""
    array = np.asarray(colors)
    if array.ndim == 1 and array.shape[0] in (3, 4):
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] not in (3, 4) or len(array) not in (1, count):
        return None
    if array.shape[1] == 3:
        array = np.concatenate([array, np.full((len(array), 1), 255, dtype=array.dtype)], axis=1)
    return np.ascontiguousarray(np.broadcast_to(array.astype(np.uint8), (count, 4)))


def _material_color(material) -> np.ndarray | None:
    """One RGBA (uint8) for a trimesh material: its colour times its texture image's mean colour."""
    if material is None:
        return None
    factor = getattr(material, "baseColorFactor", None)
    image = getattr(material, "baseColorTexture", None)
    if factor is None and image is None:  # a SimpleMaterial (OBJ .mtl): diffuse and image
        factor, image = getattr(material, "diffuse", None), getattr(material, "image", None)
    if factor is None and image is None:
        return None
    color = np.full(4, 255.0) if factor is None else np.asarray(_rgba_rows(factor, 1)[0], dtype=float)
    if image is not None:
        try:
            pixels = np.asarray(image.convert("RGBA"), dtype=float).reshape(-1, 4)
            color = color * pixels.mean(axis=0) / 255.0
        except Exception:  # an image PIL cannot convert: the material colour alone
            pass
    return np.clip(np.round(color), 0, 255).astype(np.uint8)


def _placed(raw: tuple, origin: np.ndarray, scale: np.ndarray, path: Path) -> MeshData | None:
    """Mesh-file coordinates into the link frame: ``origin @ diag(scale) @ v`` (normals by the inverse
    transpose). None if the result is not finite in float32 (a finite scale such as 1e308 that
    overflows the vertices): nothing non-finite reaches a recording."""
    vertices, triangles, normals, colors, coloured = raw
    R, t = origin[:3, :3], origin[:3, 3]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        placed = ((vertices * scale) @ R.T + t).astype(np.float32)
        turned = (normals / np.where(scale == 0, 1.0, scale)) @ R.T
        turned /= np.maximum(np.linalg.norm(turned, axis=1, keepdims=True), 1e-12)
        turned = turned.astype(np.float32)
    if not (np.isfinite(placed).all() and np.isfinite(turned).all()):
        return None
    if np.prod(scale) < 0:  # a mirroring scale turns the triangles inside out: restore their winding
        triangles = triangles[:, ::-1]
    return MeshData(placed, np.ascontiguousarray(triangles), turned, colors, path, coloured)


def _with_body_frame(robot: Robot, config: RobotConfig) -> Robot:
    """Place the base frame in the operator's body frame (x forward, y left, z up).

    ``R_0B`` (config.base_rotation) takes body directions to the robot's frame 0, whose axes are the
    base link's; so body-from-base is ``R_0B^T``. The translation puts the robot's shoulder (origin of
    the second arm joint's child link at q = 0) at the body-frame origin, where the operator's
    shoulder is.
    """
    rotation = config.base_rotation.T
    zero = robot.forward_kinematics(np.zeros((1, len(robot.joint_names))))[0]
    second = min(1, len(robot.joint_names) - 1)
    shoulder_link = next(k for k, step in enumerate(robot._steps) if step.column == second)
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = -rotation @ zero[shoulder_link, :3, 3]
    return replace(robot, body_from_base=transform)
