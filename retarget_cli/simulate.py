"""A simulated operator session (pure numpy, seeded): what ``retarget make-sample`` writes.

The operator model, stated so that later analyses know what they measure against:

- Reaching: the hand moves between targets on straight lines with minimum-jerk timing (Flash &
  Hogan 1985); targets are drawn in front of the driving shoulder, in the shoulder-centred body
  frame (x forward, y left, z up, metres, right-arm terms; a left arm is the mirror image). The
  elbow sits on its circle about the shoulder-hand line, ``swivel`` radians out from its lowest
  point. A path is kept only if its arm angles (``skeleton.angles_from_directions``) stay inside the
  robot's limits of J1..J4, away from the holds of both singularities, and continuous (no branch
  flip), so every frame's angle ``x`` is the exact, unambiguous operator pose.
- The body sways slowly (torso shift of about 1.5 cm, yaw of a few degrees) while facing the sensor.
- Tracker: slowly varying Gaussian error on every joint (``tracker_noise_m`` per axis, correlated
  over ``noise_correlation_s``) plus a little white jitter, positions rounded to
  millimetres (``position_decimals``), a few frames dropped from the log, and one stretch where the driving elbow and
  hand are missing (low confidence): NaN, a gap.
- Intent: the operator wants the robot pose the NATURAL prior gives its true arm angles; in the
  ``natural`` scenario, near a far-left reach, NP plus a smooth task adaptation
  (``ADAPTATION``, a Gaussian bump in arm-angle space centred on the reach). ``Session.intended``
  holds that pose for every frame (from the true, noise-free angles).
- Prior error (``SimulationOptions.prior_error``, ``unnatural`` scenario only): ``constant`` (the
  paper's UP, the default): the robot runs UP, wrong by the same offset everywhere. ``local``: the
  robot runs NP, and the operator wants UP's deviation ``UP(x) - NP(x)`` only near the middle of the
  visited workspace (the median arm angles), weighted by a Gaussian bump of ``LOCAL_SIGMA`` rad, so the
  prior is wrong in one region and right elsewhere. ``gain``: the robot runs NP and the operator wants
  that deviation in proportion to the first arm angle across its visited range (0 at its 5th
  percentile, all of it at the 95th, clipped): a prior wrong by a pose-dependent gain. Both weights
  lie in [0, 1], so the intent lies between NP and UP and stays inside the limits both are checked for.
- Examples: the operator pauses (``pause_s``) and gives one at the middle frame of the pause: the
  intended pose plus a small human error (``example_error_rad`` per joint, clipped to the limits).
  ``unnatural``: the robot runs UP and ~11 examples repair it, spread over the visited workspace
  (farthest-point choice among the waypoints); ``natural``: the robot runs NP and the examples
  (4) are given at the far-left reach only.

The session's ``robot`` is the config's file name (``herb_unnatural`` for the UP preset), the name
by which ``train``, ``replay`` and ``inspect`` find that config again.

Everything random comes from ``np.random.default_rng`` children of one ``SeedSequence(seed)``: the
same seed and options give the same ``Session``, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import PriorSpec, RobotConfig
from .errors import RetargetError
from .session import SKELETON_JOINTS, Examples, Session
from .skeleton import (
    ELBOW_EXACT,
    SHOULDER_EXACT,
    BodyModel,
    SensorPlacement,
    angles_from_directions,
    operator_skeleton,
)

SCENARIOS = ("unnatural", "natural")
#: How the unnatural scenario's prior is wrong (see the module docstring); "constant" is the paper's UP.
PRIOR_ERRORS = ("constant", "local", "gain")
LOCAL_SIGMA = 0.35  # rad: width of the region where a "local" prior is wrong (about a third of the workspace)
START_NS = 1_767_261_600 * 1_000_000_000  # 2026-01-01T10:00:00Z: fixed, so files are deterministic

#: Task adaptation of the natural scenario, in the operator's arm angles (rad, OPERATOR_ANGLES order):
#: in the far-left reach the operator wants the robot to turn further, lean across and extend its
#: elbow. It reaches the robot through the natural prior's gains (``adaptation_delta``), so an arm
#: whose elbow turns the other way (the iiwa's A4) still extends rather than bends.
ADAPTATION = (0.25, -0.20, 0.0, -0.30)
ADAPTATION_SIGMA = 0.6  # rad, width of the bump in arm-angle space (covers both far-left visits)


@dataclass(frozen=True)
class Workspace:
    """A box of hand targets (shoulder-centred body frame, metres) and elbow swivels (rad)."""

    forward: tuple[float, float]
    left: tuple[float, float]
    up: tuple[float, float]
    swivel: tuple[float, float] = (0.15, 0.8)


#: Where each scenario's operator works (right-arm terms; "left" is towards the body's midline).
#: HERB maps a hand straight in front of the shoulder with the elbow down near its J1/J3 limits
#: (CONVENTIONS 3: J1 = pi puts the forearm at J3 = +-pi), so the searched paths avoid it.
REACH = Workspace(forward=(0.18, 0.45), left=(-0.38, 0.15), up=(-0.40, 0.12))
CENTRE = Workspace(forward=(0.20, 0.45), left=(0.08, 0.26), up=(-0.38, 0.10), swivel=(0.2, 0.8))
FAR_LEFT = Workspace(forward=(0.22, 0.38), left=(0.30, 0.42), up=(-0.20, 0.05), swivel=(0.3, 0.8))
LIMIT_MARGIN = np.array([0.10, 0.10, 0.15, 0.10])  # rad kept from J1..J4 limits by the true pose


@dataclass(frozen=True)
class SimulationOptions:
    """Every knob of the simulation, named; defaults make the bundled samples."""

    duration_s: float = 120.0
    rate_hz: float = 30.0
    examples: int | None = None  # None: 11 (unnatural) or 4 (natural), fewer for short sessions
    tracker_noise_m: float = 0.005  # per axis, i.e. about 0.9 cm per joint, slowly varying ...
    noise_correlation_s: float = 0.2  # ... over about this long (trackers fit and smooth a body model)
    tracker_jitter_m: float = 0.001  # per axis, white, frame to frame
    position_decimals: int | None = 3  # positions rounded to mm like a depth tracker (None: exact)
    angle_decimals: int | None = 6  # intended poses and example targets rounded to 1e-6 rad
    example_error_rad: float = 0.02  # the operator's error per joint when giving an example
    dropped_frames: int = 6
    occlusion_s: float = 1.0  # driving elbow and hand missing for this long
    pause_s: float = 1.6
    body: BodyModel = field(default_factory=BodyModel)
    placement: SensorPlacement = field(default_factory=SensorPlacement)
    swap_labels: bool = False  # write left_* data under right_* names (as some openni_tracker builds)
    prior_error: str = "constant"  # PRIOR_ERRORS: how the unnatural scenario's prior is wrong
    start_ns: int = START_NS


@dataclass(frozen=True)
class Motion:
    """The noise-free operator: per simulated frame (before any drop)."""

    hand: np.ndarray  # (F, 3) shoulder-centred body frame, metres
    swivel: np.ndarray  # (F,) rad
    angles: np.ndarray  # (F, 4) reported arm angles x (exact)
    example_frames: np.ndarray  # (E,) frame indices where examples are given
    pause: np.ndarray  # (F,) bool, the operator holds still
    far_left: np.ndarray  # (F,) bool, frames of a far-left reach


def simulate_session(config: RobotConfig, limits: np.ndarray, scenario: str = "unnatural", seed: int = 0,
                     options: SimulationOptions = SimulationOptions()) -> Session:
    """A simulated session for ``config`` (``limits`` ``(n, 2)`` of its arm joints)."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    if options.prior_error not in PRIOR_ERRORS:
        raise ValueError(f"prior_error must be one of {PRIOR_ERRORS}, got {options.prior_error!r}")
    if options.prior_error != "constant" and "unnatural" not in config.priors:
        raise ValueError(f"prior_error {options.prior_error!r} needs the config's unnatural prior (UP's deviation)")
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(7)]
    feasible = Feasibility.for_scenario(config, limits, scenario)
    motion = simulate_motion(feasible, scenario, options, rngs[0], rngs[1])
    positions = tracked_positions(config, motion, options, rngs[2], rngs[3], rngs[4])
    intended, targets = _intent(config, limits, motion, scenario, options, rngs[5])
    keep = _kept_frames(motion, options, rngs[6])
    frames = motion.angles.shape[0]
    times = options.start_ns + np.round(np.arange(frames) * (1e9 / options.rate_hz)).astype(np.int64)
    new_index = np.cumsum(keep) - 1
    examples = Examples(
        times_ns=times[motion.example_frames], frame_index=new_index[motion.example_frames].astype(np.int64),
        joint_names=tuple(config.arm_joints), targets=targets,
    )
    return Session(
        source=f"simulated {config.path.stem} {scenario} seed {seed}",
        times_ns=times[keep], joint_names=SKELETON_JOINTS, positions=positions[keep], examples=examples,
        intended=intended[keep], intended_joint_names=tuple(config.arm_joints), robot=config.path.stem,
        metadata=_metadata(config, scenario, seed, options),
    )


