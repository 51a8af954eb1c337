"""The robot trajectory that `retarget export` writes: resampled, within every limit, flagged (numpy, ruckig).

Input is replay's commanded trajectory (``replay.Trajectory``: gaps held, clamped to the URDF's
position limits) on the session's frames ``times_ns`` ``(F,)`` int64 nanoseconds, with the operator's
arm angles ``X`` ``(F, 4)`` radians (NaN in gaps). Output is a ``Track``: ``S`` samples at
``times_ns`` ``(S,)``, robot joints ``positions`` ``(S, n)`` radians in config (URDF) joint order, and
per-sample flags. Three steps, in this order:

1. **Resampling** (only with a rate): samples at ``t0 + round(k * 1e9 / rate)`` ns up to the last
   frame. Between two tracked frames the value is a piecewise cubic Hermite through every frame
   with PCHIP's shape-preserving derivatives (Fritsch-Carlson, as ``scipy.interpolate.PchipInterpolator``;
   one-sided at the ends of a tracked run): it passes through every frame exactly and never leaves
   the range of the two frames around it, so position limits still hold. Across a tracking gap
   nothing is interpolated: the held pose is kept (zero-order hold) up to the frame where tracking
   resumes, and those samples are flagged ``held``. Without a rate the samples are the frames.
2. **Limits**: per joint, speed ``vmax`` (the smaller of the URDF's ``<limit velocity>`` and the
   config's ``max_joint_speed``) and acceleration ``amax`` (the config's ``max_joint_acceleration``;
   not limited when unset). Where the commanded samples ask for more, each joint follows the command
   through Ruckig's time-optimal trajectory generation (infinite jerk: acceleration-limited; also
   infinite acceleration when ``amax`` is unset: speed-limited), replanned at every sample toward the
   next commanded sample: it moves as fast as the limits allow toward the command and rejoins it
   exactly once the command is within reach again. The samples keep their times, none is dropped,
   and a joint that differs from the command at a sample is flagged ``retimed`` there (the robot
   lags the command). Where the command is within limits, the output *is* the command, bit for bit.
   Guarantee: the finite-difference speeds ``diff(q) / diff(t)`` and accelerations (differences of
   those over the midpoint times, as ``replay.joint_rates``) are within the bounds at every sample,
   because each is a weighted mean of the continuous trajectory's speed or acceleration.
3. **Position check**: the filter can overshoot a commanded pose that sits on a position limit;
   any such sample is clamped again and counted (``Report.position_excess_after`` says by how much
   it had gone past, before that clamp).

``Report`` holds what was clamped, held and re-timed, with the worst excesses before and after.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import RetargetError
from ..replay import hold_gaps, joint_rates

#: Relative slack on the limits when deciding what violates them (float round-off of a finite difference).
RELATIVE_SLACK = 1e-9
#: A filtered joint counts as back on the command when within this (rad) at two consecutive samples.
REJOIN_TOLERANCE = 1e-12


@dataclass(frozen=True)
class Limits:
    """Per-joint bounds ``(n,)``: ``position`` ``(n, 2)`` rad, ``velocity`` rad/s, ``acceleration``
    rad/s^2 (``inf``: not limited); ``sources`` says where each kind came from, for the report."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    sources: dict[str, str] = field(default_factory=dict)


def robot_limits(config, position_limits: np.ndarray) -> Limits:
    """The bounds of ``config``'s arm: URDF position and velocity limits, the config's speed and acceleration."""
    from ..robot import joint_velocity_limits

    urdf_speed = joint_velocity_limits(config)
    velocity = np.minimum(urdf_speed, config.max_joint_speed)
    n = len(config.arm_joints)
    accel = config.max_joint_acceleration
    acceleration = np.full(n, np.inf if accel is None else float(accel))
    speed_source = ("the smaller of the URDF's <limit velocity> and limits.max_joint_speed "
                    f"({config.max_joint_speed:g} rad/s)") if np.isfinite(urdf_speed).any() else \
        f"limits.max_joint_speed ({config.max_joint_speed:g} rad/s; the URDF gives none)"
    accel_source = (f"limits.max_joint_acceleration ({accel:g} rad/s^2)" if accel is not None
                    else "not limited (set limits.max_joint_acceleration in the robot config)")
    return Limits(np.asarray(position_limits, dtype=float), velocity, acceleration,
                  {"position": "URDF <limit lower/upper>", "velocity": speed_source, "acceleration": accel_source})


