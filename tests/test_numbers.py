"""Numbers from files (``retarget_cli.numbers``): times, windows, positions and targets are checked
once into int64/float64 with a named one-line error, and none reaches numpy unchecked.

Each case is a file a hostile or careless user could write (issue 20): a config window of 1e308 ms,
an examples file at t = 1e10 s or int64-max s, targets of 1e300 rad, skeleton coordinates of 1e308 m.
The expected outcomes are stated by hand (a skip naming the example, an error naming the key).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from retarget_cli.config import load_robot_config
from retarget_cli.errors import RetargetError
from retarget_cli.logs.examples_file import merge_examples, read_examples_file
from retarget_cli.logs.reader import read_session
from retarget_cli.logs.writer import write_session
from retarget_cli.numbers import (INT64_MAX, MAX_ANGLE_RAD, NumberError, finite_float, ms_to_ns, seconds_to_ns)
from retarget_cli.session import SKELETON_JOINTS, Examples, Session
from retarget_cli.skeleton import operator_skeleton

HERB = load_robot_config("herb")
T0 = 1_000_000_000


def _session(frames: int = 90) -> Session:
    t = np.arange(frames) / 30.0
    X = np.stack([np.pi + 0.3 * np.sin(t), 0.7 + 0.2 * np.sin(0.5 * t), 0.1 * np.sin(t), 1.0 + 0.2 * np.cos(t)], axis=1)
    positions = operator_skeleton(X, HERB.operator_arm, HERB.base_rotation)
    times = T0 + np.round(t * 1e9).astype(np.int64)
    return Session(source="constructed", times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
                   examples=Examples.empty(), robot="herb")


def test_finite_float_refuses_non_numbers_non_finite_and_out_of_range() -> None:
    assert finite_float("1e-3", "f: k") == 0.001  # YAML 1.1 reads 1e-3 as text
    for value, text in ((True, "expected a number, got True"), ("abc", "expected a number, got 'abc'"),
                        (float("inf"), "inf is not a finite number"), (10**400, "too large for a number"),
                        (-1.0, "-1 is out of range; it must be >= 0")):
        with pytest.raises(NumberError, match=text):
            finite_float(value, "f: k", lower=0.0)


def test_windows_become_int64_nanoseconds_within_a_day() -> None:
    assert ms_to_ns(10.0, "w") == 10_000_000
    assert ms_to_ns(86_400_000, "w") == 86_400_000_000_000  # one day: the bound itself is accepted
    with pytest.raises(NumberError, match=r"^w: 1e\+308 is out of range; it must be <= 8\.64e\+07$"):
        ms_to_ns(1.0e308, "w")


def test_seconds_that_do_not_fit_int64_nanoseconds_are_flagged_not_cast() -> None:
    ns, fits = seconds_to_ns(np.array([0.5, 1.0e10, float(INT64_MAX), -3.0]))
    assert fits.tolist() == [True, False, False, True]
    assert ns.tolist() == [500_000_000, 0, 0, -3_000_000_000]


def test_a_config_frame_window_of_1e308_ms_is_a_named_error(tmp_path: Path) -> None:
    path = tmp_path / "herb_wide.yaml"
    path.write_text("extends: herb\nsession:\n  frame_window_ms: 1.0e+308\n")
    with pytest.raises(RetargetError, match=r"'session\.frame_window_ms': 1e\+308 is out of range; it must be <= 8\.64e\+07"):
        load_robot_config(str(path))


@pytest.mark.parametrize("t", ["1.0e+10", str(INT64_MAX)])
def test_an_example_at_a_time_beyond_int64_ns_is_skipped_with_a_warning(tmp_path: Path, t: str) -> None:
    session = _session()
    path = tmp_path / "ex.yaml"
    path.write_text(f"examples:\n  - {{t: 1.0, joints: {{/j2: 0.5}}}}\n  - {{t: {t}, joints: {{/j2: 0.6}}}}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "invalid value encountered in cast" would raise here
        merged = merge_examples(session, read_examples_file(path, HERB.arm_joints), tolerance_ms=20.0)
    assert len(merged.examples) == 1  # only t = 1.0 s is used, at frame 30 (1.0 s at 30 Hz)
    assert merged.examples.frame_index.tolist() == [30]
    assert len(merged.examples.skipped) == 1
    assert "example 1 (number 1)" in merged.examples.skipped[0] and "the session ends at 2.967 s" in merged.examples.skipped[0]


def test_example_targets_beyond_the_angle_bound_are_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "ex.yaml"
    path.write_text("examples:\n  - {t: 1.0, joints: {/j2: 0.5}}\n  - {t: 1.5, joints: {/j4: 1.0e+300}}\n")
    with pytest.raises(RetargetError, match=rf"ex\.yaml: example 1, joint /j4: 1e\+300 rad is out of range; a joint "
                                            rf"target must be within \+-{MAX_ANGLE_RAD:g} rad"):
        read_examples_file(path, HERB.arm_joints)


def test_log_example_targets_beyond_the_angle_bound_are_left_out_with_a_warning(tmp_path: Path) -> None:
    session = _session()
    targets = np.array([[0.1, 0.5], [1.0e300, 0.4]])
    session = Session(**{**session.__dict__, "examples": Examples(session.times_ns[[10, 40]], np.array([10, 40]),
                                                                 ("/j1", "/j2"), targets)})
    write_session(tmp_path / "s.mcap", session)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = read_session(tmp_path / "s.mcap", HERB)
    assert np.isnan(log.examples.targets[1, 0]) and log.examples.targets[1, 1] == 0.4
    assert log.examples.targets[0].tolist() == [0.1, 0.5]
    assert any("example 1: joint /j1 has an out-of-range (beyond 10000 rad) position (1e+300)" in w for w in log.warnings)


def test_skeleton_positions_of_1e308_are_a_named_error(tmp_path: Path) -> None:
    session = _session()
    positions = session.positions.copy()
    positions[5, SKELETON_JOINTS.index("right_elbow"), 0] = 1.0e308
    write_session(tmp_path / "s.mcap", Session(**{**session.__dict__, "positions": positions}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(RetargetError, match=r"message 5: joint right_elbow has a position beyond 1e\+06 m"):
            read_session(tmp_path / "s.mcap", HERB)
