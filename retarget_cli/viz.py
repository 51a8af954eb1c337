"""Rerun recordings written in columns from arrays that already exist (the only module importing rerun).

Nothing here computes kinematics or predictions: callers pass poses, joint values and texts, this
module lays them out as entities, sends them with ``send_columns`` in slices of ``SLICE_ROWS`` rows
and embeds a default blueprint. ``retarget --help`` never imports this module (commands import it
inside their bodies).

Recording layout (entity paths; ``<link>``/``<joint>`` are URDF names made path-safe by ``path_part``):

- ``world``: right-handed, z up; axes are the operator's body axes (x forward, y left, z up, see
  ``replay.py`` for the placement of robot and skeleton).
- ``world/operator``: static transform sensor -> world; ``world/operator/skeleton``: ``Points3D``
  per frame (metres, sensor frame) with keypoint ids = index in ``Scene.skeleton_joints``; bones come
  from the ``AnnotationContext`` logged at ``world/operator`` (keypoint connections), so no line
  geometry is stored per frame. Joints missing in a frame are simply absent from that frame's points.
- ``world/robot``: static transform base link -> world. ``world/robot/<track>/<link>``: one
  ``Transform3D`` (translation + quaternion xyzw, link pose in the base frame) per frame, geometry
  (boxes, cylinders, spheres; the URDF's meshes as one ``Mesh3D`` per link, vertices in the link's
  frame) logged once, static, in the link's frame. Track ``final`` (or whatever
  ``Scene.tracks[0]`` is) is solid, the others are translucent ghosts. A link that never moves
  (the base) gets one static transform instead. ``world/robot/ee_trail``: the solid track's
  end-effector position per frame, shown as a trail of the last ``TRAIL_SECONDS`` by the blueprint.
- ``joints/<joint>``: ``Scalars`` (radians) per frame, one value per function in ``Scene.series``
  order (named by ``SeriesLines``); ``joints/<joint>/examples``: the example targets as points at
  the examples' times.
- ``examples``: a ``TextLog`` row per example at its time; ``world/robot/examples``: static markers at
  the example targets' end-effector positions; track ``example`` (if given) is the target pose.
- ``events``: ``TextLog`` rows (clamping, speed). ``summary``: a static markdown ``TextDocument``.

``plot_furniture`` (axes, round ticks, legend for a 2D view used as a plot: rerun draws none) is
shared with ``viz_compare.py`` and ``viz_study.py``. Layouts were checked by looking at headless
screenshots (``benchmarks/screenshots.py``).

Timeline: ``TIMELINE`` (``session_time``), the session's MCAP log time as ``np.datetime64[ns]``.
No automatic ``log_time``/``log_tick`` timelines and no recording properties are written, so the
content is a function of the inputs (rerun's row ids still differ from run to run, so the bytes do).
"""

from __future__ import annotations

import hashlib
import re
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .errors import RetargetError
from .fileio import atomic_output, output_folder
from .robot import rotation_to_quaternion_xyzw

TIMELINE = "session_time"
EE_ENTITY = "world/robot/ee_trail"
TRAIL_SECONDS = 3.0
SLICE_ROWS = 4096
APPLICATION_ID = "retarget"

#: Track colours (RGBA), one meaning each in every view: the solid robot's function (its line in
#: the plots; the solid robot itself keeps its URDF's colours), then the ghosts, drawn as wireframes
#: so that two overlapping robots stay two. Orange is avoided: it is the iiwa's own colour.
TRACK_COLORS: dict[str, tuple[int, int, int, int]] = {
    "final": (235, 235, 235, 255),
    "prior": (40, 200, 230, 200),
    "stepwise": (90, 220, 90, 200),
    "example": (220, 60, 200, 200),
}
EXAMPLE_COLOR = (220, 60, 200, 255)
FLAGGED_COLOR = (230, 40, 40, 255)
SKELETON_COLOR = (150, 150, 150, 255)
DRIVING_ARM_COLOR = (255, 215, 0, 255)  # the operator's arm whose angles drive the robot
#: A joint plot spans at least this share of the joint's range: tracker noise of 0.01 rad must not
#: fill a plot as if it were a large motion.
MIN_PLOT_SHARE = 0.25
MARKER_LABEL_RAISE = 0.12  # m: example labels float this far above their target end effector


@dataclass(frozen=True)
class Geometry:
    """One visual of a link, in the link frame: ``kind`` box|cylinder|sphere|mesh.

    ``size``: box full extents ``(3,)``; cylinder ``(radius, length)`` along its local z; sphere
    ``(radius,)``; mesh ``()``. ``origin`` ``(4, 4)`` pose of the primitive in the link frame
    (identity for a mesh, whose ``mesh`` vertices are already in the link frame: a
    ``robot.MeshData``); ``color`` RGBA 0..255 (the URDF's), or None.
    """

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray
    color: tuple[int, int, int, int] | None = None
    mesh: Any = None  # robot.MeshData for kind "mesh"