# ----------------------------------------------------------------------------- resampling


@dataclass(frozen=True)
class Resampled:
    """Samples ``(S,)`` before the limits: ``times_ns``, ``commanded`` ``(S, n)``, ``observation``
    ``(S, 4)``, ``held`` ``(S,)``, ``clamped`` ``(S, n)``, ``frame`` ``(S,)`` the session frame at or
    before each sample, ``exact`` ``(S,)`` whether the sample falls on that frame."""

    times_ns: np.ndarray
    commanded: np.ndarray
    observation: np.ndarray
    held: np.ndarray
    clamped: np.ndarray
    frame: np.ndarray
    exact: np.ndarray


def sample_times(times_ns: np.ndarray, rate_hz: float | None) -> np.ndarray:
    """The sample times: the frames themselves, or ``t0 + round(k * 1e9 / rate)`` ns up to the last frame."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if rate_hz is None:
        return times_ns.copy()
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise RetargetError(f"--rate {rate_hz:g}: give a positive rate in Hz")
    span = int(times_ns[-1] - times_ns[0])
    count = int(np.floor(span * rate_hz / 1e9 + 1e-9)) + 1
    if count > 50_000_000:
        raise RetargetError(f"--rate {rate_hz:g}: {count} samples over {span * 1e-9:.1f} s is too many")
    return times_ns[0] + np.round(np.arange(count) * (1e9 / rate_hz)).astype(np.int64)


def resample(times_ns: np.ndarray, commanded: np.ndarray, valid: np.ndarray, clamped: np.ndarray,
             X: np.ndarray, rate_hz: float | None) -> Resampled:
    """Step 1 of the module docstring; ``commanded`` ``(F, n)`` is replay's (held, clamped)."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    valid = np.asarray(valid, dtype=bool)
    X_held = hold_gaps(X)[0] if np.isfinite(X).all(axis=1).any() else np.zeros_like(X)
    samples = sample_times(times_ns, rate_hz)
    frame = np.clip(np.searchsorted(times_ns, samples, side="right") - 1, 0, len(times_ns) - 1)
    exact = samples == times_ns[frame]
    nxt = np.minimum(frame + 1, len(times_ns) - 1)
    tracked_interval = valid[frame] & valid[nxt]
    held = ~np.where(exact, valid[frame], tracked_interval)
    if rate_hz is None or times_ns.shape[0] < 2:  # one frame: its one sample is the frame itself
        return Resampled(samples, commanded[frame], X_held[frame], held, clamped[frame], frame, exact)
    t = (times_ns - times_ns[0]) * 1e-9
    ts = (samples - times_ns[0]) * 1e-9
    tracked = valid[:-1] & valid[1:]
    values = np.concatenate([commanded, X_held], axis=1)
    interpolated = _hermite(t, values, tracked, frame, ts)
    use = exact | ~tracked_interval  # on a frame, or across a gap: the frame's own (held) value
    interpolated[use] = values[frame[use]]
    n = commanded.shape[1]
    moving = ~exact & tracked_interval
    sample_clamped = clamped[frame] | (moving[:, None] & clamped[nxt])
    return Resampled(samples, interpolated[:, :n], interpolated[:, n:], held, sample_clamped, frame, exact)


