"""The paper's user study with simulated operators (pure numpy, no I/O).

A model of people, not the paper's data. Each operator has seed-derived traits; it first trains the
retargetting function by exploring and giving examples, then reaches for targets on a table with
the robot's own kinematics under four conditions: NP, NP trained, UP, UP trained.

Invariants (shapes, units, frames):

- Operator poses ``x``: ``(..., 4)`` radians in ``config.OPERATOR_ANGLES`` order. "Believed" poses
  are what the operator thinks it holds; "held" poses (what the tracker sees, what the retargetting
  function receives) are believed + proprioceptive error.
- Robot configurations ``q``: ``(..., n)`` radians in ``config.arm_joints`` order, clamped into the
  URDF limits before the robot shows them.
- Task geometry: metres in the operator's body frame (x forward, y left, z up, shoulder at the
  origin), i.e. ``Robot.body_from_base`` applied to the robot's link poses. The table is the box
  ``table_front <= x <= table_front + table_depth``, ``|y| <= table_half_width``, ``z <= table_height``;
  a link touches it when a point of the arm (link origins and the midpoints of the links between
  them) comes within ``link_margin`` of it.
- Time: ``rate_hz`` steps per second; reaches stop at ``time_limit_s``.
- Randomness (common random numbers): every stream comes from
  ``SeedSequence(seed, spawn_key=(stream, user, ...))`` and no key holds the kernel policy or its
  parameters, so the same seed gives the same study, a user's traits, training path, example noise
  and reach noise do not depend on how many users, attempts, seeds or kernels are simulated
  alongside, and every policy meets the same operators: only the function differs. Conditions
  without a trained kernel (NP, UP) are the same trials, bit for bit, under every policy.

The operator model (its assumptions are listed again in the README; every number is in
``configs/study/default.yaml``):

- Intention: the natural mapping. The operator wants the robot to take ``NP(x_believed)``.
- Proprioception: held = believed + a constant per-operator bias + slow drift. While giving an
  example it focuses on the joint that looks most wrong: that angle is held accurately
  (``focus_sd``), the others wander by ``unfocus_sd`` (the focus side-effect). A share
  ``poor_fraction`` of operators have poor proprioception (larger bias and wander): their examples
  can make even a good prior worse.
- Tracker: the robot receives held + white noise (``tracker_sd``), ``latency_s`` late when reaching.
- Training: it follows a smooth path around a comfortable pose (``explore_hand``, amplitude
  ``breadth``): it is not told the task. Where the robot is further than ``leniency`` (max joint
  error) from what it intends, it pauses and gives the example (held pose, intended pose + noise),
  then moves on. The number of examples is not drawn: it stops when it has moved ``satisfied_s``
  without complaint ("satisfied"), when more than ``give_up_after`` complaints came each within
  ``frustration_s`` of the last ("frustrated"), or when its time budget ``patience_s`` is spent
  ("out of time").
- Reaching: the bottle stands on the table; a grasp needs the gripper at the grasp point, its
  approach axis within ``grasp_angle_tolerance_deg`` of horizontal, and a hand slower than
  ``max_grasp_speed``; an arm inside the bottle (or a fast grasp) knocks it over. The operator
  plans with the natural mapping as its internal model (a goal pose by inverse kinematics of the
  model for position and approach), moves towards the goal with a first-order lag ``reach_tau``
  and motor noise, and corrects the goal by what it sees: the robot hand's observed position and
  approach plus the model's prediction of the remaining motion, against the grasp (gain
  ``correction_gain``). Within ``caution`` of the table it slows down in proportion to the
  clearance and also asks for the missing clearance upwards; the caution fades within
  ``approach_distance`` of the target, where grasping brings the hand close to the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .config import KernelDefaults, PriorSpec, RobotConfig
from .learner import OffsetLearner, make_policy
from .study_stats import (
    AnovaTable, ExactNonInferiority, MeanInterval, NonInferiority, cluster_bootstrap_mean, exact_non_inferiority,
    mean_interval, non_inferiority, rm_anova_two_way, wilson_interval,
)

CONDITIONS: tuple[str, ...] = ("NP", "NP trained", "UP", "UP trained")
PRIORS: tuple[str, ...] = ("natural", "unnatural")  # config prior names for NP and UP
KERNELS: tuple[str, ...] = ("fixed-width", "fixed-curvature")

# The paper's numbers (Dragan & Srinivasa, RO-MAN 2012; CONVENTIONS section 1, issues 6 and 9).
PAPER = {
    "users": 6,
    "attempts": 3,
    "up_examples": "4 to 20, mean 11",
    "up_examples_mean": 11.0,
    "training_effect_points": 40.0,
    "prior_effect_points": 31.0,
    "up_trained_non_inferior_to_np_margin": 0.10,
    # Reported statistics checked in ``study_stats.paper_checks``.
    "non_inferiority_p": 0.019,
    "non_inferiority_df": 6,
    "non_inferiority_bound_points": -8.31,
    "up_trained_minus_np_points": 9.5,  # implied by the paper's marginal effects (issue 9)
    "anova_df": (1, 20),
}

# Stream ids of the seed tree (never renumber: results of a seed depend on them). No stream is
# keyed by the kernel policy or its parameters (common random numbers, see the module docstring).
_TRAITS, _TRAINING, _TARGETS, _REACH, _EXAMPLE_NOISE = 0, 1, 2, 3, 4

Range = tuple[float, float]


@dataclass(frozen=True)
class StudyParameters:
    """Every constant of the simulated study, by name (metres, radians, seconds, unless named *_deg).

    The defaults are documented, key by key, in ``configs/study/default.yaml`` (loaded and validated by
    ``study_config.load_study_parameters``); a test keeps the two equal. Ranges ``(low, high)`` are
    operator traits drawn uniformly per operator.
    """

    rate_hz: float = 30.0
    time_limit_s: float = 200.0
    # The task, in the body frame (see the module docstring).
    table_height: float = -0.55
    table_front: float = 0.25
    table_half_width: float = 0.8
    table_depth: float = 1.0
    link_margin: float = 0.03
    target_x: Range = (0.45, 0.65)
    target_y: Range = (-0.30, 0.10)
    target_clearance: float = 0.12  # grasp point height above the table (the bottle's middle)
    tolerance: float = 0.04  # grasp when the end effector is this close to the grasp point...
    grasp_angle_tolerance_deg: float = 25.0  # ...and its approach axis within this of horizontal
    elevation_scale: float = 0.3  # m per rad: how the operator weighs approach angle against position
    bottle_radius: float = 0.035  # the object: a bottle standing on the table at the target
    bottle_height: float = 0.24
    max_grasp_speed: float = 0.6  # m/s: a faster hand at the grasp knocks the bottle over
    pregrasp_offset: float = 0.12  # m: the operator first brings the hand this far in front of (-x) the grasp point
    approach_distance: float = 0.15  # the operator's caution near the table fades within this of the target
    start_hand: tuple[float, float, float] = (0.25, -0.15, -0.25)  # where every reach starts
    # The arm-angle branch of the task: upper arm down and forward (q1 near pi, q2 > 0), forearm bent
    # up (twist near its limit). The other branch (q2 < 0, as in CONVENTIONS' "36 degrees out to the
    # side" example) puts most of the task area at J1's limit (5.74 rad); the README shows both.
    posture_seed: tuple[float, float, float, float] = (2.85, 1.3, 2.4, 2.0)
    elbow_range: Range = (0.0, 2.6)  # human elbow flexion; other angles: robot limits
    # The tracker: white noise on every angle the robot receives, and a delay.
    tracker_sd: float = 0.01
    latency_s: float = 0.1
    # The population of operators: each trait drawn uniformly from its range.
    bias_sd: Range = (0.02, 0.10)  # constant proprioceptive error per angle
    unfocus_sd: Range = (0.05, 0.25)  # wander of unfocused angles while giving an example
    poor_fraction: float = 0.1666667  # share of operators with poor proprioception (the paper had one of six)
    poor_bias_sd: Range = (0.10, 0.20)  # their traits instead of bias_sd and unfocus_sd
    poor_unfocus_sd: Range = (0.30, 0.50)
    breadth: Range = (0.30, 0.60)  # exploration amplitude per angle
    leniency: Range = (0.10, 0.30)  # joint error (rad) accepted before an example
    patience_s: Range = (60.0, 150.0)  # training time after which the operator gives up
    give_up_after: int = 4  # ...or after this many complaints in a row, each within frustration_s of the last
    frustration_s: float = 4.0
    satisfied_s: Range = (8.0, 20.0)  # complaint-free motion that ends training
    reach_tau: Range = (0.4, 0.9)  # time constant of the arm towards its goal
    correction_gain: Range = (0.5, 1.5)  # 1/s, visual correction of the goal
    motor_sd: Range = (0.01, 0.03)  # rad/sqrt(s), motor noise
    caution: Range = (0.05, 0.20)  # m: the operator slows down when the arm is this close to the table
    # Fixed for everyone.
    explore_hand: tuple[float, float, float] = (0.25, -0.15, -0.25)  # centre of exploration: the rest pose, not the task
    focus_sd: float = 0.02
    target_sd: float = 0.02  # noise of the robot pose an operator asks for
    drift_sd: float = 0.02  # slow proprioceptive drift while exploring
    visual_sd: float = 0.01  # noise of the seen hand position (m)
    max_arm_speed: float = 1.5  # rad/s per angle
    refractory_s: float = 1.0  # after an example the operator moves on this long before judging again
    ik_iterations: int = 60
    # The kernels: None = by rule (``kernel_parameters``): c from the robot config, w matched to it.
    width: float | None = None
    curvature: float | None = None

    @property
    def max_steps(self) -> int:
        return int(round(self.time_limit_s * self.rate_hz))

    @property
    def latency_steps(self) -> int:
        return max(0, int(round(self.latency_s * self.rate_hz)))


@dataclass(frozen=True)
class Operator:
    """One simulated operator's traits (see ``StudyParameters`` for units)."""

    index: int
    bias: np.ndarray  # (4,) rad
    unfocus_sd: float
    breadth: float
    leniency: float
    patience_s: float
    satisfied_s: float
    reach_tau: float
    correction_gain: float
    motor_sd: float
    caution: float
    path_frequencies: np.ndarray  # (3, 4) Hz of the exploration path's sinusoids
    path_phases: np.ndarray  # (3, 4) rad
    poor_proprioception: bool = False

    @property
    def patience(self) -> int:
        """The most examples the operator would give, for simulators that need a count (``simulate``'s
        corpus, ``make-sample --operators``): one per 6 s of its time budget ``patience_s`` (60-150 s
        by default: 10-25). The study itself does not use it: its operators stop by their rule."""
        return max(1, int(round(self.patience_s / 6.0)))


