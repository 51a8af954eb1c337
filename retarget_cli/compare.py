"""Kernel policies side by side on one set of examples (pure numpy, no I/O).

The paper's claim (CONVENTIONS section 1) made measurable: fixed-width kernels, fixed-maximum-
curvature kernels (``w_i = c / |a_i|``), a global constant offset and the batch kernel ridge
solution are trained on the same examples and scored with the same metrics.

Invariants:

- Operator poses ``X``: ``(F, 4)`` radians in ``config.OPERATOR_ANGLES`` order; a row with a NaN is an
  undefined pose (a tracker gap) and is skipped by every metric.
- Robot poses ``Q`` and example targets: ``(., n)`` radians in the robot config's ``arm_joints``
  order. An example target NaN means "this example does not name that joint": the joint is not
  asked to change (online: residual 0; batch: offset target 0; global offset: the mean over the
  examples that do name it, 0 if none does) and is not scored.
- Offsets ``o(x) = f(x) - f_prior(x)``; every trained method is a sequence of *snapshots*, the offset
  after ``k = 0..E`` examples (``k = 0`` is the untrained prior).
- Times are int64 nanoseconds; accelerations rad/s^2; distances in operator space are Euclidean
  norms of angle differences (rad); errors are per-frame Euclidean norms over joints (rad), averaged
  over frames (as `retarget train` reports them).

The metric definitions (``METRIC_DEFINITIONS``) are the text that ``--help`` and the README quote.

API (stable; ``retarget sweep`` and the oracle tests build on it; all pure numpy, no I/O, no rerun):

- ``ComparisonInput``: one session's arrays (above). ``LearnerSettings``: eta, lambda, width cap/floor.
- ``session_methods(problem, width, curvature, widths=None, curvatures=None, batch_width=None)``
  -> ``list[MethodSpec]``: compare-kernels' default methods for that session: the prior, the width
  and curvature sweeps (``sweep_grids``: log grids spanning the session's correction sizes, each
  with the reference ``width``/``curvature``), the matched rivals of the reference curvature
  (``rivals_at``: ``matched_rivals`` on the filtered input: same achieved curvature, same filtered peak
  offset acceleration, ``c/|a_1|``; their ``MethodSpec.role`` says which), the global offset and batch ridge.
- ``evaluate_methods(problem, specs)`` -> ``list[dict]``: per method ``MethodMetrics.as_dict()``:
  label, kind, width, curvature, role and the metrics of ``METRIC_DEFINITIONS`` as plain floats/ints
  (None where not measurable; JSON-able). Methods are independent: any block of specs may be
  evaluated separately with the same numbers.
- ``compare_session(problem, width, curvature, ..., resamples, seed, sensitivity)`` -> ``ComparisonResult``:
  the above on the grids extended to both families' plateaus (``plateau_grids`` -> ``GridEnd`` per end),
  the headline rows (``HEADLINE_ROLES``), the matched curve (``matched_curve`` -> ``MatchedCurve``: for
  every swept curvature the widths matched on achieved curvature and on filtered peak offset acceleration,
  the visited-error difference with a BCa bootstrap interval over the examples, verdicts per band
  ``curve_bands``), the same curve under other learning settings (``sensitivity_curves``, ``verdict_flips``),
  the Pareto fronts per family on each of ``FRONT_PLANES`` (``Dominance``, descriptive) and the summary.
- Accelerations on filtered input: ``smoothed_angles`` (``ACCELERATION_FILTER``: Savitzky-Golay, 9 frames,
  order 2, per run of defined frames), ``acceleration_profile``, ``peak_and_percentile``; ``rivals_at`` is
  ``matched_rivals`` on the filtered input (its acceleration match is the filtered peak offset acceleration).
- ``default_methods(widths, curvatures, batch_width)`` and ``compare_methods(problem, specs)``: the
  plain method list and evaluation, unchanged; the metric functions (``leave_one_out_errors``,
  ``peak_acceleration``, ``clamped_frames``, ``far_grid``, ``far_threshold``, ``mean_error``,
  ``achieved_curvature``) keep their names and meaning.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol, Sequence

import numpy as np

from .learner import FixedCurvature, FixedWidth, OffsetLearner, max_curvature
from .replay import joint_rates
from .retargeter import pose_error

#: Where a single example's kernel falls to 10% of its peak, in units of sigma: sqrt(2 ln 10).
REACH_FACTOR = math.sqrt(2.0 * math.log(10.0))

METHOD_KINDS = ("prior", "fixed-width", "fixed-curvature", "global-offset", "batch-ridge")

#: One line per metric; quoted by ``retarget compare-kernels --help`` and the README.
METRIC_DEFINITIONS: dict[str, str] = {
    "loo_error": "leave-one-out error at the examples: train on all other examples (same order), "
    "mean over examples of the joint-error norm |q_i - f(x_i)| over the joints the example names (rad)",
    "visited_error": "mean over the frames the operator visited of the joint-error norm |f(x) - intended| "
    "(rad; the number `retarget train` reports); needs the session's intended mapping",
    "far_error": "the same over the far grid: a 4-D grid over the visited range of the arm angles, each "
    "grid point snapped to the nearest visited frame within half a grid step (so the intended pose there "
    "is recorded, not guessed), keeping points farther than --far-distance from every example (default: "
    "the 75th percentile of the visited frames' distances to their nearest example, i.e. the quarter of "
    "the workspace the examples cover least) (rad)",
    "far_change": "mean over the far grid of |o(x)|, how much the method changes the prior far from the "
    "examples (rad; needs no intended mapping)",
    "max_curvature": "achieved maximum curvature: largest |second derivative| of any joint of o in any "
    "direction of the operator's space (Hessian spectral norm), searched from every centre and between "
    "close centres (rad/rad^2); the fixed-curvature bound c is in column 'bound'",
    "peak_acceleration": "largest |d2q/dt2| of any joint along the replayed trajectory f(x(t)), clamped to "
    "the joint limits, over runs of consecutive valid frames (rad/s^2)",
    "peak_offset_acceleration": "the same for o(x(t)) alone: the part of the acceleration the method adds "
    "to the prior's (rad/s^2)",
    "peak_acceleration_filtered": "peak_acceleration with the operator's arm angles first smoothed by the "
    "acceleration filter (ACCELERATION_FILTER: Savitzky-Golay, 9 frames, order 2, per run of defined frames): "
    "the robot's acceleration without the tracker's frame-to-frame noise (rad/s^2)",
    "p99_acceleration_filtered": "99th percentile over frames of the largest |d2q/dt2| of any joint, on the "
    "filtered input (rad/s^2)",
    "peak_offset_acceleration_filtered": "peak_offset_acceleration on the filtered input: what the matched-"
    "acceleration rival is matched on (rad/s^2)",
    "p99_offset_acceleration_filtered": "99th percentile over frames of the offset's acceleration on the filtered "
    "input (rad/s^2)",
    "reach": "per example, the distance at which its kernel falls to 10% of its peak, "
    "sigma*sqrt(2 ln 10) with sigma = 1/sqrt(w) (rad); 'inf' for the global offset",
    "clamped_frames": "visited frames where f(x) leaves the joint limits in at least one joint",
    "examples_needed": "smallest number of examples (in session order) after which visited_error is at "
    "most half the prior's (needs the intended mapping)",
}


#: What each method is; quoted by ``--help``, the JSON and the README.
METHOD_DEFINITIONS: dict[str, str] = {
    "prior": "the untrained prior f_prior (the reference row)",
    "fixed-width": "online NORMA, every kernel with the same width w (sigma = 1/sqrt(w)): the paper's baseline",
    "fixed-curvature": "online NORMA with w_i = c / |a_i| (the paper's method): each kernel's curvature at its "
    "centre is c, so larger corrections reach further (sigma_i = sqrt(|a_i| / c))",
    "global-offset": "o(x) = the mean over the examples of q_i - f_prior(x_i), the same everywhere (one offset for "
    "the whole space, the clutch of surgical robots)",
    "batch-ridge": "kernel ridge regression on all examples at once with width w and the summed loss, lambda = "
    "--regularization (scikit-learn KernelRidge(gamma=w/2, alpha=lambda)); lambda = 0 is the minimum-norm "
    "interpolant",
}


class Mapping(Protocol):
    """Anything with a vectorised ``predict(X (F, 4)) -> (F, n)`` (a prior or an offset)."""

    def predict(self, X: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class ConstantOffset:
    """``o(x) = value`` everywhere (the global-offset baseline, the clutch of surgical robots)."""

    value: np.ndarray  # (n,)

    def predict(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return np.broadcast_to(self.value, (X.shape[0], self.value.shape[0])).copy()


#: Roles of the computed rivals (``MethodSpec.role``) and the words their labels carry.
RIVAL_ROLES: dict[str, str] = {
    "matched-curvature": "matched curvature",
    "matched-acceleration": "matched acceleration",
    "first-kernel": "first-kernel width c/|a_1|",
}


@dataclass(frozen=True)
class MethodSpec:
    """One method of the comparison; ``width`` is w = 1/sigma^2 (1/rad^2), ``curvature`` is c.

    ``role`` is "" for an ordinary method (a sweep point, a baseline) or one of ``RIVAL_ROLES`` for a
    fixed width computed to match the reference fixed curvature (its label says which). A rival with a
    ``curvature`` is matched to that fixed curvature (``session_methods(..., curve_rivals=True)``).
    """

    kind: str
    width: float | None = None
    curvature: float | None = None
    role: str = ""

    def __post_init__(self) -> None:
        if self.kind not in METHOD_KINDS:
            raise ValueError(f"method kind {self.kind!r}; valid: {', '.join(METHOD_KINDS)}")
        if self.kind in ("fixed-width", "batch-ridge") and not (self.width and self.width > 0):
            raise ValueError(f"{self.kind} needs a width > 0, got {self.width!r}")
        if self.kind == "fixed-curvature" and not (self.curvature and self.curvature > 0):
            raise ValueError(f"fixed-curvature needs a curvature > 0, got {self.curvature!r}")
        if self.role and (self.role not in RIVAL_ROLES or self.kind != "fixed-width"):
            raise ValueError(f"role {self.role!r} (kind {self.kind}); valid for fixed-width: {', '.join(RIVAL_ROLES)}")

    @property
    def label(self) -> str:
        if self.kind in ("fixed-width", "batch-ridge"):
            base = f"{self.kind} w={self.width:g}"
            if self.role and self.curvature is not None:  # a matched curve's rival names the c it meets
                return f"{base} ({RIVAL_ROLES[self.role]} to c={self.curvature:g})"
            return f"{base} ({RIVAL_ROLES[self.role]})" if self.role else base
        if self.kind == "fixed-curvature":
            return f"fixed-curvature c={self.curvature:g}"
        return self.kind

    @property
    def slug(self) -> str:
        """The label as an entity-path-safe name (``fixed-width_w4``, ``fixed-width_w3p127_matched_curvature``)."""
        text = self.label.replace(" ", "_").replace("=", "").replace(".", "p").replace("/", "_")
        return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_-]", "", text)).strip("_")


@dataclass(frozen=True)
class LearnerSettings:
    """NORMA parameters shared by every online method (CONVENTIONS section 1)."""

    learning_rate: float = 1.0
    regularization: float = 0.0
    max_width: float = 1.0e4
    min_width: float | None = None
    per_joint: bool = False


def default_methods(widths: Sequence[float], curvatures: Sequence[float], batch_width: float) -> list[MethodSpec]:
    """The prior, each fixed width, each curvature, the global offset and the batch ridge solution.

    Repeated values are taken once: labels key the trajectories and the recording's entity paths.
    """
    methods = [MethodSpec("prior")]
    methods += [MethodSpec("fixed-width", width=w) for w in dict.fromkeys(float(w) for w in widths)]
    methods += [MethodSpec("fixed-curvature", curvature=c) for c in dict.fromkeys(float(c) for c in curvatures)]
    methods += [MethodSpec("global-offset"), MethodSpec("batch-ridge", width=float(batch_width))]
    return methods


# ----------------------------------------------------------------------------- training


@dataclass
class TrainedMethod:
    """A method trained on the examples: ``snapshots[k]`` is the offset after ``k`` examples."""

    spec: MethodSpec
    snapshots: list[Mapping]
    learner: OffsetLearner | None  # the final learner (None for the prior and the global offset)

    @property
    def final(self) -> Mapping:
        return self.snapshots[-1]


def _policy(spec: MethodSpec, settings: LearnerSettings) -> FixedWidth | FixedCurvature:
    if spec.kind == "fixed-curvature":
        return FixedCurvature(
            curvature=spec.curvature, max_width=settings.max_width,
            min_width=settings.min_width, per_joint=settings.per_joint,
        )
    return FixedWidth(width=spec.width)


def _new_learner(spec: MethodSpec, settings: LearnerSettings) -> OffsetLearner:
    return OffsetLearner(
        _policy(spec, settings), learning_rate=settings.learning_rate, regularization=settings.regularization
    )


def train_method(spec: MethodSpec, x: np.ndarray, y: np.ndarray, settings: LearnerSettings,
                 snapshots: bool = True) -> TrainedMethod:
    """Train one method on examples ``x`` (E, 4) with offset targets ``y`` (E, n) (NaN: not named).

    ``snapshots=False`` keeps only the untrained and the final function (batch ridge then solves
    once instead of once per prefix: what leave-one-out needs).
    """
    n_out = y.shape[1]
    zero = ConstantOffset(np.zeros(n_out))
    if spec.kind == "prior":
        return TrainedMethod(spec, [zero] * (len(x) + 1), None)
    if spec.kind == "global-offset":
        snaps: list[Mapping] = [zero]
        for k in range(1, len(x) + 1):
            snaps.append(ConstantOffset(_mean_named(y[:k])))
        return TrainedMethod(spec, snaps, None)
    if spec.kind == "batch-ridge":
        filled = np.where(np.isfinite(y), y, 0.0)
        snaps = [zero]
        learner = None
        for k in range(1 if snapshots else len(x), len(x) + 1):
            learner = OffsetLearner.fit_batch(x[:k], filled[:k], _policy(spec, settings),
                                              regularization=settings.regularization)
            snaps.append(learner)
        return TrainedMethod(spec, snaps, learner)
    learner = _new_learner(spec, settings)
    snaps = [zero]  # an empty learner does not know its output size yet
    for xi, yi in zip(x, y):
        learner.update(xi, _fill_unnamed(learner, xi, yi))
        snaps.append(learner.copy())
    return TrainedMethod(spec, snaps, learner)


def _fill_unnamed(learner: OffsetLearner, xi: np.ndarray, yi: np.ndarray) -> np.ndarray:
    """Unnamed joints (NaN) take the current offset as target: their residual is 0."""
    if np.isfinite(yi).all():
        return yi
    current = learner.predict(xi[None, :])[0]
    return np.where(np.isfinite(yi), yi, current)


def _mean_named(y: np.ndarray) -> np.ndarray:
    """Per-joint mean over the examples that name the joint (0 where none does)."""
    named = np.isfinite(y)
    total = np.where(named, y, 0.0).sum(axis=0)
    count = named.sum(axis=0)
    return np.divide(total, count, out=np.zeros(y.shape[1]), where=count > 0)


def leave_one_out_errors(spec: MethodSpec, x: np.ndarray, y: np.ndarray, settings: LearnerSettings) -> np.ndarray:
    """``(E,)``: |y_i - o_{-i}(x_i)| over named joints, ``o_{-i}`` trained without example ``i``."""
    errors = np.full(len(x), np.nan)
    if len(x) < 2:
        return errors
    for i in range(len(x)):
        keep = np.arange(len(x)) != i
        offset = train_method(spec, x[keep], y[keep], settings, snapshots=False).final
        residual = y[i] - offset.predict(x[i][None, :])[0]
        errors[i] = float(np.linalg.norm(np.where(np.isfinite(y[i]), residual, 0.0)))
    return errors


# ----------------------------------------------------------------------------- metrics on arrays


def mean_error(Q: np.ndarray, reference: np.ndarray) -> float | None:
    """Mean over rows of the joint-error norm ``|q - q_ref|`` (rad), as ``retargeter.pose_error``.

    Only rows where both are defined count, and only the joints ``reference`` defines; None when
    no row qualifies.
    """
    value = pose_error(Q, reference)
    return None if not math.isfinite(value) else value


def peak_acceleration(Q: np.ndarray, times_ns: np.ndarray) -> float:
    """Largest |d2q/dt2| (rad/s^2) over joints and frames whose neighbours are defined too.

    Central second difference on a non-uniform grid; frames next to a gap are skipped, so a gap
    never reads as a jump.
    """
    if Q.shape[0] < 3:
        return 0.0
    _, accel = joint_rates(Q, times_ns)  # replay's finite differences: both report the same numbers
    ok = np.isfinite(accel).all(axis=1)
    return float(np.max(np.abs(accel[ok]))) if ok.any() else 0.0


#: The filter the ``*_filtered`` acceleration metrics apply to the operator's arm angles first: a tracker's
#: frame-to-frame noise, differentiated twice at 30 Hz, dominates a raw peak (it is not the kernel's doing).
#: Savitzky-Golay (scipy.signal.savgol_filter) keeps a quadratic in time exactly, so a smooth motion's
#: acceleration is unchanged while white noise's is cut by a factor of ~30 at this window.
SMOOTHING_WINDOW = 9
SMOOTHING_ORDER = 2
ACCELERATION_FILTER = (f"Savitzky-Golay (scipy.signal.savgol_filter, window {SMOOTHING_WINDOW} frames, order "
                       f"{SMOOTHING_ORDER}, mode 'interp') on each run of consecutive defined frames, as if evenly "
                       f"spaced; runs shorter than {SMOOTHING_WINDOW} frames are left out")
#: The percentile the ``p99_*`` metrics take over frames.
ACCELERATION_PERCENTILE = 99.0


def smoothed_angles(frames_x: np.ndarray, window: int = SMOOTHING_WINDOW, order: int = SMOOTHING_ORDER) -> np.ndarray:
    """``(F, d)`` the rows of ``frames_x`` smoothed by ``ACCELERATION_FILTER``; NaN rows (gaps) stay NaN,
    and so do runs of defined rows shorter than ``window`` (too short to fit)."""
    from scipy.signal import savgol_filter

    from .replay import runs

    X = np.asarray(frames_x, dtype=float)
    out = np.full_like(X, np.nan)
    starts, stops = runs(np.isfinite(X).all(axis=1))
    for start, stop in zip(starts, stops):  # one call per tracker run, not per frame
        if stop - start >= window:
            out[start:stop] = savgol_filter(X[start:stop], window, order, axis=0, mode="interp")
    return out


def acceleration_profile(Q: np.ndarray, times_ns: np.ndarray) -> np.ndarray:
    """``(K,)`` per frame with both neighbours defined, the largest |d2q/dt2| over joints (rad/s^2)."""
    if Q.shape[0] < 3:
        return np.zeros(0)
    _, accel = joint_rates(Q, times_ns)
    ok = np.isfinite(accel).all(axis=1)
    return np.abs(accel[ok]).max(axis=1) if ok.any() else np.zeros(0)


def peak_and_percentile(Q: np.ndarray, times_ns: np.ndarray,
                        percentile: float = ACCELERATION_PERCENTILE) -> tuple[float, float]:
    """The peak and the ``percentile`` over frames of ``acceleration_profile`` (0, 0 when none is defined)."""
    profile = acceleration_profile(Q, times_ns)
    if profile.size == 0:
        return 0.0, 0.0
    return float(profile.max()), float(np.percentile(profile, percentile))


def clamped_frames(Q: np.ndarray, limits: np.ndarray) -> int:
    """Defined frames where at least one joint is outside ``limits`` (n, 2) [lower, upper]."""
    ok = np.isfinite(Q).all(axis=1)
    outside = (Q < limits[:, 0]) | (Q > limits[:, 1])
    return int(np.count_nonzero(outside.any(axis=1) & ok))


#: Default far region: the visited frames farther from every example than this quantile of the visited
#: frames' nearest-example distances (the quarter of the workspace the examples cover least).
FAR_QUANTILE = 0.75


def far_threshold(frames_x: np.ndarray, example_x: np.ndarray, quantile: float = FAR_QUANTILE) -> float:
    """The ``quantile`` of the visited frames' distances to their nearest example (rad)."""
    ok = np.isfinite(frames_x).all(axis=1)
    if not ok.any() or example_x.shape[0] == 0:
        return 0.0
    nearest = np.linalg.norm(frames_x[ok][:, None, :] - example_x[None, :, :], axis=2).min(axis=1)
    return float(np.quantile(nearest, quantile))