def _hermite(t: np.ndarray, y: np.ndarray, tracked: np.ndarray, frame: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation ``(S, m)`` with PCHIP derivatives computed within tracked runs."""
    h = np.diff(t)
    delta = np.diff(y, axis=0) / h[:, None]  # (F-1, m)
    F = y.shape[0]
    d = np.zeros_like(y)
    left = np.zeros(F, dtype=bool)
    right = np.zeros(F, dtype=bool)
    left[1:] = tracked  # the interval before the frame is tracked
    right[:-1] = tracked  # the interval after it is
    both = left & right
    inner = np.flatnonzero(both)
    if inner.size:
        d0, d1 = delta[inner - 1], delta[inner]
        h0, h1 = h[inner - 1][:, None], h[inner][:, None]
        w1, w2 = 2 * h1 + h0, h1 + 2 * h0
        same = (np.sign(d0) * np.sign(d1)) > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            mean = (w1 + w2) / (w1 / d0 + w2 / d1)
        d[inner] = np.where(same, mean, 0.0)
    only_left = np.flatnonzero(left & ~right)
    d[only_left] = delta[only_left - 1]
    only_right = np.flatnonzero(right & ~left)
    d[only_right] = delta[only_right]
    k = np.minimum(frame, F - 2)
    hk = h[k][:, None]
    s = ((ts - t[k]) / h[k])[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * y[k] + h10 * hk * d[k] + h01 * y[k + 1] + h11 * hk * d[k + 1]


# ----------------------------------------------------------------------------- limits


def violations(q: np.ndarray, t: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """Sorted indices ``k`` where step ``k`` (sample ``k`` to ``k+1``) is faster than ``vmax`` or
    acceleration row ``k`` (steps ``k`` and ``k+1``) exceeds ``amax``, for one joint ``q`` ``(S,)``."""
    speed = np.diff(q) / np.diff(t)
    bad = np.abs(speed) > vmax * (1 + RELATIVE_SLACK)
    if np.isfinite(amax) and q.shape[0] > 2:
        mid = 0.5 * (t[1:] + t[:-1])
        accel = np.diff(speed) / np.diff(mid)
        bad[:-1] |= np.abs(accel) > amax * (1 + RELATIVE_SLACK)
    return np.flatnonzero(bad)


def follow_within_limits(t: np.ndarray, q: np.ndarray, vmax: float, amax: float) -> np.ndarray:
    """Step 2 of the module docstring for one joint: ``q`` ``(S,)`` commanded at ``t`` ``(S,)`` seconds;
    returns the followed positions ``(S,)`` (``q`` itself where nothing violates).

    The follower starts at the first violating index ``s`` from the output's own state there (its
    position, the speed of the step into it, zero acceleration), and hands back to the command at a
    sample ``e`` once it is on the command at ``e - 1`` and ``e`` and index ``e - 1`` violates nothing:
    from there on the steps and accelerations are the command's own, which are within the bounds.
    """
    bad = violations(q, t, vmax, amax)
    out = q.astype(float, copy=True)
    if bad.size == 0:
        return out
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg, inp, plan = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.max_velocity = [float(vmax)]
    inp.max_acceleration = [float(amax)]
    inp.max_jerk = [float("inf")]
    inp.target_acceleration = [0.0]
    is_bad = np.zeros(q.shape[0], dtype=bool)
    is_bad[bad] = True
    h, command, speeds = np.diff(t).tolist(), q.tolist(), _target_speeds(q, t, vmax, np.isfinite(amax)).tolist()
    flags, followed = is_bad.tolist(), out.tolist()
    ok = (Result.Working, Result.Finished)
    S, tolerance, pointer = q.shape[0], REJOIN_TOLERANCE, 0
    while True:
        index = int(np.searchsorted(bad, pointer))
        if index == bad.size:
            return np.asarray(followed)
        s = int(bad[index])
        p = followed[s]
        v = 0.0 if s == 0 else min(max((followed[s] - followed[s - 1]) / h[s - 1], -vmax), vmax)
        a = 0.0
        pointer = S
        for k in range(s, S - 1):  # only over the samples being followed, not the whole session
            inp.current_position, inp.current_velocity, inp.current_acceleration = [p], [v], [a]
            inp.target_position, inp.target_velocity = [command[k + 1]], [speeds[k + 1]]
            inp.minimum_duration = h[k]
            result = otg.calculate(inp, plan)
            if result not in ok:
                raise RetargetError(f"export: Ruckig could not plan sample {k} ({result}); limits {vmax:g} rad/s, "
                                    f"{amax:g} rad/s^2")
            (p,), (v,), (a,) = plan.at_time(h[k])
            followed[k + 1] = p
            if (k > s and abs(p - command[k + 1]) <= tolerance and abs(followed[k] - command[k]) <= tolerance
                    and not flags[k]):
                followed[k], followed[k + 1] = command[k], command[k + 1]
                pointer = k + 1
                break


def _target_speeds(q: np.ndarray, t: np.ndarray, vmax: float, second_order: bool) -> np.ndarray:
    """The speed to arrive at each commanded sample with: the command's central difference; beside
    a step faster than ``vmax`` (a jump has no speed to match) the other side's step alone, 0 between
    two such steps and at the ends; clipped to ``vmax``. All 0 for a speed-only follower."""
    speeds = np.zeros_like(q, dtype=float)
    if not second_order or q.shape[0] < 3:
        return speeds
    step = np.diff(q) / np.diff(t)  # (S-1,)
    fast = np.abs(step) > vmax
    before, after = step[:-1], step[1:]  # the steps into and out of samples 1..S-2
    fast_before, fast_after = fast[:-1], fast[1:]
    central = (q[2:] - q[:-2]) / (t[2:] - t[:-2])
    inner = np.where(fast_before, np.where(fast_after, 0.0, after), np.where(fast_after, before, central))
    speeds[1:-1] = inner
    return np.clip(speeds, -vmax, vmax)


# ----------------------------------------------------------------------------- the track


@dataclass(frozen=True)
class Worst:
    """The worst value of a quantity: ``value``, its ``ratio`` to the bound (None: not bounded), the
    joint and the time (s from the first sample)."""

    value: float
    ratio: float | None
    joint: str
    time_s: float

    def describe(self, unit: str) -> str:
        if self.joint == "-":
            return "-"
        ratio = "" if self.ratio is None else f" ({self.ratio:.2f}x the limit)"
        return f"{self.value:.3g} {unit}{ratio} {self.joint} @ {self.time_s:.2f} s"


@dataclass(frozen=True)
class Report:
    """What export did to the commanded trajectory (``as_dict`` for JSON and file metadata)."""

    samples: int
    duration_s: float
    rate_hz: float | None
    interpolation: str
    clamped_samples: int
    clamped_joints: dict[str, int]
    position_excess_before: float  # rad: how far the function asked beyond a position limit (at the frames)
    position_excess_after: float  # rad: how far the followed output went beyond one, before its re-clamp
    held_samples: int
    gaps: int
    retimed_samples: int
    retimed_joints: dict[str, int]
    max_lag: Worst  # the largest |output - command|, rad
    speed_before: Worst
    speed_after: Worst
    accel_before: Worst
    accel_after: Worst
    limits: dict[str, object]

    def as_dict(self) -> dict[str, object]:
        out = dict(vars(self))
        for key in ("max_lag", "speed_before", "speed_after", "accel_before", "accel_after"):
            out[key] = vars(getattr(self, key))
        return out


@dataclass(frozen=True)
class Track:
    """One episode of export: see the module docstring. ``commanded`` ``(S, n)`` is the command
    before the limits (equal to replay's commanded trajectory at the frames); ``positions`` ``(S, n)``
    what the robot is sent; ``observation`` ``(S, 4)`` the operator's arm angles (held in gaps);
    ``clamped``/``retimed`` ``(S, n)`` and ``held`` ``(S,)`` bool flags; ``frame`` ``(S,)`` the session
    frame at or before each sample."""

    name: str
    times_ns: np.ndarray
    joint_names: tuple[str, ...]
    positions: np.ndarray
    commanded: np.ndarray
    observation: np.ndarray
    clamped: np.ndarray
    held: np.ndarray
    retimed: np.ndarray
    frame: np.ndarray
    report: Report


def build_track(name: str, times_ns: np.ndarray, trajectory, X: np.ndarray, joint_names: Sequence[str],
                limits: Limits, rate_hz: float | None) -> Track:
    """Resample, follow within limits and report one of replay's trajectories (``replay.Trajectory``)."""
    joint_names = tuple(joint_names)
    sampled = resample(times_ns, trajectory.commanded, trajectory.valid, trajectory.clamped, X, rate_hz)
    t = (sampled.times_ns - sampled.times_ns[0]) * 1e-9
    if t.shape[0] > 1 and np.any(np.diff(t) <= 0):
        raise RetargetError(f"{name}: sample times are not increasing (rate too high for nanosecond times)")
    followed = np.empty_like(sampled.commanded)
    for j in range(len(joint_names)):  # a loop over joints; each follows its own bounds
        followed[:, j] = follow_within_limits(t, sampled.commanded[:, j], limits.velocity[j], limits.acceleration[j])
    lower, upper = limits.position[:, 0], limits.position[:, 1]
    excess_after = float(np.max(np.maximum(followed - upper, lower - followed), initial=0.0))
    positions = np.clip(followed, lower, upper)
    retimed = positions != sampled.commanded
    report = _report(sampled, positions, trajectory, t, joint_names, limits, rate_hz, excess_after, retimed)
    return Track(name, sampled.times_ns, joint_names, positions, sampled.commanded, sampled.observation,
                 sampled.clamped, sampled.held, retimed, sampled.frame, report)


def _worst(values: np.ndarray, bound: np.ndarray, joint_names: Sequence[str], t: np.ndarray) -> Worst:
    """The entry of ``values`` ``(K, n)`` largest against its joint's ``bound`` ``(n,)`` (or largest,
    when no joint is bounded); row ``k`` is reported at ``t[k + 1]``."""
    if values.size == 0:
        return Worst(0.0, None, "-", 0.0)
    magnitude = np.abs(values)
    bounded = np.isfinite(bound)
    key = magnitude / np.where(bounded, bound, 1.0) if bounded.all() else magnitude
    row, col = divmod(int(np.argmax(key)), values.shape[1])
    ratio = float(magnitude[row, col] / bound[col]) if bounded[col] else None
    return Worst(float(magnitude[row, col]), ratio, joint_names[col], float(t[min(row + 1, len(t) - 1)]))


def _report(sampled: Resampled, positions: np.ndarray, trajectory, t: np.ndarray, joint_names: tuple[str, ...],
            limits: Limits, rate_hz: float | None, excess_after: float, retimed: np.ndarray) -> Report:
    from ..replay import runs

    full_t = sampled.times_ns
    v_before, a_before = joint_rates(sampled.commanded, full_t)
    v_after, a_after = joint_rates(positions, full_t)
    raw = trajectory.raw
    lower, upper = limits.position[:, 0], limits.position[:, 1]
    with np.errstate(invalid="ignore"):
        excess_before = float(np.nanmax(np.maximum(raw - upper, lower - raw), initial=0.0))
    lag = positions - sampled.commanded
    starts, _ = runs(sampled.held)
    return Report(
        samples=int(positions.shape[0]),
        duration_s=float(t[-1]) if t.size else 0.0,
        rate_hz=rate_hz,
        interpolation="none (the session's frames)" if rate_hz is None else
        "PCHIP cubic Hermite between tracked frames; zero-order hold across tracking gaps",
        clamped_samples=int(sampled.clamped.any(axis=1).sum()),
        clamped_joints={j: int(c) for j, c in zip(joint_names, sampled.clamped.sum(axis=0)) if c},
        position_excess_before=max(excess_before, 0.0),
        position_excess_after=max(excess_after, 0.0),
        held_samples=int(sampled.held.sum()),
        gaps=int(starts.size),
        retimed_samples=int(retimed.any(axis=1).sum()),
        retimed_joints={j: int(c) for j, c in zip(joint_names, retimed.sum(axis=0)) if c},
        max_lag=_worst(lag, np.full(len(joint_names), np.inf), joint_names, np.concatenate([[0.0], t])),
        speed_before=_worst(v_before, limits.velocity, joint_names, t),
        speed_after=_worst(v_after, limits.velocity, joint_names, t),
        accel_before=_worst(a_before, limits.acceleration, joint_names, t),
        accel_after=_worst(a_after, limits.acceleration, joint_names, t),
        limits={"velocity": dict(zip(joint_names, limits.velocity.tolist())),
                "acceleration": dict(zip(joint_names, [None if not np.isfinite(a) else a for a in limits.acceleration.tolist()])),
                "position": {j: list(b) for j, b in zip(joint_names, limits.position.tolist())},
                "sources": dict(limits.sources)},
    )