@dataclass(frozen=True)
class Track:
    """A robot drawn over time: link poses in the base frame at ``frames`` (indices into Scene.times_ns).

    ``translations`` ``(K, L, 3)`` metres, ``quaternions`` ``(K, L, 4)`` xyzw, ``L = len(Scene.link_names)``.
    """

    name: str
    frames: np.ndarray
    translations: np.ndarray
    quaternions: np.ndarray
    ghost: bool = False


@dataclass(frozen=True)
class JointSeries:
    """Joint values ``(F, n)`` radians of one function over all frames: one line in each joint's plot."""

    name: str
    values: np.ndarray


@dataclass(frozen=True)
class ExampleMarks:
    """The examples: ``frames`` ``(E,)`` indices into Scene.times_ns, ``targets`` ``(E, n)`` radians
    (NaN = joint not named), ``ee_positions`` ``(E, 3)`` target end-effector in the base frame (NaN
    allowed), one text line each, ``flagged`` ``(E,)`` bool (drawn in FLAGGED_COLOR)."""

    frames: np.ndarray
    targets: np.ndarray
    ee_positions: np.ndarray
    texts: tuple[str, ...]
    flagged: np.ndarray
    dropped: np.ndarray | None = None  # (E,) bool: left out of training (logged at level DEBUG)
    numbers: np.ndarray | None = None  # (E,) example numbers for the 3D labels (default 0..E-1)


@dataclass(frozen=True)
class Scene:
    """Everything a replay recording shows; all arrays share the frame axis of ``times_ns`` ``(F,)``."""

    times_ns: np.ndarray
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    geometry: tuple[Geometry, ...]
    tracks: tuple[Track, ...]
    series: tuple[JointSeries, ...]
    robot_pose: tuple[np.ndarray, np.ndarray]  # (R (3,3), t (3,)) base link -> world
    ee_link: int  # index into link_names of the end effector (trace)
    skeleton_joints: tuple[str, ...] = ()
    skeleton_positions: np.ndarray | None = None  # (F, J, 3) metres, sensor frame, NaN = gap
    skeleton_pose: tuple[np.ndarray, np.ndarray] = field(default_factory=lambda: (np.eye(3), np.zeros(3)))
    bones: tuple[tuple[str, str], ...] = ()
    operator_arm: str = ""  # "right"/"left": the skeleton arm driving the robot, drawn in DRIVING_ARM_COLOR
    joint_limits: np.ndarray | None = None  # (n, 2) rad, for the plots' y ranges
    examples: ExampleMarks | None = None
    events: tuple[tuple[int, str, str], ...] = ()  # (frame, level, text)
    summary_markdown: str = ""
    floor_z: float | None = None  # world height of the floor (the operator's feet), for the grid


#: Bones of a tracker skeleton by canonical joint name (drawn where both ends exist).
SKELETON_BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "torso"),
    ("neck", "left_shoulder"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_hand"),
    ("neck", "right_shoulder"), ("right_shoulder", "right_elbow"), ("right_elbow", "right_hand"),
    ("left_shoulder", "right_shoulder"),
    ("torso", "left_hip"), ("torso", "right_hip"), ("left_hip", "right_hip"),
    ("left_hip", "left_knee"), ("left_knee", "left_foot"),
    ("right_hip", "right_knee"), ("right_knee", "right_foot"),
)


# ----------------------------------------------------------------------------- recording plumbing


def path_part(name: str) -> str:
    """A URDF name as one entity-path part: slashes and unusual characters become ``_``."""
    cleaned = re.sub(r"[^A-Za-z0-9_.\-]", "_", name.strip("/"))
    return cleaned or "_"


def layout_application_id(kind: str, *layout: object) -> str:
    """An application id per default layout, e.g. ``retarget-replay-1a2b3c4d``.

    The viewer keeps one active blueprint per application id: with one id for everything, compare.rrd
    opened after run.rrd in the same viewer showed the replay's (empty) views. ``layout`` is what the
    blueprint depends on (joint names, tracks, ...), so recordings that share an id share a layout.
    """
    digest = hashlib.sha256(repr(layout).encode()).hexdigest()[:8]
    return f"{APPLICATION_ID}-{kind}-{digest}"


