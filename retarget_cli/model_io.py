"""The model file ``model.yaml``: a trained retargetting function with its provenance.

Guarantees:

- Human-readable YAML, deterministic: the same training inputs give byte-identical files (keys in a
  fixed order, no creation time unless asked for, floats written with ``repr`` precision so that a
  reloaded model predicts bit-for-bit what the saved one did).
- The text's look: a list or mapping that holds only plain values (a vector, a matrix row, an
  example's targets, a snapshot step, a report row) is one line in YAML flow style
  (``x: [3.14, 0.1, -0.2, 1.0]``), however long (never wrapped); the rest is block style, one key a line.
- Self-contained: the prior is stored by content (a linear prior's matrix and bias; a model used as
  prior with its own prior and terms, recursively), so a model loads without its config or log.
- ``load_model`` checks ``schema``/``version`` and every key it needs and refuses anything else
  (a top-level key that is not in ``TOP_LEVEL_KEYS``; a key given twice, by ``safe_yaml``) with
  one RetargetError line naming the file and the key. ``check_robot`` refuses a model made
  for another robot (replay calls it).

Layout (top-level keys, in this order): ``schema``, ``version``, ``robot`` (config name, path,
sha256, joint names, operator angle names), ``prior``, ``training`` (mode and kernel settings),
``offset`` (policy, ``centres`` (m, 4) rad, ``coefficients`` (m, n) rad, ``widths`` (m,) or (m, n)
1/rad^2), ``examples`` (every example with its number, time, frame, x, named targets, and whether
it was dropped), ``snapshots`` (online: the offset after each example, compactly, see below),
``report`` (the per-example table), ``summary`` (``max_curvature`` of the final offset in
rad/rad^2, searched; ``error_vs_intended``: mean joint-error norm in rad over the visited frames for
the prior, the trained and the stepwise function, when ``train`` could measure it) and ``provenance``.

Snapshots: online NORMA terms only append and all old terms decay by the same factor, so the
offset after example ``k`` is a run of consecutive terms of one ``history`` table times one scale:
``snapshot_k = history[first:stop] * scale``. ``history`` is ``offset`` itself unless a budget
dropped old terms (then it is written in full). A snapshot that does not fit this form (which the
writer verifies) is written out in full instead. With ``regularization = 0`` every scale is 1 and
snapshots reload exactly; otherwise to within float rounding of the scale (about 1e-16 relative).
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml  # writing only; files are read through safe_yaml (bounded)

from . import __version__
from .config import OPERATOR_ANGLES, RobotConfig
from .errors import RetargetError, clipped, short_repr
from .fileio import atomic_output, sha256_of_file
from .learner import FixedCurvature, FixedWidth, OffsetLearner
from .priors import LinearPrior, ModelPrior, Prior
from .safe_yaml import MODEL_LIMITS, parse_yaml, read_bounded
from .retargeter import (
    ExampleRow,
    ExampleSet,
    RetargetingFunction,
    SnapshotHistory,
    Snapshots,
    SnapshotStep,
    TrainingResult,
    TrainingSettings,
    compact_snapshots,
    snapshots_from_history,
    stepwise_predict,
)

SCHEMA = "retarget.model"
VERSION = 1
#: The top-level keys of a model file, in the order written; ``load_model`` refuses any other.
TOP_LEVEL_KEYS = ("schema", "version", "robot", "prior", "training", "offset", "examples", "snapshots", "report",
                  "summary", "provenance")

_HEADER = (
    "# retarget model: f(x) = prior(x) + o(x), o(x) = sum_i a_i exp(-0.5 w_i ||x - x_i||^2)\n"
    "# x: operator arm angles (rad, robot.inputs order); q: robot joint angles (rad, robot.joint_names order)\n"
)


# ----------------------------------------------------------------------------- types


@dataclass(frozen=True)
class Provenance:
    """Where a model came from. ``created`` is an ISO-8601 UTC time, or None (deterministic files)."""

    tool: str
    config_name: str
    config_path: str
    config_sha256: str
    source_log: str | None = None
    source_log_absolute: str | None = None
    source_sha256: str | None = None
    options: dict[str, Any] = field(default_factory=dict)
    created: str | None = None

    def describe(self) -> dict[str, Any]:
        return {
            "tool": self.tool,
            "config": {"name": self.config_name, "path": self.config_path, "sha256": self.config_sha256},
            "source_log": {"path": self.source_log, "absolute": self.source_log_absolute,
                           "sha256": self.source_sha256},
            "options": dict(self.options),
            "created": self.created,
        }


def make_provenance(config: RobotConfig, source_log: str | os.PathLike[str] | None,
                    options: dict[str, Any] | None = None, timestamp: bool = False) -> Provenance:
    """Provenance for a model trained now from ``source_log`` (hashed) with ``config``."""
    log = Path(source_log) if source_log is not None else None
    created = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat() if timestamp else None
    return Provenance(
        tool=f"retarget {__version__}",
        config_name=config.name,
        config_path=str(config.path),
        config_sha256=config.sha256,
        source_log=str(log) if log is not None else None,
        source_log_absolute=str(log.resolve()) if log is not None else None,
        source_sha256=sha256_of_file(log) if log is not None and log.is_file() else None,
        options=dict(options or {}),
        created=created,
    )


@dataclass(frozen=True)
class RobotRef:
    """The robot a model was made for."""

    name: str
    config_path: str
    config_sha256: str
    joint_names: tuple[str, ...]


@dataclass(frozen=True)
class Model:
    """A loaded model: the function, its snapshots (online) and what it was trained on."""

    path: Path
    sha256: str
    robot: RobotRef
    function: RetargetingFunction
    snapshots: Snapshots | None
    examples: ExampleSet
    settings: TrainingSettings
    rows: tuple[ExampleRow, ...]
    summary: dict[str, Any]
    provenance: dict[str, Any]

    @property
    def prior(self) -> Prior:
        return self.function.prior

    @property
    def source_log(self) -> str | None:
        """The session the model was trained on (path as given to ``train``), if recorded."""
        return (self.provenance.get("source_log") or {}).get("path")

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.function.predict(X)

    def stepwise_predict(self, X: np.ndarray, times_ns: np.ndarray) -> np.ndarray:
        if self.snapshots is None:
            raise RetargetError(f"{self.path}: trained in batch mode, it has no snapshots for --stepwise")
        return stepwise_predict(self.prior, self.snapshots, X, times_ns)

    def as_prior(self) -> ModelPrior:
        """This model as the prior of further training (``retarget train --prior model.yaml``)."""
        return self.function.as_prior(
            name=f"model:{self.path.name}", source=str(self.path), source_sha256=self.sha256,
            offset_description=describe_learner(self.function.learner, self.settings),
        )

    def as_training_result(self) -> TrainingResult:
        return TrainingResult(self.function, self.examples, self.rows, self.settings, self.snapshots,
                              float(self.summary.get("max_curvature", float("nan"))))


def check_robot(model: Model, config: RobotConfig) -> None:
    """Refuse (RetargetError) a model made for another robot than ``config``."""
    if model.robot.name != config.name and tuple(model.robot.joint_names) != tuple(config.arm_joints):
        raise RetargetError(
            f"{model.path}: model made for robot {short_repr(model.robot.name)}, not {short_repr(config.name)}; "
            f"pass --config {model.robot.name} or train a model for {config.name}"
        )
    if tuple(model.robot.joint_names) != tuple(config.arm_joints):
        raise RetargetError(
            f"{model.path}: 'robot.joint_names' {', '.join(model.robot.joint_names)} differ from "
            f"config {short_repr(config.name)} ({', '.join(config.arm_joints)})"
        )


# ----------------------------------------------------------------------------- writing


def save_model(path: str | os.PathLike[str], result: TrainingResult, config: RobotConfig,
               provenance: Provenance, summary: dict[str, Any] | None = None) -> None:
    """Write ``result`` to ``path`` atomically (deterministic bytes; see module docstring).

    ``summary``: extra plain-data results to record (e.g. the error against the intended mapping).
    """
    text = dump_model(result, config, provenance, summary)
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def dump_model(result: TrainingResult, config: RobotConfig, provenance: Provenance,
               summary: dict[str, Any] | None = None) -> str:
    """The model file's text."""
    document = {
        "schema": SCHEMA,
        "version": VERSION,
        "robot": {
            "name": config.name,
            "config": str(config.path),
            "config_sha256": config.sha256,
            "joint_names": list(config.arm_joints),
            "inputs": list(OPERATOR_ANGLES),
        },
        "prior": result.prior.describe(),
        "training": result.settings.describe(),
        "offset": describe_learner(result.function.learner, result.settings),
        "examples": _describe_examples(result.examples),
        "snapshots": _describe_snapshots(result),
        "report": [row.as_dict() for row in result.rows],
        "summary": {"max_curvature": float(result.max_curvature), "notes": list(result.notes),
                    **(summary or {})},
        "provenance": provenance.describe(),
    }
    # libyaml's emitter when present (the same text, 2x faster on a 10,000-example model)
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    body = yaml.dump(_plain(document), Dumper=dumper, sort_keys=False, default_flow_style=None, width=1 << 30,
                     allow_unicode=True)
    return _HEADER + body


