"""The study's parameter file: ``configs/study/default.yaml`` and ``--params FILE.yaml``.

Read once and validated here into a ``study.StudyParameters``; the simulation trusts it. The file is
sections of named keys (``SECTIONS``); a user file may give any subset and the rest keep the
defaults of ``configs/study/default.yaml``. Errors name the file, the section or key, and the valid
choices. Not a robot config: it lives under ``configs/study/``, where the robot lookup
(``configs/*.yaml``) does not look.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any


from .config import bundled_config_dir
from .errors import RetargetError, clipped, short_repr
from .study import StudyParameters

SECTIONS: dict[str, tuple[str, ...]] = {
    "time": ("rate_hz", "time_limit_s"),
    "task": ("table_height", "table_front", "table_half_width", "table_depth", "link_margin", "target_x", "target_y",
             "target_clearance", "tolerance", "grasp_angle_tolerance_deg", "max_grasp_speed", "bottle_radius",
             "bottle_height", "start_hand", "posture_seed", "elbow_range"),
    "tracker": ("tracker_sd", "latency_s"),
    "operators": ("bias_sd", "unfocus_sd", "poor_fraction", "poor_bias_sd", "poor_unfocus_sd", "focus_sd",
                  "target_sd", "drift_sd", "visual_sd", "max_arm_speed"),
    "training": ("explore_hand", "breadth", "leniency", "satisfied_s", "give_up_after", "frustration_s",
                 "patience_s", "refractory_s"),
    "reaching": ("reach_tau", "correction_gain", "motor_sd", "caution", "approach_distance", "pregrasp_offset",
                 "elevation_scale", "ik_iterations"),
    "kernels": ("width", "curvature"),
}

# Keys that may be negative (positions); every other number must be >= 0, and these > 0:
_SIGNED = {"table_height", "table_front", "target_x", "target_y", "start_hand", "posture_seed", "explore_hand"}
_POSITIVE = {"rate_hz", "time_limit_s", "tolerance", "bottle_radius", "bottle_height", "max_grasp_speed",
             "max_arm_speed", "refractory_s", "frustration_s", "elevation_scale", "ik_iterations", "give_up_after",
             "patience_s", "satisfied_s", "reach_tau", "width", "curvature", "table_depth", "table_half_width"}


def default_path() -> Path:
    """The bundled defaults, ``configs/study/default.yaml``."""
    return bundled_config_dir() / "study" / "default.yaml"


def load_study_parameters(path: str | Path | None = None) -> StudyParameters:
    """The defaults file, then ``path`` (if given) over it; validated (see the module docstring)."""
    values = _flatten(_read(default_path()), default_path())
    if path is not None:
        values.update(_flatten(_read(Path(path)), Path(path)))
    return _build(values, Path(path) if path is not None else default_path())


def parameters_yaml(params: StudyParameters) -> dict[str, dict[str, Any]]:
    """``params`` in the file's sections (for provenance and tests)."""
    return {section: {key: _plain(getattr(params, key)) for key in keys} for section, keys in SECTIONS.items()}


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _read(path: Path) -> dict[str, Any]:
    from .safe_yaml import CONFIG_LIMITS, load_yaml

    if not Path(path).exists():
        raise RetargetError(f"--params {path}: no such file")
    data = load_yaml(path, "study parameters", CONFIG_LIMITS, label=f"--params {path}")  # bounded (safe_yaml)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise RetargetError(f"--params {path}: must be a mapping of sections; valid: {', '.join(SECTIONS)}")
    return data


def _flatten(data: dict[str, Any], path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for section, body in data.items():
        if section not in SECTIONS:
            raise RetargetError(f"{path}: unknown section {short_repr(section)}; valid: {', '.join(SECTIONS)}")
        if body is None:
            continue
        if not isinstance(body, dict):
            raise RetargetError(f"{path}: section {short_repr(section)} must be a mapping of keys; valid: {', '.join(SECTIONS[section])}")
        for key, value in body.items():
            if key not in SECTIONS[section]:
                raise RetargetError(f"{path}: {section}.{clipped(str(key), 80)}: unknown key; valid: {', '.join(SECTIONS[section])}")
            out[key] = value
    return out


def _build(values: dict[str, Any], path: Path) -> StudyParameters:
    defaults = StudyParameters()
    fields = {f.name for f in dataclasses.fields(StudyParameters)}
    missing = fields - set(values)
    if missing:  # only the bundled file can be incomplete: a broken installation
        raise RetargetError(f"{default_path()}: missing keys {', '.join(sorted(missing))}")
    section_of = {key: section for section, keys in SECTIONS.items() for key in keys}
    checked: dict[str, Any] = {}
    for key in sorted(fields):
        where = f"{path}: {section_of[key]}.{key}"
        checked[key] = _check(key, values[key], getattr(defaults, key), where)
    params = StudyParameters(**checked)
    for key in fields:
        value = getattr(params, key)
        if isinstance(value, tuple) and len(value) == 2 and key not in ("start_hand", "posture_seed", "explore_hand"):
            if value[0] > value[1]:
                raise RetargetError(f"{path}: {section_of[key]}.{key}: low {value[0]} is above high {value[1]}")
    if params.poor_fraction > 1.0:
        raise RetargetError(f"{path}: operators.poor_fraction: a share in [0, 1], got {params.poor_fraction}")
    return params


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise RetargetError(f"{where}: expected a finite number, got {short_repr(value)}")
    return float(value)


def _check(key: str, value: Any, default: Any, where: str) -> Any:
    if key in ("width", "curvature"):
        if value is None:
            return None
        number = _number(value, where + " (or null for the rule)")
        if number <= 0:
            raise RetargetError(f"{where}: must be > 0, got {short_repr(value)}")
        return number
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise RetargetError(f"{where}: expected a list of {len(default)} numbers, got {short_repr(value)}")
        numbers = tuple(_number(v, where) for v in value)
        if key not in _SIGNED and any(v < 0 for v in numbers):
            raise RetargetError(f"{where}: values must be >= 0, got {short_repr(value)}")
        if key in _POSITIVE and any(v <= 0 for v in numbers):
            raise RetargetError(f"{where}: values must be > 0, got {short_repr(value)}")
        return numbers
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise RetargetError(f"{where}: expected a whole number, got {short_repr(value)}")
        if value < (1 if key in _POSITIVE else 0):
            raise RetargetError(f"{where}: must be >= {1 if key in _POSITIVE else 0}, got {short_repr(value)}")
        return int(value)
    number = _number(value, where)
    if key not in _SIGNED and number < 0:
        raise RetargetError(f"{where}: must be >= 0, got {short_repr(value)}")
    if key in _POSITIVE and number <= 0:
        raise RetargetError(f"{where}: must be > 0, got {short_repr(value)}")
    return number