def recording_id(*parts: str) -> str:
    """A deterministic recording id from the inputs that define the recording."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "retarget:" + "|".join(parts)))


@contextmanager
def open_recording(target: str | Path, recording: str, application_id: str = APPLICATION_ID) -> Iterator[rr.RecordingStream]:
    """A strict-mode recording saved to a temp file beside ``target``, renamed there on success.

    The footer is written by ``disconnect()``, so the file is complete before the rename; on any
    error the temp file is removed and ``target`` is left as it was.
    """
    target = Path(target)
    output_folder(target, "--out", "run.rrd")
    strict = rr.strict_mode()
    rr.set_strict_mode(True)  # otherwise mismatched column lengths only warn and drop data
    try:
        with atomic_output(target) as tmp:
            rec = rr.RecordingStream(application_id, recording_id=recording, send_properties=False)
            rec.set_log_time_enabled(False)
            rec.set_log_tick_enabled(False)
            try:
                rec.save(tmp)
            except Exception as exc:  # rerun raises plain RuntimeErrors for unwritable paths
                raise RetargetError(f"{target}: cannot write recording ({exc})") from exc
            try:
                yield rec
                rec.flush()
            finally:
                rec.disconnect()
    finally:
        rr.set_strict_mode(strict)


def time_column(times_ns: np.ndarray, start_ns: int | None = None) -> rr.TimeColumn:
    """The session's timeline for ``send_columns``, int64 ns (never float seconds).

    With ``start_ns`` (the session's first frame) it is a duration, seconds from the session's
    start, which is what the time axes then read; without, wall-clock timestamps.
    """
    times = np.asarray(times_ns, dtype=np.int64)
    if start_ns is None:
        return rr.TimeColumn(TIMELINE, timestamp=times.astype("datetime64[ns]"))
    return rr.TimeColumn(TIMELINE, duration=(times - np.int64(start_ns)).astype("timedelta64[ns]"))


def _slices(count: int, rows: int = SLICE_ROWS) -> Iterator[slice]:
    for start in range(0, count, rows):
        yield slice(start, min(start + rows, count))


Step = Callable[[rr.RecordingStream], None]


def _columns_steps(entity: str, times_ns: np.ndarray, make: Callable[[slice], Any], count: int,
                   start_ns: int | None = None) -> list[Step]:
    """One step per slice of rows: ``make(slice)`` returns the component columns of those rows."""
    def step(sl: slice) -> Step:
        return lambda rec: rec.send_columns(entity, indexes=[time_column(times_ns[sl], start_ns)], columns=make(sl))
    return [step(sl) for sl in _slices(count)]


# ----------------------------------------------------------------------------- 2D plot furniture


AXIS_COLOR = (170, 170, 170, 255)


@dataclass(frozen=True)
class PlotFurniture:
    """Axes, ticks and a legend for a 2D view used as a plot (rerun's 2D views draw no axes).

    Everything is in data coordinates with y UP; the caller logs ``(x, -y)`` (2D views have y down,
    CONVENTIONS 5). ``strips``: axis lines and tick marks; ``text_positions``/``texts``: tick values
    and axis titles, then the legend names (the last ``len(legend_colors)``, drawn as labels in those
    colours: a label sits centred just below its point); ``legend_strips`` is empty (a line beside a
    centred label ends up under it).
    """

    strips: list[np.ndarray]
    legend_strips: list[np.ndarray]
    legend_colors: list[tuple[int, int, int, int]]
    text_positions: np.ndarray  # (K, 2)
    texts: list[str]


def nice_ticks(lo: float, hi: float, count: int = 5) -> np.ndarray:
    """Round tick values (steps of 1, 2 or 5 x 10^k) inside ``[lo, hi]``, about ``count`` of them."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return np.array([lo]) if np.isfinite(lo) else np.zeros(0)
    raw = (hi - lo) / max(1, count)
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw)
    ticks = np.arange(np.ceil(lo / step) * step, hi + 1e-9 * step, step)
    return np.round(ticks / step) * step + 0.0  # no -0.30000000000000004, no -0


def plot_furniture(
    x_range: tuple[float, float], y_range: tuple[float, float], x_title: str, y_title: str,
    legend: Sequence[tuple[str, tuple[int, int, int, int]]] = (), y_ticks: np.ndarray | None = None,
    y_tick_labels: Sequence[str] | None = None, x_ticks: np.ndarray | None = None,
    x_tick_labels: Sequence[str] | None = None,
) -> PlotFurniture:
    """Axes along the bottom and left of the box ``x_range`` x ``y_range``, ticks at round values
    (or at ``x_ticks``/``y_ticks`` named by the given labels, for a plot drawn rescaled), the titles
    at the ends of the axes and the legend entries stacked to the right of the box."""
    x0, x1 = float(x_range[0]), float(x_range[1])
    y0, y1 = float(y_range[0]), float(y_range[1])
    w = x1 - x0 if x1 > x0 else 1.0
    h = y1 - y0 if y1 > y0 else 1.0
    strips = [np.array([[x0, y0], [x1, y0]]), np.array([[x0, y0], [x0, y1]])]
    positions: list[tuple[float, float]] = []
    texts: list[str] = []
    xt = nice_ticks(x0, x1) if x_ticks is None else np.asarray(x_ticks, dtype=float)
    xlabels = [f"{x:g}" for x in xt] if x_tick_labels is None else list(x_tick_labels)
    for x, label in zip(xt, xlabels):
        strips.append(np.array([[x, y0], [x, y0 - 0.02 * h]]))
        positions.append((x, y0 - 0.03 * h))
        texts.append(label)
    yt = nice_ticks(y0, y1) if y_ticks is None else np.asarray(y_ticks, dtype=float)
    ylabels = [f"{y:g}" for y in yt] if y_tick_labels is None else list(y_tick_labels)
    for y, label in zip(yt, ylabels):
        strips.append(np.array([[x0, y], [x0 - 0.015 * w, y]]))
        positions.append((x0 - 0.06 * w, y + 0.02 * h))
        texts.append(label)
    positions += [(x0 + 0.5 * w, y0 - 0.11 * h), (x0, y1 + 0.08 * h)]
    texts += [x_title, y_title]
    if legend:  # an unlabelled point past the legend: views fit points, not their labels' extents
        positions.append((x1 + 0.5 * w, y0))
        texts.append("")
    legend_strips: list[np.ndarray] = []
    for k, (name, _) in enumerate(legend):
        positions.append((x1 + 0.2 * w, y1 - k * 0.12 * h))
        texts.append(name)
    return PlotFurniture(strips, legend_strips, [c for _, c in legend],
                         np.array(positions, dtype=float).reshape(-1, 2), texts)


def furniture_archetypes(f: PlotFurniture) -> tuple[Any, Any, Any]:
    """(axes LineStrips2D, ticks Points2D, legend Points2D) of static furniture, y flipped for a 2D view."""
    flip = np.array([1.0, -1.0])
    k = len(f.texts) - len(f.legend_colors)
    axes = rr.LineStrips2D([s * flip for s in f.strips], colors=[AXIS_COLOR], radii=[rr.Radius.ui_points(0.75)])
    ticks = rr.Points2D(f.text_positions[:k] * flip, radii=[rr.Radius.ui_points(0.1)], colors=[AXIS_COLOR],
                        labels=f.texts[:k], show_labels=True)
    legend = rr.Points2D(f.text_positions[k:] * flip, radii=[rr.Radius.ui_points(0.1)],
                         colors=f.legend_colors or [AXIS_COLOR], labels=f.texts[k:], show_labels=True)
    return axes, ticks, legend


# ----------------------------------------------------------------------------- robot


def _quaternion_of(matrix: np.ndarray) -> np.ndarray:
    return rotation_to_quaternion_xyzw(np.asarray(matrix, dtype=float)[:3, :3])


def geometry_archetypes(parts: Sequence[Geometry], color: tuple[int, int, int, int], ghost: bool) -> list[Any]:
    """Boxes3D / Cylinders3D / Ellipsoids3D batches for one link's primitives."""
    def colors(items: Sequence[Geometry]) -> list[tuple[int, int, int, int]]:
        if ghost or any(g.color is None for g in items):
            return [color] * len(items)
        return [tuple(g.color) for g in items]  # type: ignore[misc]

    out: list[Any] = []
    # Ghosts as wireframes: a translucent solid over the solid robot blended into one smear.
    fill = "majorwireframe" if ghost else "solid"
    by_kind = {kind: [g for g in parts if g.kind == kind] for kind in ("box", "cylinder", "sphere")}
    if by_kind["box"]:
        items = by_kind["box"]
        out.append(rr.Boxes3D(
            half_sizes=[np.asarray(g.size) / 2 for g in items], centers=[g.origin[:3, 3] for g in items],
            quaternions=[_quaternion_of(g.origin) for g in items], colors=colors(items), fill_mode=fill,
        ))
    if by_kind["cylinder"]:
        items = by_kind["cylinder"]
        out.append(rr.Cylinders3D(
            radii=[g.size[0] for g in items], lengths=[g.size[1] for g in items],
            centers=[g.origin[:3, 3] for g in items], quaternions=[_quaternion_of(g.origin) for g in items],
            colors=colors(items), fill_mode=fill,
        ))
    if by_kind["sphere"]:
        items = by_kind["sphere"]
        out.append(rr.Ellipsoids3D(
            half_sizes=[[g.size[0]] * 3 for g in items], centers=[g.origin[:3, 3] for g in items],
            colors=colors(items), fill_mode=fill,
        ))
    meshes = [g for g in parts if g.kind == "mesh" and g.mesh is not None]
    if meshes:
        out.append(mesh_archetype(meshes, color, ghost))
    return out


def mesh_archetype(parts: Sequence[Geometry], color: tuple[int, int, int, int], ghost: bool) -> Any:
    """One ``Mesh3D`` holding all of a link's meshes (one entity holds one mesh), link frame.

    Colour: a ghost is its track's colour; otherwise, as RViz draws a URDF, the mesh file's own
    colours (``robot.part_colors``: per vertex, per face, one per part or a material's), and
    where a part of the file has none, the URDF's colour of the visual, else the track's colour.
    One colour for the whole link goes in ``albedo_factor``; several become vertex colours.
    """
    offsets = np.cumsum([0] + [len(g.mesh.vertices) for g in parts])
    vertices = np.concatenate([g.mesh.vertices for g in parts])
    triangles = np.concatenate([g.mesh.triangles + np.uint32(offset) for g, offset in zip(parts, offsets)])
    normals = None if any(g.mesh.normals is None for g in parts) else np.concatenate([g.mesh.normals for g in parts])

    def part_colors(g: Geometry) -> np.ndarray:
        count = len(g.mesh.vertices)
        fallback = np.broadcast_to(np.asarray(color if ghost or g.color is None else g.color, dtype=np.uint8), (count, 4))
        own = None if ghost else getattr(g.mesh, "vertex_colors", None)
        if own is None:
            return fallback
        colored = getattr(g.mesh, "vertex_colored", None)
        own = np.asarray(own, dtype=np.uint8).reshape(count, 4)
        return own if colored is None else np.where(np.asarray(colored)[:, None], own, fallback)

    per_vertex = np.concatenate([part_colors(g) for g in parts])
    if np.all(per_vertex == per_vertex[:1]):
        return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, vertex_normals=normals,
                         albedo_factor=tuple(int(c) for c in per_vertex[0]))
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, vertex_normals=normals,
                     vertex_colors=per_vertex)


