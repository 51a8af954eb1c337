"""The example audit, the paper's "mirror": check each example as it would be taken (pure numpy).

The examples are replayed through the online learner in time order; before example ``i`` is added,
the function is the one trained on examples ``0..i-1``, exactly what the operator was using when
giving it. Each check below looks at that moment and, when it fires, yields an ``AuditFlag`` with a
one-line reason and the numbers behind it.

Flags (``FLAG_KINDS``), thresholds in ``AuditThresholds`` (radians in operator and joint space):

- ``side-effect``: the study's user who fixed one joint and added a large unintended offset to another.
  With the session's intended mapping: at the example's pose, some joint's error against the intended
  pose grows by more than ``side_effect`` rad when the example is taken while another joint's shrinks
  (an example that fixes nothing is a ``worse``, not a side-effect). Without it: the correction
  ``r = q_i - f(x_i)`` is concentrated in a few joints (the smallest set carrying ``focus_share`` of
  ``|r|^2``) and also moves another joint by more than ``side_effect`` rad. Either way only joints
  the example does not name are judged (a named joint is one the user asked to move), except in
  an example naming every joint, a whole recorded pose, where all are (``judged_joints``).
- ``conflict``: an earlier example lies within ``conflict_distance`` in operator space but asks for an
  offset differing by at least ``conflict_offset`` in some joint; the pair implies a curvature of at
  least ``2*delta/d^2`` (a parabola from one to the other), reported beside the bound ``c``.
- ``limits``: a named target lies outside the robot's joint limits (the robot would be clamped).
- ``bound``: after the example, the achieved curvature near it (``learner.local_curvature``: at its
  centre and the midpoints with its close neighbours, O(m)) exceeds ``bound_factor * c``
  (fixed-curvature policy; default 2.5c, more than any pair of terms reaches, 2c: three or more
  terms crowd the spot): the function cannot reach this target within its curvature bound.
- ``unreachable``: after the update the function still misses the target by more than
  ``reach_tolerance`` (learning rate < 1, regularisation, a width cap or budget).
- ``wide``: taking the example changes ``f`` (some joint) by more than ``wide_share`` of its own correction
  (and at least ``wide_change`` rad) at more than ``wide_fraction`` of the visited frames: its kernel
  is so wide it changes most of the workspace.
- ``worse``: with the session's intended mapping, either at the example's own pose the error against
  the intended pose grows by more than ``worse_min`` rad (the example itself is wrong), or over the
  visited frames where the example changes ``f`` (the ``wide_change`` region) the mean joint-error
  norm grows by more than ``worse_margin`` (relative) and ``worse_region_min`` rad (measured where
  the example acts, so a local mistake is not diluted by the untouched workspace; the small overshoot
  of sums of Gaussians between agreeing examples stays below these margins).

Entry points: ``audit_training(examples, prior, settings, limits, frames_x, intended)`` audits a
``retargeter.ExampleSet`` as ``train`` would take it (``retarget audit`` and ``retarget train`` print its
report); ``audit_examples(AuditInput)`` works on bare arrays; ``flagged_example_indices(flags)`` gives
the example numbers to colour in a replay.

Example numbers are the session's 0-based example numbers, as ``retarget train`` prints them and
``--drop`` takes them. Unnamed joints (NaN targets) are not checked and have residual 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .learner import FixedCurvature, FixedWidth, OffsetLearner, local_curvature

FLAG_KINDS = ("side-effect", "conflict", "limits", "bound", "unreachable", "wide", "worse")

#: At most this many visited frames are used for the workspace checks (evenly subsampled).
WORKSPACE_FRAMES = 2000


@dataclass(frozen=True)
class AuditThresholds:
    """When each flag fires; see the module docstring (radians unless stated)."""

    side_effect: float = 0.15
    focus_share: float = 0.75
    conflict_distance: float = 0.25
    conflict_offset: float = 0.2
    bound_factor: float = 2.5
    reach_tolerance: float = 0.02
    wide_change: float = 0.05
    wide_share: float = 0.5
    wide_fraction: float = 0.75
    worse_min: float = 0.05
    worse_margin: float = 0.25
    worse_region_min: float = 0.05


@dataclass(frozen=True)
class AuditFlag:
    """One finding: which example, which check, a one-line reason and its numbers."""

    example: int
    kind: str
    reason: str
    numbers: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"example": self.example, "kind": self.kind, "reason": self.reason, "numbers": self.numbers}


@dataclass(frozen=True)
class AuditInput:
    """The examples and context of an audit, as arrays.

    ``x`` ``(E, 4)`` operator poses; ``targets`` ``(E, n)`` robot targets (NaN: not named), in time
    order; ``numbers`` ``(E,)`` their example numbers; ``prior_x`` ``(E, n)`` the prior at ``x``;
    ``limits`` ``(n, 2)``; ``workspace_x`` ``(W, 4)`` visited poses with ``workspace_prior`` ``(W, n)``
    and, if known, ``workspace_intended`` ``(W, n)``.
    """

    joint_names: tuple[str, ...]
    numbers: np.ndarray
    x: np.ndarray
    targets: np.ndarray
    prior_x: np.ndarray
    limits: np.ndarray
    policy: FixedWidth | FixedCurvature
    learning_rate: float = 1.0
    regularization: float = 0.0
    budget: int | None = None
    workspace_x: np.ndarray | None = None
    workspace_prior: np.ndarray | None = None
    workspace_intended: np.ndarray | None = None
    intended_x: np.ndarray | None = None  # (E, n) the intended pose at each example's frame
    curvature_after: np.ndarray | None = None  # (E,) local_curvature after each example, if measured (NaN: not)


def audit_examples(audit: AuditInput, thresholds: AuditThresholds = AuditThresholds()) -> list[AuditFlag]:
    """Replay the examples through the online learner and flag each as it would be taken."""
    learner = OffsetLearner(audit.policy, learning_rate=audit.learning_rate,
                            regularization=audit.regularization, budget=audit.budget)
    offsets = audit.targets - audit.prior_x  # (E, n) offset targets, NaN where not named
    flags: list[AuditFlag] = []
    workspace = _workspace_offset(audit, learner)
    for i in range(audit.x.shape[0]):  # a loop over examples: each check needs the function before it
        number = int(audit.numbers[i])
        named = np.isfinite(offsets[i])
        before = learner.predict_one(audit.x[i])
        residual = np.where(named, offsets[i] - before, 0.0)
        if audit.intended_x is None:
            flags += check_side_effect(number, residual, audit.joint_names, thresholds, named)
        flags += check_conflict(i, audit, offsets, thresholds, _bound(audit.policy))
        flags += check_limits(number, audit.targets[i], audit.limits, audit.joint_names)
        workspace_before = workspace
        evicting = _evicted_terms(learner)
        report = learner.update(audit.x[i], np.where(named, offsets[i], before))
        workspace = _updated_workspace(audit, workspace_before, learner, report.width, evicting)
        flags += _after_checks(number, i, audit, learner, before, workspace_before, workspace, thresholds)
    return flags


def _evicted_terms(learner: OffsetLearner) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The terms the next update's budget drops (oldest first), before its decay; None if none."""
    if learner.budget is None or learner.n_terms < learner.budget:
        return None
    n = learner.n_terms - learner.budget + 1
    return learner.centres[:n], learner.coefficients[:n], learner.widths[:n]


