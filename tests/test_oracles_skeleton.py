"""Arm-angle branch choice near a joint limit with tracker noise (issue 14).

The arm directions are built in the test from CONVENTIONS section 3's definition,
``a = Rz(q1) Ry(q2) e_z``, ``b = Rz(q1) Ry(q2) Rz(q3) Ry(q4) e_z``, with explicit rotation
matrices; the decomposition must give the generating angles back on the branch the operator is in,
even while noise carries J3 a little past its limit (the twin branch ``(q1 + pi, -q2, q3 - pi)`` is
then inside the limits, and switching to it would flip J1 and J3 by pi).
"""

from __future__ import annotations

import numpy as np

from retarget_cli.skeleton import angles_from_directions

# HERB's limits for J1..J4 (CONVENTIONS section 2: J1 carries HERB's +pi offset).
LIMITS = np.array([[0.5416, 5.7416], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1]])


def rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def ry(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def directions(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ez = np.array([0.0, 0.0, 1.0])
    a = np.array([rz(q1) @ ry(q2) @ ez for q1, q2, _, _ in angles])
    b = np.array([rz(q1) @ ry(q2) @ rz(q3) @ ry(q4) @ ez for q1, q2, q3, q4 in angles])
    return a, b


def _noisy_twist_near_its_limit(seed: int, frames: int = 240) -> np.ndarray:
    """Shoulder and elbow still; the twist J3 ramps from 0 to 2.78 rad, then hovers there with
    tracker noise (+-0.05 rad) that crosses J3's 2.8 limit by up to 0.03 rad in many frames."""
    rng = np.random.default_rng(seed)
    q3 = np.concatenate([np.linspace(0.0, 2.78, 60), 2.78 + rng.uniform(-0.05, 0.05, frames - 60)])
    return np.column_stack([np.full(frames, 2.0), np.full(frames, 0.8), q3, np.full(frames, 1.2)])


def test_tracker_noise_past_a_limit_does_not_flip_j1_and_j3_by_pi() -> None:
    for seed in range(3):
        truth = _noisy_twist_near_its_limit(seed)
        assert (truth[:, 2] > 2.8).sum() > 20  # the noise really crosses the limit
        a, b = directions(truth)
        result = angles_from_directions(a, b, limits=LIMITS)
        # The operator's branch throughout: q1 = 2.0, q2 = 0.8 (the twin would be q1 = 5.14, q2 = -0.8, q3 - pi).
        np.testing.assert_allclose(result.values, truth, atol=1e-9)
        # The excess is reported, frame by frame, rather than hidden by a branch switch.
        np.testing.assert_array_equal(result.outside_limits, truth[:, 2] > 2.8 + 1e-9)
        assert np.abs(np.diff(result.values[:, 0])).max() < 1e-9


def test_a_real_excursion_beyond_the_margin_does_switch_branch() -> None:
    """The hysteresis is a margin, not a lock: J3 driven 0.4 rad past its limit takes the twin
    branch, which is inside the limits (q1 + pi, -q2, q3 - pi)."""
    q3 = np.concatenate([np.linspace(0.0, 2.78, 60), np.linspace(2.78, 3.2, 40)])
    truth = np.column_stack([np.full(100, 2.0), np.full(100, 0.8), q3, np.full(100, 1.2)])
    a, b = directions(truth)
    result = angles_from_directions(a, b, limits=LIMITS)
    end = result.values[-1]
    np.testing.assert_allclose(end, [2.0 + np.pi, -0.8, 3.2 - 2 * np.pi + np.pi, 1.2], atol=1e-9)
    assert not result.outside_limits[-1]
    np.testing.assert_allclose(result.values[:60], truth[:60], atol=1e-9)


def test_a_shoulder_never_out_of_its_singularity_holds_j1_at_the_centre_of_j1s_limits() -> None:
    """The skeleton module's docstring (singularities): with q2 = 0 (upper arm along the J1 axis) in every frame, q1
    has no well-observed value and is held at the centre of J1's limits (modulo pi: the branch may
    add pi); J2's limits, whose centre is elsewhere, must play no part."""
    limits = np.array([[0.5, 2.5], [-2.0, 0.0], [-2.8, 2.8], [-0.9, 3.1]])  # centres 1.5 (J1), -1.0 (J2)
    angles = np.column_stack([np.zeros(20), np.zeros(20), np.linspace(-0.5, 0.5, 20), np.full(20, 1.2)])
    a, b = directions(angles)
    result = angles_from_directions(a, b, limits=limits)
    q1 = result.values[:, 0]
    assert np.allclose(np.mod(q1, np.pi), 1.5, atol=1e-9)
    assert np.allclose(np.abs(result.values[:, 1]), 0.0, atol=1e-9)