def _track_steps(scene: Scene, track: Track) -> list[Step]:
    base = f"world/robot/{path_part(track.name)}"
    color = TRACK_COLORS.get(track.name, (150, 150, 150, 200 if track.ghost else 255))
    if not track.ghost:
        color = color[:3] + (255,)
    start = _start(scene)
    # A track that starts late (the example target, from the first example on) shows its geometry
    # from its first pose: drawn from the start, its links sat unposed in a blob at the base.
    appears = None if len(track.frames) == 0 or track.frames[0] == 0 else int(scene.times_ns[track.frames[0]])
    steps: list[Step] = []
    for li, link in enumerate(scene.link_names):
        entity = f"{base}/{path_part(link)}"
        parts = [g for g in scene.geometry if g.link == link]
        archetypes = geometry_archetypes(parts, color, track.ghost)
        if archetypes:
            steps.append(lambda rec, e=entity, a=archetypes: _log_from(rec, e, a, appears, start))
        translations, quaternions = track.translations[:, li], track.quaternions[:, li]
        if _constant(translations) and _constant(quaternions):  # e.g. the base link: one static row
            steps.append(lambda rec, e=entity, t=translations[0], q=quaternions[0]: rec.log(
                e, rr.Transform3D(translation=t, quaternion=q), static=True))
            continue
        steps += _columns_steps(
            entity, scene.times_ns[track.frames],
            lambda sl, t=translations, q=quaternions: rr.Transform3D.columns(translation=t[sl], quaternion=q[sl]),
            len(track.frames), start,
        )
    return steps