def describe_learner(learner: OffsetLearner, settings: TrainingSettings) -> dict[str, Any]:
    """A learner's terms and parameters as plain data (the ``offset`` block)."""
    return {
        "policy": settings.policy,
        "width": settings.width if settings.policy == "fixed-width" else None,
        "curvature": settings.curvature if settings.policy == "fixed-curvature" else None,
        "max_width": settings.max_width,
        "min_width": settings.min_width,
        "per_joint": settings.per_joint,
        "learning_rate": settings.learning_rate,
        "regularization": settings.regularization,
        "budget": settings.budget,
        **_terms(learner),
    }


def _terms(learner: OffsetLearner) -> dict[str, Any]:
    return {
        "n_terms": int(learner.n_terms),
        "centres": np.asarray(learner.centres, dtype=float).tolist(),
        "coefficients": np.asarray(learner.coefficients, dtype=float).tolist(),
        "widths": np.asarray(learner.widths, dtype=float).tolist(),
    }


def _describe_examples(examples: ExampleSet) -> list[dict[str, Any]]:
    out = []
    for i in range(len(examples)):
        named = examples.named[i]
        out.append({
            "number": int(examples.numbers[i]),
            "time_ns": int(examples.times_ns[i]),
            "t_s": float(examples.t_s[i]),
            "frame": int(examples.frame_index[i]),
            "dropped": bool(examples.dropped[i]),
            "x": examples.x[i].tolist(),
            "targets": {name: float(examples.targets[i, j])
                        for j, name in enumerate(examples.joint_names) if named[j]},
        })
    return out