def far_grid(frames_x: np.ndarray, example_x: np.ndarray, steps: int = 7,
             far_distance: float | None = None) -> np.ndarray:
    """Indices of visited frames forming a grid of the workspace far from the examples.

    A ``steps``^4 grid spans the 2nd..98th percentile of each visited arm angle; each grid point
    snaps to its nearest visited frame if that frame lies within half a grid step in every angle
    (so the intended pose is recorded there, not interpolated); frames closer than ``far_distance``
    (rad; default ``far_threshold``) to any example are dropped. Sorted, unique.
    """
    ok = np.flatnonzero(np.isfinite(frames_x).all(axis=1))
    if ok.size == 0:
        return ok
    visited = frames_x[ok]
    lo, hi = np.percentile(visited, [2.0, 98.0], axis=0)
    axes = [np.linspace(a, b, steps) for a, b in zip(lo, hi)]
    spacing = (hi - lo) / max(steps - 1, 1)
    half_step = np.maximum(spacing / 2.0, 1e-9)
    # The boxes of half a step around the grid points tile the grid, so the only grid point a
    # frame can snap to is the one its angles round to: bin the frames (O(F), no grid x frames
    # distance matrix: that took 1 GB and 7 s for 20k frames, and grew linearly with the session).
    # A constant angle (spacing 0) has all its grid values equal: every frame is in cell 0.
    ratio = np.where(spacing > 0, (visited - lo) / np.where(spacing > 0, spacing, 1.0), 0.0)
    cell = np.clip(np.rint(ratio), 0, steps - 1).astype(np.int64)  # (V, d) grid index per angle
    point = np.stack([axes[d][cell[:, d]] for d in range(visited.shape[1])], axis=1)
    inf_norm = np.max(np.abs(visited - point) / half_step, axis=1)
    inside = np.flatnonzero(inf_norm <= 1.0)
    cell_id = np.ravel_multi_index(tuple(cell[inside].T), (steps,) * visited.shape[1])
    # Per grid point the nearest frame (ties: the earliest, as argmin would pick).
    order = np.lexsort((inside, inf_norm[inside], cell_id))
    first = np.r_[True, cell_id[order][1:] != cell_id[order][:-1]] if order.size else np.zeros(0, bool)
    picks = ok[np.unique(inside[order[first]])]
    if example_x.shape[0] == 0:
        return picks
    if far_distance is None:
        far_distance = far_threshold(frames_x, example_x)
    distance = np.linalg.norm(frames_x[picks][:, None, :] - example_x[None, :, :], axis=2).min(axis=1)
    return picks[distance > far_distance]