def _term_values(X: np.ndarray, centres: np.ndarray, coefficients: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """``(W, n)`` the sum of the given terms at ``X (W, d)``; widths ``(t,)`` or ``(t, n)``."""
    sq = np.einsum("wtd,wtd->wt", X[:, None, :] - centres[None], X[:, None, :] - centres[None])
    if widths.ndim == 1:
        return np.exp(-0.5 * sq * widths[None, :]) @ coefficients
    return np.einsum("wtn,tn->wn", np.exp(-0.5 * sq[:, :, None] * widths[None]), coefficients)


def _updated_workspace(audit: AuditInput, before: np.ndarray | None, learner: OffsetLearner,
                       width: float | np.ndarray, evicted: tuple[np.ndarray, np.ndarray, np.ndarray] | None
                       ) -> np.ndarray | None:
    """The offset over the workspace after an update, from the one before it in O(W) (not O(W m)):
    NORMA decays every old term by one factor, drops the evicted ones and appends one term."""
    if before is None:
        return None
    X = audit.workspace_x
    factor = 1.0 - learner.learning_rate * learner.regularization
    kept = before if evicted is None else before - _term_values(X, *evicted)
    newest = learner.centres[-1:], learner.coefficients[-1:], np.asarray(width, dtype=float)[None]
    return kept * factor + _term_values(X, *newest)


def _after_checks(number: int, i: int, audit: AuditInput, learner: OffsetLearner, before: np.ndarray,
                  workspace_before: np.ndarray | None, workspace_after: np.ndarray | None,
                  thresholds: AuditThresholds) -> list[AuditFlag]:
    """The checks that look at the function once example ``i`` is taken (``before``: o(x_i) before)."""
    target = audit.targets[i] - audit.prior_x[i]
    after = learner.predict(audit.x[i][None, :])[0]
    flags = check_unreachable(number, np.where(np.isfinite(target), target - after, 0.0), thresholds)
    if audit.intended_x is not None:
        intended = audit.intended_x[i] - audit.prior_x[i]
        flags += check_side_effect_intended(number, before, after, intended, audit.joint_names, thresholds,
                                            np.isfinite(target))
        flags += check_worse_at_example(number, before, after, intended, thresholds)
    known = None if audit.curvature_after is None else float(audit.curvature_after[i])
    flags += check_bound(number, audit.x[i], learner, audit.policy, thresholds, known)
    if workspace_before is not None and workspace_after is not None:
        size = float(np.max(np.abs(np.asarray(learner.coefficients)[-1]))) if learner.n_terms else 0.0
        flags += check_wide(number, workspace_before, workspace_after, size, thresholds)
        flags += check_worse_region(number, audit, workspace_before, workspace_after, thresholds)
    return flags


def _bound(policy: FixedWidth | FixedCurvature) -> float | None:
    return float(policy.curvature) if isinstance(policy, FixedCurvature) else None


# ----------------------------------------------------------------------------- the checks


def judged_joints(named: np.ndarray | None, n: int) -> np.ndarray:
    """``(n,)`` bool: the joints a side-effect check may name for an example naming ``named``.

    A joint the example names is one the user asked to move, so it is never a side effect; an
    example naming every joint is a whole recorded pose (the paper's case: the user attended to a
    few joints and the pose carried the others along), so there every joint is judged.
    """
    if named is None or np.all(named):
        return np.ones(n, dtype=bool)
    return ~np.asarray(named, dtype=bool)


def check_side_effect(number: int, residual: np.ndarray, joint_names: Sequence[str],
                      thresholds: AuditThresholds, named: np.ndarray | None = None) -> list[AuditFlag]:
    """Focus side-effect: a correction concentrated in some joints that also moves another one,
    one the example does not name (``judged_joints``)."""
    judged = judged_joints(named, len(residual))
    magnitude = np.abs(residual)
    total = float(np.sum(magnitude ** 2))
    if total == 0.0:
        return []
    order = np.argsort(-magnitude, kind="stable")
    share = np.cumsum(magnitude[order] ** 2) / total
    n_focus = int(np.searchsorted(share, thresholds.focus_share - 1e-12) + 1)
    if n_focus > len(residual) // 2:
        return []  # spread over most joints: a broad correction, not one focused on a few
    focus, others = order[:n_focus], order[n_focus:]
    side = [int(j) for j in others if magnitude[j] > thresholds.side_effect and judged[j]]
    if not side:
        return []
    names = lambda idx: ", ".join(f"{joint_names[j]} by {residual[j]:+.2f}" for j in idx)  # noqa: E731
    return [AuditFlag(
        number, "side-effect",
        f"example {number}: corrects {names(focus)} rad but also moves {names(side)} rad "
        f"(> {thresholds.side_effect:g}): is that intended?",
        {"focus": {joint_names[j]: float(residual[j]) for j in focus},
         "side": {joint_names[j]: float(residual[j]) for j in side},
         "focus_share": float(share[n_focus - 1])},
    )]


def check_side_effect_intended(number: int, before: np.ndarray, after: np.ndarray, intended: np.ndarray,
                               joint_names: Sequence[str], thresholds: AuditThresholds,
                               named: np.ndarray | None = None) -> list[AuditFlag]:
    """Focus side-effect against the intended pose at the example: some joint moved away from it.

    ``before``/``after``/``intended``: offsets ``(n,)`` at the example's pose. A joint whose error
    against the intended pose grows by more than ``side_effect`` rad is flagged, naming the joints
    the example did improve (the study's user fixed one joint and disturbed another).
    """
    ok = np.isfinite(intended)
    error_before = np.where(ok, np.abs(before - intended), 0.0)
    error_after = np.where(ok, np.abs(after - intended), 0.0)
    worse = np.flatnonzero((error_after - error_before > thresholds.side_effect) & judged_joints(named, len(before)))
    better = np.flatnonzero(error_before - error_after > thresholds.side_effect / 3)
    if worse.size == 0 or better.size == 0:  # nothing fixed: a plain wrong example ("worse"), no side-effect
        return []
    fixed = ", ".join(f"{joint_names[j]} ({error_before[j]:.2f} -> {error_after[j]:.2f})" for j in better)
    moved = ", ".join(f"{joint_names[j]} ({error_before[j]:.2f} -> {error_after[j]:.2f})" for j in worse)
    return [AuditFlag(
        number, "side-effect",
        f"example {number}: against the intended pose it fixes {fixed} rad but moves {moved} rad away",
        {"side": {joint_names[j]: float(error_after[j] - error_before[j]) for j in worse},
         "focus": {joint_names[j]: float(error_before[j] - error_after[j]) for j in better},
         "basis": "intended"},
    )]


def check_conflict(i: int, audit: AuditInput, offsets: np.ndarray, thresholds: AuditThresholds,
                   bound: float | None) -> list[AuditFlag]:
    """An earlier example close in operator space that asks for a very different robot pose."""
    if i == 0:
        return []
    distance = np.linalg.norm(audit.x[:i] - audit.x[i], axis=1)
    both = np.isfinite(offsets[:i]) & np.isfinite(offsets[i])
    delta = np.where(both, np.abs(offsets[:i] - offsets[i]), 0.0)  # (i, n)
    biggest = delta.max(axis=1)
    hits = np.flatnonzero((distance <= thresholds.conflict_distance) & (biggest >= thresholds.conflict_offset))
    flags = []
    number = int(audit.numbers[i])
    for j in hits:
        joint = int(np.argmax(delta[j]))
        d = max(float(distance[j]), 1e-9)
        implied = 2.0 * float(biggest[j]) / d ** 2
        versus = f", {implied / bound:.1f}x the bound c={bound:g}" if bound else ""
        flags.append(AuditFlag(
            number, "conflict",
            f"example {number}: {d:.3f} rad from example {int(audit.numbers[j])} but asks "
            f"{audit.joint_names[joint]} to differ by {biggest[j]:.2f} rad: implied curvature "
            f"{implied:.3g} rad/rad^2{versus}",
            {"other": int(audit.numbers[j]), "distance": d, "joint": audit.joint_names[joint],
             "delta": float(biggest[j]), "implied_curvature": implied, "bound": bound},
        ))
    return flags


def check_limits(number: int, target: np.ndarray, limits: np.ndarray, joint_names: Sequence[str]) -> list[AuditFlag]:
    """Named targets outside the joint limits (the robot would be clamped there)."""
    named = np.isfinite(target)
    outside = named & ((target < limits[:, 0]) | (target > limits[:, 1]))
    flags = []
    for j in np.flatnonzero(outside):
        lo, hi = float(limits[j, 0]), float(limits[j, 1])
        flags.append(AuditFlag(
            number, "limits",
            f"example {number}: target {joint_names[j]} = {target[j]:.3f} rad is outside its limits "
            f"[{lo:.3f}, {hi:.3f}]",
            {"joint": joint_names[j], "target": float(target[j]), "lower": lo, "upper": hi},
        ))
    return flags


def check_bound(number: int, x: np.ndarray, learner: OffsetLearner, policy: FixedWidth | FixedCurvature,
                thresholds: AuditThresholds, achieved: float | None = None) -> list[AuditFlag]:
    """Fixed curvature only: the achieved curvature near the example after taking it
    (``achieved``: that value when already measured, as training's rows do; else measured here)."""
    bound = _bound(policy)
    if bound is None or learner.n_terms == 0:
        return []
    if achieved is None or not np.isfinite(achieved):
        achieved = local_curvature(learner)  # the newest term is this example's: O(m), no search
    if achieved <= thresholds.bound_factor * bound:
        return []
    return [AuditFlag(
        number, "bound",
        f"example {number}: reaching its target needs curvature {achieved:.3g} rad/rad^2 near it, "
        f"{achieved / bound:.2f}x the bound c={bound:g} (> {thresholds.bound_factor:g}x)",
        {"achieved_curvature": achieved, "bound": bound, "ratio": achieved / bound},
    )]


def check_unreachable(number: int, miss: np.ndarray, thresholds: AuditThresholds) -> list[AuditFlag]:
    """After the update the function still misses the target (eta < 1, decay, caps, budget)."""
    size = float(np.linalg.norm(miss))
    if size <= thresholds.reach_tolerance:
        return []
    return [AuditFlag(number, "unreachable",
                      f"example {number}: after the update f still misses the target by {size:.3f} rad "
                      f"(> {thresholds.reach_tolerance:g})", {"miss": size})]


def changed_region(before: np.ndarray, after: np.ndarray, threshold: float) -> np.ndarray:
    """``(W,)`` bool: workspace poses where taking the example moved some joint by more than ``threshold``."""
    return np.max(np.abs(after - before), axis=1) > threshold


def check_wide(number: int, before: np.ndarray, after: np.ndarray, correction: float,
               thresholds: AuditThresholds) -> list[AuditFlag]:
    """The example changes f, by at least half its own correction, over most of the visited workspace.

    ``correction``: the largest joint coefficient of the example's term (rad). Relative to it, so a
    large correction spreading as the fixed-curvature rule intends (sigma = sqrt(|a|/c)) is judged
    by its kernel's width against the workspace, not by the size of the fix.
    """
    level = max(thresholds.wide_change, thresholds.wide_share * correction)
    fraction = float(np.mean(changed_region(before, after, level)))
    if fraction <= thresholds.wide_fraction:
        return []
    return [AuditFlag(
        number, "wide",
        f"example {number}: it changes f by more than {level:.3f} rad ({100 * thresholds.wide_share:.0f}% of "
        f"its correction) at {100 * fraction:.0f}% of the visited frames (> {100 * thresholds.wide_fraction:.0f}%)",
        {"fraction": fraction, "change_threshold": level, "correction": correction},
    )]


def check_worse_at_example(number: int, before: np.ndarray, after: np.ndarray, intended: np.ndarray,
                           thresholds: AuditThresholds) -> list[AuditFlag]:
    """The example's own target is farther from the intended pose than f was there."""
    ok = np.isfinite(intended)
    error_before = float(np.linalg.norm(np.where(ok, before - intended, 0.0)))
    error_after = float(np.linalg.norm(np.where(ok, after - intended, 0.0)))
    if error_after - error_before <= thresholds.worse_min:
        return []
    return [AuditFlag(
        number, "worse",
        f"example {number}: at its own pose it moves f away from the intended pose, error "
        f"{error_before:.3f} -> {error_after:.3f} rad",
        {"error_before": error_before, "error_after": error_after, "where": "example"},
    )]


def check_worse_region(number: int, audit: AuditInput, before: np.ndarray, after: np.ndarray,
                       thresholds: AuditThresholds) -> list[AuditFlag]:
    """Against the intended mapping, the example made f noticeably worse where it changed f."""
    if audit.workspace_intended is None or audit.workspace_prior is None:
        return []
    region = changed_region(before, after, thresholds.wide_change)
    region &= np.isfinite(audit.workspace_intended).all(axis=1)
    if not region.any():
        return []
    reference = audit.workspace_intended[region] - audit.workspace_prior[region]  # the intended offset
    error_before = float(np.linalg.norm(before[region] - reference, axis=1).mean())
    error_after = float(np.linalg.norm(after[region] - reference, axis=1).mean())
    grew = error_after - error_before
    if error_after <= error_before * (1.0 + thresholds.worse_margin) or grew <= thresholds.worse_region_min:
        return []
    return [AuditFlag(
        number, "worse",
        f"example {number}: where it changes f ({int(region.sum())} visited frames), the error against the "
        f"intended mapping grows from {error_before:.3f} to {error_after:.3f} rad",
        {"error_before": error_before, "error_after": error_after, "frames": int(region.sum()), "where": "region"},
    )]


def _workspace_offset(audit: AuditInput, learner: OffsetLearner) -> np.ndarray | None:
    """``(W, n)`` the offset over the workspace sample (None without a workspace)."""
    if audit.workspace_x is None or audit.workspace_x.shape[0] == 0:
        return None
    return learner.predict(audit.workspace_x)


# ----------------------------------------------------------------------------- for other commands


def flagged_example_indices(flags: Sequence[AuditFlag], kinds: Sequence[str] | None = None) -> tuple[int, ...]:
    """Sorted unique example numbers with at least one flag (optionally only of ``kinds``)."""
    return tuple(sorted({f.example for f in flags if kinds is None or f.kind in kinds}))


def workspace_sample(frames_x: np.ndarray, limit: int = WORKSPACE_FRAMES) -> np.ndarray:
    """Indices of up to ``limit`` evenly spaced frames with defined arm angles."""
    ok = np.flatnonzero(np.isfinite(frames_x).all(axis=1))
    if ok.size <= limit:
        return ok
    return ok[np.linspace(0, ok.size - 1, limit).round().astype(int)]


# ----------------------------------------------------------------------------- from a session's examples


@dataclass(frozen=True)
class AuditReport:
    """The flags of one audit and what was audited (example numbers in time order)."""

    flags: tuple[AuditFlag, ...]
    numbers: tuple[int, ...]
    thresholds: AuditThresholds
    policy: str

    @property
    def flagged(self) -> tuple[int, ...]:
        return flagged_example_indices(self.flags)

    def as_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "examples": list(self.numbers),
            "flagged": list(self.flagged),
            "thresholds": dict(self.thresholds.__dict__),
            "flags": [f.as_dict() for f in self.flags],
        }