def tracked_positions(config: RobotConfig, motion: Motion, options: SimulationOptions, rng_sway: np.random.Generator,
                      rng_noise: np.random.Generator, rng_gap: np.random.Generator) -> np.ndarray:
    """``(F, J, 3)`` what the tracker reports: the swaying operator, noise, mm rounding, one gap."""
    t = np.arange(motion.angles.shape[0]) / options.rate_hz
    yaw, shift = _sway(t, rng_sway)
    positions = operator_skeleton(
        motion.angles, config.operator_arm, config.base_rotation, config.angle_offsets,
        options.body, options.placement, body_yaw=yaw, body_shift=shift,
    )
    frames_correlated = max(1, int(round(options.noise_correlation_s * options.rate_hz)))
    positions = positions + correlated_noise(rng_noise, positions.shape, options.tracker_noise_m, frames_correlated)
    positions = positions + rng_noise.normal(0.0, options.tracker_jitter_m, positions.shape)
    if options.position_decimals is not None:  # np.round divides by 10^d: short decimal reprs in JSON
        positions = np.round(positions, options.position_decimals)
    _occlude(positions, motion, config.operator_arm, options, rng_gap)
    if options.swap_labels:
        positions = positions[:, [SKELETON_JOINTS.index(_other_side(n)) for n in SKELETON_JOINTS]]
    return positions