def stream(seed: int, *key: int) -> np.random.Generator:
    """The generator of one stream of the seed tree (see the module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


def draw_operators(n: int, seed: int, params: StudyParameters) -> tuple[Operator, ...]:
    """``n`` operators whose traits depend only on ``(seed, index)``."""
    operators = []
    for i in range(n):
        rng = stream(seed, _TRAITS, i)
        uniform = lambda bounds: float(rng.uniform(*bounds))  # noqa: E731 - one draw per trait, in order
        poor = bool(rng.uniform() < params.poor_fraction)
        bias_sd = uniform(params.poor_bias_sd if poor else params.bias_sd)
        operators.append(Operator(
            index=i,
            bias=rng.normal(0.0, bias_sd, size=4),
            unfocus_sd=uniform(params.poor_unfocus_sd if poor else params.unfocus_sd),
            breadth=uniform(params.breadth),
            leniency=uniform(params.leniency),
            patience_s=uniform(params.patience_s),
            satisfied_s=uniform(params.satisfied_s),
            reach_tau=uniform(params.reach_tau),
            correction_gain=uniform(params.correction_gain),
            motor_sd=uniform(params.motor_sd),
            caution=uniform(params.caution),
            path_frequencies=rng.uniform(0.03, 0.12, size=(3, 4)),
            path_phases=rng.uniform(0.0, 2 * np.pi, size=(3, 4)),
            poor_proprioception=poor,
        ))
    return tuple(operators)


def kernel_parameters(config: RobotConfig, params: StudyParameters) -> tuple[float, float, str]:
    """``(width, curvature, rule)`` of the two kernel policies, by the stated rule unless set.

    Curvature ``c``: the robot config's ``kernel.curvature`` unless ``params.curvature``. Width: the
    *matched first-kernel width* ``w = c / ||b_UP - b_NP||``: the fixed-curvature width of the first
    UP example, whose correction is the whole prior offset; so both policies start with the same
    kernel and differ only in how later (smaller) corrections spread.
    """
    c = float(params.curvature) if params.curvature is not None else float(config.kernel.curvature)
    if params.width is not None:
        return float(params.width), c, "width set"
    offset = np.asarray(config.prior(PRIORS[1]).bias, float) - np.asarray(config.prior(PRIORS[0]).bias, float)
    size = float(np.linalg.norm(offset))
    if size <= 0.0:
        return float(config.kernel.width), c, "config width (UP equals NP: no first correction to match)"
    return c / size, c, f"matched: w = c / ||UP - NP offset|| = {c:g} / {size:.3g}"


# ----------------------------------------------------------------------------- kinematics


class Kinematics:
    """The robot's forward kinematics in the body frame, and the table test.

    ``fk`` is any batched forward kinematics ``Q (F, n) -> (F, L, 4, 4)`` in the base frame
    (``Robot.forward_kinematics``); ``body_from_base`` ``(4, 4)``; ``link_parents`` ``(L,)``.
    """

    def __init__(self, fk: Callable[[np.ndarray], np.ndarray], body_from_base: np.ndarray,
                 link_parents: tuple[int, ...], end_effector: int, limits: np.ndarray,
                 params: StudyParameters) -> None:
        self._fk = fk
        self._R = np.asarray(body_from_base, dtype=float)[:3, :3]
        self._t = np.asarray(body_from_base, dtype=float)[:3, 3]
        parents = np.asarray(link_parents)
        self._children = np.flatnonzero(parents >= 0)
        self._parents = parents[self._children]
        self.end_effector = int(end_effector)
        self.limits = np.asarray(limits, dtype=float)
        self.params = params
        low = self.limits[:4, 0].copy()
        high = self.limits[:4, 1].copy()
        low[3], high[3] = max(low[3], params.elbow_range[0]), min(high[3], params.elbow_range[1])
        self.pose_range = np.stack([low, high], axis=1)  # (4, 2) what a person's arm can hold

    @classmethod
    def of_robot(cls, robot, params: StudyParameters) -> "Kinematics":
        """From a ``robot.Robot`` (duck-typed so this module never imports yourdfpy)."""
        return cls(robot.forward_kinematics, robot.body_from_base, robot.link_parents,
                   robot.end_effector_index, robot.limits, params)

    def clamp(self, Q: np.ndarray) -> np.ndarray:
        return np.clip(Q, self.limits[:, 0], self.limits[:, 1])

    def clip_pose(self, X: np.ndarray) -> np.ndarray:
        return np.clip(X, self.pose_range[:, 0], self.pose_range[:, 1])

    def links(self, Q: np.ndarray) -> np.ndarray:
        """Link origins ``(F, L, 3)`` in the body frame."""
        poses = self._fk(Q)
        return poses[..., :3, 3] @ self._R.T + self._t

    def links_and_elevation(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Link origins ``(F, L, 3)`` and the gripper's approach elevation ``(F,)`` rad (body frame).

        The approach axis is the end-effector frame's z axis (the tool axis); its elevation is
        ``arcsin(z_body)``: 0 horizontal, positive pointing up.
        """
        poses = self._fk(Q)
        links = poses[..., :3, 3] @ self._R.T + self._t
        axis_z = poses[:, self.end_effector, :3, 2] @ self._R[2]  # body z of the tool axis
        return links, np.arcsin(np.clip(axis_z, -1.0, 1.0))

    def task(self, Q: np.ndarray) -> np.ndarray:
        """``(F, 4)``: the hand position (m) and the approach elevation scaled by ``elevation_scale``.

        What the operator controls when grasping: where the gripper is and how it is turned.
        """
        links, elevation = self.links_and_elevation(Q)
        return np.concatenate([links[:, self.end_effector], self.params.elevation_scale * elevation[:, None]], axis=1)

    def knocks_bottle(self, links: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """``(F,)`` bool: a point of the arm away from the gripper is inside the bottle at ``targets`` ``(F, 3)``.

        The bottle is a vertical cylinder (``bottle_radius`` plus ``link_margin``) standing on the
        table under the grasp point; the gripper itself (arm points within 0.1 m of the end effector)
        may touch it: a grasp does.
        """
        p, pts = self.params, self.arm_points(links)
        hand = links[:, self.end_effector][:, None, :]
        radial = np.linalg.norm(pts[..., :2] - targets[:, None, :2], axis=-1)
        inside = (radial <= p.bottle_radius + p.link_margin) & (pts[..., 2] <= p.table_height + p.bottle_height)
        away = np.linalg.norm(pts - hand, axis=-1) > 0.1
        return (inside & away).any(axis=1)

    def hand(self, Q: np.ndarray) -> np.ndarray:
        """End-effector position ``(F, 3)`` in the body frame."""
        return self.links(Q)[:, self.end_effector]

    def arm_points(self, links: np.ndarray) -> np.ndarray:
        """Points along the arm ``(F, P, 3)``: link origins and the midpoints of each link segment."""
        mids = 0.5 * (links[:, self._children] + links[:, self._parents])
        return np.concatenate([links, mids], axis=1)

    def clearance(self, links: np.ndarray) -> np.ndarray:
        """``(F,)`` metres: the arm's distance to the table minus ``link_margin`` (<= 0: contact).

        The table is a box (top at ``table_height``, near edge at ``table_front``, ``table_depth``
        deep, reaching down to the floor), so an arm below the top but in front of the edge has a
        positive clearance, and one inside the box a negative one (its signed distance).
        """
        p, pts = self.params, self.arm_points(links)
        low = np.array([p.table_front, -p.table_half_width, p.table_height - 2.0])
        high = np.array([p.table_front + p.table_depth, p.table_half_width, p.table_height])
        centre, half = (low + high) / 2, (high - low) / 2
        q = np.abs(pts - centre) - half  # (F, P, 3) per-axis distance outside the box
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(axis=-1), 0.0)
        return (outside + inside).min(axis=1) - p.link_margin

    def touches_table(self, links: np.ndarray) -> np.ndarray:
        """``(F,)`` bool: a point of the arm is within ``link_margin`` of the table top or inside it."""
        return self.clearance(links) <= 0.0