def _start(scene: Scene) -> int | None:
    """The session's first frame time (ns): the origin of the recording's time axis."""
    return int(scene.times_ns[0]) if len(scene.times_ns) else None


def _log_from(rec: rr.RecordingStream, entity: str, archetypes: Sequence[Any], time_ns: int | None,
              start_ns: int | None) -> None:
    """Log ``archetypes`` statically, or from ``time_ns`` on when given."""
    if time_ns is None:
        for archetype in archetypes:
            rec.log(entity, archetype, static=True)
        return
    rec.set_time(TIMELINE, duration=np.timedelta64(time_ns - (start_ns or 0), "ns"))
    for archetype in archetypes:
        rec.log(entity, archetype)
    rec.reset_time()


def _constant(values: np.ndarray) -> bool:
    """Whether every row equals the first (rows ``(K, ...)``); a link that never moves is logged once."""
    return len(values) > 0 and bool(np.all(values == values[:1]))


def _robot_static_steps(scene: Scene) -> list[Step]:
    R, t = scene.robot_pose

    def step(rec: rr.RecordingStream) -> None:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/robot", rr.Transform3D(translation=t, mat3x3=R), static=True)

    return [step]


def _ee_steps(scene: Scene) -> list[Step]:
    """The solid robot's end effector as one point per frame; the blueprint shows the last
    ``TRAIL_SECONDS`` of them as a trail (a whole-session path is an unreadable tangle)."""
    if not scene.tracks:
        return []
    solid = scene.tracks[0]
    points = solid.translations[:, scene.ee_link, :]

    def style(rec: rr.RecordingStream) -> None:
        rec.log(EE_ENTITY, rr.Points3D.from_fields(radii=0.006, colors=[TRACK_COLORS["final"][:3] + (200,)]),
                static=True)

    return [style] + _columns_steps(
        EE_ENTITY, scene.times_ns[solid.frames], lambda sl: rr.Points3D.columns(positions=points[sl]), len(solid.frames),
        _start(scene))


# ----------------------------------------------------------------------------- skeleton


def _skeleton_steps(scene: Scene) -> list[Step]:
    positions = scene.skeleton_positions
    if positions is None or positions.size == 0:
        return []
    names = scene.skeleton_joints
    index = {name: i for i, name in enumerate(names)}
    bones = [(index[a], index[b]) for a, b in (scene.bones or SKELETON_BONES) if a in index and b in index]
    R, t = scene.skeleton_pose
    present = np.all(np.isfinite(positions), axis=2)  # (F, J)
    counts = present.sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    flat_positions = positions[present]  # row-major: frame by frame, joints in order
    flat_ids = np.broadcast_to(np.arange(len(names)), present.shape)[present]

    def static(rec: rr.RecordingStream) -> None:
        rec.log("world/operator", rr.Transform3D(translation=t, mat3x3=R), static=True)
        driving = {f"{scene.operator_arm}_{part}" for part in ("shoulder", "elbow", "hand")} if scene.operator_arm else set()
        rec.log("world/operator", rr.AnnotationContext([rr.ClassDescription(
            info=rr.AnnotationInfo(id=0, label="operator", color=SKELETON_COLOR),
            keypoint_annotations=[rr.AnnotationInfo(id=i, label=n, color=DRIVING_ARM_COLOR if n in driving else None)
                                  for i, n in enumerate(names)],
            keypoint_connections=bones,
        )]), static=True)
        # Joint names show on hover; drawn on every point they hide the skeleton.
        rec.log("world/operator/skeleton", rr.Points3D.from_fields(radii=0.025, class_ids=[0], show_labels=False),
                static=True)

    def make(sl: slice) -> Any:
        lo, hi = offsets[sl.start], offsets[sl.stop]
        return rr.Points3D.columns(
            positions=flat_positions[lo:hi], keypoint_ids=flat_ids[lo:hi],
        ).partition(counts[sl])

    return [static] + _columns_steps("world/operator/skeleton", scene.times_ns, make, len(scene.times_ns),
                                     _start(scene))