def kernel_reach(learner: OffsetLearner | None, kind: str, n_examples: int) -> np.ndarray:
    """``(E,)`` reach per example, sigma*sqrt(2 ln 10); per-joint widths give the widest joint."""
    if kind == "global-offset":
        return np.full(n_examples, np.inf)
    if learner is None:
        return np.full(n_examples, np.nan)
    widths = np.asarray(learner.widths, dtype=float)
    if widths.ndim == 2:
        widths = widths.min(axis=1)
    reach = REACH_FACTOR / np.sqrt(widths)
    out = np.full(n_examples, np.nan)
    out[: min(n_examples, reach.shape[0])] = reach[:n_examples]
    return out


def correction_sizes(learner: OffsetLearner | None) -> np.ndarray:
    """``(m,)`` norm of each term's coefficient vector |a_i| (rad): what the width follows."""
    if learner is None:
        return np.zeros(0)
    return np.linalg.norm(np.asarray(learner.coefficients, dtype=float), axis=1)


def achieved_curvature(learner: OffsetLearner | None) -> float:
    """Achieved maximum curvature of ``o`` (the learner's analytic search; 0 without terms)."""
    if learner is None or learner.n_terms == 0:
        return 0.0
    return float(max_curvature(learner))


# ----------------------------------------------------------------------------- the comparison


@dataclass(frozen=True)
class ComparisonInput:
    """Everything a comparison needs, as arrays (see the module docstring for shapes and units)."""

    joint_names: tuple[str, ...]
    prior: Mapping
    example_x: np.ndarray  # (E, 4)
    example_targets: np.ndarray  # (E, n), NaN: not named
    example_indices: np.ndarray  # (E,) the examples' indices in the session (as train prints them)
    frames_x: np.ndarray  # (F, 4), NaN rows undefined
    times_ns: np.ndarray  # (F,)
    limits: np.ndarray  # (n, 2)
    intended: np.ndarray | None = None  # (F, n)
    settings: LearnerSettings = field(default_factory=LearnerSettings)
    far_distance: float | None = None  # None: far_threshold (FAR_QUANTILE of nearest-example distances)
    grid_steps: int = 7


@dataclass(frozen=True)
class MethodMetrics:
    """The metrics of one method; see ``METRIC_DEFINITIONS``. None: not measurable here."""

    label: str
    kind: str
    width: float | None
    curvature: float | None
    loo_error: float | None
    visited_error: float | None
    far_error: float | None
    far_change: float | None
    max_curvature: float
    peak_acceleration: float
    peak_offset_acceleration: float
    reach: tuple[float, ...]
    clamped_frames: int
    examples_needed: int | None
    role: str = ""  # "" or one of RIVAL_ROLES
    # On the input smoothed by ACCELERATION_FILTER (None where not measured):
    peak_acceleration_filtered: float | None = None
    p99_acceleration_filtered: float | None = None
    peak_offset_acceleration_filtered: float | None = None
    p99_offset_acceleration_filtered: float | None = None

    def as_dict(self) -> dict[str, Any]:
        data = dict(self.__dict__)
        data["curvature_bound"] = self.curvature if self.kind == "fixed-curvature" else None
        data["reach"] = [None if not math.isfinite(r) else r for r in self.reach]
        data["reach_median"] = _finite_median(self.reach)
        return data


@dataclass
class ComparisonResult:
    """The trained methods, their metrics and the arrays the recording draws."""

    problem: ComparisonInput
    methods: list[TrainedMethod]
    metrics: list[MethodMetrics]
    offset_targets: np.ndarray  # (E, n)
    far_frames: np.ndarray  # frame indices of the far grid
    far_distance: float  # rad: the far grid's distance from every example
    trajectories: dict[str, np.ndarray]  # label -> (F, n) f(x) clamped to the limits
    # compare_session only (compare_methods leaves them empty):
    grid: "SweepGrid | None" = None
    rivals: "Rivals | None" = None
    headline: dict[str, str] = field(default_factory=dict)  # role -> label (see compare_session)
    fronts: list["Dominance"] = field(default_factory=list)  # one per FRONT_PLANES
    summary: str = ""
    extension: tuple["GridEnd", ...] = ()  # the grids' four ends after plateau_grids
    curve: "MatchedCurve | None" = None  # the matched curve over the curvature sweep
    sensitivity: tuple["MatchedCurve", ...] = ()  # the same curve at other learning rates / regularisations


def offset_targets(problem: ComparisonInput) -> np.ndarray:
    """``q_i - f_prior(x_i)`` (E, n); NaN stays NaN (unnamed joint)."""
    if problem.example_x.shape[0] == 0:
        return np.zeros((0, len(problem.joint_names)))
    return problem.example_targets - problem.prior.predict(problem.example_x)


def compare_methods(problem: ComparisonInput, specs: Sequence[MethodSpec],
                    progress: Callable[[Sequence[MethodSpec]], Iterable[MethodSpec]] | None = None) -> ComparisonResult:
    """Train every method on the same examples and measure each (vectorised over frames).

    ``progress`` wraps the list of methods (e.g. a progress bar); it does no I/O here.
    """
    y = offset_targets(problem)
    far_distance = problem.far_distance
    if far_distance is None:
        far_distance = far_threshold(problem.frames_x, problem.example_x)
    far = far_grid(problem.frames_x, problem.example_x, problem.grid_steps, far_distance)
    prior_q = problem.prior.predict(problem.frames_x)
    smooth_x = smoothed_angles(problem.frames_x)
    smooth_prior_q = problem.prior.predict(smooth_x)
    trained, metrics, trajectories = [], [], {}
    prior_visited = mean_error(prior_q, problem.intended) if problem.intended is not None else None
    for spec in progress(specs) if progress else specs:
        method = train_method(spec, problem.example_x, y, problem.settings)
        offset = method.final.predict(problem.frames_x)
        q = prior_q + offset
        clamped = np.clip(q, problem.limits[:, 0], problem.limits[:, 1])
        trajectories[spec.label] = clamped
        trained.append(method)
        measured = _measure(problem, method, y, q, clamped, offset, far, prior_q, prior_visited)
        metrics.append(dataclasses.replace(measured, **_filtered_accelerations(
            problem, method.final.predict(smooth_x), smooth_prior_q)))
    return ComparisonResult(problem, trained, metrics, y, far, far_distance, trajectories)


def _filtered_accelerations(problem: ComparisonInput, smooth_offset: np.ndarray,
                            smooth_prior_q: np.ndarray) -> dict[str, float]:
    """The ``*_filtered`` metrics of one method from its offset on the smoothed input."""
    commanded = np.clip(smooth_prior_q + smooth_offset, problem.limits[:, 0], problem.limits[:, 1])
    peak, p99 = peak_and_percentile(commanded, problem.times_ns)
    offset_peak, offset_p99 = peak_and_percentile(smooth_offset, problem.times_ns)
    return {"peak_acceleration_filtered": peak, "p99_acceleration_filtered": p99,
            "peak_offset_acceleration_filtered": offset_peak, "p99_offset_acceleration_filtered": offset_p99}


def _measure(problem: ComparisonInput, method: TrainedMethod, y: np.ndarray, q: np.ndarray,
             clamped: np.ndarray, offset: np.ndarray, far: np.ndarray, prior_q: np.ndarray,
             prior_visited: float | None) -> MethodMetrics:
    spec, intended = method.spec, problem.intended
    loo = leave_one_out_errors(spec, problem.example_x, y, problem.settings)
    loo_mean = float(np.nanmean(loo)) if np.isfinite(loo).any() else None
    far_change = mean_error(offset[far], np.zeros_like(offset[far])) if far.size else None
    return MethodMetrics(
        label=spec.label, kind=spec.kind, width=spec.width, curvature=spec.curvature, role=spec.role,
        loo_error=loo_mean,
        visited_error=mean_error(q, intended) if intended is not None else None,
        far_error=mean_error(q[far], intended[far]) if intended is not None and far.size else None,
        far_change=far_change,
        max_curvature=achieved_curvature(method.learner),
        peak_acceleration=peak_acceleration(clamped, problem.times_ns),
        peak_offset_acceleration=peak_acceleration(offset, problem.times_ns),
        reach=tuple(kernel_reach(method.learner, spec.kind, len(y)).tolist()),
        clamped_frames=clamped_frames(q, problem.limits),
        examples_needed=_examples_needed(problem, method, prior_q, prior_visited),
    )


def _examples_needed(problem: ComparisonInput, method: TrainedMethod, prior_q: np.ndarray,
                     prior_visited: float | None) -> int | None:
    if problem.intended is None or not prior_visited:
        return None
    return examples_needed(method, problem.frames_x, prior_q, problem.intended, 0.5 * prior_visited)


def examples_needed(method: TrainedMethod, X: np.ndarray, prior_q: np.ndarray, intended: np.ndarray,
                    tolerance: float) -> int | None:
    """Smallest ``k`` whose snapshot has mean error against ``intended`` at ``X`` <= ``tolerance``."""
    for k, snapshot in enumerate(method.snapshots):
        error = mean_error(prior_q + snapshot.predict(X), intended)
        if error is not None and error <= tolerance:
            return k
    return None