# ----------------------------------------------------------------------------- mappings


@dataclass(frozen=True)
class Mapping:
    """A retargetting function ``f(x) = A x + b + o(x)`` as the robot applies it (then clamped)."""

    name: str
    matrix: np.ndarray  # (n, 4)
    bias: np.ndarray  # (n,)
    offset: OffsetLearner | None = None

    @classmethod
    def of_prior(cls, spec: PriorSpec, offset: OffsetLearner | None = None, name: str | None = None) -> "Mapping":
        return cls(name or spec.name, np.asarray(spec.matrix, float), np.asarray(spec.bias, float), offset)

    def prior(self, X: np.ndarray) -> np.ndarray:
        return X @ self.matrix.T + self.bias

    def __call__(self, X: np.ndarray) -> np.ndarray:
        Q = self.prior(X)
        if self.offset is not None and self.offset.n_terms:
            Q = Q + self.offset.predict(X)
        return Q


@dataclass(frozen=True)
class StackedMappings:
    """``T`` mappings evaluated together, one pose each: ``f_t(x_t)`` for rows ``t``.

    Offsets are padded to the largest number of terms (padding has zero coefficients); widths are
    broadcast to ``(T, M, n)`` so per-term and per-joint widths share one code path.
    """

    matrix: np.ndarray  # (T, n, 4)
    bias: np.ndarray  # (T, n)
    centres: np.ndarray  # (T, M, 4)
    coefficients: np.ndarray  # (T, M, n)
    widths: np.ndarray  # (T, M, n)

    @classmethod
    def of(cls, mappings: list[Mapping]) -> "StackedMappings":
        n = mappings[0].matrix.shape[0]
        terms = max([m.offset.n_terms if m.offset is not None else 0 for m in mappings] + [1])
        T = len(mappings)
        C, A, W = np.zeros((T, terms, 4)), np.zeros((T, terms, n)), np.zeros((T, terms, n))
        for t, mapping in enumerate(mappings):  # once per trial, not per step
            if mapping.offset is None or not mapping.offset.n_terms:
                continue
            m = mapping.offset.n_terms
            C[t, :m], A[t, :m] = mapping.offset.centres, mapping.offset.coefficients
            widths = mapping.offset.widths
            W[t, :m] = widths if widths.ndim == 2 else widths[:, None]
        return cls(np.stack([m.matrix for m in mappings]), np.stack([m.bias for m in mappings]), C, A, W)

    def __call__(self, X: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``(len(rows), n)``: mapping ``rows[i]`` applied to ``X[i]``."""
        Q = np.einsum("tnd,td->tn", self.matrix[rows], X) + self.bias[rows]
        diff = X[:, None, :] - self.centres[rows]
        sq = np.einsum("tmd,tmd->tm", diff, diff)
        kernel = np.exp(-0.5 * self.widths[rows] * sq[:, :, None])
        return Q + np.einsum("tmn,tmn->tn", kernel, self.coefficients[rows])


def make_learner(kernel: KernelDefaults, policy: str) -> OffsetLearner:
    """A fresh offset learner with the config's kernel parameters and the given policy name."""
    return OffsetLearner(
        make_policy(policy, width=kernel.width, curvature=kernel.curvature, max_width=kernel.max_width,
                    min_width=kernel.min_width, per_joint=kernel.per_joint),
        learning_rate=kernel.learning_rate, regularization=kernel.regularization, budget=kernel.budget,
    )


# ----------------------------------------------------------------------------- inverse kinematics


def model_jacobian(kin: Kinematics, natural: Mapping, X: np.ndarray, dims: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The internal model's task ``(F, D)`` and its Jacobian ``(F, D, 4)`` w.r.t. the pose (forward differences).

    ``dims`` 3: the hand position; 4: ``Kinematics.task`` (position and scaled approach elevation).
    """
    Q = kin.clamp(natural(probe_poses(X)))
    values = kin.hand(Q) if dims == 3 else kin.task(Q)
    return jacobian_of_probes(values, X.shape[0])


_PROBE = 1e-5


def probe_poses(X: np.ndarray) -> np.ndarray:
    """``(5F, 4)``: the poses ``X`` then ``X + h e_j`` for each angle ``j`` (forward differences)."""
    return np.concatenate([X[None], X[None] + _PROBE * np.eye(4)[:, None, :]], axis=0).reshape(-1, 4)


def jacobian_of_probes(values: np.ndarray, F: int) -> tuple[np.ndarray, np.ndarray]:
    """Value ``(F, D)`` and Jacobian ``(F, D, 4)`` from the values ``(5F, D)`` at ``probe_poses``."""
    values = values.reshape(5, F, -1)
    return values[0], np.transpose((values[1:] - values[0]) / _PROBE, (1, 2, 0))


def damped_solve(J: np.ndarray, e: np.ndarray, damping: float = 0.05) -> np.ndarray:
    """Damped least squares ``J^T (J J^T + d^2 I)^-1 e`` per row: ``(F, 4)`` from ``(F, D, 4)``, ``(F, D)``."""
    JJt = J @ np.transpose(J, (0, 2, 1)) + damping**2 * np.eye(J.shape[1])
    return np.einsum("fji,fj->fi", J, np.linalg.solve(JJt, e[..., None])[..., 0])


def model_ik(kin: Kinematics, natural: Mapping, targets: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Poses ``(F, 4)`` whose natural-mapping task reaches ``targets`` from ``start`` ``(F, 4)``.

    ``targets`` ``(F, 3)``: hand positions; ``(F, 4)``: ``Kinematics.task`` values (position and
    scaled approach elevation). What the operator's internal model says; damped least squares,
    within the pose range.
    """
    X = np.array(start, dtype=float)
    for _ in range(kin.params.ik_iterations):  # iterations of the solver, vectorised over frames
        value, J = model_jacobian(kin, natural, X, targets.shape[1])
        X = kin.clip_pose(X + damped_solve(J, targets - value))
    return X


def grasp_tasks(targets: np.ndarray, params: StudyParameters, pregrasp: bool = False) -> np.ndarray:
    """``(F, 4)`` task values of a good grasp of the bottles at ``targets`` ``(F, 3)``: there, horizontal.

    ``pregrasp``: the point ``pregrasp_offset`` nearer the operator (-x), where the side approach starts.
    """
    points = targets - (params.pregrasp_offset if pregrasp else 0.0) * np.array([1.0, 0.0, 0.0])
    return np.concatenate([points, np.zeros((targets.shape[0], 1))], axis=1)


# ----------------------------------------------------------------------------- training


@dataclass(frozen=True)
class TrainingRun:
    """One operator training one prior with one kernel policy.

    ``believed``/``held``: ``(N, 4)`` the exploration path (frames at ``rate_hz``) up to where the
    operator stopped (``end_frame``); examples at ``example_frames`` ``(E,)`` with inputs ``(E, 4)``
    (held poses), targets ``(E, n)`` and the focused angle index ``(E,)``.
    """

    operator: int
    prior: str
    kernel: str
    believed: np.ndarray
    held: np.ndarray
    end_frame: int
    stop_reason: str  # one of STOP_REASONS
    example_frames: np.ndarray
    example_inputs: np.ndarray
    example_targets: np.ndarray
    focus: np.ndarray
    learner: OffsetLearner = field(repr=False)

    @property
    def n_examples(self) -> int:
        return int(self.example_frames.size)


STOP_REASONS: tuple[str, ...] = ("satisfied", "frustrated", "out of time")


def exploration_path(op: Operator, centre: np.ndarray, kin: Kinematics, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Believed, held and tracked poses ``(N, 4)`` along the operator's exploration path.

    ``N`` frames last the operator's ``patience_s``. Held = believed + bias + slow drift; tracked =
    held + white tracker noise (what the robot receives).
    """
    p = kin.params
    t = np.arange(int(round(op.patience_s * p.rate_hz)))[:, None, None] / p.rate_hz  # (N, 1, 1)
    waves = np.sin(2 * np.pi * op.path_frequencies[None] * t + op.path_phases[None]).sum(axis=1)
    believed = kin.clip_pose(centre + op.breadth * waves / np.sqrt(1.5))
    drift_f = rng.uniform(0.1, 0.4, size=(3, 4))
    drift_phase = rng.uniform(0.0, 2 * np.pi, size=(3, 4))
    drift = p.drift_sd * np.sin(2 * np.pi * drift_f[None] * t + drift_phase[None]).sum(axis=1) / np.sqrt(1.5)
    held = believed + op.bias + drift
    return believed, held, held + p.tracker_sd * rng.standard_normal(held.shape)


def train_operator(op: Operator, prior: Mapping, natural: Mapping, kernel: KernelDefaults, policy: str,
                   centre: np.ndarray, kin: Kinematics, rng: np.random.Generator,
                   example_rng: np.random.Generator | None = None) -> TrainingRun:
    """The training phase of one operator (see the module docstring); the learner holds the result.

    ``rng`` drives the path (drift, tracker noise); ``example_rng`` (default ``rng``) the noise of
    each example, drawn up front in example order, so the ``i``-th example of an operator gets the
    same noise under every kernel policy and parameter (common random numbers).
    """
    p = kin.params
    believed, held, tracked = exploration_path(op, centre, kin, rng)
    intended = kin.clamp(natural(believed))  # (N, n)
    N, n_out = believed.shape[0], intended.shape[1]
    refractory = max(1, int(round(p.refractory_s * p.rate_hz)))
    noise = (rng if example_rng is None else example_rng).standard_normal((N // refractory + 2, 4 + 1 + 4 + n_out))
    learner = make_learner(kernel, policy)
    mapping = Mapping(prior.name, prior.matrix, prior.bias, learner)
    # Which operator angle drives each robot joint in the natural mapping (-1: none, e.g. the wrist).
    drives = np.where(np.abs(natural.matrix).max(axis=1) > 0, np.abs(natural.matrix).argmax(axis=1), -1)
    satisfied = int(round(op.satisfied_s * p.rate_hz))
    frustration = int(round(p.frustration_s * p.rate_hz))
    frames, inputs, targets, focus = [], [], [], []
    k, streak = 0, 0
    reason, end = "out of time", N
    while k < N:  # one iteration per example: the path is judged vectorised from k on
        error = kin.clamp(mapping(tracked[k:])) - intended[k:]
        off = np.flatnonzero(np.abs(error).max(axis=1) > op.leniency)
        j = int(off[0]) if off.size else N - k  # frames until the next complaint (or the path's end)
        if j >= satisfied:
            reason, end = "satisfied", k + satisfied
            break
        if off.size == 0:
            break  # time is up before the operator is satisfied: "out of time"
        frame = k + j
        streak = streak + 1 if frames and frame - frames[-1] <= frustration else 1
        if streak > p.give_up_after:
            reason, end = "frustrated", frame
            break
        angle_error = np.zeros(4)
        np.maximum.at(angle_error, drives[drives >= 0], np.abs(error[j][drives >= 0]))
        focused = int(angle_error.argmax())
        e = noise[len(frames)]
        wander = op.unfocus_sd * e[:4]
        wander[focused] = p.focus_sd * e[4]
        x = kin.clip_pose(believed[frame] + op.bias + wander) + p.tracker_sd * e[5:9]
        q = natural(believed[frame][None])[0] + p.target_sd * e[9:]
        learner.update(x, q - prior.prior(x[None])[0])
        frames.append(frame)
        inputs.append(x)
        targets.append(q)
        focus.append(focused)
        k = frame + refractory
    end = min(end, N)
    return TrainingRun(
        operator=op.index, prior=prior.name, kernel=policy, believed=believed[:end], held=held[:end],
        end_frame=end, stop_reason=reason, example_frames=np.array(frames, dtype=int),
        example_inputs=np.array(inputs).reshape(-1, 4), example_targets=np.array(targets).reshape(-1, n_out),
        focus=np.array(focus, dtype=int), learner=learner,
    )


# ----------------------------------------------------------------------------- reaching


OUTCOMES: tuple[str, ...] = ("success", "table", "knocked over", "timeout")
_SPEED_WINDOW_S = 0.2  # the hand speed at a grasp is its mean over this long (tracker jitter is not momentum)


@dataclass(frozen=True)
class ReachResults:
    """Outcome of ``T`` reaching trials: ``(T,)`` arrays, times in seconds (NaN if not successful).

    ``outcome`` indexes ``OUTCOMES``: a grasp (hand within ``tolerance`` of the grasp point, approach
    within ``grasp_angle_tolerance_deg`` of horizontal, hand slower than ``max_grasp_speed`` over the
    last ``_SPEED_WINDOW_S``); the arm
    touched the table; the bottle was knocked over (the arm away from the gripper inside it, the
    gripper inside it away from the grasp point, or a grasp too fast); the time limit.
    """

    success: np.ndarray
    time_s: np.ndarray
    touched_table: np.ndarray
    timed_out: np.ndarray
    final_distance: np.ndarray
    hand_paths: tuple[np.ndarray, ...]  # per trial (S, 3) body-frame hand positions every 3rd step
    knocked_over: np.ndarray | None = None
    outcome: np.ndarray | None = None  # (T,) int, index into OUTCOMES


class _NoiseBlocks:
    """Per-trial noise drawn in blocks, so a trial's noise does not depend on its batch companions."""

    def __init__(self, rngs: list[np.random.Generator], width: int, block: int = 600) -> None:
        self._rngs, self._width, self._block = rngs, width, block
        self._data = np.zeros((len(rngs), block, width))

    def at(self, step: int, rows: np.ndarray) -> np.ndarray:
        offset = step % self._block
        if offset == 0:
            for r in rows:  # once per block of steps, per trial still running
                self._data[r] = self._rngs[r].standard_normal((self._block, self._width))
        return self._data[rows, offset]


def run_reaches(kin: Kinematics, mappings: StackedMappings, natural: Mapping, operators: list[Operator],
                targets: np.ndarray, rngs: list[np.random.Generator], record_paths: bool = True) -> ReachResults:
    """Simulate ``T`` reaching trials at once (trial ``t``: ``operators[t]`` under mapping row ``t``).

    The robot receives the operator's held pose ``latency_steps`` steps late plus white tracker
    noise; the operator plans and corrects the grasp task (``Kinematics.task``: hand position and
    approach elevation) by what it sees. Each trial's noise comes from its own generator only.
    """
    p = kin.params
    T, dt = targets.shape[0], 1.0 / p.rate_hz
    bias = np.stack([op.bias for op in operators])
    tau = np.array([op.reach_tau for op in operators])[:, None]
    gain = np.array([op.correction_gain for op in operators])[:, None]
    motor = np.array([op.motor_sd for op in operators])[:, None]
    caution = np.array([op.caution for op in operators])
    grasps, pregrasps = grasp_tasks(targets, p), grasp_tasks(targets, p, pregrasp=True)
    believed = np.tile(start_pose(kin, natural), (T, 1))
    goal = model_ik(kin, natural, pregrasps, believed)  # the planned reach of the internal model
    approaching = np.zeros(T, bool)  # False: going to the pre-grasp point; True: the side approach
    lag = p.latency_steps
    history = np.repeat((believed + bias)[:, None, :], lag + 1, axis=1)  # (T, lag + 1, 4) held poses, ring
    noise = _NoiseBlocks(rngs, 4 + 4 + 4)
    success = np.zeros(T, bool)
    touched = np.zeros(T, bool)
    knocked = np.zeros(T, bool)
    done = np.zeros(T, bool)
    time_s = np.full(T, np.nan)
    distance = np.full(T, np.nan)
    window = max(1, int(round(_SPEED_WINDOW_S * p.rate_hz)))  # hand speed: displacement over this many steps
    hand_history = np.full((T, window, 3), np.nan)
    max_angle = np.radians(p.grasp_angle_tolerance_deg)
    paths: list[list[np.ndarray]] = [[] for _ in range(T)]
    for step in range(p.max_steps):  # time steps; every trial still running advances together
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        n = rows.size
        eps = noise.at(step, rows)
        history[rows, step % (lag + 1)] = believed[rows] + bias[rows]
        received = history[rows, (step + 1) % (lag + 1)] + p.tracker_sd * eps[:, 8:12]  # lag steps ago
        # One forward-kinematics call per step (the call overhead dominates): the robot under the
        # trial's mapping, the internal model's probes around the believed pose, and the goal.
        Q = np.concatenate([mappings(received, rows), natural(probe_poses(believed[rows])), natural(goal[rows])])
        all_links, elevation = kin.links_and_elevation(kin.clamp(Q))
        links, hand = all_links[:n], all_links[:n, kin.end_effector]
        model_tasks = np.concatenate([all_links[n:, kin.end_effector], p.elevation_scale * elevation[n:, None]], axis=1)
        dist = np.linalg.norm(hand - targets[rows], axis=1)
        oldest = hand_history[rows, step % window]
        speed = np.where(np.isnan(oldest[:, 0]), 0.0, np.linalg.norm(hand - oldest, axis=1) / (window * dt))
        hand_history[rows, step % window] = hand
        distance[rows] = dist
        clear = kin.clearance(links)
        hit = clear <= 0.0
        at_grasp = dist <= p.tolerance
        in_bottle = (np.linalg.norm(hand[:, :2] - targets[rows, :2], axis=1) <= p.bottle_radius) \
            & (hand[:, 2] <= p.table_height + p.bottle_height)
        knock = ~hit & (kin.knocks_bottle(links, targets[rows]) | (in_bottle & ~at_grasp)
                        | (at_grasp & (speed > p.max_grasp_speed)))
        reached = at_grasp & ~hit & ~knock & (np.abs(elevation[:n]) <= max_angle)
        if record_paths and step % 3 == 0:
            for i, r in enumerate(rows):  # bookkeeping for the recording only
                paths[r].append(hand[i])
        touched[rows[hit]] = True
        knocked[rows[knock]] = True
        success[rows[reached]] = True
        time_s[rows[reached]] = step * dt
        done[rows[hit | knock | reached]] = True
        live = ~(hit | knock | reached)
        rows, clear = rows[live], clear[live]
        if rows.size == 0:
            continue
        eps = eps[live]
        seen = np.concatenate([hand[live] + p.visual_sd * eps[:, 4:7],
                               p.elevation_scale * elevation[:n][live, None] + p.visual_sd * eps[:, 7:8]], axis=1)
        model_task, J = jacobian_of_probes(model_tasks[: 5 * n], n)
        model_task, J, goal_task = model_task[live], J[live], model_tasks[5 * n :][live]
        # Forward-model correction: where the robot hand will end up if the current motion completes.
        expected = seen + (goal_task - model_task)
        # Towards the grasp, and up, away from the table, by as much clearance as is missing. The
        # caution fades within ``approach_distance`` of the target: grasping needs the table close.
        careful = caution[rows] * np.clip(dist[live] / p.approach_distance, 0.0, 1.0)
        approaching[rows] |= np.linalg.norm(hand[live] - pregrasps[rows, :3], axis=1) <= p.tolerance
        wanted = np.where(approaching[rows, None], grasps[rows], pregrasps[rows]) - expected
        wanted[:, 2] += np.maximum(careful - clear, 0.0)
        goal[rows] = kin.clip_pose(goal[rows] + gain[rows] * dt * damped_solve(J, wanted))
        move = np.clip((goal[rows] - believed[rows]) * (dt / tau[rows]), -p.max_arm_speed * dt, p.max_arm_speed * dt)
        move *= np.clip(clear / np.maximum(careful, 1e-9), 0.05, 1.0)[:, None]  # slower near the table, never frozen
        believed[rows] = kin.clip_pose(believed[rows] + move + motor[rows] * np.sqrt(dt) * eps[:, :4])
    timed_out = ~done
    outcome = np.select([success, touched, knocked], [0, 1, 2], default=3)
    return ReachResults(success, time_s, touched, timed_out, distance,
                        tuple(np.array(path).reshape(-1, 3) for path in paths), knocked, outcome)


# ----------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class StudyData:
    """Everything the study simulated; analysis lives in ``analyse`` and ``study_stats``.

    ``success``/``time_s``/``touched_table``/``knocked_over``/``outcome``: ``(K, U, 4, attempts)`` per
    kernel policy ``kernels[k]``, user, condition (``CONDITIONS`` order) and attempt; the untrained
    conditions are the same trials for every kernel (simulated once).
    """

    seed: int
    params: StudyParameters
    kernels: tuple[str, ...]
    operators: tuple[Operator, ...]
    targets: np.ndarray  # (U, attempts, 3)
    training: dict[tuple[str, str], tuple[TrainingRun, ...]]  # (kernel, prior) -> per user
    success: np.ndarray
    time_s: np.ndarray
    touched_table: np.ndarray
    hand_paths: dict[tuple[str, str, int, int], np.ndarray]  # (kernel, condition, user, attempt)
    knocked_over: np.ndarray | None = None
    outcome: np.ndarray | None = None  # int index into OUTCOMES
    width: float = float("nan")  # the fixed-width policy's w (1/rad^2)
    curvature: float = float("nan")  # the fixed-curvature policy's c (rad/rad^2)
    kernel_rule: str = ""


def draw_targets(users: int, attempts: int, seed: int, params: StudyParameters) -> np.ndarray:
    """Targets ``(users, attempts, 3)``, the same in every condition (a within-subjects task)."""
    out = np.zeros((users, attempts, 3))
    for u in range(users):
        rng = stream(seed, _TARGETS, u)
        out[u, :, 0] = rng.uniform(*params.target_x, size=attempts)
        out[u, :, 1] = rng.uniform(*params.target_y, size=attempts)
        out[u, :, 2] = params.table_height + params.target_clearance
    return out


def start_pose(kin: Kinematics, natural: Mapping) -> np.ndarray:
    """``(4,)`` the pose every reach starts from: the natural hand at ``start_hand``, in the task's branch."""
    p = kin.params
    return model_ik(kin, natural, np.asarray(p.start_hand, float)[None], np.asarray(p.posture_seed, float)[None])[0]


def exploration_centre(kin: Kinematics, natural: Mapping) -> np.ndarray:
    """The pose whose natural hand is at ``explore_hand``: where everyone explores.

    The operators are not told the task (the paper withheld it), so this is a comfortable pose in
    front of the body, not the target area.
    """
    p = kin.params
    return model_ik(kin, natural, np.asarray(p.explore_hand, float)[None], start_pose(kin, natural)[None])[0]


def study_kernel(config: RobotConfig, params: StudyParameters) -> tuple[KernelDefaults, str]:
    """The robot config's kernel defaults with the study's width and curvature (``kernel_parameters``)."""
    width, curvature, rule = kernel_parameters(config, params)
    return replace(config.kernel, width=width, curvature=curvature), rule


def run_study(config: RobotConfig, kin: Kinematics, users: int = 6, attempts: int = 3, seed: int = 0,
              kernels: tuple[str, ...] = KERNELS, on_stage: Callable[[str], None] | None = None,
              record_paths: bool = True) -> StudyData:
    """Simulate the whole study: training of NP and UP with each kernel, then every reach at once."""
    return run_studies(config, kin, users, attempts, (seed,), kernels, on_stage, record_paths)[0]


def run_studies(config: RobotConfig, kin: Kinematics, users: int = 6, attempts: int = 3,
                seeds: tuple[int, ...] = (0,), kernels: tuple[str, ...] = KERNELS,
                on_stage: Callable[[str], None] | None = None, record_paths: bool = True) -> list[StudyData]:
    """One study per seed; every seed's reaching trials are simulated in one vectorised batch.

    Common random numbers: traits, targets, training paths, example noise and each reach trial's
    noise come from streams keyed by (seed, user, prior or condition, attempt), never by the kernel,
    so the policies see the same operators and only the function differs.
    """
    params = kin.params
    kernel_defaults, rule = study_kernel(config, params)
    natural = Mapping.of_prior(config.prior(PRIORS[0]))
    priors = {name: Mapping.of_prior(config.prior(name)) for name in PRIORS}
    centre = exploration_centre(kin, natural)
    prepared = []
    mappings, rngs, trial_ops, trial_targets = [], [], [], []
    for seed in seeds:
        operators = draw_operators(users, seed, params)
        targets = draw_targets(users, attempts, seed, params)
        training: dict[tuple[str, str], tuple[TrainingRun, ...]] = {}
        for kernel in kernels:
            for p_id, prior_name in enumerate(PRIORS):
                if on_stage:
                    on_stage(f"seed {seed}: training {prior_name} prior, {kernel}")
                training[(kernel, prior_name)] = tuple(
                    train_operator(op, priors[prior_name], natural, kernel_defaults, kernel, centre, kin,
                                   stream(seed, _TRAINING, op.index, p_id),
                                   stream(seed, _EXAMPLE_NOISE, op.index, p_id))
                    for op in operators
                )
        # Untrained NP and UP (shared by the kernels), then trained per kernel.
        trials: list[tuple[str | None, str, int, int]] = []
        for condition in ("NP", "UP"):
            trials += [(None, condition, u, a) for u in range(users) for a in range(attempts)]
        for kernel in kernels:
            for condition in ("NP trained", "UP trained"):
                trials += [(kernel, condition, u, a) for u in range(users) for a in range(attempts)]
        for kernel, condition, u, a in trials:
            prior_name = PRIORS[0] if condition.startswith("NP") else PRIORS[1]
            offset = training[(kernel, prior_name)][u].learner if kernel else None
            mappings.append(Mapping(condition, priors[prior_name].matrix, priors[prior_name].bias, offset))
            rngs.append(stream(seed, _REACH, u, CONDITIONS.index(condition), a))
            trial_ops.append(operators[u])
            trial_targets.append(targets[u, a])
        prepared.append((seed, operators, targets, training, trials))
    if on_stage:
        on_stage(f"reaching: {len(mappings)} trials")
    results = run_reaches(kin, StackedMappings.of(mappings), natural, trial_ops, np.array(trial_targets), rngs,
                          record_paths=record_paths)
    out, first = [], 0
    for seed, operators, targets, training, trials in prepared:
        shape = (len(kernels), users, len(CONDITIONS), attempts)
        success, time_s, touched = np.zeros(shape, bool), np.full(shape, np.nan), np.zeros(shape, bool)
        knocked, outcome = np.zeros(shape, bool), np.zeros(shape, int)
        paths: dict[tuple[str, str, int, int], np.ndarray] = {}
        for t, (kernel, condition, u, a) in enumerate(trials, start=first):
            c = CONDITIONS.index(condition)
            for k_id, k_name in enumerate(kernels):
                if kernel is None or kernel == k_name:
                    success[k_id, u, c, a] = results.success[t]
                    time_s[k_id, u, c, a] = results.time_s[t]
                    touched[k_id, u, c, a] = results.touched_table[t]
                    knocked[k_id, u, c, a] = results.knocked_over[t]
                    outcome[k_id, u, c, a] = results.outcome[t]
                    if record_paths:
                        paths[(k_name, condition, u, a)] = results.hand_paths[t]
        first += len(trials)
        out.append(StudyData(seed, params, tuple(kernels), operators, targets, training, success, time_s, touched,
                             paths, knocked, outcome, kernel_defaults.width, kernel_defaults.curvature, rule))
    return out


# ----------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class KernelAnalysis:
    """The study's statistics for one kernel policy (success as fractions, times in seconds)."""

    kernel: str
    success_rates: np.ndarray  # (U, 4) per user and condition: mean over attempts
    success: dict[str, MeanInterval]  # per condition: pooled attempts, Wilson 95% interval (n = attempts)
    time_s: dict[str, MeanInterval]  # per condition: per-user mean time of successful attempts, t-interval
    touched_table: dict[str, float]  # per condition: fraction of attempts that touched the table
    anova: AnovaTable  # prior quality (NP, UP) x training (untrained, trained) on success rates
    training_effect: float  # mean(trained) - mean(untrained), fraction
    prior_effect: float  # mean(NP conditions) - mean(UP conditions), fraction
    non_inferiority: tuple[NonInferiority, NonInferiority]  # paired t (the paper's test): UP trained vs NP, vs NP trained
    examples: dict[str, np.ndarray]  # "NP trained"/"UP trained" -> (U,) examples per user
    stop_reasons: dict[str, dict[str, int]]
    unfocused_correction: dict[str, float]  # mean over examples of the largest |a| in joints not focused on (rad)
    exact: tuple[ExactNonInferiority, ExactNonInferiority] | None = None  # sign-flip tests, same pairs
    outcomes: dict[str, dict[str, float]] | None = None  # condition -> OUTCOMES -> fraction of attempts
    # Per condition, users resampled (study_stats.cluster_bootstrap_mean): attempts are clustered by user.
    success_by_user: dict[str, MeanInterval] | None = None  # mean of per-user success rates
    time_by_user: dict[str, MeanInterval] | None = None  # mean of per-user mean times (s), interval > 0

    @property
    def headline(self) -> ExactNonInferiority | NonInferiority:
        """The test the decisions use: the exact one (UP trained vs NP)."""
        return self.exact[0] if self.exact else self.non_inferiority[0]


def analyse(data: StudyData) -> tuple[KernelAnalysis, ...]:
    """Statistics per kernel policy (see ``KernelAnalysis``)."""
    out = []
    for k, kernel in enumerate(data.kernels):
        rates = data.success[k].mean(axis=2)  # (U, 4)
        with np.errstate(invalid="ignore"):
            user_times = np.array([[np.nanmean(row) if np.isfinite(row).any() else np.nan
                                    for row in user] for user in data.time_s[k]])  # (U, 4)
        cells = rates[:, [[0, 1], [2, 3]]]  # (U, prior, training) in CONDITIONS order
        examples, reasons, unfocused = {}, {}, {}
        for condition, prior in (("NP trained", PRIORS[0]), ("UP trained", PRIORS[1])):
            runs = data.training[(kernel, prior)]
            examples[condition] = np.array([run.n_examples for run in runs])
            reasons[condition] = {r: sum(run.stop_reason == r for run in runs) for r in STOP_REASONS}
            sizes = np.concatenate([unfocused_corrections(run) for run in runs] + [np.zeros(0)])
            unfocused[condition] = float(sizes.mean()) if sizes.size else float("nan")
        success = {}
        for i, c in enumerate(CONDITIONS):
            trials = data.success[k][:, i]
            w = wilson_interval(int(trials.sum()), int(trials.size))
            success[c] = MeanInterval(w.rate, w.low, w.high, w.trials)
        outcomes = None
        if data.outcome is not None:
            outcomes = {c: {name: float((data.outcome[k][:, i] == j).mean()) for j, name in enumerate(OUTCOMES)}
                        for i, c in enumerate(CONDITIONS)}
        out.append(KernelAnalysis(
            kernel=kernel,
            success_rates=rates,
            success=success,
            time_s={c: mean_interval(user_times[:, i]) for i, c in enumerate(CONDITIONS)},
            touched_table={c: float(data.touched_table[k][:, i].mean()) for i, c in enumerate(CONDITIONS)},
            anova=rm_anova_two_way(cells, "prior quality", "training"),
            training_effect=float(cells[:, :, 1].mean() - cells[:, :, 0].mean()),
            prior_effect=float(cells[:, 0, :].mean() - cells[:, 1, :].mean()),
            non_inferiority=(
                non_inferiority(rates[:, 3], rates[:, 0], treatment_name="UP trained", reference_name="NP"),
                non_inferiority(rates[:, 3], rates[:, 1], treatment_name="UP trained", reference_name="NP trained"),
            ),
            examples=examples,
            stop_reasons=reasons,
            unfocused_correction=unfocused,
            exact=(
                exact_non_inferiority(rates[:, 3], rates[:, 0], treatment_name="UP trained", reference_name="NP"),
                exact_non_inferiority(rates[:, 3], rates[:, 1], treatment_name="UP trained", reference_name="NP trained"),
            ),
            outcomes=outcomes,
            success_by_user={c: cluster_bootstrap_mean(rates[:, i]) for i, c in enumerate(CONDITIONS)},
            time_by_user={c: cluster_bootstrap_mean(user_times[:, i]) for i, c in enumerate(CONDITIONS)},
        ))
    return tuple(out)


@dataclass(frozen=True)
class SeedSummary:
    """One kernel policy's results over many seeds (fractions; ``per_seed`` arrays are ``(S,)``)."""

    kernel: str
    seeds: tuple[int, ...]
    success: dict[str, np.ndarray]  # condition -> per-seed success rate
    training_effect: np.ndarray
    prior_effect: np.ndarray
    up_trained_minus_np: np.ndarray
    non_inferior_exact: np.ndarray  # bool, exact sign-flip test at 10%
    non_inferior_t: np.ndarray  # bool, the paper's t-test at 10% (False where undefined)
    up_examples_mean: np.ndarray

    @staticmethod
    def describe(values: np.ndarray) -> dict[str, float]:
        v = np.asarray(values, dtype=float)
        return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


def summarise_seeds(studies: list[StudyData], analyses: list[tuple[KernelAnalysis, ...]]) -> tuple[SeedSummary, ...]:
    """Distributions over seeds, per kernel policy (same kernels in every study)."""
    seeds = tuple(d.seed for d in studies)
    out = []
    for k, kernel in enumerate(studies[0].kernels):
        per = [a[k] for a in analyses]
        out.append(SeedSummary(
            kernel=kernel, seeds=seeds,
            success={c: np.array([a.success[c].mean for a in per]) for c in CONDITIONS},
            training_effect=np.array([a.training_effect for a in per]),
            prior_effect=np.array([a.prior_effect for a in per]),
            up_trained_minus_np=np.array([a.non_inferiority[0].mean_difference for a in per]),
            non_inferior_exact=np.array([a.exact[0].non_inferior(0.10) for a in per]),
            non_inferior_t=np.array([a.non_inferiority[0].non_inferior(0.10) for a in per]),
            up_examples_mean=np.array([a.examples["UP trained"].mean() for a in per]),
        ))
    return tuple(out)


def seeds_to_json(summaries: tuple[SeedSummary, ...], kernel_difference=None) -> dict:
    """Plain data for the multi-seed ``--json``."""
    d = SeedSummary.describe
    out = {"seeds": list(summaries[0].seeds), "kernels": {}}
    for s in summaries:
        out["kernels"][s.kernel] = {
            "success": {c: {**d(v), "per_seed": v} for c, v in s.success.items()},
            "training_effect_points": {k: 100 * v for k, v in d(s.training_effect).items()},
            "prior_effect_points": {k: 100 * v for k, v in d(s.prior_effect).items()},
            "up_trained_minus_np_points": {k: 100 * v for k, v in d(s.up_trained_minus_np).items()},
            "fraction_non_inferior_at_10pct_exact": float(s.non_inferior_exact.mean()),
            "fraction_non_inferior_at_10pct_t": float(s.non_inferior_t.mean()),
            "up_examples_mean": d(s.up_examples_mean),
        }
    if kernel_difference is not None:
        out["kernel_difference_up_trained"] = kernel_difference
    return out


def unfocused_corrections(run: TrainingRun) -> np.ndarray:
    """Per example, the largest correction in the first four joints other than the focused one.

    The coefficient of term ``i`` is ``eta * r_i`` (decayed when ``lambda > 0``); with the natural
    mapping joint ``j < 4`` is driven by operator angle ``j``, so joint ``focus[i]`` is the one fixed.
    """
    a = run.learner.coefficients[-run.n_examples:, :4] if run.n_examples else np.zeros((0, 4))
    mask = np.ones_like(a, dtype=bool)
    mask[np.arange(a.shape[0]), run.focus[-a.shape[0]:]] = False
    return np.abs(np.where(mask, a, 0.0)).max(axis=1) if a.size else np.zeros(0)


def to_json(data: StudyData, analyses: tuple[KernelAnalysis, ...]) -> dict:
    """Plain data (lists, floats, None for NaN via the console's encoder) for ``--json``."""
    def interval(mi: MeanInterval) -> dict:
        return {"mean": mi.mean, "ci95": [mi.low, mi.high], "n": mi.n}

    kernels = {}
    for a in analyses:
        kernels[a.kernel] = {
            "conditions": {c: {"success": {**interval(a.success[c]), "interval": "Wilson, pooled attempts"},
                               "success_by_user": {**interval(a.success_by_user[c]),
                                                   "interval": "percentile bootstrap over users"},
                               "time_s": interval(a.time_s[c]),
                               "time_s_by_user": {**interval(a.time_by_user[c]),
                                                  "interval": "percentile bootstrap over users"},
                               "touched_table": a.touched_table[c]} for c in CONDITIONS},
            "success_per_user": {c: a.success_rates[:, i] for i, c in enumerate(CONDITIONS)},
            "anova": {"factors": [a.anova.factor_a, a.anova.factor_b], "n_subjects": a.anova.n_subjects,
                      "effects": [{"effect": e.name, "ss": e.ss, "df": e.df, "ss_error": e.ss_error,
                                   "df_error": e.df_error, "F": e.f, "p": e.p,
                                   "partial_eta_sq": e.partial_eta_sq, "note": e.note}
                                  for e in a.anova.effects]},
            "training_effect_points": 100 * a.training_effect,
            "prior_effect_points": 100 * a.prior_effect,
            "non_inferiority": [{"treatment": ni.treatment, "reference": ni.reference, "test": "paired t (the paper's)",
                                 "mean_difference": ni.mean_difference, "lower_bound_95": ni.lower_bound_95,
                                 "ci95": list(ni.ci95), "margins": ni.margins, "p_values": ni.p_values,
                                 "non_inferior_at_10pct": ni.non_inferior(0.10)}
                                for ni in a.non_inferiority],
            "non_inferiority_exact": [{"treatment": ni.treatment, "reference": ni.reference,
                                       "test": "exact paired sign-flip", "arrangements": ni.arrangements,
                                       "smallest_possible_p": ni.smallest_p,
                                       "mean_difference": ni.mean_difference, "margins": ni.margins,
                                       "p_values": ni.p_values, "non_inferior_at_10pct": ni.non_inferior(0.10)}
                                      for ni in (a.exact or ())],
            "outcomes": a.outcomes,
            "examples": {c: {"per_user": v, "min": int(v.min()), "mean": float(v.mean()), "max": int(v.max())}
                         for c, v in a.examples.items()},
            "stop_reasons": a.stop_reasons,
            "unfocused_correction_rad": a.unfocused_correction,
        }
    return {
        "seed": data.seed,
        "users": len(data.operators),
        "attempts": int(data.targets.shape[1]),
        "kernels": kernels,
        "paper": PAPER,
        "parameters": {k: (list(v) if isinstance(v, tuple) else v) for k, v in data.params.__dict__.items()},
        "kernel_parameters": {"width": data.width, "curvature": data.curvature, "rule": data.kernel_rule},
        "operators": [{"index": op.index, "bias": op.bias, "unfocus_sd": op.unfocus_sd, "breadth": op.breadth,
                       "leniency": op.leniency, "patience_s": op.patience_s, "satisfied_s": op.satisfied_s,
                       "reach_tau": op.reach_tau, "correction_gain": op.correction_gain, "motor_sd": op.motor_sd,
                       "poor_proprioception": op.poor_proprioception}
                      for op in data.operators],
        "note": "simulated operators: a model, not the paper's data",
    }


def training_hands(kin: Kinematics, natural: Mapping, run: TrainingRun, every: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The operator's training path and examples as natural-mapping hand positions ``(N', 3)``, ``(E, 3)``.

    Why the natural mapping: it is the operator's own arm scaled to the robot, so the figure shows
    where the person moved, independently of the function being trained.
    """
    path = kin.hand(kin.clamp(natural(run.held[::every]))) if run.held.size else np.zeros((0, 3))
    examples = kin.hand(kin.clamp(natural(run.example_inputs))) if run.n_examples else np.zeros((0, 3))
    return path, examples