def _describe_snapshots(result: TrainingResult) -> dict[str, Any] | None:
    snaps = result.snapshots
    if snaps is None:
        return None
    history = snaps.history if snaps.history is not None else compact_snapshots(snaps.learners)
    final = result.function.learner
    uses_offset = (history.centres.shape == final.centres.shape
                   and np.array_equal(history.centres, final.centres)
                   and np.array_equal(history.coefficients, final.coefficients)
                   and np.array_equal(history.widths, final.widths))
    table = "offset" if uses_offset else {
        "n_terms": int(history.centres.shape[0]), "centres": history.centres.tolist(),
        "coefficients": history.coefficients.tolist(), "widths": history.widths.tolist(),
    }
    steps = []
    for k, step in enumerate(history.steps):
        entry: dict[str, Any] = {
            "examples": k,
            "number": int(snaps.numbers[k - 1]) if k else None,
            "time_ns": int(snaps.times_ns[k - 1]) if k else None,
        }
        if step.terms is None:
            entry.update(first=step.first, stop=step.stop, scale=step.scale)
        else:
            c, a, w = step.terms
            entry["terms"] = {"n_terms": int(c.shape[0]), "centres": c.tolist(),
                              "coefficients": a.tolist(), "widths": w.tolist()}
        steps.append(entry)
    return {"history": table, "steps": steps}


