"""Robot configs: schema, validation with named errors, and lookup by name in ``configs/``.

A robot is one URDF plus one YAML in ``configs/`` (``configs/<name>.yaml``); adding one needs no
Python edit. A YAML may ``extends: <other config>`` and override keys (deep merge), which is how
presets such as ``herb_unnatural`` are written. Everything is validated once, here, on load;
downstream code trusts a ``RobotConfig``.

Guarantees of a loaded ``RobotConfig``:
- ``arm_joints``: the arm's URDF joint names in chain order (length ``n``).
- ``base_rotation`` (``R_0B``): 3x3 proper rotation taking the operator's body frame
  (x forward, y left, z up) to the robot's DH frame 0 (CONVENTIONS section 3).
- every prior: ``matrix`` ``(n, 4)`` over ``OPERATOR_ANGLES`` and ``bias`` ``(n,)`` radians.
- kernel defaults validated (positive widths/curvature, learning rate in (0, 1], ...).
- ``urdf``: an existing file, a URDF or a xacro (``is_xacro_file``; ``robot.urdf_text`` expands it
  with ``xacro_args``, text values by name).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from .errors import RetargetError, clipped, short_repr
from .fileio import sha256_of_file
from .numbers import ms_to_ns
from .safe_yaml import CONFIG_LIMITS, load_yaml

SCHEMA_VERSION = 1

#: The operator's arm angles, in order: WAM-spherical q1..q4 of CONVENTIONS section 3.
OPERATOR_ANGLES: tuple[str, ...] = ("shoulder_yaw", "shoulder_pitch", "upper_arm_twist", "elbow")

DEFAULT_CONFIG = "herb"
KERNEL_POLICIES = ("fixed-width", "fixed-curvature")
PER_JOINT_MODES = ("vector", "per-joint")

_BODY_AXES = {
    "forward": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
}


@dataclass(frozen=True)
class PriorSpec:
    """A linear prior ``q = matrix @ x + bias`` over ``OPERATOR_ANGLES`` (radians)."""

    name: str
    description: str
    matrix: np.ndarray  # (n_joints, 4)
    bias: np.ndarray  # (n_joints,)


@dataclass(frozen=True)
class KernelDefaults:
    """Defaults of the offset learner (CONVENTIONS section 1); CLI options override them."""

    policy: str = "fixed-curvature"
    width: float = 4.0  # inverse squared length w = 1/sigma^2, in 1/rad^2
    curvature: float = 2.0  # c, rad/rad^2
    max_width: float = 1.0e4
    min_width: float | None = None
    per_joint: str = "vector"
    learning_rate: float = 1.0
    regularization: float = 0.0
    budget: int | None = None


@dataclass(frozen=True)
class SessionDefaults:
    """How sessions for this robot are read."""

    skeleton_topic: str | None = None  # None: found by schema
    example_topic: str | None = None
    example_tolerance_ms: float = 20.0  # nearest skeleton frame accepted for an example
    min_confidence: float = 0.5
    frame_window_ms: float = 10.0  # skeleton messages this close to a frame's first one join it (0: equal log times)
    #: A joint map (``logs/joint_map.py``): a YAML file beside the config, or the mapping inline; kept as
    #: ``(tracker joint, clip joint or None)`` pairs. ``--joint-map`` replaces it.
    joint_map: tuple[tuple[str, str | None], ...] | None = None


@dataclass(frozen=True)
class RobotConfig:
    """A validated robot config; see the module docstring for the invariants."""

    name: str
    path: Path
    sha256: str
    description: str
    urdf: Path
    base_link: str
    end_effector_link: str
    arm_joints: tuple[str, ...]
    operator_arm: str  # "right" or "left": which of the operator's arms drives this arm
    base_rotation: np.ndarray  # R_0B, (3, 3)
    angle_offsets: np.ndarray  # (4,) added to the raw decomposition, radians
    priors: dict[str, PriorSpec]
    default_prior: str
    kernel: KernelDefaults
    max_joint_speed: float  # rad/s; replay reports faster jumps between frames
    session: SessionDefaults = field(default_factory=SessionDefaults)
    #: ``(NAME, VALUE)`` pairs, sorted by name, for a xacro ``urdf``: the config's ``xacro_args`` with
    #: the command's ``--xacro-arg NAME:=VALUE`` over them (``robot.urdf_text`` expands with them).
    xacro_args: tuple[tuple[str, str], ...] = ()
    # rad/s^2; `retarget export` keeps every joint's acceleration within it (None: not limited)
    max_joint_acceleration: float | None = None

    def prior(self, name: str) -> PriorSpec:
        if name not in self.priors:
            raise RetargetError(
                f"{self.path}: no prior named {short_repr(name)}; valid: {', '.join(sorted(self.priors))}"
            )
        return self.priors[name]

    def joint_index(self, name: str) -> int:
        """Index of a robot joint by URDF name; a leading '/' is optional on either side."""
        for i, joint in enumerate(self.arm_joints):
            if joint == name or joint.lstrip("/") == name.lstrip("/"):
                return i
        raise RetargetError(
            f"robot {short_repr(self.name)} has no joint {short_repr(name)}; valid: {', '.join(self.arm_joints)}"
        )


# ----------------------------------------------------------------------------- lookup


def bundled_data_dir(name: str) -> Path:
    """A data folder shipped with the package (``configs``, ``sample_logs``).

    Installed (``pip install .``), pyproject puts it inside the package, beside this module, as
    ``retarget_cli/<name>``; in a checkout or an editable install it is the repository's top-level
    ``<name>/``. The package's own folder is looked at first: next to an installed package sits
    site-packages, where another distribution's ``configs/`` may live. (``importlib.resources``
    does not help here: a data folder without ``__init__.py`` is a namespace package, whose
    ``files()`` is a ``MultiplexedPath`` whose ``str()`` is not a path.)
    """
    here = Path(__file__).resolve().parent
    installed = here / name
    return installed if installed.is_dir() else here.parent / name


def bundled_config_dir() -> Path:
    """The ``configs/`` folder shipped with the package (also the repository's ``configs/``)."""
    return bundled_data_dir("configs")


#: Folders (separated by os.pathsep) searched for configs by name before ./configs and the bundled ones.
CONFIG_PATH_ENV = "RETARGET_CONFIG_PATH"


def config_search_path() -> tuple[Path, ...]:
    """Where a config given by name is looked for, in order: the folders of ``RETARGET_CONFIG_PATH``,
    then ``./configs``, then the bundled ``configs/``."""
    folders = [Path(p) for p in os.environ.get(CONFIG_PATH_ENV, "").split(os.pathsep) if p]
    return (*folders, Path("configs"), bundled_config_dir())


def available_configs() -> list[str]:
    """Config names found on ``config_search_path()`` (each name once), sorted."""
    names = {p.stem for folder in config_search_path() for p in _yaml_files(folder)}
    return sorted(names)


def _yaml_files(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.glob("*.y*ml") if p.suffix in (".yaml", ".yml") and p.is_file())
    except OSError:
        return []


def available_text() -> str:
    """``available: ...`` for error messages: every config name (where it comes from, if not bundled)
    and the search path, in order."""
    bundled = bundled_config_dir().resolve()
    seen: dict[str, str] = {}
    for folder in config_search_path():
        for path in _yaml_files(folder):
            seen.setdefault(path.stem, "" if _same_folder(folder, bundled) else f" ({folder})")
    env = os.environ.get(CONFIG_PATH_ENV)
    searched = [f"${CONFIG_PATH_ENV} {env}" if env else f"${CONFIG_PATH_ENV} (not set)", "./configs", f"bundled {bundled}"]
    names = ", ".join(f"{name}{where}" for name, where in sorted(seen.items())) or "(none)"
    return f"available: {names}; search path: {', then '.join(searched)}"


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def find_config(name_or_path: str | Path) -> Path:
    """Resolve a config given by path (with or without ``.yaml``) or by name on ``config_search_path()``.

    A path (it names an existing ``.yaml``/``.yml`` file, or ``PATH.yaml`` exists) wins over a name;
    a name is looked for as ``NAME.yaml`` (then ``NAME.yml``) in each folder of the search path.
    The error says what was looked for and lists what is available.
    """
    text = str(name_or_path)
    candidate = Path(text)
    tried = []
    if candidate.suffix in (".yaml", ".yml"):
        tried.append(candidate)
    else:
        tried += [Path(text + ".yaml"), Path(text + ".yml")]
    for path in tried:
        if path.is_file():
            return path.resolve()
    named_file = candidate.suffix not in ("", ".yaml", ".yml") or "/" in text or os.sep in text  # not a bare name
    kind = robot_description_kind(candidate) if named_file and candidate.is_file() else None
    if kind is not None:
        raise RetargetError(
            f"config {short_repr(text)} is a {'xacro' if kind == 'xacro' else 'URDF'} robot description, not a robot "
            "config: write a YAML naming it ('urdf: <path>', base_link, end_effector_link, arm_joints, operator, "
            "priors; see configs/herb.yaml) and pass that")
    looks_like_path = "/" in text or os.sep in text or candidate.suffix in (".yaml", ".yml")
    if not looks_like_path:
        for folder in config_search_path():
            for suffix in (".yaml", ".yml"):
                path = folder / f"{text}{suffix}"
                if path.is_file():
                    return path.resolve()
        raise RetargetError(f"config {short_repr(text)} not found; {available_text()}")
    looked = ", ".join(short_repr(str(p), 200).strip("'") for p in tried)
    raise RetargetError(f"config {short_repr(text)} not found: looked for {looked}; {available_text()}")


def config_exists(name: str) -> bool:
    """Whether ``find_config(name)`` finds a config (a path, or a name on the search path), without raising."""
    try:
        find_config(name)
    except RetargetError:
        return False
    return True


def is_bundled(config: "RobotConfig") -> bool:
    """Whether ``config`` is one of the bundled configs (found again by name on any machine)."""
    return config.path.parent == bundled_config_dir().resolve()


def config_reference(config: "RobotConfig") -> dict[str, str]:
    """What a log records to find ``config`` again, beside its robot name (``config.path.stem``).

    Bundled configs are found by name anywhere: nothing more (so bundled sessions keep their bytes).
    Any other config is recorded by absolute path and SHA-256, so ``train``/``replay``/``inspect``
    on the log use that file even from another folder (see ``logged_config``).
    """
    if is_bundled(config):
        return {}
    return {"config_path": str(config.path), "config_sha256": config.sha256}


def logged_config(robot: str | None, metadata: dict[str, str]) -> tuple["RobotConfig | None", tuple[str, ...]]:
    """The config a log names, and notes: ``(None, ())`` when it names none.

    Looked for as: the recorded ``config_path`` if that file exists (a note if its SHA-256 differs
    from ``config_sha256``: the config changed since the log was written); else the robot name on
    the search path. Found nowhere: ``(None, (reason,))``, the reason saying where it looked.
    """
    path = metadata.get("config_path")
    if path and Path(path).is_file():
        config = load_robot_config(path)
        recorded = metadata.get("config_sha256")
        notes = ()
        if recorded and recorded != config.sha256:
            notes = (f"config {path} changed since the log was written (SHA-256 {config.sha256[:12]}, "
                     f"the log recorded {recorded[:12]})",)
        return config, notes
    if not robot:
        return None, ()
    if config_exists(robot):
        return load_robot_config(robot), ()
    where = f"its recorded path {path} does not exist and " if path else ""
    return None, (f"the log's robot {robot!r} has no config here: {where}no {robot}.yaml on the search path "
                  f"({', '.join(str(f) for f in config_search_path())})",)


def load_robot_config(name_or_path: str | Path = DEFAULT_CONFIG) -> RobotConfig:
    """Load, merge (``extends``) and validate a robot config (with the running command's
    ``--xacro-arg`` values over its ``xacro_args``, see ``use_command_xacro_args``)."""
    try:
        path = find_config(name_or_path)
    except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL in it
        raise RetargetError(f"config {short_repr(str(name_or_path))} cannot be looked up ({getattr(exc, 'strerror', None) or exc})") from None
    raw = _load_merged(path, seen=())
    return _validate(raw, path)


# ----------------------------------------------------------------------------- robot description files

#: ``--xacro-arg`` values of the running command: set once as the command line is parsed (by the
#: option's callback, ``commands.common.XACRO_ARG``, which every command that takes ``--config``
#: declares and which resets them when not given), read by every ``load_robot_config`` of that
#: command, so that each robot config a command loads, however deep, expands its xacro the same way.
_COMMAND_XACRO_ARGS: dict[str, str] = {}


def use_command_xacro_args(values: list[str] | tuple[str, ...] | None) -> dict[str, str]:
    """Parse ``NAME:=VALUE`` texts (``--xacro-arg``, repeatable; the last of a name wins) and make
    them the running command's; a text without ``:=`` or a name is a one-line error."""
    parsed: dict[str, str] = {}
    for text in values or ():
        name, sep, value = str(text).partition(":=")
        if not sep or not name.strip() or any(c.isspace() for c in name.strip()):
            raise RetargetError(f"--xacro-arg {short_repr(text)}: give NAME:=VALUE, e.g. --xacro-arg hand:=false")
        parsed[name.strip()] = value
    _COMMAND_XACRO_ARGS.clear()
    _COMMAND_XACRO_ARGS.update(parsed)
    return parsed


#: How much of a file ``robot_description_kind`` reads to recognise it.
_SNIFF_BYTES = 65536


def is_xacro_file(path: str | Path) -> bool:
    """A xacro robot description: named ``*.xacro``, or XML declaring the xacro namespace
    (``xmlns:xacro``, some makers ship ``.urdf`` files that still need xacro)."""
    return robot_description_kind(path) == "xacro"


def robot_description_kind(path: str | Path) -> str | None:
    """``"xacro"``, ``"urdf"`` or None (neither, or unreadable), from the name and the file's
    first bytes, without parsing it; for messages that name what a user passed (a URDF given
    as a robot config, or as a session)."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            head = handle.read(_SNIFF_BYTES)
    except (OSError, ValueError):
        return None
    if path.suffix.lower() == ".xacro" or b"xmlns:xacro" in head:
        return "xacro"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(b"<") and b"<robot" in head:
        return "urdf"
    return None


def _read_yaml(path: Path) -> dict[str, Any]:
    data = load_yaml(path, "config", CONFIG_LIMITS)  # bounded: see safe_yaml
    if not isinstance(data, dict):
        raise RetargetError(f"{path}: a config must be a mapping of keys")
    return data


def _load_merged(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    if path.resolve() in seen:
        raise RetargetError(f"{path}: 'extends' forms a cycle")
    data = _read_yaml(path)
    base_name = data.pop("extends", None)
    if base_name is None or "urdf" in data:
        # A relative 'urdf' is relative to the file that names it (a config in ./configs may
        # extend a bundled one and bring its own URDF).
        data["_dir"] = str(path.parent)
    if base_name is None:
        return data
    if not isinstance(base_name, str) or not base_name.strip() or len(base_name) > 255 or "\0" in base_name:
        raise RetargetError(f"{path}: 'extends' must name one config (text, at most 255 characters), got {short_repr(base_name)}")
    base_path = path.parent / f"{base_name}.yaml"
    try:
        if not base_path.is_file():
            base_path = find_config(base_name)
    except OSError as exc:  # a name the file system refuses (too long)
        raise RetargetError(f"{path}: 'extends' {short_repr(base_name)} cannot be looked up ({exc.strerror})") from None
    except RetargetError as exc:
        raise RetargetError(f"{path}: 'extends': {exc}") from None
    base = _load_merged(base_path, seen + (path.resolve(),))
    return _deep_merge(base, data)


def _deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


# ----------------------------------------------------------------------------- validation

_TOP_KEYS = {
    "schema_version", "name", "description", "urdf", "base_link", "end_effector_link",
    "arm_joints", "operator", "priors", "default_prior", "kernel", "limits", "session", "xacro_args", "_dir",
}


def _validate(raw: dict[str, Any], path: Path) -> RobotConfig:
    where = str(path)
    _reject_unknown(raw, _TOP_KEYS, where, "")
    version = raw.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise RetargetError(f"{where}: schema_version {short_repr(version)} not supported (this tool reads {SCHEMA_VERSION})")
    for key in ("name", "urdf", "base_link", "end_effector_link", "arm_joints", "operator", "priors"):
        if key not in raw:
            raise RetargetError(f"{where}: missing key {short_repr(key)}")
    joints = raw["arm_joints"]
    if not (isinstance(joints, list) and joints and all(isinstance(j, str) for j in joints)):
        raise RetargetError(f"{where}: 'arm_joints' must be a list of URDF joint names")
    if len(set(joints)) != len(joints):
        raise RetargetError(f"{where}: 'arm_joints' names a joint twice")
    if not isinstance(raw["urdf"], str) or not raw["urdf"] or len(raw["urdf"]) > 4096 or "\0" in raw["urdf"]:
        raise RetargetError(f"{where}: 'urdf' must be a file path (text), got {short_repr(raw['urdf'])}")
    urdf = Path(raw["_dir"]) / raw["urdf"]
    try:
        urdf_exists = urdf.is_file()
    except OSError as exc:  # a name too long for the file system
        raise RetargetError(f"{where}: 'urdf' {short_repr(raw['urdf'])} cannot be looked up ({exc.strerror})") from None
    if not urdf_exists:
        raise RetargetError(f"{where}: 'urdf' file {urdf} does not exist")
    xacro_args = _validate_xacro_args(raw.get("xacro_args", {}) or {}, where)
    xacro = bool(xacro_args or _COMMAND_XACRO_ARGS) and is_xacro_file(urdf)
    if xacro_args and not xacro:
        raise RetargetError(f"{where}: 'xacro_args' given, but 'urdf' {urdf} is not a xacro file (they would do nothing)")
    base_rotation, angle_offsets, arm = _validate_operator(raw["operator"], where)
    priors = _validate_priors(raw["priors"], tuple(joints), where)
    default_prior = raw.get("default_prior", "natural")
    if not isinstance(default_prior, str) or default_prior not in priors:
        raise RetargetError(f"{where}: 'default_prior' {short_repr(default_prior)} is not a prior; valid: {', '.join(priors)}")
    limits = raw.get("limits", {}) or {}
    _reject_unknown(limits, {"max_joint_speed", "max_joint_acceleration"}, where, "limits.")
    max_speed = _positive(limits.get("max_joint_speed", 3.0), where, "limits.max_joint_speed")
    max_accel = limits.get("max_joint_acceleration")
    if max_accel is not None:
        max_accel = _positive(max_accel, where, "limits.max_joint_acceleration")
    return RobotConfig(
        name=str(raw["name"]),
        path=path,
        sha256=sha256_of_file(path),
        description=str(raw.get("description", "")).strip(),
        urdf=urdf,
        base_link=str(raw["base_link"]),
        end_effector_link=str(raw["end_effector_link"]),
        arm_joints=tuple(joints),
        operator_arm=arm,
        base_rotation=base_rotation,
        angle_offsets=angle_offsets,
        priors=priors,
        default_prior=default_prior,
        kernel=_validate_kernel(raw.get("kernel", {}) or {}, where),
        max_joint_speed=max_speed,
        session=_validate_session(raw.get("session", {}) or {}, where, Path(raw["_dir"])),
        xacro_args=tuple(sorted({**xacro_args, **_COMMAND_XACRO_ARGS}.items())) if xacro else (),
        max_joint_acceleration=max_accel,
    )


def _validate_xacro_args(args: Any, where: str) -> dict[str, str]:
    """``xacro_args: {NAME: VALUE}``: the xacro's ``<xacro:arg>`` values (text, numbers or booleans,
    booleans written as xacro spells them, ``true``/``false``)."""
    if not isinstance(args, dict):
        raise RetargetError(f"{where}: 'xacro_args' must map xacro argument names to values")
    out = {}
    for name, value in args.items():
        if not isinstance(name, str) or not name or any(c.isspace() for c in name):
            raise RetargetError(f"{where}: 'xacro_args' has a name that is not one word: {short_repr(name)}")
        if isinstance(value, bool):
            value = "true" if value else "false"
        elif value is None:
            value = ""
        elif not isinstance(value, (str, int, float)):
            raise RetargetError(f"{where}: 'xacro_args.{name}' must be text or a number, got {short_repr(value)}")
        out[name] = str(value)
    return out


def _reject_unknown(mapping: Any, allowed: set[str], where: str, prefix: str) -> None:
    if not isinstance(mapping, dict):
        raise RetargetError(f"{where}: '{prefix.rstrip('.')}' must be a mapping")
    unknown = sorted((k for k in mapping if k not in allowed), key=str)  # keys may be numbers, dates, ...
    if unknown:
        valid = ", ".join(sorted(k for k in allowed if not k.startswith("_")))
        raise RetargetError(f"{where}: unknown key '{prefix}{clipped(str(unknown[0]), 80)}'; valid: {valid}")


def _positive(value: Any, where: str, key: str, allow_zero: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise RetargetError(f"{where}: '{key}' must be a number, got {short_repr(value)}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise RetargetError(f"{where}: '{key}' must be a finite number {bound}, got {short_repr(value)}")
    return number


def _finite(value: Any, where: str, key: str) -> float:
    """A finite number (a prior's gain, constant or offset; an angle offset), else a one-line error."""
    if isinstance(value, bool):
        raise RetargetError(f"{where}: '{key}' must be a number, got {short_repr(value)}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise RetargetError(f"{where}: '{key}' must be a number, got {short_repr(value)}") from None
    if not np.isfinite(number):
        raise RetargetError(f"{where}: '{key}' must be a finite number, got {short_repr(value)}")
    return number


def _validate_operator(operator: Any, where: str) -> tuple[np.ndarray, np.ndarray, str]:
    _reject_unknown(operator, {"arm", "base_axes", "angle_offsets"}, where, "operator.")
    arm = operator.get("arm", "right")
    if arm not in ("right", "left"):
        raise RetargetError(f"{where}: 'operator.arm' must be right or left, got {short_repr(arm)}")
    axes = operator.get("base_axes")
    if not isinstance(axes, dict) or set(axes) != {"x", "y", "z"}:
        raise RetargetError(f"{where}: 'operator.base_axes' needs keys x, y, z (robot frame-0 axes as body directions)")
    rows = []
    for axis in ("x", "y", "z"):
        direction = axes[axis]
        if not isinstance(direction, str) or direction not in _BODY_AXES:  # a list is not hashable
            raise RetargetError(
                f"{where}: 'operator.base_axes.{axis}' is {short_repr(direction)}; valid: {', '.join(_BODY_AXES)}"
            )
        rows.append(_BODY_AXES[direction])
    rotation = np.array(rows)
    if abs(np.linalg.det(rotation) - 1.0) > 1e-9:
        raise RetargetError(f"{where}: 'operator.base_axes' {axes} is not a right-handed frame")
    offsets_raw = operator.get("angle_offsets", {}) or {}
    _reject_unknown(offsets_raw, set(OPERATOR_ANGLES), where, "operator.angle_offsets.")
    offsets = np.array([_finite(offsets_raw.get(name, 0.0), where, f"operator.angle_offsets.{name}")
                        for name in OPERATOR_ANGLES])
    return rotation, offsets, arm


def _validate_priors(priors_raw: Any, joints: tuple[str, ...], where: str) -> dict[str, PriorSpec]:
    if not isinstance(priors_raw, dict) or not priors_raw:
        raise RetargetError(f"{where}: 'priors' must map prior names to definitions")
    for prior_name in priors_raw:
        if not isinstance(prior_name, str):
            raise RetargetError(f"{where}: 'priors' has a name that is not text: {short_repr(prior_name)}")
    resolved: dict[str, PriorSpec] = {}

    def resolve(name: str, chain: tuple[str, ...]) -> PriorSpec:
        if name in resolved:
            return resolved[name]
        if name not in priors_raw:
            raise RetargetError(f"{where}: prior {short_repr(name)} not defined; valid: {', '.join(priors_raw)}")
        if name in chain:
            raise RetargetError(f"{where}: priors.{name} 'extends' forms a cycle")
        spec = priors_raw[name]
        key = f"priors.{name}"
        _reject_unknown(spec, {"description", "joints", "extends", "offset"}, where, key + ".")
        if "extends" in spec:
            base = resolve(str(spec["extends"]), chain + (name,))
            matrix, bias = base.matrix.copy(), base.bias.copy()
        elif "joints" in spec:
            matrix, bias = _linear_rows(spec["joints"], joints, where, key)
        else:
            raise RetargetError(f"{where}: '{key}' needs 'joints' or 'extends'")
        offset = spec.get("offset", {}) or {}
        _reject_unknown(offset, set(joints), where, key + ".offset.")
        for joint, value in offset.items():
            bias[joints.index(joint)] += _finite(value, where, f"{key}.offset.{joint}")
        resolved[name] = PriorSpec(name, str(spec.get("description", "")).strip(), matrix, bias)
        return resolved[name]

    for prior_name in priors_raw:
        resolve(prior_name, ())
    return resolved


def _linear_rows(rows: Any, joints: tuple[str, ...], where: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    _reject_unknown(rows, set(joints), where, key + ".joints.")
    missing = [j for j in joints if j not in rows]
    if missing:
        raise RetargetError(f"{where}: '{key}.joints' does not define {short_repr(missing[0])} (every arm joint needs a row)")
    matrix = np.zeros((len(joints), len(OPERATOR_ANGLES)))
    bias = np.zeros(len(joints))
    for i, joint in enumerate(joints):
        terms = rows[joint] or {}
        _reject_unknown(terms, set(OPERATOR_ANGLES) | {"constant"}, where, f"{key}.joints.{joint}.")
        for term, value in terms.items():
            number = _finite(value, where, f"{key}.joints.{joint}.{term}")
            if term == "constant":
                bias[i] = number
            else:
                matrix[i, OPERATOR_ANGLES.index(term)] = number
    return matrix, bias


def _validate_kernel(kernel: Any, where: str) -> KernelDefaults:
    allowed = set(KernelDefaults.__dataclass_fields__)
    _reject_unknown(kernel, allowed, where, "kernel.")
    values = {**KernelDefaults().__dict__, **kernel}
    if values["policy"] not in KERNEL_POLICIES:
        raise RetargetError(f"{where}: 'kernel.policy' is {short_repr(values['policy'])}; valid: {', '.join(KERNEL_POLICIES)}")
    if values["per_joint"] not in PER_JOINT_MODES:
        raise RetargetError(f"{where}: 'kernel.per_joint' is {short_repr(values['per_joint'])}; valid: {', '.join(PER_JOINT_MODES)}")
    for key in ("width", "curvature", "max_width", "learning_rate"):
        values[key] = _positive(values[key], where, f"kernel.{key}")
    if values["learning_rate"] > 1.0:
        raise RetargetError(f"{where}: 'kernel.learning_rate' must be in (0, 1], got {values['learning_rate']}")
    values["regularization"] = _positive(values["regularization"], where, "kernel.regularization", allow_zero=True)
    if values["min_width"] is not None:
        values["min_width"] = _positive(values["min_width"], where, "kernel.min_width")
    if values["budget"] is not None:
        budget = _positive(values["budget"], where, "kernel.budget")
        if budget != int(budget):
            raise RetargetError(f"{where}: 'kernel.budget' must be a whole number of terms, got {short_repr(values['budget'])}")
        values["budget"] = int(budget)
    return KernelDefaults(**values)


def _validate_session(session: Any, where: str, folder: Path = Path(".")) -> SessionDefaults:
    allowed = set(SessionDefaults.__dataclass_fields__)
    _reject_unknown(session, allowed, where, "session.")
    values = {**SessionDefaults().__dict__, **session}
    for key in ("skeleton_topic", "example_topic"):
        if values[key] is not None and not isinstance(values[key], str):
            raise RetargetError(f"{where}: 'session.{key}' must be a topic name (text) or null, got {short_repr(values[key])}")
    values["example_tolerance_ms"] = _positive(values["example_tolerance_ms"], where, "session.example_tolerance_ms")
    values["min_confidence"] = _positive(values["min_confidence"], where, "session.min_confidence", allow_zero=True)
    values["frame_window_ms"] = _positive(values["frame_window_ms"], where, "session.frame_window_ms", allow_zero=True)
    values["joint_map"] = _joint_map(values["joint_map"], where, folder)
    for key in ("example_tolerance_ms", "frame_window_ms"):  # they become int64 ns: numbers.MAX_DURATION_MS
        ms_to_ns(values[key], f"{where}: 'session.{key}'")
    return SessionDefaults(**values)


def _joint_map(value: Any, where: str, folder: Path) -> tuple[tuple[str, str | None], ...] | None:
    """``session.joint_map``: a file (relative to the config's folder) or an inline mapping."""
    from .logs.joint_map import parse_joint_map, read_joint_map

    if value is None:
        return None
    if isinstance(value, str):
        mapping = read_joint_map(folder / value)
    else:
        mapping = parse_joint_map(value, f"{where}: session.joint_map")
    return tuple(mapping.items())