# ----------------------------------------------------------------------------- plots, examples, events


def _series_steps(scene: Scene) -> list[Step]:
    """One entity per joint holding every function's value in one row (one line each in its plot).

    Several scalars per row instead of one entity per (joint, function): a third of the rows to store.
    """
    if not scene.series:
        return []
    names = [s.name for s in scene.series]
    colors = [TRACK_COLORS.get(n, (150, 150, 150, 255))[:3] + (255,) for n in names]
    steps: list[Step] = []
    for j, joint in enumerate(scene.joint_names):
        entity = f"joints/{path_part(joint)}"
        values = np.stack([s.values[:, j] for s in scene.series], axis=1)  # (F, functions)
        steps.append(lambda rec, e=entity: rec.log(
            e, rr.SeriesLines(names=names, colors=colors, widths=[1.5] * len(names)), static=True))
        steps += _columns_steps(
            entity, scene.times_ns, lambda sl, v=values: rr.Scalars.columns(scalars=v[sl]), len(scene.times_ns),
            _start(scene))
    return steps


def _example_steps(scene: Scene) -> list[Step]:
    ex = scene.examples
    if ex is None or len(ex.frames) == 0:
        return []
    times = scene.times_ns[ex.frames]
    numbers = np.arange(len(ex.frames)) if ex.numbers is None else np.asarray(ex.numbers)
    colors = np.where(ex.flagged[:, None], FLAGGED_COLOR, EXAMPLE_COLOR).astype(np.uint8)
    steps: list[Step] = []
    for j, joint in enumerate(scene.joint_names):
        named = np.isfinite(ex.targets[:, j])
        if not named.any():
            continue
        entity = f"joints/{path_part(joint)}/examples"
        steps.append(lambda rec, e=entity: rec.log(
            e, rr.SeriesPoints(names=["example"], colors=[EXAMPLE_COLOR], markers=["diamond"], marker_sizes=[6.0]),
            static=True))
        values = ex.targets[named, j]
        steps.append(lambda rec, e=entity, t=times[named], v=values: rec.send_columns(
            e, indexes=[time_column(t, _start(scene))], columns=rr.Scalars.columns(scalars=v)))

    def texts(rec: rr.RecordingStream) -> None:
        rec.send_columns("examples", indexes=[time_column(times, _start(scene))], columns=rr.TextLog.columns(
            text=list(ex.texts), level=_levels(ex), color=colors))
        finite = np.all(np.isfinite(ex.ee_positions), axis=1)
        if finite.any():
            # A small dot at each target end effector, its label raised above it on a thin stem:
            # labelled at the target itself, the numbers sat on the arm whenever it reached one.
            points = ex.ee_positions[finite]
            raised = points + np.array([0.0, 0.0, MARKER_LABEL_RAISE])
            rec.log("world/robot/examples", rr.Points3D(points, colors=colors[finite], radii=0.012), static=True)
            rec.log("world/robot/examples/labels", rr.Points3D(
                raised, colors=colors[finite], radii=0.004, labels=[f"#{n}" for n in numbers[finite]],
                show_labels=True), static=True)
            rec.log("world/robot/examples/stems", rr.LineStrips3D(
                np.stack([points, raised], axis=1), colors=colors[finite], radii=0.0015), static=True)

    return steps + [texts]


def _levels(ex: ExampleMarks) -> list[str]:
    dropped = np.zeros(len(ex.frames), dtype=bool) if ex.dropped is None else ex.dropped
    return ["WARN" if f else "DEBUG" if d else "INFO" for f, d in zip(ex.flagged.tolist(), dropped.tolist())]


def _event_steps(scene: Scene) -> list[Step]:
    if not scene.events:
        return []
    frames = np.array([e[0] for e in scene.events], dtype=np.int64)
    order = np.argsort(frames, kind="stable")

    def step(rec: rr.RecordingStream) -> None:
        rec.send_columns("events", indexes=[time_column(scene.times_ns[frames[order]], _start(scene))],
                         columns=rr.TextLog.columns(
            text=[scene.events[i][2] for i in order], level=[scene.events[i][1] for i in order]))

    return [step]


def _summary_steps(scene: Scene) -> list[Step]:
    if not scene.summary_markdown:
        return []
    return [lambda rec: rec.log("summary", rr.TextDocument(scene.summary_markdown, media_type="text/markdown"), static=True)]


# ----------------------------------------------------------------------------- from a replay