def _plain(value: Any) -> Any:
    """Plain Python types for yaml.safe_dump (floats stay floats: repr-exact)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


# ----------------------------------------------------------------------------- reading


class _Reader:
    """Key access with one-line errors naming the file and the dotted key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, problem: str) -> RetargetError:
        return RetargetError(f"{clipped(str(self.path))}: '{clipped(str(key), 120)}' {problem}")

    def get(self, mapping: Any, key: str, prefix: str = "", kind: type | tuple[type, ...] | None = None,
            optional: bool = False) -> Any:
        where = f"{prefix}{key}"
        if not isinstance(mapping, dict):
            raise self.fail(prefix.rstrip(".") or "(top level)", "must be a mapping")
        if key not in mapping:
            if optional:
                return None
            raise self.fail(where, "is missing")
        value = mapping[key]
        if value is None and optional:
            return None
        if kind is not None and not isinstance(value, kind):
            kinds = kind if isinstance(kind, tuple) else (kind,)
            wanted = " or ".join(dict.fromkeys(_KIND_NAMES.get(k, k.__name__) for k in kinds))
            raise self.fail(where, f"must be {wanted}, got {type(value).__name__} {short_repr(value)}")
        return value

    def count(self, mapping: Any, key: str, prefix: str = "") -> int:
        """A whole number >= 0 (an index, a number of terms)."""
        value = self.get(mapping, key, prefix, kind=int)
        if isinstance(value, bool) or value < 0:
            raise self.fail(prefix + key, f"must be a whole number >= 0, got {short_repr(value)}")
        return value

    def finite(self, mapping: Any, key: str, prefix: str = "", optional: bool = False) -> float | None:
        """A finite number (int or float) as a float."""
        value = self.get(mapping, key, prefix, kind=(int, float), optional=optional)
        if value is None:
            return None
        number = float(value)  # ints are within 64 bits (safe_yaml), so this cannot overflow
        if not np.isfinite(number):
            raise self.fail(prefix + key, f"must be a finite number, got {short_repr(value)}")
        return number

    def array(self, mapping: Any, key: str, prefix: str, shape: tuple[int | None, ...]) -> np.ndarray:
        raw = self.get(mapping, key, prefix, kind=list)
        try:
            values = np.asarray(raw, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise self.fail(prefix + key, "must be a (nested) list of numbers") from None
        if values.size == 0 and None in shape:  # an empty table: (0, n), not a vector [] where 4 numbers belong
            values = values.reshape(tuple(0 if s is None else s for s in shape))
        if values.ndim != len(shape) or any(s is not None and s != v for s, v in zip(shape, values.shape)):
            want = "x".join("m" if s is None else str(s) for s in shape)
            raise self.fail(prefix + key, f"has shape {'x'.join(map(str, values.shape))}, expected {want}")
        return values


_KIND_NAMES = {int: "a number", float: "a number", str: "a string", list: "a list", dict: "a mapping", bool: "true or false"}


def load_model(path: str | os.PathLike[str]) -> Model:
    """Read and check a model file; RetargetError (one line, naming the key) if it cannot be used."""
    path = Path(path)
    raw_bytes = read_bounded(path, "model", MODEL_LIMITS.max_bytes)
    doc = parse_yaml(raw_bytes, path, "model", MODEL_LIMITS)  # bounded: depth, sizes, no aliases, 64-bit ints
    r = _Reader(path)
    if not isinstance(doc, dict):
        raise RetargetError(f"{path}: not a retarget model (expected a mapping with 'schema: {SCHEMA}')")
    schema = doc.get("schema")
    if schema != SCHEMA:
        raise r.fail("schema", f"is {short_repr(schema)}, expected {short_repr(SCHEMA)} (is this a retarget model file?)")
    version = doc.get("version")
    if version != VERSION:
        raise r.fail("version", f"is {short_repr(version)}; this tool reads version {VERSION}")
    unknown = [key for key in doc if key not in TOP_LEVEL_KEYS]
    if unknown:  # a misspelt or foreign key would otherwise be dropped in silence
        raise RetargetError(f"{clipped(str(path))}: {short_repr(unknown[0])} is not a key of a model file; "
                            f"valid: {', '.join(TOP_LEVEL_KEYS)}")
    robot_raw = r.get(doc, "robot", kind=dict)
    joint_names = _names(r, r.get(robot_raw, "joint_names", "robot.", kind=list), "robot.joint_names")
    inputs = tuple(r.get(robot_raw, "inputs", "robot.", kind=list))
    if inputs != OPERATOR_ANGLES:
        raise r.fail("robot.inputs", f"is {list(inputs)}; this tool's inputs are {list(OPERATOR_ANGLES)}")
    robot = RobotRef(r.get(robot_raw, "name", "robot.", kind=str), r.get(robot_raw, "config", "robot.", kind=str),
                     r.get(robot_raw, "config_sha256", "robot.", kind=str), joint_names)
    settings = _read_settings(r, r.get(doc, "training", kind=dict))
    prior = _read_prior(r, r.get(doc, "prior", kind=dict), "prior.", joint_names)
    offset_raw = r.get(doc, "offset", kind=dict)
    learner = _read_learner(r, offset_raw, "offset.", len(joint_names))
    examples = _read_examples(r, r.get(doc, "examples", kind=list), joint_names)
    snapshots = _read_snapshots(r, doc.get("snapshots"), offset_raw, learner, len(joint_names))
    rows = _read_rows(r, doc.get("report") or [])
    summary = doc.get("summary") or {}
    summary = summary if isinstance(summary, dict) else {}
    r.get(summary, "max_curvature", "summary.", kind=(int, float), optional=True)
    provenance = doc.get("provenance") if isinstance(doc.get("provenance"), dict) else {}
    r.get(provenance, "source_log", "provenance.", kind=dict, optional=True)  # replay finds the session here
    return Model(
        path=path, sha256=_sha256_bytes(raw_bytes), robot=robot,
        function=RetargetingFunction(prior, learner), snapshots=snapshots, examples=examples,
        settings=settings, rows=rows, summary=summary, provenance=provenance,
    )


def _names(r: _Reader, raw: list[Any], key: str) -> tuple[str, ...]:
    """A list of joint names: text only (a nested list would be stringified into a huge name)."""
    for index, item in enumerate(raw):
        if not isinstance(item, str):
            raise r.fail(f"{key}[{index}]", f"must be a joint name (text), got {type(item).__name__} {short_repr(item)}")
    return tuple(raw)


def _sha256_bytes(data: bytes) -> str:
    import hashlib

    return hashlib.sha256(data).hexdigest()


def _read_settings(r: _Reader, raw: dict[str, Any]) -> TrainingSettings:
    fields = set(TrainingSettings.__dataclass_fields__)
    unknown = sorted(set(raw) - fields)
    if unknown:
        raise r.fail(f"training.{unknown[0]}", f"is not a training setting; valid: {', '.join(sorted(fields))}")
    # save_model writes every setting (None where unset); a missing one would take TrainingSettings'
    # default and disagree with the learner the file holds (a fixed width read back as fixed curvature)
    missing = sorted(fields - set(raw))
    if missing:
        raise r.fail(f"training.{missing[0]}", "is missing")
    numeric = ("width", "curvature", "max_width", "min_width", "learning_rate", "regularization", "budget")
    for key in numeric:
        value = raw.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise r.fail(f"training.{key}", f"must be a number, got {short_repr(value)}")
    try:
        return TrainingSettings(**raw)
    except (RetargetError, TypeError) as exc:
        raise RetargetError(f"{r.path}: 'training' is invalid ({clipped(str(exc))})") from None


def _read_policy(r: _Reader, raw: dict[str, Any], prefix: str) -> FixedWidth | FixedCurvature:
    policy = r.get(raw, "policy", prefix, kind=str)
    if policy == "fixed-width":
        return FixedWidth(width=r.finite(raw, "width", prefix))
    if policy == "fixed-curvature":
        return FixedCurvature(
            curvature=r.finite(raw, "curvature", prefix),
            max_width=r.finite(raw, "max_width", prefix),
            min_width=r.finite(raw, "min_width", prefix, optional=True),
            per_joint=bool(r.get(raw, "per_joint", prefix, kind=bool)),
        )
    raise r.fail(prefix + "policy", f"is {short_repr(policy)}; valid: fixed-width, fixed-curvature")


def _read_terms(r: _Reader, raw: dict[str, Any], prefix: str, n_out: int,
                per_joint: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = r.count(raw, "n_terms", prefix)
    centres = r.array(raw, "centres", prefix, (m, len(OPERATOR_ANGLES)))
    coefficients = r.array(raw, "coefficients", prefix, (m, n_out))
    widths = r.array(raw, "widths", prefix, (m, n_out) if per_joint else (m,))
    return centres, coefficients, widths


def _read_learner(r: _Reader, raw: dict[str, Any], prefix: str, n_out: int) -> OffsetLearner:
    policy = _read_policy(r, raw, prefix)
    centres, coefficients, widths = _read_terms(r, raw, prefix, n_out, policy.per_joint)
    budget = r.get(raw, "budget", prefix, kind=int, optional=True)
    return _learner_from_terms(r, prefix, policy, centres, coefficients, widths,
                               r.finite(raw, "learning_rate", prefix),
                               r.finite(raw, "regularization", prefix), budget)


def _learner_from_terms(r: _Reader, prefix: str, policy: FixedWidth | FixedCurvature, centres: np.ndarray,
                        coefficients: np.ndarray, widths: np.ndarray, learning_rate: float,
                        regularization: float, budget: int | None) -> OffsetLearner:
    try:
        return OffsetLearner.from_terms(centres, coefficients, widths, policy, learning_rate=learning_rate,
                                        regularization=regularization, budget=budget)
    except (RetargetError, ValueError) as exc:
        raise RetargetError(f"{r.path}: '{prefix.rstrip('.')}' cannot be rebuilt ({clipped(str(exc))})") from None


def _read_prior(r: _Reader, raw: dict[str, Any], prefix: str, joint_names: tuple[str, ...]) -> Prior:
    kind = r.get(raw, "kind", prefix, kind=str)
    name = r.get(raw, "name", prefix, kind=str)
    names = _names(r, r.get(raw, "joint_names", prefix, kind=list), prefix + "joint_names")
    if names != joint_names:
        raise r.fail(prefix + "joint_names", f"are {list(names)}, the model's robot has {list(joint_names)}")
    if kind == "linear":
        # the matrix's columns are these inputs, in this order: another order would read it wrongly
        inputs = tuple(r.get(raw, "inputs", prefix, kind=list))
        if inputs != OPERATOR_ANGLES:
            raise r.fail(prefix + "inputs", f"is {list(inputs)}; this tool's inputs are {list(OPERATOR_ANGLES)}")
        matrix = r.array(raw, "matrix", prefix, (len(names), len(OPERATOR_ANGLES)))
        bias = r.array(raw, "bias", prefix, (len(names),))
        for key, values in (("matrix", matrix), ("bias", bias)):
            if not np.isfinite(values).all():  # a NaN prior would retarget every frame to NaN
                raise r.fail(prefix + key, "must hold finite numbers")
        return LinearPrior(name, names, matrix, bias, str(r.get(raw, "description", prefix, optional=True) or ""))
    if kind == "model":
        base = _read_prior(r, r.get(raw, "prior", prefix, kind=dict), prefix + "prior.", joint_names)
        offset_raw = r.get(raw, "offset", prefix, kind=dict)
        offset = _read_learner(r, offset_raw, prefix + "offset.", len(names))
        return ModelPrior(name, base, offset, str(raw.get("source") or ""), str(raw.get("source_sha256") or ""),
                          offset_raw)
    raise r.fail(prefix + "kind", f"is {short_repr(kind)}; valid: linear, model")


def _read_examples(r: _Reader, raw: list[Any], joint_names: tuple[str, ...]) -> ExampleSet:
    count = len(raw)
    numbers = np.zeros(count, dtype=int)
    times = np.zeros(count, dtype=np.int64)
    t_s = np.zeros(count)
    frames = np.zeros(count, dtype=np.int64)
    dropped = np.zeros(count, dtype=bool)
    x = np.zeros((count, len(OPERATOR_ANGLES)))
    targets = np.full((count, len(joint_names)), np.nan)
    for i, item in enumerate(raw):
        prefix = f"examples[{i}]."
        numbers[i] = r.get(item, "number", prefix, kind=int)
        times[i] = r.get(item, "time_ns", prefix, kind=int)  # safe_yaml: within int64
        t_s[i] = r.finite(item, "t_s", prefix)
        frames[i] = r.get(item, "frame", prefix, kind=int)  # -1: no frame
        dropped[i] = bool(r.get(item, "dropped", prefix, kind=bool))
        x[i] = r.array(item, "x", prefix, (len(OPERATOR_ANGLES),))
        for joint, value in (r.get(item, "targets", prefix, kind=dict) or {}).items():
            if joint not in joint_names:
                raise r.fail(f"{prefix}targets.{joint}", f"is not a robot joint; valid: {', '.join(joint_names)}")
            value = r.get(item["targets"], joint, f"{prefix}targets.", kind=(int, float))
            targets[i, joint_names.index(joint)] = float(value)
    return ExampleSet(numbers, times, t_s, frames, x, targets, joint_names, dropped)


def _read_snapshots(r: _Reader, raw: Any, offset_raw: dict[str, Any], final: OffsetLearner,
                    n_out: int) -> Snapshots | None:
    if raw is None:
        return None
    prefix = "snapshots."
    history_raw = r.get(raw, "history", prefix)
    per_joint = final.policy.per_joint
    if history_raw == "offset":
        centres, coefficients, widths = _read_terms(r, offset_raw, "offset.", n_out, per_joint)
    else:
        centres, coefficients, widths = _read_terms(r, history_raw, prefix + "history.", n_out, per_joint)
    steps_raw = r.get(raw, "steps", prefix, kind=list)
    if not steps_raw:
        raise r.fail(prefix + "steps", "is empty (the untrained snapshot 0 is always written)")
    steps, times, numbers = [], [], []
    for k, step in enumerate(steps_raw):
        where = f"{prefix}steps[{k}]."
        if k:
            times.append(r.get(step, "time_ns", where, kind=int))
            numbers.append(r.get(step, "number", where, kind=int))
        if isinstance(step, dict) and "terms" in step:
            steps.append(SnapshotStep(0, 0, 1.0, _read_terms(r, step["terms"], where + "terms.", n_out, per_joint)))
            continue
        first = r.get(step, "first", where, kind=int)
        stop = r.get(step, "stop", where, kind=int)
        if not 0 <= first <= stop <= centres.shape[0]:
            raise r.fail(where + "stop", f"range {first}..{stop} is outside the {centres.shape[0]} history terms")
        steps.append(SnapshotStep(first, stop, r.finite(step, "scale", where)))
    history = SnapshotHistory(centres, coefficients, widths, tuple(steps))
    try:
        return snapshots_from_history(np.asarray(times, dtype=np.int64), np.asarray(numbers, dtype=int),
                                      history, final)
    except (RetargetError, ValueError) as exc:
        raise RetargetError(f"{r.path}: 'snapshots' cannot be rebuilt ({clipped(str(exc))})") from None


def _read_rows(r: _Reader, raw: list[Any]) -> tuple[ExampleRow, ...]:
    rows = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise r.fail(f"report[{i}]", "must be a mapping")
        try:
            rows.append(ExampleRow(
                number=int(item["number"]), t_s=float(item["t_s"]),
                x=tuple(float(item[name]) for name in OPERATOR_ANGLES), dropped=bool(item["dropped"]),
                residual_before=float(item["residual_before"]), residual_after=float(item["residual_after"]),
                width=float(item["width"]), sigma=float(item["sigma"]),
                max_curvature=float(item["max_curvature"]), notes=str(item.get("notes") or ""),
            ))
        except (KeyError, TypeError, ValueError) as exc:
            raise r.fail(f"report[{i}]", f"is incomplete or not numeric ({exc})") from None
    return tuple(rows)