def correlated_noise(rng: np.random.Generator, shape: tuple[int, ...], std: float, frames: int) -> np.ndarray:
    """Gaussian noise along axis 0 with standard deviation ``std``, correlated over about ``frames``.

    White noise smoothed twice by a moving average of ``frames`` (running sums, no loop over
    frames), then rescaled to ``std``.
    """
    if std <= 0:
        return np.zeros(shape)
    pad = 2 * frames
    noise = rng.normal(0.0, 1.0, (shape[0] + 2 * pad,) + tuple(shape[1:]))
    for _ in range(2):
        total = np.cumsum(noise, axis=0)
        noise = (total[frames:] - total[:-frames]) / frames
    noise = noise[: shape[0]]
    return noise * (std / max(float(np.std(noise)), 1e-12))


def _intent(config: RobotConfig, limits: np.ndarray, motion: Motion, scenario: str, options: SimulationOptions,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Intended pose per frame ``(F, n)`` and the example targets ``(E, n)`` (intent + human error)."""
    centre = _adaptation_centre(motion) if scenario == "natural" else None
    intended = intended_pose(config, motion.angles, centre)
    if scenario == "unnatural" and options.prior_error != "constant":
        intended = intended + prior_error_weight(motion.angles, options.prior_error)[:, None] * up_deviation(
            config, motion.angles)
    error = rng.normal(0.0, options.example_error_rad, (len(motion.example_frames), intended.shape[1]))
    targets = np.clip(intended[motion.example_frames] + error, limits[:, 0], limits[:, 1])
    if options.angle_decimals is not None:
        intended, targets = np.round(intended, options.angle_decimals), np.round(targets, options.angle_decimals)
    return intended, targets


def up_deviation(config: RobotConfig, angles: np.ndarray) -> np.ndarray:
    """``(F, n)`` UP(x) - NP(x): how the paper's unnatural prior differs from the intent (rad)."""
    natural, unnatural = natural_prior(config), config.priors["unnatural"]
    return angles @ (unnatural.matrix - natural.matrix).T + (unnatural.bias - natural.bias)


def prior_error_weight(angles: np.ndarray, prior_error: str) -> np.ndarray:
    """``(F,)`` in [0, 1]: how much of UP's deviation the operator wants at each true pose ``angles``
    ``(F, 4)``: a Gaussian bump of ``LOCAL_SIGMA`` about the median pose ("local"), or a ramp along the
    first arm angle from its 5th to its 95th percentile ("gain"); 1 everywhere for "constant"."""
    if prior_error == "local":
        centre = np.median(angles, axis=0)
        return np.exp(-0.5 * np.sum((angles - centre) ** 2, axis=1) / LOCAL_SIGMA**2)
    if prior_error == "gain":
        low, high = np.percentile(angles[:, 0], [5.0, 95.0])
        return np.clip((angles[:, 0] - low) / max(high - low, 1e-9), 0.0, 1.0)
    return np.ones(angles.shape[0])


def natural_prior(config: RobotConfig) -> PriorSpec:
    """The mapping the simulated operator intends: the config's ``natural`` prior, else its default."""
    return config.priors.get("natural", config.priors[config.default_prior])


def adaptation_delta(natural: PriorSpec) -> np.ndarray:
    """``(n,)`` robot-joint change of the far-left adaptation: the natural prior's gains times ``ADAPTATION``."""
    return natural.matrix @ np.asarray(ADAPTATION)


def intended_pose(config: RobotConfig, angles: np.ndarray, adaptation_centre: np.ndarray | None) -> np.ndarray:
    """``(F, n)`` robot pose the operator intends: NP(x), plus the far-left adaptation if centred."""
    natural = natural_prior(config)
    pose = angles @ natural.matrix.T + natural.bias
    if adaptation_centre is not None:
        bump = np.exp(-0.5 * np.sum((angles - adaptation_centre) ** 2, axis=1) / ADAPTATION_SIGMA**2)
        pose = pose + bump[:, None] * adaptation_delta(natural)
    return pose


# ----------------------------------------------------------------------------- motion


@dataclass(frozen=True)
class Feasibility:
    """What a simulated path must respect: the robot's limits for the arm angles and robot poses."""

    config: RobotConfig
    limits: np.ndarray  # (n, 2)
    poses: tuple[tuple[np.ndarray, np.ndarray], ...]  # (matrix (n, 4), bias (n,)): q = matrix x + bias

    @staticmethod
    def for_scenario(config: RobotConfig, limits: np.ndarray, scenario: str) -> "Feasibility":
        """Unnatural: NP (the intent) and UP (what the robot shows); natural: NP with the adaptation."""
        natural = natural_prior(config)
        poses = [(natural.matrix, natural.bias)]
        if scenario == "unnatural" and "unnatural" in config.priors:
            poses.append((config.priors["unnatural"].matrix, config.priors["unnatural"].bias))
        if scenario == "natural":
            poses.append((natural.matrix, natural.bias + adaptation_delta(natural)))
        return Feasibility(config, np.asarray(limits, float), tuple(poses))


def simulate_motion(feasible: Feasibility, scenario: str, options: SimulationOptions,
                    rng_path: np.random.Generator, rng_time: np.random.Generator) -> Motion:
    """Waypoints, minimum-jerk paths between them and pauses for examples (noise-free)."""
    n_examples = _example_count(scenario, options)
    budget = options.duration_s - n_examples * options.pause_s
    visits = _far_left_visits(scenario, n_examples, budget)  # [(start time, waypoints)], in order
    waypoints: list[bool] = []  # per waypoint: is it a far-left reach
    segments: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # hand, swivel, angles per frame
    home = REACH if scenario == "unnatural" else CENTRE
    hand, swivel = _start_pose(feasible, home, options.body, rng_path)
    previous: np.ndarray | None = None
    elapsed, far_left_due = 0.0, 0
    while elapsed < budget:  # loop over waypoints (tens), each segment vectorised over its frames
        if visits and elapsed >= visits[0][0]:
            far_left_due += visits.pop(0)[1]
        box = FAR_LEFT if far_left_due else home
        segment = _next_segment(feasible, hand, swivel, previous, box, options, rng_path, rng_time)
        if segment is None:  # no feasible move found from here: hold still a moment and retry
            frames = int(round(0.5 * options.rate_hz))
            still_hand, still_swivel = np.repeat(hand[None], frames, 0), np.full(frames, swivel)
            x = _feasible_angles(feasible, still_hand, still_swivel, previous, options.body)
            if x is None:
                raise RuntimeError("simulated operator stuck at an infeasible pose")  # a bug, not user input
            segment, box = (still_hand, still_swivel, x), home
        elif box is FAR_LEFT:
            far_left_due -= 1
        segments.append(segment)
        waypoints.append(box is FAR_LEFT)
        hand, swivel, previous = segment[0][-1], segment[1][-1], segment[2][-1]
        elapsed += len(segment[0]) / options.rate_hz
    return _assemble(segments, waypoints, scenario, n_examples, options)


def _random_target(box: Workspace, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    hand = np.array([rng.uniform(*box.forward), rng.uniform(*box.left), rng.uniform(*box.up)])
    return hand, float(rng.uniform(*box.swivel))


def _start_pose(feasible: Feasibility, box: Workspace, body: BodyModel, rng: np.random.Generator,
                tries: int = 500) -> tuple[np.ndarray, float]:
    """A first hand target in ``box`` whose arm angles are feasible."""
    for _ in range(tries):
        hand, swivel = _random_target(box, rng)
        if _reachable(hand, body) and _feasible_angles(feasible, hand[None], np.array([swivel]), None, body) is not None:
            return hand, swivel
    # A robot config, not a bug: its prior maps none of a standing operator's reachable poses into its
    # joint limits (seen with a Panda config, whose J4 is negative only), so there is no session to simulate.
    raise RetargetError(
        f"make-sample: robot {feasible.config.name!r}: none of {tries} reachable hand poses of the simulated "
        f"operator gives arm angles and prior poses within the robot's joint limits; simulated "
        "sessions need priors that map an operator's natural reach into the limits")


def _next_segment(feasible: Feasibility, hand: np.ndarray, swivel: float, previous: np.ndarray | None,
                  box: Workspace, options: SimulationOptions, rng_path: np.random.Generator,
                  rng_time: np.random.Generator, tries: int = 200
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A feasible minimum-jerk move (plus a short dwell) from ``hand`` to a new target, or None."""
    for _ in range(tries):
        goal, goal_swivel = _random_target(box, rng_path)
        distance = float(np.linalg.norm(goal - hand))
        if distance < 0.08 or not _reachable(goal, options.body):
            continue
        move_s = float(np.clip(0.8 + 3.0 * distance, 1.0, 3.0))
        dwell_s = float(rng_time.uniform(0.15, 0.5))
        s = _minimum_jerk(int(round(move_s * options.rate_hz)), int(round(dwell_s * options.rate_hz)))
        seg_hand = hand + s[:, None] * (goal - hand)
        seg_swivel = swivel + s * (goal_swivel - swivel)
        angles = _feasible_angles(feasible, seg_hand, seg_swivel, previous, options.body)
        if angles is not None:
            return seg_hand, seg_swivel, angles
    return None


def _minimum_jerk(move: int, dwell: int) -> np.ndarray:
    """Progress 0 -> 1 over ``move`` frames (10t^3 - 15t^4 + 6t^5), then held for ``dwell``; starts after 0."""
    t = np.arange(1, move + 1) / move
    return np.concatenate([10 * t**3 - 15 * t**4 + 6 * t**5, np.ones(dwell)])


def _reachable(hand: np.ndarray, body: BodyModel) -> bool:
    """The elbow stays bent enough (sin q4 well above the twist hold) and not folded shut."""
    reach = float(np.linalg.norm(hand))
    longest = np.sqrt(body.upper_arm**2 + body.forearm**2 + 2 * body.upper_arm * body.forearm * np.cos(0.45))
    return 0.24 <= reach <= longest


def arm_directions(hand: np.ndarray, swivel: np.ndarray, body: BodyModel) -> tuple[np.ndarray, np.ndarray]:
    """Upper-arm and forearm unit directions ``(F, 3)`` (body frame, right-arm terms) reaching ``hand``."""
    reach = np.linalg.norm(hand, axis=1)
    axis = hand / reach[:, None]
    along = (body.upper_arm**2 - body.forearm**2 + reach**2) / (2 * reach)
    radius = np.sqrt(np.maximum(body.upper_arm**2 - along**2, 0.0))
    down = np.array([0.0, 0.0, -1.0])
    lowest = down - (axis @ down)[:, None] * axis  # down, minus its part along the shoulder-hand axis
    lowest /= np.linalg.norm(lowest, axis=1)[:, None]
    sideways = np.cross(axis, lowest)  # for a forward reach this points left: outward is -sideways
    elbow = along[:, None] * axis + radius[:, None] * (np.cos(swivel)[:, None] * lowest - np.sin(swivel)[:, None] * sideways)
    forearm = hand - elbow
    return elbow / body.upper_arm, forearm / np.linalg.norm(forearm, axis=1)[:, None]


def _feasible_angles(feasible: Feasibility, hand: np.ndarray, swivel: np.ndarray, previous: np.ndarray | None,
                     body: BodyModel) -> np.ndarray | None:
    """Exact arm angles of a path, or None if it leaves the limits, nears a hold or flips branch."""
    config, limits = feasible.config, feasible.limits
    u, v = arm_directions(hand, swivel, body)  # right-arm terms, as the decomposition sees a left arm too
    result = angles_from_directions(u, v, None, config.base_rotation, config.angle_offsets, limits, previous)
    x = result.values
    raw = x - config.angle_offsets
    clear_of_holds = (np.abs(np.sin(raw[:, 1])) > SHOULDER_EXACT + 0.05) & (np.sin(raw[:, 3]) > ELBOW_EXACT + 0.05)
    inside = ((x >= limits[:4, 0] + LIMIT_MARGIN) & (x <= limits[:4, 1] - LIMIT_MARGIN)).all(axis=1)
    for matrix, bias in feasible.poses:
        robot = x @ matrix.T + bias
        inside &= ((robot >= limits[:, 0]) & (robot <= limits[:, 1])).all(axis=1)
    path = x if previous is None else np.vstack([previous, x])
    steps = np.abs(np.diff(path, axis=0)).max() if len(path) > 1 else 0.0
    if result.outside_limits.any() or not clear_of_holds.all() or not np.all(inside) or steps > 0.12:
        return None
    return x


def _assemble(segments: list, waypoints: list[bool], scenario: str, n_examples: int, options: SimulationOptions) -> Motion:
    """Concatenate segments, choose the example waypoints and insert a pause at each."""
    far = np.array(waypoints, dtype=bool)
    candidates = np.flatnonzero(far) if scenario == "natural" else np.arange(len(waypoints))
    chosen = _spread([segments[i][2][-1] for i in candidates], n_examples)
    example_waypoints = set(candidates[chosen].tolist())
    pause = int(round(options.pause_s * options.rate_hz))
    hands, swivels, angles, pauses, lefts, example_frames = [], [], [], [], [], []
    count = 0
    for i, (seg_hand, seg_swivel, seg_angles) in enumerate(segments):
        reps = np.r_[np.ones(len(seg_hand) - 1, int), pause + 1 if i in example_waypoints else 1]
        hands.append(np.repeat(seg_hand, reps, axis=0))
        swivels.append(np.repeat(seg_swivel, reps))
        angles.append(np.repeat(seg_angles, reps, axis=0))
        held = np.zeros(int(reps.sum()), bool)
        if i in example_waypoints:
            held[-pause - 1:] = True
            example_frames.append(count + len(held) - 1 - pause // 2)
        pauses.append(held)
        lefts.append(np.full(int(reps.sum()), waypoints[i]))
        count += int(reps.sum())
    return Motion(
        hand=np.vstack(hands), swivel=np.concatenate(swivels), angles=np.vstack(angles),
        example_frames=np.array(example_frames, dtype=np.int64), pause=np.concatenate(pauses),
        far_left=np.concatenate(lefts),
    )


def _spread(points: list[np.ndarray], count: int) -> np.ndarray:
    """Indices of ``count`` points by farthest-point sampling (deterministic, starts at the first)."""
    points_arr = np.asarray(points)
    count = min(count, len(points_arr))
    chosen = [0]
    distance = np.linalg.norm(points_arr - points_arr[0], axis=1)
    while len(chosen) < count:  # loop over examples (about 11), not frames
        nxt = int(np.argmax(distance))
        chosen.append(nxt)
        distance = np.minimum(distance, np.linalg.norm(points_arr - points_arr[nxt], axis=1))
    return np.array(sorted(chosen), dtype=int)


def _example_count(scenario: str, options: SimulationOptions) -> int:
    if options.examples is not None:
        return int(options.examples)
    wanted = 11 if scenario == "unnatural" else 4
    return int(max(2, min(wanted, options.duration_s // 10)))


def _far_left_visits(scenario: str, n_examples: int, budget: float) -> list[tuple[float, int]]:
    """Far-left reaches of the natural scenario: two visits, a third and two thirds through."""
    if scenario != "natural":
        return []
    first = (n_examples + 1) // 2
    return [(budget / 3, max(first, 1)), (2 * budget / 3, max(n_examples - first, 1))]


def _adaptation_centre(motion: Motion) -> np.ndarray:
    return motion.angles[motion.far_left & motion.pause].mean(axis=0) if (motion.far_left & motion.pause).any() \
        else motion.angles[motion.far_left].mean(axis=0)


# ----------------------------------------------------------------------------- body and tracker


def _sway(t: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Slow body yaw (rad) and torso shift (m): sums of two low-frequency sinusoids each."""
    phase = rng.uniform(0, 2 * np.pi, size=(4, 2))
    freq = np.array([0.03, 0.11])

    def wave(amplitude: float, row: int) -> np.ndarray:
        return amplitude * np.sum(np.sin(2 * np.pi * freq[None, :] * t[:, None] + phase[row]), axis=1) / 2

    yaw = wave(0.06, 0)
    shift = np.column_stack([wave(0.015, 1), wave(0.015, 2), wave(0.005, 3)])
    return yaw, shift


def _occlude(positions: np.ndarray, motion: Motion, arm: str, options: SimulationOptions,
             rng: np.random.Generator) -> None:
    """One stretch of missing driving elbow and hand, while the operator moves (not near an example)."""
    length = int(round(options.occlusion_s * options.rate_hz))
    if length <= 0:
        return
    busy = np.convolve(motion.pause.astype(float), np.ones(2 * length + 1), mode="same") > 0
    starts = np.flatnonzero(~busy[: len(busy) - length])
    starts = starts[(starts > length) & np.all([~busy[starts + k] for k in (0, length - 1)], axis=0)]
    if starts.size == 0:
        return
    start = int(starts[rng.integers(starts.size)])
    for part in ("elbow", "hand"):
        positions[start:start + length, SKELETON_JOINTS.index(f"{arm}_{part}")] = np.nan


def _kept_frames(motion: Motion, options: SimulationOptions, rng: np.random.Generator) -> np.ndarray:
    """Mask of frames that reach the log: a few random single frames are dropped (never examples)."""
    frames = motion.angles.shape[0]
    keep = np.ones(frames, bool)
    allowed = np.flatnonzero(~motion.pause)
    allowed = allowed[(allowed > 0) & (allowed < frames - 1)]
    if options.dropped_frames and allowed.size:
        keep[rng.choice(allowed, size=min(options.dropped_frames, allowed.size), replace=False)] = False
    keep[motion.example_frames] = True
    return keep


def _other_side(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[5:]
    if name.startswith("right_"):
        return "left_" + name[6:]
    return name


def _metadata(config: RobotConfig, scenario: str, seed: int, options: SimulationOptions) -> dict[str, str]:
    from . import __version__

    operator_prior = "unnatural" if scenario == "unnatural" else "natural"
    intended = "natural prior" if scenario == "unnatural" else "natural prior + far-left task adaptation"
    extra = {}
    if scenario == "unnatural" and options.prior_error != "constant":  # the default's bytes stay as they were
        operator_prior = "natural"
        intended = ("natural prior + UP's deviation near the median pose (Gaussian, sigma "
                    f"{LOCAL_SIGMA:g} rad)" if options.prior_error == "local" else
                    "natural prior + UP's deviation in proportion to the first arm angle (5th-95th percentile ramp)")
        extra = {"prior_error": options.prior_error}
    return {**extra,
        "simulated": "true",
        "scenario": scenario,
        "seed": str(seed),
        "operator_prior": operator_prior,
        "intended_mapping": intended,
        "duration_s": f"{options.duration_s:g}",
        "labels_swapped": str(options.swap_labels).lower(),
        "generator": f"retarget {__version__} make-sample",
        "config": config.path.stem,
        "config_sha256": config.sha256,
    }


# ----------------------------------------------------------------------------- a population of operators


@dataclass(frozen=True)
class OperatorTraits:
    """One simulated operator of a corpus (``make-sample --operators N``), drawn with the study's
    operator model (``study.draw_operators``: seed, index -> traits) and mapped onto the session
    simulator: its proprioceptive bias sets the error of its examples, its patience how many it gives.

    - ``example_error_rad``: per-joint standard deviation of the example error (rad), the RMS of the
      study operator's constant bias over the four arm angles (0.02-0.10 rad ranges of ``bias_sd``);
    - ``patience``: ``study.Operator.patience``, one example per 6 s of its time budget (10-25);
    - ``leniency``: joint error it accepts (rad), recorded in the log's metadata.
    """

    index: int
    example_error_rad: float
    patience: int
    leniency: float

    @property
    def name(self) -> str:
        return f"op{self.index:02d}"

    def options(self, scenario: str, duration_s: float) -> SimulationOptions:
        """Simulation options of this operator's session of ``scenario`` (more examples from a more
        patient operator; the natural scenario's far-left adaptation needs a quarter as many)."""
        if scenario == "unnatural":
            examples = int(max(2, min(self.patience, duration_s // 6)))
        else:
            examples = int(max(2, min(self.patience // 4, duration_s // 10)))
        return SimulationOptions(duration_s=duration_s, examples=examples,
                                 example_error_rad=round(self.example_error_rad, 6))

    def metadata(self) -> dict[str, str]:
        return {"operator": self.name, "operator_example_error_rad": f"{self.example_error_rad:.6f}",
                "operator_patience": str(self.patience), "operator_leniency": f"{self.leniency:.6f}"}


def operator_traits(n: int, seed: int) -> tuple[OperatorTraits, ...]:
    """``n`` operators whose traits depend only on ``(seed, index)`` (the study's population)."""
    from .study import StudyParameters, draw_operators

    return tuple(OperatorTraits(op.index, float(np.sqrt(np.mean(op.bias ** 2))), int(op.patience), float(op.leniency))
                 for op in draw_operators(n, seed, StudyParameters()))