def _finite_median(values: Sequence[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else None


# ----------------------------------------------------------------------------- sweeps and matched rivals

#: The two kernel families whose fronts are compared.
FAMILIES = ("fixed-width", "fixed-curvature")
#: The planes of the Pareto fronts: (y metric, x metric), both minimised.
FRONT_PLANES = (("visited_error", "max_curvature"), ("visited_error", "peak_offset_acceleration_filtered"),
                ("far_change", "max_curvature"), ("far_change", "peak_offset_acceleration_filtered"))
#: How far the default grids reach beyond the widths the session's corrections need (a factor).
GRID_MARGIN = 8.0
#: The matched rivals are solved to this relative tolerance on the matched metric (the contract is 2 %).
MATCH_TOLERANCE = 0.005


def correction_sizes_of(problem: "ComparisonInput") -> np.ndarray:
    """``(E,)`` the corrections the examples ask for: ``|q_i - f_prior(x_i)|`` over the joints each
    example names (rad). The first one is the first fixed-curvature term's ``|a_1|`` (with eta = 1)."""
    y = offset_targets(problem)
    return np.linalg.norm(np.where(np.isfinite(y), y, 0.0), axis=1)


def log_grid(centre: float, low: float, high: float, minimum: int = 8, maximum: int = 16) -> tuple[float, ...]:
    """``centre * r**k`` for the integers ``k`` whose values cover ``[low, high]`` (one point at or
    beyond each end), with ``r = 2`` unless that gives fewer than ``minimum`` points (then ``sqrt 2``,
    ``2**(1/4)``, ...) or more than ``maximum`` (then ``4``, ``16``, ...). Ascending; ``centre`` is on it."""
    if not (centre > 0 and 0 < low <= high and math.isfinite(high)):
        raise ValueError(f"log_grid needs 0 < low <= high and centre > 0, got {centre}, {low}, {high}")
    step = 1.0  # log2 of the ratio
    for _ in range(16):
        k_lo = math.floor(math.log2(low / centre) / step + 1e-9)
        k_hi = math.ceil(math.log2(high / centre) / step - 1e-9)
        count = k_hi - k_lo + 1
        if count < minimum:
            step /= 2.0
        elif count > maximum:
            step *= 2.0
        else:
            break
    return tuple(float(centre * 2.0 ** (k * step)) for k in range(k_lo, k_hi + 1))


@dataclass(frozen=True)
class SweepGrid:
    """The default sweeps of a session (``sweep_grids``): widths (1/rad^2) and curvatures (rad/rad^2)."""

    widths: tuple[float, ...]
    curvatures: tuple[float, ...]
    correction_sizes: tuple[float, ...]  # (E,) rad, as correction_sizes_of
    reference_width: float
    reference_curvature: float


def sweep_grids(sizes: np.ndarray, width: float, curvature: float, max_width: float = 1.0e4,
                widths: Sequence[float] | None = None, curvatures: Sequence[float] | None = None) -> SweepGrid:
    """Log grids of fixed widths and fixed curvatures spanning the session's correction sizes.

    ``sizes`` ``(E,)`` rad (``correction_sizes_of``); ``width``/``curvature`` the reference (model's or
    config's) w and c, both on their grids. The rule, so that each family covers the other's range:

    - widths: ``width * 2**k`` from ``GRID_MARGIN`` times wider than both ``width`` and the widest width
      fixed curvature gives a correction of this session (``c / max|a|``) to ``GRID_MARGIN`` times
      narrower than both ``width`` and the narrowest (``c / min|a|``), capped at ``max_width``;
    - curvatures: ``curvature * 2**k`` covering the per-term curvatures ``w |a|`` that those widths
      give the session's corrections (``min(w) min|a|`` .. ``max(w) max|a|``).

    ``widths``/``curvatures`` given: those values instead (sorted, repeats once). 8 to 16 points each.
    """
    s = np.asarray(sizes, dtype=float)
    s = s[np.isfinite(s) & (s > 1e-9)]
    s_lo, s_hi = (float(s.min()), float(s.max())) if s.size else (1.0, 1.0)
    if widths:
        w_grid = tuple(sorted(dict.fromkeys(float(w) for w in widths)))
    else:
        low = min(width, curvature / s_hi) / GRID_MARGIN
        high = min(max(width, curvature / s_lo) * GRID_MARGIN, max_width)
        w_grid = log_grid(width, low, max(high, width))
    if curvatures:
        c_grid = tuple(sorted(dict.fromkeys(float(c) for c in curvatures)))
    else:
        c_grid = log_grid(curvature, min(w_grid) * s_lo, max(w_grid) * s_hi)
    return SweepGrid(w_grid, c_grid, tuple(np.asarray(sizes, dtype=float).tolist()), float(width), float(curvature))


@dataclass(frozen=True)
class Match:
    """A fixed width solved so that one of its metrics equals the reference fixed curvature's.

    ``metric``: "max_curvature" or "peak_offset_acceleration"; ``achieved`` is the width's value of it,
    ``target`` fixed curvature's; ``relative_error = |achieved - target| / target``; ``width`` None when no
    width within the searched range reaches the target (``evaluations`` trainings were tried).
    """

    metric: str
    target: float
    width: float | None
    achieved: float | None
    evaluations: int

    @property
    def relative_error(self) -> float | None:
        if self.width is None or self.achieved is None or not self.target:
            return None
        return abs(self.achieved - self.target) / self.target


def fixed_width_metric(problem: "ComparisonInput", width: float, metric: str, y: np.ndarray | None = None) -> float:
    """One metric of the fixed width ``width`` trained on the problem's examples: "max_curvature"
    (rad/rad^2, ``achieved_curvature``) or "peak_offset_acceleration" (rad/s^2, over the frames)."""
    y = offset_targets(problem) if y is None else y
    method = train_method(MethodSpec("fixed-width", width=float(width)), problem.example_x, y, problem.settings,
                          snapshots=False)
    if metric == "max_curvature":
        return achieved_curvature(method.learner)
    if metric == "peak_offset_acceleration":
        return peak_acceleration(method.final.predict(problem.frames_x), problem.times_ns)
    raise ValueError(f"metric {metric!r}; valid: max_curvature, peak_offset_acceleration")


def match_width(problem: "ComparisonInput", metric: str, target: float, start: float,
                tolerance: float = MATCH_TOLERANCE, max_width: float = 1.0e6) -> Match:
    """The fixed width whose ``metric`` equals ``target``, by bracketing then bisection on log w.

    From ``start`` the width is doubled (or halved) until the metric crosses ``target`` (both metrics
    grow with w: a narrower kernel bends more sharply), then the bracket is halved in log w until
    the metric is within ``tolerance`` of ``target`` (relative) or the bracket is narrower than 1e-9.
    The first crossing from ``start`` is taken; the result is rounded to 4 significant digits (its
    metric re-measured there). Each step trains one fixed width on the examples (no I/O).
    """
    y = offset_targets(problem)
    cache: dict[float, float] = {}

    def g(w: float) -> float:
        if w not in cache:
            cache[w] = fixed_width_metric(problem, w, metric, y) - target
        return cache[w]

    if not (target > 0 and math.isfinite(target) and start > 0):
        return Match(metric, float(target), None, None, 0)
    lo = hi = float(start)
    value = g(lo)
    if abs(value) <= tolerance * target:
        return _rounded_match(problem, metric, target, lo, y, len(cache))
    factor = 2.0 if value < 0 else 0.5
    for _ in range(60):
        nxt = lo * factor
        if not (1e-9 < nxt < max_width):
            return Match(metric, float(target), None, None, len(cache))
        if (g(nxt) < 0) != (value < 0):
            lo, hi = (lo, nxt) if factor > 1 else (nxt, lo)
            break
        lo = nxt
    else:
        return Match(metric, float(target), None, None, len(cache))
    # now g(lo) < 0 <= g(hi)... or the reverse if the metric falls with w here; bisect on the sign
    sign_lo = g(lo) < 0
    best = min((lo, hi), key=lambda w: abs(g(w)))
    for _ in range(80):
        if abs(g(best)) <= tolerance * target or hi / lo < 1.0 + 1e-9:
            break
        mid = math.sqrt(lo * hi)
        if (g(mid) < 0) == sign_lo:
            lo = mid
        else:
            hi = mid
        best = min((lo, hi, mid), key=lambda w: abs(g(w)))
    return _rounded_match(problem, metric, target, best, y, len(cache))


def _rounded_match(problem: "ComparisonInput", metric: str, target: float, width: float, y: np.ndarray,
                   evaluations: int) -> Match:
    w = float(f"{width:.4g}")
    return Match(metric, float(target), w, fixed_width_metric(problem, w, metric, y), evaluations + 1)


def first_kernel_width(problem: "ComparisonInput", curvature: float) -> float | None:
    """``w = c / |a_1|``: the width fixed curvature ``c`` gives the first example's term (the learner's
    own rule, its ``max_width`` cap and ``min_width`` floor included), 4 significant digits; None
    without examples."""
    if problem.example_x.shape[0] == 0:
        return None
    y = offset_targets(problem)
    first = train_method(MethodSpec("fixed-curvature", curvature=curvature), problem.example_x[:1], y[:1],
                         problem.settings, snapshots=False).learner
    widths = np.asarray(first.widths, dtype=float)
    return float(f"{float(widths.min() if widths.ndim == 2 else widths[0]):.4g}")


@dataclass(frozen=True)
class Rivals:
    """The fixed widths computed to meet the reference fixed curvature ``curvature`` (rad/rad^2)."""

    curvature: float
    reference_curvature: float  # its achieved maximum curvature (rad/rad^2)
    reference_acceleration: float  # its peak offset acceleration (rad/s^2)
    matched_curvature: Match
    matched_acceleration: Match
    first_kernel: float | None

    def specs(self) -> list[MethodSpec]:
        out = []
        for role, width in (("matched-curvature", self.matched_curvature.width),
                            ("matched-acceleration", self.matched_acceleration.width),
                            ("first-kernel", self.first_kernel)):
            if width is not None:
                out.append(MethodSpec("fixed-width", width=width, role=role))
        return out

    def as_dict(self) -> dict[str, Any]:
        def match(m: Match) -> dict[str, Any]:
            return {"metric": m.metric, "target": m.target, "width": m.width, "achieved": m.achieved,
                    "relative_error": m.relative_error, "evaluations": m.evaluations}
        return {"curvature": self.curvature, "reference_max_curvature": self.reference_curvature,
                "reference_peak_offset_acceleration": self.reference_acceleration,
                "matched_curvature": match(self.matched_curvature),
                "matched_acceleration": match(self.matched_acceleration), "first_kernel_width": self.first_kernel}


def matched_rivals(problem: "ComparisonInput", curvature: float) -> Rivals:
    """The reference fixed curvature ``c``'s rivals: the fixed width with the same achieved maximum
    curvature, the one with the same peak offset acceleration (both by ``match_width``, started at
    the first-kernel width), and the first-kernel width ``c / |a_1|`` itself."""
    y = offset_targets(problem)
    reference = train_method(MethodSpec("fixed-curvature", curvature=curvature), problem.example_x, y,
                             problem.settings, snapshots=False)
    kappa = achieved_curvature(reference.learner)
    accel = peak_acceleration(reference.final.predict(problem.frames_x), problem.times_ns)
    first = first_kernel_width(problem, curvature)
    start = first or 1.0
    return Rivals(float(curvature), kappa, accel, match_width(problem, "max_curvature", kappa, start),
                  match_width(problem, "peak_offset_acceleration", accel, start), first)


def session_methods(problem: "ComparisonInput", width: float, curvature: float,
                    widths: Sequence[float] | None = None, curvatures: Sequence[float] | None = None,
                    batch_width: float | None = None, rivals: Rivals | None = None,
                    curve_rivals: bool = False) -> list[MethodSpec]:
    """compare-kernels' methods for one session (the API ``retarget sweep`` builds on; pure numpy).

    The prior; the width sweep and the curvature sweep of ``sweep_grids`` (``width``/``curvature`` are
    the reference w and c, always included); the matched rivals of ``c`` (``rivals_at``, computed
    here unless given); the global offset; batch ridge at ``batch_width`` (default ``width``).
    ``curve_rivals``: instead of ``c``'s two matched widths, those of every swept curvature, each
    carrying the curvature it is matched to (``MethodSpec.curvature``): the matched curve as methods.
    Evaluate them with ``evaluate_methods`` (per-method dicts) or ``compare_session`` (with fronts).
    """
    grid = sweep_grids(correction_sizes_of(problem), width, curvature, problem.settings.max_width, widths, curvatures)
    rivals = rivals if rivals is not None else rivals_at(problem, curvature)
    w_list = sorted(dict.fromkeys([*grid.widths, float(width)]))
    c_list = sorted(dict.fromkeys([*grid.curvatures, float(curvature)]))
    specs = [MethodSpec("prior")]
    specs += [MethodSpec("fixed-width", width=w) for w in w_list]
    specs += [MethodSpec("fixed-curvature", curvature=c) for c in c_list]
    if curve_rivals:
        smooth = filtered_problem(problem)
        for c in c_list:
            found = rivals if c == float(curvature) else rivals_at(problem, c, smooth)
            specs += [MethodSpec("fixed-width", width=m.width, curvature=c, role=role)
                      for role, m in zip(CURVE_ROLES, (found.matched_curvature, found.matched_acceleration))
                      if m.width is not None]
        specs += [spec for spec in rivals.specs() if spec.role not in CURVE_ROLES]
    else:
        specs += rivals.specs()
    specs += [MethodSpec("global-offset"), MethodSpec("batch-ridge", width=float(batch_width or width))]
    return list(dict.fromkeys(specs))


def evaluate_methods(problem: "ComparisonInput", specs: Sequence[MethodSpec],
                     progress: Callable[[Sequence[MethodSpec]], Iterable[MethodSpec]] | None = None
                     ) -> list[dict[str, Any]]:
    """Train and measure ``specs`` on the problem: one JSON-able dict per method (``MethodMetrics.as_dict``:
    label, kind, width, curvature, role and every metric of ``METRIC_DEFINITIONS``; None where not
    measurable). Pure numpy, no I/O; the same numbers as ``compare_methods``."""
    return [m.as_dict() for m in compare_methods(problem, specs, progress).metrics]


def pareto_front(x: Sequence[float], y: Sequence[float]) -> np.ndarray:
    """``(N,)`` bool: the points not dominated when both ``x`` and ``y`` are minimised (a point is
    dominated when another is no worse in both and better in one). Non-finite points are never on it.

    One sweep over the points sorted by ``(x, y)``: a point is on the front when its ``y`` is below
    every earlier point's, or it repeats the last front point exactly.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    on = np.zeros(x.shape[0], dtype=bool)
    order = [i for i in np.lexsort((y, x)) if math.isfinite(x[i]) and math.isfinite(y[i])]
    best, last = math.inf, None
    for i in order:
        if y[i] < best:
            on[i], best, last = True, y[i], (x[i], y[i])
        elif last is not None and (x[i], y[i]) == last:
            on[i] = True
    return on


def attainment(x: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``(K,)`` the best ``y`` among the points with ``x <= at[k]`` (inf where none): the front as the
    error a family can reach within a curvature (or acceleration) budget."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size == 0:
        return np.full(at.shape, np.inf)
    order = np.argsort(x, kind="stable")
    running = np.minimum.accumulate(y[order])
    index = np.searchsorted(x[order], at, side="right") - 1
    return np.where(index >= 0, running[np.maximum(index, 0)], np.inf)


@dataclass(frozen=True)
class Dominance:
    """Which family's front is lower on one plane (``y`` against ``x``, both minimised).

    ``front``: family -> labels on its own front, by ascending x. ``combined``: family -> how many of
    the points on the front of both families together are its. Over the x range both families
    reach (``x_range``, log-spaced 65 budgets), ``advantage`` is the mean over budgets of (the other's
    best y - the winner's best y) and ``relative`` that over the other's; ``better_share`` the share of
    budgets where the winner is strictly lower. ``winner`` None: not measurable, or no difference.
    """

    y: str
    x: str
    front: dict[str, tuple[str, ...]]
    combined: dict[str, int]
    x_range: tuple[float, float] | None
    winner: str | None
    advantage: float | None
    relative: float | None
    better_share: float | None
    worse_share: float | None = None  # share of budgets where the other family is strictly lower

    @property
    def dominates(self) -> bool:
        """The winner is never beaten: at no budget is the other family's best y lower."""
        return self.winner is not None and self.worse_share == 0.0

    def as_dict(self) -> dict[str, Any]:
        return {"y": self.y, "x": self.x, "front": {k: list(v) for k, v in self.front.items()},
                "combined_front": self.combined, "x_range": list(self.x_range) if self.x_range else None,
                "winner": self.winner, "dominates": self.dominates, "advantage": self.advantage,
                "relative_advantage": self.relative, "better_share": self.better_share, "worse_share": self.worse_share}


def family_points(metrics: Sequence["MethodMetrics"], family: str, y: str, x: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Labels and ``(x, y)`` of the family's methods with both metrics measured."""
    rows = [m for m in metrics if m.kind == family and getattr(m, x) is not None and getattr(m, y) is not None]
    return ([m.label for m in rows], np.array([float(getattr(m, x)) for m in rows]),
            np.array([float(getattr(m, y)) for m in rows]))


def front_points(metrics: Sequence["MethodMetrics"], y: str, x: str
                 ) -> dict[str, tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]]:
    """Per family: labels, x ``(N,)``, y ``(N,)`` and whether each is on the family's front (for plots)."""
    out = {}
    for family in FAMILIES:
        labels, xs, ys = family_points(metrics, family, y, x)
        out[family] = (tuple(labels), xs, ys, pareto_front(xs, ys))
    return out


def dominance(metrics: Sequence["MethodMetrics"], y: str, x: str, budgets: int = 65) -> Dominance:
    """The fronts of ``FAMILIES`` on the plane ``y`` against ``x`` and which one is lower (``Dominance``)."""
    points = {f: family_points(metrics, f, y, x) for f in FAMILIES}
    front = {}
    for f, (labels, xs, ys) in points.items():
        on = pareto_front(xs, ys)
        front[f] = tuple(labels[i] for i in np.argsort(xs, kind="stable") if on[i])
    all_x = np.concatenate([p[1] for p in points.values()])
    all_y = np.concatenate([p[2] for p in points.values()])
    owner = [f for f, p in points.items() for _ in p[0]]
    on_all = pareto_front(all_x, all_y)
    combined = {f: int(sum(1 for o, on in zip(owner, on_all) if on and o == f)) for f in FAMILIES}
    if any(p[1].size == 0 for p in points.values()):
        return Dominance(y, x, front, combined, None, None, None, None, None)
    lo = max(float(p[1].min()) for p in points.values())  # the budgets both families have sampled
    hi = min(float(p[1].max()) for p in points.values())
    if not (lo > 0 and hi >= lo):
        return Dominance(y, x, front, combined, None, None, None, None, None)
    at = np.geomspace(lo, hi, budgets)
    best = {f: attainment(p[1], p[2], at) for f, p in points.items()}
    a, b = FAMILIES
    diff = best[b] - best[a]  # > 0: fixed width (a) lower
    ok = np.isfinite(diff)
    if not ok.any():
        return Dominance(y, x, front, combined, (lo, hi), None, None, None, None)
    mean = float(np.mean(diff[ok]))
    if mean == 0.0:
        return Dominance(y, x, front, combined, (lo, hi), None, 0.0, 0.0, 0.0, 0.0)
    winner, other = (a, b) if mean > 0 else (b, a)
    gap = best[other][ok] - best[winner][ok]
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(best[other][ok] > 0, gap / best[other][ok], 0.0)
    return Dominance(y, x, front, combined, (lo, hi), winner, float(np.mean(gap)), float(np.mean(rel)),
                     float(np.mean(gap > 0)), float(np.mean(gap < 0)))


# ----------------------------------------------------------------------------- grids to their plateaus

#: A family's sweep has reached its plateau at an end when one more grid step changes its error
#: (visited error, else far change) by at most this (rad): beyond it the family has nothing new to show.
PLATEAU_TOLERANCE = 1.0e-3
#: Grid steps added at most per end before the plateau is declared not reached (reported as such).
MAX_EXTENSIONS = 12
#: Extension steps are the grid's end ratio to this power (2: a 2x grid extends by 4x steps), so reaching a
#: plateau far beyond the grid costs half the points; the plateau test is then over the larger step.
EXTENSION_POWER = 2
#: Smallest width or curvature a grid is extended to (below it every kernel is flat over the workspace).
MIN_GRID_VALUE = 1.0e-4


@dataclass(frozen=True)
class GridEnd:
    """One end of one family's grid after ``plateau_grids``: the value there, whether the family's
    error changed by at most ``PLATEAU_TOLERANCE`` over the last step (``plateau``; None: fewer than
    two points), that change (rad), the steps added and why extension stopped."""

    family: str
    end: str  # "low" or "high" (of w or c)
    value: float
    plateau: bool | None
    change: float | None
    added: int
    stopped: str  # "plateau", "limit" (max_width / MIN_GRID_VALUE), "steps" (MAX_EXTENSIONS), "given", "single"

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _error_metric(problem: "ComparisonInput") -> str:
    return "visited_error" if problem.intended is not None else "far_change"


class _ErrorOf:
    """The plateau metric of one method trained on all examples (cached by spec): visited error, else
    far change. One training and one prediction over the frames each, no leave-one-out."""

    def __init__(self, problem: "ComparisonInput") -> None:
        self.problem, self.y = problem, offset_targets(problem)
        self.prior_q = problem.prior.predict(problem.frames_x)
        distance = problem.far_distance if problem.far_distance is not None else far_threshold(
            problem.frames_x, problem.example_x)
        self.far = far_grid(problem.frames_x, problem.example_x, problem.grid_steps, distance)
        self.cache: dict[MethodSpec, float] = {}

    def __call__(self, spec: MethodSpec) -> float:
        if spec not in self.cache:
            p = self.problem
            offset = train_method(spec, p.example_x, self.y, p.settings, snapshots=False).final.predict(p.frames_x)
            if p.intended is not None:
                value = mean_error(self.prior_q + offset, p.intended)
            else:
                value = mean_error(offset[self.far], np.zeros_like(offset[self.far])) if self.far.size else None
            self.cache[spec] = math.nan if value is None else float(value)
        return self.cache[spec]


def _extend_end(values: list[float], low: bool, error: Callable[[float], float], ceiling: float,
                extend: bool, family: str) -> GridEnd:
    """Grow ``values`` (ascending) at one end by its end step until the error's last step is flat."""
    end = "low" if low else "high"
    added = 0
    step = None  # the grid's own end ratio, squared: the plateau is looked for in steps of twice its log step
    while True:
        if len(values) < 2:
            return GridEnd(family, end, values[0] if values else math.nan, None, None, added, "single")
        a, b = (values[0], values[1]) if low else (values[-1], values[-2])
        change = abs(error(a) - error(b))
        if change <= PLATEAU_TOLERANCE:
            return GridEnd(family, end, a, True, change, added, "plateau")
        if not extend:
            return GridEnd(family, end, a, False, change, added, "given")
        if added >= MAX_EXTENSIONS:
            return GridEnd(family, end, a, False, change, added, "steps")
        step = step if step is not None else (a / b) ** EXTENSION_POWER
        nxt = a * step
        if not (MIN_GRID_VALUE <= nxt <= ceiling):
            return GridEnd(family, end, a, False, change, added, "limit")
        values.insert(0, nxt) if low else values.append(nxt)
        added += 1


def plateau_grids(problem: "ComparisonInput", grid: SweepGrid, extend_widths: bool = True,
                  extend_curvatures: bool = True) -> tuple[SweepGrid, tuple[GridEnd, ...]]:
    """``grid`` with each family's sweep extended at each end, in steps of its own end ratio squared
    (``EXTENSION_POWER``), until one more step changes that family's error by at most ``PLATEAU_TOLERANCE`` rad (at most ``MAX_EXTENSIONS`` steps,
    widths up to ``max_width``, nothing below ``MIN_GRID_VALUE``); a family not to extend (its values
    were given) is only checked. Returns the grid and the four ends (``GridEnd``), as reported."""
    error = _ErrorOf(problem)
    widths, curvatures = list(grid.widths), list(grid.curvatures)
    ends = []
    for family, values, extend, ceiling, spec in (
            ("fixed-width", widths, extend_widths, problem.settings.max_width,
             lambda v: MethodSpec("fixed-width", width=v)),
            ("fixed-curvature", curvatures, extend_curvatures, math.inf,
             lambda v: MethodSpec("fixed-curvature", curvature=v))):
        for low in (True, False):
            ends.append(_extend_end(values, low, lambda v, spec=spec: error(spec(v)), ceiling, extend, family))
    extended = SweepGrid(tuple(widths), tuple(curvatures), grid.correction_sizes, grid.reference_width,
                         grid.reference_curvature)
    return extended, tuple(ends)


# ----------------------------------------------------------------------------- the matched curve

#: Bootstrap resamples of the examples behind every interval of the matched curve, and its level.
BOOTSTRAP_RESAMPLES = 200
CONFIDENCE = 0.95
#: What a point of the matched curve says (its interval of the error difference against zero).
VERDICTS = ("fixed curvature lower", "fixed width lower", "no difference shown", "no matched width")
#: The rivals the curve is drawn for: the width matched on achieved curvature, and on the filtered
#: peak offset acceleration.
CURVE_ROLES = ("matched-curvature", "matched-acceleration")


def filtered_problem(problem: "ComparisonInput") -> "ComparisonInput":
    """The problem with its operator angles smoothed by ``ACCELERATION_FILTER`` (what the acceleration
    match is computed on: the matched-acceleration rival meets the *filtered* peak offset acceleration)."""
    return dataclasses.replace(problem, frames_x=smoothed_angles(problem.frames_x))


def rivals_at(problem: "ComparisonInput", curvature: float, smooth: "ComparisonInput | None" = None) -> Rivals:
    """``matched_rivals`` of ``curvature`` on the filtered input, so the acceleration it matches is
    ``peak_offset_acceleration_filtered`` (achieved curvature and c/|a_1| do not depend on the frames)."""
    rivals = matched_rivals(smooth if smooth is not None else filtered_problem(problem), curvature)
    acceleration = dataclasses.replace(rivals.matched_acceleration, metric="peak_offset_acceleration_filtered")
    return dataclasses.replace(rivals, matched_acceleration=acceleration)


@dataclass(frozen=True)
class CurvePoint:
    """One curvature ``c`` of the matched curve against one rival (``role``): fixed curvature ``c``'s
    achieved curvature (rad/rad^2) and filtered peak offset acceleration (rad/s^2), the matched width
    (None: none found) and what it achieved of the matched metric, both methods' error (``metric``, rad)
    on all examples, ``difference`` = fixed curvature's - the width's (< 0: fixed curvature lower), its
    bootstrap interval ``[low, high]`` and the verdict (``VERDICTS``)."""

    role: str
    curvature: float
    achieved_curvature: float
    filtered_acceleration: float
    width: float | None
    matched_value: float | None
    error_curvature: float | None
    error_width: float | None
    difference: float | None
    low: float | None
    high: float | None
    verdict: str

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Band:
    """Consecutive curvatures of the grid (``low``..``high``, rad/rad^2) with one verdict against one
    rival; ``difference`` and ``interval``: the range of the points' differences and of their intervals."""

    role: str
    low: float
    high: float
    verdict: str
    points: int
    difference: tuple[float, float] | None
    interval: tuple[float, float] | None

    def as_dict(self) -> dict[str, Any]:
        return {**self.__dict__, "difference": list(self.difference) if self.difference else None,
                "interval": list(self.interval) if self.interval else None}


@dataclass(frozen=True)
class MatchedCurve:
    """For every curvature of the sweep, fixed curvature ``c`` against the fixed widths matched to it
    (``CURVE_ROLES``), with intervals by bootstrap over the session's examples and verdicts per band."""

    metric: str
    resamples: int
    seed: int
    confidence: float
    learning_rate: float
    regularization: float
    points: tuple[CurvePoint, ...]

    def of(self, role: str) -> tuple[CurvePoint, ...]:
        return tuple(p for p in self.points if p.role == role)

    def bands(self, role: str) -> tuple[Band, ...]:
        return curve_bands(self.of(role))

    def verdict_at(self, role: str, curvature: float) -> str | None:
        return next((p.verdict for p in self.of(role) if p.curvature == curvature), None)

    def as_dict(self) -> dict[str, Any]:
        return {"metric": self.metric, "difference": "fixed curvature c minus the matched fixed width (rad)",
                "interval": f"{self.confidence:.0%} BCa bootstrap (scipy.stats.bootstrap) over the examples "
                f"({self.resamples} resamples, seed {self.seed}; each resample in session order, the matched widths "
                "held fixed)",
                "resamples": self.resamples, "seed": self.seed, "confidence": self.confidence,
                "learning_rate": self.learning_rate, "regularization": self.regularization,
                "points": [p.as_dict() for p in self.points],
                "bands": {role: [b.as_dict() for b in self.bands(role)] for role in CURVE_ROLES}}


def curve_bands(points: Sequence[CurvePoint]) -> tuple[Band, ...]:
    """The maximal runs of consecutive points (ascending c) with the same verdict."""
    ordered = sorted(points, key=lambda p: p.curvature)
    bands: list[Band] = []
    start = 0
    for i in range(1, len(ordered) + 1):
        if i < len(ordered) and ordered[i].verdict == ordered[start].verdict:
            continue
        run = ordered[start:i]
        diffs = [p.difference for p in run if p.difference is not None]
        lows = [p.low for p in run if p.low is not None]
        highs = [p.high for p in run if p.high is not None]
        bands.append(Band(run[0].role, run[0].curvature, run[-1].curvature, run[0].verdict, len(run),
                          (min(diffs), max(diffs)) if diffs else None,
                          (min(lows), max(highs)) if lows and highs else None))
        start = i
    return tuple(bands)


def _verdict(low: float | None, high: float | None) -> str:
    if low is None or high is None:
        return VERDICTS[2]
    if high < 0:
        return VERDICTS[0]
    if low > 0:
        return VERDICTS[1]
    return VERDICTS[2]


class _VisitedError:
    """``visited_error`` of an offset, as ``mean_error(prior + o, intended)`` computes it, with the rows
    and joints it counts chosen once (the matched curve asks it ~10^4 times per session)."""

    def __init__(self, problem: "ComparisonInput") -> None:
        intended = np.asarray(problem.intended, dtype=float)
        self.joints = np.isfinite(intended).any(axis=0)
        prior_q = problem.prior.predict(problem.frames_x)
        rows = (np.isfinite(prior_q[:, self.joints]).all(axis=1) & np.isfinite(problem.frames_x).all(axis=1)
                & np.isfinite(intended[:, self.joints]).all(axis=1))
        self.x = problem.frames_x[rows]
        self.gap = prior_q[rows][:, self.joints] - intended[rows][:, self.joints]

    def __call__(self, offset: Mapping) -> float:
        if self.x.shape[0] == 0 or not self.joints.any():
            return math.nan
        return float(np.linalg.norm(self.gap + offset.predict(self.x)[:, self.joints], axis=1).mean())


def matched_curve(problem: "ComparisonInput", curvatures: Sequence[float], resamples: int = BOOTSTRAP_RESAMPLES,
                  seed: int = 0, confidence: float = CONFIDENCE,
                  rivals: dict[float, Rivals] | None = None) -> MatchedCurve | None:
    """The matched curve over ``curvatures`` (None without an intended mapping: no error to compare).

    Per ``c``: its rivals (``rivals_at``; given ones reused, then held fixed), the difference of visited
    errors (fixed curvature ``c`` minus each matched width) trained on all examples, and its BCa
    interval at ``confidence`` by ``scipy.stats.bootstrap`` over the examples (``resamples`` resamples
    of the example indices, each trained in session order; the generator seeded with ``seed`` afresh
    for every ``c``, so every curvature of every grid sees the same resamples and adding grid points
    never moves another point's interval). A family is lower only where the interval excludes zero.
    """
    if problem.intended is None:
        return None
    y = offset_targets(problem)
    visited = _VisitedError(problem)
    smooth = filtered_problem(problem)
    E = problem.example_x.shape[0]

    def error(spec: MethodSpec | None, rows: np.ndarray) -> float:
        if spec is None:
            return math.nan
        rows = np.sort(rows)
        return visited(train_method(spec, problem.example_x[rows], y[rows], problem.settings, snapshots=False).final)

    points = []
    for c in sorted(dict.fromkeys(float(c) for c in curvatures)):
        found = (rivals or {}).get(c) or rivals_at(problem, c, smooth)
        matches = (found.matched_curvature, found.matched_acceleration)
        specs = [MethodSpec("fixed-curvature", curvature=c)] + [
            None if m.width is None else MethodSpec("fixed-width", width=m.width) for m in matches]

        def statistic(rows: np.ndarray) -> np.ndarray:
            reference = error(specs[0], rows)
            return np.array([reference - error(spec, rows) for spec in specs[1:]])

        full = np.arange(E)
        reference, estimate = error(specs[0], full), statistic(full)
        low, high = _bca_interval(statistic, E, resamples, seed, confidence)
        for k, (role, match) in enumerate(zip(CURVE_ROLES, matches)):
            common = dict(role=role, curvature=c, achieved_curvature=found.reference_curvature,
                          filtered_acceleration=found.reference_acceleration, error_curvature=float(reference))
            if match.width is None:
                points.append(CurvePoint(**common, width=None, matched_value=None, error_width=None, difference=None,
                                         low=None, high=None, verdict=VERDICTS[3]))
                continue
            lo, hi = (None, None) if low is None else (float(low[k]), float(high[k]))
            points.append(CurvePoint(**common, width=match.width, matched_value=match.achieved,
                                     error_width=float(reference - estimate[k]), difference=float(estimate[k]),
                                     low=lo, high=hi, verdict=_verdict(lo, hi)))
    return MatchedCurve("visited_error", int(resamples), int(seed), float(confidence),
                        float(problem.settings.learning_rate), float(problem.settings.regularization), tuple(points))


def _bca_interval(statistic: Callable[[np.ndarray], np.ndarray], n: int, resamples: int, seed: int,
                  confidence: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``scipy.stats.bootstrap`` BCa interval of a vector ``statistic`` of example indices ``0..n-1``.

    Where BCa is undefined (every resample gives the same value, so no spread to correct) the percentile
    interval of the resamples stands in (then [v, v]: no difference shown). None with fewer than 2 examples.
    """
    if n < 2:
        return None, None
    import warnings

    from scipy.stats import bootstrap

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DegenerateDataWarning / RuntimeWarning: handled just below
        found = bootstrap((np.arange(n),), statistic, n_resamples=resamples, vectorized=False, method="BCa",
                          confidence_level=confidence, random_state=np.random.default_rng(seed))
        tail = 100.0 * (1.0 - confidence) / 2.0
        spread = np.nanpercentile(found.bootstrap_distribution, [tail, 100.0 - tail], axis=-1)
    low = np.where(np.isfinite(found.confidence_interval.low), found.confidence_interval.low, spread[0])
    high = np.where(np.isfinite(found.confidence_interval.high), found.confidence_interval.high, spread[1])
    return low, high



#: Roles of the headline rows, in table order (``ComparisonResult.headline``: role -> label).
HEADLINE_ROLES = ("prior", "fixed-curvature", "matched-curvature", "matched-acceleration", "first-kernel",
                  "fixed-width", "global-offset", "batch-ridge")
FAMILY_WORDS = {"fixed-width": "fixed width", "fixed-curvature": "fixed curvature"}
METRIC_WORDS = {"visited_error": "visited error", "far_change": "far change", "max_curvature": "achieved curvature",
                "peak_offset_acceleration": "peak offset acceleration",
                "peak_offset_acceleration_filtered": "filtered peak offset acceleration"}
METRIC_UNITS = {"visited_error": "rad", "far_change": "rad", "max_curvature": "rad/rad^2",
                "peak_offset_acceleration": "rad/s^2", "peak_offset_acceleration_filtered": "rad/s^2"}


def compare_session(problem: "ComparisonInput", width: float, curvature: float,
                    widths: Sequence[float] | None = None, curvatures: Sequence[float] | None = None,
                    batch_width: float | None = None,
                    progress: Callable[[Sequence[MethodSpec]], Iterable[MethodSpec]] | None = None,
                    resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0,
                    sensitivity: Sequence[tuple[float, float]] = ()) -> "ComparisonResult":
    """compare-kernels on one session: ``session_methods`` trained and measured, with the sweep grid
    (default grids extended to their plateaus, ``plateau_grids``; given ones only checked), the matched
    rivals (``rivals_at``), the matched curve over the curvature sweep (``matched_curve``, bootstrap
    ``resamples``, ``seed``), the headline rows (``HEADLINE_ROLES``), the fronts on every ``FRONT_PLANES``
    plane (``dominance``, descriptive) and the summary in words (``summary_text``). ``sensitivity``:
    (learning rate, regularisation) pairs at which the curve is drawn again (``sensitivity_curves``).
    Pure numpy, no I/O."""
    first = sweep_grids(correction_sizes_of(problem), width, curvature, problem.settings.max_width, widths, curvatures)
    grid, extension = plateau_grids(problem, first, extend_widths=not widths, extend_curvatures=not curvatures)
    smooth = filtered_problem(problem)
    rivals = rivals_at(problem, curvature, smooth)
    specs = session_methods(problem, width, curvature, grid.widths, grid.curvatures, batch_width, rivals)
    result = compare_methods(problem, specs, progress)
    result.grid, result.rivals, result.extension = grid, rivals, extension
    headline = {"prior": "prior", "fixed-curvature": MethodSpec("fixed-curvature", curvature=float(curvature)).label}
    for spec in rivals.specs():
        headline[spec.role] = spec.label
    headline["fixed-width"] = MethodSpec("fixed-width", width=float(width)).label
    headline["global-offset"] = "global-offset"
    headline["batch-ridge"] = MethodSpec("batch-ridge", width=float(batch_width or width)).label
    result.headline = headline
    result.fronts = [dominance(result.metrics, y, x) for y, x in FRONT_PLANES]
    curve_c = curve_curvatures(grid, curvature)
    result.curve = matched_curve(problem, curve_c, resamples, seed, rivals={float(curvature): rivals})
    result.sensitivity = sensitivity_curves(problem, curve_c, sensitivity, resamples, seed)
    result.summary = summary_text(result)
    return result


def curve_curvatures(grid: SweepGrid, curvature: float) -> tuple[float, ...]:
    """The curvatures the matched curve is drawn at: the sweep's and the reference ``c``, ascending."""
    return tuple(sorted(dict.fromkeys([*grid.curvatures, float(curvature)])))


#: ``--sensitivity``'s default settings: learning rates x regularisations around the paper's eta = 1, lambda = 0.
SENSITIVITY_LEARNING_RATES = (0.5, 1.0)
SENSITIVITY_REGULARIZATIONS = (0.0, 0.2)


def sensitivity_settings(learning_rates: Sequence[float] = SENSITIVITY_LEARNING_RATES,
                         regularizations: Sequence[float] = SENSITIVITY_REGULARIZATIONS) -> tuple[tuple[float, float], ...]:
    """Every (learning rate, regularisation) pair with eta * lambda <= 1 (the learner's own bound)."""
    return tuple((float(eta), float(lam)) for eta in learning_rates for lam in regularizations if eta * lam <= 1.0)


def sensitivity_curves(problem: "ComparisonInput", curvatures: Sequence[float], settings: Sequence[tuple[float, float]],
                       resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple["MatchedCurve", ...]:
    """The matched curve again at each (learning rate, regularisation) of ``settings`` (the rivals
    re-matched under each: a width matched at eta = 1 is not matched at eta = 0.5)."""
    curves = []
    for eta, lam in settings:
        changed = dataclasses.replace(problem, settings=dataclasses.replace(
            problem.settings, learning_rate=float(eta), regularization=float(lam)))
        curve = matched_curve(changed, curvatures, resamples, seed)
        if curve is not None:
            curves.append(curve)
    return tuple(curves)


def verdict_flips(curves: Sequence["MatchedCurve"], role: str) -> tuple[tuple[float, float, dict[str, str]], ...]:
    """The curvature bands where the verdict against ``role``'s rival differs between ``curves``:
    (low c, high c, {"eta=.. lambda=..": verdict}) per maximal run of consecutive flipping curvatures
    with the same verdicts."""
    if len(curves) < 2:
        return ()
    names = [f"eta={c.learning_rate:g} lambda={c.regularization:g}" for c in curves]
    common = sorted(set.intersection(*[{p.curvature for p in c.of(role)} for c in curves]))
    runs: list[list[Any]] = []
    for c in common:
        verdicts = {name: curve.verdict_at(role, c) for name, curve in zip(names, curves)}
        if len(set(verdicts.values())) == 1:
            continue
        if runs and runs[-1][2] == verdicts and runs[-1][3] == common.index(c) - 1:
            runs[-1][1], runs[-1][3] = c, common.index(c)
        else:
            runs.append([c, c, verdicts, common.index(c)])
    return tuple((float(lo), float(hi), v) for lo, hi, v, _ in runs)


def _num(value: float | None, unit: str = "") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.3g}" + (f" {unit}" if unit else "")


ROLE_WORDS = {"matched-curvature": "achieved curvature", "matched-acceleration": "filtered peak offset acceleration"}


def _span(low: float, high: float) -> str:
    return f"c = {_num(low)}" if low == high else f"c = {_num(low)}-{_num(high)}"


def _band_words(band: "Band") -> str:
    where = _span(band.low, band.high)
    if band.verdict in VERDICTS[:2] and band.difference and band.interval:
        lo, hi = sorted(abs(v) for v in band.difference)
        return (f"{band.verdict} for {where} (by {_num(lo)}" + (f"-{_num(hi)}" if hi != lo else "")
                + f" rad; intervals within [{_num(band.interval[0])}, {_num(band.interval[1])}])")
    return f"{band.verdict} for {where}"


def curve_text(curve: "MatchedCurve", examples: int) -> list[str]:
    """The matched curve's bands in words, one clause per rival role."""
    parts = []
    for role in CURVE_ROLES:
        bands = curve.bands(role)
        if bands:
            parts.append(f"against the fixed width matched on {ROLE_WORDS[role]} (visited-error difference, "
                         f"{curve.confidence:.0%} bootstrap interval over the {examples} examples, {curve.resamples} "
                         f"resamples): " + ", ".join(_band_words(b) for b in bands))
    return parts


def _reference_words(curve: "MatchedCurve", curvature: float) -> list[str]:
    parts = []
    for point in curve.of("matched-curvature") + curve.of("matched-acceleration"):
        if point.curvature != curvature or point.difference is None:
            continue
        parts.append(f"at the reference c = {_num(curvature)} against w = {point.width:g} (matched on "
                     f"{ROLE_WORDS[point.role]}: {_num(point.matched_value)} vs "
                     f"{_num(point.achieved_curvature if point.role == 'matched-curvature' else point.filtered_acceleration)}"
                     f" {'rad/rad^2' if point.role == 'matched-curvature' else 'rad/s^2'}) visited error "
                     f"{_num(point.error_curvature)} vs {_num(point.error_width)} rad, difference "
                     f"{_num(point.difference)} [{_num(point.low)}, {_num(point.high)}]: {point.verdict}")
    return parts


def _grid_words(result: "ComparisonResult") -> str:
    grid, y = result.grid, _error_metric(result.problem)
    head = (f"grids: {len(grid.widths)} widths {_num(grid.widths[0])}-{_num(grid.widths[-1])}, "
            f"{len(grid.curvatures)} curvatures {_num(grid.curvatures[0])}-{_num(grid.curvatures[-1])}")
    open_ends = [e for e in result.extension if not e.plateau]
    if not result.extension:
        return head
    if not open_ends:
        return (f"{head}, each family's {METRIC_WORDS[y]} changing by at most {PLATEAU_TOLERANCE:g} rad over the "
                "last step at both ends (plateaus reached)")
    said = "; ".join(f"{FAMILY_WORDS[e.family]}'s {e.end} end ({_num(e.value)}) "
                     + ("has one point" if e.change is None else f"still changes by {_num(e.change)} rad per step")
                     + {"given": " (grid as given)", "limit": " (at the grid's limit)",
                        "steps": f" (after {MAX_EXTENSIONS} added steps)"}.get(e.stopped, "") for e in open_ends)
    return f"{head}; no plateau at: {said}"


def _best_words(result: "ComparisonResult") -> str:
    y = _error_metric(result.problem)
    best = []
    for family in (*FAMILIES, "global-offset"):
        rows = [m for m in result.metrics if m.kind == family and not m.role and getattr(m, y) is not None]
        if rows:
            m = min(rows, key=lambda m: getattr(m, y))
            best.append(f"{m.label} {_num(getattr(m, y))}")
    return (f"lowest {METRIC_WORDS[y]} on the grids (one session, no interval): " + ", ".join(best)) if best else ""


def flip_text(curves: Sequence["MatchedCurve"]) -> list[str]:
    """Where the verdict changes with the learning settings (``verdict_flips``), in words."""
    if len(curves) < 2:
        return []
    tried = ", ".join(f"eta={c.learning_rate:g} lambda={c.regularization:g}" for c in curves)
    parts = []
    for role in CURVE_ROLES:
        if not all(c.of(role) for c in curves):
            continue
        flips = verdict_flips(curves, role)
        if not flips:
            parts.append(f"at matched {ROLE_WORDS[role]} the verdicts hold at every setting tried ({tried})")
            continue
        said = "; ".join(f"{_span(lo, hi)} (" + ", ".join(f"{k}: {v}" for k, v in verdicts.items()) + ")"
                         for lo, hi, verdicts in flips)
        parts.append(f"at matched {ROLE_WORDS[role]} the verdict changes with the settings for {said}")
    return parts


def summary_text(result: "ComparisonResult") -> str:
    """What the comparison shows, in words, every number from the result: the matched curve's verdict
    per curvature band (a family is "lower" only where the interval excludes zero), the reference point,
    the grids and whether each family reached its plateau, the lowest error of each family on them (as
    single values, not a verdict) and, with ``sensitivity``, the bands where the verdict flips."""
    parts: list[str] = []
    if result.curve is not None:
        parts += curve_text(result.curve, int(result.problem.example_x.shape[0]))
        parts += _reference_words(result.curve, result.grid.reference_curvature if result.grid else math.nan)
    else:
        parts.append("no matched curve: the session has no intended mapping to measure errors against")
    if result.grid is not None:
        parts.append(_grid_words(result))
    best = _best_words(result)
    if best:
        parts.append(best)
    parts += flip_text(((result.curve,) if result.curve is not None else ()) + tuple(result.sensitivity))
    text = "; ".join(parts)
    return (text[:1].upper() + text[1:] + ".") if text else ""


def headline_labels(result: "ComparisonResult") -> list[str]:
    """The labels of the headline rows in ``HEADLINE_ROLES`` order (all methods without a headline)."""
    if not result.headline:
        return [m.label for m in result.metrics]
    present = {m.label for m in result.metrics}
    return [label for role in HEADLINE_ROLES if (label := result.headline.get(role)) in present]


FRONT_CODES = {plane: f"{'err' if plane[0] == 'visited_error' else 'far'}/{'curv' if plane[1] == 'max_curvature' else 'acc'}"
               for plane in FRONT_PLANES}
SWEEP_COLUMNS = ("method", "visited_error", "far_change", "max_curvature", "peak_offset_acceleration",
                 "peak_offset_acceleration_filtered", "p99_offset_acceleration_filtered", "fronts")
#: The matched curve's table: one row per curvature and rival (``CurvePoint``).
CURVE_COLUMNS = ("c", "achieved_curvature", "filtered_acceleration", "rival", "width", "matched_value",
                 "fc_error", "fw_error", "difference", "low", "high", "verdict")
VERDICT_CODES = {VERDICTS[0]: "FC lower", VERDICTS[1]: "FW lower", VERDICTS[2]: "-", VERDICTS[3]: "no match"}


def curve_rows(curve: "MatchedCurve") -> list[list[Any]]:
    """The matched curve's points in ``CURVE_COLUMNS`` order, by curvature then rival."""
    order = {role: i for i, role in enumerate(CURVE_ROLES)}
    return [[p.curvature, p.achieved_curvature, p.filtered_acceleration, p.role.split("-")[1], _f(p.width),
             _f(p.matched_value), _f(p.error_curvature), _f(p.error_width), _f(p.difference), _f(p.low), _f(p.high),
             p.verdict] for p in sorted(curve.points, key=lambda p: (p.curvature, order[p.role]))]


def _setting_name(curve: "MatchedCurve") -> str:
    return f"eta={curve.learning_rate:g} lambda={curve.regularization:g}"


def sensitivity_columns(curves: Sequence["MatchedCurve"]) -> tuple[str, ...]:
    return ("c", *(_setting_name(c) for c in curves))


def sensitivity_rows(curves: Sequence["MatchedCurve"], role: str) -> list[list[Any]]:
    """Per curvature the verdict code (``VERDICT_CODES``) against ``role``'s rival under each setting."""
    values = sorted({p.curvature for c in curves for p in c.of(role)})
    return [[c, *(VERDICT_CODES.get(curve.verdict_at(role, c) or "", "") for curve in curves)] for c in values]


def sweep_rows(result: "ComparisonResult") -> list[list[Any]]:
    """One row per method of the two families in ``SWEEP_COLUMNS`` order; ``fronts`` names the
    planes (``FRONT_CODES``: err/curv = visited error against achieved curvature, ...) whose
    family front the method is on."""
    on = {}
    for d in result.fronts:
        for labels in d.front.values():
            for label in labels:
                on.setdefault(label, []).append(FRONT_CODES[(d.y, d.x)])
    rows = []
    for family in FAMILIES:
        for m in sorted((m for m in result.metrics if m.kind == family),
                        key=lambda m: (m.width or 0.0, m.curvature or 0.0, m.role)):
            rows.append([m.label, _f(m.visited_error), _f(m.far_change), _f(m.max_curvature),
                         _f(m.peak_offset_acceleration), _f(m.peak_offset_acceleration_filtered),
                         _f(m.p99_offset_acceleration_filtered), " ".join(on.get(m.label, [])) or "-"])
    return rows


# ----------------------------------------------------------------------------- table and JSON

TABLE_COLUMNS = ("method", "loo_error", "visited_error", "far_error", "far_change", "max_curvature",
                 "bound", "peak_acceleration", "peak_offset_acceleration", "peak_acceleration_filtered",
                 "p99_acceleration_filtered", "peak_offset_acceleration_filtered", "p99_offset_acceleration_filtered",
                 "reach_median", "clamped_frames", "examples_needed")


def table_rows(result: ComparisonResult, labels: Sequence[str] | None = None) -> list[list[Any]]:
    """One row per method in ``TABLE_COLUMNS`` order (floats; NaN prints as '-'); only ``labels``
    (in that order) when given."""
    rows = []
    by_label = {m.label: m for m in result.metrics}
    for m in (result.metrics if labels is None else [by_label[label] for label in labels]):
        d = m.as_dict()
        rows.append([
            m.label, _f(d["loo_error"]), _f(d["visited_error"]), _f(d["far_error"]), _f(d["far_change"]),
            _f(d["max_curvature"]), _f(d["curvature_bound"]), _f(d["peak_acceleration"]),
            _f(d["peak_offset_acceleration"]), _f(d["peak_acceleration_filtered"]), _f(d["p99_acceleration_filtered"]),
            _f(d["peak_offset_acceleration_filtered"]), _f(d["p99_offset_acceleration_filtered"]),
            "inf" if m.kind == "global-offset" else _f(d["reach_median"]),
            m.clamped_frames, "-" if m.examples_needed is None else m.examples_needed,
        ])
    return rows


def _f(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def metrics_json(result: ComparisonResult) -> dict[str, Any]:
    """The JSON payload: definitions, per-method metrics, the examples and the far grid size."""
    p = result.problem
    return {
        "definitions": METRIC_DEFINITIONS,
        "method_definitions": METHOD_DEFINITIONS,
        "joint_names": list(p.joint_names),
        "examples": {
            "indices": p.example_indices.tolist(),
            "x": p.example_x.tolist(),
            "targets": _nulls(p.example_targets),
            "offset_targets": _nulls(result.offset_targets),
        },
        "settings": dict(p.settings.__dict__),
        "far_grid": {"frames": int(result.far_frames.size), "far_distance": result.far_distance, "steps": p.grid_steps},
        "has_intended": p.intended is not None,
        "methods": [m.as_dict() for m in result.metrics],
        "sweep": None if result.grid is None else {
            "widths": list(result.grid.widths), "curvatures": list(result.grid.curvatures),
            "correction_sizes": list(result.grid.correction_sizes),
            "reference_width": result.grid.reference_width, "reference_curvature": result.grid.reference_curvature},
        "rivals": None if result.rivals is None else result.rivals.as_dict(),
        "acceleration_filter": ACCELERATION_FILTER,
        "grid_extension": {"tolerance_rad": PLATEAU_TOLERANCE, "max_steps": MAX_EXTENSIONS,
                           "ends": [e.as_dict() for e in result.extension]},
        "matched_curve": None if result.curve is None else result.curve.as_dict(),
        "sensitivity": None if not result.sensitivity else {
            "curves": [c.as_dict() for c in result.sensitivity],
            "flips": {role: [{"low": lo, "high": hi, "verdicts": v}
                             for lo, hi, v in verdict_flips((result.curve, *result.sensitivity), role)]
                      for role in CURVE_ROLES}},
        "headline": dict(result.headline),
        "fronts": [d.as_dict() for d in result.fronts],
        "summary": result.summary,
    }


def _nulls(values: np.ndarray) -> list[list[float | None]]:
    """Rows as lists with NaN (joint not named) as None (JSON null)."""
    return [[None if not math.isfinite(v) else v for v in row] for row in values.tolist()]


# ----------------------------------------------------------------------------- arrays for the recording


def slice_through(x0: np.ndarray, axis: int, span: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses along input ``axis`` through ``x0``: values ``(steps,)`` and poses ``(steps, 4)``."""
    values = x0[axis] + np.linspace(-span, span, steps)
    poses = np.repeat(x0[None, :], steps, axis=0)
    poses[:, axis] = values
    return values, poses


def example_slices(result: ComparisonResult, span: float = 1.0, steps: int = 81,
                   labels: Sequence[str] | None = None) -> dict[str, Any]:
    """1-D slices of every method's final function through each example along each input angle.

    Returns ``{"t": (E, 4, S) angle values, "prior": (E, 4, S, n), "<label>": (E, 4, S, n) f values}``
    (the paper's figures 3 and 10: one plot per example, input angle and joint); only the methods
    ``labels`` when given.
    """
    p = result.problem
    E, d = p.example_x.shape
    t = np.zeros((E, d, steps))
    poses = np.zeros((E, d, steps, d))
    for i in range(E):  # E x 4 tiny slices, then one predict per method over all of them
        for j in range(d):
            t[i, j], poses[i, j] = slice_through(p.example_x[i], j, span, steps)
    flat = poses.reshape(-1, d)
    prior = p.prior.predict(flat)
    out: dict[str, Any] = {"t": t, "prior": prior.reshape(E, d, steps, -1)}
    for method in result.methods:
        if method.spec.kind != "prior" and (labels is None or method.spec.label in labels):
            out[method.spec.label] = (prior + method.final.predict(flat)).reshape(E, d, steps, -1)
    return out


def stepwise_slices(result: ComparisonResult, span: float = 1.0, steps: int = 61,
                    labels: Sequence[str] | None = None) -> dict[str, Any]:
    """Each example as it is taken: slices through example ``i`` of f before and after it.

    Returns ``{"t": (E, 4, S), "prior": (E, 4, S, n), "<label>": {"before": (E, 4, S, n), "after": ...}}``,
    where "before" is the snapshot after examples ``0..i-1`` and "after" the one after ``0..i`` (for
    the recording's example-index timeline: how each method's function changes as examples arrive);
    only the methods ``labels`` when given.
    """
    p = result.problem
    E, d = p.example_x.shape
    t = np.zeros((E, d, steps))
    poses = np.zeros((E, d, steps, d))
    for i in range(E):
        for j in range(d):
            t[i, j], poses[i, j] = slice_through(p.example_x[i], j, span, steps)
    prior = p.prior.predict(poses.reshape(-1, d)).reshape(E, d, steps, -1)
    out: dict[str, Any] = {"t": t, "prior": prior}
    for method in result.methods:
        if method.spec.kind == "prior" or (labels is not None and method.spec.label not in labels):
            continue
        before = np.stack([method.snapshots[i].predict(poses[i].reshape(-1, d)) for i in range(E)]) if E else prior
        after = np.stack([method.snapshots[i + 1].predict(poses[i].reshape(-1, d)) for i in range(E)]) if E else prior
        out[method.spec.label] = {
            "before": prior + before.reshape(prior.shape), "after": prior + after.reshape(prior.shape)}
    return out
