"""`retarget make-sample`: deterministic files that the reader and the arm-angle code accept."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from retarget_cli.cli import app
from retarget_cli.commands.make_sample import sample_plan
from retarget_cli.config import load_robot_config
from retarget_cli.logs.reader import read_session
from retarget_cli.robot import joint_limits
from retarget_cli.skeleton import arm_angles

REPO = Path(__file__).resolve().parent.parent
SAMPLES = REPO / "sample_logs"
NAMES = [name for name, *_ in sample_plan("herb", 0)]


def _make(out: Path, *args: str) -> None:
    result = CliRunner().invoke(app, ["make-sample", str(out), "--duration", "25", *args])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("samples")
    _make(out, "--seed", "4")
    return out


def test_same_seed_gives_byte_identical_files(generated: Path, tmp_path: Path) -> None:
    _make(tmp_path / "again", "--seed", "4")
    _make(tmp_path / "other", "--seed", "5")
    for name in NAMES:
        first = (generated / name).read_bytes()
        assert first == (tmp_path / "again" / name).read_bytes(), name
        assert first != (tmp_path / "other" / name).read_bytes(), name


def test_files_read_back_with_their_streams_and_examples(generated: Path) -> None:
    config = load_robot_config("herb")
    limits = joint_limits(config)
    sessions = {name: read_session(generated / name, config) for name in NAMES}
    encodings = {name: s.skeleton_stream.encoding for name, s in sessions.items()}
    assert encodings == {"herb_unnatural.mcap": "json", "herb_natural.mcap": "json", "herb_ros2.mcap": "ros2msg"}
    robots = {name: s.robot for name, s in sessions.items()}
    # Unnatural sessions name the UP preset, so `retarget train` on them trains UP by default.
    assert robots == {"herb_unnatural.mcap": "herb_unnatural", "herb_natural.mcap": "herb", "herb_ros2.mcap": "herb_unnatural"}
    for name, session in sessions.items():
        assert session.intended is not None
        assert 20 < session.duration_s < 30 and len(session.examples) >= 2
        assert session.examples.joint_names == config.arm_joints
        angles = arm_angles(session, config, limits)
        assert angles.valid.mean() > 0.95
        assert angles.labels_swapped == (name == "herb_ros2.mcap")


def test_bad_duration_is_a_one_line_error(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "make-sample", str(tmp_path), "--duration", "1"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("error: --duration")
    assert not any(tmp_path.iterdir())


def test_bundled_samples_are_small_documented_and_believable() -> None:
    files = [SAMPLES / name for name in NAMES]
    assert all(f.is_file() for f in files)
    assert sum(f.stat().st_size for f in files) < 4_000_000
    readme = (SAMPLES / "README.md").read_text()
    assert all(name in readme for name in NAMES) and "retarget make-sample sample_logs" in readme
    config = load_robot_config("herb")
    limits = joint_limits(config)
    unnatural = read_session(SAMPLES / "herb_unnatural.mcap", config)
    assert 9 <= len(unnatural.examples) <= 13
    x = arm_angles(unnatural, config, limits)
    assert x.outside_limits.mean() < 0.01
    natural = read_session(SAMPLES / "herb_natural.mcap", config)
    assert 2 <= len(natural.examples) <= 5
    # Natural session: the task-adaptation examples differ from NP, the rest of the intent is NP.
    xn = arm_angles(natural, config, limits).values
    shift = natural.examples.targets[:, 0] - xn[natural.examples.frame_index, 0]
    assert np.all(shift > 0.05)


def test_a_robots_unnatural_preset_in_the_working_folder_names_its_unnatural_sessions(tmp_path, monkeypatch) -> None:
    """A user's ./configs/<robot>_unnatural.yaml is found as train finds configs (./configs first),
    so make-sample's unnatural session names that preset and train trains UP on it by default."""
    from retarget_cli.commands.make_sample import _unnatural_config
    from retarget_cli.config import load_robot_config

    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "mybot.yaml").write_text("extends: herb\nname: mybot\n")
    (tmp_path / "configs" / "mybot_unnatural.yaml").write_text("extends: mybot\ndefault_prior: unnatural\n")
    monkeypatch.chdir(tmp_path)
    chosen = _unnatural_config(load_robot_config("mybot"))
    assert chosen.path == (tmp_path / "configs" / "mybot_unnatural.yaml").resolve()
    assert chosen.default_prior == "unnatural"


