"""`retarget sweep`: compare-kernels over a corpus of sessions, as Dask tasks (no rerun here).

Three stages, each a plain function that a Dask worker runs (``extract_task``, ``evaluate_task``)
or the driver runs (``aggregate``); ``run_sweep`` submits them to a ``distributed.Client``, the same
code path whether the client is a LocalCluster the command started or a cluster given by address.

- **extract** (one task per session file x robot config): reads the log once through the commands'
  shared loading (``commands.common.load_inputs``, i.e. ``logs.reader.read_session``) and caches the
  arrays every later stage needs in one ``.npz`` in the cache folder: frame times ``(F,)`` int64 ns,
  arm angles ``(F, 4)`` rad, intended poses ``(F, n)`` rad (simulated sessions), joint limits
  ``(n, 2)``, the usable examples in time order (``x`` ``(E, 4)``, targets ``(E, n)``, NaN = joint not
  named, their numbers), every prior of the config (``A`` ``(n, 4)``, ``b`` ``(n,)``) and metadata (JSON).
  The file is keyed by the log's sha256, the config's sha256 and the tool version
  (``<log>_<config>_<version>+<code fingerprint>.npz``); a second run finds it without decoding the log (it hashes
  the file, which is what the key needs). Paths travel between driver and workers, never bytes.
- **evaluate** (one task per cached session x prior x block of method settings, blocks sized so a
  task takes about ``BLOCK_SECONDS``): trains and measures each method with compare-kernels' code
  (the adapter below) and stores the block's rows in the cache (``cells/<session key>/<block>.json``),
  so an interrupted or repeated sweep reuses every cell already done.
- **aggregate**: rows into one Parquet table (pyarrow), sorted by (session, robot, prior, method
  kind, width, curvature), so the same corpus and grid give the same bytes.

Failures are rows: a session that cannot be read, or trained, gives a row whose ``error`` column
holds the one-line message (the sweep goes on); with ``strict`` (``--strict``) so does a damaged
log (CRC failures, lost chunks: the message ``--strict`` gives elsewhere), instead of being
evaluated. The cache entry records the log's damage (``meta["damage"]``), so a strict run refuses a
damaged session whose entry and cells a non-strict run left, and never reuses them; a worker lost mid-task is rescheduled by Dask
(``retries``). BLAS runs one thread per worker process (distributed's nanny sets
``OMP/MKL/OPENBLAS_NUM_THREADS=1`` before the worker starts; the command's LocalCluster sets it too).

Units: widths ``w = 1/sigma^2`` (1/rad^2), curvatures rad/rad^2, errors rad, accelerations rad/s^2.
"""

from __future__ import annotations

import functools
import glob
import hashlib
import json
import math
import os
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import __version__
from .errors import RetargetError, clipped, short_repr

#: Target duration of one evaluate task (s); the block size follows from ``SECONDS_PER_FRAME_METHOD``.
BLOCK_SECONDS = 1.0
#: Measured cost of training and measuring one method, per session frame (s), on this 2-core machine
#: (0.04-0.07 s per method on the 3,641-frame sample): what block sizing assumes.
SECONDS_PER_FRAME_METHOD = 1.5e-5
#: Dask retries of a task whose worker was lost (or that raised outside our own error handling).
RETRIES = 2

#: The Parquet table's columns in order, with their pyarrow types (see ``SCHEMA_DOC``).
COLUMNS: tuple[tuple[str, str], ...] = (
    ("session", "string"), ("sha256", "string"), ("user", "string"), ("robot", "string"),
    ("prior", "string"), ("method", "string"), ("kind", "string"), ("width", "float64"),
    ("curvature", "float64"), ("role", "string"), ("examples", "int64"), ("frames", "int64"),
    ("loo_error", "float64"), ("visited_error", "float64"), ("far_error", "float64"),
    ("far_change", "float64"), ("max_curvature", "float64"), ("curvature_bound", "float64"),
    ("peak_acceleration", "float64"), ("peak_offset_acceleration", "float64"),
    ("peak_acceleration_filtered", "float64"), ("p99_acceleration_filtered", "float64"),
    ("peak_offset_acceleration_filtered", "float64"), ("p99_offset_acceleration_filtered", "float64"),
    ("reach_median", "float64"), ("clamped_frames", "int64"), ("examples_needed", "int64"),
    ("error", "string"),
)
METRICS = ("loo_error", "visited_error", "far_error", "far_change", "max_curvature", "peak_acceleration",
           "peak_offset_acceleration", "peak_acceleration_filtered", "p99_acceleration_filtered",
           "peak_offset_acceleration_filtered", "p99_offset_acceleration_filtered", "reach_median", "clamped_frames",
           "examples_needed")
KIND_ORDER = ("prior", "fixed-width", "fixed-curvature", "global-offset", "batch-ridge")

#: Settings a grid may set for every online method (the config's kernel block gives the rest).
SETTING_KEYS = ("learning_rate", "regularization", "max_width", "min_width", "per_joint")
GRID_KEYS = ("methods", "configs", "priors", "settings")
#: Which parameter list each method kind takes in a grid.
KIND_PARAMETER = {"prior": None, "fixed-width": "widths", "fixed-curvature": "curvatures",
                  "global-offset": None, "batch-ridge": "widths"}


# ----------------------------------------------------------------------------- the corpus


def session_suffixes() -> tuple[str, ...]:
    """The file suffixes the session reader reads (``logs.reader.SESSION_SUFFIXES``)."""
    from .logs.reader import SESSION_SUFFIXES

    return tuple(SESSION_SUFFIXES)


