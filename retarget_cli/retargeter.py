"""The retargetting function ``f(x) = f_prior(x) + o(x)`` over a session (pure numpy, no I/O).

This module turns a session's examples into arrays, trains the offset ``o`` (online NORMA with a
snapshot after each example, or the batch solution), and predicts robot poses for all frames at once.

Shapes, units and conventions (every array here follows them):

- operator poses ``X``: ``(F, 4)`` radians in ``config.OPERATOR_ANGLES`` order; NaN rows = arm
  angles undefined in that frame. Robot poses ``Q``: ``(F, n)`` radians in ``joint_names`` order
  (the config's ``arm_joints``); a NaN row of ``X`` gives a NaN row of ``Q``.
- times: int64 nanoseconds of MCAP log time (``session.times_ns``); ``t_s`` in reports is seconds
  since the session's first frame.
- example numbers: an example's 0-based position in the session's example stream. They are the
  numbers the ``train`` table prints and ``--drop`` takes; dropping keeps the others' numbers.
- an example that does not name a joint leaves it unconstrained: its offset target there is the
  value the offset already has at ``x_i`` (residual 0, the example neither pulls nor pushes that
  joint). Online this is the function just before the example; in batch mode, where there is no
  "before", it is the prior (offset target 0).
- the offset target is ``y_i = q_i - f_prior(x_i)`` (``learner.update(x_i, y_i)``): the prior belongs
  in the residual (CONVENTIONS section 1).
- snapshots (online mode): ``snapshots.learners[k]`` is the offset after the first ``k`` used
  examples (``k = 0``: untrained). A frame at time ``t`` uses the snapshot of the examples strictly
  before ``t``: the operator sees a correction from the frame after the one it labels.

Public API (coded against by replay, compare and study):

- ``ExampleSet``, ``session_examples(session, config, angles, drop=())``, ``examples_from_arrays(...)``
- ``TrainingSettings`` (``from_kernel_defaults``, ``policy_object()``, ``new_learner(n)``),
  ``train(examples, prior, settings, curvature_search=True)``
- ``RetargetingFunction(prior, learner)`` with ``.predict(X)``, ``.offset(X)``, ``.as_prior(...)``
- ``Snapshots`` with ``.index_at(times_ns)``, ``.function(k, prior)``
- ``TrainingResult`` with ``.function``, ``.snapshots``, ``.rows``, ``.stepwise_predict(X, times_ns)``
- ``stepwise_predict(prior, snapshots, X, times_ns)``, ``intended_targets(session, config)``,
  ``pose_error(Q, Q_ref)``, ``default_prior_name(session, config)``
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .config import OPERATOR_ANGLES, KernelDefaults, RobotConfig
from .errors import RetargetError
from .learner import (CurvatureReport, FixedCurvature, FixedWidth, LearnerParameterError, OffsetLearner, UpdateReport,
                      curvature_report, local_curvature)
from .priors import ModelPrior, Prior, as_poses, predict_defined
from .session import Session

MODES = ("online", "batch")
POLICIES = ("fixed-width", "fixed-curvature")

#: The most examples one session may hold (its own and an examples file's together): the examples
#: file's documented limit (``safe_yaml.CONFIG_LIMITS.max_items``). Training is linear per example
#: (``benchmarks/bench_train_scaling.py``: 10,000 examples within a minute and 2 GB); above this a
#: session is refused with one line rather than run for an unbounded time.
MAX_EXAMPLES = 10_000


# ----------------------------------------------------------------------------- examples


@dataclass(frozen=True)
class ExampleSet:
    """A session's examples aligned to the robot's joints, all of them (dropped ones flagged).

    - ``numbers`` ``(E,)`` int: example numbers (see module docstring).
    - ``times_ns`` ``(E,)`` int64 log time; ``t_s`` ``(E,)`` seconds since the session start.
    - ``frame_index`` ``(E,)`` int64: the labelled skeleton frame (-1 for examples built from arrays).
    - ``x`` ``(E, 4)`` rad: the operator's arm angles at that frame (NaN if undefined).
    - ``targets`` ``(E, n)`` rad in ``joint_names`` order; NaN = joint not named by the example.
    - ``dropped`` ``(E,)`` bool: left out of training (``--drop``).
    """

    numbers: np.ndarray
    times_ns: np.ndarray
    t_s: np.ndarray
    frame_index: np.ndarray
    x: np.ndarray
    targets: np.ndarray
    joint_names: tuple[str, ...]
    dropped: np.ndarray

    def __len__(self) -> int:
        return int(self.numbers.shape[0])

    @property
    def named(self) -> np.ndarray:
        """``(E, n)`` bool: which joints each example constrains."""
        return np.isfinite(self.targets)

    @property
    def used(self) -> np.ndarray:
        return ~self.dropped

    def label(self, i: int) -> str:
        """How errors and reports name example at position ``i``: ``example 3 (t=12.40 s)``."""
        return f"example {int(self.numbers[i])} (t={float(self.t_s[i]):.2f} s)"

    def with_dropped(self, drop: Iterable[int]) -> "ExampleSet":
        """A copy with the examples numbered in ``drop`` left out (unknown numbers -> RetargetError)."""
        return replace(self, dropped=self.dropped | _drop_mask(self.numbers, drop))


def _drop_mask(numbers: np.ndarray, drop: Iterable[int]) -> np.ndarray:
    drop = sorted({int(d) for d in drop})
    unknown = [d for d in drop if d not in set(numbers.tolist())]
    if unknown:
        valid = _ranges(numbers) if len(numbers) else "none (the session has no examples)"
        raise RetargetError(f"--drop: there is no example {unknown[0]}; valid example numbers: {valid}")
    return np.isin(numbers, drop)


def _ranges(numbers: np.ndarray) -> str:
    """``0..10`` or ``0..3, 5..12`` (a log example skipped while reading leaves a hole)."""
    values = sorted(set(int(n) for n in numbers))
    parts, start = [], values[0]
    for a, b in zip(values, values[1:] + [None]):
        if b != a + 1:
            parts.append(f"{start}..{a}" if a > start else f"{a}")
            start = b
    return ", ".join(parts)


def session_examples(
    session: Session, config: RobotConfig, angles: np.ndarray, drop: Iterable[int] = ()
) -> ExampleSet:
    """The session's examples as arrays; ``angles`` are the operator's arm angles ``(F, 4)``.

    Example joint names are mapped onto ``config.arm_joints`` (``config.joint_index``: a leading
    '/' is optional). A name the robot lacks raises RetargetError naming the first example that
    uses it, unless that example is dropped (then it is ignored with it).
    """
    ex = session.examples
    if len(ex) > MAX_EXAMPLES:
        raise RetargetError(f"{session.source}: {len(ex):,} examples; at most {MAX_EXAMPLES:,} per session are "
                            "trained (retargeter.MAX_EXAMPLES): split the session or its examples file")
    angles = np.asarray(angles, dtype=float)
    if angles.shape != (session.frame_count, len(OPERATOR_ANGLES)):
        raise ValueError(f"angles must have shape ({session.frame_count}, 4), got {angles.shape}")
    numbers = ex.numbering()
    dropped = _drop_mask(numbers, drop)
    t0 = int(session.times_ns[0]) if session.frame_count else 0
    t_s = (np.asarray(ex.times_ns, dtype=np.int64) - t0) * 1e-9
    targets = np.full((len(ex), len(config.arm_joints)), np.nan)
    raw = np.asarray(ex.targets, dtype=float).reshape(len(ex), len(ex.joint_names))
    for column, name in enumerate(ex.joint_names):
        present = np.isfinite(raw[:, column]) & ~dropped
        if not present.any():
            continue
        try:
            joint = config.joint_index(name)
        except RetargetError:
            first = int(np.flatnonzero(present)[0])
            raise RetargetError(
                f"{session.source}: example {int(numbers[first])} (t={t_s[first]:.2f} s) names joint {name!r}; "
                f"valid: {', '.join(config.arm_joints)}"
            ) from None
        targets[present, joint] = raw[present, column]
    frames = np.asarray(ex.frame_index, dtype=np.int64)
    return ExampleSet(
        numbers=numbers,
        times_ns=np.asarray(ex.times_ns, dtype=np.int64),
        t_s=t_s,
        frame_index=frames,
        x=angles[frames] if len(ex) else np.zeros((0, len(OPERATOR_ANGLES))),
        targets=targets,
        joint_names=tuple(config.arm_joints),
        dropped=dropped,
    )


def examples_from_arrays(
    x: np.ndarray,
    targets: np.ndarray,
    joint_names: Sequence[str],
    times_ns: np.ndarray | None = None,
) -> ExampleSet:
    """Examples built directly from arrays (tests, simulations): ``x`` ``(E, 4)``, ``targets`` ``(E, n)``.

    ``times_ns`` defaults to one example per second starting at 1 s.
    """
    x = np.asarray(x, dtype=float).reshape(-1, len(OPERATOR_ANGLES))
    targets = np.asarray(targets, dtype=float).reshape(x.shape[0], len(joint_names))
    count = x.shape[0]
    times = (
        np.asarray(times_ns, dtype=np.int64)
        if times_ns is not None
        else (np.arange(count, dtype=np.int64) + 1) * 1_000_000_000
    )
    return ExampleSet(
        numbers=np.arange(count),
        times_ns=times,
        t_s=times * 1e-9,
        frame_index=np.full(count, -1, dtype=np.int64),
        x=x,
        targets=targets,
        joint_names=tuple(joint_names),
        dropped=np.zeros(count, dtype=bool),
    )


# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class TrainingSettings:
    """How the offset is trained (the config's kernel defaults, overridden by CLI options).

    ``width`` is the fixed-width ``w = 1/sigma^2`` (1/rad^2); ``curvature`` the fixed-curvature
    bound ``c`` (rad/rad^2, ``|a_i| w_i = c``); ``per_joint``: one width per joint (``w_id = c/|a_id|``)
    instead of one per example from ``||a_i||``.
    """

    policy: str = "fixed-curvature"
    width: float = 4.0
    curvature: float = 2.0
    max_width: float = 1.0e4
    min_width: float | None = None
    per_joint: bool = False
    learning_rate: float = 1.0
    regularization: float = 0.0
    budget: int | None = None
    mode: str = "online"

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise RetargetError(f"--kernel is {self.policy!r}; valid: {', '.join(POLICIES)}")
        if self.mode not in MODES:
            raise RetargetError(f"--mode is {self.mode!r}; valid: {', '.join(MODES)}")
        for option, value in (("--width", self.width), ("--curvature", self.curvature),
                              ("max_width", self.max_width), ("--learning-rate", self.learning_rate)):
            if not (np.isfinite(value) and value > 0):
                raise RetargetError(f"{option} must be a finite number > 0, got {value!r}")
        if self.learning_rate > 1.0:
            raise RetargetError(f"--learning-rate must be in (0, 1], got {self.learning_rate!r}")
        if not (np.isfinite(self.regularization) and self.regularization >= 0):
            raise RetargetError(f"--regularization must be a finite number >= 0, got {self.regularization!r}")
        if self.learning_rate * self.regularization > 1.0:
            raise RetargetError(
                f"--learning-rate x --regularization must be <= 1 (each update scales old terms by "
                f"1 - eta*lambda), got {self.learning_rate * self.regularization!r}"
            )
        if self.budget is not None and self.budget < 1:
            raise RetargetError(f"--budget must be a whole number >= 1, got {self.budget!r}")
        if self.min_width is not None and not (np.isfinite(self.min_width) and self.min_width > 0):
            raise RetargetError(f"min_width must be a finite number > 0, got {self.min_width!r}")

    @classmethod
    def from_kernel_defaults(cls, kernel: KernelDefaults, **overrides: Any) -> "TrainingSettings":
        """Settings from a config's ``kernel`` block; ``overrides`` that are None are ignored."""
        values: dict[str, Any] = {
            "policy": kernel.policy,
            "width": kernel.width,
            "curvature": kernel.curvature,
            "max_width": kernel.max_width,
            "min_width": kernel.min_width,
            "per_joint": kernel.per_joint == "per-joint",
            "learning_rate": kernel.learning_rate,
            "regularization": kernel.regularization,
            "budget": kernel.budget,
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def policy_object(self) -> FixedWidth | FixedCurvature:
        """The learner's width policy for these settings."""
        if self.policy == "fixed-width":
            return FixedWidth(width=self.width)
        return FixedCurvature(
            curvature=self.curvature, max_width=self.max_width, min_width=self.min_width,
            per_joint=self.per_joint,
        )

    def new_learner(self, n_outputs: int) -> OffsetLearner:
        """An untrained learner for ``n_outputs`` robot joints over the 4 operator angles."""
        return OffsetLearner(
            self.policy_object(), learning_rate=self.learning_rate,
            regularization=self.regularization, budget=self.budget,
            n_inputs=len(OPERATOR_ANGLES), n_outputs=n_outputs,
        )

    def describe(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "policy": self.policy,
            "width": self.width,
            "curvature": self.curvature,
            "max_width": self.max_width,
            "min_width": self.min_width,
            "per_joint": self.per_joint,
            "learning_rate": self.learning_rate,
            "regularization": self.regularization,
            "budget": self.budget,
        }


# ----------------------------------------------------------------------------- the function


@dataclass(frozen=True)
class RetargetingFunction:
    """``f(x) = prior(x) + learner(x)``: operator poses ``(F, 4)`` -> robot poses ``(F, n)``."""

    prior: Prior
    learner: OffsetLearner

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.prior.joint_names

    def offset(self, X: np.ndarray) -> np.ndarray:
        """``o(X)`` ``(F, n)``; NaN rows where ``X`` is undefined."""
        return predict_defined(X, len(self.joint_names), self.learner.predict)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """``f(X)`` ``(F, n)`` radians for all frames at once; NaN rows where ``X`` is undefined."""
        n = len(self.joint_names)
        return predict_defined(X, n, lambda x: self.prior.predict(x) + self.learner.predict(x))

    def as_prior(self, name: str, source: str = "", source_sha256: str = "",
                 offset_description: dict[str, Any] | None = None) -> ModelPrior:
        """This function as the prior of further training (``--prior model.yaml``)."""
        return ModelPrior(name, self.prior, self.learner, source, source_sha256, offset_description or {})


@dataclass(frozen=True)
class SnapshotStep:
    """Snapshot ``k`` as ``history[first:stop]`` with coefficients times ``scale``, or explicit ``terms``."""

    first: int
    stop: int
    scale: float
    terms: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (centres, coefficients, widths)


@dataclass(frozen=True)
class SnapshotHistory:
    """All online snapshots compactly (what the model file stores).

    NORMA terms only append (one per example, a zero residual appends a zero term) and all old
    terms decay by the same factor, so the offset after example ``k`` is a run of consecutive
    terms of one table times one scale. ``centres`` ``(T, 4)``, ``coefficients`` ``(T, n)`` (as in
    the final offset; scale 1 there), ``widths`` ``(T,)`` or ``(T, n)``.
    """

    centres: np.ndarray
    coefficients: np.ndarray
    widths: np.ndarray
    steps: tuple[SnapshotStep, ...]

    def terms(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        step = self.steps[k]
        if step.terms is not None:
            return step.terms
        a = self.coefficients[step.first:step.stop]
        # scale 1 (no regularization) reproduces the coefficients exactly: no multiplication.
        a = a.copy() if step.scale == 1.0 else a * step.scale
        return self.centres[step.first:step.stop], a, self.widths[step.first:step.stop]


@dataclass(frozen=True)
class Snapshots:
    """Online training's offset after each example: ``learners[k]`` after the first ``k`` used examples.

    ``times_ns`` ``(K,)`` and ``numbers`` ``(K,)``: the used examples in training order;
    ``len(learners) == K + 1``. ``history``: the compact form the learners were rebuilt from
    (training canonicalises its snapshots through it, so a saved and reloaded model's snapshots
    are bit-identical to the in-memory ones; they differ from the raw ``learner.copy()`` only by
    float rounding of the decay scale, about 1e-16 relative, and not at all without regularization).
    """

    times_ns: np.ndarray
    numbers: np.ndarray
    learners: tuple[OffsetLearner, ...]
    history: SnapshotHistory | None = None

    def __len__(self) -> int:
        return len(self.learners)

    def index_at(self, times_ns: np.ndarray) -> np.ndarray:
        """``(F,)`` snapshot index for each frame time: the number of examples strictly before it."""
        return np.searchsorted(self.times_ns, np.asarray(times_ns, dtype=np.int64), side="left")

    def function(self, k: int, prior: Prior) -> RetargetingFunction:
        return RetargetingFunction(prior, self.learners[k])


def compact_snapshots(learners: Sequence[OffsetLearner]) -> SnapshotHistory:
    """Express each snapshot as ``history[first:stop] * scale`` (explicit terms where that fails).

    Snapshot ``k`` holds the terms of updates ``k - n_k .. k - 1`` (a budget evicts the oldest).
    Scales are solved newest first (the final snapshot has scale 1) against coefficients already
    in the table, and every step is verified against the learner it stands for (1e-14 relative).
    """
    arrays = [(l.centres, l.coefficients, l.widths) for l in learners]
    total = len(arrays) - 1
    final_c, final_a, final_w = arrays[-1]
    d_out = final_a.shape[1]
    centres = np.zeros((total, final_c.shape[1]))
    coefficients = np.full((total, d_out), np.nan)
    widths = np.zeros((total,) + tuple(final_w.shape[1:]))
    scales = [1.0] * len(arrays)
    for k in range(total, 0, -1):  # a loop over examples, newest first
        c, a, w = arrays[k]
        first = k - c.shape[0]
        if c.shape[0] == 0 or first < 0:
            continue
        ids = np.arange(first, k)
        known = np.isfinite(coefficients[ids, 0])
        if known.any():
            ref = coefficients[ids[known]]
            denominator = float(np.sum(ref * ref))
            scales[k] = float(np.sum(a[known] * ref) / denominator) if denominator > 0 else 1.0
        fresh = ids[~known]
        centres[fresh], widths[fresh] = c[~known], w[~known]
        coefficients[fresh] = a[~known] / scales[k] if scales[k] != 0 else a[~known]
    table = SnapshotHistory(centres, np.nan_to_num(coefficients, nan=0.0), widths, ())
    steps = []
    for k, (c, a, w) in enumerate(arrays):
        step = SnapshotStep(k - c.shape[0], k, scales[k])
        if step.first < 0 or not _step_matches(replace(table, steps=(step,)), c, a, w):
            step = SnapshotStep(0, 0, 1.0, (c, a, w))
        steps.append(step)
    return replace(table, steps=tuple(steps))


def _step_matches(table: SnapshotHistory, c: np.ndarray, a: np.ndarray, w: np.ndarray) -> bool:
    tc, ta, tw = table.terms(0)
    if tc.shape != c.shape or tw.shape != w.shape or not (np.array_equal(tc, c) and np.array_equal(tw, w)):
        return False
    return bool(np.all(np.abs(ta - a) <= 1e-14 * np.maximum(1.0, np.abs(a))))


class SnapshotLearners(Sequence[OffsetLearner]):
    """The snapshot learners of a ``SnapshotHistory``, each built when it is asked for.

    A sequence (``len``, indexing, iteration) like the tuple it replaces; holding every snapshot as
    its own learner costs O(K^2) memory for K examples (2.4 GB at 10,000), this costs the table.
    The most recently built learner is kept, so ``learners[k].n_terms`` then ``learners[k].predict``
    builds it once.
    """

    def __init__(self, history: SnapshotHistory, template: OffsetLearner) -> None:
        self.history = history
        self.template = template
        self._last: tuple[int, OffsetLearner] | None = None

    def __len__(self) -> int:
        return len(self.history.steps)

    def __getitem__(self, k: int) -> OffsetLearner:  # type: ignore[override]
        if isinstance(k, slice):
            return tuple(self[i] for i in range(*k.indices(len(self))))  # type: ignore[return-value]
        n = len(self)
        if not -n <= k < n:
            raise IndexError(f"snapshot {k} of {n}")
        k %= n
        if self._last is None or self._last[0] != k:
            t = self.template
            self._last = (k, OffsetLearner.from_terms(
                *self.history.terms(k), t.policy, learning_rate=t.learning_rate,
                regularization=t.regularization, budget=t.budget))
        return self._last[1]


def snapshots_from_history(times_ns: np.ndarray, numbers: np.ndarray, history: SnapshotHistory,
                           template: OffsetLearner) -> Snapshots:
    """The snapshots of a compact history (``template``: policy and rates), built lazily.

    Checked here, once, as ``OffsetLearner.from_terms`` would check every snapshot: the table and
    every explicit step's terms (shapes, finite, widths > 0), and that no scaled run overflows.
    Raises LearnerParameterError (a RetargetError and ValueError) naming the step.
    """
    t = template
    rebuild = lambda c, a, w: OffsetLearner.from_terms(  # noqa: E731
        c, a, w, t.policy, learning_rate=t.learning_rate, regularization=t.regularization, budget=None)
    if history.centres.shape[0]:
        rebuild(history.centres, history.coefficients, history.widths)
    peak = np.abs(history.coefficients).max(axis=1) if history.coefficients.size else np.zeros(0)
    for k, step in enumerate(history.steps):
        if step.terms is not None:
            if step.terms[0].shape[0]:
                rebuild(*step.terms)
            continue
        if step.stop > step.first and not np.isfinite(peak[step.first:step.stop].max() * step.scale):
            raise LearnerParameterError(f"snapshot {k}: coefficients times scale {step.scale!r} are not finite")
    return Snapshots(np.asarray(times_ns, dtype=np.int64), np.asarray(numbers, dtype=int),
                     SnapshotLearners(history, template), history)


def history_from_updates(centres: np.ndarray, inserted: np.ndarray, widths: np.ndarray, final: OffsetLearner,
                         budget: int | None, factor: float) -> SnapshotHistory:
    """The compact history of an online run straight from its updates, in O(total terms) memory.

    ``centres``/``inserted``/``widths``: every update's term as appended (``inserted`` = ``eta * r``),
    ``(T, ...)``; ``final``: the learner after them; ``factor = 1 - eta*lambda``. Snapshot ``k`` holds
    terms ``max(0, k - B) .. k - 1``. Without decay (``factor == 1``) a term never changes once
    appended, so the table is the inserted coefficients and every scale is 1 (bit-identical to the
    learners). With decay the table holds each term as in the final offset (``a_t f^(T-1-t)``; the
    final learner's own values for the terms it keeps) and snapshot ``k`` has scale ``f^(k-T)``;
    every step is checked against the state the learner had (replayed with the learner's own
    multiplications, O(m) per step, nothing stored) to 1e-10 relative, and stored as explicit
    terms where that fails (underflow of long-decayed terms, an overflowing scale).
    """
    total = centres.shape[0]
    keep = total if budget is None else min(total, budget)
    firsts = [0 if budget is None else max(0, k - budget) for k in range(total + 1)]
    if factor == 1.0:
        steps = tuple(SnapshotStep(firsts[k], k, 1.0) for k in range(total + 1))
        return SnapshotHistory(centres, inserted.copy(), widths, steps)
    age = (total - 1 - np.arange(total)).astype(float)
    with np.errstate(under="ignore", over="ignore"):
        table = inserted * np.power(factor, age).reshape((-1,) + (1,) * (inserted.ndim - 1))
    if keep:
        table[total - keep:] = final.coefficients
    steps, state = [], np.zeros((0,) + inserted.shape[1:])
    for k in range(total + 1):  # a loop over examples: replay the decay to check each step
        if k:
            state = state[len(state) - (k - 1 - firsts[k]):] if budget is not None else state
            state = np.concatenate([state * factor, inserted[k - 1: k]])
        with np.errstate(under="ignore", over="ignore"):
            scale = float(np.power(factor, float(k - total)))
            run = table[firsts[k]:k] * scale
        close = np.isfinite(scale) and bool(np.all(np.abs(run - state) <= 1e-10 * np.maximum(1.0, np.abs(state))))
        exact_zero = np.array_equal(run == 0.0, state == 0.0)
        if close and exact_zero:
            steps.append(SnapshotStep(firsts[k], k, scale))
        else:
            steps.append(SnapshotStep(0, 0, 1.0, (centres[firsts[k]:k].copy(), state.copy(), widths[firsts[k]:k].copy())))
    return SnapshotHistory(centres, table, widths, tuple(steps))


def stepwise_predict(prior: Prior, snapshots: Snapshots, X: np.ndarray, times_ns: np.ndarray) -> np.ndarray:
    """What the operator experienced: frame ``t`` predicted by the snapshot of the examples before ``t``.

    Vectorised: frames are grouped by snapshot index and each group is one predict call.
    """
    X2, _ = as_poses(X)
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if times_ns.shape != (X2.shape[0],):
        raise ValueError(f"times_ns must have shape ({X2.shape[0]},), got {times_ns.shape}")
    Q = prior.predict(X2)
    index = snapshots.index_at(times_ns)
    order = np.argsort(index, kind="stable")
    bounds = np.searchsorted(index[order], np.arange(len(snapshots) + 1), side="left")
    for k in np.flatnonzero(np.diff(bounds)):  # only the snapshots some frame uses
        rows = order[bounds[k]:bounds[k + 1]]
        if snapshots.learners[k].n_terms:
            Q[rows] += predict_defined(X2[rows], Q.shape[1], snapshots.learners[k].predict)
    return Q


# ----------------------------------------------------------------------------- training


@dataclass(frozen=True)
class ExampleRow:
    """One line of the training report (one example, in time order).

    ``residual_before``/``after``: ``||q_i - f(x_i)||_2`` over the joints the example names (rad),
    with ``f`` just before / after this example (batch: the prior / the final function).
    ``width`` (1/rad^2) and ``sigma = 1/sqrt(width)`` (rad) of the example's kernel (per-joint mode:
    of its largest joint correction); ``max_curvature``: the achieved curvature of ``o`` near this example once
    it is taken (online; NaN in batch rows and for dropped examples): ``learner.local_curvature``,
    at its centre and the midpoints with its close neighbours, over all terms, without a local
    search (O(m) per example, so training stays linear per example; exact for isolated terms;
    ``TrainingResult.max_curvature`` is the global, searched value for the final offset).
    ``notes``: what the learner reported (width capped or floored, terms evicted by a budget).
    """

    number: int
    t_s: float
    x: tuple[float, ...]
    dropped: bool
    residual_before: float
    residual_after: float
    width: float
    sigma: float
    max_curvature: float
    notes: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {
            "number": self.number,
            "t_s": self.t_s,
            **{name: value for name, value in zip(OPERATOR_ANGLES, self.x)},
            "dropped": self.dropped,
            "residual_before": self.residual_before,
            "residual_after": self.residual_after,
            "width": self.width,
            "sigma": self.sigma,
            "max_curvature": self.max_curvature,
            "notes": self.notes,
        }


@dataclass(frozen=True)
class TrainingResult:
    """What ``train`` returns: the final function, the report rows and (online) the snapshots."""

    function: RetargetingFunction
    examples: ExampleSet
    rows: tuple[ExampleRow, ...]
    settings: TrainingSettings
    snapshots: Snapshots | None
    max_curvature: float  # achieved maximum curvature of the final offset (rad/rad^2)
    curvature: CurvatureReport | None = None  # where it is attained, and the bound c (None: fixed width)
    batch_info: Any = None  # fit_batch's BatchInfo in batch mode (rounds, converged, ...)
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def prior(self) -> Prior:
        return self.function.prior

    def stepwise_predict(self, X: np.ndarray, times_ns: np.ndarray) -> np.ndarray:
        if self.snapshots is None:
            raise RetargetError("the model was trained in batch mode and has no snapshots; train with --mode online")
        return stepwise_predict(self.prior, self.snapshots, X, times_ns)


def train(examples: ExampleSet, prior: Prior, settings: TrainingSettings,
          curvature_search: bool = True) -> TrainingResult:
    """Train the offset on the used examples (time order) with ``settings.mode``.

    ``max_curvature`` of the result is the learner's measurement with its local search from the
    centres and between close centres (``curvature_search=True``, about a second for 20 examples)
    or without it (False: at those points only, milliseconds; exact for isolated terms, a lower
    bound where close centres' sums peak elsewhere). Per-example rows use ``learner.local_curvature``
    (near the example, O(m) per example).

    To continue from a trained model, pass it as the prior (``Model.as_prior()``): the new offset
    is learned on top of the old function. Raises RetargetError naming the example when a used
    example's arm angles are undefined.
    """
    if tuple(examples.joint_names) != tuple(prior.joint_names):
        raise ValueError("examples and prior disagree on the robot's joints")
    used = np.flatnonzero(examples.used)
    used = used[np.argsort(examples.times_ns[used], kind="stable")]
    undefined = [int(i) for i in used if not np.isfinite(examples.x[i]).all()]
    if undefined:
        i = undefined[0]
        frame = int(examples.frame_index[i])
        raise RetargetError(
            f"{examples.label(i)}: the operator's arm angles are undefined at frame {frame} "
            f"(arm joints missing or low confidence); leave it out with --drop {int(examples.numbers[i])}"
        )
    if settings.mode == "batch":
        return _train_batch(examples, prior, settings, used, curvature_search)
    return _train_online(examples, prior, settings, used, curvature_search)


def offset_targets(examples: ExampleSet, prior: Prior, current: np.ndarray | None = None) -> np.ndarray:
    """``(E, n)`` offset targets ``q_i - prior(x_i)``; unnamed joints take ``current`` (default 0)."""
    targets = examples.targets - prior.predict(examples.x)
    fill = np.zeros_like(targets) if current is None else np.broadcast_to(current, targets.shape)
    return np.where(examples.named, targets, fill)


def _residual(target: np.ndarray, value: np.ndarray) -> float:
    named = np.isfinite(target)
    return float(np.linalg.norm(target[named] - value[named]))


def _term_width(learner: OffsetLearner, term: int) -> float:
    """The width of one term; per-joint widths report the joint with the largest correction."""
    widths = np.asarray(learner.widths, dtype=float)
    if widths.ndim == 1:
        return float(widths[term])
    coefficients = np.asarray(learner.coefficients, dtype=float)
    return float(widths[term, int(np.argmax(np.abs(coefficients[term])))])


def _report_width(report: UpdateReport) -> float:
    """The new term's width (per-joint: of the joint with the largest correction)."""
    width = np.asarray(report.width, dtype=float)
    if width.ndim == 0:
        return float(width)
    return float(width[int(np.argmax(np.abs(report.coefficient)))])


def _sigma(width: float) -> float:
    return float(1.0 / np.sqrt(width)) if np.isfinite(width) and width > 0 else float("nan")


def _report_notes(report: UpdateReport) -> str:
    """Short text of what the learner's update report flags, if anything."""
    notes = []
    if report.capped:
        notes.append("width capped at max_width (small correction)")
    if report.floored:
        notes.append("min_width floor broke the curvature bound")
    if report.evicted:
        notes.append(f"budget evicted {report.evicted} oldest term(s)")
    return "; ".join(notes)


def _dropped_row(examples: ExampleSet, i: int) -> ExampleRow:
    nan = float("nan")
    return ExampleRow(int(examples.numbers[i]), float(examples.t_s[i]), tuple(map(float, examples.x[i])),
                      True, nan, nan, nan, nan, nan, "dropped")


def _train_online(examples: ExampleSet, prior: Prior, settings: TrainingSettings,
                  used: np.ndarray, search: bool) -> TrainingResult:
    learner = settings.new_learner(len(prior.joint_names))
    rows: dict[int, ExampleRow] = {}
    prior_x = prior.predict(examples.x) if len(examples) else np.zeros((0, len(prior.joint_names)))
    report_c: CurvatureReport | None = None
    inserted = []  # each update's term as appended: the snapshots' history, O(1) per example
    for i in used:  # a loop over examples (a handful), not frames: each update depends on the last
        x, target = examples.x[i], examples.targets[i]
        wanted = target - prior_x[i]  # the offset the example asks for (NaN: joint not named)
        before = learner.predict_one(x)
        report = learner.update(x, np.where(np.isfinite(wanted), wanted, before))
        after = learner.predict_one(x)
        inserted.append((x, report.coefficient, report.width))
        width = _report_width(report)
        rows[int(i)] = ExampleRow(
            number=int(examples.numbers[i]), t_s=float(examples.t_s[i]), x=tuple(map(float, x)),
            dropped=False, residual_before=_residual(wanted, before), residual_after=_residual(wanted, after),
            width=width, sigma=_sigma(width), max_curvature=local_curvature(learner),
            notes=_report_notes(report),
        )
    for i in np.flatnonzero(examples.dropped):
        rows[int(i)] = _dropped_row(examples, int(i))
    if used.size:
        report_c = curvature_report(learner, search=search)
    n_out = len(prior.joint_names)
    wshape = (0, n_out) if settings.policy_object().per_joint else (0,)
    history = history_from_updates(
        np.array([c for c, _, _ in inserted]).reshape(-1, len(OPERATOR_ANGLES)),
        np.array([a for _, a, _ in inserted]).reshape(-1, n_out),
        np.array([w for _, _, w in inserted], dtype=float).reshape((-1,) + wshape[1:]),
        learner, settings.budget, 1.0 - settings.learning_rate * settings.regularization)
    snapshots = snapshots_from_history(examples.times_ns[used], examples.numbers[used], history, learner)
    return TrainingResult(
        function=RetargetingFunction(prior, snapshots.learners[-1]), examples=examples,
        rows=_in_time_order(rows, examples), settings=settings, snapshots=snapshots,
        max_curvature=report_c.value if report_c is not None else 0.0, curvature=report_c,
    )


def _in_time_order(rows: dict[int, ExampleRow], examples: ExampleSet) -> tuple[ExampleRow, ...]:
    return tuple(rows[k] for k in sorted(rows, key=lambda k: (int(examples.times_ns[k]), k)))


def _train_batch(examples: ExampleSet, prior: Prior, settings: TrainingSettings, used: np.ndarray,
                 search: bool) -> TrainingResult:
    if len(used) == 0:  # nothing to fit: the prior alone (fit_batch needs at least one example)
        learner = settings.new_learner(len(prior.joint_names))
        info = None
    else:
        learner = OffsetLearner.fit_batch(
            examples.x[used], offset_targets(examples, prior)[used], settings.policy_object(),
            regularization=settings.regularization, learning_rate=settings.learning_rate,
            budget=settings.budget,
        )
        info = learner.fit_info
    wanted = (examples.targets - prior.predict(examples.x))[used]
    after = learner.predict(examples.x[used]) if len(used) else wanted
    first = len(used) - learner.n_terms  # a budget keeps the last examples only
    rows: dict[int, ExampleRow] = {}
    for j, i in enumerate(used):
        width = _term_width(learner, j - first) if j >= first else float("nan")
        rows[int(i)] = ExampleRow(
            number=int(examples.numbers[i]), t_s=float(examples.t_s[i]), x=tuple(map(float, examples.x[i])),
            dropped=False, residual_before=_residual(wanted[j], np.zeros_like(wanted[j])),
            residual_after=_residual(wanted[j], after[j]), width=width, sigma=_sigma(width),
            max_curvature=float("nan"), notes="" if j >= first else "outside the budget",
        )
    for i in np.flatnonzero(examples.dropped):
        rows[int(i)] = _dropped_row(examples, int(i))
    report_c = curvature_report(learner, search=search)
    return TrainingResult(
        function=RetargetingFunction(prior, learner), examples=examples, rows=_in_time_order(rows, examples),
        settings=settings, snapshots=None, max_curvature=report_c.value, curvature=report_c, batch_info=info,
    )


# ----------------------------------------------------------------------------- choosing the prior

#: Session metadata key naming the prior the operator was working under when the log was recorded.
OPERATOR_PRIOR_KEY = "operator_prior"


def default_prior_name(session: Session, config: RobotConfig) -> str:
    """The prior a session's examples correct: the one its metadata names, else the config's default.

    The examples are corrections of what the operator saw, so training starts from that prior
    (``make-sample`` records ``operator_prior``; a real log may not, then ``config.default_prior``).
    """
    named = session.metadata.get(OPERATOR_PRIOR_KEY)
    return named if named in config.priors else config.default_prior


# ----------------------------------------------------------------------------- error against intent


def intended_targets(session: Session, config: RobotConfig) -> np.ndarray | None:
    """The session's intended robot pose ``(F, n)`` in ``config.arm_joints`` order, or None.

    Joints the intended stream does not carry are NaN; names the robot lacks are ignored (the
    intended topic is a simulator's aid, not user input).
    """
    if session.intended is None:
        return None
    out = np.full((session.frame_count, len(config.arm_joints)), np.nan)
    for column, name in enumerate(session.intended_joint_names):
        try:
            out[:, config.joint_index(name)] = session.intended[:, column]
        except RetargetError:
            continue
    return out


def pose_error(Q: np.ndarray, Q_ref: np.ndarray) -> float:
    """Mean over frames of the joint-space error ``||q - q_ref||_2`` (rad).

    Only frames where both are defined count, and only joints ``Q_ref`` defines; NaN when no
    frame qualifies.
    """
    Q = np.asarray(Q, dtype=float)
    Q_ref = np.asarray(Q_ref, dtype=float)
    joints = np.isfinite(Q_ref).any(axis=0)
    rows = np.isfinite(Q[:, joints]).all(axis=1) & np.isfinite(Q_ref[:, joints]).all(axis=1)
    if not joints.any() or not rows.any():  # no joint to compare is no measurement, not a zero error
        return float("nan")
    diff = Q[rows][:, joints] - Q_ref[rows][:, joints]
    return float(np.linalg.norm(diff, axis=1).mean())