def geometry_from_visuals(visuals: Iterable[Any]) -> tuple[tuple[Geometry, ...], tuple[str, ...]]:
    """``robot.Visual`` items (shape, size, origin, rgba 0..1) as Geometry; meshes that were read
    (``mesh_data``, see ``robot.load_visuals``) are drawn, meshes not read are skipped with a note."""
    out: list[Geometry] = []
    skipped: list[str] = []
    for v in visuals:
        color = None if v.rgba is None else tuple(int(round(255 * c)) for c in np.clip(v.rgba, 0, 1))
        if v.shape == "mesh" and getattr(v, "mesh_data", None) is not None:
            out.append(Geometry(v.link, "mesh", (), np.eye(4), color, v.mesh_data))  # type: ignore[arg-type]
            continue
        if v.shape not in ("box", "cylinder", "sphere"):
            skipped.append(v.link)
            continue
        out.append(Geometry(v.link, v.shape, tuple(v.size), np.asarray(v.origin, dtype=float), color))  # type: ignore[arg-type]
    notes = (f"mesh visuals not drawn (links {', '.join(sorted(set(skipped)))}): replay draws boxes, cylinders "
             "and spheres",) if skipped else ()
    return tuple(out), notes


def replay_scene(
    replay: Any,
    link_names: Sequence[str],
    ee_link: int,
    robot_pose: tuple[np.ndarray, np.ndarray],
    geometry: Sequence[Geometry],
    skeleton_joints: Sequence[str] = (),
    skeleton_positions: np.ndarray | None = None,
    skeleton_pose: tuple[np.ndarray, np.ndarray] = (np.eye(3), np.zeros(3)),
    summary_markdown: str = "",
    floor_z: float | None = None,
    operator_arm: str = "",
) -> Scene:
    """A Scene from a ``replay.Replay``: the primary trajectory solid, the others and the examples as ghosts.

    Joint plots show each function's own value (``Trajectory.raw``: NaN in tracking gaps, unclamped),
    the robots show what was commanded (gaps held, clamped).
    """
    plan = replay.plan
    frames = np.arange(len(plan.times_ns))
    tracks = [Track(name, frames, *replay.poses[name], ghost=name != plan.primary) for name in replay.poses]
    view = replay.examples
    if len(view.numbers):
        tracks.append(Track("example", view.frames, *replay.example_poses, ghost=True))
    marks = ExampleMarks(
        frames=view.frames, targets=view.targets,
        ee_positions=replay.example_poses[0][:, ee_link] if len(view.numbers) else np.zeros((0, 3)),
        texts=view.texts, flagged=view.flagged, dropped=view.dropped, numbers=view.numbers,
    )
    return Scene(
        times_ns=plan.times_ns, joint_names=plan.joint_names, link_names=tuple(link_names),
        geometry=tuple(geometry), tracks=tuple(tracks),
        series=tuple(JointSeries(name, t.raw) for name, t in plan.trajectories.items()),
        robot_pose=robot_pose, ee_link=ee_link, skeleton_joints=tuple(skeleton_joints),
        skeleton_positions=skeleton_positions, skeleton_pose=skeleton_pose, examples=marks,
        events=replay.events, summary_markdown=summary_markdown, floor_z=floor_z, operator_arm=operator_arm,
        joint_limits=np.asarray(plan.limits, dtype=float),
    )


# ----------------------------------------------------------------------------- blueprint and entry point


def _spatial_view(scene: Scene) -> rrb.Spatial3DView:
    """Both figures seen from in front (world +x, where the operator faces), z up, grid on the floor.

    The camera looks at the middle of the pair (robot shoulder at the origin, operator shoulder
    ``side`` metres along +y) from far enough in front that both whole figures fit: checked with
    ``benchmarks/screenshots.py`` (skeleton of about 1.8 m with the robot's 0.9 m arm beside it).
    """
    side = float(scene.skeleton_pose[1][1]) if scene.skeleton_positions is not None else 0.0
    floor = -1.4 if scene.floor_z is None else float(scene.floor_z)
    middle = [0.0, 0.5 * side, 0.5 * (floor + 0.4)]  # halfway between the feet and the head
    # Plane3D(normal, d) is the plane normal . x = d (checked in the viewer).
    grid = rrb.LineGrid3D(visible=True, spacing=0.5) if scene.floor_z is None else rrb.LineGrid3D(
        visible=True, spacing=0.5, plane=rr.components.Plane3D((0.0, 0.0, 1.0), scene.floor_z))
    trail = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-TRAIL_SECONDS),
        end=rrb.TimeRangeBoundary.cursor_relative()))
    # Seen from in front, a little to the robot's side and above, so that the robot's arm (which
    # reaches toward the operator's front, i.e. toward a camera straight ahead) shows in profile
    # rather than edge-on, and both figures fill the view (checked with benchmarks/screenshots.py).
    distance = 1.4 + 0.35 * abs(side)
    look = [0.0, 0.45 * side, middle[2] + 0.25]
    return rrb.Spatial3DView(
        origin="world", name=_spatial_title(scene),
        line_grid=grid, overrides={EE_ENTITY: trail},
        eye_controls=rrb.EyeControls3D(position=[distance, look[1] - 0.55 * distance * np.sign(side or 1.0), look[2] + 0.55],
                                       look_target=look, eye_up=[0.0, 0.0, 1.0]),
    )