def _search(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    """Session files under ``folder`` (recursively), by suffix (a rosbag2 recording's ``.db3`` inside it)."""
    found = []
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        found += [Path(root) / f for f in files if Path(f).suffix.lower() in suffixes]
    return found


def find_sessions(corpus: Sequence[str]) -> list[Path]:
    """Session files named by ``corpus``: files, folders (searched recursively for every suffix the
    reader reads) and glob patterns; sorted and unique. A name that matches nothing is an error."""
    suffixes = session_suffixes()
    found: list[Path] = []
    for item in corpus:
        path = Path(item)
        if path.is_dir():
            found += _search(path, suffixes)
        elif path.is_file():
            found.append(path)
        elif glob.has_magic(item):
            matches = sorted(Path(m) for m in glob.glob(item, recursive=True))
            if not matches:
                raise RetargetError(f"CORPUS {item}: the pattern matches no file")
            for match in matches:
                found += _search(match, suffixes) if match.is_dir() else [match]
        else:
            raise RetargetError(f"CORPUS {item}: no such file, folder or pattern")
    unique = sorted(dict.fromkeys(found), key=str)
    if not unique:
        raise RetargetError(f"CORPUS {' '.join(corpus)}: no session files ({', '.join(suffixes)}) found")
    return unique


# ----------------------------------------------------------------------------- the grid


@dataclass(frozen=True)
class MethodSetting:
    """One method of the sweep: ``kind`` (``compare.METHOD_KINDS``), width w (1/rad^2), curvature c."""

    kind: str
    width: float | None = None
    curvature: float | None = None
    role: str = ""  # "" or a rival's role (``compare.RIVAL_ROLES``: matched-curvature, ...)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "width": self.width, "curvature": self.curvature, "role": self.role}


@dataclass(frozen=True)
class Grid:
    """What to cross: methods (None: compare-kernels' defaults per config), robot configs (None: the
    one each log names), priors (None: the one each log records), and learner settings overrides."""

    methods: tuple[MethodSetting, ...] | None = None
    configs: tuple[str, ...] | None = None
    priors: tuple[str, ...] | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        return {"methods": None if self.methods is None else [m.as_dict() for m in self.methods],
                "configs": None if self.configs is None else list(self.configs),
                "priors": None if self.priors is None else list(self.priors), "settings": dict(self.settings)}


def load_grid(path: Path | None) -> Grid:
    """Read and validate a grid YAML (None: the defaults). Every error names the file and the key.

    ::

        methods:                  # kinds to cross, each with its parameter list
          fixed-width: {widths: [1, 4, 16]}
          fixed-curvature: {curvatures: [0.5, 1, 2, 4]}
          batch-ridge: {widths: [4]}
          prior: {}
          global-offset: {}
        configs: [herb, iiwa14]   # optional: robot configs (names or paths); default the log's
        priors: [unnatural]       # optional: priors of the config; default the one the log records
        settings: {learning_rate: 1.0, regularization: 0.0}   # optional
    """
    if path is None:
        return Grid()
    from .commands.paths import check_input

    check_input(path, "grid file", "--grid")
    from .safe_yaml import CONFIG_LIMITS, load_yaml

    raw = load_yaml(path, "grid", CONFIG_LIMITS, label=f"--grid {path}")  # bounded (safe_yaml)
    where = f"--grid {path}"
    if not isinstance(raw, dict):
        raise RetargetError(f"{where}: expected a mapping with keys {', '.join(GRID_KEYS)}")
    unknown = [k for k in raw if k not in GRID_KEYS]
    if unknown:
        raise RetargetError(f"{where}: unknown key {short_repr(unknown[0])}; valid: {', '.join(GRID_KEYS)}")
    methods = None
    if raw.get("methods") is not None:
        methods = _grid_methods(raw["methods"], where)
    configs = _names(raw.get("configs"), f"{where}: configs")
    priors = _names(raw.get("priors"), f"{where}: priors")
    settings = raw.get("settings") or {}
    if not isinstance(settings, dict):
        raise RetargetError(f"{where}: settings must be a mapping of {', '.join(SETTING_KEYS)}")
    bad = [k for k in settings if k not in SETTING_KEYS]
    if bad:
        raise RetargetError(f"{where}: settings.{clipped(str(bad[0]), 80)} is not a setting; valid: {', '.join(SETTING_KEYS)}")
    for key, value in settings.items():
        if key == "per_joint":
            if not isinstance(value, bool):
                raise RetargetError(f"{where}: settings.per_joint must be true or false, got {short_repr(value)}")
        elif value is not None and not (_is_number(value) and math.isfinite(value) and value >= 0):
            raise RetargetError(f"{where}: settings.{key} must be a number >= 0, got {short_repr(value)}")
    return Grid(methods, configs, priors, dict(settings))


def _grid_methods(raw: Any, where: str) -> tuple[MethodSetting, ...]:
    if not isinstance(raw, dict) or not raw:
        raise RetargetError(f"{where}: methods must map kinds ({', '.join(KIND_PARAMETER)}) to their parameters")
    out: list[MethodSetting] = []
    for kind, params in raw.items():
        if kind not in KIND_PARAMETER:
            raise RetargetError(f"{where}: methods.{clipped(str(kind), 80)} is not a method kind; valid: {', '.join(KIND_PARAMETER)}")
        params = params or {}
        wanted = KIND_PARAMETER[kind]
        if not isinstance(params, dict) or any(k != wanted for k in params):
            valid = wanted or "none"
            raise RetargetError(f"{where}: methods.{kind} takes the parameter list {valid}, got {short_repr(params)}")
        if wanted is None:
            out.append(MethodSetting(kind))
            continue
        values = params.get(wanted)
        if not isinstance(values, list) or not values:
            raise RetargetError(f"{where}: methods.{kind}.{wanted} must be a non-empty list of numbers > 0")
        for v in values:
            if not (_is_number(v) and math.isfinite(v) and v > 0):
                raise RetargetError(f"{where}: methods.{kind}.{wanted}: every value must be a number > 0, got {short_repr(v)}")
        for v in dict.fromkeys(float(v) for v in values):
            out.append(MethodSetting(kind, width=v) if wanted == "widths" else MethodSetting(kind, curvature=v))
    return tuple(out)


def _names(raw: Any, where: str) -> tuple[str, ...] | None:
    if raw is None:
        return None
    if not isinstance(raw, list) or not raw or not all(isinstance(v, str) and v for v in raw):
        raise RetargetError(f"{where} must be a non-empty list of names")
    return tuple(dict.fromkeys(raw))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# ----------------------------------------------------------------------------- compare-kernels adapter
# The one place that knows compare.py's API: the default methods of compare-kernels and their metrics
# on one session's arrays.


def compare_kernels_adapter(meta: dict[str, Any], arrays: dict[str, np.ndarray], prior: str,
                            settings: dict[str, Any],
                            methods: Sequence[MethodSetting] | None = None) -> Any:
    """compare-kernels on one cached session (``meta``, ``arrays`` as ``load_cached`` gives them) under
    the config prior named ``prior``, with learner ``settings`` (``compare.LearnerSettings`` fields).

    Without ``methods``: compare-kernels' default methods for this session (``compare.session_methods``
    at the config's kernel width w and curvature c: the prior, the width and curvature sweeps spanning
    the session's correction sizes, the matched rivals of c, the global offset, batch ridge at w), as
    ``MethodSetting``. With ``methods``: one dict of compare-kernels' metrics per method
    (``compare.evaluate_methods``; ``METRICS`` keys and ``curvature_bound``, None where not measurable).
    """
    from . import compare
    from .priors import LinearPrior

    index = [str(p) for p in arrays["prior_names"].tolist()].index(prior)
    names = tuple(str(n) for n in arrays["joint_names"].tolist())
    linear = LinearPrior(prior, names, arrays["prior_matrices"][index], arrays["prior_biases"][index])
    problem = compare.ComparisonInput(
        joint_names=names, prior=linear, example_x=arrays["example_x"], example_targets=arrays["example_targets"],
        example_indices=arrays["example_numbers"], frames_x=arrays["angles"], times_ns=arrays["times_ns"],
        limits=arrays["limits"], intended=arrays["intended"] if arrays["intended"].size else None,
        settings=compare.LearnerSettings(**settings),
    )
    if methods is None:
        w, c = float(meta["kernel"]["width"]), float(meta["kernel"]["curvature"])
        return tuple(MethodSetting(m.kind, m.width, m.curvature, m.role)
                     for m in compare.session_methods(problem, w, c, curve_rivals=True))
    specs = [compare.MethodSpec(m.kind, m.width, m.curvature, m.role) for m in methods]
    keys = METRICS + ("curvature_bound",)
    return [{key: d.get(key) for key in keys} for d in compare.evaluate_methods(problem, specs)]


# ----------------------------------------------------------------------------- stage 1: extract


def cache_key(log_sha256: str, config_sha256: str, version: str | None = None) -> str:
    """The cache entry's name: the log's hash, the config's hash and the tool version, which is
    ``<__version__>+<code fingerprint>``: the version number alone stays 0.1.0 while the code that
    reads logs and computes metrics changes, and a cache from older code would be reused."""
    version = version or f"{__version__}+{code_fingerprint()}"
    return f"{log_sha256}_{config_sha256[:16]}_{version}"


@functools.cache
def code_fingerprint() -> str:
    """The first 12 hex digits of the sha256 over the package's Python sources (path, then bytes)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for source in sorted(root.rglob("*.py")):
        digest.update(source.relative_to(root).as_posix().encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()[:12]


def _robot_hint_path(cache_dir: Path, log_sha256: str) -> Path:
    """Where extract records which config a log names (so a re-run finds its key without reading it)."""
    return cache_dir / "robots" / f"{log_sha256}.txt"


def extract_task(path: str, config: str | None, cache_dir: str, priors: Sequence[str] | None = None,
                 overrides: dict[str, Any] | None = None, defaults: bool = True,
                 strict: bool = False) -> dict[str, Any]:
    """Read one session (unless cached) and return its cache entry's path, metadata, the cells
    already evaluated and, with ``defaults``, compare-kernels' default methods for each prior to
    evaluate (``priors``, default the one the log records) under the grid's learner ``overrides``.
    A user error (unreadable log, wrong robot, with ``strict`` a damaged log) comes back as
    ``{"error": ...}``."""
    outcome = _extract(path, config, cache_dir, strict)
    if "error" in outcome or not defaults:
        return outcome
    try:
        outcome["methods"] = _default_methods(outcome, priors, overrides or {})
    except Exception as exc:  # noqa: BLE001 - a session whose methods cannot be set up is an error row
        return {"path": path, "config": config, "sha256": outcome.get("sha256"),
                "error": f"{path}: {type(exc).__name__}: {exc}" if not isinstance(exc, RetargetError) else str(exc)}
    return outcome


def _default_methods(outcome: dict[str, Any], priors: Sequence[str] | None,
                     overrides: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """prior -> compare-kernels' default methods for the session (as dicts), cached beside the entry."""
    settings = learner_settings(outcome["kernel"], overrides)
    out: dict[str, list[dict[str, Any]]] = {}
    arrays = None
    for prior in priors or (outcome["prior"],):
        if prior not in outcome["priors"] or outcome["examples"] == 0:
            continue  # the driver writes the error row
        digest = hashlib.sha256(json.dumps([prior, settings], sort_keys=True).encode()).hexdigest()[:16]
        target = Path(outcome["cache"]).with_name(f"{outcome['key']}.methods-{digest}.json")
        if target.is_file():
            out[prior] = json.loads(target.read_text())
            continue
        if arrays is None:
            _, arrays = load_cached(outcome["cache"])
        methods = [m.as_dict() for m in compare_kernels_adapter(outcome, arrays, prior, settings)]
        _write_text(target, json.dumps(methods, sort_keys=True))
        out[prior] = methods
    return out


def _extract(path: str, config: str | None, cache_dir: str, strict: bool = False) -> dict[str, Any]:
    """The extract stage proper: the cache entry (read the log if there is none) and its done cells.
    ``strict``: a damaged log is an error, whether read now or found in the cache (its recorded damage)."""
    from .commands.common import strict_refusal
    from .config import load_robot_config
    from .fileio import sha256_of_file

    cache = Path(cache_dir)
    started = time.perf_counter()
    try:
        log_sha = sha256_of_file(path)
    except OSError as exc:
        return {"path": path, "config": config, "error": f"{path}: cannot read ({exc.strerror})"}
    try:
        hint = _robot_hint_path(cache, log_sha)
        name = config if config is not None else (hint.read_text().strip() if hint.is_file() else None)
        if name is not None:
            robot = load_robot_config(name)
            entry = cache / f"{cache_key(log_sha, robot.sha256)}.npz"
            if entry.is_file():
                meta = json.loads(str(np.load(entry, allow_pickle=False)["meta"]))
                if strict and meta.get("damage"):  # a non-strict run's entry: refused, its cells not reused
                    raise strict_refusal(path, meta["damage"])
                return {**meta, "path": path, "cache": str(entry), "reused": True,
                        "done": _done_cells(cache, meta["key"]), "seconds": time.perf_counter() - started}
        meta, arrays = _read_session(Path(path), config, strict)
        meta["sha256"] = log_sha
        meta["key"] = cache_key(log_sha, meta["config_sha256"])
        entry = cache / f"{meta['key']}.npz"
        _write_npz(entry, arrays, meta)
        if config is None:
            _write_text(hint, meta["named_config"])
        return {**meta, "path": path, "cache": str(entry), "reused": False, "done": _done_cells(cache, meta["key"]),
                "seconds": time.perf_counter() - started}
    except RetargetError as exc:
        return {"path": path, "config": config, "sha256": log_sha, "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a corpus job reports a broken session and goes on
        return {"path": path, "config": config, "sha256": log_sha, "error": f"{path}: {type(exc).__name__}: {exc}"}


def _read_session(path: Path, config: str | None, strict: bool = False) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The log's arrays and metadata (what the cache holds); user errors (with ``strict``, damage)
    are RetargetErrors. Without ``strict`` damage is warned about (``check_damage``) and recorded."""
    from dataclasses import asdict

    from .commands.common import damage_text, load_inputs
    from .config import DEFAULT_CONFIG
    from .priors import LinearPrior

    inputs = load_inputs(path, config, None, strict=strict)
    ex = inputs.examples
    used = np.flatnonzero(ex.used & np.isfinite(ex.x).all(axis=1))
    used = used[np.argsort(ex.times_ns[used], kind="stable")]
    cfg = inputs.config
    n = len(cfg.arm_joints)
    priors = {}
    for name in cfg.priors:
        p = LinearPrior.from_config(cfg, name)
        priors[name] = (np.asarray(p.matrix, float), np.asarray(p.bias, float))
    arrays = {
        "times_ns": np.asarray(inputs.session.times_ns, np.int64),
        "angles": np.asarray(inputs.angles, float),
        "intended": np.zeros((0, n)) if inputs.intended is None else np.asarray(inputs.intended, float),
        "limits": np.asarray(inputs.limits, float),
        "example_x": np.asarray(ex.x[used], float).reshape(-1, 4),
        "example_targets": np.asarray(ex.targets[used], float).reshape(-1, n),
        "example_numbers": np.asarray(ex.numbers[used], np.int64),
        "joint_names": np.asarray(cfg.arm_joints, dtype=str),
        "prior_names": np.asarray(list(priors), dtype=str),
        "prior_matrices": np.stack([priors[p][0] for p in priors]) if priors else np.zeros((0, n, 4)),
        "prior_biases": np.stack([priors[p][1] for p in priors]) if priors else np.zeros((0, n)),
    }
    metadata = dict(inputs.session.metadata)
    preset = Path(str(cfg.path)).stem
    kernel = asdict(cfg.kernel)
    recorded = metadata.get("operator_prior")
    meta = {
        "config": preset, "config_path": str(cfg.path), "config_sha256": cfg.sha256,
        "named_config": config or inputs.session.robot or DEFAULT_CONFIG, "robot_name": cfg.name,
        "user": str(metadata.get("operator") or metadata.get("user") or ""),
        "prior": recorded if recorded in cfg.priors else cfg.default_prior,
        "priors": list(priors), "kernel": kernel, "frames": int(arrays["times_ns"].shape[0]),
        "examples": int(used.size), "metadata": metadata, "notes": list(inputs.angle_notes),
        "tool": f"retarget {__version__}", "damage": damage_text(inputs.session),
    }
    return meta, arrays


def _write_npz(target: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """``np.savez`` to a temporary file beside ``target``, renamed when complete (workers race safely)."""
    from .fileio import partial_prefix

    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=partial_prefix(target), suffix=".partial", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, meta=np.asarray(json.dumps(meta, sort_keys=True)), **arrays)
        _readable(tmp)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_text(target: Path, text: str) -> None:
    from .fileio import partial_prefix

    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=partial_prefix(target), suffix=".partial", dir=target.parent)
    with os.fdopen(fd, "w") as handle:
        handle.write(text)
    _readable(tmp)
    os.replace(tmp, target)


def _readable(path: str | Path) -> None:
    """mkstemp makes 0600 files; a shared cache needs the permissions an ordinary open() gives."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def load_cached(entry: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A cache entry's metadata and arrays."""
    with np.load(entry, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "meta"}
        meta = json.loads(str(data["meta"]))
    return meta, arrays


# ----------------------------------------------------------------------------- stage 2: evaluate


def cell_id(key: str, prior: str, method: MethodSetting, settings: dict[str, Any]) -> str:
    """A cell's identity: the session's cache key, the prior, the method and the learner settings."""
    text = json.dumps([key, prior, method.as_dict(), settings], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _cells_dir(cache: Path, key: str) -> Path:
    return cache / "cells" / key


def _done_cells(cache: Path, key: str) -> dict[str, dict[str, Any]]:
    """Rows already evaluated for a session, by cell id (from every block file of that session)."""
    done: dict[str, dict[str, Any]] = {}
    folder = _cells_dir(cache, key)
    if not folder.is_dir():
        return done
    for block in sorted(folder.glob("*.json")):
        try:
            for cell, row in json.loads(block.read_text()).items():
                done[cell] = row
        except (OSError, ValueError):
            continue  # a damaged block is evaluated again
    return done


def block_size(frames: int) -> int:
    """Methods per evaluate task so that a task takes about ``BLOCK_SECONDS``."""
    return max(1, int(BLOCK_SECONDS / max(frames * SECONDS_PER_FRAME_METHOD, 1e-9)))


def evaluate_task(entry: str, prior: str, methods: Sequence[MethodSetting], settings: dict[str, Any],
                  cells: Sequence[str], cache_dir: str) -> dict[str, dict[str, Any]]:
    """Train and measure ``methods`` on one cached session under ``prior``; rows by cell id.

    The rows are stored in the cache (one JSON per block) before they are returned; a method that
    fails gives a row with its error.
    """
    meta, arrays = load_cached(entry)
    rows: dict[str, dict[str, Any]] = {}
    try:  # the whole block in one call (the session's far grid and prior computed once) ...
        measured = compare_kernels_adapter(meta, arrays, prior, settings, list(methods))
        for cell, method, metrics in zip(cells, methods, measured):
            rows[cell] = {**_row_base(meta, prior, method), **metrics, "error": None}
    except Exception:  # noqa: BLE001 - ... and method by method when one of them fails
        for cell, method in zip(cells, methods):
            base = _row_base(meta, prior, method)
            try:
                metrics = compare_kernels_adapter(meta, arrays, prior, settings, [method])[0]
                rows[cell] = {**base, **metrics, "error": None}
            except RetargetError as exc:
                rows[cell] = {**base, "error": str(exc)}
            except Exception as exc:  # noqa: BLE001 - a method that cannot be trained is a row, not a crash
                rows[cell] = {**base, "error": f"{type(exc).__name__}: {exc}"}
    good = {c: r for c, r in rows.items() if r["error"] is None}
    if good:
        block = hashlib.sha256("".join(sorted(good)).encode()).hexdigest()[:24]
        target = _cells_dir(Path(cache_dir), meta["key"]) / f"{block}.json"
        _write_text(target, json.dumps(good, sort_keys=True))
    return rows


def _row_base(meta: dict[str, Any], prior: str, method: MethodSetting) -> dict[str, Any]:
    return {"sha256": meta.get("sha256"), "user": meta.get("user"), "robot": meta.get("config"), "prior": prior,
            "method": method_label(method), "kind": method.kind, "width": method.width,
            "curvature": method.curvature, "role": method.role, "examples": meta.get("examples"), "frames": meta.get("frames")}


def method_label(method: MethodSetting) -> str:
    """As compare-kernels labels it: ``fixed-width w=4``, ``fixed-curvature c=2``, ``prior``,
    ``fixed-width w=3.127 (matched curvature)``."""
    from .compare import MethodSpec

    return MethodSpec(method.kind, method.width, method.curvature, method.role).label


def method_group(row: dict[str, Any]) -> str:
    """What the summary compares across sessions: the label, or for a rival (whose width is computed
    per session) its kind and role, e.g. ``fixed-width (matched curvature)``."""
    role = row.get("role") or ""
    if not role:
        return str(row.get("method"))
    from .compare import RIVAL_ROLES

    if row.get("curvature") is not None:  # a matched curve's rival: one group per curvature it meets
        return f"{row.get('kind')} ({RIVAL_ROLES.get(role, role)} to c={float(row['curvature']):g})"
    return f"{row.get('kind')} ({RIVAL_ROLES.get(role, role)})"


def learner_settings(kernel: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``compare.LearnerSettings`` fields from a config's kernel defaults and the grid's overrides."""
    values = {"learning_rate": float(kernel["learning_rate"]), "regularization": float(kernel["regularization"]),
              "max_width": float(kernel["max_width"]),
              "min_width": None if kernel.get("min_width") is None else float(kernel["min_width"]),
              "per_joint": kernel.get("per_joint") == "per-joint"}
    values.update(overrides)
    return values


# ----------------------------------------------------------------------------- stage 3: aggregate


def sort_key(row: dict[str, Any]) -> tuple:
    """Rows in a fixed order: session, robot, prior, kind (compare-kernels' order), width, curvature."""
    kind = row.get("kind")
    return (row.get("session") or "", row.get("robot") or "", row.get("prior") or "",
            KIND_ORDER.index(kind) if kind in KIND_ORDER else -1, row.get("role") or "",
            _num(row.get("width")), _num(row.get("curvature")), row.get("error") or "")


def _num(value: Any) -> float:
    return -1.0 if value is None else float(value)


def table(rows: Iterable[dict[str, Any]], provenance: dict[str, Any]) -> Any:
    """The sorted rows as a pyarrow Table of ``COLUMNS``; ``provenance`` goes into the schema metadata."""
    import pyarrow as pa

    ordered = sorted(rows, key=sort_key)
    fields = [pa.field(name, getattr(pa, kind)()) for name, kind in COLUMNS]
    columns = {}
    for name, kind in COLUMNS:
        values = [_clean(r.get(name), kind) for r in ordered]
        columns[name] = pa.array(values, type=getattr(pa, kind)())
    meta = {b"retarget": json.dumps(provenance, sort_keys=True).encode()}
    return pa.Table.from_pydict(columns, schema=pa.schema(fields, metadata=meta))


def _clean(value: Any, kind: str) -> Any:
    if value is None:
        return None
    if kind == "float64":
        value = float(value)
        return value if math.isfinite(value) or math.isinf(value) else None
    if kind == "int64":
        return int(value)
    return str(value)


def write_parquet(target: Path, tab: Any) -> None:
    """Write the table atomically (fileio.atomic_output); same rows, same bytes."""
    import pyarrow.parquet as pq

    from .fileio import atomic_output

    with atomic_output(target) as tmp:
        pq.write_table(tab, tmp, compression="zstd")


# ----------------------------------------------------------------------------- the driver


@dataclass
class SweepResult:
    """What ``run_sweep`` did: the rows (sorted), counts per stage, and what was reused."""

    rows: list[dict[str, Any]]
    sessions: int
    extracted: int
    extract_reused: int
    cells: int
    cells_reused: int
    errors: int
    seconds: float
    provenance: dict[str, Any]


@dataclass
class Progress:
    """Callbacks the driver calls (the command draws bars on stderr); all optional."""

    start: Callable[[str, int], None] = lambda stage, total: None
    total: Callable[[str, int], None] = lambda stage, total: None
    advance: Callable[[str, int], None] = lambda stage, n: None


def run_sweep(client: Any, sessions: Sequence[Path], grid: Grid, cache_dir: Path,
              progress: Progress | None = None, strict: bool = False) -> SweepResult:
    """Extract every session, evaluate every (session, prior, method) cell not already in the cache,
    and return the rows sorted (``sort_key``). ``client`` is a ``distributed.Client``. ``strict``:
    a damaged log is an error row (``--strict``), not evaluated."""
    from distributed import as_completed

    progress = progress or Progress()
    started = time.perf_counter()
    cache = Path(cache_dir).resolve()
    cache.mkdir(parents=True, exist_ok=True)
    configs: Sequence[str | None] = grid.configs or (None,)
    jobs = [(str(path), cfg) for path in sessions for cfg in configs]
    progress.start("extract", len(jobs))
    progress.start("evaluate", 0)
    # Task keys are unique per run: two sweeps on one shared cluster must never share results.
    run = uuid.uuid4().hex[:12]
    futures = {client.submit(extract_task, str(Path(p).resolve()), cfg, str(cache), grid.priors, grid.settings,
                             grid.methods is None, strict, retries=RETRIES, pure=False,
                             key=f"extract-{run}-{i}"): (p, cfg)
               for i, (p, cfg) in enumerate(jobs)}
    rows: list[dict[str, Any]] = []
    futures_eval: dict[Any, tuple[str, list[dict[str, Any]]]] = {}
    counts = {"extracted": 0, "extract_reused": 0, "cells": 0, "cells_reused": 0}
    pending = as_completed(list(futures))
    evaluate_total = 0
    block_index = 0
    for future in pending:
        try:
            outcome = future.result()
        except Exception as exc:  # noqa: BLE001 - the engine gave up (e.g. workers lost beyond retries)
            outcome = {"error": f"{type(exc).__name__}: {' '.join(str(exc).split())}"}
            if future in futures:
                outcome["path"] = futures[future][0]
            else:
                session, bases = futures_eval[future]
                outcome = {c: {**b, "error": f"{session}: evaluate task failed: {outcome['error']}"}
                           for c, b in enumerate(bases)}
        if future in futures:
            outcome["session"] = futures[future][0]  # as the corpus named it (the task got it resolved)
            progress.advance("extract", 1)
            if "error" in outcome:
                rows.append(_error_row(outcome, None))
                continue
            counts["extracted" if not outcome["reused"] else "extract_reused"] += 1
            submitted = _submit_cells(client, outcome, grid, cache, rows, counts, f"{run}-{block_index}")
            for fut, session, bases in submitted:
                futures_eval[fut] = (session, bases)
                pending.add(fut)
            block_index += len(submitted)
            evaluate_total += len(submitted)
            progress.total("evaluate", evaluate_total)
        else:
            session, _ = futures_eval.pop(future)
            for row in outcome.values():
                rows.append({**row, "session": session})
            progress.advance("evaluate", 1)
    errors = sum(1 for r in rows if r.get("error"))
    provenance = {"tool": f"retarget {__version__}", "grid": grid.describe(),
                  "sessions": [str(s) for s in sessions], "strict": strict}
    return SweepResult(sorted(rows, key=sort_key), len(sessions), counts["extracted"], counts["extract_reused"],
                       counts["cells"], counts["cells_reused"], errors, time.perf_counter() - started, provenance)


def _submit_cells(client: Any, outcome: dict[str, Any], grid: Grid, cache: Path, rows: list[dict[str, Any]],
                  counts: dict[str, int], prefix: str) -> list[tuple[Any, str, list[dict[str, Any]]]]:
    """Rows for cells already done; evaluate tasks (blocks) for the rest. Returns (future, session, the
    block's rows without metrics, for error rows if the engine gives the task up)."""
    session = outcome["session"]
    settings = learner_settings(outcome["kernel"], grid.settings)
    submitted = []
    for prior in grid.priors or (outcome["prior"],):
        base = {"session": session, "sha256": outcome["sha256"], "user": outcome["user"],
                "robot": outcome["config"], "prior": prior, "examples": outcome["examples"],
                "frames": outcome["frames"]}
        if prior not in outcome["priors"]:
            rows.append({**base, "error": f"{session}: config {outcome['config']} has no prior {prior!r}; "
                                          f"valid: {', '.join(outcome['priors'])}"})
            continue
        if outcome["examples"] == 0:
            rows.append({**base, "error": f"{session}: the session has no usable examples to compare kernels on"})
            continue
        methods = grid.methods or tuple(MethodSetting(**m) for m in outcome["methods"][prior])
        todo: list[tuple[str, MethodSetting]] = []
        for method in methods:
            cell = cell_id(outcome["key"], prior, method, settings)
            counts["cells"] += 1
            if cell in outcome["done"]:
                counts["cells_reused"] += 1
                rows.append({**outcome["done"][cell], "session": session})
            else:
                todo.append((cell, method))
        size = block_size(outcome["frames"])
        for start in range(0, len(todo), size):
            chunk = todo[start:start + size]
            fut = client.submit(evaluate_task, outcome["cache"], prior, [m for _, m in chunk], settings,
                                [c for c, _ in chunk], str(cache), retries=RETRIES, pure=False,
                                key=f"evaluate-{prefix}-{len(submitted)}")
            submitted.append((fut, session, [{**_row_base(outcome, prior, m), "session": session} for _, m in chunk]))
    return submitted


def _error_row(outcome: dict[str, Any], prior: str | None) -> dict[str, Any]:
    return {"session": outcome.get("session") or outcome.get("path"), "sha256": outcome.get("sha256"),
            "robot": outcome.get("config"), "prior": prior, "error": outcome["error"]}


# ----------------------------------------------------------------------------- clusters


def local_cluster(workers: int) -> Any:
    """A LocalCluster of ``workers`` processes, one thread each, BLAS one thread, no dashboard."""
    from distributed import LocalCluster

    blas = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    # Loopback only; the scheduler's HTTP server (health routes) on a free port, not 8787, so two
    # sweeps on one machine do not collide; no dashboard.
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                        silence_logs=50, env=blas)


def connect(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    """A ``distributed.Client`` and the cluster it owns (None for ``--scheduler ADDRESS``)."""
    from distributed import Client

    if scheduler is None:
        cluster = local_cluster(workers)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as exc:  # ValueError: not an address (no port, unknown scheme)
        raise RetargetError(f"--scheduler {scheduler}: cannot connect ({' '.join(str(exc).split())}); "
                            "give the scheduler's address, e.g. tcp://HOST:8786") from None


# ----------------------------------------------------------------------------- the summary


#: Metrics the summary table shows (the JSON has every metric of ``METRICS``).
SUMMARY_METRICS = ("visited_error", "far_error", "far_change", "loo_error", "max_curvature", "peak_acceleration")


def error_metric(rows: Sequence[dict[str, Any]]) -> str:
    """The error that ranks methods: ``visited_error`` when any session has an intended mapping, else
    ``loo_error`` (a real log has no intent to measure against)."""
    return "visited_error" if any(_finite(r.get("visited_error")) for r in rows) else "loo_error"


def _finite(value: Any) -> bool:
    return value is not None and isinstance(value, (int, float)) and math.isfinite(value)


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per method across sessions: median and IQR (25th, 75th percentile) of each metric; wins of
    each fixed-curvature setting over its matched fixed-width rival; paired tests across sessions.

    - A cell is one (session, robot, prior); methods are compared within a cell only.
    - Matched rival: in the same cell, the fixed-width method (a sweep point or a computed rival)
      whose achieved ``max_curvature`` is nearest the fixed-curvature method's in ratio
      (|log k_w/k_c|); for the reference curvature that is compare-kernels' matched-curvature rival
      (same achieved curvature within 2 %). The fixed-curvature method wins when its ranking error
      (``error_metric``) is lower, loses when higher.
    - Methods are grouped across sessions by label; rivals, whose widths are computed per session, by
      their role (``method_group``).
    - Paired tests: for each method against the prior, and for each fixed-curvature setting against
      its matched rivals, the differences (method - reference) of the ranking error over cells, with
      the study's paired comparison (``study_stats.paired_comparison``): median difference and its
      distribution-free 95% interval, the cells where each is better, sign test and Wilcoxon p.
    """
    good = [r for r in rows if not r.get("error") and r.get("method")]
    metric = error_metric(good)
    by_method: dict[str, list[dict[str, Any]]] = {}
    for r in sorted(good, key=sort_key):
        by_method.setdefault(method_group(r), []).append(r)
    order = sorted(by_method, key=lambda m: sort_key({**by_method[m][0], "session": "", "robot": "", "prior": "",
                                                      "width": None if by_method[m][0].get("role") else
                                                      by_method[m][0].get("width")}))
    methods = []
    for label in order:
        items = by_method[label]
        stats = {}
        for key in METRICS:
            values = np.array([float(r[key]) for r in items if _finite(r.get(key))])
            stats[key] = _quartiles(values)
        rival = bool(items[0].get("role"))
        methods.append({"method": label, "kind": items[0]["kind"], "role": items[0].get("role") or "",
                        "width": None if rival else items[0].get("width"),
                        "curvature": items[0].get("curvature"), "sessions": len(items), "metrics": stats})
    cells: dict[tuple, dict[str, dict[str, Any]]] = {}
    for r in good:
        cells.setdefault((r["session"], r["robot"], r["prior"]), {})[method_group(r)] = r
    matched = _matched(cells, metric)
    paired = [_paired(label, "prior", [(c.get(label), c.get("prior")) for c in cells.values()], metric)
              for label in order if label != "prior"]
    paired += [_paired(m["method"], "matched fixed-width", m.pop("_pairs"), metric) for m in matched]
    return {"error_metric": metric, "rows": len(rows), "error_rows": len(rows) - len(good), "methods": methods,
            "matched_curvature": matched, "paired_tests": paired, "matched_curve": matched_curve_across(cells, metric)}


#: Resamples of the sessions (cells) behind the corpus matched curve's intervals, and their seed.
SESSION_RESAMPLES = 2000
SESSION_SEED = 0


def matched_curve_across(cells: dict[tuple, dict[str, dict[str, Any]]], metric: str,
                         resamples: int = SESSION_RESAMPLES, seed: int = SESSION_SEED,
                         confidence: float = 0.95) -> dict[str, Any]:
    """The matched curve across the corpus: per rival role and curvature ``c``, the cells holding both
    fixed curvature ``c`` and the width matched to it there (a rival row whose ``curvature`` is ``c``,
    ``compare.session_methods(..., curve_rivals=True)``), the paired differences of the ranking error
    (fixed curvature - width), their mean with a percentile interval by bootstrap over the cells
    (``resamples``, the generator seeded afresh per point), the cells where each is lower and the
    two-sided sign test (scipy ``binomtest``, ties dropped); a verdict only where the interval excludes
    zero (``compare.VERDICTS``), and the bands of consecutive curvatures with one verdict."""
    from scipy.stats import binomtest

    from .compare import CURVE_ROLES, VERDICTS, CurvePoint, _verdict, curve_bands

    found: dict[tuple[str, float], list[tuple[float, float, float, float, float]]] = {}
    for cell in cells.values():
        references = {float(r["curvature"]): r for r in cell.values()
                      if r["kind"] == "fixed-curvature" and not r.get("role") and _finite(r.get(metric))}
        for r in cell.values():
            if r["kind"] != "fixed-width" or r.get("role") not in CURVE_ROLES or r.get("curvature") is None:
                continue
            ref = references.get(float(r["curvature"]))
            if ref is None or not _finite(r.get(metric)):
                continue
            found.setdefault((r["role"], float(r["curvature"])), []).append(
                (float(ref[metric]), float(r[metric]), _nan(ref.get("max_curvature")),
                 _nan(ref.get("peak_offset_acceleration_filtered")), 0.0))
    tail = 100.0 * (1.0 - confidence) / 2.0
    points, extra = [], []
    for (role, c), values in sorted(found.items(), key=lambda item: (CURVE_ROLES.index(item[0][0]), item[0][1])):
        a, b, kappa, accel, _ = (np.array(v) for v in zip(*values))
        d = a - b
        low = high = None
        if d.size >= 2:
            draws = np.random.default_rng(seed).integers(0, d.size, (resamples, d.size))
            low, high = (float(v) for v in np.percentile(d[draws].mean(axis=1), [tail, 100.0 - tail]))
        lower, higher = int((d < 0).sum()), int((d > 0).sum())
        p = float(binomtest(lower, lower + higher, 0.5).pvalue) if lower + higher else None
        points.append(CurvePoint(role, c, _median(kappa), _median(accel), None, None,
                                 float(a.mean()), float(b.mean()), float(d.mean()), low, high,
                                 _verdict(low, high) if d.size >= 2 else VERDICTS[2]))
        extra.append({"sessions": int(d.size), "fixed_curvature_lower": lower, "fixed_width_lower": higher,
                      "sign_test_p": p})
    return {"metric": metric, "difference": "mean over cells of fixed curvature c minus the width matched to it",
            "interval": f"{confidence:.0%} percentile bootstrap over cells ({resamples} resamples, seed {seed})",
            "points": [{**{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                            for k, v in point.as_dict().items()}, **more} for point, more in zip(points, extra)],
            "bands": {role: [band.as_dict() for band in curve_bands([p for p in points if p.role == role])]
                      for role in CURVE_ROLES}}


def _nan(value: Any) -> float:
    return float(value) if _finite(value) else math.nan


def _median(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else math.nan


def _quartiles(values: np.ndarray) -> dict[str, float | int | None]:
    if values.size == 0:
        return {"median": None, "q25": None, "q75": None, "n": 0}
    q25, median, q75 = np.percentile(values, [25.0, 50.0, 75.0])
    return {"median": float(median), "q25": float(q25), "q75": float(q75), "n": int(values.size)}


def _matched(cells: dict[tuple, dict[str, dict[str, Any]]], metric: str) -> list[dict[str, Any]]:
    results: dict[str, dict[str, Any]] = {}
    for cell in cells.values():
        widths = [r for r in cell.values() if r["kind"] == "fixed-width" and _finite(r.get("max_curvature"))
                  and r["max_curvature"] > 0 and _finite(r.get(metric))]
        for r in cell.values():
            if r["kind"] != "fixed-curvature" or not widths or not _finite(r.get(metric)):
                continue
            k = r.get("max_curvature")
            if not _finite(k) or k <= 0:
                continue
            rival = min(widths, key=lambda w: (abs(math.log(w["max_curvature"] / k)), w["width"]))
            entry = results.setdefault(r["method"], {"method": r["method"], "wins": 0, "losses": 0, "ties": 0,
                                                     "rivals": {}, "curvature_ratio": [], "_pairs": []})
            a, b = float(r[metric]), float(rival[metric])
            entry["wins" if a < b else "losses" if a > b else "ties"] += 1
            name = method_group(rival)
            entry["rivals"][name] = entry["rivals"].get(name, 0) + 1
            entry["curvature_ratio"].append(float(rival["max_curvature"] / k))
            entry["_pairs"].append((r, rival))
    out = []
    for label in sorted(results, key=lambda m: float(m.split("=")[-1])):
        entry = results[label]
        ratio = np.array(entry.pop("curvature_ratio"))
        entry["rival_curvature_ratio_median"] = float(np.median(ratio))
        out.append(entry)
    return out


def _paired(label: str, reference: str, pairs: Sequence[tuple[Any, Any]], metric: str) -> dict[str, Any]:
    """The paired comparison of ``label`` against ``reference`` over cells, with the study's paired test
    (``study_stats.paired_comparison``: median difference with its distribution-free interval, sessions
    where each is better, two-sided sign test and Wilcoxon signed-rank p)."""
    from .study_stats import paired_comparison

    kept = [(float(a[metric]), float(b[metric])) for a, b in pairs
            if a is not None and b is not None and _finite(a.get(metric)) and _finite(b.get(metric))]
    out: dict[str, Any] = {"method": label, "reference": reference, "metric": metric, "n": len(kept)}
    if not kept:
        return {**out, "median_difference": None, "ci": [None, None], "ci_level": None, "method_better": 0,
                "reference_better": 0, "sign_test_p": None, "wilcoxon_p": None}
    a, b = np.array(kept).T
    c = paired_comparison(a, b, label, reference)
    return {**out, "median_difference": c.median_difference, "ci": list(c.ci), "ci_level": c.ci_level,
            "method_better": c.a_better, "reference_better": c.b_better, "sign_test_p": c.sign_test_p,
            "wilcoxon_p": None if not math.isfinite(c.wilcoxon_p) else c.wilcoxon_p}