@pytest.mark.parametrize("error", ["local", "gain"])
def test_prior_error_local_and_gain_are_wrong_where_their_weights_say(tmp_path: Path, error: str) -> None:
    """The robot runs NP; the operator wants NP plus UP's deviation (0.6 rad on J2, configs/herb.yaml)
    times a weight: a Gaussian of sigma 0.35 rad about the median pose (local) or a ramp along the
    first arm angle from its 5th to 95th percentile (gain). Checked against that formula on the
    log's own arm angles (tracker noise of a few hundredths of a radian: the tolerance)."""
    _make(tmp_path, "--seed", "3", "--prior-error", error)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["herb_natural.mcap", f"herb_unnatural_{error}.mcap", f"herb_ros2_{error}.mcap"])
    config = load_robot_config("herb")
    session = read_session(tmp_path / f"herb_unnatural_{error}.mcap", config)
    assert session.metadata["operator_prior"] == "natural" and session.metadata["prior_error"] == error
    assert session.robot == "herb"
    angles = arm_angles(session, config, joint_limits(config))
    ok = angles.valid & np.isfinite(session.intended).all(axis=1)
    x = angles.values[ok]
    natural = np.zeros((x.shape[0], 7))
    natural[:, :4] = x  # NP: the four arm angles onto J1..J4, wrist at zero
    wanted = session.intended[ok] - natural
    if error == "local":
        weight = np.exp(-0.5 * np.sum((x - np.median(x, axis=0)) ** 2, axis=1) / 0.35**2)
    else:
        low, high = np.percentile(x[:, 0], [5, 95])
        weight = np.clip((x[:, 0] - low) / (high - low), 0, 1)
    # On J1, J3, J4 the intent is NP of the true angles: what is left is the tracker's angle noise, the
    # yardstick for J2 (whose weight is also read at noisy angles: a little more).
    noise = np.quantile(np.abs(wanted[:, [0, 2, 3]]), 0.95)
    assert noise < 0.15 and np.abs(wanted[:, 4:]).max() < 1e-5  # the wrist: exactly NP's zero
    residual = np.abs(wanted[:, 1] - 0.6 * weight)
    assert np.quantile(residual, 0.95) < 1.5 * noise + 0.01, (np.quantile(residual, 0.95), noise)
    # wrong by most of 0.6 rad in one part of the workspace, by little in another
    assert (weight > 0.8).sum() > 30 and (weight < 0.2).sum() > 30
    assert np.median(wanted[weight > 0.8, 1]) > 0.45 and np.median(np.abs(wanted[weight < 0.2, 1])) < 0.15


def test_a_prior_error_that_is_not_known_is_a_one_line_error(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "make-sample", str(tmp_path / "out"),
                          "--prior-error", "quadratic"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and run.stderr.count("\n") == 1
    assert run.stderr.startswith("error: --prior-error 'quadratic'; valid: constant, local, gain")
    assert not (tmp_path / "out").exists()


def test_a_robot_whose_prior_maps_no_reachable_pose_into_its_limits_is_one_line_and_writes_nothing(
        tmp_path, monkeypatch, capsys):
    """franka_ros's Panda config (tests/data/world/urdf): no start pose of the simulated operator maps into
    its limits through its priors. It was a RuntimeError traceback; now a one-line error and no files."""
    sys.path.insert(0, str(Path(__file__).parent))
    from cli_run import run_cli

    config = Path(__file__).parent / "data" / "world" / "urdf" / "configs" / "panda.yaml"
    out = tmp_path / "samples"
    code, _, err = run_cli(monkeypatch, capsys, "make-sample", out, "--config", config, "--duration", "20")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: make-sample: robot 'panda': none of 500 reachable hand poses") and "Traceback" not in err
    assert not list(out.glob("*")) if out.exists() else True
