"""What a new user trips on: one-line errors for every bad input, outputs checked before the work,
the config preset named where a command prints its config, and jumps after tracking gaps labelled
as such in the replay report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_run import run_cli
from retarget_cli import replay
from retarget_cli.commands.paths import check_output
from retarget_cli.config import load_robot_config
from retarget_cli.console import config_label
from retarget_cli.errors import RetargetError

SAMPLES = Path(__file__).resolve().parent.parent / "sample_logs"
UNNATURAL = SAMPLES / "herb_unnatural.mcap"
NAMES = ("/j1", "/j2")
LIMITS = np.array([[-3.0, 3.0], [-3.0, 3.0]])
DT = 33_333_333


def _times(frames: int) -> np.ndarray:
    return 1_000_000_000 + np.arange(frames, dtype=np.int64) * DT


def _run(monkeypatch, capsys, *args) -> tuple[int, str, str]:
    """Run the CLI in-process as a user would; returns (exit code, stdout, stderr)."""
    return run_cli(monkeypatch, capsys, *args)


def _one_error_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    return err.strip()


# ----------------------------------------------------------------------------- replay: jumps after gaps


def _gap_then_jump(frames: int = 60, gap: tuple[int, int] = (20, 30)) -> np.ndarray:
    """Slow tracked motion (1.5 rad/s on /j1) with a gap; tracking resumes 0.6 rad away on /j2."""
    t = np.arange(frames) * DT * 1e-9
    Q = np.stack([1.5 * t - 1.0, np.zeros(frames)], axis=1)
    Q[gap[1]:, 1] = 0.6
    Q[gap[0]:gap[1]] = np.nan
    return Q


def test_jump_after_a_tracking_gap_is_labelled_and_kept_apart_from_tracked_motion() -> None:
    plan = replay.plan_replay(_times(60), {"final": _gap_then_jump()}, NAMES, LIMITS, 3.0, primary="final")
    s = plan.summary
    jump = 0.6 / (DT * 1e-9)  # 18 rad/s: the held pose snaps to the resumed one
    assert s.peak_speed.value > jump and s.peak_speed.after_gap == 10 and s.peak_speed.frame == 30
    assert "after a tracking gap of 10 frames" in s.peak_speed.describe()
    # Tracked motion alone: the steady 1.5 rad/s, no gap label.
    assert s.peak_speed_tracked.value == pytest.approx(1.5, rel=1e-6)
    assert s.peak_speed_tracked.after_gap == 0 and "gap" not in s.peak_speed_tracked.describe()
    assert s.peak_accel.after_gap == 10 and s.peak_accel_tracked.value < 1e-6
    assert s.fast_frames == 1 and s.fast_frames_after_gap == 1
    events = replay.speed_events(plan.main, NAMES, 3.0)
    assert events.frames.tolist() == [30]
    assert "/j2 jumps at" in events.texts[0] and "after a tracking gap of 10 frames" in events.texts[0]
    summary = s.as_dict()
    assert summary["peak_joint_speed"]["after_gap"] == 10
    assert summary["frames_faster_after_tracking_gap"] == 1


def test_tracked_fast_motion_is_still_reported_without_a_gap_label() -> None:
    Q = _gap_then_jump()
    Q[45:, 0] += 0.5  # a fast step inside tracked motion, far from the gap
    plan = replay.plan_replay(_times(60), {"final": Q}, NAMES, LIMITS, 3.0, primary="final")
    s = plan.summary
    assert s.peak_speed_tracked.frame == 45 and s.peak_speed_tracked.after_gap == 0
    assert s.fast_frames == 2 and s.fast_frames_after_gap == 1
    texts = replay.speed_events(plan.main, NAMES, 3.0).texts
    assert sum("after a tracking gap" in t for t in texts) == 1
    assert sum("moves at" in t and "gap" not in t for t in texts) == 1


def test_no_tracked_motion_reads_as_a_dash_not_a_zero() -> None:
    Q = np.array([[0.0, 0.0], [np.nan, np.nan], [0.5, 0.0], [np.nan, np.nan]])  # no two tracked frames in a row
    s = replay.plan_replay(_times(4), {"final": Q}, NAMES, LIMITS, 3.0, primary="final").summary
    assert s.peak_speed_tracked.describe() == "-" and s.peak_speed.after_gap == 1


def test_leading_and_trailing_gaps_are_not_jumps() -> None:
    valid = np.array([False, False, True, True, False, True, False, False])
    np.testing.assert_array_equal(replay.gap_ends(valid), [0, 0, 0, 0, 1, 0, 0])


def test_replay_of_the_unnatural_sample_labels_the_jump_at_18_s(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)  # no ./model.yaml: the config's prior
    code, out, err = _run(monkeypatch, capsys, "replay", UNNATURAL, "--out", tmp_path / "run.rrd", "--json")
    assert code == 0, err
    payload = json.loads(out)
    peak = payload["summary"]["peak_joint_speed"]
    assert peak["after_gap"] == 30 and peak["time_s"] == pytest.approx(18.0, abs=0.02) and peak["value"] > 10
    tracked = payload["summary"]["peak_joint_speed_tracked"]
    assert tracked["after_gap"] == 0 and tracked["value"] < peak["value"] / 3
    assert any("after a tracking gap of 30 frames" in e["text"] for e in payload["events"])
    assert "note: 30 of 3641 frames undefined" in err  # the recording's notes are printed as well
    assert "┏" not in err  # with --json no table is printed (the summary is in the JSON)
    assert payload["provenance"]["config"]["label"] == "herb_unnatural (robot herb)"  # what was replayed
    assert payload["provenance"]["model"] is None  # no model (prior only)


# ----------------------------------------------------------------------------- config preset shown


def test_config_label_names_the_preset_file_and_the_robot() -> None:
    assert config_label(load_robot_config("herb_unnatural")) == "herb_unnatural (robot herb)"
    assert config_label(load_robot_config("herb")) == "herb"


def test_inspect_with_a_preset_shows_the_preset(monkeypatch, capsys) -> None:
    code, out, err = _run(monkeypatch, capsys, "inspect", UNNATURAL, "-c", "herb_unnatural", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["config_label"] == "herb_unnatural (robot herb)"
    assert Path(report["provenance"]["config_path"]).name == "herb_unnatural.yaml"
    assert "┏" not in err  # with --json no table is printed; the JSON names the preset


def test_train_names_its_preset_in_the_summary_and_the_model(tmp_path, monkeypatch, capsys) -> None:
    model = tmp_path / "model.yaml"
    code, out, err = _run(monkeypatch, capsys, "train", UNNATURAL, "--out", model, "--json")
    assert code == 0, err
    assert json.loads(out)["config_label"] == "herb_unnatural (robot herb)"
    assert "┏" not in err  # with --json no table is printed; the JSON names the preset
    assert "config: herb_unnatural" in model.read_text()  # provenance options: a name --config accepts


# ----------------------------------------------------------------------------- one-line errors


@pytest.mark.parametrize("args, where", [
    (["train", "x.mcap", "--width", "abc"], "retarget train: Invalid value for '--width'"),
    (["train"], "retarget train: Missing argument 'SESSION.mcap'"),
    (["replay", "x.mcap"], "retarget replay: Missing option '--out'"),
    (["frob"], "retarget: No such command 'frob'"),
    (["study", "--users", "many"], "retarget study: Invalid value for '--users'"),
])
def test_usage_errors_are_one_line_with_exit_code_2(monkeypatch, capsys, args, where) -> None:
    code, out, err = _run(monkeypatch, capsys, *args)
    assert code == 2 and out == ""
    line = _one_error_line(err)
    assert where in line and "--help" in line


def test_help_and_version_still_exit_0(monkeypatch, capsys) -> None:
    code, out, _ = _run(monkeypatch, capsys, "--version")
    assert code == 0 and out.startswith("retarget ")
    code, out, _ = _run(monkeypatch, capsys, "train", "--help")
    assert code == 0 and "--curvature" in out


def test_train_out_that_is_a_folder_fails_before_training(tmp_path, monkeypatch, capsys) -> None:
    folder = tmp_path / "models"
    folder.mkdir()
    code, out, err = _run(monkeypatch, capsys, "train", UNNATURAL, "--out", folder)
    assert code == 2
    assert "--out" in _one_error_line(err) and "is a folder" in err
    assert list(folder.iterdir()) == [] and not list(tmp_path.glob(".*partial"))


def test_make_sample_into_an_impossible_folder_is_one_line(tmp_path, monkeypatch, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = _run(monkeypatch, capsys, "make-sample", blocker / "samples")
    assert code == 2
    assert "OUT_DIR" in _one_error_line(err) and str(blocker / "samples") in err


def test_study_negative_seed_is_one_line(tmp_path, monkeypatch, capsys) -> None:
    code, _, err = _run(monkeypatch, capsys, "study", "--seed", "-1", "--out", tmp_path / "s.rrd")
    assert code == 2 and "--seed" in _one_error_line(err)
    assert not (tmp_path / "s.rrd").exists()


def test_drop_is_parsed_the_same_by_every_command(tmp_path, monkeypatch, capsys) -> None:
    lines = []
    for args in (["train", UNNATURAL, "--out", tmp_path / "m.yaml"], ["audit", UNNATURAL],
                 ["replay", UNNATURAL, "--out", tmp_path / "r.rrd"]):
        code, _, err = _run(monkeypatch, capsys, *args, "--drop", "-1")
        assert code == 2
        lines.append(_one_error_line(err))
    assert len(set(lines)) == 1 and "start at 0" in lines[0]


@pytest.mark.parametrize("command", ["train", "audit", "replay", "compare-kernels"])
def test_a_folder_given_as_session_says_it_is_a_folder(tmp_path, monkeypatch, capsys, command) -> None:
    folder = tmp_path / "logs"
    folder.mkdir()
    extra = ["--out", tmp_path / "x.rrd"] if command in ("replay", "compare-kernels") else []
    code, _, err = _run(monkeypatch, capsys, command, folder, *extra)
    assert code == 2 and _one_error_line(err) == f"error: {folder}: is a folder, not a session log"


def test_a_folder_given_as_model_says_it_is_a_folder(tmp_path, monkeypatch, capsys) -> None:
    code, _, err = _run(monkeypatch, capsys, "replay", UNNATURAL, "--model", tmp_path, "--out", tmp_path / "r.rrd")
    assert code == 2 and _one_error_line(err) == f"error: --model {tmp_path}: is a folder, not a model file"


def test_check_output_names_the_option_and_the_problem(tmp_path) -> None:
    with pytest.raises(RetargetError, match=r"^--out .*: is a folder; give a file name such as .*run\.rrd$"):
        check_output(tmp_path, "--out", "run.rrd")
    with pytest.raises(RetargetError, match=r"^--json .*m\.json: cannot write there, folder .*missing does not exist$"):
        check_output(tmp_path / "missing" / "m.json", "--json")
    check_output(tmp_path / "ok.rrd", "--out")  # writable: no error, and the probe leaves nothing behind
    assert list(tmp_path.iterdir()) == []


def test_study_recording_says_where_it_came_from(tmp_path, monkeypatch, capsys) -> None:
    from rerun.chunk import RrdReader

    out = tmp_path / "study.rrd"
    code, _, err = _run(monkeypatch, capsys, "study", "--users", "2", "--attempts", "1", "--seed", "3", "--out", out)
    assert code == 0, err
    texts = [str(chunk.to_record_batch().column(name).to_pylist())
             for chunk in RrdReader(str(out)).stream()
             for name in chunk.to_record_batch().schema.names if name.endswith("TextDocument:text")]
    summary = " ".join(texts)
    assert "retarget " in summary and "config herb" in summary and "seed 3" in summary


def test_compare_with_a_model_of_another_robot_says_the_config_came_from_the_model(tmp_path, monkeypatch, capsys) -> None:
    samples = tmp_path / "iiwa"
    assert _run(monkeypatch, capsys, "make-sample", samples, "-c", "iiwa14", "--duration", "20")[0] == 0
    model = tmp_path / "iiwa.yaml"
    assert _run(monkeypatch, capsys, "train", samples / "iiwa14_unnatural.mcap", "--out", model)[0] == 0
    code, _, err = _run(monkeypatch, capsys, "compare-kernels", UNNATURAL, "--model", model, "--out", tmp_path / "c.rrd")
    line = _one_error_line(err)
    assert code == 2 and "names joint '/j1'" in line and "config iiwa14 is the model's" in line
    assert not (tmp_path / "c.rrd").exists()


def test_compare_names_the_model_it_took_its_defaults_from(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert _run(monkeypatch, capsys, "train", UNNATURAL)[0] == 0  # writes ./model.yaml
    code, out, err = _run(monkeypatch, capsys, "compare-kernels", "--out", "c.rrd")
    assert code == 0, err
    assert "config herb_unnatural (robot herb), model model.yaml" in " ".join(out.split())


def test_compare_with_a_model_trained_on_a_model_asks_for_a_config_prior(tmp_path, monkeypatch, capsys) -> None:
    """compare-kernels trains on a config prior: a model whose prior is another model (train
    --prior MODEL.yaml) gets an error saying so and naming --prior, not "no prior named 'model:...'"."""
    monkeypatch.chdir(tmp_path)
    assert _run(monkeypatch, capsys, "train", UNNATURAL, "--out", "base.yaml")[0] == 0
    assert _run(monkeypatch, capsys, "train", UNNATURAL, "--prior", "base.yaml", "--out", "stacked.yaml")[0] == 0
    code, _, err = _run(monkeypatch, capsys, "compare-kernels", "--model", "stacked.yaml", "--out", "c.rrd")
    line = _one_error_line(err)
    assert code == 2 and "its prior is another model (model:base.yaml)" in line and "--prior" in line
    code, _, err = _run(monkeypatch, capsys, "compare-kernels", "--model", "stacked.yaml", "--prior", "unnatural",
                        "--out", "c.rrd")
    assert code == 0, err


def _low_confidence_log(path: Path, robot: str, frames: int = 40) -> Path:
    """A JSON skeleton log whose every joint reading has confidence 0.3, naming ``robot``."""
    from mcap.writer import CompressionType, Writer

    from retarget_cli.logs.reader import read_session
    from retarget_cli.logs.writer import METADATA_NAME

    sample = read_session(UNNATURAL)
    with open(path, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.NONE)
        writer.start()
        writer.add_metadata(METADATA_NAME, {"robot": robot})
        channel = writer.register_channel("/skeleton", "json", writer.register_schema(
            "foxglove.FrameTransforms", "jsonschema", b"{}"))
        for k in range(frames):
            transforms = [{"parent_frame_id": "openni_depth_frame", "child_frame_id": name, "confidence": 0.3,
                           "translation": dict(zip("xyz", sample.positions[100 + k, j].tolist()))}
                          for j, name in enumerate(sample.joint_names)]
            t = int(_times(frames)[k])
            writer.add_message(channel, log_time=t, publish_time=t, data=json.dumps({"transforms": transforms}).encode())
        writer.finish()
    return path


def test_every_command_reads_a_log_with_the_config_it_names(tmp_path, monkeypatch, capsys) -> None:
    """A log naming a ./configs robot whose session settings differ from the defaults (here
    min_confidence 0.2 for a tracker reporting 0.3) is read with those settings by inspect and
    by audit/compare-kernels, as train reads it: no frame becomes a low-confidence gap."""
    from retarget_cli.commands.common import load_inputs

    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "lowconf.yaml").write_text(
        "extends: herb\nname: lowconf\nsession:\n  min_confidence: 0.2\n")
    monkeypatch.chdir(tmp_path)
    log = _low_confidence_log(tmp_path / "low.mcap", "lowconf")
    inputs = load_inputs(log, None, None)
    assert inputs.config.name == "lowconf"
    assert np.isfinite(inputs.session.positions).all()
    code, out, _ = _run(monkeypatch, capsys, "inspect", log, "--json")
    report = json.loads(out)
    assert code == 0 and report["config"] == "lowconf"
    assert report["incomplete_frames"] == 0 and report["arm_angles"]["valid_frames"] == 40


def _hand_lost_at_examples(tmp_path: Path, examples: list[int]) -> Path:
    """The unnatural sample with the right hand untracked at the frames of ``examples``."""
    import dataclasses

    from retarget_cli.logs.reader import read_session
    from retarget_cli.logs.writer import write_session

    session = read_session(UNNATURAL)
    positions = session.positions.copy()
    positions[session.examples.frame_index[examples], session.joint_names.index("right_hand")] = np.nan
    path = tmp_path / "gaps.mcap"
    write_session(path, dataclasses.replace(session, positions=positions), metadata=session.metadata)
    return path


def test_audit_names_examples_it_could_not_check(tmp_path, monkeypatch, capsys) -> None:
    """An example at a frame without arm angles is not audited: the verdict says which, so that
    "all N examples pass" is not read as covering it (the JSON lists them as "unchecked")."""
    path = _hand_lost_at_examples(tmp_path, [0, 3])
    code, out, err = _run(monkeypatch, capsys, "audit", path, "--json")
    assert code == 0, err
    assert json.loads(out)["unchecked"] == [0, 3]
    assert "not checked: example(s) 0,3: the operator's arm angles are undefined" in " ".join(err.split())


def test_compare_says_which_examples_it_left_out(tmp_path, monkeypatch, capsys) -> None:
    path = _hand_lost_at_examples(tmp_path, [0, 3])
    code, out, err = _run(monkeypatch, capsys, "compare-kernels", path, "--out", tmp_path / "c.rrd")
    text = " ".join(out.split())
    assert code == 0, err
    assert "note: example(s) 0,3 left out: the operator's arm angles are undefined" in text and "9 examples" in text


def test_inspect_json_names_the_preset_its_table_shows(monkeypatch, capsys):
    code, out, _ = _run(monkeypatch, capsys, "inspect", SAMPLES / "herb_unnatural.mcap", "--json")
    assert code == 0
    report = json.loads(out)
    # the log was recorded under the herb_unnatural preset of robot herb (sample_logs/README.md)
    assert (report["config"], report["robot"]) == ("herb_unnatural", "herb")
    assert (report["provenance"]["config"], report["provenance"]["robot"]) == ("herb_unnatural", "herb")
    code, table, _ = _run(monkeypatch, capsys, "inspect", SAMPLES / "herb_unnatural.mcap")
    assert code == 0 and "herb_unnatural (robot herb)" in table