#: Colour names of TRACK_COLORS for view titles.
COLOR_NAMES = {"final": "white", "prior": "cyan", "stepwise": "green", "example": "magenta"}


def _spatial_title(scene: Scene) -> str:
    """Names what the 3D view draws: the solid robot in its model's colours, each ghost's colour,
    and the operator's arm that drives the robot."""
    ghosts = [f"{COLOR_NAMES.get(t.name, 'grey')} {t.name if t.name != 'example' else 'example target'}"
              for t in scene.tracks if t.ghost]
    solid = scene.tracks[0].name if scene.tracks else "robot"
    arm = f"; yellow: the {scene.operator_arm} arm driving it" if scene.operator_arm else ""
    return (f"operator (grey{arm}) and robot ({solid} solid" + "".join(f", {g} wireframe" for g in ghosts)
            + "; magenta dots: example targets)")


def plot_range(values: np.ndarray, limits: np.ndarray | None) -> tuple[float, float] | None:
    """A joint plot's y range: the data's, widened about its middle to at least ``MIN_PLOT_SHARE``
    of the joint's range (plus a 5 % margin); None (auto) without finite data."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo
    if limits is not None and np.all(np.isfinite(limits)):
        span = max(span, MIN_PLOT_SHARE * float(limits[1] - limits[0]))
    span = max(span, 1e-3) * 1.05
    middle = 0.5 * (lo + hi)
    return middle - 0.5 * span, middle + 0.5 * span


def _joint_plot(scene: Scene, j: int, joint: str) -> rrb.TimeSeriesView:
    values = [s.values[:, j] for s in scene.series]
    if scene.examples is not None and len(scene.examples.frames):
        values.append(scene.examples.targets[:, j])
    limits = None if scene.joint_limits is None else scene.joint_limits[j]
    y = plot_range(np.concatenate(values) if values else np.zeros(0), limits)
    # No legend: every plot draws the same functions in the same colours, named in the 3D view's
    # title and the summary; a legend covered the curves.
    return rrb.TimeSeriesView(
        origin=f"joints/{path_part(joint)}", name=f"{joint} (rad)",
        plot_legend=rrb.PlotLegend(visible=False),
        axis_y=rrb.ScalarAxis(range=y, zoom_lock=False) if y is not None else None,
    )


def _text_log(origin: str, name: str, level: bool = True) -> rrb.TextLogView:
    """A text log showing only what a reader needs: each row's text already names its time and example."""
    kinds = [rrb.components.TextLogColumn("loglevel", visible=level), rrb.components.TextLogColumn("body")]
    return rrb.TextLogView(origin=origin, name=name, columns=rrb.TextLogColumns(
        timeline_columns=[rrb.components.TimelineColumn(TIMELINE, visible=False)], text_log_columns=kinds))


def replay_blueprint(scene: Scene) -> rrb.Blueprint:
    """3D view (skeleton + robots) over the joint plots; examples, events and summary beside.

    Every plot shows the same functions in the same colours, so only the first carries the legend
    (in the others it would cover the curves); side panels start collapsed so the views get the room.
    """
    plots = [_joint_plot(scene, k, j) for k, j in enumerate(scene.joint_names)]
    left = rrb.Vertical(
        _spatial_view(scene),
        rrb.Grid(*plots, grid_columns=min(4, max(1, len(plots)))),
        row_shares=[3, 2],
    )
    right = rrb.Vertical(
        _text_log("examples", "examples: number, time, target per joint (rad); red = flagged by the audit"),
        _text_log("events", "events (clamping, speed)"),
        rrb.TextDocumentView(origin="summary", name="summary"),
        row_shares=[2, 1.5, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2.4, 1]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
    )


def scene_steps(scene: Scene) -> list[Step]:
    """The recording as a list of small steps (each one slice of one entity), for a progress bar."""
    steps = _robot_static_steps(scene) + _summary_steps(scene)
    steps += _skeleton_steps(scene)
    for track in scene.tracks:
        steps += _track_steps(scene, track)
    steps += _ee_steps(scene) + _series_steps(scene) + _example_steps(scene) + _event_steps(scene)
    return steps


def write_replay(
    target: str | Path,
    scene: Scene,
    recording: str,
    progress: Callable[[Iterable[Step], int], Iterable[Step]] | None = None,
) -> None:
    """Write ``scene`` to ``target`` (.rrd) atomically, with the default blueprint embedded."""
    steps = scene_steps(scene)
    side = float(scene.skeleton_pose[1][1]) if scene.skeleton_positions is not None else 0.0
    app = layout_application_id("replay", scene.joint_names, [(t.name, t.ghost) for t in scene.tracks],
                                round(side, 3), scene.floor_z is None or round(float(scene.floor_z), 3))
    with open_recording(target, recording, app) as rec:
        rec.send_blueprint(replay_blueprint(scene))
        for step in progress(steps, len(steps)) if progress else steps:
            step(rec)