def audit_training(examples: Any, prior: Any, settings: Any, limits: np.ndarray,
                   frames_x: np.ndarray | None = None, intended: np.ndarray | None = None,
                   thresholds: AuditThresholds = AuditThresholds(), trained: Any = None) -> AuditReport:
    """Audit the used examples of a ``retargeter.ExampleSet`` as ``settings`` would train them.

    ``prior``: a ``priors.Prior``; ``settings``: ``retargeter.TrainingSettings`` (its policy, learning
    rate, regularisation and budget; the audit always replays online, in time order);
    ``frames_x`` ``(F, 4)`` the session's arm angles and ``intended`` ``(F, n)`` its intended poses
    (either may be None: the workspace checks are then skipped). Examples with undefined arm
    angles are skipped (train refuses them by name). ``trained``: the ``retargeter.TrainingResult``
    of the same examples and settings (online), whose rows already hold the curvature after each
    example (the same learner replayed: the audit then does not measure it again).
    """
    used = np.flatnonzero(examples.used & np.isfinite(examples.x).all(axis=1))
    used = used[np.argsort(examples.times_ns[used], kind="stable")]
    x = examples.x[used]
    workspace_x = workspace_prior = workspace_intended = None
    if frames_x is not None:
        rows = workspace_sample(frames_x)
        workspace_x = frames_x[rows]
        workspace_prior = prior.predict(workspace_x)
        if intended is not None:
            workspace_intended = intended[rows]
    audit = AuditInput(
        joint_names=tuple(examples.joint_names), numbers=examples.numbers[used], x=x,
        targets=examples.targets[used],
        prior_x=prior.predict(x) if len(used) else np.zeros((0, len(examples.joint_names))),
        limits=np.asarray(limits, dtype=float), policy=settings.policy_object(),
        learning_rate=settings.learning_rate, regularization=settings.regularization, budget=settings.budget,
        workspace_x=workspace_x, workspace_prior=workspace_prior, workspace_intended=workspace_intended,
        intended_x=_intended_at(examples.frame_index[used], intended),
        curvature_after=_row_curvatures(trained, examples.numbers[used]),
    )
    flags = audit_examples(audit, thresholds) if len(used) else []
    return AuditReport(tuple(flags), tuple(int(n) for n in audit.numbers), thresholds, settings.policy)


def _row_curvatures(trained: Any, numbers: np.ndarray) -> np.ndarray | None:
    """The training rows' curvature after each of ``numbers`` (online training only), else None."""
    if trained is None or getattr(trained, "snapshots", None) is None:
        return None
    by_number = {row.number: row.max_curvature for row in trained.rows if not row.dropped}
    return np.array([by_number.get(int(n), np.nan) for n in numbers], dtype=float)


def _intended_at(frames: np.ndarray, intended: np.ndarray | None) -> np.ndarray | None:
    """The intended pose at the examples' frames, or None (no intended stream, or examples off-frame)."""
    if intended is None or frames.size == 0 or (frames < 0).any():
        return None
    return intended[frames]


def report_rows(report: AuditReport) -> list[list[Any]]:
    """Table rows: one per flag (example, check, reason), or one 'ok' row when nothing fired."""
    if not report.flags:
        return [["-", "ok", f"no flags on {len(report.numbers)} examples"]]
    return [[f.example, f.kind, f.reason] for f in report.flags]
